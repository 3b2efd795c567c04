"""Kernels of the boundary of a step: the inverse geometric model, the impact operators and the
initial state after impact and leg exchange."""

from __future__ import annotations

import numpy as np

from ._jit import kernel, solve_in_place
from .layout import ImpactRow

#: |dq1+| per unit |dq1-| below which the next step's initial slopes are left at 0 (they divide
#: by dq1+): a numerical guard; the post-impact-rate margin fails long before it.
SLOPE_RATE_GUARD = 1e-9

_ROWS, _DX = int(ImpactRow.WIDTH), int(ImpactRow.DX_PLUS)  # as plain integers (array shapes)


@kernel
def inverse_geometry(hip, d, knees, q5):
    """Theta at impact with both feet on the ground, the swing foot at (d, 0) (inverse
    geometric model, see ``GaitProblem.final_configurations``).

    Args:
        hip: Hip position relative to the foot of a leg with the shin vertical, at each knee angle
            (stance and swing leg of each step interleaved), (2B, 2) [m].
        d: Step lengths, (B,) [m].
        knees: (theta1, theta4) at impact, (B, 2) [rad].
        q5: Trunk angle at impact, (B,) [rad].

    Returns:
        ``(theta (B, 5), reachable (B,), lower (B,), upper (B,))``: the legs reach both feet for
        step lengths in (lower, upper) [m].
    """
    nb = d.shape[0]
    theta = np.empty((nb, 5))
    reach = np.empty(nb, dtype=np.bool_)
    lower = np.empty(nb)
    upper = np.empty(nb)
    for b in range(nb):
        hx1, hz1 = hip[2 * b, 0], hip[2 * b, 1]
        hx4, hz4 = hip[2 * b + 1, 0], hip[2 * b + 1, 1]
        L1, L4 = np.hypot(hx1, hz1), np.hypot(hx4, hz4)
        psi1, psi4 = np.arctan2(-hx1, hz1), np.arctan2(-hx4, hz4)
        lower[b], upper[b] = abs(L1 - L4), L1 + L4
        reach[b] = lower[b] < d[b] < upper[b]
        hx = (L1 * L1 - L4 * L4 + d[b] * d[b]) / (2.0 * d[b])
        hz = np.sqrt(max(L1 * L1 - hx * hx, 0.0))
        q1 = np.arctan2(-hx, hz) - psi1
        q4 = np.arctan2(-(hx - d[b]), hz) - psi4
        q2, q3 = q1 - knees[b, 0], q4 - knees[b, 1]
        theta[b, 0] = knees[b, 0]
        theta[b, 1] = q5[b] - q2
        theta[b, 2] = q5[b] - q3
        theta[b, 3] = knees[b, 1]
        theta[b, 4] = q1
    return theta, reach, lower, upper


