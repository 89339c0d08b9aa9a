"""What a run costs, known before it starts, and the limits it must keep (docs/parameters.md, "Limits").

:func:`estimate` counts, from a scene alone, the work of a run: coupling steps and body sub-steps per
decision and per run, an upper bound of the wind's steps and pressure solves in its spin-up and in one
refresh, the grid cells, the birds and the memory the solvers hold. :func:`check` refuses a scene whose
count exceeds a limit of :data:`LIMITS` with one line naming the field, its value and the count::

    body_dt = 1e-09 s gives 5e+09 body sub-steps per 5-s decision (1e+09 per simulated s); at most 1000 per
    simulated s (limit body_steps_per_second; raise it with huddle_env.limits.raise_limits(...) or
    HUDDLE_ENV_LIMITS=body_steps_per_second=...)

:class:`~huddle_env.scene.Scene` runs :func:`check` when it is built, so a refused scene allocates nothing;
the environments run it again with their decision interval. A user who means a larger run raises a limit
explicitly: ``huddle_env.limits.raise_limits(penguins=50_000)`` (for the process), ``with
huddle_env.limits.raised(penguins=50_000): ...`` (for a block), or the environment variable
``HUDDLE_ENV_LIMITS="penguins=50000,coupling_steps_per_run=1e8"`` (read at import: the CLIs and their worker
processes).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Limit:
    """One documented limit: its default, unit and why it is there."""

    name: str
    default: float
    unit: str
    reason: str


#: Every limit, with its default and its reason (the table of docs/parameters.md, "Limits").
LIMIT_TABLE: tuple[Limit, ...] = (
    Limit("penguins", 20_000, "birds",
          "n_penguins: the environments hold one agent name, space and observation row per bird, and every "
          "body sub-step is linear in N; twice the 10 000-bird colony of benchmarks/scaling.py"),
    Limit("grid_cells", 20_000_000, "cells",
          "the wind and temperature grids: each field is one float64 per cell and the solvers hold tens of "
          "them (the memory estimate); the paper scene at 0.125 m has 3.2e5"),
    Limit("memory_gib", 16, "GiB",
          "the estimated memory of the solvers' fields and the bodies' neighbour list, before any is allocated"),
    Limit("body_steps_per_second", 1000, "body sub-steps per simulated s",
          "coupling_dt / body_dt per coupling step: body_dt >= 1 ms (the article steps the bodies at 20 ms)"),
    Limit("coupling_steps_per_second", 1000, "coupling steps per simulated s",
          "coupling_dt >= 1 ms (the article's step is 20 ms)"),
    Limit("coupling_steps_per_run", 10_000_000, "coupling steps",
          "duration / coupling_dt: the reference configuration's 2-h run takes 3.6e5"),
    Limit("coupling_steps_per_decision", 3600, "coupling steps",
          "an environment's decision_interval / coupling_dt: one decision returns within bounded work"),
    Limit("heat_steps_per_advance", 2_000_000, "temperature steps",
          "an explicit heat_advection's adaptive steps in one temperature advance (heat_every coupling steps) "
          "at the wind's speed bound; the implicit scheme takes one"),
    Limit("wind_solves_per_advance", 2_000_000, "pressure solves",
          "an upper bound of the wind's steps (at the solver's speed bound, 20 x the inflow) times "
          "projection_iterations, plus wind_settle_passes, in the spin-up or in one refresh"),
)

LIMITS: dict[str, float] = {lim.name: lim.default for lim in LIMIT_TABLE}
_DEFAULTS = dict(LIMITS)

#: the environment variable read at import: ``name=value`` pairs separated by commas
ENV_VAR = "HUDDLE_ENV_LIMITS"

#: the wind solver's speed bound as a multiple of the inflow (WindSolver.SPEED_BOUND_FACTOR): the fastest
#: face the estimate assumes
WIND_SPEED_FACTOR = 20.0
#: float64 fields per grid cell the estimate counts for the wind and temperature solvers together
FIELDS_PER_CELL = 64
#: the decision the scene's own check names (the environments' default decision_interval), s
DEFAULT_DECISION = 5.0


def _parse(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"limit {name} must be a number; got {value!r}")
    try:
        v = float(value)
    except ValueError:
        raise ValueError(f"limit {name} must be a number; got {value!r}") from None
    if not (v > 0) or math.isnan(v):
        raise ValueError(f"limit {name} must be a number > 0 (inf: no limit); got {value!r}")
    return v


def raise_limits(**values: Any) -> None:
    """Set limits by name for this process (``penguins=50_000``, ``body_steps_per_second=math.inf``)."""
    for name, value in values.items():
        if name not in LIMITS:
            raise ValueError(f"unknown limit {name!r}; limits: {', '.join(LIMITS)}")
        LIMITS[name] = _parse(value, name)


@contextlib.contextmanager
def raised(**values: Any) -> Iterator[None]:
    """:func:`raise_limits` for the duration of a ``with`` block."""
    saved = dict(LIMITS)
    try:
        raise_limits(**values)
        yield
    finally:
        LIMITS.clear()
        LIMITS.update(saved)


def reset_limits() -> None:
    """Every limit back to its documented default."""
    LIMITS.clear()
    LIMITS.update(_DEFAULTS)


def _from_environment() -> None:
    text = os.environ.get(ENV_VAR, "").strip()
    if not text:
        return
    for item in text.split(","):
        name, sep, value = item.strip().partition("=")
        if not sep:
            raise ValueError(f"{ENV_VAR}: expected name=value pairs separated by commas; got {item!r}")
        raise_limits(**{name.strip(): value.strip()})


_from_environment()


def _how(name: str) -> str:
    return (f"limit {name}; raise it with huddle_env.limits.raise_limits({name}=...) or "
            f"{ENV_VAR}={name}=...")


def _g(x: float) -> str:
    return f"{x:.3g}"


@dataclass(frozen=True)
class Estimate:
    """The cost of a run of a scene, counted before it starts (:func:`estimate`)."""

    decision_interval: float
    birds: int
    cells: int
    coupling_steps_per_decision: int
    body_steps_per_coupling_step: int
    body_steps_per_decision: int
    coupling_steps_per_run: int
    body_steps_per_run: int
    #: upper bounds of the wind's steps and pressure solves (0 in a calm scene)
    wind_steps_per_second: float
    wind_solves_spinup: float
    wind_solves_per_refresh: float
    wind_refreshes_per_decision: int
    memory_bytes: float

    @property
    def wind_solves_first_decision(self) -> float:
        """An upper bound of the wind's pressure solves from building the simulation to its first decision."""
        return self.wind_solves_spinup + self.wind_refreshes_per_decision * self.wind_solves_per_refresh


