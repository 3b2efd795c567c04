"""Figures of the knee study: the seed's section V (Figs. 4-11) and the four-bar knee's centre.

:func:`make_figures` draws, from the study's table rows and the gaits at 1 m/s, one figure per
figure of the seed's results, both robots on each: the four-bar robot with a solid line and the
revolute (single-axis knee) robot with a dashed line, as the seed draws them. A twelfth figure shows
the instantaneous centre of rotation of the four-bar stance knee over the 1 m/s step.

matplotlib is an optional dependency (``pip install bipedknee[plots]``), imported when a figure is
drawn. Figures are drawn on the Agg canvas through matplotlib's object-oriented API (no pyplot, no
window, no change of the session's backend) and written atomically.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes
from ..exceptions import BipedKneeError, InvalidInput

#: Figure names, in order, with the caption used by the report.
FIGURES: dict[str, str] = {
    "fig04_cost": "Fig. 4: energy cost C_W over walking speed.",
    "fig05_delta": "Fig. 5: stability criterion delta (eq. 29) over walking speed; the periodic "
    "orbit is stable below 1.",
    "fig06_stance_knee_energy": "Fig. 6: energy of the stance-knee actuator per step over "
    "walking speed.",
    "fig07_psi_stance_knee": "Fig. 7: share psi (eq. 36) of the stance-knee actuator in the "
    "actuator energy over walking speed.",
    "fig08_psi_stance_hip": "Fig. 8: share psi (eq. 36) of the stance-hip actuator in the "
    "actuator energy over walking speed.",
    "fig09_knee_torque_velocity": "Fig. 9: stance-knee torque against the actuated joint velocity "
    "over the step at 1 m/s (marker: just after the impact), inside the motor's torque-speed "
    "template.",
    "fig10_delta_h": "Fig. 10: vertical excursion Delta_H of the centre of mass (eq. 37) over "
    "walking speed.",
    "fig11_impulse": "Fig. 11: norm of the impulsive ground reaction at impact over walking speed.",
    "fig12_knee_icr": "Instantaneous centre of rotation of the stance knee in the shin frame over "
    "the step at 1 m/s (four-bar: moving; single-axis knee: fixed at the knee point).",
}

#: Figure size [in] and resolution of the raster formats [dpi]; a PNG is 960 x 720 pixels.
FIGSIZE = (6.4, 4.8)
DPI = 150

#: Line style of each robot: the seed draws the four-bar robot solid and the revolute one dashed.
ROBOT_STYLES: dict[str, dict[str, Any]] = {
    "fourbar": {"label": "four-bar knees", "color": "C0", "linestyle": "-", "marker": "o"},
    "revolute": {"label": "single-axis knees", "color": "C1", "linestyle": "--", "marker": "s"},
}

_INSTALL_HINT = 'bipedknee.study.figures needs matplotlib: pip install "bipedknee[plots]"'


@dataclass(frozen=True)
class _SpeedSeries:
    """A figure of one row quantity over walking speed."""

    title: str
    ylabel: str
    value: Callable[[Mapping[str, Any]], float]
    limit: float | None = None
    limit_label: str = ""


def _number(row: Mapping[str, Any], key: str) -> float:
    """A numeric field of a row as a float (NaN when missing or None)."""
    value = row.get(key)
    if value is None or isinstance(value, str):
        return math.nan
    return float(value)


_SERIES: dict[str, _SpeedSeries] = {
    "fig04_cost": _SpeedSeries(
        "Fig. 4 - energy cost", r"energy cost $C_W$ [J/m]", lambda r: _number(r, "cost")
    ),
    "fig05_delta": _SpeedSeries(
        "Fig. 5 - stability criterion",
        r"$\delta = |\sigma^+ / \sigma^-|$ [-]",
        lambda r: _number(r, "delta"),
        limit=1.0,
        limit_label=r"stability limit $\delta = 1$",
    ),
    "fig06_stance_knee_energy": _SpeedSeries(
        "Fig. 6 - stance-knee actuator energy",
        "stance-knee actuator energy per step [J]",
        lambda r: _number(r, "energy_stance_knee"),
    ),
    "fig07_psi_stance_knee": _SpeedSeries(
        "Fig. 7 - share of the stance-knee actuator",
        r"$\psi$ stance knee [%]",
        lambda r: 100.0 * _number(r, "psi_stance_knee"),
    ),
    "fig08_psi_stance_hip": _SpeedSeries(
        "Fig. 8 - share of the stance-hip actuator",
        r"$\psi$ stance hip [%]",
        lambda r: 100.0 * _number(r, "psi_stance_hip"),
    ),
    "fig10_delta_h": _SpeedSeries(
        "Fig. 10 - vertical excursion of the centre of mass",
        r"$\Delta_H$ [mm]",
        lambda r: 1000.0 * _number(r, "delta_h"),
    ),
    "fig11_impulse": _SpeedSeries(
        "Fig. 11 - impact impulse", "impulse norm [N s]", lambda r: _number(r, "impulse_norm")
    ),
}


def make_figures(
    rows: Sequence[Mapping[str, Any]],
    gaits: Mapping[str, Any] | None,
    out_dir: str | os.PathLike,
    formats: Sequence[str] = ("png", "svg"),
) -> dict[str, list[Path]]:
    """Draw the figures of the seed's section V and write them to ``out_dir``.

    Every figure of :data:`FIGURES` is written, also when it has no data (it then says so).
    Over-speed figures (4-8, 10, 11) plot the main-range rows that are ``status == "ok"`` and
    ``feasible`` as filled markers joined by a line, probe rows (outside the main range) as open
    markers, and every other row (failed, or a gait that violates its constraints) as an ``x``
    marker on the bottom axis at its speed. The x axis is the requested speed [m/s].

    Args:
        rows: Study rows (see :mod:`bipedknee.study.runner`): ``robot``, ``speed``, ``status``, ``probe``,
            ``feasible`` and the plotted quantities; missing numbers may be NaN or None.
        gaits: Robot name -> its gait at (or nearest to) 1 m/s, for Fig. 9 and the knee-centre
            figure; robots may be missing. Gait-like objects need ``samples.t``, ``samples.q``,
            ``samples.torque``, ``samples.actuated_velocity``, ``options["motor"]`` and ``speed``
            (plus ``robot`` and ``robot_parameters`` for the knee centre).
        out_dir: Folder of the figure files (created if needed).
        formats: File formats, e.g. ``("png", "svg")``.

    Returns:
        Figure name (the keys of :data:`FIGURES`) -> the files written, in the order of
        ``formats``.

    Raises:
        ImportError: matplotlib is not installed (``pip install bipedknee[plots]``).
        InvalidInput: A format that matplotlib cannot write, or a row without robot or speed.
    """
    mpl = _matplotlib()
    formats = _check_formats(formats, mpl)
    _check_rows(rows)
    gaits = dict(gaits or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {}
    for name in FIGURES:
        fig = agg_figure(mpl)
        if name in _SERIES:
            _draw_speed_series(fig, rows, _SERIES[name])
        elif name == "fig09_knee_torque_velocity":
            _draw_torque_velocity(fig, gaits)
        else:
            _draw_knee_icr(fig, gaits)
        written[name] = [_save(fig, out / f"{name}.{fmt}", fmt) for fmt in formats]
    return written


# ------------------------------------------------------------------------------------- helpers
def _matplotlib() -> Any:
    """The matplotlib modules needed, imported on first use."""
    try:
        import matplotlib
        import matplotlib.backends.backend_agg
        import matplotlib.figure
    except ImportError as exc:
        raise ImportError(_INSTALL_HINT) from exc
    return matplotlib


def agg_figure(mpl: Any, size: tuple[float, float] = FIGSIZE) -> Any:
    """A figure of ``size`` [in] on the Agg canvas (no pyplot, no window), at :data:`DPI`."""
    fig = mpl.figure.Figure(figsize=size, dpi=DPI, layout="constrained")
    mpl.backends.backend_agg.FigureCanvasAgg(fig)
    return fig


class FigureFolder:
    """The figures of a report, each written as PNG and SVG into one folder (created).

    Attributes:
        mpl: matplotlib (:func:`_matplotlib`).
        folder: Where the files go.
        written: Figure name -> its files, in the order they were saved.

    Raises:
        ImportError: matplotlib is not installed (raised by the constructor).
    """

    def __init__(self, folder: Path) -> None:
        self.mpl = _matplotlib()
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.written: dict[str, list[Path]] = {}

    def figure(self, size: tuple[float, float] = FIGSIZE) -> Any:
        """A new figure of ``size`` [in] (:func:`agg_figure`)."""
        return agg_figure(self.mpl, size)

    def save(self, fig: Any, name: str) -> None:
        """Write ``fig`` as ``folder/name.png`` and ``folder/name.svg``."""
        self.written[name] = [_save(fig, self.folder / f"{name}.{f}", f) for f in ("png", "svg")]


def drawn_figures(draw: Callable[[], Any]) -> tuple[Any, str | None]:
    """``(figures, missing)``: what ``draw()`` wrote and None, or no figures and the report's
    note that matplotlib is not installed (``draw`` raised ImportError)."""
    from .report import PLOTS_EXTRA

    try:
        return draw(), None
    except ImportError:
        return {}, f"No figures: matplotlib is not installed ({PLOTS_EXTRA})."


def _check_formats(formats: Sequence[str], mpl: Any) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = (formats,)
    supported = mpl.backends.backend_agg.FigureCanvasAgg.get_supported_filetypes()
    for fmt in formats:
        if fmt not in supported:
            raise InvalidInput("formats", fmt, f"one of {', '.join(sorted(supported))}")
    return tuple(formats)


def _check_rows(rows: Sequence[Mapping[str, Any]]) -> None:
    for i, row in enumerate(rows):
        if "robot" not in row or "speed" not in row:
            raise InvalidInput(f"rows[{i}]", row, "a mapping with 'robot' and 'speed'")


def _is_good(row: Mapping[str, Any]) -> bool:
    """Whether a row holds a gait that satisfies its constraints."""
    return row.get("status") == "ok" and bool(row.get("feasible"))


def _robots(names: Iterable[str]) -> list[str]:
    """Robot names in drawing order: four-bar, revolute, then any other name sorted."""
    names = set(names)
    known = [r for r in ROBOT_STYLES if r in names]
    return known + sorted(names - set(known))


def _style(robot: str, index: int) -> dict[str, Any]:
    default = {"label": robot, "color": f"C{index + 2}", "linestyle": ":", "marker": "^"}
    return dict(ROBOT_STYLES.get(robot, default))


def _no_data(ax: Any, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def _save(fig: Any, path: Path, fmt: str) -> Path:
    """Write a figure atomically (rendered in memory, then :func:`atomic_write_bytes`)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=DPI)
    atomic_write_bytes(path, buffer.getvalue())
    return path


