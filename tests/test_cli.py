"""The command line."""

import json

import pytest

import bipedknee as bk
from bipedknee.cli import main


def test_describe(capsys):
    assert main(["describe", "--robot", "revolute"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mass_kg"] == pytest.approx(66.51)
    assert out["standing_height_m"] == pytest.approx(1.623)


def test_optimize_writes_a_gait(tmp_path, capsys):
    path = tmp_path / "gait.json"
    assert main(["optimize", "--robot", "revolute", "--speed", "1.0", "--out", str(path)]) == 0
    text = capsys.readouterr().out
    for word in ("speed", "step length", "period", "C_W", "delta", "feasible"):
        assert word in text
    gait = bk.Gait.load(path)
    assert gait.robot == "revolute" and gait.speed == pytest.approx(1.0, abs=1e-4)


def test_optimize_infeasible_speed_exit_code(capsys):
    assert main(["optimize", "--robot", "revolute", "--speed", "3.0"]) == 3
    assert "no gait" in capsys.readouterr().err


def test_errors_are_reported_not_raised(capsys):
    assert main(["optimize", "--robot", "kangaroo"]) == 2
    assert "valid robots are fourbar, revolute" in capsys.readouterr().err
    assert main(["optimize", "--robot", "revolute", "--option", "frictoin=0.5"]) == 2
    assert "friction_coefficient" in capsys.readouterr().err
    assert main(["study", "--speed-min", "1.4", "--speed-max", "0.4", "--quiet"]) == 2
    assert "speed" in capsys.readouterr().err


def test_urdf(tmp_path):
    out = tmp_path / "r.urdf"
    assert (
        main(["urdf", "--robot", "revolute", "--arg", "shin_length=0.52", "--out", str(out)]) == 0
    )
    assert "biped_revolute" in out.read_text()
