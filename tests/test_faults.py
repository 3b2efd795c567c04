"""Fault injection: killed studies and replays leave no process behind and resume to the same
table; outputs that cannot be written are found before the work, and a result is never lost."""

import errno
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid

import pytest
from helpers import assert_same_table, restore_ctrl_c, signal_when, wait_for, wait_gone

import bipedknee as bk
from bipedknee.cli import main
from bipedknee.study.runner import read_table

psutil = pytest.importorskip("psutil")

#: One robot, three speeds, no probes, no restarts, with the return sweeps: about 10 optimisations.
STUDY = [
    "study",
    "--robots",
    "revolute",
    "--speed-min",
    "0.9",
    "--speed-max",
    "1.1",
    "--no-probe",
    "--no-free-limit",
    "--restarts",
    "0",
    "--workers",
    "2",
    "--quiet",
]
COMPARED = ("status", "start", "cost", "delta", "step_length", "impulse_norm", "delta_h")


def command(*args):
    return [sys.executable, "-m", "bipedknee.cli", *args]


def run(*args, **kwargs):
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=300, **kwargs)


def start(*args):
    return subprocess.Popen(
        command(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=restore_ctrl_c,
    )


def rows_in(out):
    folder = out / "rows"
    return len(list(folder.glob("*.json"))) if folder.is_dir() else 0


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "reference"
    done = run(*STUDY, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert len(read_table(out)) == 3
    return out


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_a_study_ended_part_way_leaves_no_process_and_resumes(reference, tmp_path, signum):
    out = tmp_path / "study"
    proc = start(*STUDY, "--out", str(out))
    err, _ = signal_when(proc, lambda: rows_in(out) >= 1, "the first point", signum)
    assert rows_in(out) < 3 or not (out / "report.md").exists(), "the study ended before"
    if signum == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:  # one line, and 128 + the signal number
        word = "interrupted" if signum == signal.SIGINT else "terminated"
        assert err == f"bipedknee: {word}; rerun the same command to resume\n"
        assert proc.returncode == 128 + signum
        assert not (out / "study.lock").exists()
    assert not list(out.rglob(".*.tmp")) or signum == signal.SIGKILL
    resumed = run(*STUDY, "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    if signum == signal.SIGKILL:
        assert f"study.lock: left by process {proc.pid}, which has ended; taken over" in (
            resumed.stderr
        )
    assert_same_table(out, reference, COMPARED, rtol=1e-9)
    assert not list(out.rglob(".*.tmp"))


def free_port():
    """A free port below the ephemeral range (where the system picks ports for connections, so
    that another process cannot take it meanwhile)."""
    for port in range(21000 + os.getpid() % 2000, 30000):
        if port_is_free(port):
            return port
    raise AssertionError("no free port")


def port_is_free(port):
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def port_holders(port):
    """The processes listening on a port of 127.0.0.1 (pid and command line), for a message."""
    holders = []
    for conn in psutil.net_connections(kind="tcp"):
        if conn.laddr and conn.laddr.port == port and conn.status == psutil.CONN_LISTEN:
            try:
                holders.append((conn.pid, " ".join(psutil.Process(conn.pid).cmdline())))
            except (psutil.Error, TypeError):
                holders.append((conn.pid, "?"))
    return holders


def servers_of(pid):
    return [
        p
        for p in psutil.Process(pid).children(recursive=True)
        if "zmqserver" in " ".join(p.cmdline())
    ]


def test_a_killed_replay_leaves_no_server(reference):
    gait = reference / "gaits" / "revolute_v1.000.json"
    port = free_port()
    proc = start("replay", str(gait), "--port", str(port))
    try:
        line = ""
        while "serving" not in line:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
        servers = servers_of(proc.pid)
        assert len(servers) == 1 and not port_is_free(port)
    finally:
        proc.kill()  # SIGKILL: no cleanup runs in the replay's process
        proc.communicate()
    assert wait_gone(servers) == []
    # the server's sockets close with its process; give the kernel the same 5 s, and name the
    # holder if the port is still taken
    deadline = time.monotonic() + 5.0
    while not port_is_free(port) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert port_is_free(port), port_holders(port)


def test_replay_html_ended_by_sigterm_leaves_no_server(reference, tmp_path):
    gait = reference / "gaits" / "revolute_v1.000.json"
    page = tmp_path / "walk.html"
    proc = start("replay", str(gait), "--html", str(page))
    servers = []

    def server_started():
        servers.extend(servers_of(proc.pid) if proc.poll() is None else [])
        return servers or proc.poll() is not None

    wait_for(server_started, what="the Meshcat server")
    assert servers, "the page was written before the server could be seen"
    proc.terminate()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err.endswith("bipedknee: terminated\n")
    assert wait_gone(servers) == []
    assert not page.exists()


# ------------------------------------------------------------------------------- outputs
@pytest.fixture
def not_computed(monkeypatch):
    """Fails the test if a gait is computed."""
    import bipedknee.gait.solve

    calls = []
    monkeypatch.setattr(bipedknee.gait.solve, "optimize_gait", lambda *a, **k: calls.append(a))
    return calls


def unwritable_destinations(tmp_path):
    folder = tmp_path / "a-folder"
    folder.mkdir()
    regular = tmp_path / "a-file"
    regular.write_text("keep")
    return {
        "a folder": (folder, "is a folder; expected the path of a file"),
        "under a file": (regular / "gait.json", "is not a folder, so nothing can be written"),
        "under a file, deeper": (regular / "x" / "gait.json", "is not a folder"),
    }


@pytest.mark.parametrize("case", ["a folder", "under a file", "under a file, deeper"])
def test_optimize_checks_its_output_before_the_work(tmp_path, capsys, not_computed, case):
    path, reason = unwritable_destinations(tmp_path)[case]
    assert main(["optimize", "--robot", "revolute", "--out", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and reason in err
    assert not_computed == []
    assert (tmp_path / "a-file").read_text() == "keep"


@pytest.mark.parametrize("case", ["a folder", "under a file"])
def test_urdf_replay_and_study_check_their_output_first(tmp_path, capsys, reference, case):
    path, reason = unwritable_destinations(tmp_path)[case]
    gait = str(reference / "gaits" / "revolute_v1.000.json")
    assert main(["urdf", "--robot", "revolute", "--out", str(path)]) == 2
    assert reason in capsys.readouterr().err
    assert main(["replay", gait, "--html", str(path)]) == 2
    assert reason in capsys.readouterr().err
    if case == "under a file":
        assert main([*STUDY, "--out", str(path)]) == 2
        assert "is not a folder" in capsys.readouterr().err


def test_a_result_whose_write_fails_is_rescued(tmp_path, capsys, monkeypatch):
    from bipedknee.gait.result import Gait

    target = tmp_path / "out" / "gait.json"
    save = Gait.save
    refused = {target}

    def flaky_save(self, path):
        if path in refused:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return save(self, path)

    monkeypatch.setattr(Gait, "save", flaky_save)
    assert main(["optimize", "--robot", "revolute", "--out", str(target)]) == 2
    out, err = capsys.readouterr()
    rescued = tmp_path / "out" / "gait.rescued.json"
    assert "C_W" in out  # the work was done
    assert f"the gait was written to {rescued}" in err and "No space left" in err
    assert Gait.load(rescued).speed == pytest.approx(1.0, abs=1e-4)
    # next to it fails as well: the cache folder takes it
    cache = tmp_path / "cache"
    monkeypatch.setenv("BIPEDKNEE_CACHE_DIR", str(cache))
    refused.add(rescued)
    assert main(["optimize", "--robot", "revolute", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    [kept] = (cache / "rescued").glob("*gait.rescued.json")
    assert f"the gait was written to {kept}" in err
    assert Gait.load(kept).robot == "revolute"


# ----------------------------------------------------------------------------- full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 192 kB tmpfs: room for the output check (64 kB) and two gait files (60 kB each)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=192k", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or done.returncode}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(folder):
    with open(folder / f"filler-{uuid.uuid4().hex}", "wb", buffering=0) as handle:
        try:
            while True:
                handle.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_a_full_disk_is_a_clear_error_and_the_study_resumes(small_disk, reference):
    out = small_disk / "study"
    done = run(*STUDY, "--no-sweeps", "--out", str(out))
    assert done.returncode == 2
    err = done.stderr.strip()
    assert err.count("\n") == 0 and "No space left on device" in err, err
    assert "rerun the same command to resume" in err
    assert not list(out.rglob(".*.tmp")) and not (out / "study.lock").exists()
    written = list((out / "rows").glob("*.json"))
    assert 1 <= len(written) < 3  # the disk filled up during the points
    for path in written:  # nothing corrupt: every row and its gait file are whole
        row = json.loads(path.read_text())
        bk.Gait.load(out / row["gait_file"])
    subprocess.run(["mount", "-o", "remount,size=16m", str(small_disk)], check=True)
    resumed = run(*STUDY, "--no-sweeps", "--out", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert "computed again" not in resumed.stderr
    rows = read_table(out)
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)


def test_a_full_disk_is_found_before_the_work(small_disk, capsys, not_computed):
    fill(small_disk)
    path = small_disk / "gait.json"
    assert main(["optimize", "--robot", "revolute", "--out", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: cannot be written (No space left on device)" in err
    assert not_computed == [] and not path.exists()
    assert main([*STUDY, "--out", str(small_disk / "study")]) == 2
    assert "No space left on device" in capsys.readouterr().err


def test_a_read_only_destination_is_found_before_the_work(tmp_path, capsys, not_computed):
    source, view = tmp_path / "source", tmp_path / "read-only"
    source.mkdir()
    view.mkdir()
    done = subprocess.run(
        ["mount", "--bind", "-o", "ro", str(source), str(view)], capture_output=True, text=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot bind-mount read-only here: {done.stderr.strip()}")
    try:
        path = view / "gait.json"
        assert main(["optimize", "--robot", "revolute", "--out", str(path)]) == 2
        assert "Read-only file system" in capsys.readouterr().err
        assert not_computed == []
    finally:
        subprocess.run(["umount", str(view)], check=False)
    assert list(source.iterdir()) == []
    shutil.rmtree(view)


def test_export_html_checks_its_destination_before_the_work(reference, tmp_path, monkeypatch):
    import bipedknee.viz.page as page

    started = []
    monkeypatch.setattr(page, "connect", lambda *a, **k: started.append(a))
    gait = reference / "gaits" / "revolute_v1.000.json"
    with pytest.raises(bk.OutputError) as info:
        bk.export_html(gait, tmp_path)
    assert info.value.path == tmp_path and info.value.saved_to is None
    with pytest.raises(bk.InvalidInput) as info:
        bk.export_html(gait, None)
    assert info.value.name == "path"
    assert started == []  # no Meshcat server was started


def test_a_result_that_nowhere_takes_is_reported_lost(tmp_path):
    from bipedknee._io import write_or_rescue

    tried = []

    def write(path):
        tried.append(path)
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    with pytest.raises(bk.OutputError) as info:
        write_or_rescue(tmp_path / "walk.html", write, "replay page")
    assert info.value.saved_to is None
    assert "Read-only file system" in str(info.value) and "the replay page is lost" in str(
        info.value
    )
    assert tried[:2] == [tmp_path / "walk.html", tmp_path / "walk.rescued.html"]
    assert len(tried) == 3 and tried[2].parent.name == "rescued"  # the cache folder last
