"""A peer of the library's gait solve: the same problem in CasADi, solved by SciPy's SLSQP.

This is a benchmark helper, not part of bipedknee. It writes the virtual-constraint gait problem
of :mod:`bipedknee.gait.problem` (seed section IV, the seed's cubics of eq. 11) the way a
researcher would with CasADi, and hands it to SciPy's SLSQP with exact Jacobians:

* the planar biped's dynamics of eq. (1), ``A(Theta) ddTheta + C(Theta, dTheta) dTheta + G(Theta)
  = D_Gamma Gamma``, in CasADi SX from the link parameters of the robot's Pinocchio model
  (``casadi_model.py``: single support, the free base of the impact, four-bar knees in closed
  form, the inverse geometric model in closed form);
* the impact per unit pre-impact rate ``dq1- = -1 rad/s`` (eqs. 4-5) and the leg exchange;
* the cubic virtual constraints (eq. 11) through the boundary, on the library's Chebyshev nodes;
* the periodic zero dynamics (eqs. 14-29), torques (eq. 1), ground reaction (eq. 2), C_W (eq. 30)
  on the same quadratures, and every margin of the library's constraint registry at the same
  check points, in the same order and with the same scales (eqs. 31-35 and the project's groups;
  :func:`margins`);
* the objective and the rows as CasADi functions of the parameters, their Jacobian by CasADi's
  automatic differentiation (``jacobian``), evaluated by CasADi's virtual machines into NumPy
  buffers (``Function.buffer``: no conversion), in one of two formulations (:class:`CasadiPeer`).

Not code-generated: compiled C of the ``"mx"`` functions (``cc -O1``, 23 s of compilation for
the revolute robot) measured 0.10 against 0.27 ms a value and 1.9 against 2.1 ms a Jacobian (load
average 3.4), the MX operations dominating; an all-SX Jacobian of 2.1 million instructions (56 MB
of C) did not compile with ``cc -O0`` within the machine's 24 GB of memory.

What it reads from the library is the problem's statement: the robot's link parameters and frames
(its Pinocchio model and seed coordinate rows), the options, the bounds, the start
(``GaitProblem.initial_guess``), the rows' layout and scales (``bipedknee.gait.constraints``) and
the constant quadrature matrices of the Chebyshev nodes (``bipedknee.gait.zero_dynamics``); none
of the library's evaluation. The solve follows the library's (``bipedknee.gait.search``): a
feasibility phase (``scipy.optimize.least_squares``) first when the start violates a constraint by
more than ``REPAIR_VIOLATION``, SLSQP with ``maxiter`` and ``ftol`` of the options, continued once
after another feasibility phase if the iteration limit stops it.

Usage::

    peer = CasadiPeer(GaitProblem(bk.load_biped("revolute"), 1.0))
    result = peer.solve()          # a PeerResult: parameters, C_W, SLSQP's counts, time
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np
from casadi_model import SymbolicBiped
from scipy import optimize as sciopt
from threadpoolctl import ThreadpoolController

from bipedknee.gait import constraints as registry
from bipedknee.gait.constraints import (
    F_FLOOR,
    RATE_GUARD,
    SURROGATE_F_FLOOR,
    SURROGATE_SIGMA2_FLOOR,
)
from bipedknee.gait.options import CLEARANCE_SPANS
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.search import REPAIR_VIOLATION
from bipedknee.gait.zero_dynamics import (
    OVERSAMPLING,
    chebyshev_nodes,
    cumulative_integration_matrix,
    interpolation_matrix,
)
from bipedknee.model.biped import LEG_EXCHANGE

#: |1 - delta^2| below which no periodic orbit exists (sigma-^2 = Phi_end / (1 - delta^2) is read
#: as -1e9), as in the library's zero dynamics.
DELTA_REGULAR = 1e-12


# ---------------------------------------------------------------------- the gait problem
def hermite(q1, q0, h, y0, m0, y1, m1):
    """The cubics of eq. (11) through values and slopes at both ends, at q1 (powers of
    ``u = q1 - q0``, ``h = q1_end - q0``): values and first two q1-derivatives."""
    u = q1 - q0
    secant = (y1 - y0) / h
    c2 = (3.0 * secant - 2.0 * m0 - m1) / h
    c3 = (m0 + m1 - 2.0 * secant) / h**2
    return (
        y0 + u * (m0 + u * (c2 + u * c3)),
        m0 + u * (2.0 * c2 + 3.0 * u * c3),
        2.0 * c2 + 6.0 * u * c3,
    )


def integrate_abs(values, span: float, Lf):
    """``int |v| |dq1|`` of each column of node values (n, k), the library's rule for eq. (30):
    the nodes' interpolant on a grid ``OVERSAMPLING`` times finer, the trapezoidal rule where v
    keeps its sign, the exact integral of ``|linear|`` in a cell where it changes sign."""
    fine = ca.mtimes(ca.DM(Lf), values)
    a, b = ca.fabs(fine[:-1, :]), ca.fabs(fine[1:, :])
    crossing = fine[:-1, :] * fine[1:, :] < 0
    total = ca.if_else(crossing, (a * a + b * b) / (a + b), a + b)
    return 0.5 * span / (Lf.shape[0] - 1) * ca.sum1(total).T


def margins(name: str, s: dict, problem: GaitProblem):
    """The margins of one constraint group from the step's quantities (CasADi), as the
    registry's reference of that group writes them [group unit]."""
    opt = problem.options
    if name == "step_angle":
        return s["q1_start"] - s["q1_end"] - opt.min_step_angle
    if name == "post_impact_rate":
        w = s["post_impact_rate"]
        return ca.if_else(ca.fabs(w) > RATE_GUARD, -w, RATE_GUARD) - opt.min_post_impact_rate
    if name == "f_positive":
        return s["f"] - opt.min_f_q1
    if name == "q1_rate":
        return s["sigma_squared"] - (opt.min_q1_rate * ca.fmax(s["f"], F_FLOOR)) ** 2
    if name == "friction":
        R = s["ground_reaction"]
        return opt.friction_coefficient * R[:, 1] - ca.fabs(R[:, 0])
    if name == "impulse_friction":
        ix, iz = s["impulse"][0], s["impulse"][1]
        mu = opt.friction_coefficient
        return ca.vertcat(mu * iz - ix, mu * iz + ix)
    if name == "clearance":  # eq. (35) at the inner check points
        foot, d = s["swing_foot"][1:-1, :], s["step_length"]
        start = CLEARANCE_SPANS[opt.clearance_span]
        u = (foot[:, 0] - start * d) / ((1.0 - start) * d)
        inside = ca.logic_and(u > 0.0, u < 1.0)
        floor = ca.if_else(inside, 16.0 * opt.clearance * u**2 * (1.0 - u) ** 2, 0.0)
        return foot[:, 1] - floor
    if name == "rear_foot_liftoff":
        return s["rear_foot_velocity"][1] - opt.min_liftoff_speed
    if name == "landing_velocity":
        return -s["landing_velocity"][1] - opt.min_landing_speed
    if name == "joint_limits":  # point-major
        centre = ca.DM(0.5 * (problem.upper + problem.lower)).T
        radius = ca.DM(0.5 * (problem.upper - problem.lower)).T
        m = s["theta"].shape[0]
        gap = ca.repmat(radius, m, 1) - ca.fabs(s["theta"] - ca.repmat(centre, m, 1))
        return ca.reshape(gap.T, -1, 1)
    if name == "motor_template":  # point-major
        motor = opt.motor
        left = motor.stall_torque * (1.0 - ca.fabs(s["actuated_velocity"]) / motor.no_load_speed)
        return ca.reshape((left - ca.fabs(s["torques"])).T, -1, 1)
    if name == "max_delta":
        return opt.max_delta - ca.fabs(s["delta"])
    if name == "speed":
        return s["speed"] - problem.speed
    raise ValueError(f"constraint group {name!r} has no CasADi formula in the peer")


