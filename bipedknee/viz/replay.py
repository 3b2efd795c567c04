"""Replay of gaits in Meshcat: a live scene, a self-contained HTML page, single configurations.

Playback model. A gait file holds one step in stance-relative coordinates (the stance foot pinned
at the origin), so the same samples serve both legs: step ``k = 0 .. steps-1`` has the left leg in
stance when ``k`` is even and the right leg when it is odd, its configuration is
``FastSingleSupport(biped, stance).configuration(theta)`` with the base moved forward by
``k * step_length``, and its time is ``k * period + t``. The legs alternate and the robot advances
step after step; the animation loops.

Scene (every path under ``/meshcat/bipedknee``, named after the links):

* ``bipedknee/<robot>/visuals/<link>_<i>``: the URDF's visual primitives (Pinocchio's
  :class:`~pinocchio.visualize.MeshcatVisualizer`, URDF colours kept). The thighs and shins of a
  robot with four-bar knees are drawn translucent so that the bars inside them show;
* ``bipedknee/<robot>/frames/<link>``: a small dot for each link without visual geometry;
* ``bipedknee/<robot>/com`` and ``com_path``: the centre of mass and its path (a line);
* ``bipedknee/<robot>/ground_reaction``: the stance-foot reaction, an arrow of
  :data:`FORCE_SCALE` m/N;
* ``bipedknee/<robot>/knee_center/<side>``: the knee's instantaneous centre of rotation (four-bar
  knees only), in front of its leg;
* ``bipedknee/ground`` and ``bipedknee/footholds/<k>``: the floor and the foot placements.

The camera looks at the sagittal plane from the -y side (the robot walks to the right) and follows
the hip. Meshcat 0.3.2 cannot move the camera's target (its orbit controls always look at the world
origin, so translating ``/Cameras/default`` turns the view), so the scene under
``/meshcat/bipedknee`` is translated by minus the hip position instead: the same picture as a camera
that tracks the hip, and the mouse orbits around the robot.

Visualizers. :func:`replay` and :func:`show` return a :class:`BipedVisualizer`: Pinocchio's
``pinocchio.visualize.MeshcatVisualizer`` of the biped on that scene, to keep drawing on
(``viz.display(q)``, ``viz.display_theta(theta)``, ``viz.viewer[path].set_object(...)``).

Servers. :func:`replay` and :func:`show` start their own Meshcat server (a subprocess, ZMQ and
HTTP on 127.0.0.1 only; meshcat's own launcher serves HTTP on every interface) unless ``zmq_url``
names a running one. Stop it with ``viz.close()`` or :func:`close_viewer` (meshcat 0.3.2's
``Visualizer.close()`` is broken); it also stops when the Python process that started it ends,
however it ends (a watchdog in the server checks its parent, see :mod:`bipedknee._lifetime`).
:func:`export_html` starts a server only for the time it
takes to build the page.

The exported page accepts ``#t=<seconds>`` in its URL: it then shows the gait at that time, paused
(deterministic screenshots); without it the animation plays in a loop.
"""

from __future__ import annotations

import base64
import functools
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._io import atomic_write_text, check_output_file, write_or_rescue
from .._validation import as_positive, as_vector
from ..exceptions import InvalidInput, ReplayError
from ..gait.fast_profile import fast_profile
from ..gait.result import Gait
from ..model.biped import Biped, load_biped
from .meshcat_server import check_server_arguments, close_viewer, connect, import_meshcat

if TYPE_CHECKING:  # pragma: no cover
    BipedVisualizer = Any  # built on first use, see _visualizer_class

#: Length of the ground-reaction arrow per newton [m/N] (1 mm/N).
FORCE_SCALE = 1e-3

#: Root of every object bipedknee draws, under meshcat's ``/meshcat``.
ROOT = "bipedknee"

#: Largest frame rate accepted [frames/s].
MAX_FPS = 240.0

#: Largest number of steps accepted.
MAX_STEPS = 1000

