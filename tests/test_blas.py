"""One BLAS thread while a gait is solved, also when several threads solve at once."""

from __future__ import annotations

import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import bipedknee as bk
from bipedknee import _blas
from bipedknee.gait import search, solve


def _blas_threads() -> set[int]:
    """Thread counts of the BLAS libraries that can run threads (cyipopt's wheel bundles an
    OpenBLAS built without threads, threading layer "disabled": always one)."""
    return {
        pool["num_threads"]
        for pool in threadpool_info()
        if pool["user_api"] == "blas" and pool.get("threading_layer") != "disabled"
    }


@pytest.fixture
def two_blas_threads():
    """BLAS on two threads outside the solves, so that a restored limit can be told from one."""
    if not _blas_threads():
        pytest.skip("no BLAS library that threadpoolctl can control")
    with threadpool_limits(limits=2, user_api="blas"):
        if _blas_threads() != {2}:
            pytest.skip(f"BLAS cannot run on two threads here ({_blas_threads()})")
        yield


@pytest.mark.parametrize("main_thread_controls", [False, True])
def test_overlapping_solves_keep_one_thread_until_the_last_ends(
    two_blas_threads, main_thread_controls
):
    # thread A enters, thread B enters, A leaves while B still runs: B must stay on one thread
    # (nested threadpool_limits blocks restored the original limit when A left). With
    # main_thread_controls, the main thread has used threadpool_limits outside a with block
    # first, which makes it threadpoolctl's controlling thread: the workers' limits were ignored.
    if main_thread_controls:
        threadpool_limits(limits=2, user_api="blas")
    a_in, b_in, a_out, b_may_leave = (threading.Event() for _ in range(4))
    seen: dict[str, set[int]] = {}

    def first():
        with _blas.one_blas_thread():
            seen["A alone"] = _blas_threads()
            a_in.set()
            b_in.wait(5)
        a_out.set()

    def second():
        a_in.wait(5)
        with _blas.one_blas_thread():
            b_in.set()
            a_out.wait(5)
            seen["B after A left"] = _blas_threads()
            b_may_leave.wait(5)

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    a_out.wait(5)
    seen["main while B runs"] = _blas_threads()
    b_may_leave.set()
    for t in threads:
        t.join(5)
    assert seen == {"A alone": {1}, "B after A left": {1}, "main while B runs": {1}}
    assert _blas.depth() == 0
    assert _blas_threads() == {2}


@pytest.fixture
def blas_seen_by_minimize(monkeypatch):
    """The BLAS thread counts seen by every SciPy run of a solve."""
    seen = []
    real = search._minimize

    def recording(*args, **kwargs):
        seen.append(_blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(search, "_minimize", recording)
    return seen


def test_optimize_gait_solves_on_one_blas_thread(two_blas_threads, blas_seen_by_minimize, revolute):
    gait = bk.optimize_gait(revolute, 1.0)
    assert gait.is_feasible()
    assert blas_seen_by_minimize and all(s == {1} for s in blas_seen_by_minimize)
    assert _blas_threads() == {2}


def test_a_bare_solve_applies_the_policy_itself(two_blas_threads, blas_seen_by_minimize, revolute):
    # the benchmarks, the study and the design runs call solve_problem without optimize_gait
    from bipedknee.gait.problem import GaitProblem

    solution = solve.solve_problem(GaitProblem(revolute, 1.0))
    assert solution.feasible
    assert len(blas_seen_by_minimize) == len(solution.starts) >= 1
    assert all(s == {1} for s in blas_seen_by_minimize)
    assert _blas.depth() == 0 and _blas_threads() == {2}


def test_the_limit_is_released_when_no_gait_exists(two_blas_threads, revolute):
    # a step far longer than the legs can reach: GaitNotFound or InvalidInput, limit restored
    with pytest.raises(bk.BipedKneeError):
        bk.optimize_gait(revolute, 1.0, step_length=5.0)
    assert _blas.depth() == 0
    assert _blas_threads() == {2}


def test_the_libraries_are_scanned_once_until_a_module_is_imported(monkeypatch):
    """``threadpool_limits`` scans every loaded library on each call; the limit is set through
    one ``ThreadpoolController``, made again only after an import."""
    import sys
    import types

    import threadpoolctl

    made = []
    real = threadpoolctl.ThreadpoolController

    def counting():
        made.append(1)
        return real()

    monkeypatch.setattr(threadpoolctl, "ThreadpoolController", counting)
    monkeypatch.setattr(_blas, "_controller", None)
    for _ in range(5):
        with _blas.one_blas_thread():
            pass
    assert len(made) == 1
    monkeypatch.setitem(sys.modules, "_bipedknee_test_new_module", types.ModuleType("new"))
    with _blas.one_blas_thread():
        pass
    assert len(made) == 2
    assert _blas.depth() == 0