def boundary(problem: GaitProblem, model: SymbolicBiped) -> ca.Function:
    """``boundary(p) -> (theta_start, theta_end, w, impulse, rear, landing, d, Y, dY, ddY)``.

    The final configuration by the inverse geometric model, the impact per unit pre-impact rate
    ``dq1- = -1 rad/s`` (eqs. 4-5: the impulse, the rear and landing feet's velocities) and the
    leg exchange (``w``: dTheta+ after it), then the cubics of eq. (11) through the boundary at
    the step's Chebyshev nodes, from q1_start down to q1_end: ``Y``, ``dY/dq1``, ``d2Y/dq1^2``
    (5, n) each.
    """
    if problem.degree != 3:
        raise ValueError("the peer writes the seed's cubic virtual constraints only")
    n = problem.options.nodes
    p = ca.SX.sym("p", problem.size)
    value = {name: p[i] for i, name in enumerate(problem.parameter_names)}
    d = value.get("step_length", problem.fixed_step)
    slope_end = ca.vertcat(*[value[f"slope{j}_end"] for j in range(1, 5)])
    theta_end = model.final_configuration(d, value["theta1_end"], value["theta4_end"],
                                          value["q5_end"])  # fmt: skip
    dtheta_minus = -ca.vertcat(slope_end, 1.0)
    dtheta_plus, impulse, rear, landing = model.impact()(theta_end, dtheta_minus)
    exchange = ca.DM(LEG_EXCHANGE)
    theta_start = ca.mtimes(exchange, theta_end)
    w = ca.mtimes(exchange, dtheta_plus)
    q1s, q1e = theta_start[4], theta_end[4]
    columns = []
    for s in chebyshev_nodes(n):
        q1 = q1e + 0.5 * (s + 1.0) * (q1s - q1e)
        y, dy, ddy = hermite(q1, q1s, q1e - q1s, theta_start[:4], w[:4] / w[4], theta_end[:4],
                             slope_end)  # fmt: skip
        columns.append((ca.vertcat(y, q1), ca.vertcat(dy, 1.0), ca.vertcat(ddy, 0.0)))
    paths = [ca.horzcat(*c) for c in zip(*columns)]
    return ca.Function(
        "boundary", [p], [theta_start, theta_end, w, impulse, rear, landing, d, *paths]
    )


