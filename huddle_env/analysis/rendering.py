"""Frames of a :class:`~huddle_env.sim.simulation.Simulation` (article Fig. 6 style).

Penguins as discs coloured by their wind-chill temperature over the wind-speed
field. ``render_frame`` is pure numpy (fast, no figure objects, usable at
every env step); ``save_snapshot_strip`` uses matplotlib for publication
figures. The physics never imports this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn
    from matplotlib.figure import Figure

#: colour scale of penguin wind chill, °C (blue = cold, red = warm)
T_WC_RANGE = (-45.0, 25.0)
#: colour scale of wind speed, m/s
WIND_RANGE = (0.0, 10.0)


def _lut(name: str, n: int = 256) -> np.ndarray:
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0.0, 1.0, n))[:, :3] * 255).astype(np.uint8)


_LUTS: dict[str, np.ndarray] = {}


def lut(name: str) -> np.ndarray:
    if name not in _LUTS:
        _LUTS[name] = _lut(name)
    return _LUTS[name]


def render_frame(wind_speed: np.ndarray, positions: np.ndarray, t_wc: np.ndarray, spacing: float,
                 body_radius: float, pixels_per_metre: float = 8.0) -> np.ndarray:
    """An RGB frame (H, W, 3) uint8: wind speed (grey) with penguins coloured by T_wc (coolwarm).

    Image rows run north → south (y up on screen), columns west → east.

    :param wind_speed: (nx, ny) cell-centred wind speed, m/s.
    :param positions: (N, 2) m.
    :param t_wc: (N,) °C.
    :param spacing: grid spacing, m.
    :param body_radius: m (discs drawn at this radius, at least 1.5 px).
    :param pixels_per_metre: resolution.
    """
    nx, ny = wind_speed.shape
    lx, ly = nx * spacing, ny * spacing
    w, h = max(1, int(round(lx * pixels_per_metre))), max(1, int(round(ly * pixels_per_metre)))
    # background: nearest-cell lookup of the wind speed
    ci = np.minimum((np.arange(w) + 0.5) / pixels_per_metre / spacing, nx - 1).astype(int)
    cj = np.minimum((ly - (np.arange(h) + 0.5) / pixels_per_metre) / spacing, ny - 1).astype(int)
    s = np.clip((wind_speed[ci[None, :], cj[:, None]] - WIND_RANGE[0]) / (WIND_RANGE[1] - WIND_RANGE[0]), 0, 1)
    frame = lut("Greys_r")[(s * 200 + 30).astype(int)].copy()
    # penguins
    colours = lut("coolwarm")[np.clip(((t_wc - T_WC_RANGE[0]) / (T_WC_RANGE[1] - T_WC_RANGE[0]) * 255), 0, 255).astype(int)]
    rad = max(1.5, body_radius * pixels_per_metre)
    r_int = int(np.ceil(rad))
    oy, ox = np.mgrid[-r_int:r_int + 1, -r_int:r_int + 1]
    disc = (ox**2 + oy**2) <= rad**2
    ox, oy = ox[disc], oy[disc]
    px = np.round(positions[:, 0] * pixels_per_metre).astype(int)
    py = np.round((ly - positions[:, 1]) * pixels_per_metre).astype(int)
    for k in range(len(px)):
        xs, ys = px[k] + ox, py[k] + oy
        ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
        frame[ys[ok], xs[ok]] = colours[k]
    return frame


def _wind_arrow(ax, wind_direction: Sequence[float] = (1.0, 0.0)) -> None:
    """A labelled arrow in the panel's upper-left corner pointing where the wind blows."""
    w = np.asarray(wind_direction, dtype=float)
    w = w / (np.hypot(*w) or 1.0)
    ax.annotate("", xy=(0.06 + 0.12 * w[0], 0.88 + 0.12 * w[1]), xytext=(0.06, 0.88), xycoords="axes fraction",
                arrowprops=dict(arrowstyle="->", color="tab:orange", lw=1.5))
    ax.text(0.06 + 0.12 * max(w[0], 0.0) + 0.02, 0.86, "wind", transform=ax.transAxes, fontsize=7,
            color="tab:orange", va="center")


