"""The optimiser's fast lane: what it reads of a batch of clean steps, in three compiled calls.

:func:`scaled_steps` gives the values of :func:`bipedknee.gait.evaluation.scaled_steps` (cost, scaled
margins, status of each step), computed by the same kernels in the same order, but fused into
three calls (:mod:`bipedknee.kernels.lane`) around the two loops of Pinocchio calls
(:meth:`FastSingleSupport.impact_calls <bipedknee.gait.fast_profile.FastSingleSupport.impact_calls>` and
:meth:`~bipedknee.gait.fast_profile.FastSingleSupport.tree_calls`), with no array of a step built in
Python. A batch with any step that the lane does not handle (a parameter that is not finite, legs
that cannot reach, a knee outside its map, a singular impact, q1 not decreasing) goes the general
route, which reports each step's own failure; so does every batch of a problem without the fast
path. A step whose zero dynamics fail (no periodic orbit, an undefined impact ratio) is reported by
the lane itself, as by the general route.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..model.biped import LEG_EXCHANGE
from . import evaluation, kernels
from .evaluation import ScaledStep, failed_evaluation, status_of

if TYPE_CHECKING:  # pragma: no cover
    from .problem import GaitProblem


def scaled_steps(problem: GaitProblem, P: np.ndarray, nodes: int) -> list[ScaledStep]:
    """Cost, scaled margins and status of the steps of P (rows) on ``nodes`` nodes: the values of
    :func:`bipedknee.gait.evaluation.scaled_steps`, by the lane when the whole batch is clean."""
    P = np.ascontiguousarray(P, dtype=float)  # one compiled layout of the kernels
    out = lane(problem, P, nodes) if problem.fast is not None else None
    return out if out is not None else evaluation.scaled_steps(problem, P, nodes)


def lane(problem: GaitProblem, P: np.ndarray, nodes: int) -> list[ScaledStep] | None:
    """The lane's evaluation of the batch P, or None where a step needs the general route."""
    fast = problem.fast
    start, path, profile, margins, layout, ni = _constants(problem, nodes)
    status, steps, index, X_end, J_end = kernels.lane_start(P, *start)
    if status:
        return None
    status, ends, nodal, X, J, DX, DDX = kernels.lane_path(
        steps, index, J_end, *fast.impact_calls(X_end), *path
    )
    if status:
        return None
    cost, scaled, flags = kernels.lane_margins(
        X, J, DX, DDX, *fast.tree_calls(X, DX, DDX), *profile, ends, nodal, *margins
    )
    out = []
    for p, c, row, f in zip(P, cost.tolist(), scaled, flags):
        ok, reason, fatal = status_of(f, layout)
        if fatal:
            out.append(ScaledStep.of(failed_evaluation(problem, p, nodes, reason)))
        else:
            out.append(ScaledStep(p, ok, reason, c, row[:ni], row[ni:]))
    return out


def _constants(problem: GaitProblem, nodes: int) -> tuple:
    """The fixed arguments of the lane kernels for a problem on ``nodes`` nodes (cached on the
    problem next to those of :func:`bipedknee.gait.evaluation._constants`)."""
    key = ("lane", nodes)
    cache = problem._kernel_constants
    if key not in cache:
        fast, biped = problem.fast, problem.biped
        s_nodes, fixed, layout, inequalities = evaluation._constants(problem, nodes)
        step, knees, q5, slopes = problem._columns
        columns = np.array([-1 if step is None else step, *knees, q5, *slopes], dtype=np.int64)
        fixed_step = np.nan if problem.fixed_step is None else float(problem.fixed_step)
        angles = (fast._A_y, *fast._knee_tables)
        cache[key] = (
            (columns, fixed_step, *fast._leg_table, *angles),
            (LEG_EXCHANGE, s_nodes, *angles),
            (biped.mass, biped.gravity, fast.S),
            fixed,
            layout,
            inequalities,
        )
    return cache[key]


def compile_kernels(robot: str = "revolute") -> bool:
    """Compile (the first time on a machine) or load every kernel an optimisation runs, in this
    process: a batch through the lane, then through the general route, and one full evaluation.

    The study calls it before it starts its worker processes, so that a cold cache is filled once
    (and announced once) instead of by every worker at the same time. The kernels are the same for
    every robot (their types do not depend on it). A cache already filled this way is not loaded
    again (:func:`bipedknee.gait.kernels._jit.cache_is_complete`).

    Returns:
        True when the kernels were compiled or loaded, False when the cache was already complete.
    """
    from ..model.biped import load_biped
    from .kernels import _jit
    from .problem import GaitProblem

    if _jit.cache_is_complete():
        return False
    compile_in_background()
    problem = GaitProblem(load_biped(robot), 1.0)
    p = problem.initial_guess()
    P = np.vstack([p, p + 1e-6])
    nodes = problem.options.nodes
    lane(problem, P, nodes)
    evaluation.scaled_steps(problem, P, nodes)
    problem.evaluate(p, problem.options.output_nodes)
    _jit.await_helper()  # complete only once the helper, if any, has saved everything
    _jit.mark_cache_complete()
    return True


