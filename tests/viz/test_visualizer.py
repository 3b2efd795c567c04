"""show() and replay() return Pinocchio's MeshcatVisualizer of the biped, to keep drawing on.

Every Meshcat server these tests start listens on 127.0.0.1 and is stopped at the end of its test
(the ``viewers`` fixture), also when the test fails; the last test checks that none is left.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _gaits import gait as shared_gait

import bipedknee as bk
from bipedknee.viz.meshcat_server import import_meshcat
from bipedknee.viz.replay import ROOT, scene_commands

meshcat = import_meshcat()  # without meshcat 0.3.2's deprecation warnings
import meshcat.geometry as mg  # noqa: E402
from pinocchio.visualize import MeshcatVisualizer  # noqa: E402

THETA = np.array([-0.5, 0.2, -0.1, -0.3, 0.1])
STARTED: list = []


def gait() -> bk.Gait:
    """The revolute robot's gait at 1 m/s (the suite's shared one)."""
    return shared_gait("revolute")


@pytest.fixture
def viewers():
    """Collects visualizers; their servers are stopped at the end of the test."""
    mine: list = []
    yield mine
    for viz in mine:
        viz.close()
    STARTED.extend(mine)


def _transforms(viz) -> dict[str, np.ndarray]:
    """The last transform of every Meshcat path, as the page would show it (4 x 4)."""
    out = {}
    for c in scene_commands(viz.static_html()):
        if c["type"] == "set_transform":
            out[c["path"]] = np.asarray(c["matrix"], dtype=float).reshape(4, 4).T
    return out


def _geometry_placements(biped, q) -> dict[str, np.ndarray]:
    """Placements of the biped's visual geometries at q, computed on fresh Pinocchio data."""
    visual = biped.visual_model
    data, gdata = biped.model.createData(), visual.createData()
    pin.updateGeometryPlacements(biped.model, data, visual, gdata, q)
    return {g.name: gdata.oMg[i].homogeneous for i, g in enumerate(visual.geometryObjects)}


def _check_robot_at(viz, q) -> None:
    shown = _transforms(viz)
    expected = _geometry_placements(viz.biped, q)
    for name, placement in expected.items():
        path = f"/meshcat/{ROOT}/{viz.biped.name}/visuals/{name}"
        np.testing.assert_allclose(shown[path], placement, atol=1e-12, err_msg=name)
    # the view follows the hip: the scene is translated by minus the hip's x
    assert shown[f"/meshcat/{ROOT}"][0, 3] == pytest.approx(-q[0], abs=1e-12)


def test_show_returns_a_pinocchio_visualizer(viewers):
    viz = bk.show("fourbar", THETA)
    viewers.append(viz)
    assert isinstance(viz, MeshcatVisualizer)
    assert isinstance(viz.viewer, meshcat.Visualizer)
    assert viz.url().startswith("http://127.0.0.1:")
    assert viz.window.zmq_url.startswith("tcp://127.0.0.1:")
    assert viz.model is viz.biped.model
    assert viz.visual_model.ngeoms == viz.biped.visual_model.ngeoms
    assert viz.collision_model.ngeoms == viz.biped.collision_model.ngeoms
    _check_robot_at(viz, viz.biped.configuration(THETA))
    # the meshcat.Visualizer's own methods work on it too
    assert viz.render_static().data.count("<iframe") == 1
    assert viz["bipedknee"].path.lower() == "/meshcat/bipedknee"
    with pytest.raises(AttributeError):
        viz.no_such_attribute  # noqa: B018


def test_keep_drawing_on_the_visualizer(viewers):
    biped = bk.load_biped("revolute")
    viz = bk.show(biped, np.zeros(5))
    viewers.append(viz)
    _check_robot_at(viz, biped.neutral())
    # Pinocchio's display(q), with tree coordinates, moved forward by 0.3 m
    q = biped.configuration(THETA)
    q[0] += 0.3
    viz.display(q)
    _check_robot_at(viz, q)
    # the seed's coordinates, on the other stance leg
    x = viz.display_theta(THETA, stance="right")
    np.testing.assert_allclose(x, biped.configuration(THETA, stance="right"), atol=1e-9)
    _check_robot_at(viz, x)
    # objects of one's own through the meshcat viewer, and Pinocchio's helpers
    viz.viewer[f"{ROOT}/marker"].set_object(mg.Sphere(0.05))
    viz.displayCollisions(True)
    commands = scene_commands(viz.static_html())
    assert any(c["path"] == f"/meshcat/{ROOT}/marker" for c in commands if "object" in c)
    collision = f"/meshcat/{ROOT}/revolute/collisions/left_shin_0"
    assert collision in _transforms(viz)
    with pytest.raises(bk.InvalidInput):
        viz.display(np.zeros(3))
    with pytest.raises(bk.InvalidInput):
        viz.display_theta(THETA, stance="middle")


def test_replay_returns_a_visualizer_that_keeps_drawing(viewers):
    viz = bk.replay(gait(), steps=1, fps=5.0)
    viewers.append(viz)
    assert isinstance(viz, MeshcatVisualizer)
    assert any(c["type"] == "set_animation" for c in scene_commands(viz.static_html()))
    q = viz.biped.neutral()
    viz.display(q)
    _check_robot_at(viz, q)


def test_close_stops_the_server_and_is_a_context_manager():
    with bk.show("revolute", np.zeros(5)) as viz:
        proc = viz.window.server_proc
        assert proc.poll() is None
    assert proc.poll() is not None
    viz.close()  # twice is harmless
    STARTED.append(viz)


def test_no_server_is_left_behind():
    assert STARTED  # the tests above ran and started servers
    for viz in STARTED:
        assert viz.window.server_proc.poll() is not None
