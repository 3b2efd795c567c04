"""Tests of bipedknee.study.figures: every figure is written in every format, also with missing data."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest
from _gaits import gait

from bipedknee.exceptions import InvalidInput
from bipedknee.study.figures import DPI, FIGSIZE, FIGURES, knee_icr, make_figures

mpl_image = pytest.importorskip("matplotlib.image")

PNG_SHAPE = (round(FIGSIZE[1] * DPI), round(FIGSIZE[0] * DPI), 4)


def synthetic_rows() -> list[dict]:
    """Both robots over speed, with probes, a failure and an infeasible point."""
    rows = []
    for robot, k in (("revolute", 1.0), ("fourbar", 0.95)):
        for v in (0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8):
            row = {
                "robot": robot,
                "speed": v,
                "status": "ok",
                "reason": "",
                "probe": v < 0.4 or v > 1.4,
                "feasible": True,
                "cost": k * (30.0 + 20.0 * v**2),
                "delta": 0.9 + 0.02 * v / k,
                "energy_stance_knee": 3.0 * k * v,
                "psi_stance_knee": 0.15 * k,
                "psi_stance_hip": 0.45 * k,
                "delta_h": 0.02 * k * v,
                "impulse_norm": 10.0 * k * v,
            }
            if v in (0.2, 1.8):
                row.update(status="failed", reason="no gait", feasible=False, cost=float("nan"))
                row.update(delta=None, delta_h=None, impulse_norm=None)
            rows.append(row)
    rows[4]["feasible"] = False  # revolute at 0.8 m/s violates its constraints
    return rows


def stand_in_gait(robot: str = "revolute", n: int = 9):
    """A gait-like object with a few samples (not a real gait)."""
    t = np.linspace(0.0, 0.4, n)
    q = np.tile([-0.1, -0.4, 0.0, -0.2, 0.18], (n, 1))
    q[:, 4] = np.linspace(0.18, -0.18, n)
    torque = np.zeros((n, 4))
    torque[:, 0] = -60.0 * np.cos(np.linspace(0.0, np.pi, n))
    w = np.zeros((n, 4))
    w[:, 0] = np.linspace(-2.0, 0.5, n)
    samples = SimpleNamespace(t=t, q=q, torque=torque, actuated_velocity=w)
    return SimpleNamespace(
        robot=robot,
        robot_parameters={},
        speed=1.0,
        samples=samples,
        options={"motor": {"stall_torque": 250.0, "no_load_speed": 15.0}},
    )


def check_written(files: dict, formats=("png", "svg")) -> None:
    assert list(files) == list(FIGURES)
    for name, paths in files.items():
        assert [p.suffix for p in paths] == [f".{f}" for f in formats], name
        for path in paths:
            assert path.is_file() and path.stat().st_size > 0, path
            assert path.name == f"{name}{path.suffix}"
            if path.suffix == ".png":
                assert mpl_image.imread(path).shape == PNG_SHAPE, path
            else:
                assert "<svg" in path.read_text()[:2000]
    folder = next(iter(files.values()))[0].parent
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]  # no temporaries


def test_make_figures_with_real_gaits(tmp_path):
    gaits = {"revolute": gait("revolute"), "fourbar": gait("fourbar")}
    files = make_figures(synthetic_rows(), gaits, tmp_path / "figures")
    check_written(files)


def test_missing_robot_failed_rows_and_no_gaits_do_not_crash(tmp_path):
    rows = [r for r in synthetic_rows() if r["robot"] == "revolute"]
    rows.append({"robot": "revolute", "speed": 2.0, "status": "failed", "reason": "x"})
    files = make_figures(rows, {"revolute": stand_in_gait()}, tmp_path / "a", formats=("png",))
    check_written(files, ("png",))
    only_failed = [r for r in rows if r["status"] == "failed"]
    files = make_figures(only_failed, {}, tmp_path / "b", formats=("png",))
    check_written(files, ("png",))
    files = make_figures([], None, tmp_path / "c", formats=("svg",))
    check_written(files, ("svg",))


def test_knee_icr():
    path = knee_icr(gait("fourbar"), max_samples=12)
    assert path["t"].shape == (12,) and path["icr"].shape == (12, 2)
    assert np.all(np.diff(path["t"]) > 0)
    assert np.all(np.linalg.norm(path["icr"], axis=1) < 0.05)  # near the knee point [m]
    assert np.ptp(path["icr"], axis=0).max() > 1e-4  # polycentric: it moves
    assert len(path["pivots"]) == 4
    for track in path["pivots"].values():
        assert track.shape == (12, 2)
    assert knee_icr(stand_in_gait("revolute")) is None  # a single-axis knee: fixed centre


def test_invalid_format_and_rows(tmp_path):
    with pytest.raises(InvalidInput):
        make_figures([], {}, tmp_path, formats=("nope",))
    with pytest.raises(InvalidInput):
        make_figures([{"speed": 1.0}], {}, tmp_path)


def test_missing_matplotlib_gives_install_hint(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError, match=r'pip install "bipedknee\[plots\]"'):
        make_figures([], {}, tmp_path)