#: Most keyframes of one replay (``steps * period * fps``): each costs about 20 us to sample and
#: 2.7 kB and 1.2 ms in an offline page (measured: 1000 steps of 0.39 s at 30 fps, 11 795
#: frames, 33 MB in 15 s), so 50 000 frames are a 135 MB page and a minute; the bounds on steps,
#: fps and a gait file's period alone would allow 14 million.
MAX_FRAMES = 50_000


#: Bytes an offline page must find room for before it is computed (three.js inlined: about
#: 0.9 MB, plus the scene).
PAGE_BYTES = 2 * 1024 * 1024

_SIDES = ("left", "right")
_FOREVER = 1_000_000_000  # repetitions of a looping animation
_LEG_OPACITY = 0.35  # thighs and shins of four-bar robots
_FRONT = 0.2  # distance of the CoM path and force arrow in front of the sagittal plane [m]
_FOV = 40.0  # camera vertical field of view [deg]
_VIEW_HEIGHT = 2.2  # height of the scene seen by the camera [m]

_COLORS = {
    "ground": 0xC8C8C8,
    "foothold": 0x707070,
    "com": 0x202020,
    "force": 0xD62728,
    "knee_center": 0xB000B0,
    "frame": 0x505050,
}


@dataclass(frozen=True)
class Playback:
    """The motion shown by a replay, sampled at the animation's keyframes.

    Attributes:
        robot: Robot name.
        steps: Number of steps.
        period: Step duration [s].
        step_length: Step length [m].
        fps: Keyframes per second of gait time.
        times: Gait time of each keyframe, ``0 .. steps * period`` [s], shape (n,).
        step: Step index of each keyframe, shape (n,).
        configurations: Tree coordinates X of the biped at each keyframe [m, rad], (n, nx).
        com: Centre of mass (x, z) [m], (n, 2).
        stance_foot: Stance-foot position (x, z) [m], (n, 2).
        ground_reaction: Stance-foot reaction (Rx, Rz) [N], (n, 2), or ``None`` (no arrow).
        knee_centers: Knee instantaneous centre (x, z) per side [m], each (n, 2); empty for
            revolute knees.
    """

    robot: str
    steps: int
    period: float
    step_length: float
    fps: float
    times: np.ndarray
    step: np.ndarray
    configurations: np.ndarray
    com: np.ndarray
    stance_foot: np.ndarray
    ground_reaction: np.ndarray | None
    knee_centers: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the replay, ``steps * period`` [s]."""
        return self.steps * self.period

    @property
    def frames(self) -> np.ndarray:
        """Keyframe times in animation frames, ``times * fps`` (the last one may be fractional)."""
        return self.times * self.fps

    def stance(self, index: int) -> str:
        """Stance leg at keyframe ``index``."""
        return _SIDES[int(self.step[index]) % 2]


# ---------------------------------------------------------------------------- public API
def replay(
    gait: Gait | str | os.PathLike,
    robot: Biped | str | os.PathLike | None = None,
    steps: int = 6,
    rate: float = 1.0,
    loop: bool = True,
    open: bool = False,
    zmq_url: str | None = None,
    port: int | None = None,
    fps: float = 30.0,
    check_robot: bool = True,
) -> BipedVisualizer:
    """Replay a gait in a live Meshcat scene.

    Starts a Meshcat server bound to 127.0.0.1 (unless ``zmq_url`` is given), prints its URL, draws
    the scene and plays the animation. The server runs until :func:`close_viewer` or the end of the
    Python process.

    Args:
        gait: The gait, or the path of a gait file.
        robot: The biped, a robot name or description path (built with the gait's robot
            parameters), or ``None`` for the gait's robot.
        steps: Number of steps shown (the legs alternate), 1 to :data:`MAX_STEPS`.
        rate: Playback speed relative to real time (2 plays twice as fast), > 0.
        loop: Repeat the animation (practically) forever; otherwise play it once.
        open: Open the viewer in the default web browser.
        zmq_url: ZMQ address of a running Meshcat server (``meshcat-server``) to use instead of
            starting one; ``port`` must then be ``None``.
        port: HTTP port of the viewer page; ``None`` takes the first free port from 7000. It is
            checked before anything starts.
        fps: Keyframes per second of gait time, at most :data:`MAX_FPS` [1/s].
        check_robot: Check first that the gait belongs to the robot
            (:meth:`Gait.check_fit <bipedknee.gait.result.Gait.check_fit>`: its recorded
            description, and its samples against the robot's equations of motion); False shows
            it on another robot on purpose.

    Returns:
        The scene's visualizer, a Pinocchio ``MeshcatVisualizer`` (:class:`BipedVisualizer`) to
        keep drawing on: ``.display(q)``, ``.viewer`` (the ``meshcat.Visualizer``),
        ``.close()``; its ``window.server_proc`` is the server subprocess, if any.

    Raises:
        GaitFileError: The gait file is missing or corrupt.
        RobotNotFound: The gait's robot is unknown.
        InvalidInput: Invalid ``steps``, ``rate``, ``fps`` or ``port``.
        ReplayError: The port is in use, or the Meshcat server does not start or answer.
        ImportError: meshcat is not installed.
        RobotMismatch: The gait does not belong to the robot (with ``check_robot``).
    """
    gait, biped = _resolve(gait, robot, check_robot)
    steps, fps, rate = _check_timing(steps, fps, rate)
    check_server_arguments(zmq_url, port)
    import_meshcat()
    track = playback(gait, biped, steps=steps, fps=fps)
    return _display(biped, track, zmq_url, port, open, rate=rate, loop=loop)


def export_html(
    gait: Gait | str | os.PathLike,
    path: str | os.PathLike,
    robot: Biped | str | os.PathLike | None = None,
    steps: int = 6,
    fps: float = 30.0,
    rate: float = 1.0,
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
        robot: As for :func:`replay`.
        steps: Number of steps, 1 to :data:`MAX_STEPS`.
        fps: Keyframes per second of gait time [1/s] (the browser interpolates between them).
        rate: Playback speed relative to real time, > 0.
        check_robot: As for :func:`replay`.

    Returns:
        The path written.

    Raises:
        GaitFileError, RobotNotFound, InvalidInput, ReplayError, ImportError, RobotMismatch: As
            for :func:`replay`; nothing is written.
        OutputError: ``path`` cannot be written (a folder, a full or read-only disk); after the
            work, its ``saved_to`` says where the page went instead.
    """
    path = check_output_file(path, size=PAGE_BYTES)  # before the work, not after it
    gait, biped = _resolve(gait, robot, check_robot)
    steps, fps, rate = _check_timing(steps, fps, rate)
    import_meshcat()
    track = playback(gait, biped, steps=steps, fps=fps)
    vis = connect(None, None, announce=False)
    try:
        scene = _Scene(vis, biped, track)
        scene.load()
        scene.pose(vis, 0)
        vis.set_animation(scene.animation(rate), play=True, repetitions=_FOREVER)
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


def show(
    robot: Biped | str | os.PathLike,
    theta,
    stance: str = "left",
    *,
    zmq_url: str | None = None,
    port: int | None = None,
    open: bool = False,
) -> BipedVisualizer:
    """Display one single-support configuration in a live Meshcat scene.

    Args:
        robot: The biped, or a robot name or description path.
        theta: Configuration Theta = (theta1, theta2, theta3, theta4, q1) [rad].
        stance: Stance leg (its foot is at the origin).
        zmq_url: As for :func:`replay`.
        port: As for :func:`replay`.
        open: Open the viewer in the default web browser.

    Returns:
        The scene's visualizer (:class:`BipedVisualizer`, as for :func:`replay`): e.g.
        ``viz.display_theta(other_theta)`` or ``viz.display(biped.neutral())`` redraw the robot.

    Raises:
        RobotNotFound, InvalidInput, ReplayError, ImportError: As for :func:`replay`.
    """
    biped = robot if isinstance(robot, Biped) else load_biped(robot)
    theta = as_vector(theta, 5, "theta")
    biped.stance_legs(stance)
    check_server_arguments(zmq_url, port)
    import_meshcat()
    track = _single_configuration(biped, theta, stance)
    return _display(biped, track, zmq_url, port, open)


def _display(biped, track, zmq_url, port, open, rate=None, loop=False):
    """Connect a viewer, draw the scene at the track's first frame and, given a rate, animate
    it; the viewer is closed again if anything fails."""
    vis = connect(zmq_url, port)
    try:
        scene = _Scene(vis, biped, track, collisions=True)
        scene.load()
        scene.pose(vis, 0)
        if rate is not None:
            repetitions = _FOREVER if loop else 1
            vis.set_animation(scene.animation(rate), play=True, repetitions=repetitions)
        if open:
            vis.open()
    except BaseException:
        close_viewer(vis)
        raise
    return scene.viz


def playback(gait: Gait, biped: Biped, steps: int = 6, fps: float = 30.0) -> Playback:
    """Sample the replay of a gait at its keyframes (see the module docstring).

    Keyframes are at ``0, 1/fps, 2/fps, ...`` and at ``steps * period`` exactly, so the animation
    lasts ``steps * period``; Theta is interpolated with cubic Hermite splines of the gait samples
    (positions and rates), the ground reaction linearly.

    Args:
        gait: The gait.
        biped: Its biped.
        steps: Number of steps, >= 1.
        fps: Keyframes per second of gait time [1/s].

    Returns:
        The playback.

    Raises:
        InvalidInput: Bad timing, or more than :data:`MAX_FRAMES` keyframes.
    """
    steps, fps, _ = _check_timing(steps, fps, 1.0)
    period, length = float(gait.period), float(gait.step_length)
    if not (math.isfinite(period) and period > 0 and math.isfinite(length)):
        raise InvalidInput("gait.period", gait.period, "a finite period > 0 [s]")
    if steps * period * fps > MAX_FRAMES:
        raise InvalidInput(
            "steps * period * fps",
            steps * period * fps,
            f"at most {MAX_FRAMES} keyframes (MAX_FRAMES; {steps} steps of {period:g} s at "
            f"{fps:g} fps)",
        )
    times = frame_times(steps * period, fps)
    step = np.minimum((times // period).astype(int), steps - 1)
    local = np.clip(times - step * period, 0.0, period)
    theta, reaction = _interpolate(gait, local)
    fast = {side: fast_profile(biped, side) for side in _SIDES}
    data = biped.model.createData()
    n = times.size
    X = np.empty((n, biped.nx))
    com = np.empty((n, 2))
    centers = {side: np.empty((n, 2)) for side in _SIDES} if biped.is_closed_loop else {}
    for j in range(n):
        stance = _SIDES[step[j] % 2]
        shift = step[j] * length
        X[j] = fast[stance].configuration(theta[j])
        X[j, 0] += shift
        com[j] = pin.centerOfMass(biped.model, data, X[j])[[0, 2]]
        for side in centers:
            centers[side][j] = _knee_center(biped, theta[j], side, stance) + (shift, 0.0)
    feet = np.column_stack([step * length, np.zeros(n)])
    return Playback(
        biped.name, steps, period, length, fps, times, step, X, com, feet, reaction, centers
    )


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Keyframe times ``0, 1/fps, ...`` below ``duration``, and ``duration`` itself [s]."""
    count = max(1, math.ceil(duration * fps - 1e-6))
    return np.append(np.arange(count) / fps, duration)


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


# ---------------------------------------------------------------------------- inputs
def _resolve(gait, robot, check_robot: bool = True) -> tuple[Gait, Biped]:
    """The gait and its robot, checked to belong together (unless ``check_robot`` is False)."""
    if not isinstance(check_robot, bool):
        raise InvalidInput("check_robot", check_robot, "True or False")
    if isinstance(gait, (str, os.PathLike)):
        gait = Gait.load(gait)
    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a Gait or the path of a gait file")
    if isinstance(robot, Biped):
        biped = robot
    elif robot is None:  # the gait's own record: a built-in name or URDF text, never a path
        biped = gait.load_robot()
    else:
        biped = load_biped(robot, **dict(gait.robot_parameters))  # named by the caller
    if check_robot:
        gait.check_fit(biped)
    return gait, biped


def _check_timing(steps, fps, rate) -> tuple[int, float, float]:
    if (
        isinstance(steps, bool)
        or not isinstance(steps, (int, np.integer))
        or not 1 <= steps <= MAX_STEPS
    ):
        raise InvalidInput("steps", steps, f"an integer from 1 to {MAX_STEPS}")
    fps = as_positive(fps, "fps")
    if fps > MAX_FPS:
        raise InvalidInput("fps", fps, f"at most {MAX_FPS:g} frames per second")
    return int(steps), fps, as_positive(rate, "rate")


# ---------------------------------------------------------------------------- sampling
def _interpolate(gait: Gait, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = gait.samples
    t = np.asarray(s.t, dtype=float)
    if t.size >= 2 and np.all(np.diff(t) > 0):
        from scipy.interpolate import CubicHermiteSpline

        theta = CubicHermiteSpline(t, s.q, s.dq, axis=0)(local)
    else:  # degenerate sampling: nearest-neighbour safe linear interpolation
        theta = np.column_stack([np.interp(local, t, s.q[:, i]) for i in range(5)])
    reaction = np.column_stack([np.interp(local, t, s.ground_reaction[:, i]) for i in range(2)])
    return theta, reaction


def _knee_center(biped: Biped, theta: np.ndarray, side: str, stance: str) -> np.ndarray:
    from ..model.fourbar import instantaneous_center

    return instantaneous_center(biped, theta, side, stance)[0]


def _single_configuration(biped: Biped, theta: np.ndarray, stance: str) -> Playback:
    x = fast_profile(biped, stance).configuration(theta)
    data = biped.model.createData()
    com = pin.centerOfMass(biped.model, data, x)[[0, 2]]
    centers = {}
    if biped.is_closed_loop:
        centers = {side: _knee_center(biped, theta, side, stance)[None] for side in _SIDES}
    step = np.array([0 if stance == "left" else 1])
    return Playback(
        biped.name,
        1,
        0.0,
        0.0,
        1.0,
        np.zeros(1),
        step,
        x[None],
        com[None],
        np.zeros((1, 2)),
        None,
        centers,
    )


# ---------------------------------------------------------------------------- scene
class _Scene:
    """The objects of a replay in one Visualizer, and their poses at the keyframes."""

    def __init__(self, vis, biped: Biped, track: Playback, collisions: bool = False):
        self.vis = vis
        self.biped = biped
        self.track = track
        self.root = f"{ROOT}/{biped.name}"
        visual = _visual_model(biped)
        self.viz = _visualizer_class()(biped, vis, visual, collisions, self)
        self.lateral = _leg_offsets(biped, visual)
        drawn = {biped.model.frames[g.parentFrame].name for g in visual.geometryObjects}
        self.bare_links = [name for name in _urdf_links(biped) if name not in drawn]
        self.view_height = 0.5 * _standing_height(biped)

    # -- objects
    def load(self) -> None:
        """Send every object, the camera and the background."""
        import meshcat.geometry as mg

        vis, root, track = self.vis, self.root, self.track
        _setup_view(vis)
        self.viz.loadViewerModel(rootNodeName=root)
        for link in self.bare_links:
            vis[f"{root}/frames/{link}"].set_object(mg.Sphere(0.004), _material("frame"))
        vis[f"{root}/com"].set_object(mg.Sphere(0.02), _material("com"))
        if track.times.size > 1:
            points = np.column_stack(
                [track.com[:, 0], np.full(track.times.size, -_FRONT), track.com[:, 1]]
            )
            vis[f"{root}/com_path"].set_object(
                mg.Line(mg.PointsGeometry(points.T.astype(np.float32)), _material("com", line=True))
            )
        if track.ground_reaction is not None:
            arrow = f"{root}/ground_reaction"
            vis[f"{arrow}/shaft"].set_object(mg.Cylinder(1.0, 0.006), _material("force"))
            vis[f"{arrow}/head"].set_object(
                mg.Cylinder(0.06, radiusTop=0.0, radiusBottom=0.022), _material("force")
            )
        for side in track.knee_centers:
            vis[f"{root}/knee_center/{side}"].set_object(mg.Sphere(0.006), _material("knee_center"))
        self._load_ground()

    def _load_ground(self) -> None:
        import meshcat.geometry as mg
        import meshcat.transformations as tf

        track, vis = self.track, self.vis
        start = float(track.configurations[:, 0].min()) - 4.0
        end = float(track.configurations[:, 0].max()) + 4.0
        vis[f"{ROOT}/ground"].set_object(mg.Box([end - start, 1.0, 0.02]), _material("ground"))
        vis[f"{ROOT}/ground"].set_transform(tf.translation_matrix([0.5 * (start + end), 0, -0.01]))
        for k in range(-1, track.steps + 1 if track.times.size > 1 else -1):
            node = vis[f"{ROOT}/footholds/{k}"]
            node.set_object(mg.Box([0.03, 0.5, 0.002]), _material("foothold"))
            node.set_transform(tf.translation_matrix([k * track.step_length, 0, 0.001]))

    # -- poses
    def pose(self, target, index: int) -> None:
        """Place every moving object at keyframe ``index`` on a Visualizer or animation frame."""
        track = self.track
        self.pose_robot(target, track.configurations[index], track.com[index])
        if track.ground_reaction is not None:
            self._pose_arrow(target, track.stance_foot[index], track.ground_reaction[index])
        self.pose_knee_centers(target, {side: c[index] for side, c in track.knee_centers.items()})

    def pose_robot(self, target, x: np.ndarray, com: np.ndarray) -> None:
        """Place the links (visual geometry and dots) at tree coordinates ``x``, the CoM marker at
        ``com`` (x, z), and the scene so that the view follows the hip."""
        from pinocchio.visualize import MeshcatVisualizer

        root, viz = self.root, self.viz
        saved = viz.viewer
        viz.viewer = target
        try:
            MeshcatVisualizer.display(viz, x)  # Pinocchio's: every visual geometry
        finally:
            viz.viewer = saved
        pin.updateFramePlacements(viz.model, viz.data)
        for link in self.bare_links:
            placement = viz.data.oMf[self.biped.frame_id(link)].homogeneous.copy()
            placement[1, 3] += self.lateral.get(_side_of(link), 0.0)
            _place(target, f"{root}/frames/{link}", placement)
        _place(target, f"{root}/com", _translation([com[0], -_FRONT, com[1]]))
        # the "camera" follows the hip: move the scene, keep the view on the origin
        _place(target, ROOT, _translation([-x[0], 0.0, -self.view_height]))

    def pose_knee_centers(self, target, centers: Mapping[str, np.ndarray]) -> None:
        """Place the knee-centre markers (x, z) that the scene has."""
        for side, c in centers.items():
            if side in self.track.knee_centers:
                y = self.lateral.get(side, 0.0) - 0.045
                _place(target, f"{self.root}/knee_center/{side}", _translation([c[0], y, c[1]]))

    def _pose_arrow(self, target, foot: np.ndarray, force: np.ndarray) -> None:
        arrow = f"{self.root}/ground_reaction"
        length = float(np.hypot(*force)) * FORCE_SCALE
        head = min(0.06, length)
        shaft = max(length - head, 1e-4)
        angle = math.atan2(force[0], force[1])
        base = _translation([foot[0], -_FRONT, foot[1]]) @ _rot_y(angle) @ _ROT_X_90
        _place(target, arrow, base)
        _place(target, f"{arrow}/shaft", _translation([0, 0.5 * shaft, 0]), scale=(1, shaft, 1))
        _place(
            target, f"{arrow}/head", _translation([0, shaft + 0.03, 0]), scale=(1, head / 0.06, 1)
        )

    def animation(self, rate: float):
        """The meshcat Animation of the playback (clip rate ``fps * rate``)."""
        from meshcat.animation import Animation

        track = self.track
        anim = Animation(default_framerate=track.fps * rate)
        for index, frame in enumerate(track.frames):
            with anim.at_frame(self.vis, float(frame)) as target:
                self.pose(target, index)
        return anim


def __getattr__(name: str):
    # bipedknee.viz.replay.BipedVisualizer, built on first use: Pinocchio's MeshcatVisualizer imports
    # meshcat, which would add about 0.4 s to every ``import bipedknee``
    if name == "BipedVisualizer":
        return _visualizer_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def _visualizer_class():
    """:class:`BipedVisualizer`, defined when first needed (Pinocchio's MeshcatVisualizer
    imports meshcat)."""
    import_meshcat()
    from pinocchio.visualize import MeshcatVisualizer

    class BipedVisualizer(MeshcatVisualizer):
        """Pinocchio's ``MeshcatVisualizer`` of a biped, as :func:`replay` and :func:`show`
        return it: keep drawing on it.

        Everything of Pinocchio's visualizer works (``display(q)`` with tree coordinates,
        ``displayCollisions``, ``displayFrames``, ``addGeometryObject``, ``captureImage``...), and
        ``viewer`` is the ``meshcat.Visualizer`` to add objects to. What the scene adds:

        * ``display(q)`` also places the links without geometry, the CoM marker and the view
          (which follows the hip, see the module docstring); ``display_theta(theta, stance)``
          shows a single-support configuration in the seed's coordinates, knee centres included.
          On a live replay the animation keeps playing over them: pause it in the viewer first;
        * ``scene_path``, the Meshcat path of the scene: objects added under it share the
          robot's coordinates (the scene, not the camera, moves to follow the hip);
        * the ``meshcat.Visualizer``'s own methods and attributes (``url()``, ``open()``,
          ``static_html()``, ``render_static()``, ``window``, ``set_animation``, ``viz[path]``),
          except ``delete``, which is Pinocchio's; :meth:`close` stops its server.

        Attributes:
            biped: The biped shown.
            model, data, visual_model, collision_model: As in Pinocchio's visualizers (the
                visual model is a copy of ``biped.visual_model``; the four-bar robot's thighs
                and shins translucent).
            viewer: The ``meshcat.Visualizer``.
        """

        def __init__(self, biped: Biped, viewer, visual, collisions: bool, scene: _Scene):
            super().__init__(biped.model, biped.collision_model if collisions else None, visual)
            self.biped = biped
            self._scene = scene
            self.initViewer(viewer=viewer)

        @property
        def scene_path(self) -> str:
            """Meshcat path of the scene (``bipedknee``), translated to follow the hip."""
            return ROOT

        def display(self, q=None) -> None:
            """Show tree coordinates ``q`` (``biped.nx`` values [m, rad]; ``None``: the last)."""
            if q is None:
                super().display()
                return
            q = as_vector(q, self.model.nq, "q")
            com = pin.centerOfMass(self.model, self.data, q)[[0, 2]]
            self._scene.pose_robot(self.viewer, q, com)

        def display_theta(self, theta, stance: str = "left") -> np.ndarray:
            """Show a single-support configuration Theta [rad] (stance foot at the origin).

            Returns:
                Its tree coordinates (loops solved) [m, rad].
            """
            theta = as_vector(theta, 5, "theta")
            self.biped.stance_legs(stance)
            track = _single_configuration(self.biped, theta, stance)
            self._scene.pose_robot(self.viewer, track.configurations[0], track.com[0])
            centers = {side: c[0] for side, c in track.knee_centers.items()}
            self._scene.pose_knee_centers(self.viewer, centers)
            return track.configurations[0].copy()

        # -- the meshcat.Visualizer the scene is drawn on
        def __getitem__(self, path: str):
            return self.viewer[path]

        def __getattr__(self, name: str):
            # what Pinocchio's visualizer does not have comes from the meshcat.Visualizer
            # (render_static, jupyter_cell, set_object...), as when replay() returned it
            if name.startswith("_") or name == "viewer" or "viewer" not in self.__dict__:
                raise AttributeError(name)
            return getattr(self.viewer, name)

        @property
        def window(self):
            """The meshcat ``ViewerWindow`` (``server_proc``, ``zmq_url``, ``web_url``)."""
            return self.viewer.window

        def url(self) -> str:
            """URL of the viewer page (http://127.0.0.1:PORT/static/)."""
            return self.viewer.url()

        def open(self) -> None:
            """Open the viewer page in the default web browser."""
            self.viewer.open()

        def static_html(self) -> str:
            """The scene as one self-contained HTML page (meshcat's ``static_html``)."""
            return self.viewer.static_html()

        def set_animation(self, animation, play: bool = True, repetitions: int = 1) -> None:
            """Play a ``meshcat.animation.Animation`` (meshcat's ``set_animation``)."""
            self.viewer.set_animation(animation, play=play, repetitions=repetitions)

        def close(self) -> None:
            """Stop the Meshcat server started for this viewer (see :func:`close_viewer`)."""
            close_viewer(self.viewer)

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            self.close()

        def __repr__(self) -> str:
            where = getattr(self.viewer.window, "web_url", None) or "a Meshcat server"
            return f"<BipedVisualizer of {self.biped.name!r} on {where}>"

    BipedVisualizer.__module__ = __name__
    BipedVisualizer.__qualname__ = "BipedVisualizer"
    return BipedVisualizer


_ROT_X_90 = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


def _translation(p) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def _place(target, path: str, matrix: np.ndarray, scale=None) -> None:
    """Set a pose (and a scale) on a Visualizer or on an animation frame."""
    from meshcat.animation import AnimationFrameVisualizer

    node = target[path]
    if isinstance(node, AnimationFrameVisualizer):
        node.set_transform(matrix)
        if scale is not None:
            node.set_property("scale", "vector3", [float(v) for v in scale])
    else:
        full = matrix if scale is None else matrix @ np.diag([*scale, 1.0])
        node.set_transform(full)


def _material(kind: str, line: bool = False):
    import meshcat.geometry as mg

    if line:
        return mg.LineBasicMaterial(color=_COLORS[kind])
    return mg.MeshPhongMaterial(color=_COLORS[kind])


def _setup_view(vis) -> None:
    """Light background, no default grid/axes, side camera on the -y axis."""
    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.9, 0.92, 0.95])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    distance = 0.5 * _VIEW_HEIGHT / math.tan(math.radians(0.5 * _FOV))
    camera = vis["/Cameras/default/rotated/<object>"]
    # the camera's parent is rotated by +90 deg about x: local (0, 0, d) is world (0, -d, 0)
    camera.set_property("position", [0.0, 0.0, distance])
    camera.set_property("fov", _FOV)


