"""The exact Hessian of the free-trajectory problem's Lagrangian (:class:`FreeGaitProblem`).

IPOPT takes Newton steps on ``L = sigma f + sum_r lambda_r g_r`` when it is given
``nabla^2 L`` (``GaitOptions.free_hessian = "exact"``); the rows are those of
:func:`~bipedknee.gait.collocation_rows.compute_rows`.

**Where the nonlinearity is.** Every row is a function of per-point quantities: at each mesh
point the forward dynamics ddTheta of eq. (1), the ground reaction of eq. (2), the actuated
rates omega, the swing foot and its velocity
(:meth:`~bipedknee.model.derivatives.DerivativeEvaluator.path_batch`, functions of the point's
``y = (Theta, dTheta, Gamma)``); between the points the swing foot and omega at the Hermite interpolants ``s = S_a x_a + S_c x_c``
(:meth:`~bipedknee.model.derivatives.DerivativeEvaluator.kinematics_batch`, ``S`` depending on
``h = T / N``); the impact of eqs. (3)-(5) at the end point. The Hessian is then, by the chain rule:

* per point, ``sum_q w_q nabla^2 q`` with ``w_q = dL/dq`` the multiplier weights of each
  quantity, by differences of the analytic weighted Jacobian ``G(y) = sum_q w_q dq/dy`` (exact
  first derivatives) in ONE batched call over all the points and their perturbations;
* the outer terms of rows nonlinear in several quantities, analytically: the products
  ``Gamma_j omega_j`` of the power bounds, the clearance floor of eq. (35) in the foot's x and
  the step length d (the landing foot's x, coupling every point with the end point), the speed
  row ``d / T``, the period through ``h`` in the defects and the interpolants;
* the objective's torque-rate term, quadratic in Gamma times ``rho N / (v T^2)``.

**The differences.** Every quantity is linear in Gamma at a given state (``ddTheta = A^-1 (S^T
Gamma - ...)``), so no Gamma direction is differenced: the Gamma-Gamma blocks vanish and the
Gamma-state blocks are the Gamma rows of the state differences. The quantities are polynomials of
degree two in dTheta (the velocity products of the dynamics), the weighted Jacobian's dTheta part
therefore linear in dTheta: a one-sided difference along dTheta of any step is exact up to
round-off (:data:`RATE_STEP`). Along Theta, forward differences from the point itself
(:data:`FORWARD_ANGLE_STEP`, the problem's default) or central ones (:data:`ANGLE_STEP`); the foot
and omega are independent of dTheta or linear in it and the impact is linear in the pre-impact
rates, so only Theta is differenced for the interpolants and the impact.

**Structure.** Fixed by the layout: each point's 14 x 14 block, each interval's
``(x_a, x_c, T)`` block with its three torques, the end point's Theta against every point
(the clearance floor), the period against everything; every contribution is written as its full
symmetric block, and the lower triangle is kept with duplicates summed
(:class:`HessianBlocks`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import InvalidInput
from ..model.biped import LEG_EXCHANGE
from .collocation import BETWEEN_FRACTIONS, POINT_SIZE, POWER_SCALE, FreeGaitProblem
from .collocation_rows import _SIGNS, _Blocks, between_maps
from .constraints import CLEARANCE_SPANS

#: Step of the central differences along Theta [rad]: the weighted Jacobians are smooth (their
#: third derivatives of order one to ten), so the truncation error ``ANGLE_STEP^2 |G'''| / 6`` is
#: about 1e-10 of the entries and the round-off ``1e-16 |G| / ANGLE_STEP`` about 1e-11; far inside
#: the knee maps' ranges (the joint stops are bounds of the variables).
ANGLE_STEP = 1e-5

#: Step of the one-sided differences along Theta of ``differences="forward"`` [rad]: the error
#: ``FORWARD_ANGLE_STEP |G''| / 2`` is about 1e-7 of the entries and the round-off 1e-9, at two
#: thirds of the central differences' evaluations.
FORWARD_ANGLE_STEP = 1e-7

#: The differences along Theta of the Hessian (:func:`hessian_blocks`,
#: ``FreeGaitProblem.hessian_differences``): ``"central"`` (:data:`ANGLE_STEP`) or ``"forward"``
#: (:data:`FORWARD_ANGLE_STEP`). Forward is the problem's: measured on the revolute robot at
#: 1.0 m/s, 20 intervals, from the cubic gait, the same optimum in 52 iterations and 3.6 s of CPU
#: against 53 and 4.8 s with central ones.
DIFFERENCES = ("central", "forward")

#: Step of the one-sided differences along dTheta [rad/s]: the weighted Jacobian's dTheta part is
#: linear in dTheta (the quantities are quadratic in it), so the difference is exact for any step;
#: 0.1 rad/s, a few percent of a step's joint rates, keeps the round-off at 1e-15 of the entries.
RATE_STEP = 0.1

#: The torque-rate integral of one interval and joint, ``int_0^h |dGamma/dt|^2 dt h =
#: a^2 + a b + b^2 / 3`` with ``(a, b) = _RATE_MAP (Gamma_a, Gamma_m, Gamma_c)``: its Hessian.
_RATE_MAP = np.array([[-3.0, 4.0, -1.0], [4.0, -8.0, 4.0]])
_RATE_HESSIAN = _RATE_MAP.T @ np.array([[2.0, 1.0], [1.0, 2.0 / 3.0]]) @ _RATE_MAP


class HessianBlocks(_Blocks):
    """Dense blocks of a symmetric sparse matrix in a fixed order, folded to its lower triangle.

    Each block ``values[..., r, c]`` sits at rows ``rows[..., r]`` and columns ``cols[..., c]``;
    the blocks together are the whole symmetric matrix (an off-diagonal block is added with its
    transpose), so keeping the entries with ``row >= column`` and summing duplicates gives the
    lower triangle.
    """

    def add_pair(self, rows, cols, values) -> None:
        """A block and its transpose (a coupling of two different sets of variables)."""
        values = np.asarray(values, dtype=float)
        self.add(rows, cols, values)
        self.add(cols, rows, np.swapaxes(values, -1, -2))

    def raw_structure(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of every entry of every block, duplicates and both triangles kept."""
        return self.structure()


