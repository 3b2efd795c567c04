"""Faults under load: a Dask worker process killed in the middle of a design
search and of a robustness run, and the commands killed (SIGKILL) at each of their phases; every
run finishes with every row and the same results as an undisturbed run, and no process is left.

Both runs are the commands themselves (``bipedknee design`` on a small search with a small
reference study, ``bipedknee robustness`` on two variants).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading

import pytest
from helpers import (
    alive,
    assert_same_design_table,
    assert_same_table,
    family,
    kill_when,
    restore_ctrl_c,
    wait_for,
    wait_gone,
)

from bipedknee.study.design import design_knee, read_design_table
from bipedknee.study.robustness import VARIANTS, read_matrix, run_robustness

psutil = pytest.importorskip("psutil")
distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow

#: A small search (as in test_design.py): 16 Sobol points (2 admissible with seed 1), one
#: refinement of 4 designs, one objective speed, one-point reference and best-design studies.
SEARCH = dict(
    speeds=(1.0,),
    designs=16,
    refine=1,
    refine_evaluations=4,
    seed=1,
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
    progress=False,
)

#: SEARCH on the command line.
DESIGN_CLI = ["design", "--speeds", "1.0", "--designs", "16", "--refine", "1"]
DESIGN_CLI += ["--refine-evaluations", "4", "--seed", "1", "--workers", "2", "--quiet"]
DESIGN_CLI += ["--reference-speeds", "1.0", "--reference-restarts", "0"]
DESIGN_CLI += ["--no-reference-probe", "--no-reference-sweeps"]

#: A tiny robustness run (as in test_robustness.py): two variants, both robots at two speeds.
ROBUST = dict(speeds=(0.9, 1.0), restarts=0, sweeps=False, progress=False, check_points=41)
TWO = (VARIANTS[0], next(v for v in VARIANTS if v.name == "clearance_5cm"))
ROBUST_CLI = ["robustness", "--variants", "clearance_5cm", "--speed-min", "0.9", "--speed-max"]
ROBUST_CLI += ["1.0", "--restarts", "0", "--no-sweeps", "--option", "check_points=41", "--quiet"]

#: Columns of a study table compared between runs (the rest are durations or follow from them).
COMPARED = ("status", "start", "cost", "delta", "step_length", "impulse_norm", "delta_h")


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    """The small search and the tiny robustness run on local processes, undisturbed."""
    root = tmp_path_factory.mktemp("undisturbed")
    design_knee(out=root / "design", workers=2, **SEARCH)
    run_robustness(root / "robust", variants=TWO, workers=2, **ROBUST)
    return root


def _rows(folder):
    return list(folder.glob("*.json")) if folder.is_dir() else []


def _phases(folder):
    """The design rows' phases (``explore``, ``refine0``, ...)."""
    out = set()
    for path in _rows(folder / "rows"):
        try:
            out.add(json.loads(path.read_text())["phase"])
        except (OSError, ValueError, KeyError):  # a row being replaced
            pass
    return out


# ------------------------------------------------------------------------ a Dask worker killed
def _cluster():
    return distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )


def _kill_a_busy_worker(client, ready, done) -> int | None:
    """Once ``ready()`` holds, SIGKILL the process of a worker that is running a task; its pid
    (None if the run ended first)."""
    while not done.is_set():
        if ready():
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                psutil.Process(pid).send_signal(signal.SIGKILL)
                return pid
        done.wait(0.02)
    return None


def _workers_of_this_process() -> list:
    """The processes under this one but Python's resource tracker (multiprocessing starts it
    once for the interpreter's life, with the first process it spawns, and it ends with it)."""
    return [
        p
        for p in family(os.getpid())[1:]
        if "multiprocessing.resource_tracker" not in " ".join(p.cmdline())
    ]


def _run_killing_a_worker(run, ready):
    """``run(client)`` on a 2-worker LocalCluster while one worker process is killed once
    ``ready()`` holds; returns the killed pid and checks that no process outlives the cluster."""
    with _cluster() as cluster, distributed.Client(cluster) as client:
        processes = _workers_of_this_process()
        assert len(processes) >= 2, "the cluster's worker processes had not started"
        done = threading.Event()
        killed: list = []
        killer = threading.Thread(
            target=lambda: killed.append(_kill_a_busy_worker(client, ready, done)), daemon=True
        )
        killer.start()
        try:
            run(client)
        finally:
            done.set()
            killer.join(30)
        pid = killed[0]
        assert pid is not None, "the run ended before a worker could be killed"
        wait_for(lambda: len(client.scheduler_info()["workers"]) == 2, 60, "a new worker")
        processes += _workers_of_this_process()  # with the worker its nanny started again
    assert wait_gone(processes, 10.0) == []
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    return pid