def effort(model: SymbolicBiped) -> ca.Function:
    """``effort(Q1, Q2, G, D, dalpha, com1, com2, dq1, ddq1) -> (Gamma, actuated rates, R,
    Gamma alpha')`` at one node: the torques from the four actuated rows of eq. (1), ``D_Gamma
    Gamma = Q1 ddq1 + Q2 dq1^2 + G``, the rates ``dalpha dq1``, the reaction of eq. (2) ``m (a_G
    + g)`` and the powers per unit q1 rate."""
    Q1, Q2, G = (ca.SX.sym(k, 5) for k in ("Q1", "Q2", "G"))
    D, slope = ca.SX.sym("D", 5, 4), ca.SX.sym("dalpha", 4)
    com1, com2 = ca.SX.sym("com1", 2), ca.SX.sym("com2", 2)
    rate, acc = ca.SX.sym("dq1"), ca.SX.sym("ddq1")
    force = Q1 * acc + Q2 * rate**2 + G
    torques = ca.solve(D[:4, :], force[:4])
    reaction = model.mass * (com1 * acc + com2 * rate**2) + ca.DM([0.0, model.mass * model.gravity])
    return ca.Function(
        "effort", [Q1, Q2, G, D, slope, com1, com2, rate, acc],
        [torques, slope * rate, reaction, torques * slope],
    )  # fmt: skip