# ---------------------------------------------------------------------------- speed figures
def _draw_speed_series(fig: Any, rows: Sequence[Mapping[str, Any]], spec: _SpeedSeries) -> None:
    """One quantity over speed for every robot of the rows (Figs. 4-8, 10, 11)."""
    ax = fig.add_subplot()
    drawn = False
    for index, robot in enumerate(_robots(r["robot"] for r in rows)):
        style = _style(robot, index)
        mine = sorted((r for r in rows if r["robot"] == robot), key=lambda r: float(r["speed"]))
        for probe in (False, True):
            pts = [
                (float(r["speed"]), spec.value(r))
                for r in mine
                if _is_good(r) and bool(r.get("probe")) == probe
            ]
            pts = [(v, y) for v, y in pts if math.isfinite(y)]
            if not pts:
                continue
            v, y = np.array(pts).T
            if probe:
                ax.plot(
                    v,
                    y,
                    linestyle="none",
                    marker=style["marker"],
                    color=style["color"],
                    markerfacecolor="none",
                    label=f"{style['label']}, probe",
                )
            else:
                ax.plot(
                    v,
                    y,
                    linestyle=style["linestyle"],
                    marker=style["marker"],
                    markersize=4,
                    color=style["color"],
                    label=style["label"],
                )
            drawn = True
        failed = [float(r["speed"]) for r in mine if not _is_good(r)]
        if failed:
            ax.plot(
                failed,
                np.zeros(len(failed)),
                linestyle="none",
                marker="x",
                color=style["color"],
                transform=ax.get_xaxis_transform(),
                clip_on=False,
                label=f"{style['label']}, no feasible gait",
            )
    if spec.limit is not None and drawn:
        ax.axhline(spec.limit, color="0.3", linewidth=0.8, linestyle="-.", label=spec.limit_label)
    if not drawn:
        _no_data(ax, "no feasible gait")
    ax.set_xlabel("walking speed [m/s]")
    ax.set_ylabel(spec.ylabel)
    ax.set_title(spec.title)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")


