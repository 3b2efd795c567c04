"""Kinematic descriptors of a four-bar knee design, cheap and without gaits.

:func:`knee_descriptors` sums up a design's kinematics: leg shortening against knee flexion
compared with the single-axis leg, the instantaneous centre of rotation at extension and the
length of its path, the knee motor's transmission ratio range and the leg's inertia about the
hip.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_finite
from ..exceptions import InadmissibleKnee, InvalidInput
from .knee_admissibility import DEFAULT_KNEE_RANGE, AdmissibilityCriteria, check_admissible
from .knee_geometry import (
    DEFAULT_MASS_LAW,
    KneeGeometry,
    MassLaw,
)

#: Leg lengths of the four-bar robot [m]: shin l1 (foot to K_s, ``fourbar.urdf.xacro``'s
#: ``shin_length``) and thigh l2 (K_t to the hip, ``common.xacro``), seed section II.
SHIN_LENGTH, THIGH_LENGTH = 0.497, 0.497

#: The single-axis robot's shin (foot to knee axis) [m]: 0.501, the seed's l1 + l_e.
SINGLE_AXIS_SHIN_LENGTH = 0.501

#: Knee flexions at which the leg shortening is compared [rad].
SHORTENING_FLEXIONS = (0.2, 0.6, 1.0)

#: Leg shortening whose flexion is reported [m]: 3 cm, about the foot clearance of a human swing.
TARGET_SHORTENING = 0.03


def leg_shortening(
    geometry: KneeGeometry,
    flexion: Any,
    shin_length: float = SHIN_LENGTH,
    thigh_length: float = THIGH_LENGTH,
) -> np.ndarray:
    """How much shorter the four-bar leg (foot to hip) is than at full extension [m].

    Negative where the leg is longer than at extension (with the reconstruction it first
    lengthens as the knee flexes). NaN where the loop does not close.

    Args:
        geometry: The knee.
        flexion: Knee flexions -theta1 [rad].
        shin_length: Foot to K_s [m].
        thigh_length: K_t to the hip [m].
    """
    pose = geometry.pose(flexion)
    hip = pose.thigh_point((0.0, geometry.l_e + thigh_length))
    length = np.hypot(hip[:, 0], hip[:, 1] + shin_length)
    return shin_length + geometry.l_e + thigh_length - length


def single_axis_shortening(
    flexion: Any,
    shin_length: float = SINGLE_AXIS_SHIN_LENGTH,
    thigh_length: float = THIGH_LENGTH,
) -> np.ndarray:
    """The single-axis leg's shortening at knee flexions [rad] (law of cosines) [m]."""
    phi = np.atleast_1d(np.asarray(flexion, dtype=float))
    length = np.sqrt(
        shin_length**2 + thigh_length**2 + 2 * shin_length * thigh_length * np.cos(phi)
    )
    return shin_length + thigh_length - length


def _hip_inertia(biped: Any, side: str = "left") -> float:
    """Moment of inertia of one leg (every body below the hip joint) about the hip axis, with
    the leg straight (theta = 0), from the Pinocchio model [kg m^2]."""
    import pinocchio as pin

    model = biped.model
    data = model.createData()
    pin.forwardKinematics(model, data, biped.state(np.zeros(5)).x)
    hip = model.getJointId(f"{side}_hip")
    at_hip = pin.SE3(np.eye(3), data.oMi[hip].translation)
    total = pin.Inertia.Zero()
    for joint in model.subtrees[hip]:
        total += data.oMi[joint].act(model.inertias[joint])
    return float(at_hip.actInv(total).matrix()[4, 4])


@functools.cache
def single_axis_hip_inertia() -> float:
    """The single-axis robot's leg inertia about the hip, leg straight [kg m^2] (computed once)."""
    from .biped import load_biped

    return _hip_inertia(load_biped("revolute"))