def nodes(problem: GaitProblem, model: SymbolicBiped, p):
    """A step's values at its Chebyshev nodes, from the parameters p (SX or MX).

    :func:`boundary`, the path's dynamics (``SymbolicBiped.path``) and :func:`effort` node by
    node (CasADi ``map``), and between them the periodic zero dynamics (eqs. 14-29): ``sigma =
    f dq1`` with f the q1 row of Q1 (eq. 15), Phi of eq. (21) by the nodes' cumulative
    quadrature, delta of eq. (29) from f and the impact, ``sigma-^2 = Phi_end / (1 - delta^2)``,
    dq1 of eq. (24) and ddq1 of eq. (27) with the library's floors where no orbit exists.

    Returns:
        ``(values (n, 18), powers (n, 4), scalars (12,))``: the path quantities of
        :data:`COLUMNS` and the actuator powers per unit q1 rate ``Gamma alpha'`` at the nodes,
        and the step's :data:`SCALARS`.
    """
    n = problem.options.nodes
    mass, g = model.mass, model.gravity
    theta_start, theta_end, w, impulse, rear, landing, d, Y, dY, ddY = boundary(problem, model)(p)
    Q1, Q2, G, D, slope, com, com1, com2, foot = model.path().map(n)(Y, dY, ddY)
    q1s, q1e = theta_start[4], theta_end[4]
    f = Q1[4, :].T
    delta = -f[0] * w[4] / f[n - 1]  # sigma+ / sigma- (eq. 29), dq1- = -1 rad/s
    W = cumulative_integration_matrix(n)
    phi = 0.5 * (q1s - q1e) * ca.mtimes(ca.DM(W), -2.0 * mass * g * com[0, :].T * f)
    one_minus = 1.0 - delta**2
    sigma_minus2 = ca.if_else(ca.fabs(one_minus) > DELTA_REGULAR, phi[n - 1] / one_minus, -1e9)
    sigma2 = delta**2 * sigma_minus2 + phi
    f_safe = ca.fmax(f, SURROGATE_F_FLOOR)
    rate = -ca.sqrt(ca.fmax(sigma2, SURROGATE_SIGMA2_FLOOR)) / f_safe  # eq. (24)
    acc = -(Q2[4, :].T * rate**2 + G[4, :].T) / f_safe  # eq. (27)
    torques, actuated, reaction, power = effort(model).map(n)(
        Q1, Q2, G, D, slope, com1, com2, rate.T, acc.T
    )
    period = -0.5 * (q1s - q1e) * ca.mtimes(ca.DM(W[n - 1 : n, :]), 1.0 / ca.fabs(rate))
    scale = ca.fabs(rate[n - 1])  # the impact is linear in the pre-impact rate
    values = ca.horzcat(torques.T, actuated.T, reaction.T, foot.T, Y[:4, :].T, f, sigma2)
    scalars = ca.vertcat(q1s, q1e, w[4], impulse * scale, d, rear * scale, landing * scale,
                         delta, period)  # fmt: skip
    return values, power.T, scalars


#: The columns of the node values of :func:`nodes`: the path quantities the margins read at the
#: check points, with their widths.
COLUMNS = (("torques", 4), ("actuated_velocity", 4), ("ground_reaction", 2), ("swing_foot", 2),
           ("theta", 4), ("f", 1), ("sigma_squared", 1))  # fmt: skip

#: The scalars of a step of :func:`nodes`, with their sizes.
SCALARS = (("q1_start", 1), ("q1_end", 1), ("post_impact_rate", 1), ("impulse", 2),
           ("step_length", 1), ("rear_foot_velocity", 2), ("landing_velocity", 2), ("delta", 1),
           ("period", 1))  # fmt: skip


def _split(matrix, widths, axis: int) -> dict:
    out, start = {}, 0
    for name, width in widths:
        out[name] = matrix[:, start : start + width] if axis else matrix[start : start + width]
        start += width
    return out


def finish(problem: GaitProblem, values, power, scalars):
    """C_W of eq. (30) [J/m] and every group's margins from a step's node values (SX or MX).

    The path quantities at the check points through the nodes' interpolant (one constant
    matrix), the actuator energies by :func:`integrate_abs` of the powers ``Gamma alpha'`` at the
    nodes, then :func:`margins` group by group.

    Returns:
        ``(cost, {group: margins})``.
    """
    n, m = problem.options.nodes, problem.options.check_points
    s = _split(ca.mtimes(ca.DM(interpolation_matrix(n, m)), values), COLUMNS, axis=1)
    s.update(_split(scalars, SCALARS, axis=0))
    s["speed"] = s["step_length"] / s["period"]
    Lf = interpolation_matrix(n, OVERSAMPLING * n + 1)
    energies = integrate_abs(power, s["q1_start"] - s["q1_end"], Lf)
    cost = ca.sum1(energies) / s["step_length"]
    groups = registry.groups_of(problem.options)
    return cost, {g.name: margins(g.name, s, problem) for g in groups}


