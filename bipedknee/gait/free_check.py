"""The free gait's check between its points, and the :class:`~bipedknee.gait.result.Gait` built from it.

A solution of the :class:`~bipedknee.gait.collocation.FreeGaitProblem`
(:mod:`bipedknee.gait.free` solves it) is checked by integrating its torques over each interval
(:func:`integrate_intervals`, the check the module :mod:`bipedknee.gait.free` describes): the
state misses, the integrated C_W and the path constraints on the integrated motion
(:func:`path_margins`) and at the impact (:func:`impact_margins`). :func:`build_free_gait`
turns the kept solve into a gait whose samples are that integrated motion (with its stability,
:func:`stability_record`: no delta, the Floquet multipliers of its closed loop), :func:`free_record`
is the record a gait file keeps of it, and :func:`check_free_gait` redoes the integration from a
gait's recorded mesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import as_positive
from ..exceptions import GaitNotFound, InvalidInput
from .collocation import FreeGaitProblem
from .constraints import clearance_floor
from .options import CLEARANCE_SPANS

if TYPE_CHECKING:
    from .free import FreeSolution, FreeStage


#: Relative and absolute tolerances of the per-interval integration (DOP853): far below the
#: collocation error they measure.
INTEGRATION_RTOL = 1e-10
INTEGRATION_ATOL = 1e-10


@dataclass(frozen=True)
class IntervalCheck:
    """The solved torques integrated over each interval from its first point.

    Attributes:
        state_miss: Largest ``|x(t_k+1) - x_k+1|`` over the intervals, for Theta [rad] and
            dTheta [rad/s]: (theta_miss, rate_miss).
        interval_misses: Per interval, the largest miss of Theta [rad] and dTheta [rad/s], (N, 2).
        integrated_cost: C_W of the integrated motion (the torques' quadratics) [J/m].
        collocated_cost: C_W at the points (Simpson's rule) [J/m].
        t: The check times [s], (check_points,).
        theta: Theta of the integrated motion at t [rad], (check_points, 5).
        dtheta: dTheta at t [rad/s], (check_points, 5).
        torque: Gamma at t [N m], (check_points, 4).
        margins: Worst margin of each path constraint on the integrated motion, normalised by
            its scale (>= 0 when it holds): friction, clearance, joint_limits, motor_template.
        energies: Energy of each actuator over the integrated step [J], (4,).
    """

    state_miss: tuple[float, float]
    interval_misses: np.ndarray
    integrated_cost: float
    collocated_cost: float
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    torque: np.ndarray
    margins: dict[str, float] = field(default_factory=dict)
    energies: np.ndarray = field(default_factory=lambda: np.zeros(4))

    @property
    def cost_difference(self) -> float:
        """Relative difference of the integrated and the collocated C_W [1]."""
        return abs(self.integrated_cost - self.collocated_cost) / self.collocated_cost


def integrate_intervals(
    problem: FreeGaitProblem, z: np.ndarray, times: np.ndarray | None = None
) -> IntervalCheck:
    """Integrate the solved torques over each interval from its first point (see the module).

    Args:
        problem: The problem.
        z: A decision vector (a solution).
        times: Times of the samples and of the path constraints' check [s] in ``[0, T]``
            (default: ``options.check_points`` equally spaced times, 161); a time ``k h`` is read
            on interval k (from its first point), ``T`` at the end of the last interval.
    """
    from scipy.integrate import solve_ivp

    u = problem.unpack(z)
    N, T = problem.mesh.intervals, u["period"]
    h = T / N
    if times is None:
        times = np.linspace(0.0, T, problem.options.check_points)
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or not np.all(np.isfinite(times)) or times.min() < 0 or times.max() > T:
        raise InvalidInput("times", times.shape, f"finite times within [0, {T:g}] s")
    biped = problem.biped
    S = biped.actuator_rows(problem.stance)

    def rhs(t, y, k):
        gam = torque_on_interval(u["torque"], k, t / h)
        st = biped.state(y[:5], y[5:10], stance=problem.stance)
        dd = st.forward_dynamics(gam)
        return np.concatenate([y[5:10], dd, np.abs(gam * (S @ st.dx))])

    misses = np.empty((N, 2))
    energies = np.zeros(4)
    m = times.size
    theta, dtheta, torque = np.empty((m, 5)), np.empty((m, 5)), np.empty((m, 4))
    which = np.minimum((times / h).astype(int), N - 1)
    for k in range(N):
        y0 = np.concatenate([u["theta"][2 * k], u["dtheta"][2 * k], np.zeros(4)])
        sol = solve_ivp(rhs, (0.0, h), y0, method="DOP853", rtol=INTEGRATION_RTOL,
                        atol=INTEGRATION_ATOL, dense_output=True, args=(k,))  # fmt: skip
        if not sol.success:
            raise GaitNotFound(biped.name, problem.speed, f"interval {k}: {sol.message}")
        end = sol.y[:, -1]
        misses[k, 0] = np.max(np.abs(end[:5] - u["theta"][2 * k + 2]))
        misses[k, 1] = np.max(np.abs(end[5:10] - u["dtheta"][2 * k + 2]))
        energies += end[10:]
        inside = which == k
        local = np.clip(times[inside] - k * h, 0.0, h)
        y = sol.sol(local)
        theta[inside], dtheta[inside] = y[:5].T, y[5:10].T
        torque[inside] = torque_on_interval(u["torque"], k, local / h).T
    d = problem.step_length(z)
    margins = path_margins(problem, theta, dtheta, torque, d)
    return IntervalCheck(
        state_miss=(float(misses[:, 0].max()), float(misses[:, 1].max())),
        interval_misses=misses,
        integrated_cost=float(energies.sum() / d),
        collocated_cost=problem.collocated_cost(z),
        t=times,
        theta=theta,
        dtheta=dtheta,
        torque=torque,
        margins=margins,
        energies=energies,
    )


def torque_on_interval(torques: np.ndarray, k: int, s) -> np.ndarray:
    """Gamma on interval k at the fraction s of it: the quadratic through the interval's three
    points (Hermite-Simpson's control interpolation) [N m], (4,) or (4, len(s))."""
    s = np.asarray(s, dtype=float)
    ga, gm, gc = (torques[2 * k + i][:, None] if s.ndim else torques[2 * k + i] for i in range(3))
    return ga * (1 - s) * (1 - 2 * s) + gm * 4 * s * (1 - s) + gc * s * (2 * s - 1)


def _states_along(problem: FreeGaitProblem, theta, dtheta, torque) -> list[tuple[np.ndarray, Any]]:
    """``(ddTheta, state)`` of the plain model (:meth:`Biped.forward_dynamics`, eq. 1, and
    :meth:`Biped.state`) at each sample of a motion, the loops closed."""
    biped, stance = problem.biped, problem.stance
    out = []
    for th, dth, gam in zip(theta, dtheta, torque):
        dd = biped.forward_dynamics(th, dth, gam, stance=stance)
        out.append((dd, biped.state(th, dth, dd, stance=stance)))
    return out


def path_margins(problem: FreeGaitProblem, theta, dtheta, torque, step_length: float) -> dict:
    """Worst normalised margin of each path constraint along a sampled motion (>= 0: holds).

    Recomputed from the samples with the plain model (:meth:`Biped.state`), independently of the
    collocation's rows: friction (eq. 33), clearance (eq. 35, the inner samples), joint stops and
    motor template.
    """
    opt, biped = problem.options, problem.biped
    swing = biped.description.legs[biped.stance_legs(problem.stance)[1]].foot
    friction, foot, omega = [], [], []
    for _, st in _states_along(problem, theta, dtheta, torque):
        R = st.ground_reaction
        friction.append(opt.friction_coefficient * R[1] - abs(R[0]))
        foot.append(st.point(swing))
        omega.append(st.actuated_velocity)
    foot, omega = np.array(foot), np.array(omega)
    start = CLEARANCE_SPANS[opt.clearance_span]
    clear = foot[1:-1, 1] - clearance_floor(foot[1:-1, 0], step_length, opt.clearance, start)
    centre, radius = 0.5 * (problem.upper + problem.lower), 0.5 * (problem.upper - problem.lower)
    limits = radius - np.abs(np.asarray(theta)[:, :4] - centre)
    out = {
        "friction": float(np.min(friction)) / problem.scales["friction"],
        "clearance": float(np.min(clear)) / problem.scales["clearance"],
        "joint_limits": float(np.min(limits)) / problem.scales["joint_limits"],
    }
    if opt.motor_constraint:
        motor = opt.motor.max_torque(np.abs(omega)) - np.abs(torque)
        out["motor_template"] = float(np.min(motor)) / problem.scales["motor_template"]
    return out


#: IPOPT's options for the weight continuation's solves, which start at the previous weight's
#: solution: a small first barrier parameter and bound push keep the interior-point method near
#: it instead of pushing it into the interior (measured on the revolute robot at 1.0 m/s, 1e-5 to
#: 1e-6: 154 iterations against 218 with IPOPT's defaults, and a C_W 0.7 % lower).
SCHEME = "hermite-simpson"

#: Why a free gait reports no delta (``Gait.delta`` is None, ``metrics["stability"]``).
NO_DELTA = (
    "delta of eq. (29) is the impact's momentum ratio on the hybrid zero dynamics of virtual "
    "constraints; a free gait has no zero dynamics, so it has no delta; its stability is the "
    "largest Floquet multiplier of its closed loop under a tracking controller (floquet)"
)


def impact_margins(problem: FreeGaitProblem, theta_end, dtheta_end, theta_start) -> dict:
    """Margins of the impact groups and the step angle from the plain model
    (:func:`bipedknee.model.impact.impact`), unnormalised [their units]."""
    from ..model.impact import impact

    opt, biped = problem.options, problem.biped
    result = impact(biped, theta_end, dtheta_end, stance=problem.stance)
    _, landing_velocity, _ = biped.swing_foot(theta_end, dtheta_end, stance=problem.stance)
    ix, iz = result.impulse
    mu = opt.friction_coefficient
    return {
        "step_angle": float(theta_start[4] - theta_end[4] - opt.min_step_angle),
        "impulse_friction": float(min(mu * iz - ix, mu * iz + ix)),
        "rear_foot_liftoff": float(result.rear_foot_velocity[1] - opt.min_liftoff_speed),
        "landing_velocity": float(-landing_velocity[1] - opt.min_landing_speed),
    }, result


def _constraint_entries(problem: FreeGaitProblem, path: dict, impact_: dict, speed_residual):
    """The ``metrics["constraints"]`` entries of a free gait (worst margin, scale, unit, kind)."""
    from .constraints import group

    entries = {}
    for name, value in {**impact_, **path, "speed": speed_residual}.items():
        g = group(name)
        scale = problem.scales[name]
        margin = value * scale if name in path else value
        entries[name] = {"margin": float(margin), "scale": scale, "unit": g.unit, "type": g.kind}
    return entries


def build_free_gait(
    problem: FreeGaitProblem,
    solution: FreeSolution,
    warm_start: Any = None,
    wall_time: float = math.nan,
    stages: list[FreeStage] | None = None,
    options: Any = None,
    floquet: bool | None = None,
):
    """The :class:`~bipedknee.gait.result.Gait` of a solved free problem.

    Its samples are the integrated motion (:func:`integrate_intervals`) at ``check_points``
    equally spaced times; ``cost`` is the C_W of that motion (the collocated one is beside it in
    ``metrics["free_trajectory"]``); ``delta`` is None (:data:`NO_DELTA`); the collocation mesh
    (times, states, torques) is recorded so that :func:`check_free_gait` redoes the integration.

    Args:
        problem: The kept solve's problem (its mesh and torque-rate weight are recorded).
        solution: Its solution.
        warm_start: The virtual-constraint gait the solves started from.
        wall_time: Time of the whole free gait [s] (default: the solve's).
        stages: Every solve of :func:`~bipedknee.gait.free.solve_free`, recorded in ``metrics["free_trajectory"]``.
        options: The options the gait was asked with, recorded in the gait (default: the
            problem's).
        floquet: Measure the Floquet multipliers of the gait's closed loop under the tracking
            controller with its default gains
            (:func:`~bipedknee.gait.floquet.floquet_multipliers`: 19 simulated steps, 10-30 s)
            into ``metrics["stability"]["floquet"]`` (a record with ``max_modulus`` None and
            the reason when the closed loop falls). Default: when ``stages`` is given, that is
            for the kept gait of :func:`~bipedknee.gait.free.optimize_free`, not for the gaits
            of the starts that compete for it.
    """
    from .result import ACTUATORS, Gait, GaitSamples, robot_record

    biped, opt = problem.biped, problem.options
    check = integrate_intervals(problem, solution.z)
    u = problem.unpack(solution.z)
    T, d = u["period"], problem.step_length(solution.z)
    motion = _states_along(problem, check.theta, check.dtheta, check.torque)
    samples = GaitSamples(
        t=check.t.copy(),
        q=check.theta,
        dq=check.dtheta,
        ddq=np.array([dd for dd, _ in motion]),
        torque=check.torque,
        actuated_velocity=np.array([st.actuated_velocity for _, st in motion]),
        ground_reaction=np.array([st.ground_reaction for _, st in motion]),
    )
    impact_, result = impact_margins(problem, u["theta"][-1], u["dtheta"][-1], u["theta"][0])
    entries = _constraint_entries(problem, check.margins, impact_, d / T - problem.speed)
    energies = dict(zip(ACTUATORS, check.energies.tolist()))
    total = float(check.energies.sum())
    com = np.array([st.com for _, st in motion])
    metrics = {
        "energy": energies,
        "psi": {k: v / total if total > 0 else 0.0 for k, v in energies.items()},
        "delta_h": float(com[:, 1].max() - com[:, 1].min()),
        "impulse_norm": float(np.linalg.norm(result.impulse)),
        "max_torque": dict(zip(ACTUATORS, np.abs(samples.torque).max(axis=0).tolist())),
        "sigma_minus": float(result.sigma_minus),
        "theta_end": u["theta"][-1].tolist(),
        "parameters": {},
        "constraints": entries,
        "start": "virtual-constraint gait" if warm_start is not None else "given",
        "wall_time": float(solution.wall_time if not math.isfinite(wall_time) else wall_time),
        "optimizer": {
            "method": "IPOPT",
            "success": solution.status in (0, 1),
            "status": solution.status,
            "message": solution.message,
            "nit": solution.iterations,
            "nfev": problem.evaluations,
        },
        "stability": {"delta": None, "reason": NO_DELTA},
        "free_trajectory": {
            "scheme": SCHEME,
            "intervals": problem.mesh.intervals,
            "torque_rate_weight": opt.torque_rate_weight,
            "collocated_cost": solution.cost,
            "integrated_cost": check.integrated_cost,
            "objective": solution.objective,
            "state_miss": {"theta": check.state_miss[0], "dtheta": check.state_miss[1]},
            "warm_start_cost": None if warm_start is None else float(warm_start.cost),
            "warm_start_parameters": {}
            if warm_start is None
            else dict(warm_start.metrics["parameters"]),
            "warm_start_family": None if warm_start is None else warm_start.family,
            "stages": [s.to_dict() for s in stages or []],
            "mesh": {
                "t": (problem.mesh.fractions * T).tolist(),
                "q": u["theta"].tolist(),
                "dq": u["dtheta"].tolist(),
                "torque": u["torque"].tolist(),
                "power": u["power"].tolist(),
            },
        },
        "rear_foot_velocity": result.rear_foot_velocity.tolist(),
    }
    robot, robot_parameters, robot_urdf = robot_record(biped)
    gait = Gait(
        robot=robot,
        robot_parameters=robot_parameters,
        robot_urdf=robot_urdf,
        speed=float(d / T),
        step_length=float(d),
        period=float(T),
        cost=check.integrated_cost,
        delta=None,
        friction_coefficient=opt.friction_coefficient,
        virtual_constraints=None,
        samples=samples,
        impulse=result.impulse,
        metrics=metrics,
        options=(options or opt).to_dict(),
    )
    if floquet or (floquet is None and stages is not None):
        metrics["stability"]["floquet"] = stability_record(gait, biped)
    return gait


def stability_record(gait: Any, biped: Any) -> dict[str, Any]:
    """``metrics["stability"]["floquet"]`` of a free gait: its Floquet multipliers under the
    tracking controller with the default gains, or the reason they could not be measured."""
    from ..exceptions import BipedKneeError
    from .closed_loop import DEFAULT_GAINS
    from .floquet import floquet_failure, floquet_multipliers

    try:
        return floquet_multipliers(gait, robot=biped).to_dict()
    except (BipedKneeError, np.linalg.LinAlgError) as exc:  # a closed loop that falls
        return floquet_failure(exc, DEFAULT_GAINS, "tracking")


def free_record(metrics: Any, fail: Any) -> np.ndarray:
    """Check a gait file's ``metrics["free_trajectory"]`` and return its mesh as a decision
    vector's parts: ``(t, q, dq, torque, power)`` arrays; ``fail(reason)`` makes the error."""
    record = metrics.get("free_trajectory") if isinstance(metrics, dict) else None
    if not isinstance(record, dict):
        raise fail("a free gait (virtual_constraints null) needs metrics.free_trajectory")
    if record.get("scheme") != SCHEME:
        raise fail(
            f"metrics.free_trajectory.scheme is {record.get('scheme')!r}, expected {SCHEME!r}"
        )
    from .options import MAX_FREE_INTERVALS

    intervals = record.get("intervals")
    if (
        isinstance(intervals, bool)
        or not isinstance(intervals, int)
        or not (2 <= intervals <= MAX_FREE_INTERVALS)
    ):
        raise fail(
            f"metrics.free_trajectory.intervals is {intervals!r}, expected an integer in 2.."
            f"{MAX_FREE_INTERVALS} (MAX_FREE_INTERVALS)"
        )
    mesh = record.get("mesh")
    if not isinstance(mesh, dict):
        raise fail("metrics.free_trajectory.mesh is not a JSON object")
    n = 2 * intervals + 1
    out = []
    for key, width in (("t", None), ("q", 5), ("dq", 5), ("torque", 4), ("power", 4)):
        try:
            a = np.asarray(mesh.get(key), dtype=float)
        except (TypeError, ValueError):
            raise fail(f"metrics.free_trajectory.mesh.{key} is not an array of numbers") from None
        shape = (n,) if width is None else (n, width)
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise fail(
                f"metrics.free_trajectory.mesh.{key} has shape {a.shape} (or non-finite values), "
                f"expected {shape} finite numbers"
            )
        out.append(a)
    return out


def check_free_gait(gait: Any, biped: Any, tolerance: float = 1e-6, speed: float | None = None):
    """:meth:`Gait.check <bipedknee.gait.result.Gait.check>` of a free gait.

    The oracle of the virtual-constraint gaits evaluates their parameters, which a free gait has
    not; this check recomputes everything from the recorded collocation mesh and the samples:
    the collocation rows at the mesh (dynamics defects, periodicity through the impact, every
    kept constraint) must hold, the samples must be the per-interval integration of the recorded
    torques, and the margins recomputed from the samples with the plain model must agree with the
    stored ones and be feasible.

    Returns:
        A :class:`~bipedknee.gait.reference.GaitCheck`.
    """
    from ..model.biped import Biped
    from .constraints import max_violation
    from .options import GaitOptions
    from .reference import GaitCheck

    if not isinstance(biped, Biped):
        raise InvalidInput("robot", biped, "a Biped (see Gait.load_robot)")
    tolerance = as_positive(tolerance, "tolerance")
    stored_entries = gait.metrics["constraints"]
    if speed is None:
        speed = gait.speed - stored_entries["speed"]["margin"]
    t, q, dq, torque, power = free_record(
        dict(gait.metrics), lambda reason: InvalidInput("gait", "metrics", reason)
    )
    options = GaitOptions.from_kwargs(**{**dict(gait.options), "free_intervals": (len(t) - 1) // 2})
    problem = FreeGaitProblem(biped, speed, options)
    z = problem.pack(q, dq, torque, power, float(t[-1]))
    rows = problem.violation(z)
    check = integrate_intervals(problem, z, times=gait.samples.t)
    samples = gait.samples
    expected = {"q": check.theta, "dq": check.dtheta, "torque": check.torque}
    motion = _states_along(problem, samples.q, samples.dq, samples.torque)
    expected.update(ddq=np.array([dd for dd, _ in motion]),
                    actuated_velocity=np.array([st.actuated_velocity for _, st in motion]),
                    ground_reaction=np.array([st.ground_reaction for _, st in motion]))  # fmt: skip
    differences = {
        name: float(
            np.max(np.abs(getattr(samples, name) - value)) / max(np.max(np.abs(value)), 1e-12)
        )
        for name, value in expected.items()
    }
    worst_samples = max(differences, key=differences.get)
    path = path_margins(problem, samples.q, samples.dq, samples.torque, problem.step_length(z))
    impact_, _ = impact_margins(problem, q[-1], dq[-1], q[0])
    entries = _constraint_entries(problem, path, impact_, gait.step_length / gait.period - speed)
    worst = {k: e["margin"] / e["scale"] for k, e in entries.items()}
    stored = {k: stored_entries[k]["margin"] / stored_entries[k]["scale"]
              for k in worst if k in stored_entries}  # fmt: skip
    gaps = {k: abs(worst[k] - stored[k]) if k in stored else np.inf for k in worst}
    worst_group = max(gaps, key=gaps.get)
    ineq = [v for k, v in worst.items() if entries[k]["type"] == "ineq"]
    eq = [v for k, v in worst.items() if entries[k]["type"] == "eq"]
    violation = max_violation(np.array(ineq), np.array(eq))
    cost_gap = abs(check.integrated_cost - gait.cost) / abs(gait.cost)
    reason = ""
    if not rows <= options.feasibility_tolerance:
        reason = f"the recorded mesh violates the collocation rows by {rows:.3g} (scaled)"
    elif differences[worst_samples] > tolerance:
        reason = (
            f"samples {worst_samples} differ from the integrated motion by "
            f"{differences[worst_samples]:.3g} of their largest value"
        )
    elif not cost_gap <= tolerance:
        reason = f"cost {gait.cost:.6g} J/m differs from the integrated {check.integrated_cost:.6g}"
    elif not gaps[worst_group] <= tolerance:
        reason = (
            f"constraint {worst_group}: recomputed margin {worst[worst_group]:.6g}, stored "
            f"{stored.get(worst_group, np.nan):.6g} (normalised)"
        )
    elif not violation <= options.feasibility_tolerance:
        reason = f"infeasible: largest normalised violation {violation:.3g}"
    return GaitCheck(
        ok=not reason, reason=reason, worst=worst, stored=stored,
        disagreement=float(gaps[worst_group]), worst_group=worst_group,
        sample_disagreement=differences[worst_samples], worst_samples=worst_samples,
        max_violation=float(violation),
    )  # fmt: skip
