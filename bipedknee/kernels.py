"""Compiled array kernels of the optimiser's evaluation (Numba).

One evaluation of a step makes about a hundred Pinocchio calls of a microsecond each; the array
work around them (virtual constraints, the reduction to the seed's coordinates, the zero
dynamics, torques and some two thousand constraint margins) took ten times as long as NumPy
operations on small arrays, each paying its own dispatch. These kernels do that work in
compiled loops, for all the steps of a batch in one call each.

Every kernel is the compiled twin of a readable NumPy function, which stays the reference and
the public API, and the tests hold each pair to 1e-12 of each other:

* :func:`hermite_path`: :func:`~bipedknee.trajectory.hermite_coefficients` and
  :func:`~bipedknee.trajectory.polynomial_path` on the Chebyshev grid of each step;
* :func:`angles`: ``FastSingleSupport`` tree angles, their Jacobian and drift from the knee maps;
* :func:`profile_post`: the reduction of Pinocchio's tree quantities to a
  :class:`~bipedknee.reduction.PathProfile`;
* :func:`step_margins`: :func:`~bipedknee.zero_dynamics.zero_dynamics`, the torques, the
  integrals (:func:`~bipedknee.zero_dynamics.integrate_abs`) and every margin.

Compiled code is cached on disk (``cache=True``), so only the first import on a machine pays the
compilation (about half a minute); the kernels release the GIL.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}

#: Canonical order of the margin groups written by :func:`step_margins`.
MARGIN_GROUPS = (
    "step_angle",
    "post_impact_rate",
    "f_positive",
    "q1_rate",
    "friction",
    "impulse_friction",
    "clearance",
    "rear_foot_liftoff",
    "landing_velocity",
    "joint_limits",
    "motor_template",
    "max_delta",
    "speed",
)


def margin_sizes(points: int) -> dict[str, int]:
    """Number of margins of each group for ``points`` check points along the step."""
    m = points
    return {
        "step_angle": 1,
        "post_impact_rate": 1,
        "f_positive": m,
        "q1_rate": m,
        "friction": m,
        "impulse_friction": 2,
        "clearance": m - 2,
        "rear_foot_liftoff": 1,
        "landing_velocity": 1,
        "joint_limits": 4 * m,
        "motor_template": 4 * m,
        "max_delta": 1,
        "speed": 1,
    }


@njit(**_JIT)
def hermite_path(q1s, q1e, y0, m0, y1, m1, s):
    """Cubic Hermite virtual constraints of B steps and Theta(q1) with two q1-derivatives.

    Args:
        q1s, q1e: q1 at the start and end of each step, (B,) [rad].
        y0, m0, y1, m1: theta1..4 and slopes at the start and end, (B, 4).
        s: Chebyshev-Lobatto nodes on [-1, 1] from +1 down to -1, (n,).

    Returns:
        ``(coefficients (B, 4, 4), q1 (B, n), theta (B, n, 5), d1 (B, n, 5), d2 (B, n, 5))``.
    """
    nb, n = q1s.shape[0], s.shape[0]
    coef = np.empty((nb, 4, 4))
    q1 = np.empty((nb, n))
    th = np.empty((nb, n, 5))
    d1 = np.empty((nb, n, 5))
    d2 = np.empty((nb, n, 5))
    for b in range(nb):
        q0 = q1s[b]
        h = q1e[b] - q0
        for j in range(4):
            secant = (y1[b, j] - y0[b, j]) / h
            c2 = (3.0 * secant - 2.0 * m0[b, j] - m1[b, j]) / h
            c3 = (m0[b, j] + m1[b, j] - 2.0 * secant) / (h * h)
            coef[b, j, 0] = y0[b, j] - q0 * (m0[b, j] - q0 * (c2 - q0 * c3))
            coef[b, j, 1] = m0[b, j] - q0 * (2.0 * c2 - 3.0 * q0 * c3)
            coef[b, j, 2] = c2 - 3.0 * q0 * c3
            coef[b, j, 3] = c3
        for i in range(n):
            q = q1e[b] + 0.5 * (s[i] + 1.0) * (q0 - q1e[b])
            q1[b, i] = q
            for j in range(4):
                a0, a1, a2, a3 = coef[b, j, 0], coef[b, j, 1], coef[b, j, 2], coef[b, j, 3]
                th[b, i, j] = a0 + q * (a1 + q * (a2 + q * a3))
                d1[b, i, j] = a1 + q * (2.0 * a2 + q * 3.0 * a3)
                d2[b, i, j] = 2.0 * a2 + 6.0 * q * a3
            th[b, i, 4] = q
            d1[b, i, 4] = 1.0
            d2[b, i, 4] = 0.0
    return coef, q1, th, d1, d2


@njit(**_JIT)
def angles(ys, dys, ddys, A_y, cheb, counts, bounds, cols, A_k):
    """Tree angles X (base left at 0), Jacobians J = dX/dTheta, and path velocities.

    ``X = Theta A_y + sum_k k(theta_k) A_k`` with the knee joints ``k`` of every nonlinear knee
    interpolated by its Chebyshev series (``KneeMap``); ``DX = J y'``, ``DDX = J y'' + b`` with
    the knee drift ``b = k''(theta) theta'^2 A_k``.

    Args:
        ys, dys, ddys: Path points and their first two path derivatives, (N, 5).
        A_y: Linear part, (5, nx).
        cheb: Stacked Chebyshev coefficients of each knee map (values, first and second
            derivatives), (K, degree + 1, 3 kmax).
        counts: Number of tree joints of each knee map, (K,).
        bounds: Interpolated knee range of each map, (K, 2) [rad].
        cols: Theta column of each knee angle, (K,).
        A_k: Rows of each map's joints in X, (K, kmax, nx).

    Returns:
        ``(X (N, nx), J (N, nx, 5), DX (N, nx), DDX (N, nx), bad)`` where ``bad`` is the index of
        the first point whose knee angle lies outside its map (-1 if none).
    """
    npt, nx = ys.shape[0], A_y.shape[1]
    X = np.zeros((npt, nx))
    J = np.empty((npt, nx, 5))
    DX = np.zeros((npt, nx))
    DDX = np.zeros((npt, nx))
    bad = -1
    ncoef = cheb.shape[1]
    basis = np.empty(ncoef)
    for p in range(npt):
        for i in range(nx):
            x = 0.0
            for j in range(5):
                x += ys[p, j] * A_y[j, i]
                J[p, i, j] = A_y[j, i]
            X[p, i] = x
        for k in range(cheb.shape[0]):
            lo, hi = bounds[k, 0], bounds[k, 1]
            col = cols[k]
            s = (2.0 * ys[p, col] - lo - hi) / (hi - lo)
            if not abs(s) <= 1.0 + 1e-12:
                if bad < 0:
                    bad = p
                s = 1.0 if s > 0 else -1.0
            # T_0..T_deg(s) by the three-term recurrence
            basis[0] = 1.0
            if ncoef > 1:
                basis[1] = s
            for c in range(2, ncoef):
                basis[c] = 2.0 * s * basis[c - 1] - basis[c - 2]
            nk = counts[k]
            slope = dys[p, col]
            for r in range(nk):
                v = 0.0
                dv = 0.0
                d2v = 0.0
                for c in range(ncoef):
                    v += basis[c] * cheb[k, c, r]
                    dv += basis[c] * cheb[k, c, nk + r]
                    d2v += basis[c] * cheb[k, c, 2 * nk + r]
                drift = d2v * slope * slope
                for i in range(nx):
                    a = A_k[k, r, i]
                    X[p, i] += v * a
                    J[p, i, col] += dv * a
                    DDX[p, i] += drift * a
        for i in range(2, nx):
            dx = 0.0
            ddx = 0.0
            for j in range(5):
                dx += J[p, i, j] * dys[p, j]
                ddx += J[p, i, j] * ddys[p, j]
            DX[p, i] = dx
            DDX[p, i] += ddx
        DX[p, 0] = DX[p, 1] = DDX[p, 0] = DDX[p, 1] = 0.0
    return X, J, DX, DDX, bad


@njit(**_JIT)
def profile_post(X, J, DX, tau, mdx, jcom, jfoot, pstance, pswing, afoot, mass, gravity, S):
    """Reduce Pinocchio's tree quantities (base at rest) to a path profile in Theta.

    The compiled body of ``FastSingleSupport.profile`` after its Pinocchio calls (see there for
    the Galilean argument). X, J and DX are completed in place with the base rows.

    Args:
        X, J, DX: From :func:`angles`, (N, nx), (N, nx, 5), (N, nx).
        tau, mdx: ``rnea(X, DX, DDX)`` and ``rnea(X, 0, DX)`` with the base at rest, (N, nx).
        jcom: CoM Jacobians, (N, 3, nx). The CoM position follows from them: q1 at fixed
            (theta1..theta4) turns the whole robot about the stance foot at the origin, so
            ``(x_G, z_G) = (dz_G/dq1, -dx_G/dq1)``.
        jfoot: Stance-foot Jacobians (LOCAL_WORLD_ALIGNED), (N, 6, nx).
        pstance, pswing: Stance- and swing-foot positions relative to the base, (N, 3).
        afoot: Classical acceleration of the stance foot with the base at rest, (N, 3).
        mass: Total mass [kg]. gravity: [m/s^2]. S: Actuator rows, (4, nx).

    Returns:
        ``(Q1, Q2, G (N, 5), D (N, 5, 4), slope (N, 4), com (N, 2), com1, com2, swing (N, 2))``.
    """
    npt, nx = X.shape
    Q1 = np.empty((npt, 5))
    Q2 = np.empty((npt, 5))
    G = np.empty((npt, 5))
    D = np.empty((npt, 5, 4))
    slope = np.empty((npt, 4))
    com_out = np.empty((npt, 2))
    com1 = np.empty((npt, 2))
    com2 = np.empty((npt, 2))
    swing = np.empty((npt, 2))
    grav = np.empty(nx)
    t = np.empty(nx)
    md = np.empty(nx)
    for p in range(npt):
        for k in range(2):
            r = 2 * k  # x and z rows of the 3D quantities
            vb = 0.0
            for i in range(2, nx):
                vb -= jfoot[p, r, i] * DX[p, i]
            DX[p, k] = vb
            for j in range(5):
                a = 0.0
                for i in range(2, nx):
                    a -= jfoot[p, r, i] * J[p, i, j]
                J[p, k, j] = a
            X[p, k] = -pstance[p, r]
        ab_x, ab_z = -afoot[p, 0], -afoot[p, 2]
        vb_x, vb_z = DX[p, 0], DX[p, 1]
        for i in range(nx):
            jx, jz = jcom[p, 0, i], jcom[p, 2, i]
            grav[i] = mass * gravity * jz
            t[i] = tau[p, i] + mass * (jx * ab_x + jz * ab_z)
            md[i] = mdx[p, i] - grav[i] + mass * (jx * vb_x + jz * vb_z)
        for j in range(5):
            g_j = 0.0
            q1_j = 0.0
            q2_j = 0.0
            for i in range(nx):
                g_j += J[p, i, j] * grav[i]
                q1_j += J[p, i, j] * md[i]
                q2_j += J[p, i, j] * t[i]
            G[p, j] = g_j
            Q1[p, j] = q1_j
            Q2[p, j] = q2_j - g_j
            for a in range(4):
                acc = 0.0
                for i in range(nx):
                    acc += J[p, i, j] * S[a, i]
                D[p, j, a] = acc
        for a in range(4):
            acc = 0.0
            for i in range(nx):
                acc += DX[p, i] * S[a, i]
            slope[p, a] = acc
        for k in range(2):
            r = 2 * k
            acc = 0.0
            turn = 0.0  # dG/dq1
            for i in range(nx):
                acc += jcom[p, r, i] * DX[p, i]
                turn += jcom[p, r, i] * J[p, i, 4]
            com1[p, k] = acc
            com2[p, k] = (t[k] - grav[k]) / mass
            if k == 0:
                com_out[p, 1] = -turn
            else:
                com_out[p, 0] = turn
            swing[p, k] = pswing[p, r] + X[p, k]
    return Q1, Q2, G, D, slope, com_out, com1, com2, swing


@njit(**_JIT)
def _solve(A, B):
    """Solve ``A X = B`` in place (Gaussian elimination with partial pivoting): B (n, k) becomes
    X; returns False for a singular matrix. A is overwritten."""
    n, k = B.shape
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if A[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            for j in range(k):
                B[c, j], B[piv, j] = B[piv, j], B[c, j]
        for r in range(c + 1, n):
            factor = A[r, c] / A[c, c]
            for j in range(c, n):
                A[r, j] -= factor * A[c, j]
            for j in range(k):
                B[r, j] -= factor * B[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(k):
            acc = B[c, j]
            for i in range(c + 1, n):
                acc -= A[c, i] * B[i, j]
            B[c, j] = acc / A[c, c]
    return True


@njit(**_JIT)
def step_margins(
    Q1, Q2, G, D, slope, com, com1, com2, swing, th, d1, d2,
    q1s, q1e, w4, d, impulse1, rear1, landing1,
    mass, gravity, W, L, Lf, limits, motor, settings, perm, scales,
):  # fmt: skip
    """Periodic zero dynamics, torques, integrals and every margin of B steps.

    The compiled body of ``evaluation._along_path`` (see there, and
    :mod:`bipedknee.zero_dynamics`, for the formulas); arrays (B, n, ...) per node.

    Args:
        Q1, Q2, G, D, slope, com, com1, com2, swing: Path profile, reshaped (B, n, ...).
        th, d1, d2: Theta(q1) and its q1-derivatives, (B, n, 5).
        q1s, q1e: q1 at the start and end, (B,) [rad].
        w4: dq1+ per unit dq1- = -1 rad/s, (B,).
        d: Step lengths, (B,) [m].
        impulse1, rear1, landing1: Impulse, rear-foot velocity after and landing-foot velocity
            before the impact per unit |dq1-|, (B, 2).
        mass, gravity: [kg], [m/s^2].
        W: Cumulative integration matrix on the nodes, (n, n).
        L: Interpolation to the check points, (mc, n); Lf: to the fine grid of
            ``integrate_abs``, (mf, n).
        limits: Centre and half-range of the joint stops, (2, 4) [rad].
        motor: ``(stall torque [N m], stall torque / no-load speed [N m s])``.
        settings: ``(friction coefficient, min step angle, min |dq1|, min landing speed,
            max delta (0 if unbounded), clearance h, speed)``.
        perm: Index into the canonical margin row (:data:`MARGIN_GROUPS`) of each margin of the
            problem, (M,); scales: the margins' scales, (M,).

    Returns:
        A tuple, see ``evaluation._along_path``.
    """
    nb, n = Q1.shape[0], Q1.shape[1]
    mc, mf = L.shape[0], Lf.shape[0]
    mu, min_step, min_rate, min_landing, max_delta, h_clear, speed_target = (
        settings[0], settings[1], settings[2], settings[3], settings[4], settings[5], settings[6]
    )  # fmt: skip
    stall, kslope = motor[0], motor[1]
    f = np.empty((nb, n))
    phi = np.empty((nb, n))
    sig = np.empty((nb, n))
    dq1_zd = np.empty((nb, n))
    ddq1_zd = np.empty((nb, n))
    t_zd = np.empty((nb, n))
    dq1 = np.empty((nb, n))
    ddq1 = np.empty((nb, n))
    torques = np.empty((nb, n, 4))
    arate = np.empty((nb, n, 4))
    reaction = np.empty((nb, n, 2))
    dtheta = np.empty((nb, n, 5))
    ddtheta = np.empty((nb, n, 5))
    delta = np.empty(nb)
    delta_zd = np.empty(nb)
    sms = np.empty(nb)
    period_zd = np.empty(nb)
    period = np.empty(nb)
    energies = np.zeros((nb, 4))
    impulse = np.empty((nb, 2))
    rear = np.empty((nb, 2))
    landing = np.empty((nb, 2))
    defined = np.empty(nb, dtype=np.bool_)
    exists = np.empty(nb, dtype=np.bool_)
    singular = np.zeros(nb, dtype=np.bool_)
    V = np.empty((n, nb * 18))  # columns interpolated to the check points
    P = np.empty((n, nb * 4))  # integrands of the actuator energies
    integrand = np.empty(n)
    A4 = np.empty((4, 4))
    x4 = np.empty((4, 1))
    for b in range(nb):
        half = 0.5 * (q1s[b] - q1e[b])
        for i in range(n):
            f[b, i] = Q1[b, i, 4]
            integrand[i] = -2.0 * mass * gravity * com[b, i, 0] * f[b, i]
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += W[i, k] * integrand[k]
            phi[b, i] = half * acc
        f_end = f[b, n - 1]
        defined[b] = abs(f_end) > 1e-9
        delta[b] = f[b, 0] * -w4[b] / f_end if defined[b] else np.inf
        dz = delta[b] if defined[b] else 0.0
        delta_zd[b] = dz
        one_minus = 1.0 - dz * dz
        sms[b] = phi[b, n - 1] / one_minus if abs(one_minus) > 1e-12 else -1e9
        exists[b] = True
        for i in range(n):
            s2 = dz * dz * sms[b] + phi[b, i]
            sig[b, i] = s2
            fi = f[b, i]
            if not (s2 > 0.0 and fi > 0.0):
                exists[b] = False
            rate = -np.sqrt(s2) / fi if s2 > 0.0 else np.nan
            dq1_zd[b, i] = rate
            ddq1_zd[b, i] = -(Q2[b, i, 4] * rate * rate + G[b, i, 4]) / fi
            integrand[i] = 1.0 / rate
            # finite surrogates where the orbit does not exist, so that margins stay finite
            f_safe = fi if fi > 1e-3 else 1e-3
            rate = -np.sqrt(max(s2, 1e-6)) / f_safe
            acc_q1 = -(Q2[b, i, 4] * rate * rate + G[b, i, 4]) / f_safe
            dq1[b, i] = rate
            ddq1[b, i] = acc_q1
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += W[i, k] * integrand[k]
            t_zd[b, i] = half * acc
        period_zd[b] = t_zd[b, n - 1]
        total = 0.0
        for k in range(n):
            total += W[n - 1, k] / abs(dq1[b, k])
        period[b] = -half * total
        for i in range(n):
            rate, acc_q1 = dq1[b, i], ddq1[b, i]
            for r in range(4):
                for c in range(4):
                    A4[r, c] = D[b, i, r, c]
                x4[r, 0] = Q1[b, i, r] * acc_q1 + Q2[b, i, r] * rate * rate + G[b, i, r]
            if not _solve(A4, x4):
                singular[b] = True
            for j in range(4):
                torques[b, i, j] = x4[j, 0]
                arate[b, i, j] = slope[b, i, j] * rate
                P[i, 4 * b + j] = x4[j, 0] * slope[b, i, j]
            for k in range(2):
                reaction[b, i, k] = mass * (com1[b, i, k] * acc_q1 + com2[b, i, k] * rate * rate)
            reaction[b, i, 1] += mass * gravity
            for j in range(5):
                dtheta[b, i, j] = d1[b, i, j] * rate
                ddtheta[b, i, j] = d1[b, i, j] * acc_q1 + d2[b, i, j] * rate * rate
            c0 = 18 * b
            for j in range(4):
                V[i, c0 + j] = torques[b, i, j]
                V[i, c0 + 4 + j] = arate[b, i, j]
                V[i, c0 + 12 + j] = th[b, i, j]
            V[i, c0 + 8] = reaction[b, i, 0]
            V[i, c0 + 9] = reaction[b, i, 1]
            V[i, c0 + 10] = swing[b, i, 0]
            V[i, c0 + 11] = swing[b, i, 1]
            V[i, c0 + 16] = f[b, i]
            V[i, c0 + 17] = sig[b, i]
        rate_end = abs(dq1[b, n - 1])
        for k in range(2):
            impulse[b, k] = impulse1[b, k] * rate_end
            rear[b, k] = rear1[b, k] * rate_end
            landing[b, k] = landing1[b, k] * rate_end
    # actuator energies: trapezoids of |v| on the fine grid, exact where v changes sign
    fine = np.dot(Lf, P)
    for b in range(nb):
        h = abs(q1s[b] - q1e[b]) / (mf - 1)
        for j in range(4):
            c = 4 * b + j
            acc = 0.0
            for i in range(mf - 1):
                u, v = fine[i, c], fine[i + 1, c]
                a, e = abs(u), abs(v)
                acc += (a * a + e * e) / (a + e) if u * v < 0.0 else a + e
            energies[b, j] = 0.5 * h * acc
    dense = np.dot(L, V)
    nc = 12 * mc + 6  # canonical margins per step (margin_sizes)
    canonical = np.empty(nc)
    M = perm.shape[0]
    stacked = np.empty((nb, M))
    scaled = np.empty((nb, M))
    first_bad = np.full(nb, -1)
    cost = np.empty(nb)
    speed = np.empty(nb)
    for b in range(nb):
        c0 = 18 * b
        e = 0.0
        for j in range(4):
            e += energies[b, j]
        cost[b] = e / d[b]
        speed[b] = d[b] / period[b]
        k = 0
        canonical[k] = q1s[b] - q1e[b] - min_step
        safe_rate = -w4[b] if abs(w4[b]) > 1e-6 else 1e-6
        canonical[k + 1] = safe_rate - 0.05
        k += 2
        for i in range(mc):
            fq = dense[i, c0 + 16]
            canonical[k + i] = fq - 0.1
            floor = min_rate * max(fq, 1e-3)
            canonical[k + mc + i] = dense[i, c0 + 17] - floor * floor
            canonical[k + 2 * mc + i] = mu * dense[i, c0 + 9] - abs(dense[i, c0 + 8])
        k += 3 * mc
        canonical[k] = mu * impulse[b, 1] - impulse[b, 0]
        canonical[k + 1] = mu * impulse[b, 1] + impulse[b, 0]
        k += 2
        for i in range(1, mc - 1):
            u = (dense[i, c0 + 10] + d[b]) / (2.0 * d[b])
            zf = 16.0 * h_clear * u * u * (1.0 - u) * (1.0 - u) if 0.0 < u < 1.0 else 0.0
            canonical[k + i - 1] = dense[i, c0 + 11] - zf
        k += mc - 2
        canonical[k] = rear[b, 1] - 1e-3
        canonical[k + 1] = -landing[b, 1] - min_landing
        k += 2
        for i in range(mc):
            for j in range(4):
                canonical[k + 4 * i + j] = limits[1, j] - abs(dense[i, c0 + 12 + j] - limits[0, j])
                canonical[k + 4 * mc + 4 * i + j] = (
                    stall - abs(dense[i, c0 + j]) - kslope * abs(dense[i, c0 + 4 + j])
                )
        k += 8 * mc
        canonical[k] = max_delta - abs(delta[b]) if np.isfinite(delta[b]) else -1.0
        canonical[k + 1] = speed[b] - speed_target
        for j in range(M):
            value = canonical[perm[j]]
            if not np.isfinite(value):
                if first_bad[b] < 0:
                    first_bad[b] = j
                value = -scales[j]  # never hand NaN to the optimiser
            stacked[b, j] = value
            scaled[b, j] = value / scales[j]
    return (
        f, phi, delta, delta_zd, sms, sig, dq1_zd, ddq1_zd, t_zd, period_zd,
        dq1, ddq1, torques, arate, reaction, dtheta, ddtheta, energies, period, cost, speed,
        impulse, rear, landing, stacked, scaled, defined, exists, singular, first_bad,
    )  # fmt: skip


@njit(**_JIT)
def impact_operators(J, M, J1, J2):
    """Impact per unit pre-impact velocity (eqs. 4-5) at U configurations of single support.

    The extended coordinates are ``X_e = (Theta, x_h, z_h)``: ``J_e = dX/dX_e`` (the angle rows
    of J, the identity on the base), ``A_e = J_e^T M J_e`` and the foot Jacobians
    ``J_Ri = J_i J_e``. Before impact the stance foot is still, so ``dX_e- = E dTheta-`` with
    ``E = (I_5; -J_R1[:, :5])``; the impulse and ``dX_e+`` solve
    ``A_e (dX_e+ - dX_e-) = J_R2^T I``, ``J_R2 dX_e+ = 0`` (as
    :func:`~bipedknee.impact.impulsive_response`).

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
    out = np.empty((nu, 13, 5))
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
        if not _solve(A, X):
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
                out[u, 11 + k, c] = acc  # landing-foot velocity J_R2 E
        if not _solve(S, I):
            ok[u] = False
            continue
        for c in range(5):
            for r in range(7):
                plus = E[r, c] + X[r, 0] * I[0, c] + X[r, 1] * I[1, c]
                out[u, 2 + r, c] = plus
            for k in range(2):
                out[u, k, c] = I[k, c]
                acc = 0.0
                for r in range(7):
                    acc += R1[k, r] * out[u, 2 + r, c]
                out[u, 9 + k, c] = acc
    return out, ok


