"""Options of the gait optimisation, with their documented defaults.

The seed (section IV-B) lists the constraints but gives none of their values; the defaults below
are this project's choices, each with its reason, and every one can be changed by the user.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from .._validation import as_count, as_finite, as_positive
from ..exceptions import InvalidInput, UnknownParameter

#: Most Chebyshev nodes of the optimiser's step (``nodes``): 16 already resolve the margins to
#: 5e-6 of their scales; an evaluation costs 5 Pinocchio calls a node and the differentiation
#: matrices grow as nodes^2 (their rounding too), so 128 (8x the default) is far past any use
#: and still evaluates in milliseconds. The refinement on twice the nodes stops at this bound.
MAX_NODES = 128

#: Most nodes of the output grid (``output_nodes``), which become the gait file's samples: 2001
#: (25x the default 81) resolves a step to 0.05 % and keeps a gait file near 1 MB.
MAX_OUTPUT_NODES = 2001

#: Most check points of the path constraints (``check_points``): every point adds about 12
#: constraint rows to SLSQP's subproblem, whose cost grows with their number; 2001 (12x the
#: default 161, a point every 0.05 % of the step) is about 24 000 rows; a count of 10**8
#: would hang the solver.
MAX_CHECK_POINTS = 2001

#: Most optimiser iterations per start (``max_iterations``): runs that have not converged after
#: 100 only polish; 10 000 bounds a start to minutes.
MAX_ITERATIONS = 10_000

#: Most restarts per point (``restarts``): they stop once two agree, and 2 suffice in the study;
#: 100 bounds a point to minutes.
MAX_RESTARTS = 100

#: Most starts of a global search (``global_starts``): a start (feasibility phase and SLSQP) takes
#: 1-5 s on one core, so 1024 (16x the default) bounds a point to about an hour.
MAX_GLOBAL_STARTS = 1024

#: The searches of :func:`~bipedknee.gait.search.solve_problem` (``search``).
SEARCHES = ("local", "global")


#: Highest degree of the virtual constraints (``GaitOptions.bezier_degree``): 8 gives 5 free
#: interior control points per joint (28 parameters). At 1.0 m/s the optimum still falls by 1-4 %
#: from degree 7 to 8 (``benchmarks/bench_bezier.py``), but every degree adds 4 parameters to the
#: finite-difference gradients and to SLSQP's subproblem, the default 16 nodes resolve C_W to
#: 1 % only at degree 8 (see ``bezier_degree``), and the Vandermonde solve of a gait file's
#: powers of q1 loses about one digit per degree. The kernels' boundary record holds
#: 4 (M - 3) offsets (``kernels.layout.End``).
MAX_BEZIER_DEGREE = 8

#: Degrees of the virtual constraints (``GaitOptions.bezier_degree``): 3 is the seed's cubic of
#: eq. (11); 4 to 8 are Bezier polynomials with 1 to 5 free interior control points per joint.
BEZIER_DEGREES = tuple(range(3, MAX_BEZIER_DEGREE + 1))

#: Gait families (``GaitOptions.family``): ``"virtual"``, the joints follow polynomials of q1 (the
#: seed's cubics or Bezier polynomials, :mod:`bipedknee.gait.problem`); ``"free"``, the joint
#: trajectories and torques themselves, by direct collocation (:mod:`bipedknee.gait.collocation`).
FAMILIES = ("virtual", "free")

#: Most collocation intervals of a free gait (``free_intervals``): the NLP has 36 variables and
#: about 90 rows an interval, and its Jacobian costs 2 ms a mesh point; 400 intervals are a few
#: seconds an iteration.
MAX_FREE_INTERVALS = 400

#: Hessians IPOPT may use on a free gait (``GaitOptions.free_hessian``): the exact Hessian of the
#: Lagrangian (:mod:`bipedknee.gait.collocation_hessian`, Newton steps) or IPOPT's limited-memory
#: quasi-Newton approximation (first derivatives only).
FREE_HESSIANS = ("exact", "limited-memory")

#: Spans of the clearance quartic of eq. (35) (``GaitOptions.clearance_span``) -> where it starts,
#: in step lengths d from the stance foot; it ends at the landing point, x = d.
CLEARANCE_SPANS = {"-d..d": -1.0, "0..d": 0.0}


@dataclass(frozen=True)
class MotorTemplate:
    """Torque-speed template of a motor and gearbox: ``|Gamma| <= stall_torque (1 - |w| / no_load_speed)``.

    The linear characteristic of a DC motor seen through its gearbox. Defaults: 250 N m at stall
    and 15 rad/s without load, about twice the peak knee and hip torques and speeds of human
    walking for a 67 kg body, so the template is reachable but not tight.

    Attributes:
        stall_torque: Torque at zero speed [N m].
        no_load_speed: Speed at zero torque [rad/s].
    """

    stall_torque: float = 250.0
    no_load_speed: float = 15.0

    def __post_init__(self):
        for name in ("stall_torque", "no_load_speed"):
            value = as_positive(getattr(self, name), f"motor.{name}")
            object.__setattr__(self, name, value)

    def max_torque(self, speed: np.ndarray) -> np.ndarray:
        """Largest torque available at a joint speed [N m]."""
        return self.stall_torque * (1.0 - np.abs(speed) / self.no_load_speed)


@dataclass(frozen=True)
class GaitOptions:
    """Options of :func:`~bipedknee.gait.problem.optimize_gait`.

    Attributes:
        friction_coefficient: Coulomb friction at the feet, eqs. (33)-(34); 0.7 is rubber on dry
            concrete, a common value for walking robots.
        clearance: Height h of the swing-foot clearance quartic at mid-swing, eq. (35) [m]. 3 cm:
            a point foot without an ankle needs a margin above ground irregularities; human toe
            clearance is 1-2 cm with a much longer foot.
        clearance_span: Where the quartic of eq. (35) spans, in step lengths d from the stance
            foot: ``"-d..d"`` (default), the swing foot's whole travel from the rear foot to the
            landing point, so the foot must lift from the ground smoothly; or ``"0..d"``, the
            seed's eq. (35) read literally (``z(0) = z(d) = 0``, ``z(d/2) = h``): no clearance is
            asked behind the stance foot. The seed's x origin is not stated; the default asks
            clearance over the whole swing, a point foot's only margin against stubbing.
        bezier_degree: Degree M of the virtual constraints, 3 to 8, the polynomials of q1 that
            the actuated joints follow (:mod:`bipedknee.gait.virtual_constraints`). 3 (default): the
            seed's cubics of eq. (11), fixed by their boundary values and slopes, so the gait has
            no freedom inside the step. 4 to 8 (:data:`MAX_BEZIER_DEGREE`): Bezier polynomials of
            degree M in the normalised q1, the family of the HZD literature for exactly that
            reason: the first two and last two control points of each joint stay tied to the
            impact and the leg exchange, and the M - 3 interior ones become parameters
            (``alpha{j}_{k}``, their offsets from the cubic's control points; zero offsets are
            the cubic gait). The optimiser's 16 ``nodes`` put C_W 0.1-0.2 % below its value on
            the 81 nodes of the output grid at degree 6 and 0.5-0.9 % at degree 8 (both robots,
            1.0 m/s; 24 nodes: 0.02 %); the gait reports the output grid's.
        bezier_chain: Start a Bezier gait of degree M > 3 also from the optimum of degree M - 1
            elevated exactly (the same curve, so a feasible start at that optimum's C_W), itself
            found the same way: the chain 3 -> 4 -> ... -> M, each degree solved along the way
            with these options (:func:`~bipedknee.gait.solve.optimize_gait`). The optimum then
            cannot get worse with the degree (default True; a degree-8 gait costs the six solves). The start is named ``"elevated"``
            and tried first, beside the warm start, the default guess and the restarts; the
            gait's metrics record the chain (``chain``: degree, C_W and winning start of each
            degree below). False: those other starts only (one solve instead of M - 2).
        step_length: Fix the step length [m] (``None``: free, the optimiser chooses it).
        max_delta: Optional upper bound on delta (``None``: unconstrained, as in the seed, which
            reports delta rather than constraining it).
        stance_knee_range, hip_range: Joint stops come from the robot description (knee stops)
            and from ``hip_range`` [rad] on theta2 and theta3 (``|theta| <= hip_range``).
        motor: Motor torque-speed template, applied to every actuator.
        motor_constraint: Constrain the torques to the motor template (default). False drops
            the template from the problem (torques unbounded): the seed calls it one of the
            "unnecessary constraints which ensure a technological realistic gait", so the
            verdicts must be checked without it; ``motor`` then only measures the utilisation.
        min_landing_speed: Smallest downward speed of the swing foot at impact [m/s]: the foot must
            strike the ground, not graze it (a transversal impact, which the hybrid model and a
            real foot need); 5 cm/s.
        min_q1_rate: Smallest ``|dq1|`` allowed along the step, margin of eq. (31) [rad/s].
        min_step_angle: Smallest decrease of q1 over a step [rad].
        min_f_q1: Smallest f(q1) of eq. (15) at the check points, the margin of eq. (32)
            [kg m^2]. Eq. (32) asks f > 0; dq1 = -sigma / f (eq. 24) and ddq1 (eq. 27) divide by
            f, so a positive floor keeps them bounded. 0.1: 1 % of the constraint's scale, while
            f is tens of kg m^2 along the study's steps.
        min_post_impact_rate: Smallest post-impact q1 rate per unit pre-impact rate,
            ``-dq1+ / |dq1-|`` [1]: q1 must keep decreasing through the impact (the seed's
            monotonic q1, section IV-A), and the next step's initial slopes dTheta+ / dq1+ grow
            without bound as dq1+ vanishes. 0.05: those slopes stay within 20 times the
            post-impact joint rates per unit ``|dq1-|`` (the study's steps have 0.6-1.7).
        min_liftoff_speed: Smallest upward speed of the rear foot just after the impact [m/s].
            The impact (eqs. 4-5) puts no impulse on the rear foot, which holds only if it leaves
            the ground; 1 mm/s makes that strict inequality a margin, far below the study's
            lift-off speeds (0.4-0.6 m/s): a numerical strictness, not a physical bound.
        nodes: Chebyshev nodes of the step used by the optimiser; 16: the margins agree with an
            81-node evaluation to 5e-6 of their scales and C_W to 5e-6 (measured at 0.6 m/s,
            both robots), far below the tolerances; 12 nodes would be 1e-4. 5 to
            :data:`MAX_NODES`.
        output_nodes: Nodes of the final gait's samples and metrics, 5 to
            :data:`MAX_OUTPUT_NODES`.
        check_points: Equally spaced points of the step where the path constraints (friction,
            clearance, joint stops, motor template, eqs. 31-32) are checked, by the optimiser and
            on the output grid alike: 161, a point every 0.6 % of the step; 5 to
            :data:`MAX_CHECK_POINTS`.
        row_interval: What SLSQP is handed of each path constraint's margins at the check points.
            0 (default): every margin, one row each (about 1940 rows at the default 161 points).
            k > 0: the minimum of each run of k consecutive check points of each path curve (a
            group's margins of one joint), re-selected at every point the optimiser evaluates,
            with the margins of the boundary groups and the equalities as they are: about 12 x
            161 / k rows. The minima cover every margin, so the rows handed are satisfied exactly
            when every margin is (the start's check, the output grid's and ``Gait.check`` read
            every margin as before), and a run that ends short of an optimum or infeasible is
            solved again from its start with every margin. The default stays 0: the reduced rows
            change SLSQP's path, not only its cost. Its first steps, from an identity Hessian,
            are bounded by the linearisations of margins 1.5-7 scales from their bounds, so a
            run stops elsewhere in the flat valley of the optimum or in another optimum. In the
            default study (38 points with its probes, run both ways): k = 32 kept C_W within 2.1e-4 at every point but moved
            step lengths by up to 0.46 % and delta by up to 0.036 %; k = 8 sent the revolute
            robot at 0.4-0.7 m/s to other optima 0.5-6.8 % costlier; at degree 6 the four-bar
            at 1.0 m/s from the default start ends 1.1 % costlier for k = 12 and 16. Nor is it
            faster where it counts: SLSQP's own work is 40 % of a degree-6 gait, the finite
            differences the rest (``benchmarks/bench_bezier.py --row-interval K``).
            ``trust-constr`` is always handed every margin. 0 to :data:`MAX_CHECK_POINTS`.
        family: ``"virtual"`` (default; virtual constraints of degree ``bezier_degree``, the
            seed's family) or ``"free"`` (the free-trajectory gait by direct collocation
            (:mod:`bipedknee.gait.collocation`, IPOPT), the limit every virtual-constraint family
            approaches under the same constraints).
        free_intervals: Hermite-Simpson intervals of a free gait's step (equal in time); 20: C_W
            within 0.28 % and 0.09 % of 40 intervals' (revolute and four-bar at 1.0 m/s), and with
            the clearance asked every eighth of an interval, a constraint at each of the 161 check
            points; 2 to :data:`MAX_FREE_INTERVALS`.
        torque_rate_weight: Weight rho of the torque-rate term ``rho / d int |dGamma/dt|^2 dt``
            of a free gait's first solve [s/(N m)]: from the virtual-constraint gait the first
            solve needs smooth torques to converge (the cost read at the mesh points can be
            gamed by torques that chatter between them; see
            :mod:`bipedknee.gait.collocation`). 0 drops it. 1e-5: the torques stay smooth on 20
            intervals at 8 % of the objective. The term shapes the optimum, so the continuation
            below lowers it.
        free_weight_continuation: Solve again with the torque-rate weight divided by 10, from the
            previous solution, down to ``free_min_torque_rate_weight``, keeping each solution
            whose per-interval integration passes the check (``free_cost_tolerance``,
            ``free_theta_tolerance``, ``free_rate_tolerance``, every path constraint on the
            integrated motion) and whose integrated C_W is lower; on each mesh it stops at the
            first solve refused, or when C_W changes by less than ``free_refine_tolerance``.
            False keeps the first solve's weight.
        free_min_torque_rate_weight: Lowest torque-rate weight of the continuation [s/(N m)];
            1e-8: the term is then below 0.01 % of the objective (measured 1e-5 -> 8 %, and it
            scales with the weight), far below the 0.1 % of the mesh refinement.
        free_cost_tolerance: Largest relative difference between the C_W of the integrated
            motion and the collocated C_W for a free solve to be kept; 0.5 %, the mesh error the
            issue allows: a larger gap means the quadrature no longer follows the motion (the
            torques chatter between the points it reads).
        free_theta_tolerance: Largest miss of the per-interval integration at the next mesh
            point for Theta [rad]; 1e-3 rad (0.4 mm at the end of a 0.4 m leg, 1.3 % of the
            default clearance), twenty times the miss measured on 20 intervals.
        free_rate_tolerance: The same for dTheta [rad/s]; 2e-2 rad/s, under 1 % of the joint
            rates of a step (2-5 rad/s).
        free_refine: Refine the mesh: double the intervals (the coarse solution interpolated by
            the scheme's own interpolants) and solve again at the kept weight, until neither the
            doubling nor a lower weight on the new mesh (``free_alternate``) changes the
            integrated C_W by more than ``free_refine_tolerance``, or ``free_max_intervals`` is
            reached, or a refined solve is refused. False keeps ``free_intervals``.
        free_alternate: After each doubling of the mesh, lower the weight again on the finer mesh
            (the continuation from the kept weight), so that weight and mesh are converged
            together: a lower weight refused on a coarse mesh, because its torques game the
            coarse quadrature (measured on the revolute robot at 1.0 m/s, 20 intervals,
            1e-7: integrated and collocated C_W 5 % apart), may pass on a finer one, and without
            this the two robots end at different weights for a reason of the mesh, not of the
            robot. False: the continuation on the first mesh only, then the refinement at its
            kept weight (the order before; kept to measure the two side by side).
        free_refine_tolerance: Relative change of the integrated C_W below which a finer mesh or a
            lower weight counts as no change: the refinement and the weight continuation stop on
            it; 0.1 %, the convergence asked of a free gait.
        free_max_intervals: Most intervals of the refinement (a doubling that would pass it is
            not made), 2 to :data:`MAX_FREE_INTERVALS`; 80: each doubling doubles the NLP and about doubles its
            solve, and Hermite-Simpson's fourth order puts 80 intervals' C_W within 0.01 % of
            the limit when 20 are within 0.3 %.
        free_hessian: The Hessian IPOPT takes on a free gait (:data:`FREE_HESSIANS`):
            ``"exact"`` (default), the Lagrangian's exact Hessian, so that IPOPT takes Newton
            steps, whose count grows little with the mesh (measured on the revolute robot from
            the cubic gait: 52 and 72 iterations on 20 and 40 intervals); ``"limited-memory"``,
            IPOPT's quasi-Newton approximation from the first derivatives alone (175 and 795
            iterations there, each cheaper; kept to compare the two on the same problem).
        method: ``"SLSQP"`` (the seed's SQP) or ``"trust-constr"``.
        max_iterations: Iteration limit of the optimiser per start; 100: runs that have not
            converged by then have reached their cost and only polish (measured at 0.4 m/s).
        tolerance: Optimiser tolerance (SLSQP ftol) on the scaled objective C_W / (0.01 m g) and on
            the normalised constraints alike; 1e-4, ten times below ``feasibility_tolerance``:
            C_W changes by at most 0.015 % against 1e-7 (both robots at 0.6, 1.0 and 1.4 m/s).
        feasibility_tolerance: Largest normalised constraint violation accepted on the output grid
            (1e-3: 10 micrometres of clearance, 0.66 N of friction margin, 0.25 N m of torque).
        restarts: Deterministic restarts (the default guess after a warm start, then perturbed
            initial guesses) tried after the first start.
        restart_tolerance: The restarts stop as soon as the two cheapest feasible starts agree on
            C_W within this relative difference (the best one has been found twice); 0.5 %, well
            below the differences the study reports. 0 runs every restart.
        search: Local or global search. ``"local"``: the starts above (warm start, default guess,
            restarts), enough within the study, whose warm starts and return sweeps carry optima
            between speeds; ``"global"``: those, then ``global_starts`` quasi-random starts over
            the whole parameter box, each after a feasibility phase, to find optima far from the
            guess (:func:`~bipedknee.gait.search.solve_problem`).
        global_starts: Starts of a global search, a scrambled Sobol sequence over the parameter
            box; 64 (8 per parameter of the cubic problem); 1 to :data:`MAX_GLOBAL_STARTS`.
        global_seed: Seed of the global search's Sobol scrambling (same seed, same starts).
        optima_tolerance: Two feasible end points of a search are distinct optima when their C_W
            differ by more than this relative difference; 0.5 %, as ``restart_tolerance``.
    """

    friction_coefficient: float = 0.7
    clearance: float = 0.03
    clearance_span: str = "-d..d"
    bezier_degree: int = 3
    bezier_chain: bool = True
    step_length: float | None = None
    max_delta: float | None = None
    hip_range: float = 1.2
    motor: MotorTemplate = MotorTemplate()
    motor_constraint: bool = True
    min_landing_speed: float = 0.05
    min_q1_rate: float = 0.05
    min_step_angle: float = 0.05
    min_f_q1: float = 0.1
    min_post_impact_rate: float = 0.05
    min_liftoff_speed: float = 1e-3
    nodes: int = 16
    output_nodes: int = 81
    check_points: int = 161
    row_interval: int = 0
    family: str = "virtual"
    free_intervals: int = 20
    torque_rate_weight: float = 1e-5
    free_weight_continuation: bool = True
    free_min_torque_rate_weight: float = 1e-8
    free_cost_tolerance: float = 0.005
    free_theta_tolerance: float = 1e-3
    free_rate_tolerance: float = 2e-2
    free_refine: bool = True
    free_alternate: bool = True
    free_refine_tolerance: float = 0.001
    free_max_intervals: int = 80
    free_hessian: str = "exact"
    method: str = "SLSQP"
    max_iterations: int = 100
    tolerance: float = 1e-4
    feasibility_tolerance: float = 1e-3
    restarts: int = 0
    restart_tolerance: float = 0.005
    search: str = "local"
    global_starts: int = 64
    global_seed: int = 0
    optima_tolerance: float = 0.005

    def __post_init__(self):
        positive = (
            "friction_coefficient",
            "hip_range",
            "min_landing_speed",
            "min_q1_rate",
            "min_step_angle",
            "min_f_q1",
            "min_post_impact_rate",
            "min_liftoff_speed",
            "tolerance",
            "feasibility_tolerance",
        )
        for name in positive:
            self._set(name, as_finite(getattr(self, name), name, "a finite positive number"))
            if not getattr(self, name) > 0:
                raise InvalidInput(name, getattr(self, name), "a finite positive number")
        self._set("clearance", as_positive(self.clearance, "clearance", allow_zero=True))
        if not isinstance(self.clearance_span, str) or self.clearance_span not in CLEARANCE_SPANS:
            raise InvalidInput(
                "clearance_span", self.clearance_span, f"one of {', '.join(CLEARANCE_SPANS)}"
            )
        degree = self.bezier_degree
        if (
            isinstance(degree, (bool, np.bool_))
            or not isinstance(degree, (int, np.integer))
            or int(degree) not in BEZIER_DEGREES
        ):
            raise InvalidInput(
                "bezier_degree",
                degree,
                f"an integer degree in 3..{MAX_BEZIER_DEGREE} (3: the seed's cubic; "
                f"4-{MAX_BEZIER_DEGREE}: Bezier polynomials)",
            )
        self._set("bezier_degree", int(degree))
        for name in ("motor_constraint", "bezier_chain", "free_weight_continuation", "free_refine",
                     "free_alternate"):  # fmt: skip
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InvalidInput(name, getattr(self, name), "True or False")
            self._set(name, bool(getattr(self, name)))
        for name in ("step_length", "max_delta"):
            if getattr(self, name) is not None:
                expected = "None or a finite positive number" + (
                    " [m]" if name == "step_length" else ""
                )
                value = as_finite(getattr(self, name), name, expected)
                if not value > 0:
                    raise InvalidInput(name, value, expected)
                self._set(name, value)
        if not isinstance(self.family, str) or self.family not in FAMILIES:
            raise InvalidInput("family", self.family, f"one of {', '.join(FAMILIES)}")
        for name in ("torque_rate_weight", "free_min_torque_rate_weight"):
            self._set(name, as_positive(getattr(self, name), name, allow_zero=True))
        for name in (
            "free_cost_tolerance",
            "free_theta_tolerance",
            "free_rate_tolerance",
            "free_refine_tolerance",
        ):
            value = as_finite(getattr(self, name), name, "a finite positive number")
            if not value > 0:
                raise InvalidInput(name, value, "a finite positive number")
            self._set(name, value)
        if not isinstance(self.free_hessian, str) or self.free_hessian not in FREE_HESSIANS:
            raise InvalidInput(
                "free_hessian", self.free_hessian, f"one of {', '.join(map(repr, FREE_HESSIANS))}"
            )
        if not isinstance(self.method, str) or self.method not in ("SLSQP", "trust-constr"):
            raise InvalidInput("method", self.method, "'SLSQP' or 'trust-constr'")
        bounds = {
            "nodes": (5, MAX_NODES, "MAX_NODES"),
            "output_nodes": (5, MAX_OUTPUT_NODES, "MAX_OUTPUT_NODES"),
            "check_points": (5, MAX_CHECK_POINTS, "MAX_CHECK_POINTS"),
            "row_interval": (0, MAX_CHECK_POINTS, "MAX_CHECK_POINTS"),
            "max_iterations": (5, MAX_ITERATIONS, "MAX_ITERATIONS"),
            "restarts": (0, MAX_RESTARTS, "MAX_RESTARTS"),
            "global_starts": (1, MAX_GLOBAL_STARTS, "MAX_GLOBAL_STARTS"),
            "global_seed": (0, 2**32 - 1, "a 32-bit seed"),
            "free_intervals": (2, MAX_FREE_INTERVALS, "MAX_FREE_INTERVALS"),
            "free_max_intervals": (2, MAX_FREE_INTERVALS, "MAX_FREE_INTERVALS"),
        }
        for name, (low, high, constant) in bounds.items():
            self._set(name, as_count(getattr(self, name), name, low, high, constant))
        for name in ("restart_tolerance", "optima_tolerance"):
            self._set(name, as_positive(getattr(self, name), name, allow_zero=True))
        if not isinstance(self.search, str) or self.search not in SEARCHES:
            raise InvalidInput("search", self.search, "'local' or 'global'")
        if isinstance(self.motor, Mapping):
            known = {f.name for f in fields(MotorTemplate)}
            for key in self.motor:
                if key not in known:
                    raise UnknownParameter(key, known, context="motor")
            self._set("motor", MotorTemplate(**self.motor))
        if not isinstance(self.motor, MotorTemplate):
            raise InvalidInput(
                "motor",
                self.motor,
                "a MotorTemplate or {'stall_torque': N m, 'no_load_speed': rad/s}",
            )

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> GaitOptions:
        """Options from keyword arguments; unknown names raise :class:`UnknownParameter`.

        Every value is checked (type, finiteness, range, the bounds on sizes) and numbers are
        converted once to Python numbers: :class:`~bipedknee.exceptions.InvalidInput` names a
        bad one.
        """
        names = {f.name for f in fields(cls)}
        for key in kwargs:
            if key not in names:
                raise UnknownParameter(key, names, context="optimize_gait")
        return cls(**kwargs)

    def with_changes(self, **kwargs: Any) -> GaitOptions:
        """A copy with some options changed."""
        return replace(self, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)
