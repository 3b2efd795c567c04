"""Fuzzing the readers: files from others are mutated and every reader either
accepts them or raises one of bipedknee's exceptions, in bounded time and memory.

The valid files are made by the real code once per module (a tiny knee design search, whose
``reference/`` folder is a study of both robots, and a robustness folder): gait files of both
robots (and one that records its robot as URDF text), study rows and ``study.json``, design rows,
``design.json``, ``table.json`` and ``best_design.json``, and ``robustness.json``. Hypothesis
mutates them, as JSON (a value replaced by another type, NaN, infinities, huge or tiny numbers,
unicode; every number of a part replaced at once; a key removed or added; a list or a text grown
or cut short, the recorded URDF too; a wrong top-level type) and as text (truncated, a byte
changed, bytes that are not UTF-8, a value nested 100 000 levels deep, a number of 5000 digits, a
duplicated key, NaN literals). The assertions hold whatever the
rows hold (they only ask "accepted, or a project exception"), so they stand when the formats
grow fields.

Every example runs with a fixed seed and no example database (``derandomize=True``), so CI runs
the same examples (about 1900) on every machine. FIFOs and files past their size bound are
given to every reader too.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.exceptions import BipedKneeError

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bipedknee.cli.parsing import read_arguments  # noqa: E402
from bipedknee.study import config as study_config  # noqa: E402
from bipedknee.study import design as design_module  # noqa: E402
from bipedknee.study import robustness as robustness_module  # noqa: E402
from bipedknee.study import rows as rows_module  # noqa: E402
from bipedknee.study import runner  # noqa: E402
from bipedknee.study.design_folder import load_design_rows  # noqa: E402
from bipedknee.study.design_run import _Run  # noqa: E402

#: Examples of each property test: 13 tests, about 1900 examples in all (about 60 s on 2 cores;
#: the gait with its URDF costs most, a parse of the URDF each).
EXAMPLES = 150

#: Longest one reader may take on one mutated file [s]: a valid gait file loads in about 20 ms;
#: 10 s leaves room for a loaded CI machine and still catches a hang.
READ_SECONDS = 10.0

#: Most memory one reader may allocate on one mutated file [bytes]: the files are under 1 MB.
READ_BYTES = 200 * 1024 * 1024

FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

#: The search behind the fixtures: 16 Sobol points (2 admissible with seed 1, both ``ok``), no
#: refinement, one objective speed, a one-point reference study per robot (about 5 s).
SEARCH = dict(
    speeds=(1.0,),
    designs=16,
    refine=0,
    seed=1,
    study=False,
    figures=False,
    progress=False,
    workers=1,
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
)


# ------------------------------------------------------------------------------ valid files
@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A design folder (with its reference study) and a robustness folder, made by the real code."""
    root = tmp_path_factory.mktemp("fuzz")
    result = design_module.design_knee(out=root / "design", **SEARCH)
    assert result.counts.get("ok", 0) >= 1 and result.best_arguments is not None
    robust = root / "robust"
    run = bk.run_robustness(
        robust,
        variants=robustness_module.VARIANTS[:2],
        robots=("revolute",),
        speeds=(1.0,),
        restarts=0,
        sweeps=False,
        progress=False,
        figures=False,
        workers=1,
        max_points=0,
    )
    assert run.computed == 0 and (robust / "robustness.json").is_file()
    return SimpleNamespace(root=root, design=root / "design", robust=robust)


def _doc(path: Path):
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def gait_docs(folders):
    """The reference study's gait files of both robots, and the four-bar's recorded as URDF text."""
    gaits = folders.design / "reference" / "gaits"
    docs = {name: _doc(gaits / f"{name}_v1.000.json") for name in ("revolute", "fourbar")}
    urdf = copy.deepcopy(docs["fourbar"])
    urdf["robot"], urdf["robot_parameters"] = "my_fourbar", {}
    urdf["robot_urdf"] = bk.load_biped("fourbar").description.urdf
    docs["urdf"] = urdf
    for doc in docs.values():  # each is a gait the reader accepts as it is
        assert isinstance(bk.Gait.from_dict(doc), bk.Gait)
    return docs


