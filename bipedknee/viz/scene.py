"""The Meshcat scene of a replay: its objects, their poses, the camera, and the visualizer.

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

:class:`BipedVisualizer` is Pinocchio's ``pinocchio.visualize.MeshcatVisualizer`` of the biped on
that scene, to keep drawing on (``viz.display(q)``, ``viz.display_theta(theta)``,
``viz.viewer[path].set_object(...)``); it is defined on first use, since Pinocchio's visualizer
imports meshcat.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..model.biped import Biped
from .meshcat_server import close_viewer, import_meshcat
from .playback import SIDES, Playback, single_configuration

#: Length of the ground-reaction arrow per newton [m/N] (1 mm/N).
FORCE_SCALE = 1e-3

#: Root of every object bipedknee draws, under meshcat's ``/meshcat``.
ROOT = "bipedknee"

#: Repetitions of a looping animation: meshcat plays an animation a given number of times, and
#: a billion is forever in practice.
FOREVER = 1_000_000_000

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


class Scene:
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

        def __init__(self, biped: Biped, viewer, visual, collisions: bool, scene: Scene):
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
            track = single_configuration(self.biped, theta, stance)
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
    for side in SIDES:
        if link.startswith(side + "_"):
            return side
    return None


def _standing_height(biped: Biped) -> float:
    data = biped.model.createData()
    pin.framesForwardKinematics(biped.model, data, np.zeros(biped.nx))
    top = data.oMf[biped.frame_id(biped.description.trunk_top)].translation[2]
    foot = data.oMf[biped.frame_id(biped.description.legs["left"].foot)].translation[2]
    return float(top - foot)