@dataclass(frozen=True)
class KneeDescriptors:
    """Kinematic descriptors of a four-bar knee, cheap and without gaits.

    Attributes:
        shortening_flexions: Flexions at which the shortening is compared [rad].
        shortening: The four-bar leg's shortening there [m] (foot to hip, from extension).
        single_axis_shortening: The single-axis leg's (shin 0.501 m, thigh 0.497 m) [m].
        shortening_deficit: ``single_axis_shortening - shortening`` [m]: positive where the
            four-bar leg shortens less than the single-axis leg (the reconstruction: 1.9, 7.4,
            14.7 mm at 0.2, 0.6, 1.0 rad).
        max_lengthening: Most the four-bar leg grows beyond its extended length over the knee
            range [m] (zero when it never does).
        target_shortening: The shortening whose flexion is reported [m].
        flexion_for_target: The least flexion at which the four-bar leg has shortened by
            ``target_shortening`` [rad]; ``inf`` if it never does within the knee range.
        single_axis_flexion_for_target: The same for the single-axis leg [rad].
        icr_at_extension: The instantaneous centre of rotation at extension, (x, z) in the shin
            frame relative to K_s [m] (the reconstruction: 7.9 mm behind, 13.4 mm above).
        icr_path_length: Length of the centre's path in the shin frame over the knee range [m].
        transmission_ratio_range: Least and largest d alpha / d theta1 over the knee range (the
            knee torque per knee-motor torque).
        hip_inertia: One leg's moment of inertia about the hip, leg straight [kg m^2].
        single_axis_hip_inertia: The single-axis robot's [kg m^2].
        knee_range: The knee stops (lower, upper) on theta1 the descriptors cover [rad].
    """

    shortening_flexions: tuple[float, ...]
    shortening: tuple[float, ...]
    single_axis_shortening: tuple[float, ...]
    shortening_deficit: tuple[float, ...]
    max_lengthening: float
    target_shortening: float
    flexion_for_target: float
    single_axis_flexion_for_target: float
    icr_at_extension: tuple[float, float]
    icr_path_length: float
    transmission_ratio_range: tuple[float, float]
    hip_inertia: float
    single_axis_hip_inertia: float
    knee_range: tuple[float, float]

    @property
    def hip_inertia_change(self) -> float:
        """Relative change of the leg's inertia about the hip against the single-axis leg
        (the reconstruction: +0.058)."""
        return self.hip_inertia / self.single_axis_hip_inertia - 1.0

    def as_row(self) -> dict[str, float]:
        """Flat mapping of every descriptor (a table row; lengths [m], angles [rad])."""
        row: dict[str, float] = {}
        for phi, s, r, d in zip(
            self.shortening_flexions,
            self.shortening,
            self.single_axis_shortening,
            self.shortening_deficit,
            strict=True,
        ):
            row[f"shortening_{phi:g}"] = s
            row[f"single_axis_shortening_{phi:g}"] = r
            row[f"shortening_deficit_{phi:g}"] = d
        row.update(
            max_lengthening=self.max_lengthening,
            flexion_for_target=self.flexion_for_target,
            single_axis_flexion_for_target=self.single_axis_flexion_for_target,
            icr_x=self.icr_at_extension[0],
            icr_z=self.icr_at_extension[1],
            icr_path_length=self.icr_path_length,
            transmission_ratio_min=self.transmission_ratio_range[0],
            transmission_ratio_max=self.transmission_ratio_range[1],
            hip_inertia=self.hip_inertia,
            hip_inertia_change=self.hip_inertia_change,
        )
        return row


#: Knee angles sampled over the range by :func:`knee_descriptors`: the ICR path length is a
#: polyline through them (second-order accurate: with 1501 points over 1.5 rad the
#: reconstruction's 17.616 mm is 3e-10 m short of the converged length).
DESCRIPTOR_SAMPLES = 1501


def _first_crossing(f, grid: np.ndarray, values: np.ndarray, target: float) -> float:
    """The least grid angle where ``values`` reaches ``target``, refined by bisection on ``f``."""
    from scipy.optimize import brentq

    above = np.nonzero(values >= target)[0]
    if not above.size:
        return math.inf
    i = int(above[0])
    if i == 0:
        return float(grid[0])
    return float(brentq(lambda p: f(p) - target, grid[i - 1], grid[i], xtol=1e-14, rtol=1e-14))