# ------------------------------------------------------------------------------ mutations
#: Values that replace a field: other types, non-finite and extreme numbers, unicode.
NASTY = st.one_of(
    st.sampled_from(
        [
            None,
            True,
            False,
            0,
            -1,
            1,
            3,
            3.0,
            1e308,
            -1e308,
            5e-324,
            1e-300,
            math.nan,
            math.inf,
            -math.inf,
            10**400,
            -(10**400),
            2**63,
            "",
            "nan",
            "1.0",
            "../../etc/passwd",
            "/tmp/x",
            "gaits/../../x.json",
            "\u202e\u00e9\u2713\ud83e\udd16",
            "\ud800",
            "\x00",
            [],
            {},
            [[]],
            [None],
            [math.nan] * 5,
            {"": None},
            {"a": {"b": {"c": []}}},
        ]
    ),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6),
    st.lists(st.lists(st.floats(-10, 10), min_size=0, max_size=6), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers() | st.floats() | st.none(), max_size=3),
)

#: What replaces the numbers of a document (every one under a node at once): JSON can hold each.
SPOILERS = st.sampled_from(
    [math.nan, math.inf, -math.inf, 10**400, -(10**400), 1e308, -1e308, 0, -1, "1", None, [], True]
)

#: Placeholder of a value that becomes text no JSON encoder writes (deep nesting, long numbers).
_SENTINEL = "\x00bipedknee-fuzz\x00"
_SENTINEL_JSON = json.dumps(_SENTINEL)


class _Valid:
    """A valid document, shown short in Hypothesis' reports."""

    def __init__(self, doc):
        self.doc = doc

    def __repr__(self) -> str:
        return f"<valid {type(self.doc).__name__} of {len(json.dumps(self.doc))} characters>"


@st.composite
def _structural(draw, valid):
    """The file of the document with one change at a random place (bytes)."""
    doc = copy.deepcopy(valid.doc)
    ascii_only = draw(st.booleans())
    if draw(st.integers(0, 19)) == 0:  # a wrong top-level type
        doc = draw(st.sampled_from([[], [doc], "text", 42, None, 1.5, True]))
        return json.dumps(doc).encode()
    parent, key, node = None, None, doc
    while isinstance(node, (dict, list)) and node and draw(st.integers(0, 3)) > 0:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        parent, key = node, draw(st.sampled_from(keys))
        node = parent[key]
    actions = ["replace", "replace", "remove", "add", "grow", "text", "numbers", "numbers"]
    action = draw(st.sampled_from(actions))
    text_value = None
    if action == "text":  # a value that only text can hold
        action = "replace"
        depth = draw(st.sampled_from([64, 1000, 100_000]))
        text_value = draw(
            st.sampled_from(
                [
                    "[" * depth + "]" * depth,
                    '{"a":' * depth + "1" + "}" * depth,
                    "9" * 5000,
                    "-0." + "0" * 5000 + "1",
                    "1e99999",
                    "NaN",
                    "-Infinity",
                ]
            )
        )
    value = _SENTINEL if text_value is not None else draw(NASTY)
    if action == "numbers" or (isinstance(node, (int, float)) and draw(st.booleans())):
        value = draw(SPOILERS)
    if action == "replace":
        if parent is None:
            doc = value
        else:
            parent[key] = value
    elif action == "remove" and parent is not None:
        del parent[key]
    elif action == "add" and isinstance(node, dict):
        node[draw(st.text(max_size=8))] = value
    elif action == "add" and isinstance(node, list):
        node.insert(draw(st.integers(0, len(node))), value)
    elif action == "grow" and isinstance(node, list) and node:
        node.extend([node[-1]] * draw(st.sampled_from([1, 100, 30_000])))
    elif action == "numbers":  # every number under the node (one field is seldom drawn)
        doc = _every_number(doc, node, value)
    elif action == "grow" and isinstance(node, str) and draw(st.booleans()):  # cut short
        replacement = node[: draw(st.integers(0, max(len(node) - 1, 0)))]
        if parent is None:
            doc = replacement
        else:
            parent[key] = replacement
    elif action == "grow" and isinstance(node, str):
        replacement = node * draw(st.sampled_from([2, 1000]))
        if parent is None:
            doc = replacement
        else:
            parent[key] = replacement
    text = json.dumps(doc, ensure_ascii=ascii_only)
    if text_value is not None:
        text = text.replace(_SENTINEL_JSON, text_value)
    return text.encode("utf-8", "surrogatepass")