class LowerTriangle:
    """The map from a :class:`HessianBlocks` order of entries to the unique lower-triangle
    entries (fixed by the problem's layout)."""

    def __init__(self, blocks: HessianBlocks):
        rows, cols = blocks.raw_structure()
        self.keep = rows >= cols
        r, c = rows[self.keep], cols[self.keep]
        n = int(max(rows.max(), cols.max())) + 1
        keys, self.inverse = np.unique(r.astype(np.int64) * n + c, return_inverse=True)
        self.rows, self.cols = keys // n, keys % n
        self.size = len(keys)

    def values(self, blocks: HessianBlocks) -> np.ndarray:
        return np.bincount(self.inverse, weights=blocks.data()[self.keep], minlength=self.size)


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def _floor_second(x, d: float, clearance: float, start: float):
    """The clearance floor of eq. (35) (:func:`~bipedknee.gait.collocation_rows._clearance_floor`):
    its first derivatives in (x, d) and its second ones (xx, xd, dd), at abscissae x [m]."""
    x = np.asarray(x, dtype=float)
    span = (1.0 - start) * d
    u = (x - start * d) / span
    inside = (u > 0.0) & (u < 1.0)
    p1 = np.where(inside, 32.0 * clearance * u * (1.0 - u) * (1.0 - 2.0 * u), 0.0)
    p2 = np.where(inside, 32.0 * clearance * (1.0 - 6.0 * u + 6.0 * u * u), 0.0)
    ux, ud = 1.0 / span, -x / (span * d)
    uxd, udd = -1.0 / (span * d), 2.0 * x / (span * d * d)
    return p1 * ux, p1 * ud, p2 * ux * ux, p2 * ux * ud + p1 * uxd, p2 * ud * ud + p1 * udd


