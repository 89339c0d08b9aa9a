"""What a penguin senses: the observation vector and the article's rule as a policy of it.

Kept apart from the environment classes so the table, the bounds and the rule
have one home and import neither gymnasium nor pettingzoo. Every entry is
egocentric — something a bird could sense — and clipped into its bounds.

=====  ==========================  =========  ======================================
index  quantity                    unit       bounds
=====  ==========================  =========  ======================================
0      wind chill T_wc             °C         [-100, 60]
1      exposed temperature T_exp   °C         [-100, 60]
2      local wind u (along x)      m/s        [-60, 60]
3      local wind v (along y)      m/s        [-60, 60]
4      own velocity v_x            m/s        [-max_speed, max_speed]
5      own velocity v_y            m/s        [-max_speed, max_speed]
6      heading to the huddle, x    -          [-1, 1]   (unit vector ê of the drive)
7      heading to the huddle, y    -          [-1, 1]
8      distance to the huddle      m          [0, domain diagonal]
9      local density               birds/m²   [0, ρ_max] (SPH density, h = smoothing_length)
=====  ==========================  =========  ======================================

ρ_max (:func:`density_bound`) bounds the SPH density of birds whose centres are at
least the hard-core distance apart, whatever their number: the bounds, and so a
policy's normalisation, are the same for every colony size.

"The huddle" is what the drive direction points at: the centre of mass of all
penguins (``direction = "global"``, article) or the kernel-weighted local
crowd (``"local"``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from huddle_env.colony import sph, thermal
from huddle_env.scene import Behaviour, Scene


class ObservationEntry(NamedTuple):
    name: str
    unit: str
    low: float
    high: float


#: the spacing :func:`density_bound` assumes, as a fraction of the hard-core distance: the hard core holds to
#: sph.OVERLAP_TOLERANCE (1e-4 m) and the start's 1 mm jitter moves a pair by < 1.5 mm, both < 1 % of 0.55 m
DENSITY_BOUND_SPACING = 0.99


def density_bound(behaviour: Behaviour) -> float:
    """ρ_max, birds/m²: an upper bound of the SPH density Σ_j W(|x_i − x_j|, h) of any number of birds whose
    centres are at least s = 0.99 × hard_core_distance apart (independent of N).

    With N(R) the birds within R of bird i, Σ_j W(r_j) = ∫_0^{2h} N(R) (−W'(R)) dR, and Groemer's packing
    bound for a disc of radius R, N(R) ≤ 2πR²/(√3 s²) + πR/s + 1, integrates in closed form (∫W dA = 1,
    ∫_0^{2h} W dR = 0.75 σ/h, W(0) = σ/h² for the 2-D cubic spline):

        ρ_max = 2/(√3 s²) + 0.75 π σ/(s h) + σ/h²

    (4.10 birds/m² at h = 10 m, hard core 0.55 m; the densest packing, a hexagonal lattice at the hard-core
    distance, reaches 3.82).
    """
    s = DENSITY_BOUND_SPACING * behaviour.hard_core_distance
    h = behaviour.smoothing_length
    sigma = sph.SIGMA_2D
    return 2.0 / (math.sqrt(3.0) * s * s) + 0.75 * math.pi * sigma / (s * h) + sigma / (h * h)


def observation_table(scene: Scene) -> list[ObservationEntry]:
    """The index table above with the scene's numeric bounds."""
    vmax = scene.behaviour.max_speed
    diag = math.hypot(scene.domain.length_x, scene.domain.length_y)
    rho_max = density_bound(scene.behaviour)
    return [
        ObservationEntry("wind chill T_wc", "°C", -100.0, 60.0),
        ObservationEntry("exposed temperature T_exp", "°C", -100.0, 60.0),
        ObservationEntry("local wind u", "m/s", -60.0, 60.0),
        ObservationEntry("local wind v", "m/s", -60.0, 60.0),
        ObservationEntry("own velocity v_x", "m/s", -vmax, vmax),
        ObservationEntry("own velocity v_y", "m/s", -vmax, vmax),
        ObservationEntry("heading to the huddle, x", "-", -1.0, 1.0),
        ObservationEntry("heading to the huddle, y", "-", -1.0, 1.0),
        ObservationEntry("distance to the huddle", "m", 0.0, diag),
        ObservationEntry("local density", "birds/m²", 0.0, rho_max),
    ]


OBS_T_WC, OBS_T_EXP, OBS_WIND_U, OBS_WIND_V, OBS_VX, OBS_VY, OBS_HEAD_X, OBS_HEAD_Y, OBS_DISTANCE, OBS_DENSITY = range(10)
OBS_SIZE = 10


def observation_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    table = observation_table(scene)
    return (np.array([e.low for e in table], dtype=np.float32), np.array([e.high for e in table], dtype=np.float32))


def huddle_target(positions: np.ndarray, behaviour: Behaviour) -> tuple[np.ndarray, np.ndarray]:
    """(unit heading ê (N, 2), distance (N,)) to what the drive points at."""
    e = sph.huddle_direction(positions, mode=behaviour.direction, h=behaviour.smoothing_length)
    if behaviour.direction == "global":
        dist = np.hypot(*(positions.mean(axis=0)[None, :] - positions).T)
    else:
        dist = np.hypot(*(sph.local_crowd_centre(positions, h=behaviour.smoothing_length) - positions).T)
    return e, dist


def build_observations(sim, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, 10) float32 observations of every penguin of a Simulation, clipped into bounds
    (``bounds``: :func:`observation_bounds` of its scene, computed if None)."""
    scene = sim.scene
    low, high = observation_bounds(scene) if bounds is None else bounds
    if scene.behaviour.direction == "global":  # huddle_target's numbers, without its checks (a Simulation's own state)
        e, dist = sph.unit_toward(sim.positions.mean(axis=0)[None, :] - sim.positions, sph.DIRECTION_TOLERANCE)
    else:
        e, dist = huddle_target(sim.positions, scene.behaviour)
    obs = np.empty((sim.n_penguins, OBS_SIZE), dtype=np.float64)
    obs[:, OBS_T_WC] = sim.t_wc
    obs[:, OBS_T_EXP] = sim.t_exp
    obs[:, OBS_WIND_U:OBS_WIND_V + 1] = sim.wind_at_penguins
    obs[:, OBS_VX:OBS_VY + 1] = sim.velocities
    obs[:, OBS_HEAD_X:OBS_HEAD_Y + 1] = e
    obs[:, OBS_DISTANCE] = dist
    obs[:, OBS_DENSITY] = sim.local_density
    return np.clip(obs, low, high).astype(np.float32)


def article_rule_action(obs: np.ndarray, behaviour: Behaviour) -> np.ndarray:
    """The article's rule b(T_wc) ê from observations alone: (N, 10) → (N, 2) actions in [−1, 1].

    Uses only index 0 (T_wc) and 6–7 (heading); the action is the drive in
    units of ``max_drive``, exactly what :meth:`Simulation.rule_drive` returns.
    """
    obs = np.asarray(obs, dtype=np.float64)
    single = obs.ndim == 1
    obs = np.atleast_2d(obs)
    mag = thermal.huddle_drive(obs[:, OBS_T_WC], lower=behaviour.lower_critical_temperature,
                               upper=behaviour.upper_critical_temperature, slope=behaviour.drive_slope,
                               max_drive=behaviour.max_drive)
    act = (np.asarray(mag)[:, None] / behaviour.max_drive) * obs[:, OBS_HEAD_X:OBS_HEAD_Y + 1]
    act = np.clip(act, -1.0, 1.0).astype(np.float32)
    return act[0] if single else act


OBS_README_BEGIN = "<!-- observation-table:begin -->"
OBS_README_END = "<!-- observation-table:end -->"


def observation_markdown(scene: Scene | None = None) -> str:
    """The observation table as Markdown (bounds symbolic where they depend on the scene)."""
    sym = {4: "[-max_speed, max_speed]", 5: "[-max_speed, max_speed]", 8: "[0, domain diagonal]",
           9: "[0, ρ_max] for every N (`density_bound`: from h and the hard core)"}
    rows = ["| index | observation | unit | bounds |", "|---|---|---|---|"]
    for i, e in enumerate(observation_table(scene or Scene.training())):
        bounds = sym.get(i, f"[{e.low:g}, {e.high:g}]")
        rows.append(f"| {i} | {e.name} | {e.unit} | {bounds} |")
    return "\n".join(rows)
