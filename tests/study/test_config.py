"""What a study computes (:mod:`bipedknee.study.config`): the speed key, the speed grid and its
probes, and the digest a folder resumes by, against values written out by hand."""

import hashlib
import json

import numpy as np
import pytest

from bipedknee._validation import SPEED_DIGITS, speed_key
from bipedknee.exceptions import InvalidInput, RobotNotFound
from bipedknee.study.config import (
    StudyConfig,
    check_grid,
    extended,
    probe_speeds,
    speed_range,
)


def test_the_speed_key_joins_a_speed_computed_two_ways():
    assert 0.1 * 3 != 0.3 and speed_key(0.1 * 3) == 0.3
    assert 0.4 + 3 * 0.1 != 0.7 and speed_key(0.4 + 3 * 0.1) == 0.7
    assert speed_key(np.float64(0.7)) == 0.7 and type(speed_key(np.float64(0.7))) is float
    assert type(speed_key(1)) is float
    assert speed_key(1e-10) == 0.0 and SPEED_DIGITS == 9  # below the key's resolution
    assert speed_key(0.123456789) != speed_key(0.123456788)  # 1e-9 m/s apart: two speeds


def test_the_default_speed_range_is_the_seeds_speeds():
    assert speed_range() == (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4)
    assert speed_range(0.6, 0.8, 0.1) == (0.6, 0.7, 0.8)
    assert speed_range(1.0, 1.0, 0.1) == (1.0,)
    with pytest.raises(InvalidInput, match="speed_step"):
        speed_range(0.4, 1.4, 1e-4)  # 10 001 speeds: more than MAX_SPEEDS


def test_probes_walk_out_of_the_range_in_its_step():
    low, high = probe_speeds((0.6, 0.7, 0.8), 0.2, 2.0)
    assert low == (0.5, 0.4, 0.3, 0.2)
    assert high == (0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0)
    assert probe_speeds((1.0,), 0.75, 1.25) == ((0.9, 0.8), (1.1, 1.2))  # a single speed: 0.1


def test_a_grid_is_checked_before_anything_is_written():
    check_grid(("revolute",), (0.5, 1.0))
    with pytest.raises(InvalidInput, match="robot"):
        check_grid((), (1.0,))
    with pytest.raises(RobotNotFound):
        check_grid(("biped",), (1.0,))
    for speeds in ((), (1.0, 0.5), (0.5, 0.5), (0.0,), (float("nan"),)):
        with pytest.raises(InvalidInput):
            check_grid(("revolute",), speeds)


def test_an_extended_study_holds_both_sets_and_drops_probes_inside_its_range():
    config = StudyConfig(("revolute",), (0.8, 0.9), (0.7,), (1.0, 1.1))
    more = extended(config, ("revolute", "fourbar", "revolute"), [1.0, 0.1 * 3], [0.6], [])
    assert more.robots == ("revolute", "fourbar")
    assert more.speeds == (0.3, 0.8, 0.9, 1.0)
    assert more.probe_low == () and more.probe_high == (1.1,)  # 0.7 and 0.6 lie inside now


def test_the_digest_covers_options_restarts_and_robot_arguments_only():
    def expected(record):
        return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]

    config = StudyConfig(("revolute",), (1.0,))
    assert config.digest() == expected({"options": {}, "restarts": 2})
    other = StudyConfig(("fourbar",), (0.5, 0.6), sweeps=False, options={"clearance": 0.04})
    assert other.digest() == expected({"options": {"clearance": 0.04}, "restarts": 2})
    arguments = {"fourbar": {"l_a": 0.1}}
    with_arguments = StudyConfig(("fourbar",), (1.0,), robot_arguments=arguments)
    assert with_arguments.digest() == expected(
        {"options": {}, "restarts": 2, "robot_arguments": arguments}
    )