@kernel
def impact_operators(J, M, J1, J2):
    """Impact per unit pre-impact velocity (eqs. 3-5) at U configurations of single support.

    The extended coordinates are ``X_e = (Theta, x_h, z_h)``: ``J_e = dX/dX_e`` (the angle rows
    of J, the identity on the base), ``A_e = J_e^T M J_e`` and the foot Jacobians
    ``J_Ri = J_i J_e``. Before impact the stance foot is still, so ``dX_e- = E dTheta-`` with
    ``E = (I_5; -J_R1[:, :5])``; the impulse and ``dX_e+`` solve
    ``A_e (dX_e+ - dX_e-) = J_R2^T I``, ``J_R2 dX_e+ = 0`` (as
    :func:`~bipedknee.model.impact.impulsive_response`).

    Args:
        J: Tree Jacobians dX/dTheta (base rows unused), (U, nx, 5).
        M: Tree mass matrices, (U, nx, nx).
        J1, J2: Stance- and swing-foot Jacobians (LOCAL_WORLD_ALIGNED), (U, 6, nx).

    Returns:
        ``(operators (U, 13, 5), ok (U,))``: the operators map dTheta- to (impulse [N s] (2),
        dX_e+ (7), rear-foot velocity after (2), landing-foot velocity before the impact (2));
        ``ok`` is False where the impact system is singular.
    """
    nu, nx = M.shape[0], M.shape[1]
    out = np.empty((nu, _ROWS, 5))
    ok = np.ones(nu, dtype=np.bool_)
    Je = np.zeros((nx, 7))
    MJ = np.empty((nx, 7))
    A = np.empty((7, 7))
    R1 = np.empty((2, 7))
    R2 = np.empty((2, 7))
    E = np.empty((7, 5))
    X = np.empty((7, 2))  # A^-1 J_R2^T
    S = np.empty((2, 2))
    I = np.empty((2, 5))
    for u in range(nu):
        for i in range(2, nx):
            for j in range(5):
                Je[i, j] = J[u, i, j]
        Je[0, 5] = 1.0
        Je[1, 6] = 1.0
        for i in range(nx):
            for c in range(7):
                acc = 0.0
                for k in range(nx):
                    acc += M[u, i, k] * Je[k, c]
                MJ[i, c] = acc
        for r in range(7):
            for c in range(7):
                acc = 0.0
                for k in range(nx):
                    acc += Je[k, r] * MJ[k, c]
                A[r, c] = acc
        for k in range(2):
            for c in range(7):
                a1 = 0.0
                a2 = 0.0
                for i in range(nx):
                    a1 += J1[u, 2 * k, i] * Je[i, c]
                    a2 += J2[u, 2 * k, i] * Je[i, c]
                R1[k, c] = a1
                R2[k, c] = a2
        for r in range(5):
            for c in range(5):
                E[r, c] = 1.0 if r == c else 0.0
        for k in range(2):
            for c in range(5):
                E[5 + k, c] = -R1[k, c]
        for r in range(7):
            for k in range(2):
                X[r, k] = R2[k, r]
        if not solve_in_place(A, X):
            ok[u] = False
            continue
        for k in range(2):
            for c in range(2):
                acc = 0.0
                for r in range(7):
                    acc += R2[k, r] * X[r, c]
                S[k, c] = acc
            for c in range(5):
                acc = 0.0
                for r in range(7):
                    acc += R2[k, r] * E[r, c]
                I[k, c] = -acc
                out[u, ImpactRow.LANDING_VELOCITY + k, c] = acc  # J_R2 E
        if not solve_in_place(S, I):
            ok[u] = False
            continue
        for c in range(5):
            for r in range(7):
                plus = E[r, c] + X[r, 0] * I[0, c] + X[r, 1] * I[1, c]
                out[u, _DX + r, c] = plus
            for k in range(2):
                out[u, ImpactRow.IMPULSE + k, c] = I[k, c]
                acc = 0.0
                for r in range(7):
                    acc += R1[k, r] * out[u, _DX + r, c]
                out[u, ImpactRow.REAR_VELOCITY + k, c] = acc
    return out, ok


@kernel
def boundary(theta_end, slope_end, operators, index, leg):
    """The boundary of B steps from their final configurations and the impact (eqs. 4-5).

    Args:
        theta_end: Configuration at impact, (B, 5) [rad].
        slope_end: d theta / d q1 at the end of the step, (B, 4).
        operators: Impact operators of :func:`impact_operators`, (U, 13, 5).
        index: Operator of each step, (B,); -1 for a step without one (its outputs are NaN).
        leg: The leg exchange, (5, 5).

    Returns:
        ``(impact (B, 13), theta_start (B, 5), w (B, 5), slope_start (B, 4))``: the impact per
        unit pre-impact rate ``dq1- = -1 rad/s`` (impulse, dX_e+, rear-foot and landing-foot
        velocities), the configuration and ``dTheta+`` after the leg exchange, and the slopes
        ``dTheta+ / dq1+`` at the start of the next step (0 where ``dq1+`` vanishes).
    """
    nb = theta_end.shape[0]
    impact = np.empty((nb, _ROWS))
    impact[:] = np.nan  # (np.full would compile an implementation of its own)
    theta_start = np.empty((nb, 5))
    w = np.empty((nb, 5))
    w[:] = np.nan
    slope_start = np.zeros((nb, 4))
    dtheta = np.empty(5)
    for b in range(nb):
        for r in range(5):
            acc = 0.0
            for c in range(5):
                acc += leg[r, c] * theta_end[b, c]
            theta_start[b, r] = acc
        u = index[b]
        if u < 0:
            continue
        for c in range(4):
            dtheta[c] = -slope_end[b, c]
        dtheta[4] = -1.0
        for r in range(_ROWS):
            acc = 0.0
            for c in range(5):
                acc += operators[u, r, c] * dtheta[c]
            impact[b, r] = acc
        for r in range(5):
            acc = 0.0
            for c in range(5):
                acc += leg[r, c] * impact[b, _DX + c]
            w[b, r] = acc
        if abs(w[b, 4]) > SLOPE_RATE_GUARD:
            for c in range(4):
                slope_start[b, c] = w[b, c] / w[b, 4]
    return impact, theta_start, w, slope_start