@dataclass(frozen=True)
class PeerResult:
    """A solve of the peer.

    Attributes:
        parameters: Where SLSQP ended (``problem.parameter_names``).
        cost: C_W there [J/m], on the optimiser's nodes.
        violation: Largest normalised violation there.
        success: SLSQP reported an optimum.
        message: SLSQP's message.
        iterations, evaluations, jacobians: SLSQP's nit, nfev, njev (both runs of a continued
            solve).
        repaired: A feasibility phase ran first.
        wall_time: Duration of the solve [s] (the symbolic build excluded).
        function_time: The part of it in CasADi's evaluations of the functions and Jacobians
            [s] (the rest: SLSQP's own work, the feasibility phase's and Python's).
    """

    parameters: np.ndarray
    cost: float
    violation: float
    success: bool
    message: str
    iterations: int
    evaluations: int
    jacobians: int
    repaired: bool
    wall_time: float
    function_time: float


class CasadiPeer:
    """The gait problem in CasADi with exact Jacobians, solved by SciPy's SLSQP.

    Args:
        problem: The library's problem (robot, speed, options; its bounds, start and rows'
            layout are read, none of its evaluation).
        formulation: ``"mx"`` (default): the step's node values (:func:`nodes`) one SX
            function of the parameters, and around it an MX graph of the check points, the
            energies and the margins (:func:`finish`) as operations on whole matrices (the
            products with the constant interpolation matrices are loops, not scalar
            instructions); ``"sx"``: everything one SX expression, whose Jacobian measured 1.6
            million instructions for the revolute robot, 2-3 times the MX graph's time.

    Attributes:
        build_time: Time of the symbolic build [s].
        instructions: Instructions of the two functions ``{"values": ..., "jacobian": ...}``
            (``"sx"``: scalar instructions; ``"mx"``: operations of the MX graph, and
            ``"nodes"``: the scalar instructions of its SX function of the node values).
    """

    def __init__(self, problem: GaitProblem, formulation: str = "mx"):
        if formulation not in ("mx", "sx"):
            raise ValueError(f"formulation {formulation!r}: expected 'mx' or 'sx'")
        if getattr(problem.options, "row_interval", 0):
            raise ValueError("the peer hands SLSQP every margin: row_interval must be 0")
        tic = time.perf_counter()
        self.problem, self.formulation = problem, formulation
        self.model = SymbolicBiped(problem.biped, problem.stance)
        layout = registry.layout(problem.options, problem.options.check_points)
        self.inequalities = layout.inequalities
        ps = ca.SX.sym("p", problem.size)
        step_nodes = nodes(problem, self.model, ps)  # one SX expression of the parameters
        if formulation == "sx":
            p = ps
        else:
            p = ca.MX.sym("p", problem.size)
            node_function = ca.Function("nodes", [ps], list(step_nodes))
            step_nodes = node_function(p)
        cost, groups = finish(problem, *step_nodes)
        inverse = ca.DM(1.0 / layout.scales(problem))
        row = ca.vertcat(*[groups[name] for name in layout.names]) * inverse
        everything = ca.vertcat(cost / problem.cost_scale, row)
        self.functions = {
            "values": ca.Function("values", [p], [ca.densify(everything), cost]),
            "jacobian": ca.Function("jacobian", [p], [ca.densify(ca.jacobian(everything, p))]),
        }
        self.instructions = {k: f.n_instructions() for k, f in self.functions.items()}
        if formulation == "mx":
            self.instructions["nodes"] = node_function.n_instructions()
        # numpy arrays the functions read and write in place (CasADi's buffers: no conversion)
        rows = everything.numel()
        self._x = np.zeros(problem.size)
        self._out = {"values": (np.zeros(rows), np.zeros(1)),
                     "jacobian": (np.zeros(rows * problem.size),)}  # fmt: skip
        self._run = {}
        for kind, function in self.functions.items():
            buffer, run = function.buffer()
            buffer.set_arg(0, memoryview(self._x))
            for k, out in enumerate(self._out[kind]):
                buffer.set_res(k, memoryview(out))
            self._run[kind] = (buffer, run)
        self._at = {"values": None, "jacobian": None}
        self.function_time = 0.0
        self.bounds = problem.bounds()
        # BLAS on one thread while solving, as the library's solves (SLSQP's subproblem calls
        # LAPACK; threads on 2 shared cores slowed it several fold, measured here)
        self._blas = ThreadpoolController()
        self.build_time = time.perf_counter() - tic

    # ------------------------------------------------------------------ evaluation
    def _call(self, kind: str, x) -> None:
        """Evaluate a function at x into its buffers, unless they already hold x."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._at[kind] != key:
            self._x[:] = x
            tic = time.perf_counter()
            self._run[kind][1]()
            self.function_time += time.perf_counter() - tic
            self._at[kind] = key

    def evaluate(self, x) -> tuple[float, float, np.ndarray, np.ndarray]:
        """``(scaled objective, C_W [J/m], scaled inequalities, scaled equalities)`` at x (the
        arrays are copies)."""
        self._call("values", x)
        values, cost = self._out["values"]
        ni = self.inequalities
        return float(values[0]), float(cost[0]), values[1 : 1 + ni].copy(), values[1 + ni :].copy()

    def jacobians(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ``(gradient, inequality Jacobian, equality Jacobian)`` at x (C-contiguous
        copies: SciPy's SLSQP misreads strided arrays)."""
        self._call("jacobian", x)
        J = self._out["jacobian"][0].reshape(self.problem.size, -1).T  # CasADi: column-major
        ni = self.inequalities
        return tuple(np.ascontiguousarray(b) for b in (J[0], J[1 : 1 + ni], J[1 + ni :]))

    def violation(self, x) -> float:
        """Largest normalised violation at x (the registry's definition)."""
        _, _, ineq, eq = self.evaluate(x)
        return registry.max_violation(ineq, eq)

    # ------------------------------------------------------------------ the solve
    def _slsqp(self, x0):
        constraints = [
            {"type": "ineq", "fun": lambda x: self.evaluate(x)[2],
             "jac": lambda x: self.jacobians(x)[1]},
            {"type": "eq", "fun": lambda x: self.evaluate(x)[3],
             "jac": lambda x: self.jacobians(x)[2]},
        ]  # fmt: skip
        opt = self.problem.options
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return sciopt.minimize(
                lambda x: self.evaluate(x)[0], x0, jac=lambda x: self.jacobians(x)[0],
                method="SLSQP", bounds=self.bounds, constraints=constraints,
                options={"maxiter": opt.max_iterations, "ftol": opt.tolerance},
            )  # fmt: skip

    def _feasibility_phase(self, x0) -> np.ndarray:
        """Minimise the squared scaled violations from x0, exact Jacobian (the library's phase)."""

        def measure(x):
            _, _, ineq, eq = self.evaluate(x)
            return np.concatenate([np.minimum(ineq, 0.0), eq])

        def jacobian(x):
            _, _, ineq, _ = self.evaluate(x)
            _, Ji, Je = self.jacobians(x)
            return np.vstack([np.where((ineq < 0.0)[:, None], Ji, 0.0), Je])

        lo, hi = np.array(self.bounds).T
        return sciopt.least_squares(
            measure, np.clip(x0, lo, hi), jac=jacobian, bounds=(lo, hi), max_nfev=60
        ).x

    def solve(self, x0=None) -> PeerResult:
        """Solve from x0 (default: the library's start, ``problem.initial_guess()``)."""
        with self._blas.limit(limits=1, user_api="blas"):
            return self._solve(x0)

    def _solve(self, x0) -> PeerResult:
        tic = time.perf_counter()
        self._at = {"values": None, "jacobian": None}
        self.function_time = 0.0
        x = self.problem.initial_guess() if x0 is None else np.asarray(x0, dtype=float)
        repaired = self.violation(x) > REPAIR_VIOLATION
        if repaired:
            x = self._feasibility_phase(x)
        result = self._slsqp(x)
        counts = np.array([result.nit, result.nfev, result.njev])
        if result.status == 9:  # the iteration limit: restore feasibility there, run again
            result = self._slsqp(self._feasibility_phase(result.x))
            counts += [result.nit, result.nfev, result.njev]
        x = np.array(result.x, dtype=float)
        _, cost, _, _ = self.evaluate(x)
        return PeerResult(
            parameters=x, cost=cost, violation=self.violation(x), success=bool(result.success),
            message=str(result.message), iterations=int(counts[0]), evaluations=int(counts[1]),
            jacobians=int(counts[2]), repaired=bool(repaired),
            wall_time=time.perf_counter() - tic, function_time=self.function_time,
        )  # fmt: skip