def _fastest_wind(scene) -> float:
    """The fastest far-field wind of a scene's run, m/s: wind_speed, or the weather's fastest
    (``Air.fastest_wind``)."""
    return float(getattr(scene.air, "fastest_wind", scene.air.wind_speed))


def _wind_steps_per_second(scene) -> float:
    """Wind steps per simulated s of marching at the solver's speed bound (WindSolver.stable_time_step)."""
    a, nm = scene.air, scene.numerics
    if a.wind_speed == 0.0:
        return 0.0
    h, nu = scene.domain.grid_spacing, a.eddy_viscosity
    u = WIND_SPEED_FACTOR * _fastest_wind(scene)
    if nm.wind_advection == "hybrid":
        d = 2.0 * max(nu, 0.5 * u * h)
        rate = 2.0 * d / (h * h)
    else:
        rate = 4.0 * u / h + 4.0 * nu / (h * h)
    return rate / nm.wind_cfl


def estimate(scene, decision_interval: float = DEFAULT_DECISION) -> Estimate:
    """The cost of a run of ``scene`` with decisions of ``decision_interval`` s (see the module docstring)."""
    d, p, b, nm = scene.domain, scene.penguins, scene.behaviour, scene.numerics
    nx, ny = d.shape
    cells = nx * ny
    n = p.n_penguins
    dt = nm.coupling_dt
    per_decision = max(1, math.ceil(decision_interval / dt - 1e-9))
    n_sub = max(1, math.ceil(dt / nm.body_dt - 1e-9))
    per_run = max(1, math.ceil(nm.duration / dt - 1e-9))
    rate = _wind_steps_per_second(scene)
    its = nm.projection_iterations
    if rate == 0.0:
        spin = refresh = 0.0
        refreshes = 0
    else:
        spin = math.ceil(nm.wind_spinup_time * rate) * its
        if nm.wind_refresh_interval == 0.0:  # marched every coupling step
            refresh = math.ceil(dt * rate) * its
            refreshes = per_decision
        else:
            refresh = math.ceil(nm.wind_settle_time * rate) * its + nm.wind_settle_passes
            refreshes = min(per_decision, math.ceil(per_decision * dt / nm.wind_refresh_interval) + 1)
    # the Verlet list's pairs: the birds within contact_distance + skin, at most the densest packing
    reach = b.contact_distance + nm.neighbour_skin
    s = b.hard_core_distance
    per_bird = min(n, 2 * math.pi * reach * reach / (math.sqrt(3) * s * s) + math.pi * reach / s + 1)
    memory = 8.0 * FIELDS_PER_CELL * cells + 16.0 * n * per_bird + 400.0 * n
    return Estimate(decision_interval=float(decision_interval), birds=n, cells=cells,
                    coupling_steps_per_decision=per_decision, body_steps_per_coupling_step=n_sub,
                    body_steps_per_decision=per_decision * n_sub, coupling_steps_per_run=per_run,
                    body_steps_per_run=per_run * n_sub, wind_steps_per_second=rate, wind_solves_spinup=spin,
                    wind_solves_per_refresh=refresh, wind_refreshes_per_decision=refreshes, memory_bytes=memory)