@njit(**_JIT)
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


@njit(**_JIT)
def boundary(theta_end, slope_end, operators, index, leg):
    """The boundary of B steps from their final configurations and the impact operators.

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
    impact = np.full((nb, 13), np.nan)
    theta_start = np.empty((nb, 5))
    w = np.full((nb, 5), np.nan)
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
        for r in range(13):
            acc = 0.0
            for c in range(5):
                acc += operators[u, r, c] * dtheta[c]
            impact[b, r] = acc
        for r in range(5):
            acc = 0.0
            for c in range(5):
                acc += leg[r, c] * impact[b, 2 + c]
            w[b, r] = acc
        if abs(w[b, 4]) > 1e-9:
            for c in range(4):
                slope_start[b, c] = w[b, c] / w[b, 4]
    return impact, theta_start, w, slope_start


@njit(**_JIT)
def path_points(q1s, q1e, y0, m0, y1, m1, s, A_y, cheb, counts, bounds, cols, A_k):
    """:func:`hermite_path` and :func:`angles` on its nodes in one call: ``(coefficients, q1,
    theta, d1, d2, X, J, DX, DDX, bad)`` with the node axes of all steps flattened for the
    tree quantities (B n, ...)."""
    coef, q1, th, d1, d2 = hermite_path(q1s, q1e, y0, m0, y1, m1, s)
    nb, n = q1.shape
    X, J, DX, DDX, bad = angles(
        th.reshape(nb * n, 5), d1.reshape(nb * n, 5), d2.reshape(nb * n, 5),
        A_y, cheb, counts, bounds, cols, A_k,
    )  # fmt: skip
    return coef, q1, th, d1, d2, X, J, DX, DDX, bad