def _every_number(doc, node, value):
    """``doc`` with every number (not a bool) under ``node`` replaced by ``value``."""

    def replace(item):
        if isinstance(item, dict):
            for key in item:
                item[key] = replace(item[key])
        elif isinstance(item, list):
            item[:] = [replace(v) for v in item]
        elif isinstance(item, (int, float)) and not isinstance(item, bool):
            return value
        return item

    replaced = replace(node)
    return replaced if node is doc else doc


@st.composite
def _textual(draw, valid):
    """The file's text with a change no JSON document can make (or a different encoding)."""
    data = json.dumps(valid.doc).encode("utf-8")
    action = draw(st.sampled_from(["truncate", "byte", "bytes", "duplicate", "prefix", "empty"]))
    if action == "truncate":
        return data[: draw(st.integers(0, max(len(data) - 1, 0)))]
    if action == "byte" and data:
        at = draw(st.integers(0, len(data) - 1))
        return data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1 :]
    if action == "bytes":
        at = draw(st.integers(0, len(data)))
        junk = draw(st.sampled_from([b"\xff\xfe", b"\xc3", b"\x00", b"\xed\xa0\x80", b"}]"]))
        return data[:at] + junk + data[at:]
    if action == "duplicate" and data.lstrip().startswith(b"{"):
        # a key given twice: JSON parsers keep the last one
        body = data.lstrip()[1:]
        key = draw(st.sampled_from(["format", "status", "digest", "id", "robot", "setup", "x"]))
        dup = json.dumps({key: draw(NASTY)})[1:-1].encode()
        first = draw(st.booleans())
        return b"{" + (dup + b", " + body if first else body.rstrip()[:-1] + b", " + dup + b"}")
    if action == "prefix":
        return draw(st.sampled_from([b"\xef\xbb\xbf", b" \n\t", b"//", b"\x00"])) + data
    return b""


def mutated(doc):
    """Bytes of a file made from the valid document ``doc`` by one mutation."""
    valid = _Valid(doc)
    return st.one_of(_structural(valid), _structural(valid), _textual(valid))


def bounded(call, *args):
    """``call(*args)``: its result, or the project exception it raised (anything else fails the
    test), after checking that it took at most :data:`READ_SECONDS` and :data:`READ_BYTES`."""
    tracemalloc.start()
    tic = time.perf_counter()
    try:
        outcome = call(*args)
    except BipedKneeError as exc:
        outcome = exc
    finally:
        elapsed = time.perf_counter() - tic
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert elapsed < READ_SECONDS, f"{call.__name__} took {elapsed:.1f} s"
    assert peak < READ_BYTES, f"{call.__name__} allocated {peak / 2**20:.0f} MB"
    return outcome