# --------------------------------------------------------------- compilation on two processors
#: What a helper process compiles on a cold cache while this process compiles the rest (the
#: kernels the optimiser meets first: :func:`kernels.angles <bipedknee.gait.kernels.angles>`,
#: :func:`~bipedknee.gait.kernels.lane_start`, :func:`~bipedknee.gait.kernels.lane_path` and the kernels
#: they call), in this order, with the one signature each gets (the same for every robot):
#: the small solver that this process meets seconds later inside
#: :func:`~bipedknee.gait.kernels.impact_operators` (it loads it from the cache when the helper has
#: saved it by then, else compiles it too), then :func:`~bipedknee.gait.kernels.lane_margins` with the
#: kernels it calls, :func:`~bipedknee.gait.kernels.profile_post` and
#: :func:`~bipedknee.gait.kernels.step_margins` (:data:`HELPER_KERNELS`: this process waits for the
#: helper rather than compiling them too). The two halves take about the same time: 6.4 and
#: 7.1 s of CPU on the 2-core machine (the helper's with its 0.7 s import), of a serial 12.4 s.
HELPER_SIGNATURES = (
    ("solve_in_place", "f8[:, ::1], f8[:, ::1]"),
    (
        "lane_margins",
        "f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[::1, :], f8[::1, :], "
        "f8[:, :, ::1], f8, f8, f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], i8[::1], f8[::1]",
    ),
)

#: The kernels this process waits for while a helper runs (those it compiles in any case).
HELPER_KERNELS = tuple(
    f"{getattr(kernels, name).py_func.__module__}.{name}"
    for name in ("lane_margins", "profile_post", "step_margins")
)

_HELPER_CODE = (
    "import sys; sys.path.append(sys.argv[1]); from bipedknee.gait import lane; "
    "lane._helper_main(*sys.argv[2:])"
)
_helper_started = False
_helper_lock = threading.Lock()


def processors() -> int:
    """Processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def busy() -> bool:
    """Whether the processors are already taken: a load average (last minute) of at least one
    process per processor. A helper would then wait for a processor while this process waits
    for it (measured: 16-23 s instead of 13-14 s in one process at a load of 3-5 on 2 cores)."""
    try:
        return os.getloadavg()[0] >= processors()
    except (AttributeError, OSError):  # pragma: no cover - no load average (Windows)
        return False


def compile_in_background() -> bool:
    """On a cold kernel cache and a machine with two processors or more, start one helper
    process that compiles and caches the kernels of :data:`HELPER_SIGNATURES` while this process
    compiles the others as it meets them; this process then loads the helper's kernels from the
    cache (waiting for it when it needs one first). Once per process; nothing when the cache is
    complete, holds the helper's kernels already or cannot be written, on one processor, on a
    machine already :func:`busy`, or when the helper cannot start.

    The helper ends with this process (:func:`bipedknee._lifetime.end_with_parent`), Numba writes
    each cache file whole (a temporary file renamed), and a helper that fails, hangs or is
    killed only leaves its kernels to compile here, as without it.

    Returns:
        Whether a helper was started.
    """
    global _helper_started
    from .kernels import _jit

    _jit.reap_helper()  # one that ended after this process loaded its last kernel
    with _helper_lock:  # two threads optimising at once: one helper
        if _helper_started:
            return False
        _helper_started = True
    folder = _jit._writable_cache_folder()
    if folder is None or processors() < 2 or busy() or _jit.cache_is_complete():
        return False
    if all(_jit.is_cached(getattr(kernels, name)) for name, _ in HELPER_SIGNATURES):
        return False  # its work is done (by an earlier process)
    # the folder of this package last on the helper's path (found even when this process added
    # it at run time); a helper that imports other sources has another cache folder, and stops
    root = str(Path(__file__).resolve().parents[2])
    log = tempfile.TemporaryFile()
    try:
        process = subprocess.Popen(
            [sys.executable, "-c", _HELPER_CODE, root, str(os.getpid()), str(folder)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=log,
        )
    except OSError:
        log.close()
        return False
    _jit.expect_from_helper(process, HELPER_KERNELS, log)
    return True


def _helper_main(parent: str, folder: str) -> None:
    """The helper process of :func:`compile_in_background`."""
    from numba.core import sigutils

    from .._lifetime import end_with_parent
    from .kernels import _jit

    end_with_parent(int(parent))
    if str(_jit._writable_cache_folder()) != folder:
        sys.exit(f"bipedknee helper: kernel cache {_jit._writable_cache_folder()}, not {folder}")
    _jit._announced = True  # the parent logs the one line of the first compilation
    for name, signature in HELPER_SIGNATURES:
        # a tuple of types, as a call compiles it: the cache's index is keyed by the signature
        # as given (the string would be another entry)
        args, _ = sigutils.normalize_signature(f"({signature})")
        getattr(kernels, name).compile(tuple(args))