def hessian_blocks(
    problem: FreeGaitProblem,
    z: np.ndarray,
    lagrange: np.ndarray,
    obj_factor: float,
    differences: str = "central",
) -> HessianBlocks:
    """The blocks of ``nabla^2 (obj_factor f + lagrange . g)`` at z, in a fixed order.

    Args:
        problem: The free problem.
        z: The decision vector (the problem's units: rad, rad/s, N m, W, s), (n,).
        lagrange: The rows' multipliers, (m,).
        obj_factor: The objective's factor sigma.
        differences: The differences along Theta, one of :data:`DIFFERENCES`.

    Raises:
        InvalidInput: An unknown ``differences``.
    """
    if differences not in DIFFERENCES:
        raise InvalidInput("differences", differences, f"one of {', '.join(DIFFERENCES)}")
    opt, mesh = problem.options, problem.mesh
    N, n, nf = mesh.intervals, mesh.points, len(BETWEEN_FRACTIONS)
    T = float(z[-1])
    h = T / N
    ev = problem.derivatives
    base = problem._evaluate(z)
    paths = base["paths"]
    lam = np.asarray(lagrange, dtype=float)
    rows = problem._rows

    def multipliers(name: str) -> np.ndarray:
        start, stop, _ = rows[name]
        return lam[start:stop]

    Z = z[: problem.between_column].reshape(n, POINT_SIZE)
    cols = problem._point_columns
    tcol = problem.period_column
    end = n - 1
    a, m, c = np.arange(0, n - 1, 2), np.arange(1, n, 2), np.arange(2, n, 2)
    start = CLEARANCE_SPANS[opt.clearance_span]
    cl_scale = problem.scales["clearance"]
    mu = opt.friction_coefficient
    d = float(paths.swing_foot[end, 0])
    grad_d = paths.d_swing_foot[end, 0, :5]
    # ------------------------------------------------ multiplier weights of the point quantities
    lS = multipliers("simpson").reshape(N, 10)
    lH = multipliers("hermite").reshape(N, 10)
    wF = np.zeros((n, 10))  # dL/dF at each point, F = (dTheta, ddTheta)
    wF[a] += -h / 6.0 * lS - h / 8.0 * lH
    wF[m] += -4.0 * h / 6.0 * lS
    wF[c] += -h / 6.0 * lS + h / 8.0 * lH
    lf = multipliers("friction").reshape(n, 2) / problem.scales["friction"]
    wR = np.stack([lf[:, 1] - lf[:, 0], mu * (lf[:, 0] + lf[:, 1])], axis=1)
    w_omega = np.zeros((n, 4))
    if "motor_template" in rows:
        stall = opt.motor.stall_torque
        kw = stall / opt.motor.no_load_speed
        lm = multipliers("motor_template").reshape(n, 4, 4) / stall
        w_omega -= kw * lm @ _SIGNS[:, 1]
    lp = multipliers("power").reshape(n, 8)
    w_power = (lp[:, 4:] - lp[:, :4]) / POWER_SCALE  # on Gamma_j omega_j
    w_foot, w_foot_v = np.zeros((n, 2)), np.zeros((n, 2))
    inner = np.arange(1, n - 1)
    lc = multipliers("clearance") / cl_scale
    fx, fd, fxx, fxd, fdd = _floor_second(paths.swing_foot[inner, 0], d, opt.clearance, start)
    w_foot[inner, 1] += lc
    w_foot[inner, 0] -= lc * fx
    w_d = -float(lc @ fd)  # on d, the end point's foot x
    w_dd = -float(lc @ fdd)
    w_foot[end, 1] += multipliers("landing_height")[0] / cl_scale
    l_speed = multipliers("speed")[0] / problem.scales["speed"]
    w_d += l_speed / T
    if "step_length" in rows:
        w_d += multipliers("step_length")[0] / cl_scale
    w_foot_v[end, 1] -= multipliers("landing_velocity")[0] / problem.scales["landing_velocity"]
    # ------------------------------------------------ the interpolants between the points
    Wth, Wdth, Sa, Sc = between_maps(h)
    X = Z[:, :10]
    Xa, Xc = X[a], X[c]
    th = (Wth[None, :, 0, None] * Xa[:, None, :5] + Wth[None, :, 1, None] * h * Xa[:, None, 5:]
          + Wth[None, :, 2, None] * Xc[:, None, :5] + Wth[None, :, 3, None] * h * Xc[:, None, 5:])  # fmt: skip
    dth = ((Wdth[None, :, 0, None] * Xa[:, None, :5] + Wdth[None, :, 2, None] * Xc[:, None, :5]) / h
           + Wdth[None, :, 1, None] * Xa[:, None, 5:] + Wdth[None, :, 3, None] * Xc[:, None, 5:])  # fmt: skip
    lin = Wdth[None, :, 0, None] * Xa[:, None, :5] + Wdth[None, :, 2, None] * Xc[:, None, :5]
    St = np.concatenate([(Wth[None, :, 1, None] * Xa[:, None, 5:]
                          + Wth[None, :, 3, None] * Xc[:, None, 5:]) / N, -lin / (h * T)], axis=2)  # fmt: skip
    Stt = np.concatenate([np.zeros((N, nf, 5)), 2.0 * lin / (h * T * T)], axis=2)
    I5 = np.eye(5)
    dSa = np.array([np.kron(np.array([[0.0, w[1] / N], [-dw[0] / (h * T), 0.0]]), I5)
                    for w, dw in zip(Wth, Wdth)])  # fmt: skip
    dSc = np.array([np.kron(np.array([[0.0, w[3] / N], [-dw[2] / (h * T), 0.0]]), I5)
                    for w, dw in zip(Wth, Wdth)])  # fmt: skip
    L = problem._between_lagrange  # (nf, 3)
    gam = Z[:, 10:14]
    bgam = np.einsum("jp,kpv->kjv", L, np.stack([gam[a], gam[m], gam[c]], axis=1))
    lpb = multipliers("power_between").reshape(N, nf, 8)
    w_bpower = (lpb[..., 4:] - lpb[..., :4]) / POWER_SCALE  # on Gamma_j(s) omega_j(s)
    lcb = multipliers("clearance_between").reshape(N, nf) / cl_scale
    # ------------------------------------------------ one batched evaluation of the perturbations
    central = differences == "central"
    eps, rate = (ANGLE_STEP if central else FORWARD_ANGLE_STEP), RATE_STEP
    E5 = np.eye(5)
    offsets = [eps * E5, -eps * E5] if central else [eps * E5]
    k = 5 * len(offsets) + 5  # perturbed states a point
    # the configurations of a point: its own (shared by its 5 rate perturbations), then the
    # perturbed angles; the states in the order Theta perturbations, rate perturbations
    kc = 1 + 5 * len(offsets)
    pth = np.concatenate([Z[:, None, :5]] + [Z[:, None, :5] + o for o in offsets], axis=1)
    own = np.concatenate([np.arange(1, kc), np.zeros(5, dtype=int)])
    configuration = (kc * np.arange(n)[:, None] + own[None, :]).reshape(-1)
    pdth = np.concatenate([np.broadcast_to(Z[:, None, 5:10], (n, k - 5, 5)),
                           Z[:, None, 5:10] + rate * E5], axis=1)  # fmt: skip
    pgam = np.broadcast_to(gam[:, None, :], (n, k, 4))
    pp = ev.path_batch(pth.reshape(-1, 5), pdth.reshape(-1, 5), pgam.reshape(-1, 4),
                       configuration=configuration)  # fmt: skip

    def weighted(q, size):  # (n * size, ...) -> (n, size, ...): the states of each point
        return q.reshape(n, size, *q.shape[1:])

    def point_gradient(p, size):
        """G(y) = sum_q w_q dq/dy at (n, size) states of the points (Gamma unperturbed)."""
        dd = np.concatenate([weighted(p.d_theta, size), weighted(p.d_dtheta, size),
                             weighted(p.d_torques, size)], axis=3)  # fmt: skip
        w_om = w_omega + w_power * gam
        G = (np.einsum("pr,psrk->psk", wF[:, 5:], dd)
             + np.einsum("pr,psrk->psk", wR, weighted(p.d_ground_reaction, size))
             + np.einsum("pr,psrk->psk", w_om, weighted(p.d_actuated_velocity, size))
             + np.einsum("pr,psrk->psk", w_foot, weighted(p.d_swing_foot, size))
             + np.einsum("pr,psrk->psk", w_foot_v, weighted(p.d_swing_foot_velocity, size)))  # fmt: skip
        G[..., 10:14] += w_power[:, None, :] * weighted(p.actuated_velocity, size)
        return G

    w_foot[end, 0] += w_d  # the between rows' part is added below, before the point gradients
    # between: kinematics at s, s + eps e_l, s - eps e_l (Theta directions)
    kb = 1 + 5 * len(offsets)
    bth = np.concatenate([th[:, :, None]] + [th[:, :, None] + o for o in offsets], axis=2)
    bdth = np.broadcast_to(dth[:, :, None], (N, nf, kb, 5))
    kin = ev.kinematics_batch(bth.reshape(-1, 5), np.ascontiguousarray(bdth).reshape(-1, 5))
    bfoot = kin.foot.reshape(N, nf, kb, 2)
    bdfoot = kin.d_foot.reshape(N, nf, kb, 2, 5)
    bom = kin.d_omega.reshape(N, nf, kb, 4, 10)
    bx = bfoot[:, :, 0, 0]
    gx, gd, gxx, gxd, gdd = _floor_second(bx, d, opt.clearance, start)
    w_d_between = -float(np.sum(lcb * gd))
    w_dd += -float(np.sum(lcb * gdd))
    w_foot[end, 0] += w_d_between
    w_bfoot = np.stack([-lcb * gx, lcb], axis=2)  # (N, nf, 2)
    w_bom = w_bpower * bgam  # (N, nf, 4)
    Gs = np.einsum("kjr,kjsrv->kjsv", w_bom, bom)
    Gs[..., :5] += np.einsum("kjr,kjsrv->kjsv", w_bfoot, bdfoot)
    gs = Gs[:, :, 0]  # (N, nf, 10): dL/ds
    if central:
        Hs_cols = (Gs[:, :, 1:6] - Gs[:, :, 6:11]) / (2.0 * eps)  # (N, nf, 5 dirs, 10)
    else:
        Hs_cols = (Gs[:, :, 1:6] - Gs[:, :, :1]) / eps
    Hs = np.zeros((N, nf, 10, 10))
    Hs[..., :5, :5] = _sym(Hs_cols[..., :5])
    Hs[..., 5:, :5] = np.swapaxes(Hs_cols[..., 5:], -1, -2)
    Hs[..., :5, 5:] = Hs_cols[..., 5:]
    dfx = bdfoot[:, :, 0, 0]  # (N, nf, 5): d foot x / d Theta(s)
    Hs[..., :5, :5] -= (lcb * gxx)[..., None, None] * dfx[..., :, None] * dfx[..., None, :]
    # ------------------------------------------------ the point blocks
    pg = point_gradient(pp, k)  # (n, k, 14)
    g0 = point_gradient_base(paths, wF, wR, w_omega, w_power, gam, w_foot, w_foot_v)
    if central:
        H_th = (pg[:, 0:5] - pg[:, 5:10]) / (2.0 * eps)  # (n, 5 dirs, 14)
    else:
        H_th = (pg[:, 0:5] - g0[:, None]) / eps
    H_rate = (pg[:, k - 5 :] - g0[:, None]) / rate  # (n, 5 dirs, 14)
    Hp = np.zeros((n, 14, 14))
    Hp[:, :5, :5] = _sym(H_th[..., :5])
    Hp[:, 5:, :5] = np.swapaxes(H_th[..., 5:], -1, -2)
    Hp[:, :5, 5:] = H_th[..., 5:]
    Hp[:, 5:10, 5:10] = _sym(H_rate[..., 5:10])
    Hp[:, 10:, 5:10] = np.swapaxes(H_rate[..., 10:], -1, -2)
    Hp[:, 5:10, 10:] = H_rate[..., 10:]
    dfx_p = paths.d_swing_foot[inner, 0, :5]
    Hp[inner, :5, :5] -= (lc * fxx)[:, None, None] * dfx_p[:, :, None] * dfx_p[:, None, :]
    Hp[end, :5, :5] += w_dd * np.outer(grad_d, grad_d)
    Hp[end, :10, :10] += impact_hessian(problem, Z[end, :5], Z[end, 5:10], lam,
                                        None if central else base["impact"])  # fmt: skip
    B = HessianBlocks()
    B.add(cols[:, None, :14], cols[:, None, :14], Hp)
    end_th = cols[end, :5]
    B.add_pair(cols[inner, :5], np.broadcast_to(end_th, (n - 2, 5)),
               -(lc * fxd)[:, None, None] * dfx_p[:, :, None] * grad_d[None, None, :])  # fmt: skip
    # ------------------------------------------------ the period
    dF = np.zeros((n, 10, 14))
    dF[:, :5, 5:10] = np.eye(5)
    dF[:, 5:, :5], dF[:, 5:, 5:10], dF[:, 5:, 10:] = paths.d_theta, paths.d_dtheta, paths.d_torques
    tp = np.einsum("pr,prk->pk", wF, dF) / T  # the defects' h = T / N
    tp[end, :5] -= l_speed / (T * T) * grad_d
    tt = 2.0 * l_speed * d / T**3
    sigma = obj_factor / problem.cost_scale
    rho = opt.torque_rate_weight
    factor = rho * N / (problem.speed * T * T)
    G3 = np.stack([gam[a], gam[m], gam[c]], axis=1)  # (N, 3, 4)
    rate_grad = np.einsum("pq,kqv->kpv", _RATE_HESSIAN, G3)  # d total / d Gamma, per interval
    total = 0.5 * float(np.einsum("kpv,kpv->", G3, rate_grad))
    for i, idx in enumerate((a, m, c)):
        np.add.at(tp[:, 10:], idx, -2.0 * sigma * factor / T * rate_grad[:, i])
    tt += 6.0 * sigma * factor * total / (T * T)
    # ------------------------------------------------ between: map to (x_a, x_c, T)
    Ds = np.concatenate([np.broadcast_to(Sa, (N, nf, 10, 10)),
                         np.broadcast_to(Sc, (N, nf, 10, 10)), St[..., None]], axis=3)  # fmt: skip
    Hv = (np.swapaxes(Ds, -1, -2) @ Hs @ Ds).sum(axis=1)  # (N, 21, 21)
    Hv[:, :10, 20] += np.einsum("jsv,kjs->kv", dSa, gs)
    Hv[:, 10:20, 20] += np.einsum("jsv,kjs->kv", dSc, gs)
    Hv[:, 20, :20] = Hv[:, :20, 20]
    Hv[:, 20, 20] += np.einsum("kjs,kjs->k", gs, Stt)
    vcols = np.concatenate([cols[a, :10], cols[c, :10], np.full((N, 1), tcol)], axis=1)
    B.add(vcols, vcols, Hv)
    # Gamma_p j with the interpolant: w_bpower_j L_p d omega_j(s)/dv
    dom_v = np.einsum("kjrs,kjsv->kjrv", bom[:, :, 0], Ds)  # (N, nf, 4, 21)
    Hg = np.einsum("kjr,jp,kjrv->kprv", w_bpower, L, dom_v).reshape(N, 12, 21)
    gcols = np.concatenate([cols[a, 10:14], cols[m, 10:14], cols[c, 10:14]], axis=1)
    B.add_pair(gcols, vcols, Hg)
    # the clearance floor between the points against the end point's Theta
    dfx_v = np.einsum("kjs,kjsv->kjv", dfx, Ds[:, :, :5])  # (N, nf, 21)
    Hd = -np.einsum("kj,kjv,w->kvw", lcb * gxd, dfx_v, grad_d)
    B.add_pair(vcols, np.broadcast_to(end_th, (N, 5)), Hd)
    # the period against the points, and with itself
    B.add_pair(cols[:, :14], np.full((n, 1), tcol), tp[:, :, None])
    B.add([tcol], [tcol], [[tt]])
    # the objective's torque-rate term
    Q = sigma * factor * np.kron(_RATE_HESSIAN, np.eye(4))
    B.add(gcols, gcols, np.broadcast_to(Q, (N, 12, 12)))
    return B


