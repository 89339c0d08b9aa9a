"""Roll out the scene's built-in rule through the PettingZoo env and write what happened.

Every bird follows the simulation's rule, re-evaluated every coupling step (``step_arrays(...,
follow_rule=...)``): the article's b(T_wc) ê and, with the default ``relocation_drive`` > 0, cold edge
birds relocating round the huddle (``huddle_env.colony.relocation``); ``--set relocation_drive=0`` gives the
article's rule alone.

    huddle-rollout                                   # the paper scene, 200 penguins, 2 h, default numerics (Δ = 0.25 m)
    huddle-rollout --numerics fast                   # the same on Δ = 0.5 m: faster, 4 TNZ points off over 2 h
    huddle-rollout --full                            # the article's stepping (numerics "accurate": limited wind, heat every step)
    huddle-rollout --numerics reference --minutes 5  # the fully coupled reference
    huddle-rollout --penguins 200 --minutes 120 --seed 0 --out runs/paper200

(``python -m baselines.rollout`` from the repository root is the same job.)
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from huddle_env.analysis import formation_time
from huddle_env.envs.episode import EpisodeError, run_episode
from huddle_env.huddle_v0 import parallel_env
from huddle_env.scene import NUMERICS_PRESETS
from huddle_env.tools.cli import (
    SET_FORMAT,
    Parser,
    add_threads_argument,
    apply_threads,
    fail,
    json_ready,
    non_negative_int,
    parse_set,
    prog_name,
    write_json,
)

EPILOG = """\
run time:
  The default (numerics "default", grid 0.25 m, within the grid-convergence targets of 0.125 m
  over the 2 h: benchmarks/results/convergence_2h.md) simulates the 2 h in well under a minute on
  one core (benchmarks/results/two_hour.md); --numerics fast (0.5 m) in about half that. --full
  runs the article's stepping on the same grid (numerics "accurate": limited wind advection, the
  air temperature every 0.5 s coupling step): the 2 h take tens of minutes; try --full --minutes 5
  first.

output (--out, default runs/rollout_<scene>_<N>_s<seed>/):
  metrics.csv, metrics.json  huddle metrics every --record-every s (one row per record, t = 0 first)
  summary.json               the last record plus the run's facts (scene, n_penguins, seed, grid_spacing_m,
                             minutes, wall_time_s, time_to_form_s, mean_reward_per_step) and every scene
                             parameter (scene_parameters); strict JSON: a value that is not defined
                             (no huddle yet, never formed, an infinite parameter) is null, counts are integers
  snapshots.png              the whole domain at 0, 1/4, 1/2, 3/4 and the end of the run (article Fig. 6)
  snapshots_zoom.png         the same five panels, cropped to the final huddle
  rollout.gif                with --gif: the wind speed and the birds, about 60 frames
