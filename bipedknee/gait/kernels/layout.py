"""Named layout of the kernels' inputs and outputs: every column a kernel reads or writes by name.

The kernels exchange plain float and integer arrays with Python (a tuple or a named tuple costs a
slow type check at every call); these integer enumerations name their columns. Numba reads an
``IntEnum`` member as a compile-time constant, so ``settings[Setting.CLEARANCE]`` costs what
``settings[5]`` costs. Each enumeration is generated here from a list of names (and widths), in
one place:

* :class:`Group`: the constraint groups, in the order of the registry; ``offsets[Group.X]`` is
  where the margins of group X start in a problem's row of margins (-1: a group the problem does
  not have);
* :class:`Setting`: the scalar settings the margins read, from the registry;
* :class:`Dense`: the quantities at the check points, the registry's path quantities;
* :class:`NodeScalar`, :class:`NodeVector`, :class:`StepValue`, :class:`End`,
  :class:`ImpactRow`, :class:`PathColumn`: the columns of the kernels' outputs (first column of
  each named block, and ``WIDTH``);
* :class:`Status` and :class:`Flag`: what each step reports of its own evaluation.

This module is hashed with the kernels, and the members of its enumerations and the registry's
guards with it (:func:`bipedknee.gait.kernels._jit.source_key`): a change of any index or guard
recompiles them.
"""

from __future__ import annotations

from enum import IntEnum

from .. import constraints
from ..constraints import NAMES, PATH_QUANTITIES
from ..options import MAX_BEZIER_DEGREE

#: The constraint groups written by :func:`~bipedknee.gait.kernels.step_margins`, in the order
#: of the registry (:data:`bipedknee.gait.constraints.NAMES`).
MARGIN_GROUPS = NAMES


def _enum(name: str, names) -> type[IntEnum]:
    """An IntEnum of consecutive columns ``NAME = i``."""
    return IntEnum(name, [(n.upper(), i) for i, n in enumerate(names)])


def _blocks(name: str, widths: dict[str, int]) -> type[IntEnum]:
    """An IntEnum of the first column of consecutive blocks of the given widths, and ``WIDTH``."""
    members, start = [], 0
    for n, width in widths.items():
        members.append((n.upper(), start))
        start += width
    return IntEnum(name, [*members, ("WIDTH", start)])


Group = _enum("Group", MARGIN_GROUPS)

#: The scalar settings of the margins, from the registry
#: (:data:`bipedknee.gait.constraints.SETTINGS`; :func:`~bipedknee.gait.constraints.settings_of`
#: fills them).
SETTINGS = constraints.SETTINGS
Setting = _enum("Setting", SETTINGS)

#: Per-node scalars of a step (B, n, NodeScalar.WIDTH). ``dq1_orbit``, ``ddq1_orbit`` and ``t`` are
#: NaN where the orbit does not exist; ``dq1`` and ``ddq1`` are finite surrogates there.
NODE_SCALARS = ("f", "phi", "sigma_squared", "dq1_orbit", "ddq1_orbit", "t", "dq1", "ddq1")
NodeScalar = _blocks("NodeScalar", dict.fromkeys(NODE_SCALARS, 1))

#: Per-node vectors of a step (B, n, NodeVector.WIDTH).
NODE_VECTORS = {
    "torques": 4,
    "actuated_velocity": 4,
    "ground_reaction": 2,
    "dtheta": 5,
    "ddtheta": 5,
}
NodeVector = _blocks("NodeVector", NODE_VECTORS)

#: Per-step values (B, StepValue.WIDTH): scalars, then the vectors of the impact and the energies.
STEP_VALUES = {
    "delta": 1,
    "delta_orbit": 1,
    "sigma_minus_squared": 1,
    "period_orbit": 1,
    "period": 1,
    "cost": 1,
    "speed": 1,
    "energies": 4,
    "impulse": 2,
    "rear": 2,
    "landing": 2,
}
StepValue = _blocks("StepValue", STEP_VALUES)

#: Rows of an impact operator (:func:`~bipedknee.gait.kernels.impact_operators`): the impulse [N s],
#: dX_e+ (Theta and the hip), the rear-foot velocity after and the landing-foot velocity before
#: the impact.
ImpactRow = _blocks(
    "ImpactRow", {"impulse": 2, "dx_plus": 7, "rear_velocity": 2, "landing_velocity": 2}
)

#: The boundary of each step (B, End.WIDTH), filled by :func:`~bipedknee.gait.kernels.lane_start`
#: (step length, final configuration and slopes, the step lengths the legs can reach) and
#: :func:`~bipedknee.gait.kernels.lane_path` (the impact per unit pre-impact rate, the initial
#: configuration, ``dTheta+`` per unit ``dq1- = -1 rad/s`` and the coefficients (4, 4) of the
#: cubic virtual constraints of a step whose path was built); ``offsets`` holds the offsets of
#: the interior control points of Bezier virtual constraints (4 joints x (M - 3), joint by joint,
#: at most 20 for M = :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE` = 8).
End = _blocks(
    "End",
    {
        "d": 1,
        "theta_end": 5,
        "slope_end": 4,
        "reach_lower": 1,
        "reach_upper": 1,
        "impact": ImpactRow.WIDTH,
        "theta_start": 5,
        "w": 5,
        "coefficients": 16,
        "offsets": 4 * (MAX_BEZIER_DEGREE - 3),
    },
)

#: Theta(q1) and its two q1-derivatives at the nodes (B, n, PathColumn.WIDTH).
PathColumn = _blocks("PathColumn", {"theta": 5, "d1": 5, "d2": 5})

#: Quantities of a step interpolated from its nodes to the check points, inside
#: :func:`~bipedknee.gait.kernels.step_margins`: the path quantities of the registry
#: (:data:`bipedknee.gait.constraints.PATH_QUANTITIES`), in their order.
Dense = _blocks("Dense", dict(PATH_QUANTITIES))


class Status(IntEnum):
    """What stopped the evaluation of a step before its margins (0: nothing)."""

    OK = 0
    NOT_FINITE = 1  # a parameter is not finite
    LEG_TABLE = 2  # a knee angle lies outside the leg-shape interpolant (exact kinematics then)
    UNREACHABLE = 3  # the legs cannot reach both feet
    KNEE_MAP_END = 4  # a knee angle of the final configuration lies outside its knee map
    SINGULAR_IMPACT = 5  # the impact system is singular
    Q1_NOT_DECREASING = 6  # q1 does not decrease over the step
    KNEE_MAP_PATH = 7  # a knee angle along the path lies outside its knee map


#: Per-step flags of :func:`~bipedknee.gait.kernels.step_margins` (B, Flag.WIDTH).
Flag = _blocks(
    "Flag", {"delta_defined": 1, "orbit_exists": 1, "torque_map_singular": 1, "bad_margin": 1}
)

#: Smallest decrease of q1 over a step for its path to be built [rad]
#: (:data:`bipedknee.gait.constraints.MIN_Q1_SPAN`).
MIN_Q1_SPAN = constraints.MIN_Q1_SPAN

#: The enumerations of this module (the kernels' cache key hashes their members).
ENUMS = (Group, Setting, NodeScalar, NodeVector, StepValue, ImpactRow, End, PathColumn, Dense,
         Status, Flag)  # fmt: skip
