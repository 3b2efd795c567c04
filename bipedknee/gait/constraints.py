"""The constraint groups of the gait problem, each declared once (seed section IV-B).

A gait is feasible when every margin ``g`` of every group holds: ``g >= 0`` for an inequality,
``g = 0`` for an equality. Each :class:`ConstraintGroup` declares its name, unit, scale (the
normalisation the optimiser and ``max_violation`` divide by) with its reason, kind, the seed's
equation number, the :class:`~bipedknee.gait.options.GaitOptions` fields that are its thresholds,
the scalar settings its compiled formula reads, its number of margins on ``m`` check points, and
a plain NumPy :attr:`~ConstraintGroup.reference` of its margins, computed from the
:class:`StepQuantities` of a step.

Every layer reads this registry: the compiled kernels take from it the order of the groups
(``kernels.layout.Group``), the scalar settings (:data:`SETTINGS`, ``kernels.layout.Setting``,
filled by :func:`settings_of`) and the columns of the quantities at the check points
(:data:`PATH_QUANTITIES`, ``kernels.layout.Dense``); a problem's row of margins, its
:class:`~bipedknee.gait.problem.ConstraintSpec` and the oracle
(:mod:`bipedknee.gait.reference`, which builds :class:`StepQuantities` field by field from
:data:`PATH_QUANTITIES`) follow from :data:`GROUPS`. The numerical guards that both the kernels
and the oracle apply are defined here, once. ``docs/architecture.md`` has the checklist for
adding a group.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np

from ..exceptions import InvalidInput
from .options import CLEARANCE_SPANS, GaitOptions


class ProblemLike(Protocol):
    """What a constraint group reads of its problem (a :class:`~bipedknee.gait.problem.GaitProblem`
    has all of it)."""

    options: GaitOptions
    speed: float  #: walking speed [m/s]
    weight: float  #: m g [N]
    lower: np.ndarray  #: lower stops of theta1..theta4 [rad]
    upper: np.ndarray  #: upper stops of theta1..theta4 [rad]


def _at_points(width: int):
    """A field of :class:`StepQuantities` sampled at the m check points, (m, width) (or (m,)
    for width 1): a block of ``width`` columns of the kernels' ``Dense``."""
    return field(metadata={"width": width})


@dataclass(frozen=True)
class StepQuantities:
    """The quantities of one step that the margins read; path quantities at the m check points.

    The path quantities come first, in the order of the kernels' columns at the check points
    (``kernels.layout.Dense``, :data:`PATH_QUANTITIES`); the oracle interpolates each from its
    node values of the same name.

    Attributes:
        torques: Motor torques Gamma, (m, 4) [N m].
        actuated_velocity: Rates of the actuated angles, (m, 4) [rad/s].
        ground_reaction: Stance-foot reaction (Rx, Rz), eq. (2), (m, 2) [N].
        swing_foot: Swing-foot position (x, z), (m, 2) [m].
        theta: theta1..theta4, (m, 4) [rad].
        f: f(q1) of eq. (15), (m,) [kg m^2].
        sigma_squared: sigma^2(q1) of the periodic orbit, eqs. (20)-(21), (m,) [(kg m^2/s)^2].
        q1_start: q1 just after the impact that starts the step [rad].
        q1_end: q1 just before the impact that ends it [rad].
        post_impact_rate: dq1+ per unit pre-impact rate ``dq1- = -1 rad/s`` (the q1 row of
            ``w``; negative when q1 keeps decreasing after the impact) [1].
        impulse: Impulse (Ix, Iz) on the landing foot, eqs. (4)-(5), (2,) [N s].
        step_length: d [m].
        rear_foot_velocity: Velocity (x, z) of the rear (old stance) foot after the impact [m/s].
        landing_velocity: Velocity (x, z) of the landing foot just before the impact [m/s].
        delta: sigma+ / sigma- of eq. (29) [1].
        speed: d / T [m/s].
    """

    torques: np.ndarray = _at_points(4)
    actuated_velocity: np.ndarray = _at_points(4)
    ground_reaction: np.ndarray = _at_points(2)
    swing_foot: np.ndarray = _at_points(2)
    theta: np.ndarray = _at_points(4)
    f: np.ndarray = _at_points(1)
    sigma_squared: np.ndarray = _at_points(1)
    q1_start: float
    q1_end: float
    post_impact_rate: float
    impulse: np.ndarray
    step_length: float
    rear_foot_velocity: np.ndarray
    landing_velocity: np.ndarray
    delta: float
    speed: float


