"""The experiment's configuration: conditions, columns, defaults, the seed splits and the env keywords of a config."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

CONDITIONS = ("learned", "learned_capped", "learned_weather", "rule", "rule_fast", "random", "still", "learned_in_rule",
              "rule_in_learned", "br_in_learned", "br1_in_learned", "br_in_rule", "cross_play", "learned_groups")


#: condition → (training mode or None, resident policy, deviant policy of bird 0 (best responses: of birds
#: 0 … br_deviants − 1) or None)
CONDITION_SPEC: dict[str, tuple[str | None, str, str | None]] = {
    "learned": ("shared", "learned", None),
    "learned_capped": ("shared", "learned", None),
    "learned_weather": ("shared", "learned", None),  # trained and validated under weather_training (random weather)
    "rule": (None, "rule", None),
    "rule_fast": (None, "rule", None),
    "random": (None, "random", None),
    "still": (None, "still", None),
    "learned_in_rule": ("focal", "rule", "learned"),
    "rule_in_learned": ("shared", "learned", "rule"),
    "br_in_learned": ("deviants", "learned", "learned"),  # best-response deviants among frozen learned residents
    "br1_in_learned": ("deviants", "learned", "learned"),  # one best-response deviant among them (1 of N)
    "br_in_rule": ("deviants", "rule", "learned"),  # best-response deviants among rule residents
    "cross_play": ("shared", "mixed", None),  # cross_play_groups groups of birds, each a policy of another seed
    "learned_groups": ("groups", "mixed", None),  # cross_play_groups policies trained together, one per group
}


#: the training runs a trained condition uses (rule_in_learned evaluates the ``learned`` runs)
TRAIN_RUN_OF = {"learned": "learned", "learned_capped": "learned_capped", "learned_weather": "learned_weather",
                "learned_in_rule": "focal",
                "rule_in_learned": "learned", "br_in_learned": "br_learned",
                "br1_in_learned": "br1_learned", "br_in_rule": "br_rule", "cross_play": "learned",
                "learned_groups": "groups"}

#: training run kinds of the deviants mode: the residents they learn among
BR_RESIDENTS = {"br_learned": "learned", "br1_learned": "learned", "br_rule": "rule"}


#: best-response run kinds with one deviant whatever ``br_deviants`` says (1 of N)
ONE_DEVIANT = {"br1_learned"}


def deviants_of(kind: str, cfg: dict[str, Any]) -> int:
    """How many birds learn in a training run kind's episodes: ``br_deviants`` for the best responses, one for
    :data:`ONE_DEVIANT` and for every other kind."""
    return int(cfg["br_deviants"]) if kind in BR_RESIDENTS and kind not in ONE_DEVIANT else 1


#: dynamics measures over the recorded positions (huddle_env.analysis: turnover, residence_times over the whole
#: record; perimeter renewal, perimeter flow toward leeward, the along-wind wave and the huddle's drift (its angle off
#: downwind, 0 … 180°) over the last window; after a turn of the wind, how long its drift takes to follow, s)
DYNAMICS_COLUMNS = ["turnover_per_bird_hour", "interior_residence_median_s", "perimeter_renewed",
                    "leeward_flow_mm_s", "wave_speed_mm_s", "wave_correlation", "drift_off_wind_deg",
                    "drift_follows_s"]


METRICS = ["heat_loss_w", "deviant_heat_loss_w", "resident_heat_loss_w", "deviant_minus_resident_w",
           "group_spread_w", "reward_per_step", "deviant_reward_per_step", "tnz_fraction", "tnz_last_window", "deviant_tnz_fraction",
           "n_huddles_end", "density_end", "fraction_in_largest_end", "n_huddles_last_window",
           "density_last_window", "fraction_in_largest_last_window", "time_to_form_s", "distance_m",
           "walking_speed_median", "walking_speed_p90", "moving_fraction", "heat_loss_gini", "boundary_share",
           "fringe_share", *DYNAMICS_COLUMNS, "simulated_s", "wall_s"]


CSV_COLUMNS = ["condition", "field", "numerics", "train_seed", "eval_seed", "checkpoint", *METRICS]


#: config keys a resumed run may change: where things go, how many processes, which conditions and test fields,
#: the best-response deviants, the weather of learned_weather (each episode is keyed by its condition, seeds, scene and
#: options, so adding one reuses the others and a changed one runs again; a finished training run made with other
#: arguments is refused, protocol.check_same_run)
RESUME_FREE = ("out", "results_dir", "jobs", "comment", "scene_candidates", "scene_pilot_seeds", "cost_timesteps",
               "conditions", "test_fields", "name", "br_deviants", "br_seeds", "weather_training")


DEFAULTS: dict[str, Any] = {
    "name": "selfish_experiment",  # the results files: <name>.{md,csv}, <name>_*.png, <name>_models/, ...
    "out": "runs/selfish_experiment",
    "results_dir": "benchmarks/results",
    "scene": {"preset": "training", "n_penguins": 30, "decision_interval": 5.0, "max_cycles": None, "overrides": {}},
    "train": {"shared": {"timesteps": 1_000_000, "n_envs": 1, "workers": 1, "ppo": {}},
              "focal": {"timesteps": 100_000, "n_envs": 1, "ppo": {}},
              "deviants": {"timesteps": 100_000, "ppo": {}},
              "groups": {"timesteps": 1_000_000, "ppo": {}},  # agent-steps of the colony (every group's)
              "obs_norm": "running", "checkpoint_every": 10},
    "conditions": list(CONDITIONS),
    "train_seeds": [0, 1, 2, 3, 4],
    "focal_seeds": None,  # default: the training seeds
    # best-response runs (deviants mode): br_seeds[i] learns among the residents of train_seeds[i]
    "br_seeds": None,  # default: 200 + the training seeds
    "br_deviants": 1,
    # cross_play and learned_groups: the birds in this many contiguous groups of (nearly) equal size; cross_play's
    # unit i gives them the policies of train_seeds[i], [i + 1], … (trained apart), learned_groups' run of
    # train_seeds[i] one policy per group, trained together (agents.groups)
    "cross_play_groups": 4,
    "validation_seeds": [1000, 1001, 1002],
    "test_seeds": list(range(2000, 2010)),
    # test fields: name → scene fields the test episodes change from the training scene ({} = the training
    # scene itself; e.g. {"numerics": "default"} tests on the default numerics); every condition is tested on each
    "test_fields": {"train": {}},
    "jobs": 1,
    "record_every": 60.0,
    "boundary_margin_m": 2.0,
    "last_window_s": 1800.0,
    "moving_speed_m_s": 0.001,
    "speed_statistic": "walking_speed_p90",
    "speed_match_slopes": 6,
    "copy_models_max_bytes": 5_000_000,
    "scene_candidates": {},
    # learned_weather: the scene fields its runs train and choose their checkpoint with (the weather drawn from
    # each reset's seed; on open ice a turning wind needs cross_fringe_length > 0 and a field that wide)
    "weather_training": {"weather": "random"},
    "scene_pilot_seeds": [3000, 3001],
    "cost_timesteps": {"shared": 3840, "focal": 256},
}


# ------------------------------------------------------------------ config
def load_config(path: str | Path | None = None, **overrides: Any) -> dict[str, Any]:
    """DEFAULTS, updated by the JSON file at ``path`` and then by ``overrides`` (top-level keys)."""
    cfg = json.loads(json.dumps(DEFAULTS))
    if path is not None:
        given = json.loads(Path(path).read_text())
        unknown = sorted(set(given) - set(DEFAULTS) - {"comment"})
        if unknown:
            raise ValueError(f"config {path}: unknown key(s) {unknown}; allowed: {sorted(DEFAULTS)}")
        for k, v in given.items():
            if isinstance(v, dict) and isinstance(cfg.get(k), dict) and k not in ("scene_candidates", "test_fields"):
                cfg[k] = {**cfg[k], **v}
            else:
                cfg[k] = v
    cfg.update({k: v for k, v in overrides.items() if v is not None})
    bad = [c for c in cfg["conditions"] if c not in CONDITIONS]
    if bad:
        raise ValueError(f"conditions: {bad} not known; choose from {list(CONDITIONS)}")
    if cfg["focal_seeds"] is None:
        cfg["focal_seeds"] = list(cfg["train_seeds"])
    if cfg["br_seeds"] is None:
        cfg["br_seeds"] = [200 + int(s) for s in cfg["train_seeds"]]
    wants_br = any(TRAIN_RUN_OF.get(c) in BR_RESIDENTS for c in cfg["conditions"])
    if wants_br and len(cfg["br_seeds"]) != len(cfg["train_seeds"]):
        raise ValueError(f"br_seeds must pair with train_seeds one to one; got {len(cfg['br_seeds'])} for "
                         f"{len(cfg['train_seeds'])}")
    g = cfg["cross_play_groups"]
    if isinstance(g, bool) or not isinstance(g, int) or not 2 <= g <= len(cfg["train_seeds"]):
        if "cross_play" in cfg["conditions"]:
            raise ValueError(f"cross_play_groups must be an integer in [2, {len(cfg['train_seeds'])}] (the training "
                             f"seeds); got {g!r}")
    if "learned_groups" in cfg["conditions"] and (isinstance(g, bool) or not isinstance(g, int) or g < 2):
        raise ValueError(f"cross_play_groups must be an integer >= 2 (learned_groups: one policy per group); got {g!r}")
    k = cfg["br_deviants"]
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"br_deviants must be an integer >= 1 (birds 0 … br_deviants − 1); got {k!r}")
    if cfg["speed_statistic"] not in ("walking_speed_median", "walking_speed_p90"):
        raise ValueError(f"speed_statistic must be walking_speed_median or walking_speed_p90; got {cfg['speed_statistic']!r}")
    if not isinstance(cfg["speed_match_slopes"], int) or cfg["speed_match_slopes"] < 2:
        raise ValueError(f"speed_match_slopes must be an integer >= 2; got {cfg['speed_match_slopes']!r}")
    tf = cfg["test_fields"]
    if not isinstance(tf, dict) or not tf or not all(isinstance(k, str) and k.isidentifier() and isinstance(v, dict)
                                                     for k, v in tf.items()):
        raise ValueError(f"test_fields must map names (identifiers) to dicts of scene fields; got {tf!r}")
    wt = cfg["weather_training"]
    if not isinstance(wt, dict) or "weather" not in wt:
        raise ValueError(f"weather_training must be a dict of scene fields naming the weather; got {wt!r}")
    if not isinstance(cfg["name"], str) or not cfg["name"].isidentifier():
        raise ValueError(f"name must be an identifier (it names the results files); got {cfg['name']!r}")
    if not isinstance(cfg["jobs"], int) or cfg["jobs"] < 1:
        raise ValueError(f"jobs must be an integer >= 1; got {cfg['jobs']!r}")
    return cfg


def train_mode(kind: str) -> str:
    """The ``agents.train --mode`` of a training run kind."""
    return kind if kind in ("focal", "groups") else ("deviants" if kind in BR_RESIDENTS else "shared")


#: the keys of a config's ``train`` that are training modes (the others, e.g. obs_norm, apply to every mode)
TRAIN_MODES = ("shared", "focal", "deviants", "groups")


def resume_views(mine: dict[str, Any], theirs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """What a resumed run must share with the stored one: the configs less :data:`RESUME_FREE`, less every key at
    its default (a key added to the defaults later does not block a resume), and of ``train`` the settings every
    mode shares and those of the training modes both configs' conditions use (a mode a new condition brings is
    like the condition: its runs are new)."""
    def view(cfg: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in cfg.items() if k not in RESUME_FREE and v != DEFAULTS.get(k, object())}

    def modes(cfg: dict[str, Any]) -> set[str]:
        return {train_mode(TRAIN_RUN_OF[c]) for c in cfg.get("conditions", []) if c in TRAIN_RUN_OF}

    a, b = view(mine), view(theirs)
    ta, tb = mine.get("train", {}), theirs.get("train", {})
    both = modes(mine) & modes(theirs)
    a["train"] = {k: v for k, v in ta.items() if k in tb and (k not in TRAIN_MODES or k in both)}
    b["train"] = {k: v for k, v in tb.items() if k in ta and (k not in TRAIN_MODES or k in both)}
    return a, b


def env_kwargs(scene_cfg: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """HuddleParallelEnv keywords of a scene entry of the config (``extra`` scene fields win)."""
    kw: dict[str, Any] = {"scene": scene_cfg.get("preset", "training"),
                          "decision_interval": float(scene_cfg.get("decision_interval", 5.0))}
    if scene_cfg.get("n_penguins") is not None:
        kw["n_penguins"] = int(scene_cfg["n_penguins"])
    if scene_cfg.get("max_cycles") is not None:
        kw["max_cycles"] = int(scene_cfg["max_cycles"])
    for k, v in {**scene_cfg.get("overrides", {}), **extra}.items():
        kw[k] = tuple(v) if isinstance(v, list) else v
    return kw


def n_penguins_of(scene_cfg: dict[str, Any]) -> int:
    from huddle_env.envs.parallel import HuddleParallelEnv

    return len(HuddleParallelEnv(**env_kwargs(scene_cfg)).possible_agents)


def training_reset_seeds(mode: str, seed: int, n_envs: int, n_penguins: int) -> set[int]:
    """Every integer reset seed a training run of ``agents.train --seed seed`` can hand its envs:
    ``VecEnv.seed(s)`` gives sub-env k the seed s + k (shared: n_envs × N sub-envs; focal: n_envs; deviants:
    one env, reset with the seed of sub-env 0; groups: one colony, reset with group 0's, the run's seed)."""
    n = n_envs * n_penguins if mode == "shared" else (1 if mode in ("deviants", "groups") else n_envs)
    return set(range(seed, seed + n))


def check_weather_training(cfg: dict[str, Any]) -> None:
    """ValueError (naming ``weather_training``) unless the scene learned_weather trains in can be built: on open
    ice a turning wind needs a field wide enough for its band across y."""
    if "learned_weather" not in cfg["conditions"]:
        return
    from huddle_env.envs.parallel import HuddleParallelEnv

    try:
        HuddleParallelEnv(**env_kwargs(cfg["scene"], **cfg["weather_training"]))
    except ValueError as err:
        raise ValueError(f"weather_training {cfg['weather_training']!r}: {err}") from None


def check_seed_splits(cfg: dict[str, Any]) -> dict[str, list[int]]:
    """Raise ValueError unless training, validation and test start seeds are disjoint; returns the splits."""
    n = n_penguins_of(cfg["scene"])
    val, test = set(cfg["validation_seeds"]), set(cfg["test_seeds"])
    if len(val) != len(cfg["validation_seeds"]) or len(test) != len(cfg["test_seeds"]):
        raise ValueError("validation_seeds and test_seeds must not repeat a seed")
    if not val or not test:
        raise ValueError("validation_seeds and test_seeds must each hold at least one seed")
    if val & test:
        raise ValueError(f"validation and test seeds overlap: {sorted(val & test)[:5]}")
    train: set[int] = set()
    br = cfg["br_seeds"] if any(TRAIN_RUN_OF.get(c) in BR_RESIDENTS for c in cfg["conditions"]) else []
    groups = cfg["train_seeds"] if "learned_groups" in cfg["conditions"] else []
    for mode, seeds in (("shared", cfg["train_seeds"]), ("focal", cfg["focal_seeds"]), ("deviants", br),
                        ("groups", groups)):
        for s in seeds:
            train |= training_reset_seeds(mode, int(s), int(cfg["train"].get(mode, {}).get("n_envs", 1)), n)
    for name, split in (("validation", val), ("test", test)):
        if train & split:
            raise ValueError(f"training reset seeds overlap the {name} seeds: {sorted(train & split)[:5]}; "
                             f"training seed s uses s … s + n_envs·N − 1 (N = {n})")
    pilot = set(cfg.get("scene_pilot_seeds") or [])
    if pilot & test:
        raise ValueError(f"scene_pilot_seeds overlap the test seeds: {sorted(pilot & test)[:5]}")
    return {"train": sorted(train), "validation": sorted(val), "test": sorted(test)}


def resampling_unit(rows: list[dict[str, Any]]) -> str:
    """The unit the intervals resample: training seeds, or test seeds for conditions without training."""
    return "eval_seed" if all(r["train_seed"] < 0 for r in rows) else "train_seed"
