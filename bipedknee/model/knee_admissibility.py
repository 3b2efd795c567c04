"""Admissibility of a four-bar knee design, checked without any dynamics.

:func:`check_admissible` tells whether a :class:`~bipedknee.model.knee_geometry.KneeGeometry`
is a knee worth walking on: it assembles at full extension on its declared branch and moves over
the knee range without singularity (bars never parallel, the motor never at its dead point),
its pivots lie in a box around the knee point and its links are long enough. Every threshold is a
field of :class:`AdmissibilityCriteria`, with its reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validation import as_finite
from ..exceptions import InadmissibleKnee, InvalidInput
from .knee_geometry import MAX_POSE_SAMPLES, KneeGeometry

#: Default least angle of the two singularity checks [rad] (20 degrees): the motor's
#: transmission ratio is (l_a / l_d) sin(shin_b_angle) / sin(bar_angle), so 20 degrees bounds it
#: within a factor 1 / sin(20 deg) = 2.9 of l_a / l_d on either side, and keeps the loop-closure
#: Jacobian well conditioned.
DEFAULT_MIN_ANGLE = math.radians(20.0)

#: The knee stops of ``fourbar.urdf.xacro`` on theta1 (knee_lower, knee_upper) [rad].
DEFAULT_KNEE_RANGE = (-1.5, 0.0)


@dataclass(frozen=True)
class AdmissibilityCriteria:
    """Thresholds of :func:`check_admissible`, each with its reason.

    Attributes:
        knee_range: The knee stops (lower, upper) on theta1 = q1 - q2 [rad] over which the
            linkage must move without singularity; default the xacro's stops (-1.5, 0.0).
        min_bar_angle: Least acute angle between bar b and bar d over the knee range [rad].
            Parallel bars put the instantaneous centre at infinity: the knee angle stops
            determining the linkage (the closure Jacobian is singular, the loop can flip to the
            other branch) and the motor's transmission ratio is infinite.
        min_dead_point_angle: Least acute angle at P2 between bar b and the shin's pivot segment
            P2-P1 over the knee range [rad]. Collinear, bar b's line passes through P1, which
            puts the centre of rotation on P1: bar d stands still while the knee turns, so the
            transmission ratio d alpha / d theta1 is zero and the motor cannot drive the knee
            (the actuator's dead point). The three other pivot angles may approach zero
            harmlessly: bar d along the shin segment puts the centre on P2, bar b or bar d
            along the thigh segment puts it on P3, and in each case the ratio is finite and
            non-zero (``|P1 P2| / l_d``, ``|P1 P3| / l_d``) and the knee angle still determines the
            linkage.
        box_width: Width (along x) of the box, centred on the knee point K_s, that holds every
            pivot at extension [m]; 8 cm keeps the linkage within the depth of a human-sized
            knee (the seed's anthropometric segments, ref. [18]).
        box_height: Height (along the shin) of that box [m]; 12 cm lets pivots sit up to 6 cm
            along the shin or the thigh from the knee point, about the size of the seed's own
            linkage (P3, P4 21 mm above K_s) with room to explore.
        min_link_length: Least length of each of the four links (bars b, d and the pivot
            segments l_a, l_c) [m]: 1 cm, about the diameter of a pivot's bearing, below which
            two pivots would collide and the four-bar degenerates into a single axis.
        samples: Knee angles evaluated over the range (evenly spaced, ends included): 301
            resolves the range in steps of 0.3 degrees, so a minimum angle is found within a
            fraction of a degree; the closed-form kinematics make this cost about 0.1 ms.
    """

    knee_range: tuple[float, float] = DEFAULT_KNEE_RANGE
    min_bar_angle: float = DEFAULT_MIN_ANGLE
    min_dead_point_angle: float = DEFAULT_MIN_ANGLE
    box_width: float = 0.08
    box_height: float = 0.12
    min_link_length: float = 0.01
    samples: int = 301

    def __post_init__(self) -> None:
        try:
            lower, upper = (float(v) for v in self.knee_range)
        except (TypeError, ValueError):
            raise InvalidInput("knee_range", self.knee_range, "(lower, upper) [rad]") from None
        if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
            raise InvalidInput(
                "knee_range", self.knee_range, "finite (lower, upper), lower < upper"
            )
        object.__setattr__(self, "knee_range", (lower, upper))
        for name in ("min_bar_angle", "min_dead_point_angle"):
            value = as_finite(getattr(self, name), name, "an angle in [0, pi/2] [rad]")
            if not 0.0 <= value <= math.pi / 2:
                raise InvalidInput(name, value, "an angle in [0, pi/2] [rad]")
            object.__setattr__(self, name, value)
        for name in ("box_width", "box_height", "min_link_length"):
            value = as_finite(getattr(self, name), name, "a finite length [m]")
            if not value > 0 and not (name == "min_link_length" and value == 0):
                raise InvalidInput(name, value, "a positive length [m]")
            object.__setattr__(self, name, value)
        if (
            isinstance(self.samples, bool)
            or not isinstance(self.samples, (int, np.integer))
            or not 2 <= self.samples <= MAX_POSE_SAMPLES
        ):
            raise InvalidInput("samples", self.samples, f"an integer in [2, {MAX_POSE_SAMPLES}]")
        object.__setattr__(self, "samples", int(self.samples))

    @property
    def flexion(self) -> np.ndarray:
        """The knee flexions -theta1 the check evaluates [rad], increasing."""
        lower, upper = self.knee_range
        return np.linspace(-upper, -lower, self.samples)


@dataclass(frozen=True)
class Violation:
    """One failed admissibility criterion.

    Attributes:
        check: ``"length"``, ``"box"``, ``"assembly"``, ``"range"``, ``"bar_angle"`` or
            ``"dead_point"``.
        message: What is wrong, in words, with the numbers.
        value: The offending value (a length [m], a cross product [m^2], an angle [rad]).
        limit: The threshold it violates (same unit).
        where: A pivot or link name, or the knee flexion -theta1 [rad] where it happens.
    """

    check: str
    message: str
    value: float
    limit: float
    where: str | float | None = None


class Verdict:
    """What the admissibility results of both knee structures share: ``violations`` and the
    ``design`` they judge (:class:`Admissibility` of a four-bar,
    :class:`~bipedknee.model.knee_axis.AxisAdmissibility` of a single axis)."""

    violations: tuple[Violation, ...]

    @property
    def admissible(self) -> bool:
        """Whether no criterion is violated."""
        return not self.violations

    @property
    def reasons(self) -> tuple[str, ...]:
        """The violations' messages."""
        return tuple(v.message for v in self.violations)

    @property
    def checks(self) -> tuple[str, ...]:
        """The names of the violated criteria, in order, without repeats."""
        return tuple(dict.fromkeys(v.check for v in self.violations))

    def require(self) -> Any:
        """The design if admissible.

        Raises:
            InadmissibleKnee: Otherwise, carrying the design and every violation.
        """
        if self.violations:
            raise InadmissibleKnee(self.design, self.violations)
        return self.design


@dataclass(frozen=True)
class Admissibility(Verdict):
    """The result of :func:`check_admissible`: every violated criterion and the margins.

    Attributes:
        geometry: The geometry checked.
        criteria: The thresholds used.
        violations: Every failed criterion (empty when admissible).
        min_angles: Least value over the knee range of each angle of :class:`KneePose`
            (``bar_angle``, ``shin_b_angle``, ``shin_d_angle``, ``thigh_b_angle``,
            ``thigh_d_angle``) [rad], over the angles where the loop closes; NaN when it closes
            nowhere or does not assemble on its branch (then no range check ran).
    """

    geometry: KneeGeometry
    criteria: AdmissibilityCriteria
    violations: tuple[Violation, ...]
    min_angles: Mapping[str, float] = field(default_factory=dict)

    @property
    def design(self) -> KneeGeometry:
        """The geometry checked (what :meth:`require` returns)."""
        return self.geometry


_ANGLE_NAMES = ("bar_angle", "shin_b_angle", "shin_d_angle", "thigh_b_angle", "thigh_d_angle")


def check_admissible(
    geometry: KneeGeometry, criteria: AdmissibilityCriteria | None = None
) -> Admissibility:
    """Whether a four-bar knee is admissible, without any dynamics, and why not.

    The criteria (thresholds in :class:`AdmissibilityCriteria`, with their reasons):

    * ``length``: each of l_a, l_b, l_c, l_d is at least ``min_link_length``;
    * ``box``: each pivot at extension lies in the box ``box_width`` x ``box_height`` centred
      on the knee point K_s;
    * ``assembly``: the pivots are on the declared branch (the sign of (P3 - P2) x (P4 - P1) is
      ``assembly``; zero, parallel bars at extension, fails too);
    * ``range``: the loop closes at every knee angle of ``knee_range`` on that branch;
    * ``bar_angle``: the bars are never within ``min_bar_angle`` of parallel over the range
      (the instantaneous centre at infinity);
    * ``dead_point``: bar b is never within ``min_dead_point_angle`` of the shin's pivot segment
      over the range (the motor's dead point, where d alpha / d theta1 = 0).

    Every criterion is checked and every violation reported (the range checks only when the
    geometry assembles on its branch).

    Args:
        geometry: The knee.
        criteria: Thresholds (default :class:`AdmissibilityCriteria`).

    Returns:
        The result; ``result.admissible``, ``result.reasons``, ``result.require()``.
    """
    if not isinstance(geometry, KneeGeometry):
        raise InvalidInput("geometry", geometry, "a KneeGeometry")
    if criteria is None:
        criteria = AdmissibilityCriteria()
    elif not isinstance(criteria, AdmissibilityCriteria):
        raise InvalidInput("criteria", criteria, "an AdmissibilityCriteria or None")
    out: list[Violation] = []
    for name, value in (
        ("l_a", geometry.l_a),
        ("l_b", geometry.l_b),
        ("l_c", geometry.l_c),
        ("l_d", geometry.l_d),
    ):
        if value < criteria.min_link_length:
            out.append(
                Violation(
                    "length",
                    f"{name} = {value * 1000:.2f} mm is shorter than min_link_length = "
                    f"{criteria.min_link_length * 1000:g} mm",
                    value,
                    criteria.min_link_length,
                    name,
                )
            )
    half = np.array([criteria.box_width, criteria.box_height]) / 2
    for name, p in geometry.pivots.items():
        excess = float(np.max(np.abs(p) - half))
        if excess > 0:
            out.append(
                Violation(
                    "box",
                    f"{name} at ({p[0] * 1000:.1f}, {p[1] * 1000:.1f}) mm lies {excess * 1000:.1f}"
                    f" mm outside the {criteria.box_width * 100:g} x "
                    f"{criteria.box_height * 100:g} cm box centred on the knee point",
                    excess,
                    0.0,
                    name,
                )
            )
    min_angles = dict.fromkeys(_ANGLE_NAMES, math.nan)
    cross = geometry.bar_cross
    if not cross * geometry.assembly > 0:
        branch = "neither (parallel bars)" if geometry.branch == 0 else f"{geometry.branch:+d}"
        out.append(
            Violation(
                "assembly",
                f"does not assemble at full extension on the declared branch "
                f"{geometry.assembly:+d}: the pivots are on branch {branch} "
                f"((P3 - P2) x (P4 - P1) = {cross:.3g} m^2)",
                cross,
                0.0,
                0.0,
            )
        )
        return Admissibility(geometry, criteria, tuple(out), MappingProxyType(min_angles))
    pose = geometry.pose(criteria.flexion)
    if not np.all(pose.closes):
        bad = pose.flexion[~pose.closes]
        out.append(
            Violation(
                "range",
                f"the loop does not close over the knee range: at {bad.size} of "
                f"{pose.flexion.size} flexions, from {bad[0]:.3f} to {bad[-1]:.3f} rad "
                "(the linkage toggles before the knee stop)",
                float(bad.size),
                0.0,
                float(bad[0]),
            )
        )
    if np.any(pose.closes):
        for name in _ANGLE_NAMES:
            min_angles[name] = float(np.min(getattr(pose, name)[pose.closes]))
        for check, angle, option, what in (
            ("bar_angle", "bar_angle", "min_bar_angle", "the bars come within {} of parallel"),
            (
                "dead_point",
                "shin_b_angle",
                "min_dead_point_angle",
                "bar b comes within {} of the shin segment P2-P1 (the motor's dead point)",
            ),
        ):
            limit = getattr(criteria, option)
            values = np.where(pose.closes, getattr(pose, angle), np.inf)
            i = int(np.argmin(values))
            if values[i] < limit:
                text = what.format(f"{math.degrees(values[i]):.1f} deg")
                out.append(
                    Violation(
                        check,
                        f"{text} at flexion {pose.flexion[i]:.3f} rad "
                        f"({option} = {math.degrees(limit):g} deg)",
                        float(values[i]),
                        limit,
                        float(pose.flexion[i]),
                    )
                )
    return Admissibility(geometry, criteria, tuple(out), MappingProxyType(min_angles))
