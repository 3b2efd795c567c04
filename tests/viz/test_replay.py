"""Tests of the Meshcat replay: exported pages, a headless-browser rendering, live servers, the
command line and bad input.

Every Meshcat server these tests start is stopped by a fixture finalizer (``close_viewer``
terminates ``vis.window.server_proc``), also when a test fails.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from _gaits import biped, gait
from helpers import chromium_screenshot_command, restore_ctrl_c

import bipedknee as bk
from bipedknee.cli import main
from bipedknee.viz.replay import (
    close_viewer,
    page_info,
    scene_commands,
)

ROBOTS = ("revolute", "fourbar")
STEPS = 2
FPS = 10.0


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("replay")


@functools.cache
def _exported(robot: str, folder: Path) -> Path:
    return bk.export_html(gait(robot), folder / f"{robot}.html", steps=STEPS, fps=FPS)


@pytest.fixture(params=ROBOTS)
def robot(request) -> str:
    return request.param


@pytest.fixture
def page(robot, folder) -> Path:
    """The exported replay of the robot's gait (STEPS steps at FPS)."""
    return _exported(robot, folder)


@pytest.fixture
def gait_file(tmp_path) -> Path:
    """The revolute robot's gait saved to a file."""
    return gait("revolute").save(tmp_path / "gait.json")


@pytest.fixture
def viewers():
    """Collects Visualizers; their Meshcat servers are stopped at the end of the test."""
    started: list = []
    yield started
    for vis in started:
        close_viewer(vis)


def _links(robot: str) -> list[str]:
    root = ET.fromstring(biped(robot).description.urdf)
    return [link.get("name") for link in root.findall("link")]


def _named_after(link: str, path: str) -> bool:
    """Whether a meshcat path is an object of that link (``.../<link>`` or ``.../<link>_<i>``)."""
    return re.fullmatch(rf"{re.escape(link)}(_\d+)?", path.rsplit("/", 1)[-1]) is not None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---------------------------------------------------------------------------- exported page
def test_exported_animation_matches_the_gait(robot, page):
    g = gait(robot)
    html = page.read_text()
    info = page_info(html)
    assert info["robot"] == robot and info["steps"] == STEPS
    (command,) = [c for c in scene_commands(html) if c["type"] == "set_animation"]
    assert command["options"]["play"] is True and command["options"]["repetitions"] > 1e6
    expected_keys = math.ceil(STEPS * g.period * FPS - 1e-6) + 1
    for animation in command["animations"]:
        clip = animation["clip"]
        assert clip["fps"] == FPS
        for track in clip["tracks"]:
            frames = [key["time"] for key in track["keys"]]
            assert len(frames) == expected_keys == info["keyframes"]
            assert frames[-1] / clip["fps"] == pytest.approx(STEPS * g.period, rel=1e-12)
            assert frames == sorted(frames)


def test_exported_page_has_an_object_for_every_link(robot, page):
    commands = scene_commands(page.read_text())
    objects = [c["path"] for c in commands if c["type"] == "set_object"]
    (command,) = [c for c in commands if c["type"] == "set_animation"]
    animated = {a["path"] for a in command["animations"]}
    root = f"/meshcat/bipedknee/{robot}/"
    for link in _links(robot):
        mine = [p for p in objects if p.startswith(root) and _named_after(link, p)]
        assert mine, f"no object named after link {link}"
        assert set(mine) <= animated, f"link {link} is not animated"
    for part in ("com", "com_path", "ground_reaction/shaft", "ground_reaction/head"):
        assert root + part in objects
    centers = [p for p in objects if p.startswith(root + "knee_center/")]
    assert len(centers) == (2 if robot == "fourbar" else 0)
    assert "/meshcat/bipedknee/ground" in objects
    assert "/meshcat/bipedknee" in animated  # the view follows the hip


