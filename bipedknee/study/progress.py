"""The knee study's progress on stderr: the phase, a bar of the points and one of the return
sweeps, each with a total fixed from the start (:class:`StudyProgress`), or the counts told to a
callable instead (the robustness run's one bar across its variants)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .._validation import speed_key


def progress_bar(**kwargs: Any):
    """A tqdm progress bar (the one place that makes them, replaced in tests)."""
    from tqdm.auto import tqdm

    return tqdm(dynamic_ncols=True, **kwargs)


def sweep_budgets(done: Mapping[tuple[str, float], Any], chains: Sequence[Any]) -> dict[str, int]:
    """Per robot, the most points its two return sweeps can visit: each sweep visits at most
    every speed of the robot but one (its start), over the speeds of its chains and of the rows
    already in the folder."""
    speeds: dict[str, set[float]] = {}
    for robot, speed in done:
        speeds.setdefault(robot, set()).add(speed_key(speed))
    for chain in chains:
        speeds.setdefault(chain.robot, set()).update(speed_key(s) for s in chain.speeds)
    robots = {chain.robot for chain in chains}
    return {robot: 2 * max(len(s) - 1, 0) for robot, s in speeds.items() if robot in robots}


class StudyProgress:
    """The study's progress: a bar of the points with a total fixed from the start, a bar of the
    return sweeps with a total fixed from the start, and the phase of the study.

    The points bar counts every (robot, speed) of the chains; probe speeds beyond a probe that
    failed are counted as settled ("skipped") rather than taken off the total. The sweeps bar
    counts, per robot, the most points its sweeps can visit (:func:`sweep_budgets`); points a
    sweep turns out not to need are counted as settled when that is known. The clock of the ETA
    starts with :meth:`start`, after the workers are up and the resumed points are counted (they
    count as done, not as speed). Before that, and for the phases after the points (figures,
    report), the phase is shown in the points bar's description or, before the bars exist, as a
    line of its own.

    Args:
        points: Points of the chains.
        sweep_budgets: Robot -> most points of its sweeps (empty without sweeps).
        enabled: Show anything at all; a callable gets the counts instead of bars (see the
            ``progress`` of :func:`run_study`).
    """

    def __init__(self, points: int, sweep_budgets: Mapping[str, int], enabled: Any = True):
        self.points_total = int(points)
        self.budgets = dict(sweep_budgets)
        self.sweeps_total = sum(self.budgets.values())
        self.listener = enabled if callable(enabled) else None
        self.enabled = bool(enabled) and self.listener is None
        if self.listener is not None:
            self.listener("total", self.points_total + self.sweeps_total)
        self.points_done = self.sweeps_done = self.skipped = 0
        self.failures = 0
        self.current = ""
        self.points_bar: Any = None
        self.sweeps_bar: Any = None

    def phase(self, name: str) -> None:
        """Show the phase of the study (``"starting workers"``, ``"solving"``, ``"sweeps"``,
        ``"figures"``, ``"report"``, ...)."""
        if name == self.current:
            return
        self.current = name
        if self.points_bar is not None:
            self.points_bar.set_description(f"knee study: {name}", refresh=True)
        elif self.enabled:
            import sys

            from tqdm.auto import tqdm

            tqdm.write(f"knee study: {name}", file=sys.stderr)

    @property
    def started(self) -> bool:
        return self.points_bar is not None

    def start(self, phase: str = "solving") -> None:
        """Show the bars (their ETA clock starts now), in the given phase."""
        self.current = phase
        self.points_bar = progress_bar(
            total=self.points_total,
            initial=self.points_done,
            unit="point",
            desc=f"knee study: {phase}",
            disable=not self.enabled,
            position=0,
        )
        self._postfix()
        if self.sweeps_total:
            self.sweeps_bar = progress_bar(
                total=self.sweeps_total,
                initial=self.sweeps_done,
                unit="point",
                desc="return sweeps",
                disable=not self.enabled,
                position=1,
            )

    def point(self, count: int = 1, skipped: bool = False, failures: int | None = None) -> None:
        """Count points of the chains as settled (solved, resumed, or skipped probes)."""
        self.points_done += count
        self.skipped += count if skipped else 0
        if self.listener is not None and count:
            self.listener("point", count)
        if failures is not None:
            self.failures = failures
        if self.points_bar is not None:
            self.points_bar.update(count)
            self._postfix()

    def sweep_budget(self, robot: str) -> int:
        return self.budgets.get(robot, 0)

    def sweep(self, count: int = 1) -> None:
        """Count points of the sweeps as settled (solved, or known not to be needed). The sweeps'
        clock starts with the first sweep (they wait for the chains of their robot)."""
        if self.sweeps_bar is not None and self.sweeps_done == 0 and self.sweeps_bar.n == 0:
            self.sweeps_bar.reset(total=self.sweeps_total)  # restarts the clock, same total
        self.sweeps_done += count
        if self.listener is not None and count:
            self.listener("sweep", count)
        if self.sweeps_bar is not None and count:
            self.sweeps_bar.update(count)

    def _postfix(self) -> None:
        info = {}
        if self.failures:
            info["failures"] = self.failures
        if self.skipped:
            info["skipped"] = self.skipped
        if info:
            self.points_bar.set_postfix(info, refresh=False)

    def close(self) -> None:
        for bar in (self.sweeps_bar, self.points_bar):
            if bar is not None:
                bar.close()
        self.sweeps_bar = self.points_bar = None
