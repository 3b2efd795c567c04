"""The knee study's worker: one (robot, speed) point optimised in a worker process or thread,
returned as its row, its gait and its parameters (the next point's warm start)."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..exceptions import BipedKneeError, GaitNotFound
from .rows import failed_row, gait_row


def study_biped(robot: str, arguments: Mapping[str, Any] | None = None):
    """The robot (with its xacro arguments), loaded once per worker thread
    (:func:`bipedknee.model.biped.shared_biped`: a Biped holds Pinocchio scratch data, which
    threads of one process, a Dask worker with several threads, must not share)."""
    from ..model.biped import shared_biped

    return shared_biped(robot, arguments)


def solve_point(
    robot: str,
    speed: float,
    options: Mapping[str, Any],
    restarts: int,
    x0: Sequence[float] | None,
    arguments: Mapping[str, Any] | None = None,
    reuse: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Optimise one point (runs in a worker process). Never raises for an infeasible point.

    Args:
        robot: Robot name.
        speed: Walking speed [m/s].
        options: Gait options.
        restarts: Restarts after the first start.
        x0: Warm start (what :func:`~bipedknee.gait.warm_start.warm_start` hands on: a
            virtual-constraint gait's parameters, a free gait's record) or None.
        arguments: Xacro arguments of the robot (None: its defaults).
        reuse: The global search record of the point's own gait (a sweep re-solving a point of
            a global search), see :func:`bipedknee.gait.solve.optimize_gait`.

    Returns:
        ``{"row": ..., "gait": gait dict or None, "parameters": the gait's warm start or
        None}``.
    """
    from ..gait.solve import optimize_gait
    from ..gait.warm_start import warm_start

    tic = time.perf_counter()
    try:
        # optimize_gait runs BLAS on one thread (bipedknee._blas)
        gait = optimize_gait(
            study_biped(robot, arguments),
            speed,
            x0=x0 if x0 is None or isinstance(x0, Mapping) else np.asarray(x0),
            reuse=reuse,
            restarts=restarts,
            **options,
        )
    except GaitNotFound as exc:
        return {
            "row": failed_row(robot, speed, exc.reason, time.perf_counter() - tic),
            "gait": None,
            "parameters": None,
        }
    except BipedKneeError as exc:
        return {
            "row": failed_row(
                robot, speed, f"{type(exc).__name__}: {exc}", time.perf_counter() - tic
            ),
            "gait": None,
            "parameters": None,
        }
    row = gait_row(gait, robot, speed, time.perf_counter() - tic)
    return {
        "row": row,
        "gait": gait.to_dict(),
        "parameters": warm_start(gait),
    }
