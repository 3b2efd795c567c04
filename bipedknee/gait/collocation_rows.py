"""The free-trajectory problem's rows and their Jacobian at a point (:class:`FreeGaitProblem`).

The layout of the problem (its variables, their bounds, the rows' ranges and bounds, the
objective) is :mod:`bipedknee.gait.collocation`'s; here are the values of the rows at a point
and the Jacobian's blocks (:func:`compute_rows`, computed for all the mesh points at once, as
that module describes): the Hermite-Simpson defects, the landing, the periodicity through the
impact, the speed, the friction cone, the motor template, the power bounds and the clearance at
the points and between them (:func:`between_maps`), the impact's rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.biped import LEG_EXCHANGE
from .collocation import (
    _DTH,
    _G,
    _P,
    _TH,
    BETWEEN_FRACTIONS,
    POINT_SIZE,
    POWER_SCALE,
    FreeGaitProblem,
    _hermite_slopes,
    _hermite_weights,
)
from .constraints import CLEARANCE_SPANS


class _Blocks:
    """Dense blocks of a sparse Jacobian, gathered in a fixed order (the structure never depends
    on the values, so it is expanded only when asked for).

    A block is ``values[..., r, c]`` at rows ``rows[..., r]`` and columns ``cols[..., c]`` with the
    same leading dimensions (none for one block, or a stack of blocks of one shape).
    """

    def __init__(self):
        self.index: list[tuple[Any, Any]] = []
        self.values: list[np.ndarray] = []

    def add(self, rows, cols, values) -> None:
        self.index.append((rows, cols))
        self.values.append(np.asarray(values, dtype=float))

    def structure(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = [], []
        for (r, c), v in zip(self.index, self.values):
            r, c = np.atleast_1d(np.asarray(r)), np.atleast_1d(np.asarray(c))
            shape = (*r.shape, c.shape[-1])
            if v.size != int(np.prod(shape)):
                raise ValueError(f"block of {r.shape} x {c.shape} with {v.shape} values")
            rows.append(np.broadcast_to(r[..., :, None], shape).ravel())
            cols.append(np.broadcast_to(c[..., None, :], shape).ravel())
        return np.concatenate(rows), np.concatenate(cols)

    def data(self) -> np.ndarray:
        return np.concatenate([v.ravel() for v in self.values])


@dataclass(frozen=True)
class _EndPoint:
    """The swing foot at the last mesh point (position and velocity with their derivatives)."""

    swing_foot: np.ndarray
    d_swing_foot: np.ndarray
    swing_foot_velocity: np.ndarray
    d_swing_foot_velocity: np.ndarray


#: Signs of the four linear rows of the motor template of one joint, ``(Gamma, omega)``.
_SIGNS = np.array([(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)])


def compute_rows(problem: FreeGaitProblem, z: np.ndarray) -> dict:
    """The constraint rows, the Jacobian's blocks and the objective of a problem at z, with the
    quantities the problem reads back (the paths at the points, the impact, the rates between
    them); :meth:`FreeGaitProblem._evaluate` caches them."""
    opt, mesh = problem.options, problem.mesh
    N, n = mesh.intervals, mesh.points
    T = float(z[-1])
    h = T / N
    ev = problem.derivatives
    Z = z[: problem.between_column].reshape(n, POINT_SIZE)
    paths = ev.path_batch(Z[:, _TH], Z[:, _DTH], Z[:, _G])
    end = n - 1
    th_end, dth_end = Z[end, _TH], Z[end, _DTH]
    imp = ev.impact_batch(th_end[None], dth_end[None]).state(0)
    g = np.empty(problem.m)
    B = _Blocks()
    tcol = problem.period_column
    cols = problem._point_columns  # (n, 18)
    zc = cols[:, :14]
    F = np.concatenate([Z[:, _DTH], paths.ddtheta], axis=1)
    dF = np.zeros((n, 10, 14))
    dF[:, :5, 5:10] = np.eye(5)
    dF[:, 5:, :5] = paths.d_theta
    dF[:, 5:, 5:10] = paths.d_dtheta
    dF[:, 5:, 10:] = paths.d_torques
    X = Z[:, :10]
    a, m, c = np.arange(0, n - 1, 2), np.arange(1, n, 2), np.arange(2, n, 2)
    eye = np.hstack([np.eye(10), np.zeros((10, 4))])
    tc = np.full((N, 1), tcol)
    # Hermite-Simpson defects
    rows = problem._rows["simpson"][0] + np.arange(10 * N).reshape(N, 10)
    g[rows] = X[c] - X[a] - h / 6.0 * (F[a] + 4.0 * F[m] + F[c])
    B.add(rows, zc[a], -eye - h / 6 * dF[a])
    B.add(rows, zc[m], -4.0 * h / 6 * dF[m])
    B.add(rows, zc[c], eye - h / 6 * dF[c])
    B.add(rows, tc, (-(F[a] + 4.0 * F[m] + F[c]) / (6.0 * N))[:, :, None])
    rows = problem._rows["hermite"][0] + np.arange(10 * N).reshape(N, 10)
    g[rows] = X[m] - 0.5 * (X[a] + X[c]) - h / 8.0 * (F[a] - F[c])
    B.add(rows, zc[a], -0.5 * eye - h / 8 * dF[a])
    B.add(rows, zc[m], np.broadcast_to(eye, (N, 10, 14)))
    B.add(rows, zc[c], -0.5 * eye + h / 8 * dF[c])
    B.add(rows, tc, (-(F[a] - F[c]) / (8.0 * N))[:, :, None])
    pe = _EndPoint(paths.swing_foot[end], paths.d_swing_foot[end],
                   paths.swing_foot_velocity[end], paths.d_swing_foot_velocity[end])  # fmt: skip
    cl_scale = problem.scales["clearance"]
    end_th = cols[end, _TH]
    # landing: the swing foot on the ground at the end of the step
    row = problem._rows["landing_height"][0]
    g[row] = pe.swing_foot[1] / cl_scale
    B.add([row], end_th, pe.d_swing_foot[1, :5] / cl_scale)
    # periodicity through the impact and the leg exchange
    rows = np.arange(*problem._rows["periodic_theta"][:2])
    g[rows] = Z[0, _TH] - LEG_EXCHANGE @ th_end
    B.add(rows, cols[0, _TH], np.eye(5))
    B.add(rows, end_th, -LEG_EXCHANGE)
    rows = np.arange(*problem._rows["periodic_rate"][:2])
    g[rows] = Z[0, _DTH] - LEG_EXCHANGE @ imp.dtheta_plus
    B.add(rows, cols[0, _DTH], np.eye(5))
    B.add(rows, cols[end, :10], -LEG_EXCHANGE @ imp.d_dtheta_plus)
    # speed d / T = v, d the landing foot's x
    d = float(pe.swing_foot[0])
    row = problem._rows["speed"][0]
    sc = problem.scales["speed"]
    g[row] = (d / T - problem.speed) / sc
    B.add([row], end_th, pe.d_swing_foot[0, :5] / (T * sc))
    B.add([row], [tcol], [-d / (T * T * sc)])
    if "step_length" in problem._rows:
        row = problem._rows["step_length"][0]
        g[row] = (d - opt.step_length) / cl_scale
        B.add([row], end_th, pe.d_swing_foot[0, :5] / cl_scale)
    # friction cone of the stance foot, eq. (33)
    mu, W = opt.friction_coefficient, problem.scales["friction"]
    R, dR = paths.ground_reaction, paths.d_ground_reaction
    rows = problem._rows["friction"][0] + np.arange(2 * n).reshape(n, 2)
    g[rows] = np.stack([mu * R[:, 1] - R[:, 0], mu * R[:, 1] + R[:, 0]], axis=1) / W
    B.add(rows, zc, np.stack([mu * dR[:, 1] - dR[:, 0], mu * dR[:, 1] + dR[:, 0]], axis=1) / W)
    om, dom = paths.actuated_velocity, paths.d_actuated_velocity  # (n, 4), (n, 4, 14)
    gam = Z[:, _G]
    # motor template |Gamma| + (stall / no_load) |omega| <= stall, as four linear rows a joint
    if "motor_template" in problem._rows:
        stall = opt.motor.stall_torque
        kw = stall / opt.motor.no_load_speed
        s0, s1 = _SIGNS[:, 0], _SIGNS[:, 1]
        rows = problem._rows["motor_template"][0] + np.arange(16 * n).reshape(n, 4, 4)
        g[rows] = (stall - s0 * gam[:, :, None] - s1 * kw * om[:, :, None]) / stall
        e = np.zeros((4, 14))
        e[np.arange(4), 10 + np.arange(4)] = 1.0
        block = -(s0[None, None, :, None] * e[None, :, None, :]
                  + s1[None, None, :, None] * kw * dom[:, :, None, :])  # fmt: skip
        B.add(rows.reshape(n, 16), zc, block.reshape(n, 16, 14) / stall)
    # power bounds p_j >= |Gamma_j omega_j|
    rows = problem._rows["power"][0] + np.arange(8 * n).reshape(n, 8)
    power = gam * om
    pw = Z[:, _P]
    g[rows] = np.concatenate([pw - power, pw + power], axis=1) / POWER_SCALE
    dpow = gam[:, :, None] * dom
    dpow[:, :, 10:14] += om[:, :, None] * np.eye(4)
    block = np.zeros((n, 8, POINT_SIZE))
    block[:, :4, :14], block[:, 4:, :14] = -dpow, dpow
    block[:, :4, 14:], block[:, 4:, 14:] = np.eye(4), np.eye(4)
    B.add(rows, cols, block / POWER_SCALE)
    # clearance of eq. (35) at the inner points
    start = CLEARANCE_SPANS[opt.clearance_span]
    dd = pe.d_swing_foot[0, :5]
    inner = np.arange(1, n - 1)
    foot = paths.swing_foot[inner]
    dfoot = paths.d_swing_foot[inner, :, :5]
    floor, dfloor_dx, dfloor_dd = _clearance_floor(foot[:, 0], d, opt.clearance, start)
    rows = problem._rows["clearance"][0] + inner[:, None] - 1
    g[rows[:, 0]] = (foot[:, 1] - floor) / cl_scale
    B.add(rows, cols[inner, :5],
          ((dfoot[:, 1] - dfloor_dx[:, None] * dfoot[:, 0]) / cl_scale)[:, None, :])  # fmt: skip
    B.add(rows, np.broadcast_to(end_th, (n - 2, 5)),
          (-dfloor_dd[:, None] * dd / cl_scale)[:, None, :])  # fmt: skip
    # ... and between the points, on the interpolants: clearance and power bounds
    nf = len(BETWEEN_FRACTIONS)
    Wth, Wdth, Sa, Sc = between_maps(h)  # (nf, 2, 5) weights; (nf, 10, 10) maps
    th = (np.einsum("j,kv->kjv", Wth[:, 0], X[a, :5]) + np.einsum("j,kv->kjv", Wth[:, 1] * h, X[a, 5:])
          + np.einsum("j,kv->kjv", Wth[:, 2], X[c, :5]) + np.einsum("j,kv->kjv", Wth[:, 3] * h, X[c, 5:]))  # fmt: skip
    dth = (np.einsum("j,kv->kjv", Wdth[:, 0] / h, X[a, :5]) + np.einsum("j,kv->kjv", Wdth[:, 1], X[a, 5:])
           + np.einsum("j,kv->kjv", Wdth[:, 2] / h, X[c, :5]) + np.einsum("j,kv->kjv", Wdth[:, 3], X[c, 5:]))  # fmt: skip
    # d(Theta(s), dTheta(s)) / dT at fixed states
    St = np.concatenate([
        (np.einsum("j,kv->kjv", Wth[:, 1], X[a, 5:]) + np.einsum("j,kv->kjv", Wth[:, 3], X[c, 5:])) / N,
        -(np.einsum("j,kv->kjv", Wdth[:, 0], X[a, :5]) + np.einsum("j,kv->kjv", Wdth[:, 2], X[c, :5])) / (h * T),
    ], axis=2)  # fmt: skip
    kin = ev.kinematics_batch(th.reshape(-1, 5), dth.reshape(-1, 5))
    bfoot = kin.foot.reshape(N, nf, 2)
    bjac = kin.d_foot.reshape(N, nf, 2, 5)
    omegas = kin.omega.reshape(N, nf, 4)
    bdom = kin.d_omega.reshape(N, nf, 4, 10)
    floor, dfloor_dx, dfloor_dd = _clearance_floor(bfoot[..., 0], d, opt.clearance, start)
    rows = problem._rows["clearance_between"][0] + np.arange(N * nf).reshape(N, nf, 1)
    g[rows[..., 0]] = (bfoot[..., 1] - floor) / cl_scale
    dg = np.zeros((N, nf, 10))
    dg[..., :5] = (bjac[..., 1, :] - dfloor_dx[..., None] * bjac[..., 0, :]) / cl_scale
    ca = np.broadcast_to(zc[a, None, :10], (N, nf, 10))
    cc = np.broadcast_to(zc[c, None, :10], (N, nf, 10))
    B.add(rows, ca, np.einsum("kjv,jvw->kjw", dg, Sa)[:, :, None, :])
    B.add(rows, cc, np.einsum("kjv,jvw->kjw", dg, Sc)[:, :, None, :])
    B.add(rows, np.broadcast_to(end_th, (N, nf, 5)),
          (-dfloor_dd[..., None] * dd / cl_scale)[:, :, None, :])  # fmt: skip
    B.add(rows, np.full((N, nf, 1), tcol), np.einsum("kjv,kjv->kj", dg, St)[..., None, None])
    # power bounds p -+ Gamma(s) omega(s) >= 0
    L = problem._between_lagrange  # (nf, 3)
    bgam = (np.einsum("j,kv->kjv", L[:, 0], gam[a]) + np.einsum("j,kv->kjv", L[:, 1], gam[m])
            + np.einsum("j,kv->kjv", L[:, 2], gam[c]))  # fmt: skip
    bpower = bgam * omegas
    Zb = z[problem.between_column : -1].reshape(N, nf, 4)
    rows = problem._rows["power_between"][0] + np.arange(8 * N * nf).reshape(N, nf, 8)
    g[rows] = np.concatenate([Zb - bpower, Zb + bpower], axis=2) / POWER_SCALE
    sign = np.concatenate([-np.ones(4), np.ones(4)])[:, None]
    dps = bgam[..., None] * bdom  # (N, nf, 4, 10)
    twice = lambda x: np.concatenate([x, x], axis=2)  # noqa: E731
    B.add(rows, ca, sign * twice(np.einsum("kjiv,jvw->kjiw", dps, Sa)) / POWER_SCALE)
    B.add(rows, cc, sign * twice(np.einsum("kjiv,jvw->kjiw", dps, Sc)) / POWER_SCALE)
    B.add(rows, np.full((N, nf, 1), tcol),
          sign * twice(np.einsum("kjiv,kjv->kji", dps, St)[..., None]) / POWER_SCALE)  # fmt: skip
    diag = np.eye(4)
    for col_point, weight in ((a, L[:, 0]), (m, L[:, 1]), (c, L[:, 2])):
        dg_gam = (weight[None, :, None] * omegas)[..., None] * diag  # (N, nf, 4, 4)
        B.add(rows, np.broadcast_to(cols[col_point, None, _G], (N, nf, 4)),
              sign * twice(dg_gam) / POWER_SCALE)  # fmt: skip
    pcols = problem.between_column + np.arange(4 * N * nf).reshape(N, nf, 4)
    B.add(rows, pcols, np.broadcast_to(np.vstack([diag, diag]) / POWER_SCALE, (N, nf, 8, 4)))
    # the impact: impulse friction (eq. 34), lift-off of the rear foot, landing speed
    rows = np.arange(*problem._rows["impulse_friction"][:2])
    sc = problem.scales["impulse_friction"]
    Ix, Iz = imp.impulse
    g[rows] = np.array([mu * Iz - Ix, mu * Iz + Ix]) / sc
    dI = imp.d_impulse
    B.add(rows, cols[end, :10], np.vstack([mu * dI[1] - dI[0], mu * dI[1] + dI[0]]) / sc)
    row = problem._rows["rear_foot_liftoff"][0]
    sc = problem.scales["rear_foot_liftoff"]
    g[row] = (imp.rear_foot_velocity[1] - opt.min_liftoff_speed) / sc
    B.add([row], cols[end, :10], imp.d_rear_foot_velocity[1] / sc)
    row = problem._rows["landing_velocity"][0]
    sc = problem.scales["landing_velocity"]
    g[row] = (-pe.swing_foot_velocity[1] - opt.min_landing_speed) / sc
    B.add([row], cols[end, :10], -pe.d_swing_foot_velocity[1, :10] / sc)
    row = problem._rows["step_angle"][0]
    sc = problem.scales["step_angle"]
    g[row] = (Z[0, 4] - th_end[4] - opt.min_step_angle) / sc
    B.add([row], [cols[0, 4], cols[end, 4]], [1.0 / sc, -1.0 / sc])
    # objective
    f, grad = problem._objective(z)
    return {"g": g, "blocks": B, "f": f, "grad": grad, "paths": paths, "impact": imp,
            "between_velocity": omegas}  # fmt: skip


def between_maps(h: float):
    """Hermite weights and slopes at :data:`BETWEEN_FRACTIONS` ((nf, 4) each) and the maps
    ``d(Theta(s), dTheta(s)) / d x_a`` and ``/ d x_c`` on an interval of length h, (nf, 10, 10)."""
    Wth = np.array([_hermite_weights(s) for s in BETWEEN_FRACTIONS])
    Wdth = np.array([_hermite_slopes(s) for s in BETWEEN_FRACTIONS])
    I5 = np.eye(5)
    Sa = np.array([np.kron(np.array([[w[0], w[1] * h], [dw[0] / h, dw[1]]]), I5)
                   for w, dw in zip(Wth, Wdth)])  # fmt: skip
    Sc = np.array([np.kron(np.array([[w[2], w[3] * h], [dw[2] / h, dw[3]]]), I5)
                   for w, dw in zip(Wth, Wdth)])  # fmt: skip
    return Wth, Wdth, Sa, Sc


def _clearance_floor(x, d: float, h: float, start: float):
    """The quartic floor of eq. (35) (as :func:`bipedknee.gait.constraints.clearance_floor`) and
    its derivatives with respect to x and d, at the swing-foot abscissae x [m] (any shape)."""
    x = np.asarray(x, dtype=float)
    span = (1.0 - start) * d
    u = (x - start * d) / span
    inside = (u > 0.0) & (u < 1.0)
    value = np.where(inside, 16.0 * h * u * u * (1.0 - u) ** 2, 0.0)
    dv_du = np.where(inside, 32.0 * h * u * (1.0 - u) * (1.0 - 2.0 * u), 0.0)
    return value, dv_du / span, dv_du * (-x / (span * d))
