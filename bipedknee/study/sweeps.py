"""Return sweeps of the knee study: continuation along the speed axis in both directions.

The gait problem has several local optima at a speed (families of gaits, e.g. with the swing knee
bent or straight at impact), and which one a start reaches depends on where it starts. The study's
chains walk outwards from 1 m/s, so a family that is better at low (or high) speeds is only found
if some start happens to reach it, and is then only carried further out. The sweeps carry every
point's gait to its neighbours: after the chains, one sweep per robot walks up from the lowest
speed with a gait, re-solving each point from the best gait of the point below (one warm start),
then one walks down from the highest, re-solving each point from the best gait of the point
above. A point keeps the cheaper of its gait and the sweep's (by more than :data:`IMPROVEMENT`),
or takes the sweep's where it had none.

Progress is kept in ``sweeps.json`` (written atomically after each point), so an interrupted
study resumes its sweeps where they stopped.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, inside

#: A sweep replaces a point only if it lowers C_W by more than this relative amount (the
#: optimiser's own scatter between starts that reach the same optimum is 1e-5 to 5e-5).
IMPROVEMENT = 1e-4


@dataclass
class Sweep:
    """One sweep of one robot.

    Attributes:
        robot: Robot name.
        direction: ``"up"`` (from the lowest speed) or ``"down"``.
        speeds: Speeds still to visit, in order [m/s].
        source: Speed whose gait warm-starts the next point [m/s].
        finished: Whether the sweep has stopped.
    """

    robot: str
    direction: str
    speeds: list[float]
    source: float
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
        progress: ``progress(count)`` is told of sweep points settled: solved, or known not to be
            needed (see :meth:`start`).
    """

    def __init__(
        self,
        done: dict[tuple[str, float], dict[str, Any]],
        out: Path,
        submit: Callable[[str, float, list[float] | None], Future],
        parameters: Callable[[Mapping[str, Any]], list[float] | None],
        record: Callable[[str, float, dict[str, Any], str], None],
        progress: Callable[[int], None] | None = None,
    ):
        self.done, self.out = done, out
        self.submit, self.parameters, self.record = submit, parameters, record
        self.progress = progress or (lambda count: None)
        self.sweeps: list[Sweep] = []
        self.pending: dict[Future, Sweep] = {}
        self.solved = 0
        self.seconds = 0.0  # optimiser time of the re-solved points
        self._state = _load_state(out)

    def start(self, robot: str, budget: int = 0, fresh: bool = False) -> None:
        """Plan the two sweeps of a robot (resumed from ``sweeps.json`` unless ``fresh``) and run
        them, the upward one first (one after the other, so that the result does not depend on
        timing).

        Args:
            robot: Robot name.
            budget: Points the progress counts for the robot's sweeps (an upper bound); what the
                plan does not need of it is reported settled at once.
            fresh: Start over, ignoring the saved progress (points computed again since).
        """
        if self.plan(robot, budget, fresh):
            self.run(robot)

    def run(self, robot: str) -> None:
        """Submit the next point of the robot's planned sweeps (see :meth:`plan`)."""
        self._advance(robot)

    def plan(self, robot: str, budget: int = 0, fresh: bool = False) -> bool:
        """Plan the two sweeps of a robot without submitting anything (see :meth:`start`).

        Returns:
            Whether the robot has sweeps (a point with a feasible gait to start from).
        """
        grid = sorted(s for r, s in self.done if r == robot)
        ok = [s for s in grid if _good(self.done[(robot, s)])]
        if not ok:
            self.progress(budget)
            return False
        for direction, order in (("up", grid), ("down", grid[::-1])):
            start = ok[0] if direction == "up" else ok[-1]
            sweep = Sweep(robot, direction, order[order.index(start) + 1 :], start)
            saved = None if fresh else self._state.get(sweep.name)
            if saved is not None and _good(self.done.get((robot, saved["source"]), {})):
                sweep.speeds = [s for s in sweep.speeds if s in saved["speeds"]]
                sweep.source, sweep.finished = saved["source"], saved["finished"]
            self.sweeps.append(sweep)
        planned = sum(len(s.speeds) for s in self.sweeps if s.robot == robot and not s.finished)
        self.progress(max(budget - planned, 0))
        return True

    def handle(self, fut: Future) -> None:
        """Take in a finished point of a sweep (a future from :attr:`pending`)."""
        sweep = self.pending.pop(fut)
        result = fut.result()
        speed = sweep.speeds.pop(0)
        self.solved += 1
        self.progress(1)
        self.seconds += float(result["row"]["wall_time"])
        old, new = self.done[(sweep.robot, speed)], result["row"]
        if _good(new) and (not _good(old) or new["cost"] < old["cost"] * (1 - IMPROVEMENT)):
            new["start"] = f"sweep {sweep.direction} from {sweep.source:g} m/s"
            self.record(sweep.robot, speed, result, f"sweep-{sweep.direction}")
        if _good(self.done[(sweep.robot, speed)]):
            sweep.source = speed  # the next point starts from this point's best gait
        self._advance(sweep.robot)

    def _advance(self, robot: str) -> None:
        """Submit the next point of the robot's first unfinished sweep."""
        for sweep in self.sweeps:
            if sweep.robot != robot or sweep.finished:
                continue
            x0 = self.parameters(self.done[(robot, sweep.source)]) if sweep.speeds else None
            if x0 is not None:
                self.pending[self.submit(robot, sweep.speeds[0], x0)] = sweep
                break
            sweep.finished = True
            self.progress(len(sweep.speeds))  # points it will not visit (x0 unreadable)
        _save_state(self.out, self.sweeps, self._state)


def _good(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok" and bool(row.get("feasible"))


def _load_state(out: Path) -> dict[str, Any]:
    """The sweeps' progress from ``sweeps.json``; a missing or damaged file (or entry) is empty:
    those sweeps start over."""
    try:
        data = json.loads(inside(out, "sweeps.json", "sweeps.json").read_text())
    except (OSError, ValueError):
        return {}  # no sweep ran yet (or a damaged file)
    if not isinstance(data, dict):
        return {}
    return {name: entry for name, entry in data.items() if _valid_entry(entry)}


def _valid_entry(entry: Any) -> bool:
    def speed(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    return (
        isinstance(entry, dict)
        and isinstance(entry.get("speeds"), list)
        and all(speed(v) for v in entry["speeds"])
        and speed(entry.get("source"))
        and isinstance(entry.get("finished"), bool)
    )


def _save_state(out: Path, sweeps: list[Sweep], state: dict[str, Any]) -> None:
    for s in sweeps:
        state[s.name] = {
            "speeds": s.speeds,
            "source": s.source,
            "finished": s.finished,
        }
    atomic_write_text(out / "sweeps.json", json.dumps(state, indent=1))