#: The path quantities of :class:`StepQuantities` and their widths, in the order of the kernels'
#: columns at the check points (``kernels.layout.Dense``).
PATH_QUANTITIES: Mapping[str, int] = {
    f.name: f.metadata["width"] for f in fields(StepQuantities) if "width" in f.metadata
}


# ---------------------------------------------------------------------- numerical guards
# Guards of the formulas, not modelling choices: no feasible gait reaches them. The kernels
# import them from here (their cache key hashes these values, ``kernels._jit.source_key``) and
# the oracle reads them from here.

#: f is floored at this value [kg m^2] in the q1-rate margin, where ``|dq1| >= min_q1_rate`` is
#: written ``sigma^2 >= (min_q1_rate f)^2``: the floor stays positive where f <= 0 (where the
#: f_positive margin fails anyway).
F_FLOOR = 1e-3

#: ``|dq1+|`` below which the post-impact rate margin reads 1e-6 (the slopes of the next step divide
#: by dq1+).
RATE_GUARD = 1e-6

#: Where the periodic orbit does not exist, the margins read finite stand-ins of the q1 rate,
#: ``dq1 = -sqrt(max(sigma^2, SURROGATE_SIGMA2_FLOOR)) / max(f, SURROGATE_F_FLOOR)``; where it
#: exists with sigma^2 and f above these floors, this is eq. (24) itself. f [kg m^2], sigma^2
#: [(kg m^2/s)^2].
SURROGATE_F_FLOOR = 1e-3
SURROGATE_SIGMA2_FLOOR = 1e-6

#: Smallest decrease of q1 over a step for its path to be built [rad]: the cubic virtual
#: constraints divide by ``q1_end - q1_start``; far below ``min_step_angle``.
MIN_Q1_SPAN = 1e-3

#: The guards above by name (what the kernels' cache key hashes).
GUARDS: Mapping[str, float] = {
    "F_FLOOR": F_FLOOR,
    "RATE_GUARD": RATE_GUARD,
    "SURROGATE_F_FLOOR": SURROGATE_F_FLOOR,
    "SURROGATE_SIGMA2_FLOOR": SURROGATE_SIGMA2_FLOOR,
    "MIN_Q1_SPAN": MIN_Q1_SPAN,
}


def clearance_floor(x: np.ndarray, d: float, h: float, start: float = -1.0) -> np.ndarray:
    """Lowest allowed swing-foot height at horizontal positions x, eq. (35) [m].

    The quartic with ``z = 0`` and ``dz/dx = 0`` at both ends of its span, from ``start d`` to the
    landing point ``+d``, and ``z = h`` midway; zero outside. ``start = -1`` (the default span
    ``"-d..d"``) spans the swing foot's travel from the rear foot; ``start = 0`` is the seed's
    eq. (35) over ``0..d`` (see ``GaitOptions.clearance_span``).

    Args:
        x: Horizontal positions of the swing foot [m].
        d: Step length [m].
        h: Clearance at mid-swing [m].
        start: Start of the span in step lengths from the stance foot [-].
    """
    u = (np.asarray(x, dtype=float) - start * d) / ((1.0 - start) * d)  # 0 at start, 1 at landing
    inside = (u > 0.0) & (u < 1.0)
    return np.where(inside, 16.0 * h * u**2 * (1.0 - u) ** 2, 0.0)


