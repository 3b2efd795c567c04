"""The knee design search's run over a locked design folder: the reference study, the
exploration and refinement (:mod:`.design_phases`), the oracle's check of the designs the report
states, the best design's study and the report (see :mod:`.design` for what it computes and the
folder it writes).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, describe_os_error, inside, remove_temporary_files
from ..exceptions import StudyError
from ..gait.result import Gait
from ..gait.warm_start import warm_parameters
from .design_config import DesignConfig, DesignResult
from .design_folder import (
    BEST_FILE,
    LOCK_FILE,
    check_design_output,
    check_objective,
    design_row_record,
    gait_file,
    load_design_rows,
    score,
)
from .design_phases import explore, refine
from .design_space import speed_column
from .executors import make_executor
from .folder import read_manifest, recorded_runs, save_gait, with_this_run, write_table
from .folder_lock import FolderLock
from .rows import point_name

#: Least time between two writes of the tables during a search [s]: the rows are written at once
#: (each is the record a rerun resumes from), the tables (derived from them, about 0.1-0.3 s to
#: write at 700 designs) at most this often and at the end of each phase, which kept a default
#: search from spending a minute rewriting them.
TABLE_INTERVAL = 5.0

#: Designs the report states by their numbers, best first (its table of the ten best); their
#: gaits, and those of the families' starts and bests, pass the oracle before it is written.
STATED_DESIGNS = 10

#: Folder of the reference study (single axis and reconstruction) inside the design folder.
REFERENCE_FOLDER = "reference"

#: The manifest of a design folder: the search's configuration, digest and runs.
MANIFEST = "design.json"


def run_design(config: DesignConfig) -> DesignResult:
    """Run (or resume) a design search in its folder (:func:`~bipedknee.study.design.design_knee`,
    whose arguments ``config`` holds, checked)."""
    tic = time.perf_counter()
    out = config.out
    check_design_output(out)
    lock = FolderLock(out, LOCK_FILE, "design search")
    lock.acquire()
    try:
        run = _Run(
            out,
            config.record(),
            config.space,
            config.workers,
            config.scheduler,
            config.progress,
            config.max_designs,
            lock,
        )
        return run.execute(tic, config.study, config.figures)
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        raise StudyError(
            f"cannot write the design folder ({describe_os_error(exc)}{where}); every design "
            "finished so far is kept: fix the cause and rerun the same command to resume",
            out,
        ) from exc
    finally:
        lock.release()


class _Run:
    """One run over a locked design folder."""

    def __init__(self, out, config, space, workers, scheduler, progress, max_designs, lock):
        self.out, self.config, self.space = out, config, space
        self.speeds = tuple(config["speeds"])
        self.keys = [speed_column(v) for v in self.speeds]
        self.columns = space.columns(self.speeds)
        self.workers, self.scheduler = workers, scheduler
        self.progress, self.max_designs = progress, max_designs
        self.digest = hashlib.sha256(
            json.dumps(config, sort_keys=True, default=str).encode()
        ).hexdigest()[:16]
        self.notes: list[str] = []
        if lock.stale is not None:
            self.notes.append(
                f"{LOCK_FILE}: left by process {lock.stale}, which has ended; taken over"
            )
        self.write_lock = threading.Lock()
        self.stop = threading.Event()
        self.computed = 0
        self.submitted = 0
        self.bar: Any = None
        self.tables_written = -math.inf
        self.unbacked: dict[str, str] = {}  # design id -> why its gaits back no number
        self.unbacked_reference: tuple[str, float, str] | None = None

    # --------------------------------------------------------------------------- plumbing
    def phase(self, name: str) -> None:
        if self.bar is not None:
            self.bar.set_description(f"knee design: {name}", refresh=True)
        elif self.progress:
            from tqdm.auto import tqdm

            tqdm.write(f"knee design: {name}", file=sys.stderr)

    def note(self, text: str) -> None:
        """A line of what this run found and repaired: in the result's notes and on stderr."""
        self.notes.append(text)
        if self.bar is not None:
            self.bar.write(f"bipedknee: {text}", file=sys.stderr)
        else:
            print(f"bipedknee: {text}", file=sys.stderr, flush=True)

    def tick(self, count: int = 1) -> None:
        if self.bar is not None and count:
            self.bar.update(count)

    def manifest(self) -> None:
        """Write ``design.json``: the search's configuration and digest, and the runs over the
        folder.

        Raises:
            StudyError: The folder holds a search with other parameters.
        """
        old: Any = {}
        try:
            old = read_manifest(self.out, MANIFEST) or {}
            if not isinstance(old, dict):
                raise ValueError("not an object")
        except (OSError, ValueError) as exc:
            self.notes.append(f"{MANIFEST} is unreadable ({exc}); it is rewritten")
            old = {}
        if old and old.get("digest") != self.digest:
            raise StudyError(
                "the folder holds a design search with other parameters "
                f"({old.get('config')}); use another --out folder",
                self.out,
            )
        record = {
            "format": "bipedknee-design/1",
            "digest": self.digest,
            "config": self.config,
            "runs": with_this_run(recorded_runs(old)),
        }
        atomic_write_text(self.out / MANIFEST, json.dumps(record, indent=1))

    def record(self, row: dict[str, Any], tables: bool = True) -> None:
        """Write a finished design: its row, then the tables (unless ``tables`` is false: the
        caller writes them after a batch)."""
        with self.write_lock:
            if self.stop.is_set():
                return
            atomic_write_text(
                self.out / "rows" / f"{row['id']}.json",
                json.dumps(design_row_record(row, self.columns, self.digest)),
            )
            self.done[row["id"]] = row
            if tables and time.monotonic() - self.tables_written >= TABLE_INTERVAL:
                self.write_tables()

    def write_tables(self) -> None:
        """The tables of every row (the caller holds ``write_lock``)."""
        write_table(self.out, self.sorted_rows(), self.columns)
        self.tables_written = time.monotonic()

    def sorted_rows(self) -> list[dict[str, Any]]:
        def key(row):
            phase = row["phase"]
            return (phase != "explore", phase, row["index"])

        return sorted(self.done.values(), key=key)

    # --------------------------------------------------------------------------- references
    def references(self, reference_rows) -> dict[str, dict[str, Any]]:
        """Per objective speed, the reference costs and warm starts, each from a gait that
        passes the oracle (:func:`~.backing.backing_reason`).

        Raises:
            StudyError: A robot without a feasible gait at an objective speed, or one whose gait
                fails the oracle (:attr:`unbacked` names its row file).
        """
        from .backing import backing_reason

        out = {}
        self.unbacked_reference = None
        folder = self.out / REFERENCE_FOLDER
        for v, k in zip(self.speeds, self.keys, strict=True):
            entry: dict[str, Any] = {}
            for robot in ("revolute", "fourbar"):
                rows = [
                    r
                    for r in reference_rows
                    if r["robot"] == robot
                    and abs(float(r["speed"]) - v) < 1e-9
                    and r["status"] == "ok"
                    and r["feasible"]
                ]
                if not rows:
                    raise StudyError(
                        f"the reference study has no feasible gait of {robot} at {v:g} m/s: "
                        "choose other objective speeds",
                        folder,
                    )
                reason = backing_reason(
                    folder,
                    rows[0]["gait_file"],
                    {"cost": rows[0]["cost"], "delta": rows[0]["delta"]},
                    rows[0].get("gait_sha256"),
                    robot,
                    v,
                )
                if reason:
                    self.unbacked_reference = (robot, v, reason)
                    raise StudyError(
                        f"the reference study's {robot} row at {v:g} m/s cannot back an "
                        f"objective: {reason}",
                        folder,
                    )
                gait = Gait.load(inside(folder, rows[0]["gait_file"], "gait_file"))
                entry[robot] = float(rows[0]["cost"])
                entry[f"{robot}_parameters"] = warm_parameters(gait)
            out[k] = entry
        return out

    def starts(self, own: Mapping[str, Sequence[float]] | None = None):
        """Per objective speed, the warm starts: the family's own gait (refinement), the
        reconstruction's, the single-axis robot's."""
        out = []
        for k in self.keys:
            ref = self.refs[k]
            speed_starts = []
            if own and k in own:
                speed_starts.append(("family", list(own[k])))
            speed_starts.append(("reconstruction", ref["fourbar_parameters"]))
            speed_starts.append(("single-axis", ref["revolute_parameters"]))
            out.append(speed_starts)
        return out

    def submit(self, row: dict[str, Any], own=None) -> Future:
        function, arguments = self.space.evaluation(self.geometry_of(row))
        self.submitted += 1
        return self.executor.submit(
            function, *arguments, self.speeds, self.config["options"], self.starts(own)
        )

    def geometry_of(self, row: Mapping[str, Any]):
        """The design of a row (a four-bar's geometry, a single axis's axis)."""
        return self.space.design_of(row)

    def budget_left(self) -> bool:
        return self.max_designs is None or self.submitted < self.max_designs

    def finish(self, row: dict[str, Any], result: Mapping[str, Any]) -> dict[str, Any]:
        """Write a computed design: its gait files (one per objective speed with a gait), then
        its row with their hashes (:meth:`record`)."""
        for k, entry in result["speeds"].items():
            if "gait" in entry:
                name = gait_file(row["id"], k)
                with self.write_lock:
                    if self.stop.is_set():
                        return row
                    entry["gait_sha256"] = save_gait(self.out, name, entry.pop("gait"))
                entry["gait_file"] = name
        score(row, result, self.speeds, self.refs)
        row["wall_time"] = result.get("wall_time", math.nan)
        self.computed += 1
        self.record(row)
        return row

    # --------------------------------------------------------------------------- phases
    def execute(self, tic: float, study: bool, figures: bool) -> DesignResult:
        from tqdm.auto import tqdm

        from .runner import run_study

        self.manifest()
        for name in ("rows", "gaits"):
            (self.out / name).mkdir(exist_ok=True)
        for folder in (self.out, self.out / "rows", self.out / "gaits"):
            remove_temporary_files(folder)
        self.done = load_design_rows(self.out, self.space, self.digest, self.columns, self.notes)
        for note in self.notes:
            print(f"bipedknee: {note}", file=sys.stderr, flush=True)
        options = self.config["options"]
        reference = dict(self.config["reference_study"])
        timings: dict[str, float] = {}
        clock = time.perf_counter()
        self.phase("reference study (single axis and reconstruction)")
        for attempt in range(2):  # a reference gait that fails the oracle is computed again
            reference_rows = run_study(
                robots=("revolute", "fourbar"),
                out=self.out / REFERENCE_FOLDER,
                workers=self.workers,
                scheduler=self.scheduler,
                progress=self.progress,
                figures=False,
                free_limit=False,
                **reference,
                **options,
            ).rows
            try:
                self.refs = self.references(reference_rows)
                break
            except StudyError as exc:
                if self.unbacked_reference is None or attempt:
                    raise
                robot, speed, _ = self.unbacked_reference
                self.note(f"{exc.reason}; the point is computed again")
                (self.out / REFERENCE_FOLDER / "rows" / f"{point_name(robot, speed)}.json").unlink(
                    missing_ok=True
                )
        timings["reference"] = time.perf_counter() - clock
        clock = time.perf_counter()
        for row in list(self.done.values()):  # the objective, from the row's own costs
            reason = check_objective(row, self.keys, self.refs)
            if reason:
                self.note(f"rows/{row['id']}.json: {reason}; the design is computed again")
                del self.done[row["id"]]
        total = self.config["designs"] + self.config["refine"] * self.config["refine_evaluations"]
        self.bar = tqdm(
            total=total,
            unit="design",
            desc="knee design: exploration",
            disable=not self.progress,
            dynamic_ncols=True,
        )
        self.executor, shutdown = make_executor(self.workers, self.scheduler)
        complete = False
        try:
            explore(self)
            families = refine(self) if self.budget_left() else []
            complete = self.budget_left()
        except BaseException:
            with self.write_lock:  # what is finished, also in the tables
                self.write_tables()
                self.stop.set()
            self.bar.close()
            self.bar = None
            shutdown(True)
            raise
        try:
            if complete:
                self.check_stated(families, reference_rows)
                best = self.backed_best(families)
            else:  # no best_design.json, no report: the run goes on when rerun
                ok = [r for r in self.done.values() if r["status"] == "ok"]
                best = min(ok, key=lambda r: r["objective"]) if ok else None
        except BaseException:
            shutdown(True)
            raise
        shutdown(False)
        with self.write_lock:
            self.write_tables()
        timings["search"] = time.perf_counter() - clock
        clock = time.perf_counter()
        rows = self.sorted_rows()
        arguments = None
        report: tuple[Path, ...] = ()
        best_rows: list[dict[str, Any]] = []
        if best is not None and complete:
            arguments = self.space.xacro_arguments(self.geometry_of(best))
            atomic_write_text(self.out / BEST_FILE, json.dumps(arguments, indent=1))
            if study:
                self.phase(f"full study of the best design {best['id']}")
                self.bar.close()
                self.bar = None
                folder = self.out / f"best_study_{best['id']}"
                best_rows = run_study(
                    robots=(self.space.knee,),
                    out=folder,
                    workers=self.workers,
                    scheduler=self.scheduler,
                    progress=self.progress,
                    figures=False,
                    robot_arguments={self.space.knee: arguments},
                    free_limit=False,
                    **reference,
                    **options,
                ).rows
                timings["best_study"] = time.perf_counter() - clock
                clock = time.perf_counter()
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if figures and complete and best is not None:
            self.phase("figures and report")
            report = self.space.write_report(
                self.out,
                rows,
                best,
                self.config,
                self.refs,
                families,
                reference_rows,
                best_rows,
                best_study=f"best_study_{best['id']}" if best_rows else None,
                unbacked=self.unbacked,
            )
            timings["report"] = time.perf_counter() - clock
        return DesignResult(
            self.out,
            rows,
            best,
            arguments,
            {k: {r: v[r] for r in ("revolute", "fourbar")} for k, v in self.refs.items()},
            families,
            report,
            time.perf_counter() - tic,
            self.computed,
            tuple(self.notes),
            timings,
        )

    def gaits_reason(self, row: Mapping[str, Any]) -> str:
        """Why a row's numbers are not backed by gaits that pass the oracle (empty when they
        are): each of its gait files, against its C_W and delta (:func:`~.backing.backing_reason`)."""
        from .backing import backing_reason

        for k in self.keys:
            name = row.get(f"gait_{k}")
            if not isinstance(name, str):
                return f"no gait file at {k} m/s"
            reason = backing_reason(
                self.out,
                name,
                {"cost": row[f"cost_{k}"], "delta": row[f"delta_{k}"]},
                row.get("gait_sha256", {}).get(k),
                self.space.knee,
                float(k),
            )
            if reason:
                return reason
        return ""

    def recompute(self, row: Mapping[str, Any], families) -> dict[str, Any]:
        """Compute a design again, from the warm starts it was computed from (a refinement's
        design also from its family's start)."""
        fresh, _ = self.space.design_row(self.geometry_of(row), row["phase"], row["index"])
        own = None
        if row["phase"].startswith("refine"):
            family = next((f for f in families if f"refine{f['family']}" == row["phase"]), None)
            if family is not None and family["start"] in self.done:
                own = self.done[family["start"]].get("parameters") or None
        return self.finish(fresh, self.submit(fresh, own).result())

    def check_stated(self, families, reference_rows) -> None:
        """Put the gaits the report is likely to state (the ten best designs', the families',
        the reference study's) through the oracle on the workers (:func:`~.backing.check_ahead`);
        :meth:`backed_best` and the report then find the outcomes."""
        from .backing import check_ahead, gait_paths

        ok = sorted(
            (r for r in self.done.values() if r["status"] == "ok"), key=lambda r: r["objective"]
        )
        stated = {r["id"] for r in ok[:STATED_DESIGNS]}
        for f in families:
            stated |= {f["start"], f["best"]}
        paths = [self.out / gait_file(i, k) for i in sorted(stated) for k in self.keys]
        self.phase("checking the gaits (oracle)")
        check_ahead(self.executor, paths)
        check_ahead(self.executor, gait_paths(self.out / REFERENCE_FOLDER, reference_rows))

    def backed_best(self, families) -> dict[str, Any] | None:
        """The best design whose gaits pass the oracle (:meth:`gaits_reason`), also checked for
        the ten best and the families' designs the report states: a design whose gaits fail is
        computed again (one line says so), and if its new gaits fail too it is not reported
        (:attr:`unbacked`, the report says why)."""
        self.unbacked = {}
        retried: set[str] = set()
        changed = True
        while changed:  # until the designs stated are all backed
            ok = sorted(
                (
                    r
                    for r in self.done.values()
                    if r["status"] == "ok" and r["id"] not in self.unbacked
                ),
                key=lambda r: r["objective"],
            )
            stated = {r["id"] for r in ok[:STATED_DESIGNS]}
            for f in families:
                stated |= {f["start"], f["best"]}
            changed = False
            for row in [r for r in ok if r["id"] in stated]:
                reason = self.gaits_reason(row)
                if not reason:
                    continue
                changed = True
                if row["id"] in retried:
                    self.unbacked[row["id"]] = reason
                    self.note(f"design {row['id']}: {reason}; it is not reported")
                else:
                    retried.add(row["id"])
                    self.note(f"rows/{row['id']}.json: {reason}; the design is computed again")
                    self.recompute(row, families)
                break
        for f in families:  # their best designs, after any design computed again
            scored = [
                self.done[i]
                for i in f["designs"]
                if i in self.done and self.done[i]["status"] == "ok" and i not in self.unbacked
            ]
            start = self.done.get(f["start"], {})
            f["start_objective"] = start.get("objective", math.nan)
            if scored:
                best = min(scored, key=lambda r: r["objective"])
                f["best"], f["best_objective"] = best["id"], best["objective"]
        backed = [
            r for r in self.done.values() if r["status"] == "ok" and r["id"] not in self.unbacked
        ]
        return min(backed, key=lambda r: r["objective"]) if backed else None
