"""Writes tests/gait/data/route_snapshot.npz (run with the sources of commit a67cecf on PYTHONPATH):
PYTHONPATH=<old sources> python tests/gait/data/make_route_snapshot.py tests/gait/data/route_snapshot.npz"""

import sys

import numpy as np
from bipedknee.optimize import GaitProblem

import bipedknee as bk

out = {}
SPREAD = np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3, 0.3])


def perturbed(problem, count, seed, scale):
    rng = np.random.default_rng(seed)
    return problem.initial_guess() + scale * SPREAD[: problem.size] * rng.standard_normal(
        (count, problem.size)
    )


def scaled(tag, problem, P, nodes=None):
    steps = problem.scaled_batch(P, nodes)
    out[f"{tag}__P"] = P
    out[f"{tag}__cost"] = np.array([s.cost for s in steps])
    out[f"{tag}__ok"] = np.array([s.ok for s in steps])
    out[f"{tag}__reason"] = np.array([s.reason for s in steps])
    out[f"{tag}__ineq"] = np.array([s.scaled_inequalities for s in steps])
    out[f"{tag}__eq"] = np.array([s.scaled_equalities for s in steps])


FULL = ("cost", "step_length", "period", "speed", "delta", "q1_rate_end")
ARRAYS = (
    "theta_end",
    "theta_start",
    "post_impact_rate",
    "theta",
    "dtheta",
    "ddtheta",
    "torques",
    "actuated_velocity",
    "ground_reaction",
    "energies",
    "impulse",
    "rear_foot_velocity",
    "landing_velocity",
    "scaled_inequalities",
    "scaled_equalities",
)


def full(tag, problem, P, nodes):
    out[f"{tag}__P"] = P
    for k, p in enumerate(P):
        ev = problem.evaluate(p, nodes)
        out[f"{tag}__{k}__ok"] = np.array(ev.ok)
        out[f"{tag}__{k}__reason"] = np.array(ev.reason)
        for name in FULL:
            out[f"{tag}__{k}__{name}"] = np.array(getattr(ev, name))
        if ev.theta is not None:
            for name in ARRAYS:
                out[f"{tag}__{k}__{name}"] = np.asarray(getattr(ev, name))
            zd = ev.zero_dynamics
            for name in ("f", "phi", "sigma_squared", "dq1", "ddq1", "t"):
                out[f"{tag}__{k}__zd_{name}"] = np.asarray(getattr(zd, name))
            out[f"{tag}__{k}__zd_delta"] = np.array(zd.delta)
            out[f"{tag}__{k}__coefficients"] = ev.virtual_constraints.coefficients
            out[f"{tag}__{k}__profile_q1_force"] = ev.profile.q1_force
        for name, m in ev.margins.items():
            out[f"{tag}__{k}__margin_{name}"] = m


for robot in ("revolute", "fourbar"):
    b = bk.load_biped(robot)
    small = bk.GaitOptions(check_points=41)
    problem = GaitProblem(b, 1.0, small)
    P = np.vstack([perturbed(problem, 12, 11, 1.0), perturbed(problem, 8, 12, 3.0)])
    scaled(f"{robot}__small", problem, P)
    problem = GaitProblem(b, 1.0)
    scaled(f"{robot}__default", problem, perturbed(problem, 4, 13, 1.0))
    problem = GaitProblem(b, 0.9, bk.GaitOptions(check_points=41, step_length=0.42, max_delta=0.3))
    scaled(f"{robot}__fixed", problem, perturbed(problem, 6, 14, 1.5))
    problem = GaitProblem(b, 1.0, small)
    full(
        f"{robot}__full",
        problem,
        np.vstack([problem.initial_guess(), perturbed(problem, 3, 15, 2.0)]),
        81,
    )
np.savez_compressed(sys.argv[1], **out)
print(len(out))
for robot in ("revolute", "fourbar"):
    print(robot, out[f"{robot}__small__ok"].astype(int), set(out[f"{robot}__small__reason"]))
    print(
        robot, [bool(out[f"{robot}__full__{k}__ok"]) for k in range(4)], out[f"{robot}__fixed__ok"]
    )


def cases(problem):
    names = problem.parameter_names
    p = problem.initial_guess()
    rows = [p]
    bad = p.copy()
    bad[0] = np.nan
    rows.append(bad)
    bad = p.copy()
    bad[names.index("theta1_end")] = problem.fast._leg_table[1] - 0.5
    rows.append(bad)
    bad = p.copy()
    bad[names.index("step_length")] = 5.0
    rows.append(bad)
    bad = p.copy()
    bad[[names.index(n) for n in ("step_length", "theta1_end", "theta4_end")]] = [0.1, -0.05, -0.4]
    rows.append(bad)
    rows.append(problem.initial_guess(variant=4))
    rows.append(p + 1e-6)
    return np.array(rows)


for robot in ("revolute", "fourbar"):
    b = bk.load_biped(robot)
    problem = GaitProblem(b, 1.0, bk.GaitOptions(check_points=41))
    P = cases(problem)
    scaled(f"{robot}__cases", problem, P)
    for k, p in enumerate(P):  # alone
        s = problem.scaled_batch(p[None])[0]
        assert s.reason == out[f"{robot}__cases__reason"][k]
    full(f"{robot}__casesfull", problem, P, 81)
    print(robot, out[f"{robot}__cases__reason"])
np.savez_compressed(sys.argv[1], **out)