def step_angle_margin(q1_start: float, q1_end: float, min_step_angle: float) -> np.ndarray:
    """q1 decreases over the step: ``q1_start - q1_end - min_step_angle`` [rad], (1,).

    The reference of the ``step_angle`` group, and the margin a failed evaluation reports for a
    step over which q1 does not decrease (its path cannot be built).
    """
    return np.array([q1_start - q1_end - min_step_angle])


def _step_angle(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """:func:`step_angle_margin` of the step [rad]."""
    return step_angle_margin(s.q1_start, s.q1_end, p.options.min_step_angle)


def _post_impact_rate(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """``-dq1+ / |dq1-| - min_post_impact_rate`` (``RATE_GUARD`` where dq1+ vanishes) [1]."""
    rate = -s.post_impact_rate if abs(s.post_impact_rate) > RATE_GUARD else RATE_GUARD
    return np.array([rate - p.options.min_post_impact_rate])


def _f_positive(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Eq. (32): ``f(q1) - min_f_q1`` at the check points [kg m^2]."""
    return np.asarray(s.f, dtype=float) - p.options.min_f_q1


def _q1_rate(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Eq. (31) with a floor: ``sigma^2 - (min_q1_rate max(f, F_FLOOR))^2`` [(kg m^2/s)^2]."""
    floor = p.options.min_q1_rate * np.maximum(s.f, F_FLOOR)
    return np.asarray(s.sigma_squared, dtype=float) - floor**2


def _friction(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Eq. (33): ``mu Rz - |Rx|`` at the check points [N]."""
    R = np.asarray(s.ground_reaction, dtype=float)
    return p.options.friction_coefficient * R[:, 1] - np.abs(R[:, 0])


def _impulse_friction(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Eq. (34): ``(mu Iz - Ix, mu Iz + Ix)`` [N s]."""
    mu, (ix, iz) = p.options.friction_coefficient, s.impulse
    return np.array([mu * iz - ix, mu * iz + ix])


def _clearance(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Eq. (35): swing-foot height above the quartic at the inner check points [m]."""
    foot = np.asarray(s.swing_foot, dtype=float)[1:-1]  # both ends are on the ground
    start = CLEARANCE_SPANS[p.options.clearance_span]
    return foot[:, 1] - clearance_floor(foot[:, 0], s.step_length, p.options.clearance, start)


def _rear_foot_liftoff(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Upward rear-foot speed after the impact less ``min_liftoff_speed`` [m/s]."""
    return np.array([s.rear_foot_velocity[1] - p.options.min_liftoff_speed])


def _landing_velocity(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Downward landing-foot speed before the impact less ``min_landing_speed`` [m/s]."""
    return np.array([-s.landing_velocity[1] - p.options.min_landing_speed])


def _joint_limits(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Distance of theta1..theta4 to their nearer stop, point-major (m, 4) raveled [rad]."""
    centre, radius = 0.5 * (p.upper + p.lower), 0.5 * (p.upper - p.lower)
    return (radius - np.abs(np.asarray(s.theta, dtype=float) - centre)).ravel()


def _motor_template(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """Torque left under the template ``stall (1 - |w| / no_load)``, point-major [N m]."""
    motor = p.options.motor
    speed = np.abs(np.asarray(s.actuated_velocity, dtype=float))
    return (motor.max_torque(speed) - np.abs(np.asarray(s.torques, dtype=float))).ravel()


def _max_delta(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """``max_delta - |delta|`` of eq. (29) (-1 where delta is not finite) [1]."""
    bound = p.options.max_delta
    return np.array([bound - abs(s.delta) if np.isfinite(s.delta) else -1.0])


def _speed(s: StepQuantities, p: ProblemLike) -> np.ndarray:
    """``d / T`` less the problem's walking speed [m/s]."""
    return np.array([s.speed - p.speed])


@dataclass(frozen=True)
class Scalar:
    """A scalar setting that a group's compiled formula reads (``settings[Setting.NAME]`` in the
    kernels) and is not an option read as it is.

    Attributes:
        name: Name of the setting (the member of ``kernels.layout.Setting``, upper-cased).
        value: Its value in a problem, ``(problem) -> float``.
    """

    name: str
    value: Callable[[ProblemLike], float]


@dataclass(frozen=True)
class ConstraintGroup:
    """One group of margins ``g >= 0`` (``kind="ineq"``) or ``g = 0`` (``kind="eq"``).

    Attributes:
        name: Group name (the key of the margins everywhere: evaluations, gait files, reports;
            ``kernels.layout.Group.NAME`` in the kernels).
        unit: Unit of the margins.
        scale: Normalisation of the margins [unit]: a number, or a rule of the problem (the weight
            m g for friction, the stall torque for the motor template). The optimiser's
            constraints and the feasibility tolerance (1e-3 by default) are in scales.
        scale_reason: Why this scale.
        kind: ``"ineq"`` or ``"eq"``.
        equation: The seed's equation number, ``""`` for a group the seed states without number
            or that this project added (``doc`` says which).
        doc: What the group expresses.
        thresholds: Names of the :class:`GaitOptions` fields its margins read.
        size: Number of margins on m check points.
        reference: Plain NumPy margins ``(StepQuantities, problem) -> (size,)`` [unit].
        settings: The scalar settings of its compiled formula: an option's name (its value as
            it is) or a :class:`Scalar`; ``None``: each of its ``thresholds``.
        optional: Whether the group is present only when its options are set (``max_delta``
            not None; the motor template while ``motor_constraint`` is not False).
    """

    name: str
    unit: str
    scale: float | Callable[[ProblemLike], float]
    scale_reason: str
    kind: str
    equation: str
    doc: str
    thresholds: tuple[str, ...]
    size: Callable[[int], int]
    reference: Callable[[StepQuantities, ProblemLike], np.ndarray]
    settings: tuple[str | Scalar, ...] | None = None
    optional: bool = False

    def __post_init__(self):
        if self.kind not in ("ineq", "eq"):
            raise InvalidInput("kind", self.kind, "'ineq' or 'eq'")
        if self.settings is None:
            object.__setattr__(self, "settings", tuple(self.thresholds))

    def scale_of(self, problem: ProblemLike) -> float:
        """The scale of the margins in this problem [unit]."""
        return float(self.scale(problem) if callable(self.scale) else self.scale)

    def present(self, options: GaitOptions) -> bool:
        """Whether the group is part of a problem with these options."""
        if not self.optional:
            return True  # an option None or False (motor_constraint) leaves an optional group out
        return all(getattr(options, t) is not None and getattr(options, t) is not False
                   for t in self.thresholds)  # fmt: skip

    def margins(self, quantities: StepQuantities, problem: ProblemLike) -> np.ndarray:
        """The reference margins of a step [unit], checked for their size."""
        out = np.asarray(self.reference(quantities, problem), dtype=float)
        m = len(quantities.f)
        if out.shape != (self.size(m),):
            raise InvalidInput(f"{self.name} margins", out.shape, f"({self.size(m)},)")
        return out


def _one(m: int) -> int:
    return 1


def _points(m: int) -> int:
    return m


def _clearance_start(p: ProblemLike) -> float:
    """Where the quartic of eq. (35) starts [step lengths from the stance foot]."""
    return CLEARANCE_SPANS[p.options.clearance_span]


#: The constraint groups, in the canonical order of the compiled kernel's margins.
GROUPS: tuple[ConstraintGroup, ...] = (
    ConstraintGroup(
        name="step_angle", unit="rad", scale=0.1, kind="ineq", equation="",
        scale_reason="twice min_step_angle; the tolerance 1e-3 of it is 1e-4 rad",
        doc="q1 decreases over the step by at least min_step_angle (seed IV-A: q1 monotonic, "
        "without an equation number)",
        thresholds=("min_step_angle",), size=_one, reference=_step_angle,
    ),
    ConstraintGroup(
        name="post_impact_rate", unit="1", scale=0.1, kind="ineq", equation="",
        scale_reason="twice min_post_impact_rate; the optima of both robots have 1.2-3",
        doc="q1 still decreases after the impact: -dq1+ / |dq1-| >= min_post_impact_rate (added "
        "by this project: the next step's slopes divide by dq1+)",
        thresholds=("min_post_impact_rate",), size=_one, reference=_post_impact_rate,
    ),
    ConstraintGroup(
        name="f_positive", unit="kg m^2", scale=10.0, kind="ineq", equation="32",
        scale_reason="the smallest f along the optima of both robots is 23-46 kg m^2",
        doc="f(q1) >= min_f_q1 > 0 at every check point, eq. (32)",
        thresholds=("min_f_q1",), size=_points, reference=_f_positive,
    ),
    ConstraintGroup(
        name="q1_rate", unit="(kg m^2/s)^2", scale=2500.0, kind="ineq", equation="31",
        scale_reason="the smallest sigma^2 along the optima at 0.6-1.4 m/s is 1500-10000",
        doc="dq1 exists and |dq1| >= min_q1_rate: sigma^2 >= (min_q1_rate f)^2, eq. (31)",
        thresholds=("min_q1_rate",), size=_points, reference=_q1_rate,
    ),
    ConstraintGroup(
        name="friction", unit="N", scale=lambda p: p.weight, kind="ineq", equation="33",
        scale_reason="the weight m g, the order of the normal reaction; 1e-3 of it is 0.65 N",
        doc="stance-foot reaction inside the friction cone, mu Rz - |Rx| >= 0, eq. (33)",
        thresholds=("friction_coefficient",), size=_points, reference=_friction,
    ),
    ConstraintGroup(
        name="impulse_friction", unit="N s", scale=10.0, kind="ineq", equation="34",
        scale_reason="the cone's margins at the optima at 0.6-1.4 m/s are 7-18 N s",
        doc="impact impulse inside the friction cone, mu Iz -+ Ix >= 0, eq. (34)",
        thresholds=("friction_coefficient",), size=lambda m: 2, reference=_impulse_friction,
    ),
    ConstraintGroup(
        name="clearance", unit="m", scale=0.01, kind="ineq", equation="35",
        scale_reason="a third of the default clearance; 1e-3 of it is 10 micrometres",
        doc="swing foot above the quartic of eq. (35) at the inner check points",
        thresholds=("clearance", "clearance_span"), size=lambda m: m - 2, reference=_clearance,
        settings=("clearance", Scalar("clearance_start", _clearance_start)),
    ),
    ConstraintGroup(
        name="rear_foot_liftoff", unit="m/s", scale=0.1, kind="ineq", equation="",
        scale_reason="foot speeds of tenths of m/s; 1e-3 of it is 0.1 mm/s",
        doc="the rear foot leaves the ground after the impact, upward at >= min_liftoff_speed "
        "(added by this project: the impact model puts no impulse on it)",
        thresholds=("min_liftoff_speed",), size=_one, reference=_rear_foot_liftoff,
    ),
    ConstraintGroup(
        name="landing_velocity", unit="m/s", scale=0.1, kind="ineq", equation="",
        scale_reason="foot speeds of tenths of m/s; 1e-3 of it is 0.1 mm/s",
        doc="the swing foot strikes the ground downward at >= min_landing_speed (added by this "
        "project: a transversal impact)",
        thresholds=("min_landing_speed",), size=_one, reference=_landing_velocity,
    ),
    ConstraintGroup(
        name="joint_limits", unit="rad", scale=0.1, kind="ineq", equation="",
        scale_reason="1e-3 of it is 1e-4 rad past a stop",
        doc="theta1..theta4 within their stops (knee stops of the description, hip_range), point "
        "by point (seed IV-B, without an equation number)",
        thresholds=("hip_range",), size=lambda m: 4 * m, reference=_joint_limits,
        settings=(),  # the kernel reads the problem's stops (``limits``)
    ),
    ConstraintGroup(
        name="motor_template", unit="N m", scale=lambda p: p.options.motor.stall_torque,
        scale_reason="the template's own torque; 1e-3 of it is 0.25 N m by default",
        kind="ineq", equation="",
        doc="|Gamma| within the motor's torque-speed template, point by point (seed IV-B, without "
        "an equation number)",
        thresholds=("motor", "motor_constraint"), size=lambda m: 4 * m, reference=_motor_template,
        settings=(
            Scalar("stall_torque", lambda p: p.options.motor.stall_torque),
            Scalar("torque_speed_slope",
                   lambda p: p.options.motor.stall_torque / p.options.motor.no_load_speed),
        ),
        optional=True,
    ),
    ConstraintGroup(
        name="max_delta", unit="1", scale=0.1, kind="ineq", equation="29",
        scale_reason="delta is of order 1; 1e-3 of it is 1e-4",
        doc="|delta| of eq. (29) at most max_delta (added by this project, only when max_delta is "
        "set: the seed reports delta)",
        thresholds=("max_delta",), size=_one, reference=_max_delta, optional=True,
    ),
    ConstraintGroup(
        name="speed", unit="m/s", scale=0.1, kind="eq", equation="",
        scale_reason="1e-3 of it is 0.1 mm/s of the walking speed",
        doc="d / T equals the walking speed (added by this project: the problem's speed)",
        thresholds=(), size=_one, reference=_speed,
        settings=(Scalar("speed", lambda p: p.speed),),
    ),
)  # fmt: skip

#: Group names in :data:`GROUPS` order.
NAMES: tuple[str, ...] = tuple(g.name for g in GROUPS)
_BY_NAME: Mapping[str, ConstraintGroup] = {g.name: g for g in GROUPS}


def _settings_table(groups: Sequence[ConstraintGroup]) -> dict[str, str | Scalar]:
    """Every scalar setting of the groups by name, in their order; a name two groups declare
    must be declared the same way by both."""
    table: dict[str, str | Scalar] = {}
    for g in groups:
        for entry in g.settings:
            name = entry if isinstance(entry, str) else entry.name
            if table.setdefault(name, entry) != entry:
                raise InvalidInput(f"setting {name} of {g.name}", entry, f"{table[name]!r}")
    return table


_SETTINGS = _settings_table(GROUPS)

#: The scalar settings of the compiled formulas, in :data:`GROUPS` order (``kernels.layout
#: .Setting``).
SETTINGS: tuple[str, ...] = tuple(_SETTINGS)


def settings_of(problem: ProblemLike) -> np.ndarray:
    """The ``settings`` vector of the kernels (:data:`SETTINGS` order): each setting's value in
    this problem, 0.0 for a setting of groups the problem does not have (never read)."""
    present = groups_of(problem.options)
    used = {e if isinstance(e, str) else e.name for g in present for e in g.settings}
    values = []
    for name, entry in _SETTINGS.items():
        if name not in used:
            values.append(0.0)
        elif isinstance(entry, str):
            values.append(float(getattr(problem.options, entry)))
        else:
            values.append(float(entry.value(problem)))
    return np.array(values)


def group(name: str) -> ConstraintGroup:
    """The group of a name.

    Raises:
        InvalidInput: No group has this name.
    """
    if name not in _BY_NAME:
        raise InvalidInput("constraint group", name, f"one of {', '.join(NAMES)}")
    return _BY_NAME[name]


def groups_of(options: GaitOptions) -> tuple[ConstraintGroup, ...]:
    """The groups of a problem with these options, in :data:`GROUPS` order."""
    return tuple(g for g in GROUPS if g.present(options))


@dataclass(frozen=True)
class Layout:
    """Where each group's margins sit in a problem's row of margins: inequalities first, then
    equalities (the optimiser's two vectors are slices of one row).

    Attributes:
        entries: ``(group, start, stop)`` in row order.
        inequalities: Number of inequality margins (the equalities start there).
        points: Number of check points m.
    """

    entries: tuple[tuple[ConstraintGroup, int, int], ...]
    inequalities: int
    points: int

    @property
    def size(self) -> int:
        """Number of margins of the row."""
        return self.entries[-1][2] if self.entries else 0

    @property
    def names(self) -> tuple[str, ...]:
        """Group names in row order."""
        return tuple(g.name for g, _, _ in self.entries)

    def slices(self) -> dict[str, slice]:
        """The slice of the row holding each group's margins."""
        return {g.name: slice(start, stop) for g, start, stop in self.entries}

    def offsets(self, order: Sequence[str] = NAMES) -> np.ndarray:
        """Start of each group of ``order`` in the row, -1 for a group the problem lacks (the
        compiled kernel's offsets), (len(order),) int64."""
        starts = {g.name: start for g, start, _ in self.entries}
        return np.array([starts.get(name, -1) for name in order], dtype=np.int64)

    def scales(self, problem: ProblemLike) -> np.ndarray:
        """The scale of every margin of the row, (size,)."""
        return np.repeat(
            [g.scale_of(problem) for g, _, _ in self.entries],
            [stop - start for _, start, stop in self.entries],
        ).astype(float)

    def split(self, row: np.ndarray) -> dict[str, np.ndarray]:
        """A row of margins as ``{group name: its margins}`` (views)."""
        return {g.name: row[start:stop] for g, start, stop in self.entries}


def layout(options: GaitOptions, points: int) -> Layout:
    """The row layout of a problem with these options on ``points`` check points."""
    present = groups_of(options)
    ordered = [g for g in present if g.kind == "ineq"] + [g for g in present if g.kind == "eq"]
    entries, start = [], 0
    for g in ordered:
        entries.append((g, start, start + g.size(points)))
        start += g.size(points)
    inequalities = sum(stop - begin for g, begin, stop in entries if g.kind == "ineq")
    return Layout(tuple(entries), inequalities, points)


def sizes(options: GaitOptions, points: int) -> dict[str, int]:
    """Number of margins of each group of a problem on ``points`` check points."""
    return {g.name: g.size(points) for g in groups_of(options)}


def reference_margins(quantities: StepQuantities, problem: ProblemLike) -> dict[str, np.ndarray]:
    """Every group's margins of a step by the plain NumPy references [each group's unit]."""
    return {g.name: g.margins(quantities, problem) for g in groups_of(problem.options)}


def max_violation(scaled_inequalities, scaled_equalities) -> float:
    """Largest normalised violation of a row: ``max(0, -min(inequalities), max|equalities|)``.

    NaN when a margin is not finite (a row with a NaN is not a feasible gait).
    """
    ineq = np.asarray(scaled_inequalities, dtype=float)
    eq = np.asarray(scaled_equalities, dtype=float)
    if not (np.isfinite(ineq).all() and np.isfinite(eq).all()):
        return float("nan")
    return float(max(0.0, -ineq.min(initial=0.0), np.abs(eq).max(initial=0.0)))


def is_feasible(scaled_inequalities, scaled_equalities, tolerance: float) -> bool:
    """Whether a row of normalised margins is a feasible gait: every margin finite, every
    inequality ``>= -tolerance`` and every equality within ``tolerance`` of 0.

    This is the one definition of "feasible" (the optimiser's, the output grid's, a gait's).
    """
    violation = max_violation(scaled_inequalities, scaled_equalities)
    return bool(violation <= tolerance)  # False for NaN
