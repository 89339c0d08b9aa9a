"""Training-scene numerics against a finer reference: what each shortcut saves and what it costs.

    python benchmarks/training_numerics.py                         # every configuration, seeds 0 1 2
    python benchmarks/training_numerics.py --configs fast training --seeds 0

Every configuration runs whole training episodes (``Scene.training``: 30 birds, 40 m × 20 m, 30 min,
decisions every 5 s through :class:`HuddleParallelEnv`'s array API) from the same seeds under two
policies:

* **rule** — the article's rule b(T_wc) ê from each bird's observation (``observations.article_rule_action``);
* **random** — uniform random drives in [−1, 1]², one sequence per seed, the same in every
  configuration (a moving policy: every scheduled wind refresh fires).

The **reference** of this comparison is ``numerics="accurate"`` on the training scene (Δ = 0.25 m, TVD-limited
wind, coupling 0.5 s, heat every step): the fully coupled ``"reference"`` (every field on 0.02 s) would take
~1 h per episode here. Outcomes per episode:

* **TNZ time** — the share of bird-decisions with T_wc inside the thermo-neutral zone, %;
* **heat loss per bird** — the metabolic heat lost over the episode per bird and second, W;
* **density** — the SPH density the birds perceive (observation 9), mean over birds and decisions, birds/m²;
  and the hull density of the largest huddle, mean of the samples every 60 s of the last 10 min (rule only:
  under random drives no huddle holds).

Errors are differences of the means over seeds against the reference's (the ± columns: seed-to-seed sd of
the configuration's own per-seed difference to the reference). Targets: |ΔTNZ time| ≤ 2 points,
|Δ heat loss per bird| ≤ 3 %, |Δ density| ≤ 5 %. Speed: CPU s of the episode (reset, spin-up and 360
decisions) in this process, one numba thread, configurations interleaved seed by seed; the speed-up is
the ratio of medians against ``fast`` in the same run.

**Skips**: the wind refreshes done and skipped per episode (mean over seeds), and, for the
configurations with ``wind_refresh_solid_tolerance`` > 0, at each skip of the χ test (a refresh the displacement
test alone would have done: some bird moved more than ``wind_refresh_tolerance``) the felt wind it leaves against a
forced refresh of a copy of the run at that moment (RMS and max over birds of the ring-mean wind
speed, m/s; worst over the skips) beside the felt wind a forced refresh changes when the bodies have
not moved at all (the wind's own variation from one refresh to the next: a refresh advances an
unsteady wake).

Writes ``benchmarks/results/training_numerics.md`` and ``.csv`` (``_runs.csv``: every episode). With
``--paper``: how often the χ skip fires on the paper scene (N = 200, 2 h, the rule) and what it changes there,
``training_numerics_paper.{md,csv}``.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from benchmarks._machine import machine  # noqa: E402
from benchmarks._models import FAST_GRID_FIT  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

REFERENCE = "accurate"
#: name -> (description, scene keywords of Scene.training)
CONFIGS: dict[str, tuple[str, dict]] = {
    "accurate": ("Δ 0.25 m, limited wind, coupling 0.5 s, heat every step (numerics='accurate'): the reference here",
                 {"numerics": "accurate"}),
    "fast": ("Δ 0.5 m hybrid, coupling 1 s, heat every 5 s, wind every 30 s with a 1.5 s settle (numerics='fast')",
             {"numerics": "fast"}),
    "fast_chi": ("fast, a refresh also skipped while χ changed ≤ 3 %", {"numerics": "fast", "wind_refresh_solid_tolerance": 0.03}),
    "fast_h10": ("fast, heat every 10 s", {"numerics": "fast", "heat_every": 10}),
    "fast_s075": ("fast, 0.75 s settle", {"numerics": "fast", "wind_settle_time": 0.75}),
    "fast_r60": ("fast, wind every 60 s", {"numerics": "fast", "wind_refresh_interval": 60.0}),
    "fast_h20_s05": ("fast, heat every 20 s, 0.5 s settle", {"numerics": "fast", "heat_every": 20, "wind_settle_time": 0.5}),
    "d1": ("fast on Δ = 1 m", {"numerics": "fast", "grid_spacing": 1.0}),
    "quick": ("numerics='quick' (Scene.training's default): fast with heat every 20 s, 0.5 s settle, χ skip 3 %",
                 {"numerics": "quick"}),
}
POLICIES = ("rule", "random")
N_PENGUINS = 30
DECISION = 5.0
TARGET_TNZ_PP, TARGET_HEAT, TARGET_DENSITY = 2.0, 0.03, 0.05


def felt_wind_after_refresh(sim, keep_solid: bool = False) -> np.ndarray:
    """The ring-mean wind speed at every bird after a refresh forced on a copy of ``sim`` now (m/s);
    ``keep_solid``: with the mask the wind last saw (the bodies as if they had not moved)."""
    c = copy.deepcopy(sim)
    if keep_solid:
        c._chi[...] = c.wind.solid
    c._refresh_wind()
    c._chi[...] = sim._chi
    c._update_exposure()
    return c.exposure_wind_speed


def episode(name: str, policy: str, seed: int, audit: bool) -> dict:
    from huddle_env import analysis as M
    from huddle_env.envs.observations import OBS_DENSITY, article_rule_action
    from huddle_env.envs.parallel import HuddleParallelEnv

    kw = CONFIGS[name][1]
    c0 = time.process_time()
    env = HuddleParallelEnv(scene="training", n_penguins=N_PENGUINS, decision_interval=DECISION, **{**FAST_GRID_FIT, **kw})
    obs = env.reset_arrays(seed=seed)
    sim, b = env.sim, env.scene.behaviour
    acts = np.random.default_rng(10_000 + seed).uniform(-1.0, 1.0, (env.max_cycles, N_PENGUINS, 2))
    tnz, dens, hull, misses = [], [], [], []
    energy = np.zeros(N_PENGUINS)
    t_audit = 0.0
    for k in range(env.max_cycles):
        act = article_rule_action(obs, b) if policy == "rule" else acts[k]
        skipped = sim.wind_refreshes_skipped
        obs, _, _, e, _ = env.step_arrays(act)
        energy += e
        tnz.append(np.mean((sim.t_wc >= b.lower_critical_temperature) & (sim.t_wc <= b.upper_critical_temperature)))
        dens.append(float(np.mean(obs[:, OBS_DENSITY])))
        if policy == "rule" and sim.time >= sim.scene.numerics.duration - 600.0 - 1e-9 and k % 12 == 11:
            h = M.find_huddles(sim.positions)
            hull.append(h[0]["density_per_m2"] if h else math.nan)
        if audit and sim.wind_refreshes_skipped > skipped and sim.scene.numerics.wind_refresh_solid_tolerance > 0:
            a0 = time.process_time()
            # a skip of the χ test: some bird moved past wind_refresh_tolerance (the displacement test alone refreshes)
            moved = float(np.max(np.abs(sim.positions - sim._refreshed_at)))
            if moved > sim.scene.numerics.wind_refresh_tolerance:
                fresh = felt_wind_after_refresh(sim)
                still = felt_wind_after_refresh(sim, keep_solid=True)
                d, d0 = fresh - sim.exposure_wind_speed, still - sim.exposure_wind_speed
                misses.append((float(np.sqrt(np.mean(d ** 2))), float(np.abs(d).max()),
                               float(np.sqrt(np.mean(d0 ** 2))), sim.solid_change()))
            t_audit += time.process_time() - a0
    cpu = time.process_time() - c0 - t_audit
    worst = np.max(np.array(misses), axis=0) if misses else [math.nan] * 4
    return {"config": name, "policy": policy, "seed": seed, "cpu_s": cpu,
            "agent_steps_per_cpu_s": env.max_cycles * N_PENGUINS / cpu,
            "tnz_pct": 100.0 * float(np.mean(tnz)), "heat_w": float(energy.sum() / (N_PENGUINS * sim.time)),
            "sph_density": float(np.mean(dens)),
            "hull_density": float(np.nanmean(hull)) if np.isfinite(hull).any() else math.nan,
            "refreshes": sim.wind_refreshes, "skipped": sim.wind_refreshes_skipped, "audited_skips": len(misses),
            "skip_rms_m_s": float(worst[0]), "skip_max_m_s": float(worst[1]), "still_refresh_rms_m_s": float(worst[2]),
            "skip_solid_change": float(worst[3])}


def summarise(runs: list[dict], names: list[str]) -> list[dict]:
    rows = []
    by = {(r["config"], r["policy"], r["seed"]): r for r in runs}
    for policy in POLICIES:
        seeds = sorted({r["seed"] for r in runs if r["policy"] == policy})
        base_cpu = {s: by[("fast", policy, s)]["cpu_s"] for s in seeds if ("fast", policy, s) in by}
        for name in names:
            rs = [by[(name, policy, s)] for s in seeds if (name, policy, s) in by]
            if not rs:
                continue
            row = {"config": name, "policy": policy, "description": CONFIGS[name][0], "seeds": len(rs),
                   "cpu_s": statistics.median(r["cpu_s"] for r in rs),
                   "agent_steps_per_cpu_s": statistics.median(r["agent_steps_per_cpu_s"] for r in rs),
                   "speedup_vs_fast": (statistics.median(base_cpu[r["seed"]] / r["cpu_s"] for r in rs)
                                       if all(r["seed"] in base_cpu for r in rs) else math.nan)}
            for k in ("refreshes", "skipped"):
                row[k] = float(np.mean([r[k] for r in rs]))
            row["audited_skips"] = int(sum(r["audited_skips"] for r in rs))
            for k in ("skip_rms_m_s", "skip_max_m_s", "still_refresh_rms_m_s", "skip_solid_change"):
                v = [r[k] for r in rs if r[k] == r[k]]
                row[k] = max(v) if v else math.nan
            ok = True
            for k, rel, target in (("tnz_pct", False, TARGET_TNZ_PP), ("heat_w", True, TARGET_HEAT),
                                   ("sph_density", True, TARGET_DENSITY), ("hull_density", True, TARGET_DENSITY)):
                v = np.array([r[k] for r in rs], dtype=float)
                row[k] = float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
                refs = [by.get((REFERENCE, policy, r["seed"])) for r in rs]
                if any(x is None for x in refs):
                    row["d_" + k] = row["d_" + k + "_sd"] = math.nan
                    ok = False
                    continue
                ref = np.array([x[k] for x in refs], dtype=float)
                d = (v / ref - 1.0) * 100.0 if rel else v - ref
                row["d_" + k] = float(np.nanmean(d)) if np.isfinite(d).any() else math.nan
                row["d_" + k + "_sd"] = float(np.nanstd(d, ddof=1)) if np.isfinite(d).sum() > 1 else math.nan
                limit = target * 100.0 if rel else target
                if np.isfinite(row["d_" + k]) and abs(row["d_" + k]) > limit:
                    ok = False
            row["meets_targets"] = ok
            rows.append(row)
    return rows


def _f(x: float, fmt: str = "{:+.1f}") -> str:
    return "–" if not (isinstance(x, float) and math.isfinite(x)) else fmt.format(x)


def write(rows: list[dict], runs: list[dict], args, wall: float, load: tuple) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "training_numerics.csv", rows)
    write_rows(RESULTS / "training_numerics_runs.csv", runs)
    lines = ["# Training-scene numerics against a finer reference (`python benchmarks/training_numerics.py`)", "",
             f"Training scene, {N_PENGUINS} birds, whole 30-min episodes, decisions every {DECISION:g} s; seeds "
             f"{' '.join(map(str, args.seeds))}; reference: numerics='{REFERENCE}' on the same scene. {machine()}, "
             f"one process, one numba thread, shared with other work (load average before / after {load[0]:.1f} / "
             f"{load[1]:.1f}): CPU times are noisy, the speed-ups are ratios of the same run. Whole benchmark "
             f"{wall / 60:.1f} min" + (" (the reference's episodes read from training_numerics_runs.csv of an earlier "
                                        "run of this script on this machine: its CPU times are that run's)."
                                        if getattr(args, "reused", False) else "."), "",
             "Errors: mean over seeds of each seed's difference to the reference (± seed-to-seed sd). Targets: "
             f"|ΔTNZ time| ≤ {TARGET_TNZ_PP:g} points, |Δ heat loss| ≤ {TARGET_HEAT:.0%}, |Δ density| ≤ "
             f"{TARGET_DENSITY:.0%}. Refreshes: wind refreshes done / skipped per episode (mean over seeds).", "",
             "| policy | config | what | CPU s / episode | agent-steps / CPU s | speed-up vs fast | TNZ time (%) | ΔTNZ (pp) "
             "| heat loss (W/bird) | Δheat | SPH density | Δdensity | hull density | Δhull | refreshes / skipped | targets |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['policy']} | {r['config']} | {r['description']} | {r['cpu_s']:.2f} | {r['agent_steps_per_cpu_s']:.0f} "
            f"| {_f(r['speedup_vs_fast'], '{:.2f}×')} | {_f(r['tnz_pct'], '{:.1f}')} "
            f"| {_f(r['d_tnz_pct'])} ± {_f(r['d_tnz_pct_sd'], '{:.1f}')} | {r['heat_w']:.3f} "
            f"| {_f(r['d_heat_w'])} ± {_f(r['d_heat_w_sd'], '{:.1f}')} % | {r['sph_density']:.3f} "
            f"| {_f(r['d_sph_density'])} ± {_f(r['d_sph_density_sd'], '{:.1f}')} % | {_f(r['hull_density'], '{:.2f}')} "
            f"| {_f(r['d_hull_density'])} % | {r['refreshes']:.0f} / {r['skipped']:.0f} | {'yes' if r['meets_targets'] else 'no'} |")
    audited = [r for r in rows if math.isfinite(r["skip_rms_m_s"])]
    if audited:
        lines += ["", "## What a skip of the χ test leaves (felt wind against a refresh forced on a copy at the skip)", "",
                  "Skips of the χ test only: at each, some bird had moved more than `wind_refresh_tolerance`, so the "
                  "displacement test alone would have refreshed. Worst over the skips of every seed.", "",
                  "| policy | config | χ-test skips (all seeds) | largest solid change Σ|Δχ|/Σχ at one | felt wind missed, RMS over birds "
                  "(worst skip), m/s | max over birds, m/s | a refresh with the bodies unmoved changes it by (RMS, worst), m/s |",
                  "|---|---|---|---|---|---|---|"]
        for r in audited:
            lines.append(f"| {r['policy']} | {r['config']} | {r['audited_skips']:.0f} | {r['skip_solid_change']:.4f} "
                         f"| {r['skip_rms_m_s']:.3f} | {r['skip_max_m_s']:.3f} | {r['still_refresh_rms_m_s']:.3f} |")
    text = "\n".join(lines) + "\n"
    (RESULTS / "training_numerics.md").write_text(text)
    print(text)


def paper_run(tolerance: float, seed: int, hours: float) -> dict:
    """The paper scene under the rule (its own Simulation.run), fast numerics with the χ skip at ``tolerance``."""
    from huddle_env import Scene, Simulation

    c0 = time.process_time()
    sim = Simulation(Scene.paper(numerics="fast", wind_refresh_solid_tolerance=tolerance, **FAST_GRID_FIT), seed=seed)
    sim.run(until=hours * 3600.0)
    m = sim.metrics()
    return {"tolerance": tolerance, "seed": seed, "hours": hours, "cpu_s": time.process_time() - c0,
            "refreshes": sim.wind_refreshes, "skipped": sim.wind_refreshes_skipped, "tnz_fraction": m["tnz_fraction"],
            "mean_heat_loss_w": float(sim.energy_lost.sum() / (sim.n_penguins * sim.time)),
            "hull_density": m.get("largest_density_per_m2", math.nan)}


def paper(args) -> None:
    """``--paper``: how often the χ skip fires on the paper scene (N = 200, 2 h, the rule) and what it changes."""
    load0 = os.getloadavg()[0]
    runs = [paper_run(tol, seed, args.hours) for seed in args.seeds for tol in (0.0, 0.03)]
    write_rows(RESULTS / "training_numerics_paper.csv", runs)
    lines = ["# The χ skip on the paper scene (`python benchmarks/training_numerics.py --paper`)", "",
             f"Paper scene, N = 200, {args.hours:g} h under the built-in rule (the scene defaults: relocation on), fast numerics with wind_refresh_solid_tolerance 0 "
             f"(its default) and 0.03; seeds {' '.join(map(str, args.seeds))}; {machine()}, one process, shared "
             f"(load average before / after {load0:.1f} / {os.getloadavg()[0]:.1f}): CPU times are noisy.", "",
             "| seed | tolerance | CPU s | refreshes / skipped | TNZ at the end | heat loss per bird (W, mean) | hull density |",
             "|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['seed']} | {r['tolerance']:g} | {r['cpu_s']:.1f} | {r['refreshes']} / {r['skipped']} "
                     f"| {r['tnz_fraction']:.3f} | {r['mean_heat_loss_w']:.3f} | {r['hull_density']:.2f} |")
    text = "\n".join(lines) + "\n"
    (RESULTS / "training_numerics_paper.md").write_text(text)
    print(text)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--policies", nargs="+", default=list(POLICIES), choices=list(POLICIES))
    ap.add_argument("--no-write", action="store_true", help="print the table, write no results file")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="read the reference's episodes from benchmarks/results/training_numerics_runs.csv (same seeds) "
                         "instead of running them again")
    ap.add_argument("--paper", action="store_true", help="instead: the χ skip on the paper scene (N = 200, the rule)")
    ap.add_argument("--hours", type=float, default=2.0, help="--paper: simulated hours (default 2)")
    args = ap.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    if args.paper:
        paper(args)
        return
    names = [REFERENCE] + [c for c in args.configs if c != REFERENCE] if REFERENCE in args.configs else args.configs
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    for name in names:  # untimed: every kernel loaded from numba's cache before the first timed episode
        from huddle_env.envs.parallel import HuddleParallelEnv

        if name == REFERENCE and args.reuse_reference:
            continue
        env = HuddleParallelEnv(scene="training", n_penguins=N_PENGUINS, decision_interval=DECISION, **CONFIGS[name][1])
        env.reset_arrays(seed=0)
        for _ in range(7):
            env.step_arrays(np.zeros((N_PENGUINS, 2)))
    runs, reused = [], []
    if args.reuse_reference:
        import csv

        with open(RESULTS / "training_numerics_runs.csv") as fh:
            old = [r for r in csv.DictReader(fh) if r["config"] == REFERENCE]
        for r in old:
            r.update({k: (int(v) if k in ("seed", "refreshes", "skipped", "audited_skips") else
                          float(v) if k not in ("config", "policy") else v) for k, v in r.items()})
        reused = [r for r in old if r["seed"] in args.seeds and r["policy"] in args.policies]
        runs += reused
    for seed in args.seeds:
        for policy in args.policies:
            for name in names:
                if name == REFERENCE and reused:
                    continue
                runs.append(episode(name, policy, seed, audit=True))
                r = runs[-1]
                print(f"{policy:6s} seed {seed} {name:10s} cpu {r['cpu_s']:6.2f} s  TNZ {r['tnz_pct']:5.1f} %  heat "
                      f"{r['heat_w']:.3f} W  dens {r['sph_density']:.3f}  hull {r['hull_density']:.2f}  refresh "
                      f"{r['refreshes']}/{r['skipped']}", flush=True)
    rows = summarise(runs, names)
    if args.no_write:
        for r in rows:
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items() if k != "description"})
        return
    args.reused = bool(reused)
    write(rows, runs, args, time.perf_counter() - t0, (load0, os.getloadavg()[0]))


if __name__ == "__main__":
    main()
