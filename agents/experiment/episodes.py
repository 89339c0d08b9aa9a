"""The experiment's episodes: the policies of a condition (residents, a deviant) and one episode's row of outcomes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.config import DYNAMICS_COLUMNS
from agents.groups import group_slices
from huddle_env.analysis.trajectory import directions_from_degrees

# ------------------------------------------------------------------ episodes
_POLICY_CACHE: dict[str, Any] = {}


def learned_policy(model: str):
    from agents.evaluate import LearnedPolicy

    if model not in _POLICY_CACHE:
        _POLICY_CACHE[model] = LearnedPolicy(model)
    return _POLICY_CACHE[model]


def make_policy(env, seed: int, residents: str, deviant: str | None = None, model: str | None = None,
                n_deviants: int = 1, resident_model: str | None = None, models: list[str] | None = None):
    """``obs (N, 10) -> actions (N, 2)``: every bird follows ``residents``, birds 0 … ``n_deviants`` − 1
    ``deviant`` if given.

    Policies: ``learned`` (a saved model, deterministic: ``model``, or for learned residents beside a learned
    deviant ``resident_model``), ``rule`` (the scene's built-in rule: its rows are placeholders,
    :func:`follow_rule_mask` hands those birds to the simulation, which re-evaluates the rule every coupling
    step, relocation included), ``random`` (uniform, its own stream seeded 10 000 + seed), ``still``, ``mixed``
    (``models``: the birds in len(models) contiguous groups, group g acting with models[g]).
    """
    if residents == "mixed":
        if not models:
            raise ValueError("policy 'mixed' needs a list of models")
        pols = [learned_policy(str(m)) for m in models]

        def mixed_groups(obs):
            act = np.empty((obs.shape[0], 2), dtype=np.float32)
            for sl, pol in zip(group_slices(obs.shape[0], len(pols)), pols):
                act[sl] = pol(obs[sl])
            return act
        return mixed_groups

    def one(name: str, path: str | None):
        if name in ("rule", "still"):
            return lambda obs: np.zeros((obs.shape[0], 2), dtype=np.float32)
        if name == "random":
            rng = np.random.default_rng(10_000 + seed)
            return lambda obs: rng.uniform(-1.0, 1.0, (obs.shape[0], 2)).astype(np.float32)
        if name == "learned":
            if path is None:
                raise ValueError("policy 'learned' needs a model")
            return learned_policy(str(path))
        raise ValueError(f"policy must be one of learned, rule, random, still; got {name!r}")

    both_learned = residents == "learned" and deviant == "learned"
    res = one(residents, resident_model if both_learned else model)
    if deviant is None:
        return res
    dev = one(deviant, model)
    k = int(n_deviants)

    def mixed(obs):
        act = np.array(res(obs), dtype=np.float32)
        act[:k] = dev(obs[:k])[:k]
        return act
    return mixed


def follow_rule_mask(n: int, residents: str, deviant: str | None = None, n_deviants: int = 1) -> np.ndarray | None:
    """(n,) booleans: the birds that follow the built-in rule (birds 0 … n_deviants − 1 are the deviants); None if
    none do."""
    mask = np.full(n, residents == "rule")
    if deviant is not None:
        mask[:n_deviants] = deviant == "rule"
    return mask if mask.any() else None


def dynamics_outcomes(times: np.ndarray, positions: np.ndarray, contact_distance: float | None = None,
                      window_start: float | None = None, wind_degrees: np.ndarray | None = None,
                      turn_end: float | None = None) -> dict[str, float]:
    """The dynamics measures (:data:`DYNAMICS_COLUMNS`) from the recorded positions (T, N, 2) at ``times`` (T,),
    with the measures of ``huddle_env.analysis`` the dynamics benchmark uses: turnover per bird-hour and the
    median interior stay (censored stays at their recorded length) over the whole record; the share of the
    perimeter renewed, the perimeter's flow toward leeward (mm/s) and the along-wind wave speed (mm/s, > 0
    downwind) with its peak correlation over the frames from ``window_start`` on (default: all). NaN where
    the record has too few frames or no huddle. ``contact_distance``: the huddle linking distance, m (default:
    at the default body radius; the episode passes its scene's). ``wind_degrees``: the direction the wind blows
    toward at each frame (default 0, toward +x), which sets windward and leeward (the along-wind axis of the
    wave: the last frame's); the angle of the huddle's drift over the window from downwind (0 … 180°); ``turn_end``: when the
    wind last stopped turning, s, from which ``drift_follows_s`` is timed (NaN without a turn)."""
    from huddle_env import analysis as metrics

    out = {c: float("nan") for c in DYNAMICS_COLUMNS}
    if len(times) < 2:
        return out
    link = metrics.HUDDLE_CONTACT_DISTANCE if contact_distance is None else contact_distance
    wind = directions_from_degrees(np.zeros(len(times)) if wind_degrees is None else wind_degrees)
    classes, cen = metrics.class_history(positions, wind, contact_distance=link, neighbour_radius=link)
    if turn_end is not None and turn_end < times[-1]:  # a turn that ends inside the record (random weather
        out["drift_follows_s"] = metrics.drift_follow_time(cen, times, wind, turn_end)  # turns to its very end)
    turn = metrics.turnover(classes, times)
    stays, _censored = metrics.residence_times(classes, times, [metrics.INTERIOR])
    out.update({"turnover_per_bird_hour": float(turn["transitions_per_bird_hour"]),
                "interior_residence_median_s": float(np.median(stays)) if len(stays) else float("nan")})
    sel = np.ones(len(times), bool) if window_start is None else np.asarray(times) >= window_start - 1e-9
    if sel.sum() < 5 or not np.isfinite(cen[sel]).all():
        return out
    t, x, c, ce, w = np.asarray(times)[sel], positions[sel], classes[sel], cen[sel], wind[sel]
    out["perimeter_renewed"] = float(metrics.turnover(c, t)["perimeter_renewed"])
    out["leeward_flow_mm_s"] = 1e3 * float(metrics.perimeter_flow(x, t, c, ce, w)["leeward_flow_m_s"])
    # |angle| from downwind, 0 … 180°: a mean over huddles drifting either side of the wind stays meaningful
    out["drift_off_wind_deg"] = abs(math.degrees(metrics.huddle_drift(ce, t, w)["angle_to_wind_rad"]))
    mid, xi, field_ = metrics.along_wind_speed_field(x, t, c, ce, w[-1])
    wave = metrics.wave_speed(field_, float(np.median(np.diff(mid))), float(xi[1] - xi[0]))
    out["wave_speed_mm_s"] = 1e3 * wave["speed_m_s"]
    out["wave_correlation"] = wave["peak_correlation"]
    return out


def episode_dynamics(scene: Any, schedule: Any, times: np.ndarray, positions: np.ndarray,
                     window_start: float) -> dict[str, float]:
    """:func:`dynamics_outcomes` of an episode of ``scene`` under the weather ``schedule`` it ran (None: constant):
    the scene's huddle linking distance, each frame's wind direction and the end of the schedule's last turn."""
    from huddle_env.analysis import huddle_contact_distance
    from huddle_env.weather import turn_end, weather_at

    wind_deg = None if schedule is None else np.array([weather_at(schedule, float(t))[1] for t in times])
    return dynamics_outcomes(times, positions, huddle_contact_distance(scene.penguins.body_radius), window_start,
                             wind_deg, turn_end(schedule))


def completed_row(path: str | Path, row: dict[str, Any]) -> dict[str, Any]:
    """The stored episode's ``row`` with the dynamics measures it lacks (an episode stored before a measure was
    added) computed from its recorded positions, and written back to its JSON; an episode under weather="random"
    keeps them NaN (its schedule was drawn inside the run)."""
    from huddle_env.envs.parallel import HuddleParallelEnv

    missing = [c for c in DYNAMICS_COLUMNS if c not in row]
    if not missing:
        return row
    path = Path(path)
    stored = json.loads(path.read_text())
    spec = stored["spec"]
    scene = HuddleParallelEnv(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec["env_kw"].items()}).scene
    w = scene.air.weather
    if isinstance(w, str):
        return row
    rec = np.load(path.with_suffix(".npz"))
    times, positions = rec["times"], rec["positions"]
    t_end = float(row["simulated_s"])
    w_start = t_end - min(float(spec.get("options", {}).get("last_window", 1800.0)), t_end)
    dyn = episode_dynamics(scene, w, times, positions, w_start)
    row = {**row, **{c: dyn[c] for c in missing}}
    stored["row"] = row
    from agents.experiment.tasks import atomic_write

    atomic_write(path, json.dumps(stored))
    return row


def limit_masks(scene: Any, x: np.ndarray, y: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(near, outside): the birds within ``margin`` of the limits of where they may stand, and those outside
    the field. Walled box: the limits are the domain's edges (inflow, outflow, side walls). Open ice: the limits
    the birds are held to (``Domain.body_bounds``: open_boundary_margin off the fringe band and off the periodic
    seam), a limit no wind sees; outside = inside the fringe band or across the seam (the model never lets a
    bird there: a nonzero share is a fault)."""
    d = scene.domain
    if d.domain_kind == "open_ice":
        x0, x1, y0, y1 = d.body_bounds(scene.penguins.body_radius)
        outside = (x < 0.0) | (x > d.physical_length) | (y < 0.0) | (y > d.length_y)
    else:
        x0, x1, y0, y1 = 0.0, d.length_x, 0.0, d.length_y
        outside = np.zeros(x.shape, bool)
    near = (x < x0 + margin) | (x > x1 - margin) | (y < y0 + margin) | (y > y1 - margin)
    return near, outside


def run_episode(env_kw: dict[str, Any], seed: int, residents: str, deviant: str | None = None,
                model: str | None = None, record_every: float = 60.0, boundary_margin: float = 2.0,
                last_window: float = 1800.0, moving_speed: float = 0.001, n_deviants: int = 1,
                resident_model: str | None = None, models: list[str] | None = None) -> dict[str, Any]:
    """One episode; returns ``{"row": metrics, "series": [...], "arrays": {...}}``.

    Birds 0 … ``n_deviants`` − 1 are the deviants (when ``deviant`` is given; otherwise simply those birds):
    their mean heat loss, reward and TNZ time are kept beside the residents' (the other birds). Walking speed = distance walked in a
    decision / its length, median and 90th percentile over the bird-decisions faster than
    ``moving_speed``; boundary share = fraction of bird-decisions ending within ``boundary_margin`` of
    the limits of :func:`limit_masks` (the domain's edges; on open ice the limits the birds are held to),
    fringe share = fraction ending in the fringe band or across the seam (0 by construction); the last window = the last ``last_window`` s of the episode (all of it if
    shorter).
    """
    from agents.evaluate import gini
    from huddle_env.analysis import formation_time
    from huddle_env.envs import episode
    from huddle_env.envs.parallel import HuddleParallelEnv
    env = HuddleParallelEnv(**env_kw)
    policy = make_policy(env, seed, residents, deviant, model, n_deviants, resident_model, models)
    scene = env.scene
    n = scene.penguins.n_penguins
    lx, ly = scene.domain.length_x, scene.domain.length_y
    di = env.decision_interval
    t_end = env.max_cycles * di
    w_start = t_end - min(last_window, t_end)
    acc = {"tnz_w": 0, "steps_w": 0, "near": 0, "outside": 0}
    speeds: list[np.ndarray] = []

    def on_step(s: episode.StepResult) -> None:
        if env.sim.time > w_start + 1e-9:
            acc["tnz_w"] += int(s.in_tnz.sum())
            acc["steps_w"] += 1
        near, outside = limit_masks(scene, env.sim.positions[:, 0], env.sim.positions[:, 1], boundary_margin)
        acc["near"] += int(near.sum())
        acc["outside"] += int(outside.sum())
        speeds.append(s.distance / di)

    k = int(n_deviants) if not models else group_slices(n, len(models))[0].stop  # mixed: group 0 against the rest
    if not 1 <= k < n:
        raise ValueError(f"n_deviants must be in [1, N - 1 = {n - 1}]; got {n_deviants!r}")
    ep = episode.run_episode(env, policy, seed, follow_rule=follow_rule_mask(n, residents, deviant, k),
                             record_every=record_every, on_step=on_step)
    sim, steps, series = env.sim, ep.decisions, ep.records
    per_bird = ep.energy / sim.time
    sp = np.concatenate(speeds)
    moving = sp[sp > moving_speed]
    m = sim.metrics()
    win = [s for s in series if s["time_s"] > w_start + 1e-9]
    dens = [s["largest_density_per_m2"] for s in win if math.isfinite(s["largest_density_per_m2"])]
    formed = formation_time(ep.record_times, [s["fraction_in_largest"] for s in series])
    res_w = float(per_bird[k:].mean())
    groups_w = [float(per_bird[sl].mean()) for sl in group_slices(n, len(models))] if models else []
    tnz_w, steps_w = acc["tnz_w"], acc["steps_w"]
    dev_w = float(per_bird[:k].mean())
    row = {"heat_loss_w": float(per_bird.mean()), "deviant_heat_loss_w": dev_w,
           "resident_heat_loss_w": res_w, "deviant_minus_resident_w": dev_w - res_w,
           "reward_per_step": float(ep.reward.mean() / steps),
           "deviant_reward_per_step": float(ep.reward[:k].mean() / steps),
           "tnz_fraction": float(ep.tnz_decisions.sum() / (steps * n)),
           "tnz_last_window": tnz_w / (steps_w * n) if steps_w else float("nan"),
           "deviant_tnz_fraction": float(ep.tnz_decisions[:k].mean() / steps),
           "n_huddles_end": float(m["n_huddles"]), "density_end": float(m["largest_density_per_m2"]),
           "fraction_in_largest_end": float(m["fraction_in_largest"]),
           "n_huddles_last_window": float(np.mean([s["n_huddles"] for s in win])) if win else float("nan"),
           "density_last_window": float(np.mean(dens)) if dens else float("nan"),
           "fraction_in_largest_last_window": float(np.mean([s["fraction_in_largest"] for s in win]))
           if win else float("nan"),
           "time_to_form_s": float(formed), "distance_m": float(ep.distance.mean()),
           "walking_speed_median": float(np.median(moving)) if moving.size else 0.0,
           "walking_speed_p90": float(np.quantile(moving, 0.9)) if moving.size else 0.0,
           "moving_fraction": float(moving.size / sp.size), "heat_loss_gini": gini(per_bird),
           "group_spread_w": float(np.ptp(groups_w)) if models else float("nan"),
           "boundary_share": acc["near"] / (steps * n), "fringe_share": acc["outside"] / (steps * n), "simulated_s": float(sim.time), "wall_s": ep.wall_s}
    times_a = np.asarray(ep.record_times)
    # ground-frame positions: on open ice the frame follows the colony (huddle_env.sim.frame), so a record's
    # positions are in the frame of its time; its offset returns them to the ground
    pos_a = np.asarray(ep.record_positions) + np.asarray(ep.record_frame_offsets)[:, None, :]
    if models:  # each group's heat loss per bird, W (the group effect: tables.group_effect_table)
        row["group_heat_loss_w"] = groups_w
    row.update(episode_dynamics(scene, sim.weather, times_a, pos_a, w_start))
    arrays = {"times": times_a, "positions": pos_a, "t_wc": sim.t_wc.copy(),
              "wind_speed": sim.wind_speed_field().astype(np.float32),
              "extent": np.array([lx, ly, scene.domain.grid_spacing]),
              "field_length": np.array(scene.domain.physical_length)}
    env.close()
    return {"row": row, "series": series, "arrays": arrays}
