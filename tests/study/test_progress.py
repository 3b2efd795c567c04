"""The study's progress bars: totals fixed from the start, reached at the end, and the phase shown.

The solver is a fake (every point is the stored 1 m/s gait, relabelled), so the counts are known by
hand: the bars are captured by replacing the one function of the study that makes them.
"""

from __future__ import annotations

import io
import json
import time

import pytest
from _gaits import gait
from tqdm import tqdm

import bipedknee.study.progress as progress
import bipedknee.study.runner as study
from bipedknee.gait.result import Gait
from bipedknee.study import rows
from bipedknee.study.runner import run_study

SPEEDS = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: The fake finds no gait above this speed [m/s].
LAST_GAIT = 1.05


class RecordingBar(tqdm):
    """A tqdm bar that records its total and count at every change."""

    made: list[RecordingBar] = []

    def __init__(self, *args, **kwargs):
        self.events: list[tuple[str, object, float, float]] = []
        self.descriptions: list[str] = []
        super().__init__(*args, file=io.StringIO(), mininterval=0, **kwargs)
        self.made.append(self)
        self.events.append(("init", None, self.total, self.n))

    def update(self, n=1):
        out = super().update(n)
        self.events.append(("update", n, self.total, self.n))
        return out

    def set_description(self, desc=None, refresh=True):
        self.descriptions.append(desc)
        super().set_description(desc, refresh)

    def close(self):
        if not self.disable:
            self.events.append(("close", None, self.total, self.n))
        super().close()


def fake_solver(calls):
    template = gait("revolute").to_dict()

    def solve_point(robot, speed, options, restarts, x0, arguments=None, reuse=None):
        calls.append((speed, restarts, time.time()))
        if speed > LAST_GAIT:
            return {
                "row": rows.failed_row(robot, speed, "no gait (fake)", 0.0),
                "gait": None,
                "parameters": None,
            }
        data = json.loads(json.dumps(template))
        data["speed"], data["cost"] = speed, 10.0 * speed
        g = Gait.from_dict(data)
        return {
            "row": rows.gait_row(g, robot, speed, 0.0),
            "gait": g.to_dict(),
            "parameters": list(g.metrics["parameters"].values()),
        }

    return solve_point


@pytest.fixture
def bars(monkeypatch):
    from bipedknee.gait.kernels import _jit

    calls: list = []
    # a warm kernel cache: the fake solver needs no kernels, and the phases asserted here must
    # not depend on whether an earlier process left this machine's cache complete (a cold cache
    # adds the compilation phase, which test_kernel_compilation_is_a_phase_before_the_clock checks)
    monkeypatch.setattr(_jit, "cache_is_complete", lambda: True)
    RecordingBar.made = []
    monkeypatch.setattr(study, "solve_point", fake_solver(calls))
    monkeypatch.setattr(progress, "progress_bar", RecordingBar)
    return RecordingBar.made, calls


def run(out, **kwargs):
    options = dict(
        robots=("revolute",),
        speeds=SPEEDS,
        out=out,
        workers=1,
        probe=True,
        probe_min=0.2,
        probe_max=1.2,
        progress=True,
        figures=False,
    )
    return run_study(free_limit=False, **{**options, **kwargs})


def check_fixed(bar) -> None:
    """The total never changed, and the count never passed it."""
    totals = {total for _, _, total, _ in bar.events}
    assert totals == {bar.events[0][2]}, bar.events
    assert all(n <= total for _, _, total, n in bar.events)


def test_totals_fixed_from_the_start_and_reached(bars, tmp_path, capsys):
    made, calls = bars
    result = run(tmp_path / "out")
    points, sweeps = made
    # chains: 0.9 up to the probes 1.0, 1.1 (fails: 1.2 is skipped) and 0.8 down to 0.4, 0.3, 0.2
    assert points.events[0][2] == 6 + 3 + 2 == 11
    assert result.computed == 10 and len(result.rows) == 10
    # sweeps: each may visit every speed of the robot but its start, 2 x (11 - 1); they visit
    # 0.3 to 1.1 upwards from 0.2 (9) and 0.9 down to 0.2 from 1.0 (8)
    assert sweeps.events[0][2] == 20
    assert result.revisited == 17
    assert len(calls) == 10 + 17
    # the clock starts before the first point is solved (even in this process, workers=1)
    assert points.start_t <= min(t for *_, t in calls)
    # the sweeps' clock starts after the chains, whose time is not theirs
    assert sweeps.start_t >= max(t for _, restarts, t in calls if restarts) > points.start_t
    for bar in made:
        check_fixed(bar)
        assert bar.events[-1][0] == "close" and bar.events[-1][3] == bar.events[0][2]
    assert points.postfix and "skipped=1" in points.postfix and "failures=1" in points.postfix
    assert "knee study: sweeps" in points.descriptions  # the phase after the chains
    assert points.desc.startswith("knee study: ")
    err = capsys.readouterr().err
    assert err.startswith("knee study: starting workers")  # a line of its own before the bars


def test_resumed_points_count_as_done_not_as_speed(bars, tmp_path):
    made, calls = bars
    run(tmp_path / "out")
    made.clear()
    calls.clear()
    run(tmp_path / "out")
    points, sweeps = made
    assert calls == []
    for bar in (points, sweeps):
        check_fixed(bar)
        assert bar.initial == bar.total == bar.n  # counted before the clock started
    assert (points.total, sweeps.total) == (11, 20)


def test_interrupted_run_keeps_its_totals(bars, tmp_path):
    made, _ = bars
    run(tmp_path / "out", max_points=3)
    points, sweeps = made
    check_fixed(points)
    check_fixed(sweeps)
    assert points.total == 11 and points.n == 3
    assert sweeps.n == 0  # no chain finished: no sweep planned


def test_without_sweeps_one_bar(bars, tmp_path):
    made, calls = bars
    run(tmp_path / "out", sweeps=False)
    (points,) = made
    check_fixed(points)
    assert points.total == points.n == 11
    assert len(calls) == 10


def test_phases_of_the_outputs(bars, tmp_path):
    pytest.importorskip("matplotlib")
    made, _ = bars
    run(tmp_path / "out", speeds=(0.9, 1.0), probe=False, sweeps=False, figures=True)
    (points,) = made
    check_fixed(points)
    assert points.descriptions[-2:] == ["knee study: figures", "knee study: report"]
    assert (tmp_path / "out" / "report.html").is_file()


def test_no_progress_shows_nothing(bars, tmp_path, capsys):
    made, _ = bars
    run(tmp_path / "out", progress=False)
    assert all(bar.disable for bar in made)
    assert capsys.readouterr().err == ""


def test_kernel_compilation_is_a_phase_before_the_clock(bars, tmp_path, capsys, monkeypatch):
    """A cold kernel cache is filled before the workers start, shown as a line of its own, and
    its time is not in the ETA (the bars start after it)."""
    import bipedknee.gait.compilation as compilation
    from bipedknee.gait.kernels import _jit

    made, _ = bars
    compiled = []
    monkeypatch.setattr(_jit, "cache_is_complete", lambda: False)
    monkeypatch.setattr(compilation, "compile_kernels", lambda: compiled.append(time.time()))
    run(tmp_path / "out", sweeps=False)
    assert len(compiled) == 1
    (points,) = made
    assert points.start_t >= compiled[0]
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("knee study: compiling the evaluation kernels")
    assert lines[1] == "knee study: starting workers"
