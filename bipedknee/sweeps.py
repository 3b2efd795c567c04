"""Return sweeps of the knee study: continuation along the speed axis in both directions.

The gait problem has several local optima at a speed (families of gaits, e.g. with the swing knee
bent or straight at impact), and which one a start reaches depends on where it starts. The study's
chains walk outwards from 1 m/s, so a family that is better at low (or high) speeds is only found
if some start happens to reach it, and is then only carried further out. The sweeps carry every
point's gait back: after the chains, one sweep per robot walks up from the lowest speed with a
gait and one walks down from the highest, each re-solving the next point from the previous
point's gait (one warm start). A sweep replaces a point when it finds a cheaper feasible gait
(or a gait where there was none) and goes on; it goes on through a point where it finds the same
optimum, for at most :data:`PATIENCE` such points in a row; it stops at the first point where it
finds a worse optimum (or none).

Progress is kept in ``sweeps.json`` (written atomically after each point), so an interrupted
study resumes its sweeps where they stopped.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .description import atomic_write_text

#: A sweep replaces a point only if it lowers C_W by more than this relative amount (the
#: optimiser's own scatter between starts that reach the same optimum is about 1e-5).
IMPROVEMENT = 1e-4

#: A sweep stops after this many points in a row where it found the same optimum.
PATIENCE = 2


@dataclass
class Sweep:
    """One sweep of one robot.

    Attributes:
        robot: Robot name.
        direction: ``"up"`` (from the lowest speed) or ``"down"``.
        speeds: Speeds still to visit, in order [m/s].
        source: Speed whose gait warm-starts the next point [m/s].
        idle: Points in a row where the sweep found the same optimum.
        finished: Whether the sweep has stopped.
    """

    robot: str
    direction: str
    speeds: list[float]
    source: float
    idle: int = 0
    finished: bool = False

    @property
    def name(self) -> str:
        return f"{self.robot}:{self.direction}"


class Sweeper:
    """Runs the sweeps of each robot once its chains are done (see the module docstring).

    Args:
        done: Rows by (robot, speed), updated in place when a sweep improves a point.
        out: Study folder (for ``sweeps.json``).
        submit: ``submit(robot, speed, x0)`` runs one warm-started point, returns its future.
        parameters: The gait parameters of a row (``None`` if unreadable).
        record: ``record(robot, speed, result, label)`` writes an improved point (its gait to a
            file of its own, named with the label, before its row points to it).
    """

    def __init__(
        self,
        done: dict[tuple[str, float], dict[str, Any]],
        out: Path,
        submit: Callable[[str, float, list[float] | None], Future],
        parameters: Callable[[Mapping[str, Any]], list[float] | None],
        record: Callable[[str, float, dict[str, Any], str], None],
    ):
        self.done, self.out = done, out
        self.submit, self.parameters, self.record = submit, parameters, record
        self.sweeps: list[Sweep] = []
        self.pending: dict[Future, Sweep] = {}
        self.solved = 0
        self._state = _load_state(out)

    def start(self, robot: str) -> None:
        """Plan the two sweeps of a robot (resumed from ``sweeps.json``) and submit them."""
        grid = sorted(s for r, s in self.done if r == robot)
        ok = [s for s in grid if _good(self.done[(robot, s)])]
        if not ok:
            return
        for direction, order in (("up", grid), ("down", grid[::-1])):
            start = ok[0] if direction == "up" else ok[-1]
            sweep = Sweep(robot, direction, order[order.index(start) + 1 :], start)
            saved = self._state.get(sweep.name)
            if saved is not None:
                sweep.speeds = [s for s in sweep.speeds if s in saved["speeds"]]
                sweep.source, sweep.finished = saved["source"], saved["finished"]
                sweep.idle = saved.get("idle", 0)
            self.sweeps.append(sweep)
            self._advance(sweep)

    def handle(self, fut: Future) -> None:
        """Take in a finished point of a sweep (a future from :attr:`pending`)."""
        sweep = self.pending.pop(fut)
        result = fut.result()
        speed = sweep.speeds.pop(0)
        self.solved += 1
        old, new = self.done[(sweep.robot, speed)], result["row"]
        if _good(new) and (not _good(old) or new["cost"] < old["cost"] * (1 - IMPROVEMENT)):
            new["start"] = f"sweep {sweep.direction} from {sweep.source:g} m/s"
            self.record(sweep.robot, speed, result, f"sweep-{sweep.direction}")
            sweep.source, sweep.idle = speed, 0
        elif _good(new) and new["cost"] <= old["cost"] * (1 + IMPROVEMENT):
            # the same optimum: keep the point, carry on from it for a while
            sweep.source, sweep.idle = speed, sweep.idle + 1
            sweep.finished = sweep.idle >= PATIENCE
        else:
            sweep.finished = True  # a worse optimum (or none): the chains' gaits stand
        self._advance(sweep)

    def _advance(self, sweep: Sweep) -> None:
        if not sweep.finished and sweep.speeds:
            x0 = self.parameters(self.done[(sweep.robot, sweep.source)])
            if x0 is not None:
                self.pending[self.submit(sweep.robot, sweep.speeds[0], x0)] = sweep
                _save_state(self.out, self.sweeps, self._state)
                return
        sweep.finished = True
        _save_state(self.out, self.sweeps, self._state)


def _good(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok" and bool(row.get("feasible"))


def _load_state(out: Path) -> dict[str, Any]:
    try:
        return json.loads((out / "sweeps.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}  # no sweep ran yet (or a damaged file): sweeps start over


def _save_state(out: Path, sweeps: list[Sweep], state: dict[str, Any]) -> None:
    for s in sweeps:
        state[s.name] = {
            "speeds": s.speeds,
            "source": s.source,
            "idle": s.idle,
            "finished": s.finished,
        }
    atomic_write_text(out / "sweeps.json", json.dumps(state, indent=1))