# ------------------------------------------------------------------------ torque / velocity
def _motor(gait: Any) -> tuple[float, float]:
    """(stall torque [N m], no-load speed [rad/s]) of a gait's motor template."""
    from ..gait.options import MotorTemplate

    motor = getattr(gait, "options", {}).get("motor", MotorTemplate())
    if isinstance(motor, Mapping):
        return float(motor["stall_torque"]), float(motor["no_load_speed"])
    return float(motor.stall_torque), float(motor.no_load_speed)


def _draw_torque_velocity(fig: Any, gaits: Mapping[str, Any]) -> None:
    """Stance-knee torque against actuated velocity over the step, with the template (Fig. 9)."""
    ax = fig.add_subplot()
    templates = []
    for index, robot in enumerate(_robots(gaits)):
        gait, style = gaits[robot], _style(robot, index)
        w = np.asarray(gait.samples.actuated_velocity, dtype=float)[:, 0]
        torque = np.asarray(gait.samples.torque, dtype=float)[:, 0]
        ax.plot(
            w,
            torque,
            color=style["color"],
            linestyle=style["linestyle"],
            label=f"{style['label']} ({float(gait.speed):.2f} m/s)",
        )
        ax.plot(w[:1], torque[:1], marker=style["marker"], color=style["color"], linestyle="none")
        if _motor(gait) not in templates:
            templates.append(_motor(gait))
    for stall, no_load in templates:
        ax.plot(
            [-no_load, 0.0, no_load, 0.0, -no_load],
            [0.0, stall, 0.0, -stall, 0.0],
            color="0.35",
            linewidth=1.0,
            label=rf"template $|\Gamma| \leq {stall:g}\,(1 - |\omega| / {no_load:g})$",
        )
    if not gaits:
        _no_data(ax, "no gait at 1 m/s")
    else:
        ax.legend(fontsize="small", loc="upper right")
    ax.axhline(0.0, color="0.7", linewidth=0.6)
    ax.axvline(0.0, color="0.7", linewidth=0.6)
    ax.set_xlabel(r"stance-knee actuated joint velocity $\omega_1$ [rad/s]")
    ax.set_ylabel(r"stance-knee torque $\Gamma_1$ [N m]")
    ax.set_title("Fig. 9 - stance-knee torque and motor template, step at 1 m/s")
    ax.grid(True, alpha=0.3)


