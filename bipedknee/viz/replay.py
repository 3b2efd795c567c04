"""Replay of gaits in a live Meshcat scene, and single configurations.

:func:`replay` plays a gait, :func:`show` draws one single-support configuration; both return a
:class:`~bipedknee.viz.scene.BipedVisualizer` to keep drawing on. The motion is sampled by
:mod:`bipedknee.viz.playback` (no Meshcat), drawn by :mod:`bipedknee.viz.scene`, and written as
an offline page by :mod:`bipedknee.viz.page` (:func:`export_html`); this module re-exports their
public names.

Servers. :func:`replay` and :func:`show` start their own Meshcat server (a subprocess, ZMQ and
HTTP on 127.0.0.1 only; meshcat's own launcher serves HTTP on every interface) unless ``zmq_url``
names a running one. Stop it with ``viz.close()`` or :func:`close_viewer` (meshcat 0.3.2's
``Visualizer.close()`` is broken); it also stops when the Python process that started it ends,
however it ends (a watchdog in the server checks its parent, see :mod:`bipedknee._lifetime`).
:func:`export_html` starts a server only for the time it takes to build the page.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from .._validation import as_vector
from ..gait.result import Gait
from ..model.biped import Biped, load_biped
from .meshcat_server import check_server_arguments, close_viewer, connect, import_meshcat
from .page import PAGE_BYTES, export_html, page_info, scene_commands
from .playback import (
    DEFAULT_FPS,
    DEFAULT_RATE,
    DEFAULT_STEPS,
    MAX_FPS,
    MAX_FRAMES,
    MAX_STEPS,
    Playback,
    check_timing,
    frame_times,
    gait_and_robot,
    playback,
    single_configuration,
)
from .scene import FORCE_SCALE, FOREVER, ROOT, Scene

if TYPE_CHECKING:  # pragma: no cover
    from .scene import BipedVisualizer

__all__ = [
    "FORCE_SCALE",
    "MAX_FPS",
    "MAX_FRAMES",
    "MAX_STEPS",
    "PAGE_BYTES",
    "ROOT",
    "BipedVisualizer",
    "Playback",
    "close_viewer",
    "export_html",
    "frame_times",
    "page_info",
    "playback",
    "replay",
    "scene_commands",
    "show",
]


def replay(
    gait: Gait | str | os.PathLike,
    robot: Biped | str | os.PathLike | None = None,
    steps: int = DEFAULT_STEPS,
    rate: float = DEFAULT_RATE,
    loop: bool = True,
    open: bool = False,
    zmq_url: str | None = None,
    port: int | None = None,
    fps: float = DEFAULT_FPS,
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
        port: HTTP port of the viewer page; ``None`` takes the first free port from
            :data:`~bipedknee.viz.meshcat_server.FIRST_PORT`. It is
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
    gait, biped = gait_and_robot(gait, robot, check_robot)
    steps, fps, rate = check_timing(steps, fps, rate)
    check_server_arguments(zmq_url, port)
    import_meshcat()
    track = playback(gait, biped, steps=steps, fps=fps)
    return _display(biped, track, zmq_url, port, open, rate=rate, loop=loop)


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
    track = single_configuration(biped, theta, stance)
    return _display(biped, track, zmq_url, port, open)


def _display(biped, track, zmq_url, port, open, rate=None, loop=False):
    """Connect a viewer, draw the scene at the track's first frame and, given a rate, animate
    it; the viewer is closed again if anything fails."""
    vis = connect(zmq_url, port)
    try:
        scene = Scene(vis, biped, track, collisions=True)
        scene.load()
        scene.pose(vis, 0)
        if rate is not None:
            repetitions = FOREVER if loop else 1
            vis.set_animation(scene.animation(rate), play=True, repetitions=repetitions)
        if open:
            vis.open()
    except BaseException:
        close_viewer(vis)
        raise
    return scene.viz


def __getattr__(name: str):
    # bipedknee.viz.replay.BipedVisualizer, built on first use (see bipedknee.viz.scene)
    if name == "BipedVisualizer":
        from .scene import BipedVisualizer

        return BipedVisualizer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