def _visual_model(biped: Biped) -> pin.GeometryModel:
    """A copy of the biped's visual model, with the four-bar robot's legs translucent."""
    visual = biped.visual_model.copy()
    if biped.is_closed_loop:  # let the bars inside the thighs and shins show
        links = {leg.thigh for leg in biped.description.legs.values()}
        links |= {leg.shin for leg in biped.description.legs.values()}
        for geometry in visual.geometryObjects:
            if biped.model.frames[geometry.parentFrame].name in links:
                color = np.array(geometry.meshColor)
                color[3] = _LEG_OPACITY
                geometry.meshColor = color
    return visual


def _leg_offsets(biped: Biped, visual: pin.GeometryModel) -> dict[str, float]:
    """Lateral (y) offset at which each leg is drawn [m]."""
    out = {}
    for side, leg in biped.description.legs.items():
        for geometry in visual.geometryObjects:
            if biped.model.frames[geometry.parentFrame].name == leg.shin:
                out[side] = float(geometry.placement.translation[1])
                break
    return out


def _urdf_links(biped: Biped) -> list[str]:
    import xml.etree.ElementTree as ET

    root = ET.fromstring(biped.description.urdf)
    return [link.get("name") for link in root.findall("link")]


def _side_of(link: str) -> str | None:
    for side in _SIDES:
        if link.startswith(side + "_"):
            return side
    return None


def _standing_height(biped: Biped) -> float:
    data = biped.model.createData()
    pin.framesForwardKinematics(biped.model, data, np.zeros(biped.nx))
    top = data.oMf[biped.frame_id(biped.description.trunk_top)].translation[2]
    foot = data.oMf[biped.frame_id(biped.description.legs["left"].foot)].translation[2]
    return float(top - foot)


# ---------------------------------------------------------------------------- HTML page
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