# ----------------------------------------------------------------------------- knee centre
def knee_icr(gait: Any, biped: Any = None, max_samples: int = 81) -> dict[str, np.ndarray] | None:
    """Instantaneous centre of the stance knee over a step, in the shin frame.

    Args:
        gait: A gait (``robot``, ``robot_parameters``, ``samples.t``, ``samples.q``).
        biped: Its biped (loaded from the gait's robot and parameters by default).
        max_samples: Largest number of samples evaluated (evenly spread over the step).

    Returns:
        ``None`` for a robot without closed loops (its centre is the knee axis, (0, 0)); otherwise
        ``{"t": (n,) [s], "icr": (n, 2) [m], "pivots": {frame: (n, 2) [m]}}``: the centre and the
        four-bar pivots as (x forward, z along the shin) relative to the knee point K_s.
        Samples where the centre cannot be computed (a singular mechanism) are left out.
    """
    import pinocchio as pin

    from ..model.fourbar import instantaneous_center

    if biped is None:
        biped = _gait_biped(gait)
    if not biped.is_closed_loop:
        return None
    t = np.asarray(gait.samples.t, dtype=float)
    q = np.asarray(gait.samples.q, dtype=float)
    picks = np.unique(np.linspace(0, len(t) - 1, min(len(t), max_samples)).round().astype(int))
    bars = [c.four_bar for c in biped.description.closures if c.frame1.startswith("left_")]
    names = [bars[0][k] for k in ("shin_back", "shin_front", "thigh_b", "thigh_d")] if bars else []
    data = biped.model.createData()
    knee_id = biped.frame_id("left_knee_point")
    times, icr, pivots = [], [], {n: [] for n in names}
    for i in picks:
        try:
            _, rel = instantaneous_center(biped, q[i], side="left")
            x = biped.state(q[i]).x
        except BipedKneeError:
            continue
        if not np.all(np.isfinite(rel)):
            continue
        pin.framesForwardKinematics(biped.model, data, x)
        knee = data.oMf[knee_id]
        for n in names:
            p = knee.rotation.T @ (data.oMf[biped.frame_id(n)].translation - knee.translation)
            pivots[n].append(p[[0, 2]])
        times.append(t[i])
        icr.append(rel)
    return {
        "t": np.array(times),
        "icr": np.array(icr).reshape(-1, 2),
        "pivots": {n: np.array(v).reshape(-1, 2) for n, v in pivots.items()},
    }