def _write(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


# ------------------------------------------------------------------------------ gait files
@pytest.mark.parametrize("robot", ["revolute", "fourbar", "urdf"])
def test_gait_files(gait_docs, tmp_path, robot):
    doc = gait_docs[robot]
    path = tmp_path / "gait.json"

    @FUZZ
    @given(mutated(doc))
    def check(data):
        outcome = bounded(bk.Gait.load, _write(path, data))
        if isinstance(outcome, bk.Gait):  # accepted: every number it holds is finite
            s = outcome.samples
            for array in (s.t, s.q, s.dq, s.ddq, s.torque, s.actuated_velocity):
                assert np.all(np.isfinite(array))
            assert math.isfinite(outcome.cost) and outcome.period > 0
        else:
            assert isinstance(outcome, bk.GaitFileError), outcome

    check()


def test_gait_files_past_the_size_bound_are_refused_unread(tmp_path):
    from bipedknee.gait.result import MAX_GAIT_FILE_BYTES

    path = tmp_path / "huge.json"
    with open(path, "wb") as handle:  # sparse: no disk used
        handle.truncate(MAX_GAIT_FILE_BYTES + 1)
    outcome = bounded(bk.Gait.load, path)
    assert isinstance(outcome, bk.GaitFileError) and "more than a gait file holds" in str(outcome)


# ------------------------------------------------------------------------------ study folders
@pytest.fixture(scope="module")
def study(folders, tmp_path_factory):
    """A copy of the reference study (both robots at 1.0 m/s) to mutate, its rows and manifest."""
    out = tmp_path_factory.mktemp("study") / "study"
    shutil.copytree(folders.design / "reference", out)
    rows = {p.name: p.read_bytes() for p in sorted((out / "rows").glob("*.json"))}
    manifest = (out / "study.json").read_bytes()
    config = runner.StudyConfig(**_config(json.loads(manifest)["config"]))
    assert len(rows_module.load_study_rows(out, config.digest(), [])) == 2
    return SimpleNamespace(out=out, rows=rows, manifest=manifest, config=config)


def _config(held):
    return {
        **held,
        **{k: tuple(held[k]) for k in ("robots", "speeds", "probe_low", "probe_high")},
    }


@pytest.mark.parametrize("name", ["revolute_v1.000.json", "fourbar_v1.000.json"])
def test_study_rows(study, name):
    path, digest = study.out / "rows" / name, study.config.digest()

    @FUZZ
    @given(mutated(json.loads(study.rows[name])))
    def check(data):
        _write(path, data)
        notes: list[str] = []
        try:
            done = bounded(rows_module.load_study_rows, study.out, digest, notes)
        finally:
            path.write_bytes(study.rows[name])
        assert isinstance(done, dict), done  # a bad row is left out, never an error
        other = next(n for n in study.rows if n != name)
        assert any(other == f"{r['robot']}_v{r['speed']:.3f}.json" for r in done.values())
        mine = [r for r in done.values() if f"{r['robot']}_v{r['speed']:.3f}.json" == name]
        if mine:  # accepted: typed, and its gait file is the one computed
            row = mine[0]
            assert row["status"] in ("ok", "failed") and row["speed"] > 0
            if row["status"] == "ok":
                assert math.isfinite(row["cost"]) and row["gait_file"].startswith("gaits/")
        else:
            assert [n for n in notes if n.startswith(f"rows/{name}: ")], notes

    check()


@pytest.fixture
def quick_provenance(monkeypatch):
    """The writers of manifests record the software's versions (importlib.metadata, about 50 ms
    a run): one record is made once here."""
    from bipedknee.study import report

    record = report.provenance()
    monkeypatch.setattr(report, "provenance", lambda: dict(record))


def test_study_manifest(study, quick_provenance):
    path = study.out / "study.json"

    def merge_and_write(out):
        notes: list[str] = []
        config, old = study_config.merge_manifest(out, study.config, notes)
        study_config.write_manifest(out, config, old)
        return config, old, notes, study_config.manifest_runs(out)

    @FUZZ
    @given(mutated(json.loads(study.manifest)))
    def check(data):
        _write(path, data)
        outcome = bounded(merge_and_write, study.out)
        if isinstance(outcome, BipedKneeError):
            assert isinstance(outcome, bk.StudyError), outcome
            assert "other gait options" in str(outcome)
        else:  # the folder's set, never narrowed below this study's
            config, old, notes, runs = outcome
            assert set(study.config.robots) <= set(config.robots)
            assert set(study.config.speeds) <= set(config.speeds)
            assert all(isinstance(r, dict) for r in runs) and runs
            assert json.loads(path.read_text())["digest"] == study.config.digest()
        path.write_bytes(study.manifest)

    check()


# ------------------------------------------------------------------------------ design folders
@pytest.fixture(scope="module")
def design(folders, tmp_path_factory):
    """A copy of the design folder to mutate, its rows and files."""
    out = tmp_path_factory.mktemp("design") / "design"
    shutil.copytree(folders.design, out)
    manifest = json.loads((out / "design.json").read_text())
    space, columns = design_module.DesignSpace(), design_module.design_columns((1.0,))
    rows = {p.name: p.read_bytes() for p in sorted((out / "rows").glob("*.json"))}
    ok = [n for n, data in rows.items() if json.loads(data)["status"] == "ok"]
    assert len(load_design_rows(out, space, manifest["digest"], columns, [])) == len(rows)
    files = {n: (out / n).read_bytes() for n in ("design.json", "table.json", "best_design.json")}
    return SimpleNamespace(
        out=out,
        rows=rows,
        ok=ok,
        digest=manifest["digest"],
        config=manifest["config"],
        space=space,
        columns=columns,
        files=files,
    )


@pytest.mark.parametrize("status", ["ok", "inadmissible"])
def test_design_rows(design, status):
    names = [n for n in design.rows if (n in design.ok) == (status == "ok")]
    name = names[0]
    path = design.out / "rows" / name

    @FUZZ
    @given(mutated(json.loads(design.rows[name])))
    def check(data):
        _write(path, data)
        notes: list[str] = []
        try:
            done = bounded(
                load_design_rows,
                design.out,
                design.space,
                design.digest,
                design.columns,
                notes,
            )
        finally:
            path.write_bytes(design.rows[name])
        assert isinstance(done, dict), done  # a bad row is left out, never an error
        assert len(done) >= len(design.rows) - 1
        if name[:-5] in done:  # accepted: typed
            row = done[name[:-5]]
            assert row["status"] in ("ok", "infeasible", "inadmissible", "failed")
            if row["status"] == "ok":
                assert math.isfinite(row["objective"])
            for column in design.columns:
                value = row[column]
                assert value is None or isinstance(value, (str, int, float)), (column, value)
        else:
            assert [n for n in notes if n.startswith(f"rows/{name}: ")], notes

    check()


def test_design_manifest(design, quick_provenance):
    path = design.out / "design.json"
    lock = SimpleNamespace(stale=None)

    def manifest(out):
        run = _Run(out, design.config, design.space, 1, None, False, None, lock)
        run.manifest()
        return run.notes

    @FUZZ
    @given(mutated(json.loads(design.files["design.json"])))
    def check(data):
        _write(path, data)
        outcome = bounded(manifest, design.out)
        if isinstance(outcome, BipedKneeError):
            assert isinstance(outcome, bk.StudyError) and "other parameters" in str(outcome)
        else:
            assert json.loads(path.read_text())["digest"] == design.digest
        path.write_bytes(design.files["design.json"])

    check()


def test_design_table(design):
    path = design.out / "table.json"

    @FUZZ
    @given(mutated(json.loads(design.files["table.json"])))
    def check(data):
        _write(path, data)
        outcome = bounded(design_module.read_design_table, design.out)
        if isinstance(outcome, BipedKneeError):
            assert isinstance(outcome, bk.StudyError), outcome
        else:
            assert isinstance(outcome, list) and all(isinstance(r, dict) for r in outcome)

    check()
    path.write_bytes(design.files["table.json"])


def _best_readers(folder: Path, file: Path):
    """Every reader of a best design: the folder's, the command line's ``--fourbar-args``, the
    robustness run's design variant (of the folder and of the file); each result is checked by
    the study's check of robot arguments (which builds the robot)."""
    outcomes = []
    for read in (
        lambda: design_module.read_best_design(folder),
        lambda: read_arguments(str(file)),
        lambda: dict(robustness_module.design_variant(folder).robot_arguments["fourbar"]),
        lambda: dict(robustness_module.design_variant(file).robot_arguments["fourbar"]),
    ):
        try:
            arguments = read()
        except BipedKneeError as exc:
            outcomes.append(exc)
            continue
        assert isinstance(arguments, dict)
        for value in arguments.values():  # a number the robot can be built from
            assert math.isfinite(float(value)), arguments
        outcomes.append(arguments)
    return outcomes


def test_best_design(design, tmp_path):
    folder = tmp_path / "folder"
    path = folder / "best_design.json"
    valid = json.loads(design.files["best_design.json"])
    assert _best_readers(design.out, design.out / "best_design.json") == [valid] * 4

    @FUZZ
    @given(mutated(valid))
    def check(data):
        _write(path, data)
        outcomes = bounded(_best_readers, folder, path)
        accepted = [o for o in outcomes if not isinstance(o, BipedKneeError)]
        assert all(o == accepted[0] for o in accepted)  # the readers agree
        if accepted and accepted[0]:  # what is accepted builds a robot or is refused clearly
            try:
                study_config.check_robot_arguments({"fourbar": accepted[0]}, ("fourbar",))
            except BipedKneeError:
                pass

    check()


# ------------------------------------------------------------------------------ robustness
def test_robustness_manifest(folders, tmp_path, quick_provenance):
    out = tmp_path / "robust"
    shutil.copytree(folders.robust, out)
    path = out / "robustness.json"
    valid = json.loads(path.read_text())
    variants = robustness_module.VARIANTS[:2]
    setup = valid["setup"]

    def read_and_write(out):
        old = robustness_module._read_manifest(out, variants, setup)
        robustness_module._write_manifest(out, variants, {}, setup, old)
        return old

    assert read_and_write(out) == valid

    @FUZZ
    @given(mutated(valid))
    def check(data):
        _write(path, data)
        outcome = bounded(read_and_write, out)
        if isinstance(outcome, BipedKneeError):
            assert isinstance(outcome, bk.StudyError), outcome
        else:  # the manifest is this run's again
            assert outcome is None or isinstance(outcome, dict)
            rewritten = json.loads(path.read_text())
            assert rewritten["setup"] == setup
            assert [v["name"] for v in rewritten["variants"]] == [v.name for v in variants]

    check()


# ------------------------------------------------------------------------------ special files
def _readers(study, design, robust):
    """Every reader of a folder file, by the file it reads, as ``(file, call)``: the call returns
    what the reader made of it (a project exception included), never anything else."""
    variants = robustness_module.VARIANTS[:2]
    setup = json.loads((robust / "robustness.json").read_text())["setup"]

    def study_rows():
        notes: list[str] = []
        rows_module.load_study_rows(study.out, study.config.digest(), notes)
        return notes

    def design_rows():
        notes: list[str] = []
        load_design_rows(design.out, design.space, design.digest, design.columns, notes)
        return notes

    return [
        (study.out / "gaits" / "x.json", lambda path: bounded(bk.Gait.load, path)),
        (study.out / "rows" / "revolute_v1.000.json", lambda path: bounded(study_rows)),
        (design.out / "rows" / next(iter(design.rows)), lambda path: bounded(design_rows)),
        (
            design.out / "table.json",
            lambda path: bounded(design_module.read_design_table, design.out),
        ),
        (
            design.out / "best_design.json",
            lambda path: bounded(design_module.read_best_design, design.out),
        ),
        (design.out / "best_design.json", lambda path: bounded(read_arguments, str(path))),
        (
            robust / "robustness.json",
            lambda path: bounded(robustness_module._read_manifest, robust, variants, setup),
        ),
    ]


def _refused(outcome) -> bool:
    """A reader's outcome is a refusal: a project exception, a note (rows), or None (manifest)."""
    return (
        isinstance(outcome, BipedKneeError)
        or outcome is None
        or (isinstance(outcome, list) and len(outcome) == 1)
    )


@pytest.fixture
def robust_copy(folders, tmp_path):
    shutil.copytree(folders.robust, tmp_path / "robust")
    return tmp_path / "robust"


def test_files_past_their_size_bound_are_refused_unread(study, design, robust_copy):
    from bipedknee._io import MAX_JSON_BYTES, MAX_TABLE_BYTES

    for path, read in _readers(study, design, robust_copy):
        saved = path.read_bytes() if path.exists() else None
        size = MAX_TABLE_BYTES if path.name == "table.json" else MAX_JSON_BYTES
        if path.parent.name == "gaits":
            from bipedknee.gait.result import MAX_GAIT_FILE_BYTES as size
        with open(path, "wb") as handle:  # sparse: no disk used
            handle.truncate(size + 1)
        try:
            outcome = read(path)  # bounded: refused before the bytes are read
        finally:
            path.unlink()
            if saved is not None:
                path.write_bytes(saved)
        assert _refused(outcome), (path.name, outcome)


def test_special_files_are_refused_without_blocking(study, design, robust_copy):
    """A FIFO where a file is expected: reading it would wait for a writer forever."""
    import os
    import threading

    for path, read in _readers(study, design, robust_copy):
        saved = path.read_bytes() if path.exists() else None
        path.unlink(missing_ok=True)
        os.mkfifo(path)
        outcome: list = []
        thread = threading.Thread(target=lambda: outcome.append(read(path)), daemon=True)  # noqa: B023
        thread.start()
        thread.join(READ_SECONDS)
        blocked = thread.is_alive()
        if blocked:  # let the reader go: a writer that closes at once
            os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
            thread.join(READ_SECONDS)
        path.unlink()
        if saved is not None:
            path.write_bytes(saved)
        assert not blocked, f"reading a FIFO as {path.name} blocked"
        assert _refused(outcome[0]), (path.name, outcome)


# ------------------------------------------------------------------------------ found by fuzzing
def _with(doc, text_of_value, *keys):
    """The text of ``doc`` with the value at ``keys`` written as ``text_of_value`` (JSON text)."""
    doc = copy.deepcopy(doc)
    node = doc
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = _SENTINEL
    return json.dumps(doc).replace(_SENTINEL_JSON, text_of_value).encode()


DEEP = "[" * 100_000 + "]" * 100_000
DIGITS = "9" * 5000
HUGE = "1" + "0" * 400


@pytest.mark.parametrize(
    ("robot", "text", "keys"),
    [
        ("revolute", DIGITS, ("speed",)),  # ValueError of int() past 4300 digits
        ("revolute", HUGE, ("speed",)),  # OverflowError of float()
        ("fourbar", HUGE, ("impact", "impulse", 0)),  # OverflowError of np.asarray
        ("fourbar", HUGE, ("robot_parameters", "beta_c")),  # OverflowError of the xacro check
        ("urdf", DEEP, ("metrics",)),
    ],
)
def test_gait_files_found_by_fuzzing(gait_docs, tmp_path, robot, text, keys):
    path = _write(tmp_path / "gait.json", _with(gait_docs[robot], text, *keys))
    assert isinstance(bounded(bk.Gait.load, path), bk.GaitFileError)


@pytest.mark.parametrize(
    ("text", "key"),
    [("[]", "speed"), ('""', "speed"), (HUGE, "speed"), (HUGE, "cost"), (DEEP, "reason")],
)
def test_study_rows_found_by_fuzzing(study, text, key):
    name = "revolute_v1.000.json"
    path = _write(study.out / "rows" / name, _with(json.loads(study.rows[name]), text, key))
    notes: list[str] = []
    try:
        done = bounded(rows_module.load_study_rows, study.out, study.config.digest(), notes)
    finally:
        path.write_bytes(study.rows[name])
    assert len(done) == 1 and [n for n in notes if n.startswith(f"rows/{name}: ")]


def test_study_manifest_found_by_fuzzing(study, quick_provenance):
    path = study.out / "study.json"
    _write(path, _with(json.loads(study.manifest), f"[{HUGE}]", "config", "speeds"))
    notes: list[str] = []
    try:  # OverflowError of math.isfinite: now an unreadable manifest, rewritten
        config, old = bounded(study_config.merge_manifest, study.out, study.config, notes)
    finally:
        path.write_bytes(study.manifest)
    assert old == {} and config == study.config and "study.json is unreadable" in notes[0]


@pytest.mark.parametrize(
    ("text", "key"),
    [("Infinity", "knee_assembly"), (HUGE, "objective"), (HUGE, "l_a"), (DEEP, "parameters")],
)
def test_design_rows_found_by_fuzzing(design, text, key):
    name = design.ok[0]
    path = _write(design.out / "rows" / name, _with(json.loads(design.rows[name]), text, key))
    notes: list[str] = []
    try:
        done = bounded(
            load_design_rows, design.out, design.space, design.digest, design.columns, notes
        )
    finally:
        path.write_bytes(design.rows[name])
    assert name[:-5] not in done and len(done) == len(design.rows) - 1
    assert [n for n in notes if n.startswith(f"rows/{name}: ")]


@pytest.mark.parametrize("key", ["setup", "runs"])
def test_robustness_manifest_found_by_fuzzing(folders, tmp_path, quick_provenance, key):
    out = tmp_path / "robust"
    shutil.copytree(folders.robust, out)
    valid = json.loads((out / "robustness.json").read_text())
    _write(out / "robustness.json", _with(valid, "null", key))
    variants = robustness_module.VARIANTS[:2]
    old = robustness_module._read_manifest(out, variants, valid["setup"])  # AttributeError
    robustness_module._write_manifest(out, variants, {}, valid["setup"], old)  # TypeError
    assert json.loads((out / "robustness.json").read_text())["setup"] == valid["setup"]


def test_best_design_found_by_fuzzing(design, tmp_path):
    folder = tmp_path / "folder"
    valid = json.loads(design.files["best_design.json"])
    for text, refused in (
        (b'{"beta_c": NaN}', "not an object of xacro arguments"),  # NaN passed silently
        (b'{"beta_c": ' + HUGE.encode() + b"}", "not an object of xacro arguments"),
        (DEEP.encode(), "unreadable"),  # RecursionError
    ):
        path = _write(folder / "best_design.json", text)
        outcomes = _best_readers(folder, path)
        assert all(isinstance(o, BipedKneeError) for o in outcomes), outcomes
        assert refused in str(outcomes[0])
    # --fourbar-args of bytes that are not UTF-8: UnicodeDecodeError
    with pytest.raises(bk.InvalidInput, match="--fourbar-args"):
        read_arguments(str(_write(folder / "args.json", b'{"beta_c": 2.9\xff}')))
    # a key named like load_biped's own parameter: TypeError of load_biped(robot, **arguments)
    with pytest.raises(bk.UnknownParameter, match="'robot'"):
        study_config.check_robot_arguments({"fourbar": {**valid, "robot": 1.0}}, ("fourbar",))


def test_tables_found_by_fuzzing(design, study, tmp_path):
    for text in (b"{}", b"[1, 2]", b"", DEEP.encode()):
        folder = tmp_path / f"t{len(text)}"
        _write(folder / "table.json", text)
        for read in (design_module.read_design_table, runner.read_table):
            with pytest.raises(bk.StudyError, match="table.json"):
                read(folder)
        _write(folder / "matrix.json", text)
        if text != b"{}":
            with pytest.raises(bk.StudyError, match="matrix.json"):
                robustness_module.read_matrix(folder)
