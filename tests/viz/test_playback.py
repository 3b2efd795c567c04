"""The motion a replay shows (:mod:`bipedknee.viz.playback`), sampled without Meshcat: keyframe
times, the legs alternating and the robot advancing, the input checks."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.gait.fast_profile import FastSingleSupport
from bipedknee.viz.playback import MAX_FPS, MAX_FRAMES, MAX_STEPS, frame_times, playback

FPS = 10.0


@pytest.fixture(params=["revolute", "fourbar"])
def robot(request) -> str:
    return request.param


def test_the_playback_imports_no_meshcat():
    code = (
        "import sys, bipedknee.viz.playback\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('meshcat', 'umsgpack')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_frame_times_end_exactly_at_the_duration():
    times = frame_times(0.8, 10.0)
    assert times.size == 9 and times[-1] == 0.8
    np.testing.assert_allclose(times[:-1], np.arange(8) / 10.0)
    times = frame_times(0.75, 10.0)
    assert times.size == 9 and times[-2] == pytest.approx(0.7) and times[-1] == 0.75


def test_playback_alternates_the_legs_and_advances(robot):
    g, b = gait(robot), biped(robot)
    track = playback(g, b, steps=3, fps=FPS)
    assert track.duration == pytest.approx(3 * g.period)
    firsts = [int(np.argmax(track.step == k)) for k in range(3)]
    assert [track.stance(j) for j in firsts] == ["left", "right", "left"]
    # the stance foot of step k is k step lengths ahead, the hip advances all the time
    np.testing.assert_allclose(track.stance_foot[:, 0], track.step * g.step_length)
    assert np.all(np.diff(track.configurations[:, 0]) > 0)
    assert track.configurations[-1, 0] - track.configurations[0, 0] == pytest.approx(
        3 * g.step_length, abs=0.05
    )
    assert set(track.knee_centers) == ({"left", "right"} if b.is_closed_loop else set())


def test_configuration_is_continuous_through_the_leg_exchange(robot):
    """End of a left-stance step and start of the next right-stance step are the same pose."""
    g, b = gait(robot), biped(robot)
    end = FastSingleSupport(b, "left").configuration(g.samples.q[-1])
    start = FastSingleSupport(b, "right").configuration(g.samples.q[0])
    start[0] += g.step_length
    placements = []
    for x in (end, start):
        data = b.model.createData()
        pin.framesForwardKinematics(b.model, data, x)
        placements.append(np.array([f.translation for f in data.oMf]))
    np.testing.assert_allclose(placements[0], placements[1], atol=1e-6)


def test_the_first_keyframe_is_the_first_sample():
    """Keyframe 0 is the gait's first sample with the left leg in stance, its CoM Pinocchio's."""
    g, b = gait("revolute"), biped("revolute")
    track = playback(g, b, steps=2, fps=FPS)
    x = FastSingleSupport(b, "left").configuration(g.samples.q[0])
    np.testing.assert_allclose(track.configurations[0], x, atol=1e-12)
    com = pin.centerOfMass(b.model, b.model.createData(), x)[[0, 2]]
    np.testing.assert_allclose(track.com[0], com, atol=1e-12)
    np.testing.assert_allclose(track.ground_reaction[0], g.samples.ground_reaction[0], atol=1e-9)
    assert track.frames[-1] == pytest.approx(2 * g.period * FPS)


def test_bad_timing_is_refused_by_name():
    g, b = gait("revolute"), biped("revolute")
    for kwargs, name in [
        ({"steps": 0}, "steps"),
        ({"steps": MAX_STEPS + 1}, "steps"),
        ({"steps": 2.0}, "steps"),
        ({"fps": 2 * MAX_FPS}, "fps"),
        ({"fps": 0.0}, "fps"),
    ]:
        with pytest.raises(bk.InvalidInput) as info:
            playback(g, b, **kwargs)
        assert info.value.name == name, kwargs
    steps = int(MAX_FRAMES / (g.period * MAX_FPS)) + 1  # one step too many at the highest rate
    with pytest.raises(bk.InvalidInput, match="MAX_FRAMES"):
        playback(g, b, steps=steps, fps=MAX_FPS)
