"""run_study on the caller's executor: a concurrent.futures.Executor or a Dask Client."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import pytest

import bipedknee as bk
from bipedknee.study.runner import read_table, run_study

#: A tiny study: one robot, two speeds, no probes, no sweeps, no restarts.
TINY = dict(
    robots=("revolute",),
    speeds=(0.9, 1.0),
    probe=False,
    restarts=0,
    sweeps=False,
    progress=False,
    figures=False,
)

#: Columns that may differ between runs (timings).
TIMINGS = {"wall_time"}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[dict]:
    """The tiny study's table on the default executor (local processes)."""
    out = tmp_path_factory.mktemp("default")
    run_study(free_limit=False, out=out, **TINY)
    return read_table(out)


def _assert_same_table(rows: list[dict], reference: list[dict]) -> None:
    assert len(rows) == len(reference) == 2
    for row, ref in zip(rows, reference):
        assert row["status"] == ref["status"] == "ok"
        assert row.keys() == ref.keys()
        for key, value in ref.items():
            if key in TIMINGS:
                continue
            if isinstance(value, float) and not isinstance(value, bool):
                assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert row[key] == value, key


@pytest.fixture
def no_local_pool(monkeypatch):
    """Fails a test that would start run_study's own process pool."""

    def refuse(*args, **kwargs):
        raise AssertionError("run_study started its own process pool")

    monkeypatch.setattr("bipedknee.study.executors.ProcessPoolExecutor", refuse)


def test_thread_pool_executor(tmp_path, reference, no_local_pool):
    with ThreadPoolExecutor(max_workers=2) as pool:
        result = run_study(free_limit=False, out=tmp_path, scheduler=pool, **TINY)
        assert pool.submit(pow, 2, 10).result() == 1024  # still the caller's, still running
    assert result.computed == 2
    _assert_same_table(read_table(tmp_path), reference)


def test_dask_client(tmp_path, reference, no_local_pool):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = run_study(free_limit=False, out=tmp_path, scheduler=client, **TINY)
        assert client.status == "running"  # not closed by run_study
        assert client.submit(pow, 3, 4).result() == 81
        # the points ran on the cluster's worker processes: they loaded the study's code
        loaded = client.run(lambda: "bipedknee.study.worker" in __import__("sys").modules)
        assert len(loaded) == 2 and any(loaded.values())
    assert result.computed == 2
    _assert_same_table(read_table(tmp_path), reference)


def test_a_scheduler_of_another_kind_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "never"
    with pytest.raises(bk.InvalidInput, match="concurrent.futures.Executor") as error:
        run_study(free_limit=False, out=out, scheduler=42, **TINY)
    assert error.value.name == "scheduler" and error.value.value == 42
    assert not out.exists()