def _gait_biped(gait: Any, robot: str | None = None) -> Any:
    """The biped of a gait, from its record (a built-in name or URDF text, never a path)."""
    from ..gait.result import Gait

    if isinstance(gait, Gait):
        return gait.load_robot()
    from ..exceptions import InvalidInput
    from ..model.biped import load_biped
    from ..model.description import ROBOT_FILES

    name = getattr(gait, "robot", robot)
    if name not in ROBOT_FILES:
        raise InvalidInput("gait.robot", name, f"a built-in robot ({', '.join(ROBOT_FILES)})")
    return load_biped(name, **dict(getattr(gait, "robot_parameters", {}) or {}))


def _draw_knee_icr(fig: Any, gaits: Mapping[str, Any]) -> None:
    """The stance knee's centre of rotation in the shin frame over the step."""
    ax = fig.add_subplot()
    drawn = moving = False
    for index, robot in enumerate(_robots(gaits)):
        gait, style = gaits[robot], _style(robot, index)
        path = knee_icr(gait, _gait_biped(gait, robot))
        if path is None:
            ax.plot(
                [0.0],
                [0.0],
                marker="P",
                markersize=10,
                color=style["color"],
                linestyle="none",
                label=f"{style['label']}: fixed axis at the knee point",
            )
            drawn = True
            continue
        if not len(path["t"]):
            continue
        _draw_four_bar(ax, path)
        mm = 1000.0 * path["icr"]
        ax.plot(mm[:, 0], mm[:, 1], color=style["color"], linewidth=0.8)
        points = ax.scatter(
            mm[:, 0],
            mm[:, 1],
            c=path["t"],
            cmap="viridis",
            s=14,
            zorder=3,
            label=f"{style['label']}: centre ({float(gait.speed):.2f} m/s)",
        )
        fig.colorbar(points, ax=ax, label="time since impact [s]")
        zoom = ax.inset_axes([0.64, 0.56, 0.33, 0.33])
        zoom.plot(mm[:, 0], mm[:, 1], color=style["color"], linewidth=0.8)
        zoom.scatter(mm[:, 0], mm[:, 1], c=path["t"], cmap="viridis", s=8)
        zoom.set_title("centre, zoomed [mm]", fontsize="x-small")
        zoom.tick_params(labelsize="x-small")
        drawn = moving = True
    if not drawn:
        _no_data(ax, "no gait at 1 m/s")
    else:
        if not moving:  # only fixed axes: show the size of a knee around them
            ax.set_xlim(-30.0, 30.0)
            ax.set_ylim(-30.0, 30.0)
        ax.set_aspect("equal", adjustable="datalim")
        fig.legend(loc="outside lower center", ncols=2, fontsize="small")
    ax.set_xlabel("x in the shin frame, forward [mm]")
    ax.set_ylabel("z in the shin frame, along the shin [mm]")
    ax.set_title("Instantaneous centre of the stance knee, step at 1 m/s")
    ax.grid(True, alpha=0.3)


def _draw_four_bar(ax: Any, path: Mapping[str, Any]) -> None:
    """Pivots of the four-bar in the shin frame: bars at the first sample, thigh-pivot paths."""
    pivots = {n: 1000.0 * p for n, p in path["pivots"].items()}
    if len(pivots) != 4:
        return
    shin_b, shin_d, thigh_b, thigh_d = pivots.values()
    for lower, upper in ((shin_b, thigh_b), (shin_d, thigh_d)):
        ax.plot([lower[0, 0], upper[0, 0]], [lower[0, 1], upper[0, 1]], color="0.55", linewidth=2)
    ax.plot([shin_b[0, 0], shin_d[0, 0]], [shin_b[0, 1], shin_d[0, 1]], color="0.3", linewidth=1)
    ax.plot([thigh_b[0, 0], thigh_d[0, 0]], [thigh_b[0, 1], thigh_d[0, 1]], color="0.3", lw=1)
    for moving in (thigh_b, thigh_d):
        ax.plot(moving[:, 0], moving[:, 1], color="0.55", linewidth=0.8, linestyle=":")
    shin = np.vstack([shin_b[:1], shin_d[:1]])
    thigh = np.vstack([thigh_b[:1], thigh_d[:1]])
    ax.plot(shin[:, 0], shin[:, 1], "ks", markersize=5, label="shin pivots")
    ax.plot(
        thigh[:, 0],
        thigh[:, 1],
        "k^",
        markersize=5,
        markerfacecolor="none",
        label="thigh pivots (at impact; dotted: over the step)",
    )