def point_gradient_base(paths, wF, wR, w_omega, w_power, gam, w_foot, w_foot_v) -> np.ndarray:
    """G(y) = sum_q w_q dq/dy at the mesh points themselves (their cached paths), (n, 14)."""
    dd = np.concatenate([paths.d_theta, paths.d_dtheta, paths.d_torques], axis=2)
    G = (np.einsum("pr,prk->pk", wF[:, 5:], dd)
         + np.einsum("pr,prk->pk", wR, paths.d_ground_reaction)
         + np.einsum("pr,prk->pk", w_omega + w_power * gam, paths.d_actuated_velocity)
         + np.einsum("pr,prk->pk", w_foot, paths.d_swing_foot)
         + np.einsum("pr,prk->pk", w_foot_v, paths.d_swing_foot_velocity))  # fmt: skip
    G[:, 10:14] += w_power * paths.actuated_velocity
    return G


def impact_hessian(
    problem: FreeGaitProblem, theta, dtheta, lam: np.ndarray, base: Any = None
) -> np.ndarray:
    """``sum_r lambda_r nabla^2 g_r`` of the impact's rows (the periodicity of the rates, the
    impulse's friction cone, the rear foot's lift-off) in the end point's ``(Theta, dTheta-)``,
    (10, 10): central differences along Theta of the weighted analytic Jacobian, or forward ones
    from the impact ``base`` at the point when it is given (the rows' impact, by the same batched
    route); the perturbed impacts in one
    :meth:`~bipedknee.model.derivatives.DerivativeEvaluator.impact_batch`. The impact is linear
    in the pre-impact rates, so the rate-rate block is zero."""
    rows, opt = problem._rows, problem.options
    mu = opt.friction_coefficient

    def part(name):
        start, stop, _ = rows[name]
        return lam[start:stop]

    w_plus = -LEG_EXCHANGE.T @ part("periodic_rate")
    li = part("impulse_friction") / problem.scales["impulse_friction"]
    w_impulse = np.array([li[1] - li[0], mu * (li[0] + li[1])])
    w_rear = part("rear_foot_liftoff")[0] / problem.scales["rear_foot_liftoff"]
    ev = problem.derivatives

    def weighted(imp):  # (..., 10) of stacked or single impacts
        return (np.einsum("r,...rk->...k", w_plus, imp.d_dtheta_plus)
                + np.einsum("r,...rk->...k", w_impulse, imp.d_impulse)
                + w_rear * imp.d_rear_foot_velocity[..., 1, :])  # fmt: skip

    # the perturbed impacts in one batch (the rows' impact comes from the same batched route)
    E5 = np.eye(5)
    theta, dtheta = np.asarray(theta, dtype=float), np.asarray(dtheta, dtype=float)
    if base is None:
        offsets = np.concatenate([ANGLE_STEP * E5, -ANGLE_STEP * E5])
    else:
        offsets = FORWARD_ANGLE_STEP * E5
    G = weighted(ev.impact_batch(theta + offsets, np.broadcast_to(dtheta, offsets.shape)))
    if base is None:
        cols = ((G[:5] - G[5:]) / (2.0 * ANGLE_STEP)).T
    else:
        cols = ((G - weighted(base)) / FORWARD_ANGLE_STEP).T
    H = np.zeros((10, 10))
    H[:5, :5] = _sym(cols[:5])
    H[5:, :5] = cols[5:]
    H[:5, 5:] = cols[5:].T
    return H
