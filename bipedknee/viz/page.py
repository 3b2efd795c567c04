"""The offline HTML page of a replay: one self-contained file that plays the scene in a loop.

:func:`export_html` draws the scene (:mod:`bipedknee.viz.scene`) on a Meshcat server started
only for the time it takes, takes meshcat's static page and makes it deterministic and
self-describing: the scene's commands load synchronously, the replay's description is embedded
(:func:`page_info`) and a control script plays it. The page accepts ``#t=<seconds>`` in its URL:
it then shows the gait at that time, paused (deterministic screenshots); without it the animation
plays in a loop. :func:`scene_commands` reads the embedded Meshcat commands back, without a
browser.
"""

from __future__ import annotations

import base64
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, check_output_file, write_or_rescue
from ..exceptions import InvalidInput, ReplayError
from ..gait.result import Gait
from ..model.biped import Biped
from .meshcat_server import close_viewer, connect, import_meshcat
from .playback import (
    DEFAULT_FPS,
    DEFAULT_RATE,
    DEFAULT_STEPS,
    check_timing,
    gait_and_robot,
    playback,
)
from .scene import FOREVER, Scene

#: Bytes an offline page must find room for before it is computed (three.js inlined: about
#: 0.9 MB, plus the scene).
PAGE_BYTES = 2 * 1024 * 1024


def export_html(
    gait: Gait | str | os.PathLike,
    path: str | os.PathLike,
    robot: Biped | str | os.PathLike | None = None,
    steps: int = DEFAULT_STEPS,
    fps: float = DEFAULT_FPS,
    rate: float = DEFAULT_RATE,
    check_robot: bool = True,
) -> Path:
    """Write a self-contained HTML page that replays a gait offline, in a loop.

    The page inlines three.js and the scene (it fetches nothing), autoplays the animation from a
    side view, and shows the gait paused at time ``t`` when opened as ``page.html#t=<seconds>``.
    It is written atomically. The destination is checked before the work; if the final write
    fails anyway, the page is written next to it or to the cache folder.

    Args:
        gait: The gait, or the path of a gait file.
        path: Output file.
        robot: As for :func:`~bipedknee.viz.replay.replay`.
        steps: Number of steps, 1 to :data:`MAX_STEPS`.
        fps: Keyframes per second of gait time [1/s] (the browser interpolates between them).
        rate: Playback speed relative to real time, > 0.
        check_robot: As for :func:`~bipedknee.viz.replay.replay`.

    Returns:
        The path written.

    Raises:
        GaitFileError, RobotNotFound, InvalidInput, ReplayError, ImportError, RobotMismatch: As
            for :func:`~bipedknee.viz.replay.replay`; nothing is written.
        OutputError: ``path`` cannot be written (a folder, a full or read-only disk); after the
            work, its ``saved_to`` says where the page went instead.
    """
    path = check_output_file(path, size=PAGE_BYTES)  # before the work, not after it
    gait, biped = gait_and_robot(gait, robot, check_robot)
    steps, fps, rate = check_timing(steps, fps, rate)
    import_meshcat()
    track = playback(gait, biped, steps=steps, fps=fps)
    vis = connect(None, None, announce=False)
    try:
        scene = Scene(vis, biped, track)
        scene.load()
        scene.pose(vis, 0)
        vis.set_animation(scene.animation(rate), play=True, repetitions=FOREVER)
        html = vis.static_html()
    finally:
        close_viewer(vis)
    info = {
        "robot": biped.name,
        "steps": steps,
        "period": track.period,
        "step_length": track.step_length,
        "fps": fps,
        "rate": rate,
        "duration": track.duration,
        "keyframes": int(track.times.size),
    }
    page = _finish_page(html, info)
    return write_or_rescue(path, lambda target: atomic_write_text(target, page), "replay page")


def scene_commands(html: str) -> list[dict[str, Any]]:
    """The Meshcat commands embedded in an exported page (or in a plain ``static_html()`` page).

    Each command is a dictionary (``type``, ``path`` and the command's fields, e.g. the
    ``animations`` of ``set_animation``); useful to inspect a page without a browser.
    """
    import umsgpack

    match = re.search(
        r'<script type="application/json" id="bipedknee-scene">(.*?)</script>', html, re.S
    )
    if match:
        blobs = json.loads(match.group(1))
    else:
        blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def page_info(html: str) -> dict[str, Any]:
    """The replay's description embedded in an exported page (robot, steps, period, fps, ...)."""
    match = re.search(
        r'<script type="application/json" id="bipedknee-replay">(.*?)</script>', html, re.S
    )
    if not match:
        raise InvalidInput("html", html[:80], "a page written by bipedknee.export_html")
    return json.loads(match.group(1))


_CONTROL_SCRIPT = """
<script id="bipedknee-control">
(function () {
  var info = JSON.parse(document.getElementById("bipedknee-replay").textContent);
  function requestedTime() {
    var m = /[#&]t=([-+0-9.eE]+)/.exec(window.location.hash);
    return m ? parseFloat(m[1]) : null;
  }
  function apply() {
    var animator = viewer.animator;
    if (!animator || !(animator.duration > 0)) { window.setTimeout(apply, 10); return; }
    var t = requestedTime();
    if (t === null) {
      if (!animator.playing) { animator.play(); }
    } else {
      animator.pause();
      animator.seek(Math.min(Math.max(t, 0), info.duration) / info.rate);
    }
    document.body.setAttribute("data-bipedknee-ready", t === null ? "playing" : String(t));
  }
  apply();
  window.addEventListener("hashchange", apply);
})();
</script>
"""

_DECODE_SCRIPT = """
<script>
(function () {
  var blobs = JSON.parse(document.getElementById("bipedknee-scene").textContent);
  for (var i = 0; i < blobs.length; i++) {
    var text = atob(blobs[i]);
    var bytes = new Uint8Array(text.length);
    for (var k = 0; k < text.length; k++) { bytes[k] = text.charCodeAt(k); }
    viewer.handle_command_bytearray(bytes);
  }
})();
</script>
"""

_FETCH = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)


def _finish_page(html: str, info: Mapping[str, Any]) -> str:
    """Make meshcat's static page deterministic and self-describing.

    Meshcat loads each command with an asynchronous ``fetch`` of a data URL; they are replaced by
    one synchronous loop over the same messages (kept as base64 in a JSON block), so the scene is
    complete when the control script runs. If meshcat's format ever differs, the page is kept as
    it is and the control script waits for the animation instead.
    """
    blobs = _FETCH.findall(html)
    html = _FETCH.sub("", html)
    title = f"bipedknee replay: {info['robot']}"
    html = html.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)
    blocks = _json_block("bipedknee-replay", info)
    if blobs:
        blocks += _json_block("bipedknee-scene", blobs)
        blocks += _DECODE_SCRIPT
    blocks += _CONTROL_SCRIPT
    index = html.rfind("</body>")
    if index < 0:
        raise ReplayError("meshcat's static page has no </body>; cannot add the replay controls")
    return html[:index] + blocks + html[index:]


def _json_block(name: str, value: Any) -> str:
    text = json.dumps(value).replace("<", "\\u003c")  # never close the script element
    return f'<script type="application/json" id="{name}">{text}</script>\n'
