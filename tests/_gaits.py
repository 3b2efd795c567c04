"""The robots and gaits shared by the test modules, built once per session.

One cache for the whole suite: every test that needs a robot or its energy-optimal gait at a
speed takes it from here (``from _gaits import biped, gait``), and the session fixtures of
``conftest.py`` are the same objects.
"""

from __future__ import annotations

from functools import cache

import bipedknee as bk


@cache
def biped(name: str) -> bk.Biped:
    """A built-in robot with its default (seed) parameters."""
    return bk.load_biped(name)


@cache
def gait(name: str, speed: float = 1.0) -> bk.Gait:
    """The energy-optimal gait of a built-in robot at a speed [m/s] (about 2 s per robot)."""
    return bk.optimize_gait(biped(name), speed)


@cache
def motion_gait(robot: str = "revolute") -> bk.Gait:
    """A gait of the free family built from the cubic gait's motion at 1.0 m/s without a solve
    (the decision vector of its samples on the default mesh, integrated per interval): a free
    gait's file and record, at the cost of one integration."""
    from bipedknee.gait import free

    problem = free_problem(1.0, robot=robot)
    z = free.initial_guess(problem, gait(robot))
    solution = free.FreeSolution(z, problem.collocated_cost(z), 0.0, 0.0, 0, "", 0, 0.0)
    return free.build_free_gait(problem, solution, gait(robot))


def free_problem(speed: float, intervals: int = 20, robot: str = "revolute"):
    """The free-trajectory problem of a built-in robot at a speed [m/s] on a mesh of intervals."""
    from bipedknee.gait import collocation
    from bipedknee.gait.options import GaitOptions

    options = GaitOptions(family="free", free_intervals=intervals)
    return collocation.FreeGaitProblem(biped(robot), speed, options)