"""

SUMMARY_KEYS = [
    ("time_s", "simulated time (s)"),
    ("n_huddles", "huddles"),
    ("fraction_in_largest", "fraction in largest huddle"),
    ("tnz_fraction", "fraction in TNZ"),
    ("largest_density_per_m2", "density (birds/m², hull)"),
    ("largest_area_m2", "hull area (m²)"),
    ("largest_ellipse_major_m", "ellipse major axis (m)"),
    ("largest_ellipse_minor_m", "ellipse minor axis (m)"),
    ("largest_ellipse_area_m2", "ellipse area (m²)"),
    ("largest_aspect_ratio", "aspect ratio"),
    ("interior_t_exp", "interior T_exp (°C)"),
    ("windward_t_wc", "windward T_wc (°C)"),
    ("leeward_t_wc", "leeward T_wc (°C)"),
    ("windward_heat_loss_w", "windward heat loss (W)"),
    ("leeward_heat_loss_w", "leeward heat loss (W)"),
    ("mean_heat_loss_w", "mean heat loss (W)"),
]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = Parser(prog=prog_name("python -m baselines.rollout"), description=__doc__.split("\n\n")[0],
                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    ap.add_argument("--full", action="store_true",
                    help="the paper scene: 200 penguins, 120 min, on the article's grid (numerics 'accurate')")
    ap.add_argument("--numerics", default=None, choices=list(NUMERICS_PRESETS),
                    help="numerical preset (default: default; benchmarks/results/convergence_2h.md)")
    ap.add_argument("--scene", default="paper", choices=["paper", "training", "open_ice"], help="scene preset (default paper)")
    ap.add_argument("--penguins", type=int, default=None, help="number of penguins (default 200; training 30)")
    ap.add_argument("--minutes", type=float, default=None, help="simulated minutes (default 120)")
    ap.add_argument("--grid", type=float, default=None, help="grid spacing, m (default: the numerics preset's)")
    ap.add_argument("--seed", type=non_negative_int, default=0, help="seed of the run (integer >= 0)")
    ap.add_argument("--decision-interval", type=float, default=5.0, help="s between actions")
    ap.add_argument("--record-every", type=float, default=60.0, help="s between recorded metrics")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/rollout_<scene>_<N>_s<seed>)")
    ap.add_argument("--gif", action="store_true", help="also write an animated GIF (needs pillow)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help=f"override any scene field: {SET_FORMAT}")
    add_threads_argument(ap)
    args = ap.parse_args(argv)
    if args.full:
        args.scene = "paper"
        args.penguins = 200 if args.penguins is None else args.penguins
        args.numerics = "accurate" if args.numerics is None else args.numerics
    if args.penguins is None:
        args.penguins = 200 if args.scene == "paper" else 30
    args.minutes_given = args.minutes is not None
    if args.minutes is None:
        args.minutes = 120.0
    for name, val, ok in (("--penguins", args.penguins, args.penguins >= 1),
                          ("--minutes", args.minutes, math.isfinite(args.minutes) and args.minutes > 0),
                          ("--decision-interval", args.decision_interval,
                           math.isfinite(args.decision_interval) and args.decision_interval > 0),
                          ("--record-every", args.record_every,
                           math.isfinite(args.record_every) and args.record_every > 0)):
        if not ok:
            ap.error(f"{name} must be positive; got {val}")
    if args.out is None:
        args.out = Path("runs") / f"rollout_{args.scene}_{args.penguins}_s{args.seed}"
    args.prog = ap.prog
    return args


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    prog = args.prog
    apply_threads(args, prog)
    overrides = parse_set(args.set, prog)
    if "n_penguins" in overrides:  # --set n_penguins=… is --penguins
        args.penguins = overrides.pop("n_penguins")
        if isinstance(args.penguins, bool) or not isinstance(args.penguins, int) or args.penguins < 1:
            fail(prog, f"n_penguins must be an integer >= 1; got {args.penguins!r}")
    for key in ("decision_interval", "scene", "render_mode", "max_cycles", "walking_cost"):
        if key in overrides:
            fail(prog, f"--set {key}=… is not a scene field; use the command-line option")
    if args.numerics is not None:
        overrides["numerics"] = args.numerics
    if args.grid is not None:
        overrides["grid_spacing"] = args.grid
    if "duration" in overrides:  # --set duration=… is --minutes, in s
        if args.minutes_given:
            fail(prog, "--set duration=… and --minutes both set the run's length; give one of them")
        d = overrides["duration"]
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            fail(prog, f"duration must be a finite time > 0 in s; got {d!r}")
        args.minutes = d / 60.0
    duration = args.minutes * 60.0
    overrides["duration"] = duration
    try:
        env = parallel_env(scene=args.scene, n_penguins=args.penguins, decision_interval=args.decision_interval,
                           render_mode=None, **overrides)
        t0 = time.perf_counter()
        obs0 = env.reset_arrays(seed=args.seed)  # places the birds: a region too small for them is bad input
    except ValueError as err:
        fail(prog, str(err))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        fail(prog, f"--out {str(out)!r} cannot be created: {err.strerror or err}")
    sim = env.sim
    snaps = []
    snap_times = [duration * k / 4 for k in range(5)]

    def snap():
        snaps.append({"time_s": sim.time, "positions": sim.positions.copy(), "t_wc": sim.t_wc.copy(),
                      "wind_speed": sim.wind_speed_field()})

    snap()
    frames = []
    bar = None
    if not args.no_progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=env.max_cycles, unit="step", desc=f"rule rollout N={args.penguins}", mininterval=0.5)

    def on_step(_step) -> None:
        if len(snaps) < len(snap_times) and sim.time >= snap_times[len(snaps)] - 1e-9:
            snap()
        if args.gif and (len(frames) == 0 or sim.time >= len(frames) * duration / 60):
            from huddle_env.analysis.rendering import render_frame

            frames.append(render_frame(sim.wind_speed_field(), sim.positions, sim.t_wc, sim.grid.spacing,
                                       env.scene.penguins.body_radius, pixels_per_metre=6))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(t_min=f"{sim.time / 60:.0f}", tnz=f"{sim.tnz_fraction():.2f}", refresh=False)

    n = env.scene.penguins.n_penguins
    idle = np.zeros((n, 2))  # placeholders: every bird follows the built-in rule (the rule with relocation)
    try:
        ep = run_episode(env, lambda obs: idle, args.seed, follow_rule=np.ones(n, dtype=bool),
                         record_every=args.record_every, record=lambda s: s.metrics(), on_step=on_step,
                         start_obs=obs0)
    except EpisodeError as err:  # the instability itself: run_job prints its one line (exit status 1)
        raise err.cause from None
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    rows, total_reward = ep.records, ep.reward
    cols = [k for k, v in rows[-1].items() if np.isscalar(v)]
    with open(out / "metrics.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([r.get(c, "") for c in cols])
    clean = [json_ready({k: v for k, v in r.items() if np.isscalar(v)}) for r in rows]
    write_json(out / "metrics.json", clean)
    formed = formation_time([r["time_s"] for r in rows], [r.get("fraction_in_largest", math.nan) for r in rows])
    formed = None if math.isnan(formed) else formed
    summary = dict(clean[-1])
    summary.update({"scene": env.scene.name, "n_penguins": args.penguins, "seed": args.seed,
                    "grid_spacing_m": env.scene.domain.grid_spacing, "minutes": args.minutes,
                    "wall_time_s": wall, "time_to_form_s": formed,
                    "mean_reward_per_step": float(total_reward.mean() / max(1, env.max_cycles)),
                    "scene_parameters": env.scene.as_dict()})
    write_json(out / "summary.json", summary)
    from huddle_env.analysis.rendering import save_snapshot_strip

    title = (f"rule rollout: N = {args.penguins}, T_a = {env.scene.air.air_temperature} °C, "
             f"U = {env.scene.air.wind_speed} m/s, seed {args.seed}")
    dx, rp = env.scene.domain.grid_spacing, env.scene.penguins.body_radius
    save_snapshot_strip(out / "snapshots.png", snaps, dx, rp, crop=None, title=title)
    # the same, zoomed on the final huddle (a window 4x its radius round its centroid)
    cx, cy = sim.positions.mean(axis=0)
    half = max(5.0, 2.0 * float(np.max(np.hypot(*(sim.positions - [cx, cy]).T))))
    lx, ly = env.scene.domain.length_x, env.scene.domain.length_y
    crop = (max(0.0, cx - half), min(lx, cx + half), max(0.0, cy - half), min(ly, cy + half))
    save_snapshot_strip(out / "snapshots_zoom.png", snaps, dx, rp, crop=crop, title=title + " (zoomed)")
    if args.gif and frames:
        try:
            from PIL import Image

            imgs = [Image.fromarray(f) for f in frames]
            imgs[0].save(out / "rollout.gif", save_all=True, append_images=imgs[1:], duration=100, loop=0)
        except ImportError:
            print("rollout: --gif needs pillow (pip install pillow); skipped", file=sys.stderr)
    print(f"\nrule rollout: {env.scene.name} scene, N = {args.penguins}, {args.minutes:g} min simulated, "
          f"grid {env.scene.domain.grid_spacing} m, seed {args.seed}, wall {wall:.1f} s")
    print("| metric | value |\n|---|---|")
    for key, label in SUMMARY_KEYS:
        v = summary.get(key)
        print(f"| {label} | {'n/a' if v is None else f'{v:.3g}'} |")
    print(f"| time until one huddle holds 90 % (s) | {'not reached' if formed is None else f'{formed:.0f}'} |")
    print(f"\nwrote {out}/metrics.csv, metrics.json, summary.json, snapshots.png, snapshots_zoom.png"
          + (", rollout.gif" if args.gif and frames else ""))
    env.close()
    return summary


def cli() -> int:
    """Console-script entry point (``huddle-rollout``): run :func:`main` on ``sys.argv``, exit status 0 (1, with one
    line, when the simulation became numerically unstable)."""
    from huddle_env.tools.cli import prog_name, run_job

    return run_job(prog_name("python -m baselines.rollout"), main)


if __name__ == "__main__":
    raise SystemExit(cli())
