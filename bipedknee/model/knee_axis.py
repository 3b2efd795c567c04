"""Single-axis knees moved in the sagittal plane, their mass law and their design box.

A single-axis knee is one revolute axis, placed relative to the nominal knee point K_s of the
straight leg (``shin_length`` = 0.501 m above the foot, ``thigh_length`` = 0.497 m below the hip;
x forward, z up) by :class:`KneeAxis`. ``robots/revolute.urdf.xacro`` takes the offsets as
``knee_axis_x``, ``knee_axis_z``: the thigh reaches from the hip to the axis and the shin from
the axis to the foot, while the shin's ``knee_point`` frame stays at K_s and the foot stays
``shin_length`` below it, so the straight leg keeps its 0.998 m and the hip its height. The
seed's coordinates keep their meaning: the knee angle ``theta1 = q1 - q2`` (shin minus thigh)
is the axis's joint angle, the knee stops bound it, and every link angle is still that of the
segment's line through K_s (the foot-K_s line of the shin, the K_s-hip line of the thigh),
which stay collinear at ``theta1 = 0``.

:class:`AxisMassLaw` gives the segments' masses, centres of mass and inertias of a moved axis
(beside the four-bar's :class:`~bipedknee.model.knee_geometry.MassLaw`): by default each segment
keeps the seed's, only the joint moves. :func:`check_admissible` tells whether an axis is a
design of the box, with reasons, like the four-bar's
:func:`~bipedknee.model.knee_admissibility.check_admissible`. :func:`fourbar_icr_range` computes
the default box, :data:`DEFAULT_AXIS_BOX`: where the instantaneous centre of rotation of the
admissible four-bars of the four-bar search's own pivot box lies at extension, with a margin, so
that the single axis may sit wherever the four-bar's centre does.

One concept, the single-axis knee as a design (its axis, mass law, admissibility and box), in one
module of about 650 lines: the default box is an :class:`AxisBox` that :func:`check_admissible`
uses, so the box cannot leave without an import cycle.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validation import as_finite
from ..exceptions import InvalidInput
from .description import check_arguments, resolve_source
from .knee_admissibility import AdmissibilityCriteria, Verdict, Violation
from .knee_admissibility import check_admissible as check_fourbar
from .knee_geometry import SEED_LENGTHS, KneeGeometry

#: The xacro arguments of ``revolute.urdf.xacro`` that place the axis, relative to K_s [m].
AXIS_ARGUMENTS = ("knee_axis_x", "knee_axis_z")

#: The xacro arguments of ``revolute.urdf.xacro`` that a mass law sets (masses [kg], centres of
#: mass from the hip and from K_s [m], inertias about the centres of mass [kg m^2]).
SEGMENT_ARGUMENTS = (
    "thigh_mass",
    "thigh_com",
    "thigh_inertia",
    "shin_mass",
    "shin_com",
    "shin_inertia",
)


@dataclass(frozen=True)
class Segment:
    """One segment of the single-axis robot's leg (seed section II).

    Attributes:
        mass: Mass [kg].
        length: Length along the straight leg between its joints [m].
        com: Distance of the centre of mass from the segment's fixed end, down the leg [m]: from
            the hip for the thigh, from the knee point K_s for the shin (the seed's s2 and s1).
        inertia: Moment of inertia about the centre of mass, around y [kg m^2].
    """

    mass: float
    length: float
    com: float
    inertia: float

    @property
    def density(self) -> float:
        """The segment's mean linear density, mass / length [kg/m]."""
        return self.mass / self.length


#: The single-axis robot's thigh (hip to K_s; m2 = 8.1 kg, l2 = 0.497 m, s2 = 0.215 m,
#: I2 = 0.145 kg m^2) and shin (K_s to the foot; m1 = 3.48 kg, l1 = 0.501 m, s1 = 0.215 m,
#: I1 = 0.058 kg m^2), seed section II and ``robots/common.xacro``.
SEED_THIGH = Segment(mass=8.1, length=0.497, com=0.215, inertia=0.145)
SEED_SHIN = Segment(mass=3.48, length=0.501, com=0.215, inertia=0.058)

#: Total mass of the seed's robots [kg] (both of them, every four-bar design).
SEED_TOTAL_MASS = 66.51

#: Least length of the thigh (hip to axis) and of the shin (axis to foot) along the straight leg
#: [m]: half the seed's segments. The default mass law keeps each segment's mass, centre of mass
#: and inertia, which describe a link about as long as the seed's; a link shorter than half of
#: that would carry a body much longer than itself.
MIN_SEGMENT_LENGTH = 0.25

#: Margin added on every side of the four-bars' centres of rotation to make the default box [m]:
#: 1 cm, the four-bar's least link length (``AdmissibilityCriteria.min_link_length``). The extremes
#: are those of a finite sample; a design just beyond them is as admissible.
AXIS_BOX_MARGIN = 0.01

#: Sobol points of the four-bar search's pivot box drawn to find the centres' extremes:
#: 2^16, 128 times the search's own exploration (512), since the extremes keep growing with the
#: sample (the lowest centre is 52, 144 and 158 mm below K_s in 512, 16384 and 65536 points; the
#: rearmost 41, 99 and 159 mm behind it): a smaller sample left centres of other draws of 1024
#: points outside its box.
ICR_SAMPLE_DESIGNS = 65536

#: Seed of that scrambled Sobol sequence (the four-bar search's default seed).
ICR_SAMPLE_SEED = 1


# ---------------------------------------------------------------------------- mass law
#: The mass laws of :class:`AxisMassLaw`.
MASS_RULES = ("keep", "length")


@dataclass(frozen=True)
class AxisMassLaw:
    """Masses, centres of mass and inertias of the segments of a single-axis knee's leg.

    Beside the four-bar's :class:`~bipedknee.model.knee_geometry.MassLaw` (bars by length, thigh
    + bars 8.1 kg, which keeps every four-bar robot at 66.51 kg), two rules:

    * ``"keep"`` (the default): each segment keeps the seed's mass, its centre of mass in the
      standing leg (the thigh's 0.215 m below the hip, the shin's 0.215 m below K_s) and its
      inertia about it; only the joint moves. The robot weighs 66.51 kg and stands as tall as
      the seed's whatever the axis: the axis sits on a bracket of the same segments.
    * ``"length"``: the masses and inertias follow the segment lengths along the straight leg.
      The thigh becomes ``L2 = 0.497 - z`` long (hip to axis) and the shin ``L1 = 0.501 + z``
      (axis to foot) for an axis ``z`` above K_s, and each segment is the seed's stretched
      uniformly along its length by ``k = L / L_seed``, keeping its linear density: every mass
      element ``dm`` at distance ``s`` from the segment's upper joint goes to ``k s`` with mass
      ``k dm``. So the mass becomes ``k m`` (the seed's mean densities 8.1 / 0.497 = 16.30 kg/m and
      3.48 / 0.501 = 6.95 kg/m kept), the centre of mass stays at the same fraction of the
      segment (``k s2`` below the hip, ``k s1`` below the axis) and the inertia about it becomes
      ``k^3 I``, as a uniform rod's ``m L^2 / 12`` would. A fore-aft offset moves the joint on a
      bracket that adds no mass and no length. The total mass changes by
      ``2 z (6.95 - 16.30)`` kg (an axis 5 cm down adds 0.94 kg).

    Attributes:
        rule: ``"keep"`` or ``"length"``.
    """

    rule: str = "keep"

    def __post_init__(self) -> None:
        if self.rule not in MASS_RULES:
            raise InvalidInput("rule", self.rule, f"one of {', '.join(map(repr, MASS_RULES))}")

    def segments(self, axis: KneeAxis) -> tuple[Segment, Segment]:
        """The thigh and the shin of a leg with this axis: lengths hip to axis and axis to foot
        [m], centres of mass from the hip and from K_s [m], masses [kg], inertias [kg m^2].

        Raises:
            InvalidInput: ``axis`` is not a :class:`KneeAxis`.
        """
        if not isinstance(axis, KneeAxis):
            raise InvalidInput("axis", axis, "a KneeAxis")
        thigh_length, shin_length = axis.thigh_length, axis.shin_length
        if self.rule == "keep":
            return (
                Segment(SEED_THIGH.mass, thigh_length, SEED_THIGH.com, SEED_THIGH.inertia),
                Segment(SEED_SHIN.mass, shin_length, SEED_SHIN.com, SEED_SHIN.inertia),
            )
        thigh = _stretched(SEED_THIGH, thigh_length)
        shin = _stretched(SEED_SHIN, shin_length)
        # the shin's centre of mass is stored from K_s, which lies z below the axis
        shin = Segment(shin.mass, shin.length, shin.com - axis.z, shin.inertia)
        return thigh, shin

    def arguments(self, axis: KneeAxis) -> dict[str, float]:
        """The xacro arguments of the segments (:data:`SEGMENT_ARGUMENTS`) for this axis; none
        for ``"keep"``, whose values are the xacro file's defaults.

        Raises:
            InvalidInput: The axis leaves no thigh or no shin (a segment of length <= 0).
        """
        if not isinstance(axis, KneeAxis):
            raise InvalidInput("axis", axis, "a KneeAxis")
        if not (axis.thigh_length > 0 and axis.shin_length > 0):
            raise InvalidInput(
                "axis",
                axis,
                f"an axis between the hip and the foot (thigh {axis.thigh_length:.4g} m, shin "
                f"{axis.shin_length:.4g} m)",
            )
        if self.rule == "keep":
            return {}
        thigh, shin = self.segments(axis)
        return {
            "thigh_mass": thigh.mass,
            "thigh_com": thigh.com,
            "thigh_inertia": thigh.inertia,
            "shin_mass": shin.mass,
            "shin_com": shin.com,
            "shin_inertia": shin.inertia,
        }


def _stretched(segment: Segment, length: float) -> Segment:
    """A segment stretched uniformly to ``length`` [m] at its linear density: mass ``k m``,
    centre of mass ``k s`` from its upper joint, inertia ``k^3 I`` (k = length / seed length)."""
    k = length / segment.length
    return Segment(
        mass=k * segment.mass, length=length, com=k * segment.com, inertia=k**3 * segment.inertia
    )


#: The default mass law: each segment keeps the seed's mass, centre of mass and inertia.
KEEP_SEGMENTS = AxisMassLaw("keep")

#: Masses and inertias following the segment lengths (each segment stretched at its density).
LENGTH_SCALED = AxisMassLaw("length")


# ---------------------------------------------------------------------------- the axis
@dataclass(frozen=True)
class KneeAxis:
    """A single-axis knee: where its axis is relative to the knee point K_s, leg straight.

    Attributes:
        x: Forward offset of the axis from K_s [m] (``knee_axis_x``).
        z: Upward offset of the axis from K_s [m] (``knee_axis_z``; negative: down the shin).
    """

    x: float = 0.0
    z: float = 0.0

    #: The structure's name in messages (``InadmissibleKnee``).
    structure = "single-axis"

    def __post_init__(self) -> None:
        for name in ("x", "z"):
            object.__setattr__(
                self, name, as_finite(getattr(self, name), name, "a finite offset [m]")
            )

    @property
    def point(self) -> np.ndarray:
        """The axis (x, z) relative to K_s [m]."""
        return np.array([self.x, self.z])

    @property
    def thigh_length(self) -> float:
        """Hip to axis along the straight leg [m]: 0.497 - z."""
        return SEED_THIGH.length - self.z

    @property
    def shin_length(self) -> float:
        """Axis to foot along the straight leg [m]: 0.501 + z."""
        return SEED_SHIN.length + self.z

    def xacro_arguments(self, mass_law: AxisMassLaw = KEEP_SEGMENTS) -> dict[str, float]:
        """Arguments of ``revolute.urdf.xacro`` that build this knee.

        Args:
            mass_law: The segments' masses (default :data:`KEEP_SEGMENTS`: the seed's, none
                added; :data:`LENGTH_SCALED` adds :data:`SEGMENT_ARGUMENTS`).

        Returns:
            ``knee_axis_x``, ``knee_axis_z`` [m] and the mass law's arguments.
        """
        if not isinstance(mass_law, AxisMassLaw):
            raise InvalidInput("mass_law", mass_law, "an AxisMassLaw")
        return {"knee_axis_x": self.x, "knee_axis_z": self.z, **mass_law.arguments(self)}

    @classmethod
    def from_xacro_arguments(cls, arguments: Mapping[str, Any]) -> KneeAxis:
        """The axis that ``revolute.urdf.xacro`` builds from these arguments (the others, masses
        and stops, are checked and do not enter the axis).

        Raises:
            UnknownParameter: An argument the xacro file does not declare.
            InvalidInput: A value of the wrong type.
        """
        if not isinstance(arguments, Mapping):
            raise InvalidInput("arguments", arguments, "a mapping of revolute.urdf.xacro arguments")
        name, path = resolve_source("revolute")
        values = check_arguments(name, path, arguments)
        return cls(values.get("knee_axis_x", 0.0), values.get("knee_axis_z", 0.0))

    @classmethod
    def from_biped(cls, biped: Any, side: str = "left") -> KneeAxis:
        """The axis of a loaded single-axis robot, read from its model: the knee joint relative
        to the knee point, in the shin frame, leg straight."""
        import pinocchio as pin

        from .biped import Biped

        if not isinstance(biped, Biped):
            raise InvalidInput("biped", biped, "a Biped (see bipedknee.load_biped)")
        if side not in ("left", "right"):
            raise InvalidInput("side", side, "'left' or 'right'")
        if biped.is_closed_loop:
            raise InvalidInput("biped", biped.name, "a robot with single-axis knees")
        data = biped.model.createData()
        pin.framesForwardKinematics(biped.model, data, biped.state(np.zeros(5)).x)
        knee = data.oMf[biped.frame_id(f"{side}_knee_point")]
        joint = biped.model.getJointId(biped.description.legs[side].knee_actuator)
        offset = knee.rotation.T @ (data.oMi[joint].translation - knee.translation)
        return cls(float(offset[0]), float(offset[2]))

    def load_biped(self, mass_law: AxisMassLaw = KEEP_SEGMENTS, **arguments: Any) -> Any:
        """The single-axis robot with this knee: ``load_biped("revolute", **xacro_arguments)``.

        Args:
            mass_law: As in :meth:`xacro_arguments`.
            arguments: Other xacro arguments (``knee_lower``...); none of those the axis and
                its mass law set.

        Raises:
            InvalidInput: An argument the axis or its mass law already sets.
        """
        from .biped import load_biped

        own = self.xacro_arguments(mass_law)
        clash = sorted(set(own) & set(arguments))
        if clash:
            raise InvalidInput(
                ", ".join(clash),
                {k: arguments[k] for k in clash},
                "arguments the axis and its mass law do not set",
            )
        return load_biped("revolute", **own, **arguments)

    def check(self, box: AxisBox | None = None) -> AxisAdmissibility:
        """:func:`check_admissible` of this axis."""
        return check_admissible(self, box)


# ---------------------------------------------------------------------------- admissibility
@dataclass(frozen=True)
class AxisBox:
    """Where a single-axis knee's axis may sit, relative to K_s with the leg straight.

    Attributes:
        x_range: Least and largest forward offset (lower, upper) [m].
        z_range: Least and largest upward offset (lower, upper) [m].
        min_segment_length: Least thigh (hip to axis) and shin (axis to foot) [m]
            (:data:`MIN_SEGMENT_LENGTH`, with its reason).
    """

    x_range: tuple[float, float]
    z_range: tuple[float, float]
    min_segment_length: float = MIN_SEGMENT_LENGTH

    def __post_init__(self) -> None:
        for name in ("x_range", "z_range"):
            value = getattr(self, name)
            try:
                lower, upper = (float(v) for v in value)
            except (TypeError, ValueError):
                raise InvalidInput(name, value, "(lower, upper) [m]") from None
            if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
                raise InvalidInput(name, value, "finite (lower, upper) with lower < upper [m]")
            object.__setattr__(self, name, (lower, upper))
        length = as_finite(self.min_segment_length, "min_segment_length", "a length [m]")
        if not 0 < length < SEED_SHIN.length:
            raise InvalidInput(
                "min_segment_length", length, f"a length in (0, {SEED_SHIN.length}) [m]"
            )
        object.__setattr__(self, "min_segment_length", length)

    @property
    def width(self) -> float:
        """Fore-aft size [m]."""
        return self.x_range[1] - self.x_range[0]

    @property
    def height(self) -> float:
        """Vertical size [m]."""
        return self.z_range[1] - self.z_range[0]

    def axis(self, unit: Any) -> KneeAxis:
        """The axis of a point (u_x, u_z) of the unit square (0 the lower edge, 1 the upper)."""
        try:
            u = np.asarray(unit, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput("unit", unit, "a point (u_x, u_z) of [0, 1]^2") from None
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            raise InvalidInput("unit", unit, "a point (u_x, u_z) of two finite numbers")
        (x0, x1), (z0, z1) = self.x_range, self.z_range
        return KneeAxis(x0 + u[0] * (x1 - x0), z0 + u[1] * (z1 - z0))

    def unit(self, axis: KneeAxis) -> np.ndarray:
        """The point of the unit square of an axis (outside [0, 1] when outside the box)."""
        if not isinstance(axis, KneeAxis):
            raise InvalidInput("axis", axis, "a KneeAxis")
        (x0, x1), (z0, z1) = self.x_range, self.z_range
        return np.array([(axis.x - x0) / (x1 - x0), (axis.z - z0) / (z1 - z0)])


@dataclass(frozen=True)
class AxisAdmissibility(Verdict):
    """The result of :func:`check_admissible` for a single axis.

    Attributes:
        axis: The axis checked.
        box: The box it was checked against.
        violations: Every failed criterion
            (:class:`~bipedknee.model.knee_admissibility.Violation`; empty when admissible).
    """

    axis: KneeAxis
    box: AxisBox
    violations: tuple[Violation, ...]

    @property
    def design(self) -> KneeAxis:
        """The axis checked (what :meth:`require` returns)."""
        return self.axis


def check_admissible(axis: KneeAxis, box: AxisBox | None = None) -> AxisAdmissibility:
    """Whether a single-axis knee is admissible, without any dynamics, and why not.

    The criteria, where they apply as for the four-bar
    (:func:`~bipedknee.model.knee_admissibility.check_admissible`):

    * ``box``: the axis lies in the box (both offsets within their ranges);
    * ``segment``: the leg is valid at extension: the thigh (hip to axis) and the shin (axis to
      foot) are each at least ``box.min_segment_length`` long along the straight leg (then both
      mass laws give every segment a positive mass and inertia).

    A single axis has no assembly, toggle or transmission to check: it turns freely over any
    knee range.

    Args:
        axis: The knee.
        box: The box (default :data:`DEFAULT_AXIS_BOX`).

    Returns:
        The result; ``result.admissible``, ``result.reasons``, ``result.require()``.
    """
    if not isinstance(axis, KneeAxis):
        raise InvalidInput("axis", axis, "a KneeAxis")
    if box is None:
        box = DEFAULT_AXIS_BOX
    elif not isinstance(box, AxisBox):
        raise InvalidInput("box", box, "an AxisBox or None")
    out: list[Violation] = []
    for name, value, (lower, upper) in (
        ("knee_axis_x", axis.x, box.x_range),
        ("knee_axis_z", axis.z, box.z_range),
    ):
        excess = max(lower - value, value - upper)
        if excess > 0:
            out.append(
                Violation(
                    "box",
                    f"{name} = {value * 1000:.1f} mm lies {excess * 1000:.1f} mm outside the box's "
                    f"[{lower * 1000:.1f}, {upper * 1000:.1f}] mm",
                    excess,
                    0.0,
                    name,
                )
            )
    for name, value in (("thigh", axis.thigh_length), ("shin", axis.shin_length)):
        if not value >= box.min_segment_length:
            out.append(
                Violation(
                    "segment",
                    f"the {name} is {value * 1000:.1f} mm long along the straight leg, shorter "
                    f"than min_segment_length = {box.min_segment_length * 1000:g} mm",
                    value,
                    box.min_segment_length,
                    name,
                )
            )
    return AxisAdmissibility(axis, box, tuple(out))


# ---------------------------------------------------------------------------- default box
@dataclass(frozen=True)
class IcrRange:
    """Where the admissible four-bars of a pivot box have their centre of rotation at extension,
    and the single-axis box that covers it (:func:`fourbar_icr_range`).

    Attributes:
        criteria: The four-bars' admissibility criteria (their box is the pivot box).
        designs: Sobol points drawn in the pivot box.
        seed: Seed of the scrambled Sobol sequence.
        admissible: How many of them are admissible.
        x_range: Least and largest forward position of their centres, relative to K_s [m].
        z_range: Least and largest height of their centres above K_s [m].
        extremes: The four-bars at those extremes, by name (``"lowest"``, ``"highest"``,
            ``"rearmost"``, ``"foremost"``).
        margin: Added on every side to make :attr:`box` [m].
        box: The single-axis box: the ranges widened by the margin.
    """

    criteria: AdmissibilityCriteria
    designs: int
    seed: int
    admissible: int
    x_range: tuple[float, float]
    z_range: tuple[float, float]
    extremes: Mapping[str, KneeGeometry]
    margin: float
    box: AxisBox

    def summary(self) -> str:
        """The extremes and the box, in words [mm]."""
        c = self.criteria
        (x0, x1), (z0, z1) = self.x_range, self.z_range
        (bx0, bx1), (bz0, bz1) = self.box.x_range, self.box.z_range
        return (
            f"{self.admissible} admissible four-bars of {self.designs} Sobol points (seed "
            f"{self.seed}) in the {c.box_width * 100:g} x {c.box_height * 100:g} cm pivot box: "
            f"centre of rotation at extension from {z0 * 1000:.1f} to {z1 * 1000:.1f} mm above "
            f"K_s and from {x0 * 1000:.1f} to {x1 * 1000:.1f} mm forward of it; with a "
            f"{self.margin * 1000:g} mm margin the single-axis box is x in [{bx0 * 1000:.1f}, "
            f"{bx1 * 1000:.1f}] mm, z in [{bz0 * 1000:.1f}, {bz1 * 1000:.1f}] mm"
        )


#: Most Sobol points :func:`fourbar_sample` draws (each costs about 1.5 ms to check).
MAX_ICR_DESIGNS = 1 << 20


def fourbar_sample(
    criteria: AdmissibilityCriteria | None = None,
    designs: int = ICR_SAMPLE_DESIGNS,
    seed: int = ICR_SAMPLE_SEED,
    l_e: float = SEED_LENGTHS["l_e"],
) -> list[KneeGeometry]:
    """The four-bars the four-bar search draws: scrambled Sobol points of [0, 1]^8 mapped to the
    pivots P1..P4 (x then z each) in the criteria's box centred on K_s, each on the branch its
    pivots are on (+1 where the bars are parallel), as
    :meth:`bipedknee.study.design.DesignSpace.geometry` (``tests/model/test_knee_axis.py`` holds
    the two equal).

    Args:
        criteria: The four-bar criteria whose box is drawn (default ``AdmissibilityCriteria()``).
        designs: Sobol points [-], 1 to :data:`MAX_ICR_DESIGNS`.
        seed: Seed of the scrambled sequence.
        l_e: K_s to K_t at extension [m].

    Returns:
        Every drawn four-bar, admissible or not, in the order drawn.
    """
    criteria = _criteria(criteria)
    if (
        isinstance(designs, bool)
        or not isinstance(designs, (int, np.integer))
        or not 1 <= designs <= MAX_ICR_DESIGNS
    ):
        raise InvalidInput("designs", designs, f"an integer in [1, {MAX_ICR_DESIGNS}]")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInput("seed", seed, "a non-negative integer")
    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a budget not a power of two
        points = qmc.Sobol(8, scramble=True, seed=int(seed)).random(int(designs))
    half = np.array([criteria.box_width, criteria.box_height]) / 2
    pivots = (2 * points.reshape(-1, 4, 2) - 1) * half
    b, d = pivots[:, 2] - pivots[:, 1], pivots[:, 3] - pivots[:, 0]
    branch = np.sign(b[:, 0] * d[:, 1] - b[:, 1] * d[:, 0])  # KneeGeometry.branch, at once
    return [
        KneeGeometry(*p, l_e=l_e, assembly=int(s) or 1) for p, s in zip(pivots, branch, strict=True)
    ]


def icr_at_extension(geometry: KneeGeometry) -> np.ndarray:
    """A four-bar's instantaneous centre of rotation at extension, (x, z) relative to K_s [m]:
    :func:`~bipedknee.model.knee_descriptors.knee_descriptors`'s ``icr_at_extension``, without
    the robot that function also loads for the hip inertia."""
    if not isinstance(geometry, KneeGeometry):
        raise InvalidInput("geometry", geometry, "a KneeGeometry")
    return geometry.pose(0.0).icr[0]


def fourbar_icr_range(
    criteria: AdmissibilityCriteria | None = None,
    designs: int = ICR_SAMPLE_DESIGNS,
    seed: int = ICR_SAMPLE_SEED,
    margin: float = AXIS_BOX_MARGIN,
    min_segment_length: float = MIN_SEGMENT_LENGTH,
) -> IcrRange:
    """Where the admissible four-bars of the four-bar search's pivot box have their centre of
    rotation at extension, and the single-axis box that covers it with a margin.

    The four-bars of :func:`fourbar_sample`, each checked by the four-bar's
    :func:`~bipedknee.model.knee_admissibility.check_admissible`; the centre of every admissible
    one from :func:`icr_at_extension`. ``print(fourbar_icr_range().summary())`` prints the
    numbers behind :data:`DEFAULT_AXIS_BOX` (about 1 ms per point: 65536 points took 130 s on a
    loaded core).

    Args:
        criteria: The four-bars' criteria (default ``AdmissibilityCriteria()``, the search's).
        designs: Sobol points drawn (default :data:`ICR_SAMPLE_DESIGNS`).
        seed: Their seed (default :data:`ICR_SAMPLE_SEED`).
        margin: Added on every side [m] (default :data:`AXIS_BOX_MARGIN`), non-negative.
        min_segment_length: The box's least segment [m] (:data:`MIN_SEGMENT_LENGTH`).

    Raises:
        InvalidInput: A bad argument, or no admissible four-bar in the sample.
    """
    criteria = _criteria(criteria)
    margin = as_finite(margin, "margin", "a non-negative length [m]")
    if not 0 <= margin < 1:
        raise InvalidInput("margin", margin, "a non-negative length below 1 m")
    centres, kept = [], []
    for geometry in fourbar_sample(criteria, designs, seed):
        if check_fourbar(geometry, criteria).admissible:
            centres.append(icr_at_extension(geometry))
            kept.append(geometry)
    if not centres:
        raise InvalidInput("designs", designs, "a sample with at least one admissible four-bar")
    icr = np.array(centres)
    low, high = icr.min(axis=0), icr.max(axis=0)
    extremes = {
        "lowest": kept[int(np.argmin(icr[:, 1]))],
        "highest": kept[int(np.argmax(icr[:, 1]))],
        "rearmost": kept[int(np.argmin(icr[:, 0]))],
        "foremost": kept[int(np.argmax(icr[:, 0]))],
    }
    box = AxisBox(
        x_range=(float(low[0] - margin), float(high[0] + margin)),
        z_range=(float(low[1] - margin), float(high[1] + margin)),
        min_segment_length=min_segment_length,
    )
    return IcrRange(
        criteria=criteria,
        designs=int(designs),
        seed=int(seed),
        admissible=len(centres),
        x_range=(float(low[0]), float(high[0])),
        z_range=(float(low[1]), float(high[1])),
        extremes=MappingProxyType(extremes),
        margin=margin,
        box=box,
    )


def _criteria(criteria: AdmissibilityCriteria | None) -> AdmissibilityCriteria:
    if criteria is None:
        return AdmissibilityCriteria()
    if not isinstance(criteria, AdmissibilityCriteria):
        raise InvalidInput("criteria", criteria, "an AdmissibilityCriteria or None")
    return criteria


#: The centres' extremes of ``fourbar_icr_range()`` on its defaults (65536 Sobol points, seed 1,
#: the search's 8 x 12 cm pivot box and criteria; 10815 admissible) [m]: x from -158.79 to
#: 166.90 mm, z from -157.70 to 150.51 mm relative to K_s, rounded outwards to 0.1 mm.
#: ``tests/model/test_knee_axis.py`` recomputes them.
DEFAULT_ICR_X_RANGE = (-0.1588, 0.1669)
DEFAULT_ICR_Z_RANGE = (-0.1578, 0.1506)

#: The default single-axis box: :data:`DEFAULT_ICR_X_RANGE` and :data:`DEFAULT_ICR_Z_RANGE`
#: widened by :data:`AXIS_BOX_MARGIN` on every side (x in [-168.8, 176.9] mm, z in
#: [-167.8, 160.6] mm relative to K_s: a 34.6 x 32.8 cm box).
DEFAULT_AXIS_BOX = AxisBox(
    x_range=(DEFAULT_ICR_X_RANGE[0] - AXIS_BOX_MARGIN, DEFAULT_ICR_X_RANGE[1] + AXIS_BOX_MARGIN),
    z_range=(DEFAULT_ICR_Z_RANGE[0] - AXIS_BOX_MARGIN, DEFAULT_ICR_Z_RANGE[1] + AXIS_BOX_MARGIN),
)