def test_exported_page_fetches_nothing(page):
    html = page.read_text()
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.I)
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "", html, flags=re.S | re.I)
    assert not re.search(r"<(link|img|iframe|embed|object|base)\b", markup, re.I)
    assert not re.search(r"\b(src|href|action)\s*=\s*[\"']?\s*(https?:)?//", html, re.I)
    assert not re.search(r"url\(\s*[\"']?\s*(https?:)?//", html, re.I)
    assert not re.search(r"[\"'`]//[a-z0-9-]+\.[a-z]", html, re.I)  # protocol-relative URLs
    assert not re.search(r"@import|importScripts|\bwss?://[a-z0-9]", html, re.I)
    assert "viewer.connect(" not in html  # no websocket to a server
    assert 'fetch("data:' not in html  # the scene is decoded synchronously
    # the only absolute URLs are XML namespace names used by the inlined three.js
    urls = set(re.findall(r"https?://[^\s\"'<>)]*", html))
    assert urls <= {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg"}, urls


def test_export_writes_one_file_and_can_overwrite(tmp_path):
    target = tmp_path / "out" / "replay.html"
    for rate in (1.0, 2.0):
        written = bk.export_html(gait("revolute"), target, steps=1, fps=5, rate=rate)
    assert written == target and sorted(p.name for p in target.parent.iterdir()) == ["replay.html"]
    html = target.read_text()
    assert page_info(html)["steps"] == 1 and page_info(html)["rate"] == 2.0
    (command,) = [c for c in scene_commands(html) if c["type"] == "set_animation"]
    assert {a["clip"]["fps"] for a in command["animations"]} == {10.0}  # twice as fast


# ---------------------------------------------------------------------------- browser
def _chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return path


def _screenshots(chromium: str, shots: dict[str, tuple[str, int]], folder: Path):
    """Render pages with headless Chromium, in parallel.

    Args:
        chromium: The browser.
        shots: Name -> (URL, virtual time budget [ms]).
        folder: Where the screenshots (``<name>.png``) and browser profiles go.

    Returns:
        Name -> RGB image as an integer array (h, w, 3).
    """
    procs = {}
    for name, (url, budget) in shots.items():
        command = chromium_screenshot_command(
            chromium, url, folder / (name + ".png"), folder / ("profile-" + name), budget
        )
        procs[name] = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
    from PIL import Image

    images = {}
    for name, proc in procs.items():
        try:
            proc.wait(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        path = folder / (name + ".png")
        assert path.exists(), f"chromium wrote no screenshot of {shots[name][0]}"
        images[name] = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return images


def _robot_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the pixels that differ from the background of their row (the left edge)."""
    background = image[:, 5:6, :]
    return np.abs(image - background).sum(axis=2) > 60


@pytest.mark.browser
def test_browser_renders_the_robot_from_the_side(robot, page, tmp_path):
    chromium = _chromium()
    g = gait(robot)
    moments = {"start": 0.0, "later": g.period + 0.4 * g.period}
    # the page seeks to #t=<s> and pauses there: the budget only has to cover the loading
    shots = {name: (f"{page.as_uri()}#t={t:.6f}", 500) for name, t in moments.items()}
    images = _screenshots(chromium, shots, tmp_path)
    height, width, _ = images["start"].shape
    for image in images.values():
        # the robot stands in the middle of the picture (the view follows its hip)
        middle = _robot_pixels(image)[: int(0.75 * height), int(0.3 * width) : int(0.7 * width)]
        assert middle.sum() > 2000
        # side view: the trunk (blue box, 0.12 m deep in x, 0.625 m tall) is tall and narrow,
        # above the legs (orange and green)
        r, gr, b = image[..., 0], image[..., 1], image[..., 2]
        trunk = (b > 150) & (r < 110) & (gr < 130)
        legs = (r > 180) & (gr > 100) & (b < 140) | (gr > 140) & (r < 150) & (b < 140)
        rows, cols = np.nonzero(trunk)
        assert rows.size > 500
        spread = np.sqrt(np.linalg.eigvalsh(np.cov(np.stack([rows, cols]))))
        assert (
            spread[0] / spread[1] < 0.3
        )  # 0.12/0.625 seen from the side, 0.3/0.625 from the front
        assert rows.mean() < np.nonzero(legs)[0].mean()
    changed = np.abs(images["start"] - images["later"]).sum(axis=2) > 60
    assert changed.sum() > 500


@pytest.mark.browser
def test_browser_page_autoplays(folder, tmp_path):
    chromium = _chromium()
    page = _exported("revolute", folder)
    # no #t=: the animation plays, so later virtual times show other postures
    shots = {"early": (page.as_uri(), 200), "late": (page.as_uri(), 600)}
    images = _screenshots(chromium, shots, tmp_path)
    changed = np.abs(images["early"] - images["late"]).sum(axis=2) > 60
    assert changed.sum() > 500


# ---------------------------------------------------------------------------- live viewers
def test_replay_serves_the_scene_on_the_requested_port(viewers, capsys):
    port = _free_port()
    vis = bk.replay(gait("revolute"), steps=1, port=port)
    viewers.append(vis)
    url = f"http://127.0.0.1:{port}/static/"
    assert vis.url() == url and url in capsys.readouterr().out
    assert vis.window.zmq_url.startswith("tcp://127.0.0.1:")
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200
    commands = scene_commands(vis.static_html())
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for link in ("trunk", "left_shin", "right_thigh"):
        assert any(_named_after(link, p) for p in objects)
    assert any(c["type"] == "set_animation" for c in commands)
    close_viewer(vis)
    assert vis.window.server_proc.poll() is not None


def test_show_displays_one_configuration(viewers):
    vis = bk.show("fourbar", np.array([-0.3, 0.1, -0.2, -0.6, 0.1]), stance="right")
    viewers.append(vis)
    commands = scene_commands(vis.static_html())
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for link in _links("fourbar"):
        assert any(_named_after(link, p) for p in objects), link
    assert "/meshcat/bipedknee/fourbar/knee_center/left" in objects
    assert not any(c["type"] == "set_animation" for c in commands)


def _no_server(*args, **kwargs):
    raise AssertionError("a server was started")


def test_port_in_use_is_reported_before_anything_starts(monkeypatch):
    monkeypatch.setattr(subprocess, "Popen", _no_server)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(bk.ReplayError, match=str(port)) as error:
            bk.replay(gait("revolute"), port=port)
        assert error.value.port == port
        with pytest.raises(bk.ReplayError):
            bk.show("revolute", np.zeros(5), port=port)


def test_unreachable_server_is_an_error(monkeypatch):
    server_module = sys.modules["bipedknee.viz.meshcat_server"]
    monkeypatch.setattr(server_module, "SERVER_TIMEOUT", 0.3)
    with pytest.raises(bk.ReplayError, match="no Meshcat server"):
        bk.replay(gait("revolute"), zmq_url=f"tcp://127.0.0.1:{_free_port()}")


# ---------------------------------------------------------------------------- bad input
def test_missing_and_corrupt_gait_files(tmp_path):
    with pytest.raises(bk.GaitFileError):
        bk.export_html(tmp_path / "missing.json", tmp_path / "out.html")
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('{"format": "bipedknee-gait/1", "robot": ')
    with pytest.raises(bk.GaitFileError):
        bk.replay(corrupt)
    assert not (tmp_path / "out.html").exists()


def test_gait_of_an_unknown_robot(gait_file, tmp_path):
    data = json.loads(gait_file.read_text())
    data["robot"] = "no_such_robot"
    other = tmp_path / "other.json"
    other.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError, match="no_such_robot"):  # refused when read
        bk.export_html(other, tmp_path / "out.html")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"steps": 0},
        {"steps": 1.5},
        {"steps": True},
        {"steps": 10**6},
        {"fps": 0},
        {"fps": float("nan")},
        {"fps": 1e4},
        {"rate": 0},
        {"rate": -1},
        {"rate": float("inf")},
        {"port": 0},
        {"port": 70000},
        {"port": "7000"},
        {"port": 7000, "zmq_url": "tcp://127.0.0.1:6000"},
    ],
)
def test_invalid_arguments(kwargs, monkeypatch):
    monkeypatch.setattr(subprocess, "Popen", _no_server)
    with pytest.raises(bk.InvalidInput):
        bk.replay(gait("revolute"), **kwargs)


def test_invalid_export_arguments(tmp_path):
    for kwargs in ({"steps": -1}, {"fps": -5}, {"rate": "fast"}):
        with pytest.raises(bk.InvalidInput):
            bk.export_html(gait("revolute"), tmp_path / "x.html", **kwargs)
    with pytest.raises(bk.InvalidInput):
        bk.show("revolute", [0.0, 0.0])


# ---------------------------------------------------------------------------- command line
def test_cli_writes_the_page(gait_file, tmp_path, capsys):
    out = tmp_path / "page.html"
    argv = ["replay", str(gait_file), "--html", str(out), "--steps", "1", "--fps", "5"]
    argv += ["--robot-arg", "thigh_mass=8.1"]
    assert main(argv) == 0
    assert str(out) in capsys.readouterr().out
    assert page_info(out.read_text())["steps"] == 1


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--steps", "0"], "invalid steps"),
        (["--robot-arg", "no_such_arg=1"], "no_such_arg"),
        (["--rate", "-2"], "invalid rate"),
    ],
)
def test_cli_bad_input_exits_2(gait_file, tmp_path, capsys, extra, message):
    argv = ["replay", str(gait_file), "--html", str(tmp_path / "x.html"), *extra]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_missing_file_and_busy_port_exit_2(tmp_path, gait_file, capsys):
    assert main(["replay", str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["replay", str(gait_file), "--port", str(port)]) == 2
    assert f"port {port}" in capsys.readouterr().err


def _read_until(proc: subprocess.Popen, marker: str, timeout: float) -> str:
    """Output of a subprocess up to a line containing ``marker`` (or its end, or the timeout)."""
    import select

    text = ""
    deadline = time.monotonic() + timeout
    while marker not in text and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], deadline - time.monotonic())
        chunk = os.read(proc.stdout.fileno(), 4096) if ready else b""
        if ready and not chunk:
            break
        text += chunk.decode()
    return text


def test_cli_serves_until_interrupted(gait_file):
    port = _free_port()
    command = [sys.executable, "-m", "bipedknee.cli", "replay", str(gait_file), "--steps", "1"]
    proc = subprocess.Popen(
        command + ["--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=restore_ctrl_c,
    )
    try:
        text = _read_until(proc, "until Ctrl-C", timeout=60)
        assert f"http://127.0.0.1:{port}/static/" in text, text
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/static/", timeout=10) as response:
            assert response.status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:  # SIGTERM lets the command stop its server
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    # the server went with it: the port is free again
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