def knee_descriptors(
    geometry: KneeGeometry,
    mass_law: MassLaw | None = DEFAULT_MASS_LAW,
    knee_range: tuple[float, float] = DEFAULT_KNEE_RANGE,
    flexions: tuple[float, ...] = SHORTENING_FLEXIONS,
    target_shortening: float = TARGET_SHORTENING,
    samples: int = DESCRIPTOR_SAMPLES,
) -> KneeDescriptors:
    """The kinematic descriptors of a knee (closed-form kinematics, Pinocchio for the inertia).

    Args:
        geometry: The knee; its loop must close on its branch over the whole knee range.
        mass_law: Masses of the robot whose hip inertia is reported (default the design
            study's law; ``None``: the seed's masses).
        knee_range: Knee stops (lower, upper) on theta1 [rad].
        flexions: Flexions at which the shortening is compared [rad], within the knee range.
        target_shortening: Shortening whose flexion is reported [m].
        samples: Knee angles over the range (ICR path, extremes) [-].

    Raises:
        InadmissibleKnee: The pivots are not on the declared branch, or the loop does not close
            over the knee range (the violations say where).
        InvalidInput: A bad argument.
    """
    try:
        flexions = tuple(float(f) for f in flexions)
    except (TypeError, ValueError):
        raise InvalidInput("flexions", flexions, "knee flexions [rad]") from None
    if not flexions or not all(math.isfinite(f) for f in flexions):
        raise InvalidInput("flexions", flexions, "finite knee flexions [rad]")
    target = as_finite(target_shortening, "target_shortening", "a positive length [m]")
    if not target > 0:
        raise InvalidInput("target_shortening", target_shortening, "a positive length [m]")
    criteria = AdmissibilityCriteria(knee_range=knee_range, samples=samples)
    grid = criteria.flexion
    if not all(grid[0] <= f <= grid[-1] for f in flexions):
        raise InvalidInput(
            "flexions", flexions, f"flexions within the knee range [{grid[0]:g}, {grid[-1]:g}] rad"
        )
    check = check_admissible(geometry, criteria)
    broken = [v for v in check.violations if v.check in ("assembly", "range")]
    if broken:
        raise InadmissibleKnee(geometry, broken)
    pose = geometry.pose(grid)
    shortening = leg_shortening(geometry, grid)
    at = leg_shortening(geometry, flexions)
    single = single_axis_shortening(flexions)
    extension = geometry.pose(0.0)
    single_target = math.acos(
        (
            (SINGLE_AXIS_SHIN_LENGTH + THIGH_LENGTH - target) ** 2
            - SINGLE_AXIS_SHIN_LENGTH**2
            - THIGH_LENGTH**2
        )
        / (2 * SINGLE_AXIS_SHIN_LENGTH * THIGH_LENGTH)
    )
    if not single_target <= grid[-1]:
        single_target = math.inf
    return KneeDescriptors(
        shortening_flexions=flexions,
        shortening=tuple(float(v) for v in at),
        single_axis_shortening=tuple(float(v) for v in single),
        shortening_deficit=tuple(float(r - s) for r, s in zip(single, at, strict=True)),
        max_lengthening=float(max(0.0, -np.min(shortening))),
        target_shortening=target,
        flexion_for_target=_first_crossing(
            lambda p: float(leg_shortening(geometry, p)[0]), grid, shortening, target
        ),
        single_axis_flexion_for_target=single_target,
        icr_at_extension=(float(extension.icr[0, 0]), float(extension.icr[0, 1])),
        icr_path_length=float(np.sum(np.hypot(*np.diff(pose.icr, axis=0).T))),
        transmission_ratio_range=(
            float(np.min(pose.transmission_ratio)),
            float(np.max(pose.transmission_ratio)),
        ),
        hip_inertia=_hip_inertia(geometry.load_biped(mass_law=mass_law)),
        single_axis_hip_inertia=single_axis_hip_inertia(),
        knee_range=criteria.knee_range,
    )
