"""One BLAS thread while a gait is solved, also when several threads solve at once."""

from __future__ import annotations

import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import bipedknee as bk
from bipedknee import _blas, solve


def _blas_threads() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


@pytest.fixture
def two_blas_threads():
    """BLAS on two threads outside the solves, so that a restored limit can be told from one."""
    if not _blas_threads():
        pytest.skip("no BLAS library that threadpoolctl can control")
    with threadpool_limits(limits=2, user_api="blas"):
        if _blas_threads() != {2}:
            pytest.skip(f"BLAS cannot run on two threads here ({_blas_threads()})")
        yield


class _FakeLimits:
    """Stands in for threadpoolctl.threadpool_limits: one process-wide limit, as in BLAS."""

    current = 2
    calls: list[str] = []

    def __init__(self, limits, user_api):
        self.original = _FakeLimits.current
        _FakeLimits.current = limits
        _FakeLimits.calls.append(f"set {limits}")

    def restore_original_limits(self):
        _FakeLimits.current = self.original
        _FakeLimits.calls.append(f"restore {self.original}")


def test_overlapping_solves_keep_one_thread_until_the_last_ends(monkeypatch):
    # thread A enters, thread B enters, A leaves while B still runs: B must stay on one thread
    # (nested threadpool_limits blocks restored the original limit when A left). A fake limiter
    # records the process-wide limit: OpenBLAS itself does not always honour a limit set from a
    # thread other than the main one, which would hide the logic under test.
    import threadpoolctl

    monkeypatch.setattr(threadpoolctl, "threadpool_limits", _FakeLimits)
    monkeypatch.setattr(_FakeLimits, "calls", [])
    a_in, b_in, a_out, b_may_leave = (threading.Event() for _ in range(4))
    seen: dict[str, int] = {}

    def first():
        with _blas.one_blas_thread():
            a_in.set()
            b_in.wait(5)
        a_out.set()

    def second():
        a_in.wait(5)
        with _blas.one_blas_thread():
            b_in.set()
            a_out.wait(5)
            seen["after A left"] = _FakeLimits.current
            b_may_leave.wait(5)

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    a_out.wait(5)
    seen["while B runs"] = _FakeLimits.current
    b_may_leave.set()
    for t in threads:
        t.join(5)
    assert seen == {"after A left": 1, "while B runs": 1}
    assert _FakeLimits.calls == ["set 1", "restore 2"]
    assert _FakeLimits.current == 2
    assert _blas.depth() == 0


def test_optimize_gait_solves_on_one_blas_thread(monkeypatch, two_blas_threads, revolute):
    seen = []
    real = solve.solve_problem

    def recording(*args, **kwargs):
        seen.append(_blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(solve, "solve_problem", recording)
    gait = bk.optimize_gait(revolute, 1.0)
    assert gait.is_feasible()
    assert seen == [{1}]
    assert _blas_threads() == {2}


def test_the_limit_is_released_when_no_gait_exists(two_blas_threads, revolute):
    # a step far longer than the legs can reach: GaitNotFound or InvalidInput, limit restored
    with pytest.raises(bk.BipedKneeError):
        bk.optimize_gait(revolute, 1.0, step_length=5.0)
    assert _blas.depth() == 0
    assert _blas_threads() == {2}
