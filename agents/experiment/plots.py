"""The experiment's figures: learning curves, outcomes per condition, final snapshots. Functions taking ``p`` read an
:class:`agents.experiment.protocol.Protocol` (its folders and config), not imported here: the protocol imports
this module."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.config import resampling_unit
from agents.stats import bootstrap_ci, unit_means


def pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_learning_curves(p: Any, path: Path) -> None:
    """Mean episode return per bird against timesteps: mean over seeds, band = pointwise 95 % bootstrap."""
    from agents.train import read_curve

    plt = pyplot()
    kinds = p.train_runs()
    fig, axes = plt.subplots(1, max(1, len(kinds)), figsize=(4.2 * max(1, len(kinds)), 3.2), squeeze=False,
                             constrained_layout=True)
    for ax, (kind, seeds) in zip(axes[0], kinds.items()):
        curves = []
        for s in seeds:
            f = p.run_dir(kind, s) / "learning_curve.csv"
            if f.exists():
                rs = [r for r in read_curve(f) if r["episodes"] > 0 and math.isfinite(r["mean_episode_reward"])]
                if rs:
                    curves.append((np.array([r["timesteps"] for r in rs]), np.array([r["mean_episode_reward"] for r in rs])))
        if not curves:
            continue
        grid = np.unique(np.concatenate([c[0] for c in curves]))
        ys = np.array([np.interp(grid, t, y) for t, y in curves])
        for t, y in curves:
            ax.plot(t, y, lw=0.6, alpha=0.4, color="C0")
        bands = np.array([bootstrap_ci(ys[:, j], n_boot=1000) for j in range(grid.size)])
        ax.plot(grid, bands[:, 0], "o-", ms=2, color="C0", lw=1.5, label=f"mean of {len(curves)} seeds")
        ax.fill_between(grid, bands[:, 1], bands[:, 2], color="C0", alpha=0.25, label="95 % bootstrap band")
        ax.set_title(kind, fontsize=9)
        ax.set_xlabel("timesteps (agent-steps)")
        ax.set_ylabel("episode return per bird")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_outcomes(rows: list[dict[str, Any]], conditions: list[str], path: Path) -> None:
    """Per-unit values (dots) and their mean with its 95 % interval (bar) per condition."""
    plt = pyplot()
    keys = [("heat_loss_w", "heat loss per bird (W)"), ("tnz_last_window", "TNZ, last window"),
            ("walking_speed_p90", "walking speed (m/s, 90th pct)"), ("boundary_share", "near a limit (share)"),
            ("deviant_minus_resident_w", "bird 0 − others (W)")]
    conds = [c for c in conditions if any(r["condition"] == c for r in rows)]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.3 * len(keys), 3.4), constrained_layout=True)
    for ax, (k, lab) in zip(axes, keys):
        for i, c in enumerate(conds):
            rs = [r for r in rows if r["condition"] == c]
            vals = np.array(list(unit_means(rs, k, unit=resampling_unit(rs)).values()))
            ax.plot(np.full(vals.size, i) + np.linspace(-0.15, 0.15, vals.size), vals, "o", ms=3, alpha=0.6,
                    color=f"C{i}")
            est, lo, hi = bootstrap_ci(vals)
            if math.isfinite(est):
                ax.errorbar([i + 0.3], [est], yerr=[[est - lo], [hi - est]], fmt="s", ms=4, color="k", capsize=2)
        ax.set_xticks(range(len(conds)))
        ax.set_xticklabels(conds, rotation=60, ha="right", fontsize=7)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _first_per_condition(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    firsts: dict[str, dict[str, Any]] = {}
    for r in rows:
        firsts.setdefault(r["condition"], r)
    return firsts


def _episode_arrays(p: Any, r: dict[str, Any]) -> Any:
    return np.load(p.out / "episodes" / "test" / r["field"] / f"{r['condition']}_t{r['train_seed']}_e{r['eval_seed']}.npz")


def _grid(plt: Any, n: int, w: float, h: float) -> tuple[Any, Any]:
    ncol = min(4, n)
    nrow = int(math.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol, h * nrow), squeeze=False, constrained_layout=True)
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    return fig, axes


def plot_snapshots(p: Any, rows: list[dict[str, Any]], path: Path) -> None:
    """End state of each condition (its first unit, first test start; rows of one test field): birds by T_wc
    over the wind speed, the field the birds stand in (open ice: without the fringe band)."""
    plt = pyplot()
    from huddle_env.analysis.rendering import T_WC_RANGE, WIND_RANGE

    firsts = _first_per_condition(rows)
    if not firsts:
        return
    fig, axes = _grid(plt, len(firsts), 3.6, 2.3)
    for ax, (c, r) in zip(axes.ravel(), firsts.items()):
        a = _episode_arrays(p, r)
        lx, ly, dx = a["extent"]
        fl = float(a["field_length"]) if "field_length" in a else lx
        nfx = int(round(fl / dx))
        im = ax.imshow(a["wind_speed"][:nfx].T, origin="lower", extent=(0, nfx * dx, 0, ly), cmap="Greys_r",
                       vmin=WIND_RANGE[0], vmax=WIND_RANGE[1])
        pos = a["positions"][-1]
        sc = ax.scatter(pos[:, 0], pos[:, 1], c=a["t_wc"], cmap="coolwarm", vmin=T_WC_RANGE[0], vmax=T_WC_RANGE[1],
                        s=5, linewidths=0)
        ax.scatter(pos[:1, 0], pos[:1, 1], s=30, facecolors="none", edgecolors="lime", linewidths=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{c} (t{r['train_seed']}, e{r['eval_seed']}, {a['times'][-1] / 60:.0f} min)", fontsize=8)
        ax.set_xlabel("x (m), wind →", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.6, label="wind speed (m/s)")
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.6, label="bird's wind chill T_wc (°C)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_spacetime(p: Any, rows: list[dict[str, Any]], last_window: float, path: Path) -> None:
    """The along-wind space–time field of each condition (first unit, first test start; rows of one test field)
    over the last window: the birds' speed along the wind inside the huddle against their along-wind offset
    from its centroid (``huddle_env.analysis.along_wind_speed_field``); a travelling wave is a tilted stripe."""
    plt = pyplot()
    from huddle_env import analysis as metrics

    firsts = _first_per_condition(rows)
    if not firsts:
        return
    fig, axes = _grid(plt, len(firsts), 3.4, 2.6)
    im = None
    for ax, (c, r) in zip(axes.ravel(), firsts.items()):
        a = _episode_arrays(p, r)
        t, x = a["times"], a["positions"]
        sel = t >= t[-1] - last_window - 1e-9
        classes, cen = metrics.class_history(x[sel])
        ax.set_title(f"{c} (t{r['train_seed']}, e{r['eval_seed']})", fontsize=8)
        ax.set_xlabel("offset along the wind from the centroid (m)", fontsize=7)
        ax.set_ylabel("time (min)", fontsize=7)
        ax.tick_params(labelsize=6)
        if sel.sum() < 3 or not np.isfinite(cen).all():
            ax.text(0.5, 0.5, "no huddle", ha="center", va="center", transform=ax.transAxes, fontsize=8)
            continue
        mid, xi, f = metrics.along_wind_speed_field(x[sel], t[sel], classes, cen)
        im = ax.pcolormesh(xi, mid / 60.0, 1e3 * f, cmap="RdBu_r", vmin=-20, vmax=20, shading="nearest")
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.6, label="speed along the wind (mm/s)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
