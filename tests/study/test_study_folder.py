"""A study folder is data: it repairs itself, stays inside itself, and takes one study at a time."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest
from helpers import assert_same_table

import bipedknee as bk
from bipedknee.study.runner import LOCK_FILE, read_table, run_study

#: Both robots at three speeds, no probes, no restarts, no sweeps: a point recomputed from the
#: same warm start is then the same to the last bit, so a repaired folder equals the original.
SMALL = dict(
    robots=("revolute", "fourbar"),
    speeds=(0.9, 1.0, 1.1),
    workers=2,
    probe=False,
    restarts=0,
    sweeps=False,
    progress=False,
)

COMPARED = ("status", "cost", "delta", "step_length", "impulse_norm", "delta_h", "max_violation")


def snapshot(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted study (read only: tests work on copies)."""
    out = tmp_path_factory.mktemp("reference") / "study"
    result = run_study(free_limit=False, out=out, figures=False, **SMALL)
    assert all(r["status"] == "ok" for r in result.rows), result.rows
    return out


@pytest.fixture
def copy(reference, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    return out


def row_file(out, robot, speed):
    return out / "rows" / f"{robot}_v{speed:.3f}.json"


def test_rows_record_their_gait_files_hash(reference):
    for path in (reference / "rows").glob("*.json"):
        row = json.loads(path.read_text())
        gait = reference / row["gait_file"]
        assert row["gait_sha256"] == hashlib.sha256(gait.read_bytes()).hexdigest()
        assert row["digest"] == json.loads((reference / "study.json").read_text())["digest"]


def test_crafted_gait_file_paths_remove_nothing_outside_the_folder(copy, tmp_path, capsys):
    # rows whose gait_file points outside the folder, absolutely and with ../; the sweeps then
    # replace these points (a sweep always takes a point that has no valid gait)
    victims = []
    for speed, name in ((0.9, "absolute"), (1.1, "relative")):
        victim = tmp_path / f"victim-{name}.json"
        victim.write_text("precious")
        victims.append(victim)
        target = str(victim) if name == "absolute" else f"gaits/../../{victim.name}"
        path = row_file(copy, "revolute", speed)
        row = json.loads(path.read_text())
        row["gait_file"] = target
        row.pop("gait_sha256")
        path.write_text(json.dumps(row))
    result = run_study(free_limit=False, out=copy, figures=False, **{**SMALL, "sweeps": True})
    for victim in victims:
        assert victim.read_text() == "precious"
    err = capsys.readouterr().err
    assert err.count("is not inside the folder; the point is computed again") == 2
    assert len(result.notes) == 2 and result.computed == 2
    for row in read_table(copy):
        assert row["gait_file"].startswith("gaits/")
        assert (copy / row["gait_file"]).is_file()


def test_a_replaced_gait_is_removed_only_inside_gaits(tmp_path):
    from bipedknee.study.folder import remove_gait

    out = tmp_path / "study"
    (out / "gaits").mkdir(parents=True)
    mine = out / "gaits" / "revolute_v1.000.json"
    mine.write_text("old")
    victims = [tmp_path / "victim.json", out / "study.json"]
    for victim in victims:
        victim.write_text("precious")
    for crafted in (
        str(victims[0]),
        "gaits/../../victim.json",
        "gaits/../study.json",
        "study.json",
    ):
        remove_gait(out, crafted)
    assert all(v.read_text() == "precious" for v in victims)
    remove_gait(out, "gaits/revolute_v1.000.json")
    assert not mine.exists()


def test_inside_refuses_paths_that_leave_the_folder(tmp_path):
    from bipedknee._io import inside

    (tmp_path / "gaits").mkdir()
    (tmp_path / "gaits" / "link").symlink_to(tmp_path.parent)
    assert inside(tmp_path, "gaits/a.json") == tmp_path / "gaits" / "a.json"
    for bad in ("/etc/passwd", "../x", "gaits/../../x", "gaits/link/x", "", "C:\\x", None, 3):
        with pytest.raises(bk.InvalidInput) as info:
            inside(tmp_path, bad, "gait_file")
        assert info.value.name == "gait_file" and info.value.value == bad


def test_corrupt_files_inside_and_outside_a_narrower_rerun_are_recomputed(copy, reference, capsys):
    # a row that is JSON but not a row, a truncated row, a gait file replaced by another point's,
    # a gait file cut short, all at speeds inside and outside the rerun's (narrower) range
    row_file(copy, "revolute", 0.9).write_text("{}")
    text = row_file(copy, "fourbar", 1.1).read_text()
    row_file(copy, "fourbar", 1.1).write_text(text[: len(text) // 2])
    shutil.copy(copy / "gaits/revolute_v0.900.json", copy / "gaits/revolute_v1.000.json")
    gait = copy / "gaits/fourbar_v0.900.json"
    gait.write_bytes(gait.read_bytes()[:1000])
    result = run_study(
        free_limit=False,
        out=copy,
        figures=True,
        **{**SMALL, "robots": ("revolute",), "speeds": (1.0,)},
    )
    err = capsys.readouterr().err.splitlines()
    repairs = [line for line in err if line.startswith("bipedknee: rows/")]
    assert len(repairs) == 4, err
    assert any("revolute_v0.900.json: not a row" in line for line in repairs)
    assert any("fourbar_v1.100.json: unreadable" in line for line in repairs)
    assert sum("hash differs" in line for line in repairs) == 2
    assert result.computed == 4 and len(result.notes) == 4
    assert_same_table(copy, reference, COMPARED, rtol=1e-12)
    # the manifest still describes both robots and the three speeds, and so does the report
    config = json.loads((copy / "study.json").read_text())["config"]
    assert config["robots"] == ["revolute", "fourbar"] and config["speeds"] == [0.9, 1.0, 1.1]
    assert result.feasible_range == {"revolute": (0.9, 1.1), "fourbar": (0.9, 1.1)}
    report = (copy / "report.md").read_text()
    assert "no feasible gait" not in report and "fourbar" in report
    again = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert again.computed == 0 and again.notes == ()


def test_narrower_rerun_leaves_a_complete_folder_as_it_was(copy, reference):
    before = snapshot(copy)
    held = json.loads((copy / "study.json").read_text())
    result = run_study(
        free_limit=False,
        out=copy,
        figures=False,
        **{**SMALL, "robots": ("revolute",), "speeds": (1.0, 1.1)},
    )
    assert result.computed == 0 and len(result.rows) == 6
    after = snapshot(copy)
    assert after.pop("study.json") != before.pop("study.json")  # one more run recorded
    assert after == before
    now = json.loads((copy / "study.json").read_text())
    assert now["config"] == held["config"] and len(now["runs"]) == len(held["runs"]) + 1
    assert result.feasible_range["fourbar"] == (0.9, 1.1)


def test_wider_rerun_extends_the_folder(copy, reference):
    result = run_study(
        free_limit=False,
        out=copy,
        figures=False,
        **{**SMALL, "robots": ("revolute",), "speeds": (1.1, 1.2)},
    )
    # the folder holds every robot at every speed: 1.2 m/s is new for both
    assert result.computed == 2
    config = json.loads((copy / "study.json").read_text())["config"]
    assert config["robots"] == ["revolute", "fourbar"]
    assert config["speeds"] == [0.9, 1.0, 1.1, 1.2]
    assert {(r["robot"], r["speed"]) for r in result.rows} == {
        (robot, v) for robot in ("revolute", "fourbar") for v in (0.9, 1.0, 1.1, 1.2)
    }
    for robot in ("revolute", "fourbar"):
        new = bk.Gait.load(copy / f"gaits/{robot}_v1.200.json")
        assert new.robot == robot and new.speed == pytest.approx(1.2, abs=1e-4)


def test_a_foreign_row_is_recomputed(copy, reference, capsys):
    # a row of another point under this point's name, and a row of a study with other options
    shutil.copy(row_file(copy, "fourbar", 1.0), row_file(copy, "revolute", 1.0))
    path = row_file(copy, "fourbar", 0.9)
    row = json.loads(path.read_text())
    row["digest"] = "0" * 16
    path.write_text(json.dumps(row))
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    err = capsys.readouterr().err
    assert "revolute_v1.000.json: holds another point (fourbar at 1 m/s)" in err
    assert "fourbar_v0.900.json: belongs to a study with other gait options" in err
    assert result.computed == 2
    assert_same_table(copy, reference, COMPARED, rtol=1e-12)


def test_a_damaged_manifest_is_rewritten_from_the_rows(copy, reference, capsys):
    (copy / "study.json").write_text("[1, 2")
    result = run_study(
        free_limit=False,
        out=copy,
        figures=False,
        **{**SMALL, "robots": ("fourbar",), "speeds": (1.0,)},
    )
    assert "study.json is unreadable" in capsys.readouterr().err
    assert result.computed == 0 and len(result.rows) == 6
    config = json.loads((copy / "study.json").read_text())["config"]
    assert sorted(config["robots"]) == ["fourbar", "revolute"]
    assert config["speeds"] == [0.9, 1.0, 1.1]


def test_a_damaged_sweep_state_starts_the_sweeps_over(copy):
    (copy / "sweeps.json").write_text(json.dumps({"revolute:up": {"speeds": "x"}, "a": 1}))
    result = run_study(free_limit=False, out=copy, figures=False, **{**SMALL, "sweeps": True})
    assert result.computed == 0 and result.revisited == 8  # 2 robots, 2 directions, 2 points
    state = json.loads((copy / "sweeps.json").read_text())
    assert state["revolute:up"] == {"speeds": [], "source": 1.1, "finished": True}


def test_a_symlinked_subfolder_is_refused(copy, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    shutil.move(copy / "gaits", elsewhere)
    (copy / "gaits").symlink_to(elsewhere)
    before = snapshot(elsewhere)
    with pytest.raises(bk.StudyError) as info:
        run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert "gaits is not a folder of its own" in str(info.value)
    assert snapshot(elsewhere) == before


HOLD_LOCK = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from bipedknee.study.folder_lock import FolderLock
    from bipedknee.study.runner import LOCK_FILE
    lock = FolderLock(Path(sys.argv[1]), LOCK_FILE, "study")
    lock.acquire()
    print("locked", flush=True)
    time.sleep(60)
    """
)


def test_two_studies_in_one_folder_are_refused_and_a_stale_lock_is_taken_over(copy):
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(copy)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = snapshot(copy)
        with pytest.raises(bk.StudyError) as info:
            run_study(free_limit=False, out=copy, figures=False, **SMALL)
        assert f"another study (process {holder.pid}) is writing into this folder" in str(
            info.value
        )
        assert snapshot(copy) == before
    finally:
        holder.kill()  # SIGKILL: the lock file stays behind with its pid
        holder.wait()
    assert (copy / LOCK_FILE).read_text().strip() == str(holder.pid)
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert result.computed == 0
    assert result.notes == (
        f"{LOCK_FILE}: left by process {holder.pid}, which has ended; taken over",
    )
    assert not (copy / LOCK_FILE).exists()  # released at the end


def test_older_rows_without_a_hash_are_checked_and_upgraded(copy, capsys):
    for path in (copy / "rows").glob("*.json"):
        row = json.loads(path.read_text())
        del row["gait_sha256"], row["digest"]
        path.write_text(json.dumps(row))
    gait = copy / "gaits/revolute_v1.100.json"
    gait.write_text(gait.read_text().replace('"cost"', '"kost"', 1))  # corrupt, no hash to tell
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert "rows/revolute_v1.100.json: gait file gaits/revolute_v1.100.json is corrupt" in (
        capsys.readouterr().err
    )
    assert result.computed == 1
    for path in (copy / "rows").glob("*.json"):
        assert len(json.loads(path.read_text())["gait_sha256"]) == 64


def test_stale_temporary_files_of_a_killed_run_are_removed(copy):
    leftovers = [copy / ".table.json.abc.tmp", copy / "rows" / ".revolute_v0.900.json.x.tmp"]
    for path in leftovers:
        path.write_text("half")
    keep = copy / "notes.txt"
    keep.write_text("mine")
    run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert not any(p.exists() for p in leftovers)
    assert keep.read_text() == "mine"
    assert os.path.isdir(copy / "rows")


def test_links_out_of_the_folder_are_not_followed(copy, reference, tmp_path, capsys):
    # a row file and the manifest that are symbolic links to files outside the folder (valid
    # files, so only the link itself can be the reason to refuse them)
    outside = tmp_path / "outside"
    outside.mkdir()
    row = row_file(copy, "revolute", 1.0)
    shutil.move(row, outside / row.name)
    row.symlink_to(outside / row.name)
    shutil.move(copy / "study.json", outside / "study.json")
    (copy / "study.json").symlink_to(outside / "study.json")
    before = snapshot(outside)
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    err = capsys.readouterr().err
    assert "rows/revolute_v1.000.json: a link that leads out of the folder" in err
    assert "study.json is unreadable" in err
    assert result.computed == 1
    assert snapshot(outside) == before  # nothing written through the links
    assert not (copy / "study.json").is_symlink() and not row.is_symlink()
    assert_same_table(copy, reference, COMPARED, rtol=1e-12)


@pytest.mark.parametrize("out", [None, 3, ["results"]])
def test_an_output_that_is_not_a_path_is_refused(out):
    with pytest.raises(bk.InvalidInput) as info:
        run_study(free_limit=False, out=out, **SMALL)
    assert info.value.name == "out" and info.value.value == out


def test_probes_join_the_folder_and_a_corrupt_probe_is_recomputed(copy, capsys):
    probes = dict(probe=True, probe_min=0.8, probe_max=1.2)
    first = run_study(free_limit=False, out=copy, figures=False, **{**SMALL, **probes})
    assert first.computed == 4  # 0.8 and 1.2 m/s for both robots
    config = json.loads((copy / "study.json").read_text())["config"]
    assert config["probe_low"] == [0.8] and config["probe_high"] == [1.2]
    table = {(r["robot"], r["speed"]): r for r in read_table(copy)}
    assert table[("fourbar", 1.2)]["probe"] and not table[("fourbar", 1.1)]["probe"]
    # the probe's gait file cut short; a rerun without probes still repairs it
    gait = copy / table[("fourbar", 1.2)]["gait_file"]
    gait.write_bytes(gait.read_bytes()[:-100])
    again = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert "rows/fourbar_v1.200.json: gait file" in capsys.readouterr().err
    assert again.computed == 1 and len(again.rows) == 10
    repaired = {(r["robot"], r["speed"]): r for r in read_table(copy)}
    assert repaired[("fourbar", 1.2)]["probe"]
    for col in ("cost", "delta", "step_length"):
        assert repaired[("fourbar", 1.2)][col] == table[("fourbar", 1.2)][col]
    assert again.feasible_range["fourbar"] == (0.8, 1.2)
