"""The free-trajectory gait problem: direct collocation of one step of single support.

No virtual constraint: the joint trajectories and the four motor torques are the decision
variables, the period is free, and the step closes on itself through the impact with leg exchange
(eqs. 3-5) exactly as in the virtual-constraint problem. The problem is built here and solved by
:mod:`bipedknee.gait.free`.

**Scheme and mesh.** Hermite-Simpson collocation in its separated form on ``N`` equal intervals
of time ``h = T / N`` (``GaitOptions.free_intervals``). The decision variables sit on the
``2N + 1`` points ``t_i = i h / 2`` (interval ends and midpoints): the state
``(Theta, dTheta)``, the torques Gamma and four power bounds ``p_j >= |Gamma_j omega_j|``
(``omega`` the actuated rates); then the period T. On each interval ``(a, m, c)`` the state is the
cubic of Hermite-Simpson and the torques the quadratic through ``(Gamma_a, Gamma_m, Gamma_c)``:

    x_c - x_a = h/6 (F_a + 4 F_m + F_c),   x_m = (x_a + x_c)/2 + h/8 (F_a - F_c),

with ``F = (dTheta, f(Theta, dTheta, Gamma))`` the forward dynamics of eq. (1) (the loops closed).
Hermite-Simpson rather than trapezoidal: its error is of fourth order in h, so a coarse mesh
gives C_W within the 0.5 % of a mesh twice as fine.

**The cost.** ``C_W = (1/d) int sum_j |Gamma_j omega_j| dt`` (eq. 30) by Simpson's rule on the
power bounds ``p`` (exact ``|.|`` at the optimum, smooth for the solver), with ``d = v T`` on
the speed equality, so the collocated cost is linear in ``p``. A cost read at points can be gamed
(torques that chatter between points where the joint rates vanish), so the objective adds the
torque-rate term ``rho / d * int |dGamma/dt|^2 dt`` (``GaitOptions.torque_rate_weight`` rho,
exact on the quadratic torques), lowered by a continuation as long as the solution's motion
passes its check (:func:`bipedknee.gait.free.solve_free`), and
:func:`bipedknee.gait.free_check.integrate_intervals` checks every solution by integrating the solved
torques over each interval.

**Evaluation.** The rows and the Jacobian are computed for all the mesh points at once: the
dynamics and their derivatives by
:meth:`~bipedknee.model.derivatives.DerivativeEvaluator.path_batch`, the swing foot and the
actuated rates between the points by
:meth:`~bipedknee.model.derivatives.DerivativeEvaluator.kinematics_batch` (tree coordinates from
the knee maps, no Newton iterations), and the Jacobian's blocks stacked over the points and the
intervals (its structure fixed by the layout, expanded once).

**Constraints** (:data:`KEPT`): those of the virtual-constraint problem, on every point of the
mesh: friction (eq. 33), the motor template, the joint stops (as bounds of the variables), the
clearance of eq. (35) at the inner points; at the impact the impulse's friction cone (eq. 34),
the rear foot's lift-off, the landing speed; the step angle and the walking speed. Dropped
(:data:`DROPPED`), because they exist only for virtual constraints: f(q1) > 0 (eq. 32), the
q1 rate of eq. (31), the post-impact rate of q1 and the bound on delta (eq. 29, a property of the
hybrid zero dynamics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..model.biped import Biped
from .constraints import group
from .options import GaitOptions

#: The constraint groups of the virtual-constraint problem that the free problem keeps.
KEPT = (
    "step_angle",
    "friction",
    "impulse_friction",
    "clearance",
    "rear_foot_liftoff",
    "landing_velocity",
    "joint_limits",
    "motor_template",
    "speed",
)

#: Groups dropped from the free problem, and why: each exists only because of virtual
#: constraints (q1 as the phase variable of the hybrid zero dynamics).
DROPPED = {
    "f_positive": "f(q1) > 0 (eq. 32) lets the zero dynamics be written in q1; no phase variable here",
    "q1_rate": "|dq1| >= min_q1_rate (eq. 31) keeps q1 a clock of the virtual constraints",
    "post_impact_rate": "dq1+ < 0: the next step's virtual-constraint slopes divide by dq1+",
    "max_delta": "delta of eq. (29) belongs to the hybrid zero dynamics",
}

#: Largest ``|dTheta|`` a free gait may reach [rad/s]: twice the motor's no-load speed of the
#: default template (15 rad/s); a bound of the variables, not active on walking steps.
MAX_JOINT_RATE = 30.0

#: Largest ``|q1|`` [rad]: the stance shin within 90 degrees of the vertical.
MAX_Q1 = 0.5 * np.pi

#: Shortest and longest step period of the free problem [s] (the longest is the gait file's
#: bound, :data:`bipedknee.gait.result.MAX_GAIT_PERIOD`).
MIN_PERIOD = 0.05
MAX_PERIOD = 60.0

#: Largest ``|Gamma|`` when the motor template is dropped (``motor_constraint=False``) [N m]: ten
#: times the default stall torque, a bound of the variables only.
MAX_TORQUE = 2500.0

#: Fractions of each interval between its points where the scheme's interpolants (the Hermite
#: cubic of the state, the torques' quadratic) are also held: the clearance of eq. (35) (a coarse
#: mesh can meet it at its points and dip below it between them) and the power bounds of the
#: cost (a cost read only at the points is gamed by torques that chatter between them). Eighths
#: of an interval: with the interval's ends and midpoint the swing foot and the power are held
#: every h/8, so 20 intervals (or 40) put a constraint at each of the 161 check points, and C_W is
#: the composite Simpson rule on h/8 of ``|Gamma omega|`` along the interpolants.
BETWEEN_FRACTIONS = (0.125, 0.25, 0.375, 0.625, 0.75, 0.875)

#: Composite Simpson weights of the nine eighths of an interval (times h).
_EIGHTHS = np.array([1.0, 4.0, 2.0, 4.0, 2.0, 4.0, 2.0, 4.0, 1.0]) / 24.0

#: Scale of the power-bound rows ``p_j -+ Gamma_j omega_j >= 0`` [W].
POWER_SCALE = 100.0

#: Variables per mesh point: Theta (5), dTheta (5), Gamma (4), power bounds p (4).
POINT_SIZE = 18
_TH, _DTH, _G, _P = slice(0, 5), slice(5, 10), slice(10, 14), slice(14, 18)


@dataclass(frozen=True)
class Mesh:
    """The collocation mesh of a free-gait problem.

    Attributes:
        intervals: Number N of equal time intervals.
        points: ``2 N + 1`` points (interval ends and midpoints).
        fractions: Time of each point as a fraction of the period, (points,).
        weights: Simpson weights of the points, sum 1 (``int g dt ~= T sum w_i g_i``), (points,).
    """

    intervals: int
    points: int
    fractions: np.ndarray
    weights: np.ndarray


def make_mesh(intervals: int) -> Mesh:
    """The Hermite-Simpson mesh of ``intervals`` equal intervals."""
    n = 2 * intervals + 1
    w = np.zeros(n)
    for k in range(intervals):
        w[2 * k : 2 * k + 3] += np.array([1.0, 4.0, 1.0]) / (6.0 * intervals)
    return Mesh(intervals, n, np.linspace(0.0, 1.0, n), w)


class FreeGaitProblem:
    """The free-trajectory gait NLP of one robot at one speed (built apart from its solution).

    Args:
        biped: The robot.
        speed: Walking speed [m/s].
        options: Gait options (``free_intervals``, ``torque_rate_weight`` and the thresholds of
            the kept constraints are read).
        stance: Stance leg.

    Raises:
        InvalidInput: Not a Biped, a bad speed, or ``max_delta`` set (delta is not defined for a
            free gait).
    """

    def __init__(
        self,
        biped: Biped,
        speed: float,
        options: GaitOptions | None = None,
        stance: str = "left",
    ):
        if not isinstance(biped, Biped):
            raise InvalidInput("robot", biped, "a Biped (see bipedknee.load_biped)")
        self.biped = biped
        self.speed = as_positive(speed, "speed")
        self.options = options or GaitOptions()
        if self.options.max_delta is not None:
            raise InvalidInput(
                "max_delta",
                self.options.max_delta,
                "None for family='free' (delta of eq. 29 belongs to the hybrid zero dynamics)",
            )
        self.stance = stance
        self.derivatives = biped.derivative_evaluator(stance)
        self.mesh = make_mesh(self.options.free_intervals)
        limits = biped.joint_limits()
        hip = self.options.hip_range
        self.lower = np.array([limits.lower[0], -hip, -hip, limits.lower[3]])
        self.upper = np.array([limits.upper[0], hip, hip, limits.upper[3]])
        self.weight = biped.mass * biped.gravity
        #: The objective is C_W / (0.01 m g), as in the virtual-constraint problem.
        self.cost_scale = 0.01 * self.weight
        self.scales = {name: group(name).scale_of(self) for name in KEPT}
        #: First column of the power bounds between the points, (N, 6, 4) point-major.
        self.between_column = POINT_SIZE * self.mesh.points
        self.nb = len(BETWEEN_FRACTIONS) * self.mesh.intervals
        self.n = self.between_column + 4 * self.nb + 1
        self._last: tuple[bytes, dict] | None = None
        self._structure = None
        self._hessian_structure = None
        self.evaluations = 0
        self.hessian_evaluations = 0
        #: The differences along Theta of the Hessian, "forward" or "central"
        #: (:data:`bipedknee.gait.collocation_hessian.DIFFERENCES` says why forward).
        self.hessian_differences = "forward"
        self.iterations = 0
        self._rows = self._row_layout()
        self._point_columns = POINT_SIZE * np.arange(self.mesh.points)[:, None] + np.arange(
            POINT_SIZE
        )
        self._between_lagrange = np.array([_quadratic_weights(s) for s in BETWEEN_FRACTIONS])
        self._power_weights = self._make_power_weights()

    # ------------------------------------------------------------------ layout
    def point(self, z: np.ndarray, i: int) -> np.ndarray:
        """The 18 variables of mesh point i."""
        return z[POINT_SIZE * i : POINT_SIZE * (i + 1)]

    def columns(self, i: int, part: slice = slice(0, POINT_SIZE)) -> np.ndarray:
        """Column indices of a part of mesh point i's variables."""
        return POINT_SIZE * i + np.arange(POINT_SIZE)[part]

    @property
    def period_column(self) -> int:
        return self.n - 1

    def unpack(self, z) -> dict[str, np.ndarray | float]:
        """The variables by name: theta, dtheta, torque, power (points x n), the power bounds
        between the points (N x 6 x 4) and the period [s]."""
        z = np.asarray(z, dtype=float)
        pts = z[: self.between_column].reshape(self.mesh.points, POINT_SIZE)
        return {
            "theta": pts[:, _TH],
            "dtheta": pts[:, _DTH],
            "torque": pts[:, _G],
            "power": pts[:, _P],
            "power_between": z[self.between_column : -1].reshape(
                self.mesh.intervals, len(BETWEEN_FRACTIONS), 4
            ),
            "period": float(z[-1]),
        }

    def pack(self, theta, dtheta, torque, power, period: float, power_between=None) -> np.ndarray:
        """The decision vector from its parts (the inverse of :meth:`unpack`); the power bounds
        between the points default to ``|Gamma omega|`` along the interpolants."""
        pts = np.hstack([theta, dtheta, torque, power])
        if power_between is None:
            power_between = np.abs(self.between_powers(np.asarray(theta), np.asarray(dtheta),
                                                       np.asarray(torque), period))  # fmt: skip
        return np.concatenate([pts.ravel(), np.ravel(power_between), [period]])

    def between_states(self, theta, dtheta, period: float):
        """Theta and dTheta on the Hermite cubics at :data:`BETWEEN_FRACTIONS` of each
        interval, (N, 6, 5) each."""
        N = self.mesh.intervals
        h = period / N
        a, c = slice(0, -1, 2), slice(2, None, 2)
        th, dth = [], []
        for s in BETWEEN_FRACTIONS:
            w, dw = _hermite_weights(s), _hermite_slopes(s)
            th.append(w[0] * theta[a] + w[1] * h * dtheta[a] + w[2] * theta[c]
                      + w[3] * h * dtheta[c])  # fmt: skip
            dth.append((dw[0] * theta[a] + dw[2] * theta[c]) / h + dw[1] * dtheta[a]
                       + dw[3] * dtheta[c])  # fmt: skip
        return np.stack(th, axis=1), np.stack(dth, axis=1)

    def between_torques(self, torque) -> np.ndarray:
        """Gamma on the quadratics at :data:`BETWEEN_FRACTIONS` of each interval, (N, 6, 4)."""
        return np.stack([_quadratic_weights(s) @ np.stack([torque[0:-1:2], torque[1::2],
                         torque[2::2]], axis=1) for s in BETWEEN_FRACTIONS], axis=1)  # fmt: skip

    def between_powers(self, theta, dtheta, torque, period: float) -> np.ndarray:
        """Gamma_j omega_j along the interpolants at :data:`BETWEEN_FRACTIONS`, (N, 6, 4) [W]."""
        th, dth = self.between_states(theta, dtheta, period)
        gam = self.between_torques(torque)
        omega = self.derivatives.kinematics_batch(th.reshape(-1, 5), dth.reshape(-1, 5)).omega
        return gam * omega.reshape(gam.shape)

    def _row_layout(self) -> dict[str, tuple[int, int, str]]:
        """Row ranges ``name -> (start, stop, kind)`` of the constraint vector."""
        N, n = self.mesh.intervals, self.mesh.points
        sizes = [
            ("simpson", 10 * N, "eq"),
            ("hermite", 10 * N, "eq"),
            ("landing_height", 1, "eq"),
            ("periodic_theta", 5, "eq"),
            ("periodic_rate", 5, "eq"),
            ("speed", 1, "eq"),
        ]
        if self.options.step_length is not None:
            sizes.append(("step_length", 1, "eq"))
        sizes += [("friction", 2 * n, "ineq")]
        if self.options.motor_constraint:
            sizes.append(("motor_template", 16 * n, "ineq"))
        sizes += [
            ("power", 8 * n, "ineq"),
            ("power_between", 8 * len(BETWEEN_FRACTIONS) * N, "ineq"),
            ("clearance", n - 2, "ineq"),
            ("clearance_between", len(BETWEEN_FRACTIONS) * N, "ineq"),
            ("impulse_friction", 2, "ineq"),
            ("rear_foot_liftoff", 1, "ineq"),
            ("landing_velocity", 1, "ineq"),
            ("step_angle", 1, "ineq"),
        ]
        out, start = {}, 0
        for name, size, kind in sizes:
            out[name] = (start, start + size, kind)
            start += size
        self.m = start
        return out

    @property
    def rows(self) -> dict[str, tuple[int, int, str]]:
        """Row ranges of the constraint groups ``name -> (start, stop, kind)``."""
        return dict(self._rows)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the variables (joint stops on theta1..theta4)."""
        opt = self.options
        gmax = opt.motor.stall_torque if opt.motor_constraint else MAX_TORQUE
        pmax = gmax * max(MAX_JOINT_RATE, opt.motor.no_load_speed)
        lo = np.concatenate([self.lower, [-MAX_Q1], -MAX_JOINT_RATE * np.ones(5),
                             -gmax * np.ones(4), np.zeros(4)])  # fmt: skip
        hi = np.concatenate([self.upper, [MAX_Q1], MAX_JOINT_RATE * np.ones(5),
                             gmax * np.ones(4), pmax * np.ones(4)])  # fmt: skip
        n, nb = self.mesh.points, self.nb
        return (
            np.concatenate([np.tile(lo, n), np.zeros(4 * nb), [MIN_PERIOD]]),
            np.concatenate([np.tile(hi, n), pmax * np.ones(4 * nb), [MAX_PERIOD]]),
        )

    def constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the constraint rows: 0 for equalities, [0, inf) for inequalities."""
        lo, hi = np.zeros(self.m), np.zeros(self.m)
        for start, stop, kind in self._rows.values():
            if kind == "ineq":
                hi[start:stop] = np.inf
        return lo, hi

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, z: np.ndarray) -> dict:
        """Values and Jacobian blocks of the objective and the constraints at z (cached)."""
        z = np.ascontiguousarray(z, dtype=float)
        if z.shape != (self.n,) or not np.all(np.isfinite(z)):
            raise InvalidInput("z", z.shape, f"{self.n} finite variables")
        key = z.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        self.evaluations += 1
        out = self._compute(z)
        self._last = (key, out)
        return out

    def _compute(self, z: np.ndarray) -> dict:
        """The rows, the Jacobian's blocks and the objective at z
        (:func:`~bipedknee.gait.collocation_rows.compute_rows`)."""
        from .collocation_rows import compute_rows

        return compute_rows(self, z)

    def _between_maps(self, h: float):
        """The Hermite weights, slopes and maps between the points
        (:func:`~bipedknee.gait.collocation_rows.between_maps`)."""
        from .collocation_rows import between_maps

        return between_maps(h)

    def _objective(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """Scaled objective (C_W + the torque-rate term) / (0.01 m g) and its gradient."""
        mesh, N = self.mesh, self.mesh.intervals
        v, T = self.speed, float(z[-1])
        pts = z[: self.between_column].reshape(mesh.points, POINT_SIZE)
        grad = np.zeros(self.n)
        # C_W = (1/d) int sum p dt = sum_k h sum_s w_s p_s / (v T) = sum w p / (N v) on d = v T,
        # the composite Simpson rule on the eighths of each interval
        wp, wb = self.power_weights
        cost = float(wp @ pts[:, _P].sum(axis=1) + wb @ self.unpack(z)["power_between"].reshape(
            -1, 4).sum(axis=1)) / v  # fmt: skip
        gp = np.zeros((mesh.points, POINT_SIZE))
        gp[:, _P] = (wp / v)[:, None]
        grad[self.between_column : -1] = np.repeat(wb / v, 4)
        rho = self.options.torque_rate_weight
        if rho > 0:
            G = pts[:, _G]
            # int_0^h |dGamma/dt|^2 dt of the quadratic through (a, m, c) = (a^2 + a b + b^2/3)/h
            # with a = 4 G_m - 3 G_a - G_c, b = 4 G_a - 8 G_m + 4 G_c
            ga, gm, gc = G[0:-1:2], G[1::2], G[2::2]
            al = 4 * gm - 3 * ga - gc
            be = 4 * ga - 8 * gm + 4 * gc
            total = float(np.sum(al * al + al * be + be * be / 3.0))
            dal, dbe = 2 * al + be, al + 2 * be / 3.0
            dG = np.zeros_like(G)
            dG[0:-1:2] += -3 * dal + 4 * dbe
            dG[1::2] += 4 * dal - 8 * dbe
            dG[2::2] += -dal + 4 * dbe
            # rho / d * total / h with d = v T and h = T / N
            factor = rho * N / (v * T * T)
            cost += factor * total
            gp[:, _G] = factor * dG
            grad[-1] = -2.0 * factor * total / T
        grad[: self.between_column] = gp.ravel()
        return cost / self.cost_scale, grad / self.cost_scale

    # ------------------------------------------------------------------ the NLP's callbacks
    def objective(self, z) -> float:
        """Scaled objective (C_W and the torque-rate term) / (0.01 m g)."""
        return self._evaluate(z)["f"]

    def gradient(self, z) -> np.ndarray:
        """Gradient of :meth:`objective`."""
        return self._evaluate(z)["grad"]

    def constraints(self, z) -> np.ndarray:
        """Constraint rows (scaled by their groups' scales)."""
        return self._evaluate(z)["g"]

    def jacobianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the Jacobian's nonzeros (fixed by the layout)."""
        if self._structure is None:
            raise InvalidInput("jacobianstructure", None, "a call of jacobian() first")
        return self._structure

    def jacobian(self, z) -> np.ndarray:
        """Values of the Jacobian's nonzeros, in the order of :meth:`jacobianstructure`."""
        blocks = self._evaluate(z)["blocks"]
        if self._structure is None:
            self._structure = blocks.structure()
        return blocks.data()

    def hessian(self, z, lagrange, obj_factor) -> np.ndarray:
        """Values of the Lagrangian's Hessian ``nabla^2 (obj_factor f + lagrange . g)``, lower
        triangle in the order of :meth:`hessianstructure`
        (:mod:`bipedknee.gait.collocation_hessian`).

        Raises:
            InvalidInput: Multipliers not m finite numbers, or a non-finite objective factor.
        """
        from .collocation_hessian import LowerTriangle, hessian_blocks

        lagrange = np.asarray(lagrange, dtype=float)
        if lagrange.shape != (self.m,) or not np.all(np.isfinite(lagrange)):
            raise InvalidInput("lagrange", lagrange.shape, f"{self.m} finite multipliers")
        if not np.isfinite(obj_factor):
            raise InvalidInput("obj_factor", obj_factor, "a finite number")
        blocks = hessian_blocks(self, np.asarray(z, dtype=float), lagrange, float(obj_factor),
                                self.hessian_differences)  # fmt: skip
        if self._hessian_structure is None:
            self._hessian_structure = LowerTriangle(blocks)
        self.hessian_evaluations += 1
        return self._hessian_structure.values(blocks)

    def hessianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the Hessian's lower-triangle nonzeros (fixed by the layout)."""
        if self._hessian_structure is None:
            raise InvalidInput("hessianstructure", None, "a call of hessian() first")
        return self._hessian_structure.rows, self._hessian_structure.cols

    def sparse_hessian(self, z, lagrange, obj_factor: float = 1.0):
        """The Lagrangian's Hessian as a symmetric SciPy CSR matrix (n x n)."""
        from scipy.sparse import coo_matrix

        values = self.hessian(z, lagrange, obj_factor)
        rows, cols = self.hessianstructure()
        lower = coo_matrix((values, (rows, cols)), shape=(self.n, self.n))
        off = rows != cols
        upper = coo_matrix((values[off], (cols[off], rows[off])), shape=(self.n, self.n))
        return (lower + upper).tocsr()

    def sparse_jacobian(self, z):
        """The Jacobian as a SciPy CSR matrix (m x n)."""
        from scipy.sparse import coo_matrix

        values = self.jacobian(z)
        rows, cols = self._structure
        return coo_matrix((values, (rows, cols)), shape=(self.m, self.n)).tocsr()

    @property
    def power_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Weights of the power at the points (points,) and between them (N * 6,) in
        ``int |P| dt = T sum w p`` (the composite Simpson rule on eighths of the intervals)."""
        return self._power_weights

    def _make_power_weights(self) -> tuple[np.ndarray, np.ndarray]:
        N, nf = self.mesh.intervals, len(BETWEEN_FRACTIONS)
        wp, wb = np.zeros(self.mesh.points), np.zeros((N, nf))
        for k in range(N):
            wp[2 * k] += _EIGHTHS[0] / N
            wp[2 * k + 1] += _EIGHTHS[4] / N
            wp[2 * k + 2] += _EIGHTHS[8] / N
            wb[k] = _EIGHTHS[[1, 2, 3, 5, 6, 7]] / N
        return wp, wb.ravel()

    def collocated_cost(self, z) -> float:
        """C_W of the collocated motion [J/m]: the composite Simpson rule on eighths of each
        interval of ``|Gamma omega|`` along the scheme's interpolants (the power bounds replaced
        by the powers they bound)."""
        ev = self._evaluate(z)
        u = self.unpack(z)
        power = np.abs(u["torque"] * ev["paths"].actuated_velocity).sum(axis=1)
        between = np.abs(self.between_torques(u["torque"]) * ev["between_velocity"]).sum(axis=2)
        wp, wb = self.power_weights
        d = float(ev["paths"].swing_foot[-1, 0])
        return float(u["period"] * (wp @ power + wb @ between.ravel()) / d)

    def step_length(self, z) -> float:
        """The landing foot's x at the end of the step, d [m]."""
        theta_end = self.unpack(z)["theta"][-1]
        biped = self.biped
        swing = biped.description.legs[biped.stance_legs(self.stance)[1]].foot
        return float(biped.state(theta_end, stance=self.stance).point(swing)[0])

    def intermediate(self, alg_mod, iter_count, *args) -> bool:
        """IPOPT's per-iteration callback: records the iteration count."""
        self.iterations = int(iter_count)
        return True

    def violation(self, z) -> float:
        """Largest scaled violation of the constraints and the bounds."""
        g = self.constraints(z)
        lo, hi = self.constraint_bounds()
        bl, bu = self.bounds()
        z = np.asarray(z, dtype=float)
        return float(
            max(
                np.max(np.maximum(lo - g, 0.0)),
                np.max(np.maximum(g - hi, 0.0)),
                np.max(np.maximum(bl - z, 0.0)),
                np.max(np.maximum(z - bu, 0.0)),
            )
        )


def _hermite_weights(s: float) -> tuple[float, float, float, float]:
    """Cubic Hermite basis at s in [0, 1]: ``y(s) = w0 y_a + w1 h y'_a + w2 y_c + w3 h y'_c``."""
    return (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )


def _hermite_slopes(s: float) -> tuple[float, float, float, float]:
    """Derivatives d/ds of :func:`_hermite_weights`."""
    return (6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s)


def _quadratic_weights(s: float) -> np.ndarray:
    """Lagrange weights of the quadratic through s = 0, 1/2, 1 (the torques' interpolation)."""
    return np.array([(1 - s) * (1 - 2 * s), 4 * s * (1 - s), s * (2 * s - 1)])