def capacity(scene) -> float:
    """How many bodies the scene's placement can hold at most (before any is placed): the densest packing at
    the hard-core distance in the domain (Groemer's bound for random placement in its region, at 1.5 x the
    contact distance, as :func:`huddle_env.colony.placement.initial_positions` places them)."""
    d, p, b = scene.domain, scene.penguins, scene.behaviour
    r = p.body_radius
    if p.placement == "random":
        x0, x1, y0, y1 = p.placement_region
        w, h, s = x1 - x0 - 2 * r, y1 - y0 - 2 * r, 1.5 * b.contact_distance
        if w <= 0 or h <= 0:
            return 1.0
        return 2 * w * h / (math.sqrt(3) * s * s) + (w + h) / s + 1
    m = max(r, d.open_boundary_margin)
    w, h, s = max(0.0, d.length_x - 2 * m) + b.hard_core_distance, max(0.0, d.length_y - 2 * r) \
        + b.hard_core_distance, b.hard_core_distance
    return 2 * w * h / (math.sqrt(3) * s * s) + (w + h) / s + 1


def check(scene, decision_interval: float | None = None, placement: bool = False) -> Estimate:
    """:func:`estimate`, refused with one ``ValueError`` line past a limit of :data:`LIMITS`. ``decision_interval``:
    an environment's (its coupling steps per decision are then limited too); None: the scene's own check,
    which names a 5-s decision in its messages. ``placement``: also the bird count against the placement's
    :func:`capacity` (what a simulation or an environment checks before placing anyone; a scene alone is not
    refused for it, so that fields can be replaced one at a time)."""
    di = DEFAULT_DECISION if decision_interval is None else decision_interval
    nm = scene.numerics
    n = scene.penguins.n_penguins
    lim = LIMITS
    if n > lim["penguins"]:
        raise ValueError(f"n_penguins = {n} is more than {_g(lim['penguins'])} birds ({_how('penguins')})")
    cap = capacity(scene) if placement else math.inf
    if n > cap:
        where = (f"placement_region {scene.penguins.placement_region}" if scene.penguins.placement == "random"
                 else f"the {scene.domain.length_x} m x {scene.domain.length_y} m domain")
        raise ValueError(f"n_penguins = {n} does not fit {where} with placement={scene.penguins.placement!r}: "
                         f"it holds at most {int(cap)} bodies")
    est = estimate(scene, di)
    if est.cells > lim["grid_cells"]:
        raise ValueError(f"grid_spacing = {scene.domain.grid_spacing} m gives {_g(est.cells)} cells on "
                         f"{scene.domain.length_x} m x {scene.domain.length_y} m; at most {_g(lim['grid_cells'])} "
                         f"({_how('grid_cells')})")
    if est.memory_bytes > lim["memory_gib"] * 2 ** 30:
        raise ValueError(f"this scene's solvers would hold about {est.memory_bytes / 2**30:.3g} GiB "
                         f"({_g(est.cells)} cells, n_penguins = {n}, neighbour_skin = {nm.neighbour_skin} m); at most "
                         f"{lim['memory_gib']:.3g} GiB ({_how('memory_gib')})")
    if 1.0 / nm.coupling_dt > lim["coupling_steps_per_second"]:
        raise ValueError(f"coupling_dt = {nm.coupling_dt:g} s gives {_g(est.coupling_steps_per_decision)} coupling "
                         f"steps per {di:g}-s decision ({_g(1.0 / nm.coupling_dt)} per simulated s); at most "
                         f"{_g(lim['coupling_steps_per_second'])} per simulated s ({_how('coupling_steps_per_second')})")
    sub_rate = est.body_steps_per_coupling_step / nm.coupling_dt
    if sub_rate > lim["body_steps_per_second"] * (1 + 1e-9):
        raise ValueError(f"body_dt = {nm.body_dt:g} s gives {_g(est.body_steps_per_decision)} body sub-steps per "
                         f"{di:g}-s decision ({_g(sub_rate)} per simulated s); at most "
                         f"{_g(lim['body_steps_per_second'])} per simulated s ({_how('body_steps_per_second')})")
    if est.coupling_steps_per_run > lim["coupling_steps_per_run"]:
        raise ValueError(f"duration = {nm.duration:g} s gives {_g(est.coupling_steps_per_run)} coupling steps of "
                         f"{nm.coupling_dt:g} s; at most {_g(lim['coupling_steps_per_run'])} "
                         f"({_how('coupling_steps_per_run')})")
    if decision_interval is not None and est.coupling_steps_per_decision > lim["coupling_steps_per_decision"]:
        raise ValueError(f"decision_interval = {decision_interval:g} s gives {_g(est.coupling_steps_per_decision)} "
                         f"coupling steps of {nm.coupling_dt:g} s per decision; at most "
                         f"{_g(lim['coupling_steps_per_decision'])} ({_how('coupling_steps_per_decision')})")
    cap_w = lim["wind_solves_per_advance"]
    if est.wind_solves_spinup > cap_w or est.wind_solves_per_refresh > cap_w:
        spin = est.wind_solves_spinup > cap_w
        n_w = est.wind_solves_spinup if spin else est.wind_solves_per_refresh
        if not spin and nm.wind_settle_passes > 0.5 * cap_w:
            what, value, unit = "wind_settle_passes", nm.wind_settle_passes, "passes"
        elif nm.wind_cfl < 0.05:
            what, value, unit = "wind_cfl", nm.wind_cfl, "(cfl)"
        elif nm.projection_iterations > 1:
            what, value, unit = "projection_iterations", nm.projection_iterations, "per step"
        elif spin:
            what, value, unit = "wind_spinup_time", nm.wind_spinup_time, "s"
        elif nm.wind_refresh_interval == 0.0:
            what, value, unit = "coupling_dt", nm.coupling_dt, "s"
        else:
            what, value, unit = "wind_settle_time", nm.wind_settle_time, "s"
        raise ValueError(f"{what} = {value:g} {unit} gives up to {_g(n_w)} wind pressure solves in "
                         f"{'the spin-up' if spin else 'one refresh'} ({_g(est.wind_steps_per_second)} wind steps per "
                         f"simulated s at wind_speed = {_fastest_wind(scene):g} m/s, grid_spacing = "
                         f"{scene.domain.grid_spacing:g} m, wind_cfl = {nm.wind_cfl:g}, eddy_viscosity = "
                         f"{scene.air.eddy_viscosity:g} m²/s); at most {_g(cap_w)} ({_how('wind_solves_per_advance')})")
    if nm.heat_advection != "implicit":
        h, kappa = scene.domain.grid_spacing, scene.air.eddy_diffusivity
        u = WIND_SPEED_FACTOR * _fastest_wind(scene)
        steps = nm.heat_every * nm.coupling_dt * (2.0 * u / h + 4.0 * kappa / (h * h)) / nm.heat_cfl
        if steps > lim["heat_steps_per_advance"]:
            raise ValueError(f"heat_advection = {nm.heat_advection!r} with heat_cfl = {nm.heat_cfl:g} gives up to "
                             f"{_g(steps)} temperature steps per advance of {nm.heat_every} coupling steps; at most "
                             f"{_g(lim['heat_steps_per_advance'])} ({_how('heat_steps_per_advance')})")
    return est


def limits_table() -> str:
    """Markdown table of :data:`LIMIT_TABLE`: name, default, unit, reason."""
    rows = ["| limit | default | unit | what it bounds, and why |", "|---|---|---|---|"]
    for lim in LIMIT_TABLE:
        rows.append(f"| `{lim.name}` | {lim.default:.6g} | {lim.unit} | {lim.reason} |")
    return "\n".join(rows)


LIMITS_BEGIN = "<!-- run-limits:begin (generated by `python benchmarks/readme.py`) -->"
LIMITS_END = "<!-- run-limits:end -->"