def test_a_worker_killed_during_a_design_search(undisturbed, tmp_path):
    out = tmp_path / "design"

    def exploring():  # the reference study is done and the first designs are under way
        return (out / "reference" / "table.json").is_file() and _rows(out / "rows")

    result = {}
    search = {**SEARCH, "refine": 0, "study": False}  # the exploration (as test_design's Dask test)
    _run_killing_a_worker(
        lambda client: result.update(run=design_knee(out=out, scheduler=client, **search)),
        exploring,
    )
    reference = [r for r in read_design_table(undisturbed / "design") if r["phase"] == "explore"]
    assert len(result["run"].rows) == len(reference)  # every row
    assert_same_design_table(read_design_table(out), reference)
    assert result["run"].counts["ok"] == 2


def test_a_worker_killed_during_a_robustness_run(undisturbed, tmp_path):
    out = tmp_path / "robust"
    result = {}
    _run_killing_a_worker(
        lambda client: result.update(
            run=run_robustness(out, variants=TWO, scheduler=client, **ROBUST)
        ),
        lambda: _rows(out / "variants" / "defaults" / "rows"),
    )
    assert result["run"].computed == 8  # every point
    assert read_matrix(out) == read_matrix(undisturbed / "robust")
    for variant in ("defaults", "clearance_5cm"):
        got, ref = out / "variants" / variant, undisturbed / "robust" / "variants" / variant
        assert_same_table(got, ref, COMPARED, rtol=1e-9)


# ------------------------------------------------------------------------ the commands killed
def _best_study(folder):
    """The folder of the study of the best design (``best_study_ID``), or None."""
    return next(iter(sorted(folder.glob("best_study_*"))), None)


def _start(args):
    """A command to kill (its output is not read: a full pipe would stop it)."""
    return subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=restore_ctrl_c
    )


def test_a_design_search_killed_at_each_phase_resumes(undisturbed, tmp_path):
    out = tmp_path / "design"
    command = [sys.executable, "-m", "bipedknee", *DESIGN_CLI, "--out", str(out)]
    phases = {
        "the reference study": lambda: _rows(out / "reference" / "rows"),
        "the exploration": lambda: _rows(out / "rows"),
        "the refinement": lambda: any(p.startswith("refine") for p in _phases(out)),
        "the best design's study": lambda: _best_study(out) is not None,
    }
    for what, predicate in phases.items():
        proc = _start(command)
        # the best design's study starts its own pool: killed once its workers are there
        ready = lambda p=proc, q=predicate: q() and len(family(p.pid)) >= 3  # noqa: E731
        kill_when(proc, ready, what)
        assert not (out / "report.md").exists(), f"the search ended before {what}"
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_design_table(read_design_table(out), read_design_table(undisturbed / "design"))
    best = _best_study(undisturbed / "design")
    assert _best_study(out).name == best.name  # the same best design
    assert_same_table(_best_study(out), best, COMPARED, rtol=1e-9)
    assert (out / "report.md").is_file() and not list(out.rglob(".*.tmp"))


def test_a_robustness_run_killed_in_each_variant_resumes(undisturbed, tmp_path):
    out = tmp_path / "robust"
    command = [sys.executable, "-m", "bipedknee", *ROBUST_CLI, "--out", str(out), "--workers", "2"]
    for variant in ("defaults", "clearance_5cm"):
        rows = out / "variants" / variant / "rows"
        kill_when(_start(command), lambda rows=rows: _rows(rows), f"the variant {variant}")
        assert not (out / "matrix.json").exists()
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert read_matrix(out) == read_matrix(undisturbed / "robust")
    for variant in ("defaults", "clearance_5cm"):
        got, ref = out / "variants" / variant, undisturbed / "robust" / "variants" / variant
        assert_same_table(got, ref, COMPARED, rtol=1e-9)
    assert not alive(_workers_of_this_process())