def _panel_row(path: str | Path, n: int, panel_size: tuple[float, float]) -> tuple[Any, Figure, np.ndarray, Path]:
    """(pyplot, figure, axes (1, n), path) for a row of ``n`` panels, the folder of ``path`` made."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, n, figsize=(panel_size[0] * n, panel_size[1]), squeeze=False,
                             constrained_layout=True)
    return plt, fig, axes, path


def _finish_panel(ax, time_s: float, crop, wind_direction: Sequence[float]) -> None:
    """A field panel's window (``crop`` or as drawn), equal axes in metres, its time and a wind arrow."""
    if crop is not None:
        ax.set_xlim(crop[0], crop[1])
        ax.set_ylim(crop[2], crop[3])
    ax.set_aspect("equal")
    ax.set_title(f"t = {time_s / 60:.0f} min", fontsize=9)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.tick_params(labelsize=7)
    _wind_arrow(ax, wind_direction)


def _save(plt, fig: Figure, path: Path, title: str) -> Path:
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def save_snapshot_strip(path: str | Path, snapshots: Sequence[dict], spacing: float, body_radius: float,
                        crop: tuple[float, float, float, float] | None = None, title: str = "",
                        wind_direction: Sequence[float] = (1.0, 0.0)) -> Path:
    """Save a row of panels (article Fig. 6): each snapshot a dict with time_s, wind_speed, positions, t_wc.

    Axes in metres, a wind arrow in every panel.

    :param crop: (x0, x1, y0, y1) window in m, or None for the whole domain.
    :param wind_direction: direction the wind blows toward (2-vector); default (1, 0), from the west.
    """
    plt, fig, axes, path = _panel_row(path, len(snapshots), (3.2, 2.8))
    for ax, snap in zip(axes[0], snapshots):
        ws = snap["wind_speed"]
        nx, ny = ws.shape
        im = ax.imshow(ws.T, origin="lower", extent=(0, nx * spacing, 0, ny * spacing), cmap="Greys_r",
                       vmin=WIND_RANGE[0], vmax=WIND_RANGE[1])
        sc = ax.scatter(snap["positions"][:, 0], snap["positions"][:, 1], c=snap["t_wc"], cmap="coolwarm",
                        vmin=T_WC_RANGE[0], vmax=T_WC_RANGE[1], s=4, linewidths=0)
        _finish_panel(ax, snap["time_s"], crop, wind_direction)
    axes[0, 0].set_ylabel("y (m)", fontsize=7)
    fig.colorbar(im, ax=axes[0, -1], label="wind speed (m/s)", shrink=0.8)
    fig.colorbar(sc, ax=axes[0, -1], label="T_wc (°C)", shrink=0.8)
    return _save(plt, fig, path, title)


#: colours of the position classes of :func:`huddle_env.analysis.classify_positions` (interior, windward,
#: leeward, side) and of birds outside the largest huddle
CLASS_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange")
OUTSIDE_COLOUR = "0.6"


def save_class_map(path: str | Path, panels: Sequence[dict], crop: tuple[float, float, float, float] | None = None,
                   title: str = "", wind_direction: Sequence[float] = (1.0, 0.0)) -> Path:
    """Save a row of class maps (article Fig. 8): birds coloured by position class, the huddle's hull outlined.

    :param panels: dicts with ``time_s``, ``positions`` (N, 2) m, ``members`` (indices of the largest huddle),
        ``codes`` (int codes of the members, :func:`huddle_env.analysis.classify_positions`) and ``hull``
        ((k, 2) m, the hull's vertices in order, or None).
    :param crop: (x0, x1, y0, y1) window in m, or None to fit the birds.
    """
    from huddle_env.analysis import CLASS_NAMES

    plt, fig, axes, path = _panel_row(path, len(panels), (3.0, 3.0))
    for ax, p in zip(axes[0], panels):
        pos = np.asarray(p["positions"], dtype=float)
        outside = np.ones(len(pos), dtype=bool)
        outside[np.asarray(p["members"], dtype=np.int64)] = False
        ax.scatter(pos[outside, 0], pos[outside, 1], s=5, c=OUTSIDE_COLOUR, linewidths=0)
        mem = np.asarray(p["members"], dtype=np.int64)
        codes = np.asarray(p["codes"])
        for code, (name, colour) in enumerate(zip(CLASS_NAMES, CLASS_COLOURS)):
            sel = mem[codes == code]
            ax.scatter(pos[sel, 0], pos[sel, 1], s=7, c=colour, linewidths=0, label=name)
        if p.get("hull") is not None and len(p["hull"]) > 2:
            h = np.vstack([p["hull"], p["hull"][:1]])
            ax.plot(h[:, 0], h[:, 1], "k-", lw=0.8)
        _finish_panel(ax, p["time_s"], crop, wind_direction)
    axes[0, 0].set_ylabel("y (m)", fontsize=7)
    axes[0, -1].legend(fontsize=6, loc="lower right", markerscale=1.5)
    return _save(plt, fig, path, title)
