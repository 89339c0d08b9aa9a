"""The experiment's results: summary and comparison tables with their intervals, the results files, the chosen models. Functions taking ``p`` read an
:class:`agents.experiment.protocol.Protocol` (its folders and config), not imported here: the protocol imports
this module."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate import write_csv
from agents.experiment.config import CSV_COLUMNS, resampling_unit
from agents.experiment.plots import plot_learning_curves, plot_outcomes, plot_snapshots, plot_spacetime
from agents.experiment.tasks import atomic_write
from agents.stats import (
    BOOT_SEED,
    N_BOOT,
    N_PERM,
    PERM_SEED,
    bootstrap_ci,
    group_effect,
    paired_differences,
    t_interval,
    unit_means,
)

# ------------------------------------------------------------------ results
SUMMARY_METRICS = [("heat_loss_w", "heat loss per bird (W)", "{:.3f}"), ("tnz_fraction", "time in TNZ", "{:.3f}"),
                   ("tnz_last_window", "TNZ, last window", "{:.3f}"),
                   ("n_huddles_last_window", "huddles (last window)", "{:.2f}"),
                   ("density_last_window", "density (birds/m², last window)", "{:.2f}"),
                   ("heat_loss_gini", "Gini of heat loss", "{:.3f}"),
                   ("boundary_share", "within 2 m of a limit", "{:.3f}"),
                   ("fringe_share", "in the fringe or across the seam", "{:.3f}")]

#: the second table of a field: how the birds move, and the huddle's turnover and waves
MOTION_METRICS = [("distance_m", "distance walked (m)", "{:.1f}"),
                  ("walking_speed_median", "walking speed (m/s, median)", "{:.4f}"),
                  ("walking_speed_p90", "walking speed (m/s, 90th percentile)", "{:.4f}"),
                  ("turnover_per_bird_hour", "class changes per bird-hour", "{:.2f}"),
                  ("interior_residence_median_s", "interior stay, median (s)", "{:.0f}"),
                  ("perimeter_renewed", "perimeter renewed (last window)", "{:.2f}"),
                  ("leeward_flow_mm_s", "perimeter flow toward leeward (mm/s)", "{:.2f}"),
                  ("wave_speed_mm_s", "along-wind wave speed (mm/s)", "{:.1f}"),
                  ("wave_correlation", "wave peak correlation", "{:.2f}"),
                  ("drift_off_wind_deg", "drift off downwind, last window (°, 0 … 180)", "{:.0f}"),
                  ("drift_follows_s", "drift follows a turn after (s)", "{:.0f}")]


#: (label, condition a, key a, condition b or None, key b): a − b paired by test seed (b None: a's key alone)
COMPARISONS = [
    ("learned − rule", "learned", "heat_loss_w", "rule", "heat_loss_w"),
    ("learned − rule, TNZ last window", "learned", "tnz_last_window", "rule", "tnz_last_window"),
    ("learned − rule at the learned speed", "learned", "heat_loss_w", "rule_fast", "heat_loss_w"),
    ("learned at the rule's speed − rule", "learned_capped", "heat_loss_w", "rule", "heat_loss_w"),
    ("learned under changing weather − rule", "learned_weather", "heat_loss_w", "rule", "heat_loss_w"),
    ("learned under changing weather − learned", "learned_weather", "heat_loss_w", "learned", "heat_loss_w"),
    ("invasion: learned deviant − its rule residents", "learned_in_rule", "deviant_minus_resident_w", None, None),
    ("invasion: learned deviant − a rule bird 0 among rule birds", "learned_in_rule", "deviant_heat_loss_w", "rule",
     "deviant_heat_loss_w"),
    ("invasion: rule deviant − its learned residents", "rule_in_learned", "deviant_minus_resident_w", None, None),
    ("invasion: rule deviant − a learned bird 0 among learned birds", "rule_in_learned", "deviant_heat_loss_w",
     "learned", "deviant_heat_loss_w"),
    ("exploitability: best-response deviants − their learned residents", "br_in_learned", "deviant_minus_resident_w",
     None, None),
    ("ESS test, learned residents: best-response deviants − the learned birds' mean among learned birds",
     "br_in_learned", "deviant_heat_loss_w", "learned", "heat_loss_w"),
    ("exploitability, 1 of N: a best-response deviant − its learned residents", "br1_in_learned",
     "deviant_minus_resident_w", None, None),
    ("ESS test, learned residents, 1 of N: the deviant − a learned bird 0 among learned birds", "br1_in_learned",
     "deviant_heat_loss_w", "learned", "deviant_heat_loss_w"),
    ("best-response deviants − their rule residents", "br_in_rule", "deviant_minus_resident_w", None, None),
    ("ESS test, rule residents: best-response deviants − the rule birds' mean among rule birds", "br_in_rule",
     "deviant_heat_loss_w", "rule", "heat_loss_w"),
    ("cross-play: group 0 − the other groups", "cross_play", "deviant_minus_resident_w", None, None),
    ("cross-play: the spread of the groups' heat loss (largest − smallest)", "cross_play", "group_spread_w", None, None),
    ("cross-play − learned (clones)", "cross_play", "heat_loss_w", "learned", "heat_loss_w"),
    ("policies trained together − rule", "learned_groups", "heat_loss_w", "rule", "heat_loss_w"),
    ("policies trained together − learned (clones)", "learned_groups", "heat_loss_w", "learned", "heat_loss_w"),
    ("policies trained together − rule, TNZ last window", "learned_groups", "tnz_last_window", "rule",
     "tnz_last_window"),
    ("policies trained together: group 0 − the other groups", "learned_groups", "deviant_minus_resident_w", None, None),
    ("control: rule bird 0 − the other rule birds", "rule", "deviant_minus_resident_w", None, None),
]


def ci_cell(vals: dict[Any, float], fmt: str) -> str:
    """``mean [bootstrap interval] (t: [t-interval])`` of the per-unit values."""
    est, lo, hi = bootstrap_ci(list(vals.values()))
    if not math.isfinite(est):
        return "n/a"
    _, tlo, thi = t_interval(list(vals.values()))
    return f"{fmt.format(est)} [{fmt.format(lo)}, {fmt.format(hi)}] (t: [{fmt.format(tlo)}, {fmt.format(thi)}])"


def _cell_of_units(vals: dict[Any, float], fmt: str, n: int) -> str:
    """:func:`ci_cell` of the units with a value, saying how many of the ``n`` those are when some have none (a
    measure that can be undefined: a drift that never follows the wind)."""
    finite = {u: v for u, v in vals.items() if math.isfinite(v)}
    cell = ci_cell(finite, fmt) if finite else "n/a"
    return f"{cell}; {len(finite)} of {n} units" if finite and len(finite) < n else cell


def summary_table(rows: list[dict[str, Any]], conditions: list[str], metrics: list | None = None) -> str:
    metrics = SUMMARY_METRICS if metrics is None else metrics
    head = "| condition | units | " + " | ".join(lab for _, lab, _ in metrics) + " |"
    lines = [head, "|---" * (len(metrics) + 2) + "|"]
    for c in conditions:
        rs = [r for r in rows if r["condition"] == c]
        if not rs:
            continue
        unit = resampling_unit(rs)
        n = len({r[unit] for r in rs})
        cells = [_cell_of_units(unit_means(rs, k, unit=unit), fmt, n) for k, _, fmt in metrics]
        lines.append(f"| {c} | {n} {'training' if unit == 'train_seed' else 'test'} seeds | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| comparison | units | mean difference [95 % CI] | per-unit values |", "|---|---|---|---|"]
    for label, ca, ka, cb, kb in COMPARISONS:
        a = [r for r in rows if r["condition"] == ca]
        b = [r for r in rows if r["condition"] == cb] if cb else []
        if not a or (cb and not b):
            continue
        if cb is None:
            vals = unit_means(a, ka, unit=resampling_unit(a))
        else:
            vals = paired_differences(a, b, ka, kb)
        per = ", ".join(f"{v:.3f}" for _, v in sorted(vals.items()))
        lines.append(f"| {label} | {len(vals)} | {ci_cell(vals, '{:.3f}')} | {per} |")
    return "\n".join(lines)


#: the conditions whose birds are in groups, each group its own policy
GROUPED = ("cross_play", "learned_groups")


def group_effect_table(rows: list[dict[str, Any]]) -> str:
    """Per grouped condition: does one group fare consistently better over a unit's test starts
    (:func:`agents.stats.group_effect`, per unit), with intervals over the units; '' if none was run."""
    lines = ["| condition | units | spread of the groups' heat loss (W) | luck alone (W) | excess (W) | "
             "best group − the others (W) | luck alone (W) | units with p < 0.05 (uncorrected) | p per unit |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in GROUPED:
        per_unit: dict[int, list[tuple[int, list[float] | None]]] = {}
        for r in rows:
            if r["condition"] == c:
                per_unit.setdefault(r["train_seed"], []).append((r["eval_seed"], r.get("group_heat_loss_w")))
        # a unit counts only with every test episode's group values (episodes stored before they were kept lack them)
        full = {u: [h for _, h in sorted(v, key=lambda x: x[0])] for u, v in sorted(per_unit.items())
                if all(h for _, h in v)}
        if not full:
            continue
        eff = {u: group_effect(hs) for u, hs in full.items()}
        cells = [ci_cell({u: e[k] for u, e in eff.items()}, "{:.3f}")
                 for k in ("spread", "null_spread", "excess", "best_minus_rest", "null_best_minus_rest")]
        sig = sum(e["p"] < 0.05 for e in eff.values())
        units = f"{len(eff)}" if len(eff) == len(per_unit) else f"{len(eff)} of {len(per_unit)}"
        lines.append(f"| {c} | {units} | " + " | ".join(cells) + f" | {sig} of {len(eff)} | "
                     + ", ".join(f"{e['p']:.3f}" for e in eff.values()) + " |")
    return "\n".join(lines) if len(lines) > 2 else ""


def plateau_table(p: Any) -> str:
    """Per trained run kind: last fifth of training minus the fifth before (mean episode return per bird)."""
    from agents.train import read_curve

    lines = ["| training runs | seeds | return, last fifth − the fifth before [95 % CI] |", "|---|---|---|"]
    for kind, seeds in p.train_runs().items():
        diffs = {}
        for s in seeds:
            f = p.run_dir(kind, s) / "learning_curve.csv"
            if not f.exists():
                continue
            rs = [r for r in read_curve(f) if r["episodes"] > 0 and math.isfinite(r["mean_episode_reward"])]
            if len(rs) < 2:
                continue
            t = np.array([r["timesteps"] for r in rs])
            y = np.array([r["mean_episode_reward"] for r in rs])
            tmax = t.max()
            last, prev = y[t > 0.8 * tmax], y[(t > 0.6 * tmax) & (t <= 0.8 * tmax)]
            if last.size and prev.size:
                diffs[s] = float(last.mean() - prev.mean())
        lines.append(f"| {kind} | {len(diffs)} | {ci_cell(diffs, '{:.2f}')} |")
    return "\n".join(lines)


def field_sections(p: Any, rows: list[dict[str, Any]]) -> list[str]:
    """Per test field: its outcomes per condition and its paired differences."""
    lines: list[str] = []
    for field, changes in p.test_fields().items():
        rs = [r for r in rows if r["field"] == field]
        if not rs:
            continue
        lines += [f"## Test field `{field}`: numerics `{rs[0]['numerics']}`, the training scene "
                  + (f"with `{json.dumps(changes)}`" if changes else "itself"), "",
                  "### Outcomes per condition", "", summary_table(rs, p.conditions), "",
                  "### Movement, turnover and waves", "", summary_table(rs, p.conditions, MOTION_METRICS), "",
                  "### Paired differences (a − b, paired by training seed and test start)", "", comparison_table(rs), ""]
        groups = group_effect_table(rs)
        if groups:
            lines += ["### Does one group of the colony fare better than the others?", "",
                      f"Per unit (a colony of {p.cfg['cross_play_groups']} policies, one per contiguous group of "
                      "birds), each group's heat loss per bird in each test episode; the spread of the groups' means "
                      "over the test starts (largest − smallest) against the spread luck alone gives (the group "
                      f"labels permuted within each start, {N_PERM} permutations, RNG seed {PERM_SEED}), its excess, "
                      "and the best group's mean − the others' (< 0: it loses less; picked after the fact, so luck "
                      "alone gives < 0 too, its column beside). p: the permutation test's, which assumes a bird's "
                      "index says nothing of where it starts (random placement).",
                      "", groups, ""]
    return lines


def write_results(p: Any, rows: list[dict[str, Any]], sels: dict) -> None:
    from agents.train import git_state

    res = p.results
    name = p.cfg["name"]
    res.mkdir(parents=True, exist_ok=True)
    write_csv(res / f"{name}.csv", rows, CSV_COLUMNS)
    m = p.measurements()
    cfg = p.cfg
    walls = {}
    for (k, s) in sels:
        done = p.run_dir(k, s) / "done.json"
        if done.exists():
            walls.setdefault(k, []).append(json.loads(done.read_text())["wall_s"])
    train_cost = "; ".join(f"{k}: {len(v)} runs, median {np.median(v):.0f} s each" for k, v in walls.items()) or "none"
    ep_wall = [r["wall_s"] for r in rows]
    git = git_state()
    speed_lines = []
    if "rule_speed_m_s" in m:
        speed_lines.append(f"- rule walking speed (`{cfg['speed_statistic']}` over bird-decisions faster than "
                           f"{cfg['moving_speed_m_s']:g} m/s, median of the validation starts): "
                           f"{m['rule_speed_m_s']:.4g} m/s; `learned_capped` trains and tests with max_speed = that")
    if "learned_speed_m_s" in m:
        speed_lines.append(f"- learned walking speed (chosen checkpoints, validation starts): {m['learned_speed_m_s']:.4g} m/s; "
                           f"`rule_fast`: drive_slope {m['rule_fast_drive_slope']:.4g} (m/s²)/°C walks at "
                           f"{m['rule_fast_walking_speed_m_s']:.4g} m/s (trials: "
                           + ", ".join(f"{t['drive_slope']:.3g} → {t['walking_speed_m_s']:.3g}" for t in m["rule_fast_trials"])
                           + ")")
    chosen = ", ".join(f"{k} s{s}: {v['checkpoint']}" for (k, s), v in sorted(sels.items()))
    sc = p.scene
    header = [
        "# Selfish huddling: learned birds against the rule",
        "",
        f"Written by `python -m agents.experiment` (code {(git['commit'] or '?')[:10]}"
        + (f" + modified {', '.join(git['modified'])}" if git["modified"] else "") + ").",
        f"Training scene: preset `{sc.get('preset')}`, N = {sc.get('n_penguins')}, decisions of {sc.get('decision_interval')} s, "
        f"overrides `{json.dumps(sc.get('overrides', {}))}`.",
        f"Training seeds {cfg['train_seeds']} (focal {cfg['focal_seeds']}, best responses {cfg['br_seeds']} with {cfg['br_deviants']} deviants); validation starts {cfg['validation_seeds']}; "
        f"test starts {cfg['test_seeds']}; training timesteps shared {cfg['train']['shared']['timesteps']}, "
        f"focal {cfg['train']['focal']['timesteps']}, best responses {cfg['train'].get('deviants', {}).get('timesteps', '-')}"
        + (f", policies trained together {cfg['train']['groups']['timesteps']} (the colony's, {cfg['cross_play_groups']} groups)"
           if "learned_groups" in p.conditions else "") + f"; normalisation `{cfg['train']['obs_norm']}`.",
        f"Cells: mean over units of the per-unit mean over test starts, [95 % percentile bootstrap interval, "
        f"{N_BOOT} resamples, RNG seed {BOOT_SEED}] (t: [95 % Student's t-interval of the mean]; with 5 units the "
        f"percentile bootstrap covers less than its nominal 95 %); units are training seeds (trained conditions) "
        f"or test starts. "
        f"Last window: the last {cfg['last_window_s']:g} s of each episode; the perimeter, flow and wave measures are "
        f"taken over it, from positions recorded every {cfg['record_every']:g} s. A limit: an edge of the domain "
        "(walled box) or the line the birds are held to (open ice: open_boundary_margin off the fringe band and "
        "off the periodic seam).",
        "",
        "## Speed matching", "", *(speed_lines or ["- (no speed-matched condition run)"]), "",
        f"Checkpoints chosen on validation starts (highest mean reward per step): {chosen or 'none'}.", "",
        *field_sections(p, rows),
        "## Plateau check", "", plateau_table(p), "",
        "## Compute", "",
        f"Training: {train_cost}. Test episodes: {len(rows)}, median {np.median(ep_wall) if ep_wall else float('nan'):.1f} s of wall each.",
        "",
    ]
    atomic_write(res / f"{name}.md", "\n".join(header))
    plot_learning_curves(p, res / f"{name}_learning_curves.png")
    for field in p.test_fields():
        rs = [r for r in rows if r["field"] == field]
        suffix = "" if len(p.test_fields()) == 1 else f"_{field}"
        plot_outcomes(rs, p.conditions, res / f"{name}_outcomes{suffix}.png")
        plot_snapshots(p, rs, res / f"{name}_snapshots{suffix}.png")
        plot_spacetime(p, rs, float(cfg["last_window_s"]), res / f"{name}_spacetime{suffix}.png")
    copy_models(p, sels, res / f"{name}_models")


def copy_models(p: Any, sels: dict, dest: Path) -> None:
    """The chosen checkpoint of each training run with its normaliser and config (if small enough)."""
    for (k, s), sel in sels.items():
        if k == "groups":
            _copy_group_models(p, s, sel, dest / f"{k}_s{s}")
            continue
        src = p.run_dir(k, s)
        model = src / sel["checkpoint"]
        stem = model.stem.replace("model", "vecnormalize", 1)  # the normaliser's statistics: data, not pickle
        norms = [src / (stem + ext) for ext in (".npz", ".json")]
        files = [f for f in (model, *norms, src / "config.json", src / "learning_curve.csv", src / "selection.json")
                 if f.exists()]
        if sum(f.stat().st_size for f in files) > int(p.cfg["copy_models_max_bytes"]):
            continue
        d = dest / f"{k}_s{s}"
        d.mkdir(parents=True, exist_ok=True)
        rename = {model.name: "model.zip", norms[0].name: "vecnormalize.npz", norms[1].name: "vecnormalize.json"}
        for f in files:
            shutil.copyfile(f, d / rename.get(f.name, f.name))
        _command_as_run(src, d)


def _copy_group_models(p: Any, seed: int, sel: dict, dest: Path) -> None:
    """A groups run's chosen checkpoint of every group (group_<g>/model.zip with its normaliser), the run's
    config (its command as run from the repository) and selection, if small enough."""
    src = p.run_dir("groups", seed)
    stem = Path(sel["checkpoint"]).stem.replace("model", "vecnormalize", 1)
    pairs = []
    for m in p.group_models(seed, sel["checkpoint"]):
        g = Path(m).parent.name
        pairs += [(Path(m), f"{g}/model.zip"), (Path(m).parent / f"{stem}.npz", f"{g}/vecnormalize.npz"),
                  (Path(m).parent / f"{stem}.json", f"{g}/vecnormalize.json"),
                  (Path(m).parent / "learning_curve.csv", f"{g}/learning_curve.csv")]
    pairs += [(src / f, f) for f in ("config.json", "learning_curve.csv", "selection.json")]
    pairs = [(a, b) for a, b in pairs if a.exists()]
    if sum(a.stat().st_size for a, _ in pairs) > int(p.cfg["copy_models_max_bytes"]):
        return
    for a, b in pairs:
        (dest / b).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(a, dest / b)
    _command_as_run(src, dest)


def _command_as_run(src: Path, dest: Path) -> None:
    """The copied ``config.json`` in ``dest`` with the command as run from the repository (the run's
    ``done.json``), not the process that called agents.train."""
    import shlex

    done = src / "done.json"
    if done.exists() and (dest / "config.json").exists():
        cfg = json.loads((dest / "config.json").read_text())
        cfg["command"] = "python -m agents.train " + shlex.join(json.loads(done.read_text())["argv"])
        (dest / "config.json").write_text(json.dumps(cfg, indent=1))
