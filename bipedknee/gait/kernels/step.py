"""Kernel of a step's zero dynamics, torques, integrals and constraint margins."""

from __future__ import annotations

import numpy as np

from ._jit import kernel, solve_in_place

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


#: Columns of the per-node outputs of :func:`step_margins`.
NODE_SCALARS = ("f", "phi", "sigma_squared", "dq1_orbit", "ddq1_orbit", "t", "dq1", "ddq1")
NODE_VECTORS = {
    "torques": (0, 4),
    "actuated_velocity": (4, 8),
    "ground_reaction": (8, 10),
    "dtheta": (10, 15),
    "ddtheta": (15, 20),
}
#: Columns of the per-step outputs of :func:`step_margins`.
STEP_VALUES = ("delta", "delta_orbit", "sigma_minus_squared", "period_orbit", "period", "cost",
               "speed")  # fmt: skip
STEP_VECTORS = {"energies": (7, 11), "impulse": (11, 13), "rear": (13, 15), "landing": (15, 17)}


@kernel
def step_margins(
    Q1, Q2, G, D, slope, com, com1, com2, swing, th, d1, d2,
    theta_start, theta_end, w, d, impact,
    mass, gravity, W, L, Lf, limits, motor, settings, offsets, inverse_scales,
):  # fmt: skip
    """Periodic zero dynamics, torques, integrals and every margin of B steps.

    See :mod:`bipedknee.gait.zero_dynamics` for the formulas: ``Phi`` by spectral integration of
    ``-2 m g x_G f``, ``delta = f_start dq1+ / (f_end dq1-)``, ``sigma-^2 = Phi_end / (1 -
    delta^2)``, ``dq1 = -sigma / f``, ``ddq1`` from the fifth row; the torques solve the four
    actuated rows; the energies integrate ``|Gamma alpha'|`` over q1 (``integrate_abs``); every
    path margin is taken at the check points through the nodes' interpolant.

    Args:
        Q1, Q2, G, D, slope, com, com1, com2, swing: Path profile at the B n nodes (step-major).
        th, d1, d2: Theta(q1) and its q1-derivatives, (B, n, 5).
        theta_start, theta_end: Configurations at the start and end, (B, 5) [rad].
        w: dTheta+ per unit ``dq1- = -1 rad/s``, (B, 5).
        d: Step lengths, (B,) [m].
        impact: Impact rows of :func:`boundary` per unit ``|dq1-|``, (B, 13).
        mass, gravity: [kg], [m/s^2].
        W: Cumulative integration matrix on the nodes, (n, n).
        L: Interpolation to the check points, (mc, n); Lf: to the fine grid of
            ``integrate_abs``, (mf, n).
        limits: Centre and half-range of the joint stops, (2, 4) [rad].
        motor: ``(stall torque [N m], stall torque / no-load speed [N m s])``.
        settings: ``(friction coefficient, min step angle, min |dq1|, min landing speed,
            max delta (0 if unbounded), clearance h, speed)``.
        offsets: Position in the problem's row of margins of the first margin of each group of
            :data:`MARGIN_GROUPS` (-1: a group the problem does not have), (13,).
        inverse_scales: One over the scale of each margin of the row, (M,).

    Returns:
        ``(node_scalars (B, n, 8), node_vectors (B, n, 20), step_values (B, 17), margins (B, M),
        scaled margins (B, M), flags (B, 4))``: columns as in :data:`NODE_SCALARS`,
        :data:`NODE_VECTORS`, :data:`STEP_VALUES` and :data:`STEP_VECTORS`; the flags are
        ``(delta defined, orbit exists, torque map singular, first non-finite margin or -1)``.
        ``dq1_orbit``, ``ddq1_orbit`` and ``t`` are NaN where the orbit does not exist; ``dq1``
        and ``ddq1`` are finite surrogates there, which keep the margins finite.
    """
    nb, n = th.shape[0], th.shape[1]
    mc, mf = L.shape[0], Lf.shape[0]
    mu, min_step, min_rate, min_landing, max_delta, h_clear, speed_target = (
        settings[0], settings[1], settings[2], settings[3], settings[4], settings[5], settings[6]
    )  # fmt: skip
    stall, kslope = motor[0], motor[1]
    sc = np.empty((nb, n, 8))
    vec = np.empty((nb, n, 20))
    st = np.empty((nb, 17))
    flags = np.zeros((nb, 4), dtype=np.int64)
    V = np.empty((n, nb * 18))  # columns interpolated to the check points
    P = np.empty((n, nb * 4))  # integrands of the actuator energies
    integrand = np.empty(n)
    A4 = np.empty((4, 4))
    x4 = np.empty((4, 1))
    for b in range(nb):
        q1s, q1e = theta_start[b, 4], theta_end[b, 4]
        half = 0.5 * (q1s - q1e)
        o = b * n  # first node of the step in the profile
        for i in range(n):
            sc[b, i, 0] = Q1[o + i, 4]
            integrand[i] = -2.0 * mass * gravity * com[o + i, 0] * Q1[o + i, 4]
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += W[i, k] * integrand[k]
            sc[b, i, 1] = half * acc
        f_end = sc[b, n - 1, 0]
        defined = abs(f_end) > 1e-9
        flags[b, 0] = defined
        delta = sc[b, 0, 0] * -w[b, 4] / f_end if defined else np.inf
        dz = delta if defined else 0.0
        one_minus = 1.0 - dz * dz
        sms = sc[b, n - 1, 1] / one_minus if abs(one_minus) > 1e-12 else -1e9
        st[b, 0], st[b, 1], st[b, 2] = delta, dz, sms
        exists = True
        for i in range(n):
            fi = sc[b, i, 0]
            s2 = dz * dz * sms + sc[b, i, 1]
            sc[b, i, 2] = s2
            if not (s2 > 0.0 and fi > 0.0):
                exists = False
            rate = -np.sqrt(s2) / fi if s2 > 0.0 else np.nan
            sc[b, i, 3] = rate
            sc[b, i, 4] = -(Q2[o + i, 4] * rate * rate + G[o + i, 4]) / fi
            integrand[i] = 1.0 / rate
            # finite surrogates where the orbit does not exist, so that margins stay finite
            f_safe = fi if fi > 1e-3 else 1e-3
            rate = -np.sqrt(max(s2, 1e-6)) / f_safe
            sc[b, i, 6] = rate
            sc[b, i, 7] = -(Q2[o + i, 4] * rate * rate + G[o + i, 4]) / f_safe
        flags[b, 1] = exists
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += W[i, k] * integrand[k]
            sc[b, i, 5] = half * acc
        st[b, 3] = sc[b, n - 1, 5]
        total = 0.0
        for k in range(n):
            total += W[n - 1, k] / abs(sc[b, k, 6])
        st[b, 4] = -half * total
        c0 = 18 * b
        for i in range(n):
            rate, acc_q1 = sc[b, i, 6], sc[b, i, 7]
            for r in range(4):
                for c in range(4):
                    A4[r, c] = D[o + i, r, c]
                x4[r, 0] = Q1[o + i, r] * acc_q1 + Q2[o + i, r] * rate * rate + G[o + i, r]
            if not solve_in_place(A4, x4):
                flags[b, 2] = 1
            for j in range(4):
                vec[b, i, j] = x4[j, 0]
                vec[b, i, 4 + j] = slope[o + i, j] * rate
                P[i, 4 * b + j] = x4[j, 0] * slope[o + i, j]
            for k in range(2):
                vec[b, i, 8 + k] = mass * (com1[o + i, k] * acc_q1 + com2[o + i, k] * rate * rate)
            vec[b, i, 9] += mass * gravity
            for j in range(5):
                vec[b, i, 10 + j] = d1[b, i, j] * rate
                vec[b, i, 15 + j] = d1[b, i, j] * acc_q1 + d2[b, i, j] * rate * rate
            for j in range(12):  # torques, actuated rates, reaction, swing foot
                V[i, c0 + j] = vec[b, i, j] if j < 10 else swing[o + i, j - 10]
            for j in range(4):
                V[i, c0 + 12 + j] = th[b, i, j]
            V[i, c0 + 16] = sc[b, i, 0]
            V[i, c0 + 17] = sc[b, i, 2]
        rate_end = abs(sc[b, n - 1, 6])
        for k in range(6):  # impulse, rear-foot and landing-foot velocities
            st[b, 11 + k] = impact[b, (0, 1, 9, 10, 11, 12)[k]] * rate_end
    # actuator energies: trapezoids of |v| on the fine grid, exact where v changes sign
    fine = np.dot(Lf, P)
    for b in range(nb):
        h = abs(theta_start[b, 4] - theta_end[b, 4]) / (mf - 1)
        e = 0.0
        for j in range(4):
            c = 4 * b + j
            acc = 0.0
            for i in range(mf - 1):
                u, v = fine[i, c], fine[i + 1, c]
                a, z = abs(u), abs(v)
                acc += (a * a + z * z) / (a + z) if u * v < 0.0 else a + z
            st[b, 7 + j] = 0.5 * h * acc
            e += st[b, 7 + j]
        st[b, 5] = e / d[b]
        st[b, 6] = d[b] / st[b, 4]
    dense = np.dot(L, V)
    M = inverse_scales.shape[0]
    stacked = np.empty((nb, M))
    scaled = np.empty((nb, M))
    o_step, o_rate, o_f, o_q1, o_fric, o_imp, o_clear, o_rear, o_land, o_joint, o_motor = (
        offsets[0], offsets[1], offsets[2], offsets[3], offsets[4], offsets[5], offsets[6],
        offsets[7], offsets[8], offsets[9], offsets[10],
    )  # fmt: skip
    o_delta, o_speed = offsets[11], offsets[12]
    for b in range(nb):
        row = stacked[b]
        c0 = 18 * b
        delta, impulse_x, impulse_z = st[b, 0], st[b, 11], st[b, 12]
        row[o_step] = theta_start[b, 4] - theta_end[b, 4] - min_step
        row[o_rate] = (-w[b, 4] if abs(w[b, 4]) > 1e-6 else 1e-6) - 0.05
        for i in range(mc):
            fq = dense[i, c0 + 16]
            row[o_f + i] = fq - 0.1
            floor = min_rate * max(fq, 1e-3)
            row[o_q1 + i] = dense[i, c0 + 17] - floor * floor
            row[o_fric + i] = mu * dense[i, c0 + 9] - abs(dense[i, c0 + 8])
        row[o_imp] = mu * impulse_z - impulse_x
        row[o_imp + 1] = mu * impulse_z + impulse_x
        for i in range(1, mc - 1):
            u = (dense[i, c0 + 10] + d[b]) / (2.0 * d[b])
            zf = 16.0 * h_clear * u * u * (1.0 - u) * (1.0 - u) if 0.0 < u < 1.0 else 0.0
            row[o_clear + i - 1] = dense[i, c0 + 11] - zf
        row[o_rear] = st[b, 14] - 1e-3
        row[o_land] = -st[b, 16] - min_landing
        for i in range(mc):
            for j in range(4):
                row[o_joint + 4 * i + j] = limits[1, j] - abs(dense[i, c0 + 12 + j] - limits[0, j])
                row[o_motor + 4 * i + j] = (
                    stall - abs(dense[i, c0 + j]) - kslope * abs(dense[i, c0 + 4 + j])
                )
        if o_delta >= 0:
            row[o_delta] = max_delta - abs(delta) if np.isfinite(delta) else -1.0
        row[o_speed] = st[b, 6] - speed_target
        flags[b, 3] = -1
        for j in range(M):
            value = row[j]
            if not np.isfinite(value):
                if flags[b, 3] < 0:
                    flags[b, 3] = j
                value = -1.0 / inverse_scales[j]  # never hand NaN to the optimiser
                row[j] = value
            scaled[b, j] = value * inverse_scales[j]
    return sc, vec, st, stacked, scaled, flags
