"""Scenes: frozen descriptions of a run (domain, air, penguins, behaviour, numerics).

Every model parameter has exactly one home here, with its unit, its default and
its source beside it (``field(metadata=...)``); :func:`parameter_table`
renders them as the Markdown table of docs/model.md (and README); :func:`default` gives a
field's default to the modules whose functions take the parameter as a keyword.
Sources are one of:

- ``article``: Gu, Christian & Woodson (2018), PLoS ONE 13(8): e0203231;
- ``field data``: published field observations of emperor penguins;
- ``assumption``: the article does not state it; this project's choice;
- ``calibration``: chosen by measurement against the article's targets (docs/model.md,
  "Calibration targets"; docs/calibration.md has the value, the reason and the outcome);
- ``numerics``: a numerical setting, not a model parameter.

Build a scene with a preset and override any field by name::

    scene = Scene.paper(n_penguins=200)
    scene = Scene.training(n_penguins=20, air_temperature=-40.0)
    scene = scene.replace(wind_refresh_interval=0.0)

Unknown names and invalid values raise ``ValueError`` naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from huddle_env import limits as _limits
from huddle_env import weather as _weather


def _p(default: Any, unit: str, source: str, doc: str, check: Any = None, bounds: Any = None) -> Any:
    """A scene field: default, unit, source, one-line meaning, a validity rule and, where physics or the
    model's validity sets one, its range ``bounds = (low, high, reason)`` (inclusive; :data:`RANGES`)."""
    return field(default=default, metadata={"unit": unit, "source": source, "doc": doc, "check": check,
                                            "bounds": bounds})


#: absolute zero, °C
ABSOLUTE_ZERO = -273.15
#: the air temperatures the model is meant for, °C: the coldest air measured on Earth (-89.2 °C, Vostok)
#: rounded down, to 40 °C, above which the birds gain heat from the air rather than lose it; the wind-chill
#: index is charted to -50 °C and applies no chill above 10 °C (huddle_env.colony.thermal)
AIR_TEMPERATURE_RANGE = (-90.0, 40.0)
#: the exposure temperatures the observations hold, °C (huddle_env.envs.observations: T_wc and T_exp in
#: [-100, 60]): thresholds on T_wc outside it could never be crossed
THRESHOLD_RANGE = (-100.0, 60.0)
#: the most refresh-schedule intervals one coupling step may pass (wind_refresh_interval >= coupling_dt / this):
#: the schedule is advanced interval by interval
MAX_REFRESHES_PER_STEP = 1000
#: the local wind the observations hold, m/s (huddle_env.envs.observations: u and v in [-60, 60])
MAX_WIND_SPEED = 60.0
#: weather="random" (huddle_env.weather.random_schedule): from the scene's wind_speed and air_temperature at
#: t = 0, a row every ``interval`` s, each with a speed (m/s) and an air temperature (°C) drawn uniformly from
#: these ranges and, on open ice, a direction turned from the last by a draw from ``turn`` (degrees); on the
#: walled box the direction stays 0. Assumption: the spread of winter weather at an emperor colony (winds of a
#: few to 20 m/s, air of -40 to -5 °C, a wind that can turn by a quarter in ten minutes), for training policies
#: that cope with weather, not a climatology.
WEATHER_RANDOM: dict[str, Any] = {"interval": 600.0, "speed": (2.0, 20.0), "air_temperature": (-40.0, -5.0),
                                  "turn": (-90.0, 90.0)}
WEATHER_DOC = ("the weather over the run: None (constant: wind_speed from the west, air_temperature), a "
               "piecewise-linear schedule of rows (t, speed, direction, air_temperature) in s, m/s, degrees, °C "
               "(direction: where the wind blows toward, counter-clockwise from +x, 0 = the west wind; times "
               "rising from 0; its first row sets wind_speed and air_temperature), a CSV file of them (header "
               "t_s,speed_m_s,direction_deg,air_temperature_c), or 'random': a schedule drawn per run from its seed "
               "within WEATHER_RANDOM; the walled box takes direction 0 only (huddle_env.weather; docs/weather.md)")


def _check(section: str, f: dataclasses.Field, value: Any) -> Any:
    rule = f.metadata.get("check")
    name = f.name
    if rule is None:
        return value
    if isinstance(rule, tuple):  # allowed choices
        if value not in rule:
            raise ValueError(f"{name}: {value!r} is not allowed; choose one of {rule}")
        return value
    if rule == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be a bool; got {value!r}")
        return bool(value)
    if rule.startswith("int"):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer; got {value!r}")
        lo = int(rule[len("int>="):])
        if value < lo:
            raise ValueError(f"{name} must be an integer >= {lo}; got {value!r}")
        bounds = f.metadata.get("bounds")
        if bounds is not None and value > bounds[1]:
            raise ValueError(f"{name} = {value!r} is more than {bounds[1]:g}: {bounds[2]}")
        return int(value)
    if rule == "weather":
        return _check_weather(value)
    if rule == "region":
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be (x0, x1, y0, y1) in m; got {value!r}") from None
        if arr.shape != (4,) or not np.all(np.isfinite(arr)) or arr[1] <= arr[0] or arr[3] <= arr[2]:
            raise ValueError(f"{name} must be finite (x0, x1, y0, y1) with x1 > x0 and y1 > y0; got {value!r}")
        return tuple(float(a) for a in arr)
    # numeric rules
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number; got {value!r}")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must not be NaN")
    if rule == "finite":
        ok, allowed = math.isfinite(value), "a finite number"
    elif rule == "positive":
        ok, allowed = math.isfinite(value) and value > 0, "a finite number > 0"
    elif rule == "nonneg":
        ok, allowed = math.isfinite(value) and value >= 0, "a finite number >= 0"
    elif rule == "positive_or_inf":
        ok, allowed = value > 0, "a number > 0 (inf allowed)"
    elif rule == "fraction":
        ok, allowed = 0 < value <= 1, "a number in (0, 1]"
    else:  # pragma: no cover - programming error
        raise AssertionError(f"unknown rule {rule!r}")
    if not ok:
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    bounds = f.metadata.get("bounds")
    if bounds is not None:
        lo, hi, why = bounds
        if not lo <= value <= hi:
            unit = f.metadata["unit"]
            raise ValueError(f"{name} = {value!r} {unit} is outside [{lo:g}, {hi:g}] {unit}: {why}")
    return value


def _check_weather(value: Any) -> Any:
    """The weather field: None, 'random', a schedule (rows) or the path of a CSV of one (read here)."""
    if value is None or (isinstance(value, str) and value == "random"):
        return value
    if isinstance(value, (str, os.PathLike)):
        rows: Any = _weather.read_csv(os.fspath(value))
    else:
        rows = value
    return _weather.check_schedule(rows, (0.0, MAX_WIND_SPEED), AIR_TEMPERATURE_RANGE)


class _Section:
    """Mixin: validate every field against its metadata rule."""

    section: ClassVar[str] = ""
    # set by @dataclass on every section (declared here so that the mixin's dataclasses.fields(self) type-checks)
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _check(self.section, f, getattr(self, f.name)))


#: the fringe band of open ice (Scene.open_ice): its length and peak rate, chosen by measurement
FRINGE_LENGTH = 28.0
FRINGE_LENGTH_DOC = ("open ice: length of the fringe band east of the physical field (its rate rises over 0.6 of it, "
                     "holds, and falls over the last 0.2: huddle_env.flow.fringe); 28 m makes the paper field's grid "
                     "512 cells long (a fast FFT length); with fringe_strength 24 /s a 2 m disc and a 200-body block in "
                     "the open field keep the drag and the wake 5 D downstream of a long channel's within the "
                     "verification bounds (benchmarks/results/open_ice.md, docs/model.md, Open ice)")
FRINGE_STRENGTH = 24.0
FRINGE_STRENGTH_DOC = ("open ice: the fringe band's peak rate λ_max, on the wind and the air alike (implicit: no step "
                       "limit): the wake of a 200-body block comes round the seam as a deficit that lowers its drag, "
                       "which a longer band removes only in part and a stronger one removes: 2, 8, 24 /s leave "
                       "-7.3, -2.6, -1.3 % drag and +15, +5.4, +2.5 % wake 5 D downstream against a long channel at "
                       "28 m (benchmarks/results/open_ice.md)")

CROSS_FRINGE_DOC = ("open ice: length of a second fringe band across the north end of the domain (0 = none), the "
                    "same ramp and rate as the east band (their rates add where they cross): a wind with a "
                    "component across x (weather with a direction not 0 or 180°) carries the wake across the "
                    "y seam, which this band removes; Scene.open_ice sets it to fringe_length (and length_y to "
                    "50 m + it) when the weather turns (docs/weather.md)")

FOLLOW_COLONY_DOC = ("open ice: the frame follows the colony: when the centre of the birds' bounding box is more than "
                     "follow_distance from the centre of the field the birds may stand in (body_bounds), along x or "
                     "y, every field is rolled by whole cells on the periodic grid and every bird moved by the same "
                     "distance, so that the colony returns to the centre and never meets the limit line of "
                     "body_bounds it would walk into; Simulation.frame_offset adds up the shifts (ground position "
                     "= position + frame_offset; per frame in a recording). Exact for the periodic field, only the "
                     "fringe band moves against the colony (huddle_env.sim.frame; docs/model.md, Open ice); "
                     "Scene.open_ice sets it True; never on the walled box")
FOLLOW_DISTANCE_DOC = ("open ice with follow_colony: how far the centre of the birds' bounding box may stray from the "
                       "centre of their field, along x or y, before the frame shifts (by the whole cells nearest "
                       "the distance, as far as keeps every bird inside body_bounds); 1 m is 4 cells of the "
                       "default grid: a shift every 5-10 s of a colony walking downwind at 0.1-0.2 m/s")

#: the most grid cells a scene may have by default (about 160 MB per float64 field; the paper scene at
#: Δ = 0.125 m has 3.2e5); huddle_env.limits holds the limit in force (``grid_cells``)
MAX_GRID_CELLS = int(_limits.LIMITS["grid_cells"])


@dataclass(frozen=True)
class Domain(_Section):
    """The rectangular domain and its grid. x runs along the wind (west → east)."""

    section: ClassVar[str] = "domain"
    length_x: float = _p(100.0, "m", "article", "domain length along the wind", "positive")
    length_y: float = _p(50.0, "m", "article", "domain width across the wind", "positive")
    grid_spacing: float = _p(0.25, "m", "numerics", "grid spacing Δ of the wind and temperature grids: the article's 0.25 m (a penguin's size), where the 2-h outcome is within its targets of Δ = 0.125 m (benchmarks/results/convergence_2h.md); 0.5 m in numerics='fast' and 'quick'", "positive")
    side_walls: str = _p("slip", "-", "assumption", "south/north boundaries: free-slip walls, no-slip walls or periodic",
                         ("slip", "noslip", "periodic"))
    domain_kind: str = _p("box", "-", "assumption", "box: the article's field, wind in from the west and out to the east, side walls per side_walls; open_ice: no boundary a bird can touch or shelter behind, the domain periodic both ways with a fringe band at its east end (fringe_length, fringe_strength) returning the wind to the far field and the air to ambient, the birds kept in the physical field west of it (Scene.open_ice; docs/model.md, Open ice)",
                          ("box", "open_ice"))
    fringe_length: float = _p(FRINGE_LENGTH, "m", "numerics", FRINGE_LENGTH_DOC, "positive")
    fringe_strength: float = _p(FRINGE_STRENGTH, "1/s", "numerics", FRINGE_STRENGTH_DOC, "positive")
    cross_fringe_length: float = _p(0.0, "m", "numerics", CROSS_FRINGE_DOC, "nonneg")
    open_boundary_margin: float = _p(2.0, "m", "numerics", "the birds' centres stay at least this far from the inflow (west) and outflow (east) boundaries (open ice: from the fringe band's two edges and from the periodic seam across the wind, y = 0), where the wind is prescribed: a bird standing on the inflow blocks the prescribed flow, and with periodic sides the wind solver blew up there (|v| = 157 m/s at the inflow corner, birds at x = 0.25 m, a training episode of the selfish experiment; tests/test_simulation.py); never below the body radius", "nonneg")

    follow_colony: bool = _p(False, "-", "numerics", FOLLOW_COLONY_DOC, "bool")
    follow_distance: float = _p(1.0, "m", "numerics", FOLLOW_DISTANCE_DOC, "nonneg",
                                bounds=(0.0, 1000.0, "a frame that follows a colony kilometres off its centre follows none"))

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.open_boundary_margin < 0.5 * self.length_x:
            raise ValueError(f"open_boundary_margin must be < length_x / 2 = {0.5 * self.length_x} m; "
                             f"got {self.open_boundary_margin} m")
        if self.domain_kind != "open_ice" and self.follow_colony:
            raise ValueError("follow_colony = True has no meaning on the walled box (domain_kind 'box': its inflow, "
                             "outflow and walls stand on the ground); it must be False there")
        if self.domain_kind != "open_ice" and self.cross_fringe_length != 0.0:
            raise ValueError(f"cross_fringe_length = {self.cross_fringe_length} m has no meaning on the walled box "
                             "(domain_kind 'box'); it must be 0 there")
        if self.domain_kind == "open_ice":
            if self.side_walls != "slip":
                raise ValueError(f"side_walls: {self.side_walls!r} has no meaning on open ice (every side is periodic, "
                                 "the fringe band drives the wind); leave it at its default 'slip'")
            room = self.length_x - self.fringe_length - 2.0 * self.open_boundary_margin
            if not room > 0:
                raise ValueError(f"fringe_length = {self.fringe_length} m leaves no physical field on open ice: it must "
                                 f"be < length_x - 2 open_boundary_margin = "
                                 f"{self.length_x - 2.0 * self.open_boundary_margin} m")
            if not self.length_y - self.cross_fringe_length - 2.0 * self.open_boundary_margin > 0:
                raise ValueError(f"cross_fringe_length = {self.cross_fringe_length} m leaves no physical field on "
                                 f"open ice: it must be < length_y - 2 open_boundary_margin = "
                                 f"{self.length_y - 2.0 * self.open_boundary_margin} m")
            if not self.open_boundary_margin < 0.5 * self.length_y:
                raise ValueError(f"open_boundary_margin must be < length_y / 2 = {0.5 * self.length_y} m on open ice "
                                 f"(the birds keep it from the periodic seam); got {self.open_boundary_margin} m")
        for name, length in (("length_x", self.length_x), ("length_y", self.length_y)):
            n = length / self.grid_spacing
            if abs(n - round(n)) > 1e-9 * max(1.0, n):
                raise ValueError(f"{name} = {length} m is not a whole number of grid_spacing = {self.grid_spacing} m")
            if round(n) < 4:
                raise ValueError(f"{name} = {length} m gives {round(n)} cells; at least 4 are needed")
        cells = round(self.length_x / self.grid_spacing) * round(self.length_y / self.grid_spacing)
        most = _limits.LIMITS["grid_cells"]
        if cells > most:
            raise ValueError(f"grid_spacing = {self.grid_spacing} m gives {cells:.3g} cells on {self.length_x} m x "
                             f"{self.length_y} m; at most {most:.3g} fit in memory (each field is one "
                             f"float64 per cell, the solvers hold tens of them; limit grid_cells in huddle_env.limits)")

    @property
    def shape(self) -> tuple[int, int]:
        """(nx, ny) grid cells."""
        return int(round(self.length_x / self.grid_spacing)), int(round(self.length_y / self.grid_spacing))

    @property
    def physical_width(self) -> float:
        """Width across the wind of the field the birds stand in, m: length_y, less the cross fringe band."""
        return self.length_y - self.cross_fringe_length

    @property
    def physical_length(self) -> float:
        """Length along the wind of the field the birds stand in, m: length_x, less the fringe on open ice."""
        return self.length_x - self.fringe_length if self.domain_kind == "open_ice" else self.length_x

    def body_bounds(self, body_radius: float) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1), m: where the birds' centres may be. Box: open_boundary_margin off the inflow and
        outflow, a body radius off the side walls; open ice: open_boundary_margin inside the physical field,
        off the fringe band and off the seam across the wind."""
        if self.domain_kind == "open_ice":
            m = max(body_radius, self.open_boundary_margin)
            return (m, self.physical_length - m, m, self.physical_width - m)
        mx = max(body_radius, self.open_boundary_margin)
        return (mx, self.length_x - mx, body_radius, self.length_y - body_radius)


@dataclass(frozen=True)
class Air(_Section):
    """The air: ambient state, wind and the effective transport coefficients."""

    section: ClassVar[str] = "air"
    air_temperature: float = _p(-25.0, "°C", "assumption", "ambient air temperature T_a (also the inflow temperature); the article does not state it", "finite", bounds=(*AIR_TEMPERATURE_RANGE, "the air temperatures the model is meant for (AIR_TEMPERATURE_RANGE)"))
    wind_speed: float = _p(5.0, "m/s", "assumption", "inflow wind speed U from the west; the article does not state it; 0 = calm (no wind solve)", "nonneg", bounds=(0.0, MAX_WIND_SPEED, "the local wind the observations hold (MAX_WIND_SPEED)"))
    air_density: float = _p(1.4224, "kg/m³", "article", "ρ_air at −25 °C", "positive", bounds=(0.1, 10.0, "air at the surface is 0.9-1.6 kg/m³"))
    air_heat_capacity: float = _p(1000.0, "J/(kg·°C)", "article", "c_air", "positive", bounds=(100.0, 1e4, "air holds about 1000 J/(kg·°C)"))
    layer_height: float = _p(1.2, "m", "article", "H, penguin height: the air layer the heat mixes into", "positive", bounds=(0.1, 100.0, "an air layer about a bird's height"))
    eddy_viscosity: float = _p(0.02, "m²/s", "calibration", "ν_eff, effective (eddy) viscosity of the wind; the real Re ~1e6 is not resolved", "nonneg", bounds=(0.0, 100.0, "atmospheric eddy viscosities reach tens of m²/s"))
    eddy_diffusivity: float = _p(5e-4, "m²/s", "calibration", "κ_eff, effective diffusivity of air temperature (docs/calibration.md): on the default grid 4e-4 with a 2 m ring would give the article's interior (4.5 °C at N = 200) but an interior that does not converge in the grid (+1.28 °C from 0.25 to 0.125 m, benchmarks/results/convergence_2h.md, model refit_k4e-4_ring2), so it is not fitted on the interior", "nonneg", bounds=(0.0, 100.0, "atmospheric eddy diffusivities reach tens of m²/s"))
    vertical_exchange_time: float = _p(math.inf, "s", "article", "τ_v, relaxation of the layer to T_a by exchange with the air above; inf = off (article)", "positive_or_inf")
    weather: Any = _p(None, "s, m/s, °, °C", "assumption", WEATHER_DOC, "weather")

    def __post_init__(self) -> None:
        super().__post_init__()
        w = self.weather
        if isinstance(w, tuple):
            _, speed, _, temp = w[0]
            if (speed, temp) != (self.wind_speed, self.air_temperature):
                raise ValueError(f"weather: its first row ({speed:g} m/s, {temp:g} °C) must be the scene's "
                                 f"wind_speed = {self.wind_speed:g} m/s and air_temperature = "
                                 f"{self.air_temperature:g} °C (name the weather alone and they follow it)")
        if w is not None and self.wind_speed == 0.0:
            raise ValueError("weather: a weather needs wind_speed > 0 at t = 0 (a calm scene has no wind "
                             f"solver to vary); got wind_speed = {self.wind_speed:g} m/s")

    @property
    def fastest_wind(self) -> float:
        """The fastest far-field wind of the run, m/s: wind_speed, or the weather's fastest (weather='random':
        the top of WEATHER_RANDOM's speeds)."""
        w = self.weather
        if w is None:
            return self.wind_speed
        if isinstance(w, str):
            return max(self.wind_speed, WEATHER_RANDOM["speed"][1])
        return max(self.wind_speed, max(row[1] for row in w))

    @property
    def turning(self) -> bool:
        """Whether the weather may blow across x (weather='random', or a schedule whose direction is not
        always 0 or 180°)."""
        w = self.weather
        return w == "random" or (isinstance(w, tuple) and _weather.crosses_x(w))


@dataclass(frozen=True)
class Penguins(_Section):
    """The birds: count, bodies, placement and heat physiology."""

    section: ClassVar[str] = "penguins"
    n_penguins: int = _p(200, "-", "article", "number of penguins N (article runs 100, 200, 800)", "int>=1")
    body_radius: float = _p(0.25, "m", "article", "r_p, radius of a penguin's body disc (obstacle for the wind)", "positive", bounds=(0.05, 2.0, "a bird's body, not a building"))
    solid_reach: float = _p(0.5, "m", "calibration", "how far beyond a body's edge the wind is penalised (the Brinkman obstacle's faces with χ > 0; the χ ramp across the edge is then max(2·reach − Δ, Δ) wide, coupling.ramp_width_for_reach): the still air round the bodies, which sets how much of the huddle's heat the wind takes (benchmarks/results/edge_budget.md); 0.5 m is the one-cell ramp of Δ = 0.5 m, where the model was fitted; 0 = a one-cell ramp on every grid", "nonneg", bounds=(0.0, 10.0, "the wind's still-air halo; each body's mask costs (reach / grid_spacing)² cells"))
    placement: str = _p("random", "-", "assumption", "initial placement: uniform random in the region, one dense clump, a line, along the south wall, at the inflow",
                        ("random", "clump", "line", "wall", "inflow"))
    placement_region: tuple = _p((20.0, 60.0, 10.0, 40.0), "m", "assumption", "(x0, x1, y0, y1) region of the random start", "region")
    body_temperature: float = _p(37.7, "°C", "article", "T_b, core body temperature", "finite", bounds=(30.0, 45.0, "a live bird's core temperature"))
    conductance: float = _p(0.104, "W/°C", "article", "C in MR = C (T_b − T_wc) A", "positive", bounds=(0.0, 10.0, "about 100 x the article's: bounds the heat a bird loses, and the rewards"))
    exposed_area: float = _p(1.0, "-", "article", "A in MR = C (T_b − T_wc) A (article: 1)", "positive", bounds=(0.0, 10.0, "10 x the article's: bounds the heat a bird loses, and the rewards"))
    exposure_offset: float = _p(1.5, "m", "calibration", "wind felt = mean speed on a ring this far outside the body edge (never closer than 2 grid cells, the first points outside the penalised halo of a one-cell χ ramp: at 1 cell every bird of a huddle read ~0 m/s); 1.5 m fitted on the 2-h TNZ fraction at N = 200 on the default grid (1 m: 0.788, 1.5 m: 0.752, 2 m: 0.717, 3 seeds; benchmarks/results/dynamics_cal_*.md, docs/calibration.md); 1 m on Δ = 0.5 m; 0 = 2 cells on every grid", "nonneg", bounds=(0.0, 10.0, "the ring each bird reads costs (offset / grid_spacing) cells"))
    heat_deposition_radius: float = _p(0.25, "m", "calibration", "radius of the disc over which a penguin's heat enters the air: body scale, not the article's 10 m cylinder (docs/model.md, Departures; docs/calibration.md)", "positive", bounds=(0.0, 10.0, "the article's 10 m cylinder is the widest the model has used; each bird's disc costs (radius / grid_spacing)² cells"))


@dataclass(frozen=True)
class Behaviour(_Section):
    """How penguins move: drive, perception and the body law."""

    section: ClassVar[str] = "behaviour"
    lower_critical_temperature: float = _p(-10.0, "°C", "article", "LCT, lower edge of the thermo-neutral zone", "finite", bounds=(*THRESHOLD_RANGE, "the T_wc the observations hold (THRESHOLD_RANGE)"))
    upper_critical_temperature: float = _p(20.0, "°C", "article", "UCT, upper edge of the thermo-neutral zone", "finite", bounds=(*THRESHOLD_RANGE, "the T_wc the observations hold (THRESHOLD_RANGE)"))
    drive_slope: float = _p(4e-4, "(m/s²)/°C", "calibration", "slope of the linear drive b(T_wc) outside the TNZ: one huddle holds 90 % of 200 birds after 34 min under the rule alone (article 30–90; 0.02 took 1 min, 2e-4 took 69; benchmarks/results/calibrate_drive_slope*.md)", "nonneg")
    max_drive: float = _p(0.5, "m/s²", "calibration", "cap on |b|; an RL action of norm 1 is this acceleration", "positive", bounds=(0.0, 10.0, "20 x the calibrated 0.5 m/s²: a walking bird's acceleration"))
    direction: str = _p("global", "-", "article", "drive direction: toward the centre of mass of all penguins (article) or the local crowd", ("global", "local"))
    smoothing_length: float = _p(10.0, "m", "article", "SPH h: what a penguin perceives (density, local crowd); kernel support 2h", "positive", bounds=(0.0, 1000.0, "a bird perceives its colony, not beyond 1 km"))
    max_speed: float = _p(0.5, "m/s", "field data", "walking-speed cap (observed ~0.5 m/s)", "positive", bounds=(0.0, 10.0, "20 x the observed walking speed"))
    damping_time: float = _p(1.0, "s", "calibration", "velocity relaxation time (penguins stop within ~1 s when undriven)", "positive")
    sph_pressure_stiffness: float = _p(0.0, "birds/s²", "calibration", "K of the crowd-scale SPH pressure p = K max(ρ/ρ0 − 1, 0) (article Eq. 20); 0 = off: at h = 10 m it cannot hold bodies apart (docs/model.md, Bodies)", "nonneg")
    sph_rest_density: float = _p(3.0, "birds/m²", "field data", "ρ0 of the SPH pressure law (field density ~2.8–3.0)", "positive")
    hard_core_distance: float = _p(0.55, "m", "calibration", "centre distance below which bodies are pushed apart by position projection (docs/model.md, Bodies; docs/calibration.md)", "positive", bounds=(0.0, 10.0, "a body's size"))
    contact_distance: float = _p(0.65, "m", "calibration", "centre distance below which a soft contact repels (docs/model.md, Bodies; docs/calibration.md)", "positive", bounds=(0.0, 10.0, "a body's size"))
    contact_stiffness: float = _p(20.0, "1/s²", "calibration", "soft-contact acceleration per metre of overlap with the contact distance", "nonneg")
    relocation_drive: float = _p(0.05, "m/s²", "calibration", "drive of a bird relocating round the huddle to its leeward side and pushing in (huddle_env.colony.relocation, after Waters et al. 2012): 0.05 (a 5 cm/s walk) turns the huddle over (benchmarks/results/dynamics.md, docs/calibration.md, the dynamic huddle); 0 = off: the article's rule alone, whose huddle freezes", "nonneg")
    relocation_margin: float = _p(1.0, "°C", "calibration", "a huddle bird below LCT relocates when its T_wc is this much below the mean T_wc of the cold birds on the huddle's downwind half", "nonneg")
    relocation_wait: float = _p(300.0, "s", "calibration", "mean waiting time of a cold edge bird before it leaves (a Poisson decision): 300 s gives >= 10 min in the TNZ to 0.975 ± 0.018 of the birds in the second hour (3 seeds), 600 s to 0.915 (seed 0, without cohesion; docs/calibration.md)", "positive")
    relocation_push: bool = _p(True, "-", "calibration", "a relocated bird that reached the leeward sector pushes in toward the centre of mass (at relocation_drive) until it is in the TNZ or back on the upwind half; False: it stops at the edge", "bool")
    relocation_cohesion: float = _p(0.01, "m/s²", "calibration", "with relocation on, the least inward drive of a huddle bird below UCT that is not relocating: birds close the gaps the leavers open (0.01: 2-h interior T_exp 2.3 vs 1.6 °C without; docs/calibration.md)", "nonneg")
    relocation_reach: float = _p(1.5, "m", "assumption", "birds within sqrt(N / (π sph_rest_density)) + this of the centre of mass of all birds belong to the huddle (relocate; farther ones follow the rule): relocation assumes one huddle", "positive")
    relocation_inward: float = _p(1.0, "-", "calibration", "weight of the inward component of a relocating bird's walk round the edge (0: along the tangent)", "nonneg")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.upper_critical_temperature <= self.lower_critical_temperature:
            raise ValueError(
                f"upper_critical_temperature ({self.upper_critical_temperature}) must exceed "
                f"lower_critical_temperature ({self.lower_critical_temperature})")
        if self.relocation_drive > self.max_drive:
            raise ValueError(f"relocation_drive ({self.relocation_drive} m/s²) must be <= max_drive ({self.max_drive} m/s²)")
        if self.contact_distance < self.hard_core_distance:
            raise ValueError(
                f"contact_distance ({self.contact_distance} m) must be >= hard_core_distance ({self.hard_core_distance} m)")


@dataclass(frozen=True)
class Numerics(_Section):
    """Time steps and the multi-rate schedule (docs/model.md, "Coupling and time stepping")."""

    section: ClassVar[str] = "numerics"
    coupling_dt: float = _p(1.0, "s", "numerics", "coupling step: exposure sampled, heat lost, drive set (article: 0.02 s); 1 s in the default and the fast preset (their 2-h errors against the finest grid: benchmarks/results/runtime_vs_error.md), 0.5 s in 'accurate'", "positive")
    body_dt: float = _p(0.1, "s", "numerics", "penguin integration sub-step (at most coupling_dt)", "positive")
    neighbour_skin: float = _p(0.3, "m", "numerics", "Verlet skin: the contact/overlap neighbour list (radius contact_distance + skin) is reused until a bird has moved skin/2; 0 = search every sub-step (the same pairs, so the same result: tests/test_bodies.py)", "nonneg", bounds=(0.0, 10.0, "the Verlet list holds every pair within contact_distance + skin"))
    wind_refresh_interval: float = _p(30.0, "s", "article", "re-solve the wind with the new obstacle mask every this many s; 0 = every coupling step (reference)", "nonneg")
    wind_refresh_tolerance: float = _p(0.05, "m", "numerics", "a scheduled wind refresh is skipped while no penguin has moved more than this since the last one (nothing the wind sees changed); 0 = always refresh", "nonneg")
    wind_refresh_solid_tolerance: float = _p(0.03, "-", "numerics", "a scheduled wind refresh is also skipped while the solid fraction χ the wind sees has changed by no more than this fraction of it since the last refresh, Σ|χ − χ_last| / Σ χ_last (Simulation.solid_change), though some bird moved more than wind_refresh_tolerance; 0 = off (the displacement test alone; numerics='fast' and the article presets). 0.03 (the default and numerics='quick'): on the training scene under the rule it skipped 5 refreshes the displacement test would have done in 3 episodes (of ~60 each), the felt wind at such a skip within 0.268 m/s RMS of a forced refresh, where a refresh with the bodies unmoved changes it by up to 0.201 (an unsteady wake advanced); under random drives it never fires (benchmarks/results/training_numerics.md)", "nonneg")
    wind_settle_time: float = _p(0.5, "s", "numerics", "simulated time the wind is advanced at each refresh (between refreshes it is frozen): 1.5 s leaves 0.06–0.08 m/s RMS error in the felt wind against a 12 s settle, the wake's own unsteadiness between 3 and 12 s (0.05–0.07); 3 s (article presets) 0.05–0.07, no refresh 0.3 (docs/calibration.md); 0.5 s (the default and numerics='quick': benchmarks/results/training_numerics.md, convergence_2h.md); 1.5 s in numerics='fast'", "nonneg")
    wind_settle_passes: int = _p(3, "-", "numerics", "penalise/project passes at fixed time after each refresh's settle (WindSolver.settle): the wind at cfl 0.9 leaks 3.4-4.5x the cfl-0.5 flow through a formed huddle, whatever the settle length (12-24 s of marching keep it); each pass cuts it by 0.60-0.65 at N = 100, 200 and 800 alike. Flow round the centre (2/3/6 m, N = 100/200/800, 1e-4 m/s, benchmarks/results/wind_leak.md): none 8.4/3.9/2.1, 2 passes 2.7/1.4/0.9, 3 passes 1.6/0.9/0.6, cfl-0.5 marching 2.4/1.3/0.7; 2-h TNZ and interior T_exp with 3 passes at N = 100: 0.67, -1.7 °C (benchmarks/results/paper_reproduction.md, docs/calibration.md); ~0.6-0.9 ms a pass; 0 in the article presets", "int>=0", bounds=(0, 1000, "each is a pressure solve per refresh"))
    wind_spinup_time: float = _p(20.0, "s", "numerics", "wind advanced before t = 0: one flow-through time of the paper domain leaves 0.013–0.015 m/s RMS in the felt wind against an 80 s spin-up (40 s: 0.003–0.007; docs/calibration.md)", "nonneg")
    projection_iterations: int = _p(1, "-", "numerics", "penalise/project passes per wind step; 1 suffices with the incremental projection (leak table in benchmarks/results/wind_convergence.md)", "int>=1", bounds=(1, 100, "each is a pressure solve per wind step; 1 suffices"))
    wind_advection: str = _p("hybrid", "-", "numerics", "momentum advection of the wind: hybrid (central/donor cell; the fast preset) or limited (TVD MUSCL + Heun, ~8x the cost per simulated s, 11x less numerical viscosity: numerics='accurate' / 'reference'); benchmarks/results/wind_advection.md", ("limited", "hybrid"))
    wind_cfl: float = _p(0.9, "-", "numerics", "safety factor on the wind scheme's monotonicity step bound (benchmarks/results/wind_step.md); 0.9 and 0.5 give the same felt wind to 0.003 m/s RMS after a refresh (docs/calibration.md); 0.5 in the article presets", "fraction")
    heat_cfl: float = _p(0.9, "-", "numerics", "CFL safety factor of the temperature's adaptive steps", "fraction")
    heat_every: int = _p(20, "-", "numerics", "the air temperature is advanced once every this many coupling steps, with the heat the penguins lost over them (energy exact); 1 = every step (article, reference). The implicit step is stable for any length; 20 (the default and numerics='quick': benchmarks/results/training_numerics.md, convergence_2h.md); 5 (a 5 s step, one per RL decision) in numerics='fast' (its 2-h error: benchmarks/results/runtime_vs_error.md)", "int>=1")
    heat_tolerance: float = _p(1e-3, "K", "numerics", "implicit temperature step: Gauss–Seidel stops when a round changes no cell by more than this (the flux update keeps the budget exact whatever it is); 1e-3 K (the default) at the 20 s step of the paper scene: benchmarks/results/heat_tolerance.md gives the rounds, the error of one step and the error built up over 2 h against 1e-8 K; 1e-5 K in numerics='fast' and 'quick', 1e-8 in the article presets", "positive")
    heat_advection: str = _p("implicit", "-", "numerics", "air-temperature scheme: implicit (backward-Euler donor cell, any step), limited (TVD + SSP-RK2), limited_lw, upwind (explicit, CFL-limited)", ("implicit", "limited", "limited_lw", "upwind"))
    duration: float = _p(7200.0, "s", "article", "episode length (article: 2 h)", "positive")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.body_dt > self.coupling_dt:
            raise ValueError(f"body_dt ({self.body_dt} s) must be <= coupling_dt ({self.coupling_dt} s)")
        if 0.0 < self.wind_refresh_interval < self.coupling_dt / MAX_REFRESHES_PER_STEP:
            raise ValueError(f"wind_refresh_interval = {self.wind_refresh_interval!r} s must be 0 (the wind re-solved "
                             f"every coupling step) or >= coupling_dt / {MAX_REFRESHES_PER_STEP} = "
                             f"{self.coupling_dt / MAX_REFRESHES_PER_STEP:g} s (the refresh schedule's steps per "
                             "coupling step)")


#: Numerical presets (grid and time steps; the model is the same). ``default`` is the field defaults:
#: Δ = 0.25 m with the air temperature advanced every 20 s (to 1e-3 K), a 0.5 s wind settle and the χ refresh
#: skip at 3 %, whose 2-h outcome on the paper scene is within its targets of Δ = 0.125 m
#: (benchmarks/results/convergence_2h.md, *Against the targets*); ``fast`` is Δ = 0.5 m with a 5 s heat step,
#: faster than the default and outside the targets over 2 h (benchmarks/results/runtime_vs_error.md);
#: ``quick``, Scene.training's default, is fast with the air temperature advanced every 20 s, a 0.5 s wind settle and the χ skip at 3 %: within the error targets against numerics='accurate' on the
#: training scene under the rule and random drives (heat loss per bird +1.6 / -0.5 % against fast's +1.1 /
#: -0.5 %), at 1.4-1.9x the fast preset's speed there (benchmarks/results/training_numerics.md; Δ = 1 m failed:
#: +4.8 %); ``reference`` is the fully coupled configuration every shortcut is measured against (docs/model.md,
#: "Coupling and time stepping").
#: the stepping the article presets keep: heat every coupling step to 1e-8 K, wind at 0.5 of its step
#: bound with a 3 s settle, no leak-damping passes and no χ refresh skip
_ARTICLE_STEPPING: dict[str, Any] = {"heat_every": 1, "heat_tolerance": 1e-8, "wind_cfl": 0.5,
                                     "wind_settle_time": 3.0, "wind_settle_passes": 0,
                                     "wind_refresh_solid_tolerance": 0.0}
_FAST: dict[str, Any] = {"grid_spacing": 0.5, "heat_every": 5, "heat_tolerance": 1e-5, "wind_settle_time": 1.5,
                         "wind_refresh_solid_tolerance": 0.0}
NUMERICS_PRESETS: dict[str, dict[str, Any]] = {
    "default": {},  # the field defaults: filled in below with every field another preset sets
    "fast": dict(_FAST),
    "accurate": {"grid_spacing": 0.25, "wind_advection": "limited", "coupling_dt": 0.5, "body_dt": 0.1,
                 "wind_refresh_interval": 30.0, **_ARTICLE_STEPPING},
    "article": {"grid_spacing": 0.25, "wind_advection": "limited", "coupling_dt": 0.02, "body_dt": 0.02,
                "wind_refresh_interval": 30.0, **_ARTICLE_STEPPING},
    "reference": {"grid_spacing": 0.25, "wind_advection": "limited", "coupling_dt": 0.02, "body_dt": 0.02,
                  "wind_refresh_interval": 0.0, "neighbour_skin": 0.0, **_ARTICLE_STEPPING},
    "quick": {**_FAST, "heat_every": 20, "wind_settle_time": 0.5, "wind_refresh_solid_tolerance": 0.03},
}

SECTIONS = (("domain", Domain), ("air", Air), ("penguins", Penguins), ("behaviour", Behaviour), ("numerics", Numerics))

# "default" names the field default of every field another preset sets, so that applying it undoes them
# (Scene.training(numerics="default"), or .replace(numerics="default") on a scene built with another preset)
NUMERICS_PRESETS["default"] = {k: next(f.default for _, cls in SECTIONS for f in dataclasses.fields(cls)
                                         if f.name == k)
                                 for k in dict.fromkeys(k for v in NUMERICS_PRESETS.values() for k in v)}
_FIELD_SECTION = {f.name: name for name, cls in SECTIONS for f in dataclasses.fields(cls)}


@dataclass(frozen=True)
class Scene:
    """A frozen, validated description of one run. Build with a preset, override by field name.

    The parameters live in five sections, ``scene.domain``, ``scene.air``, ``scene.penguins``,
    ``scene.behaviour`` and ``scene.numerics`` (the ``section`` column of :func:`parameter_table`), and every
    one is also read by its flat name, the name it is built and replaced by: ``scene.duration`` is
    ``scene.domain.duration``, ``scene.n_penguins`` is ``scene.penguins.n_penguins`` (``scene.get(name)`` too).
    """

    domain: Domain = field(default_factory=Domain)
    air: Air = field(default_factory=Air)
    penguins: Penguins = field(default_factory=Penguins)
    behaviour: Behaviour = field(default_factory=Behaviour)
    numerics: Numerics = field(default_factory=Numerics)
    name: str = "custom"

    def __post_init__(self) -> None:
        for name, cls in SECTIONS:
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"Scene.{name} must be a {cls.__name__}; got {getattr(self, name)!r}")
        x0, x1, y0, y1 = self.penguins.placement_region
        lx, ly = self.domain.length_x, self.domain.length_y
        if x0 < 0 or y0 < 0 or x1 > lx or y1 > ly:
            raise ValueError(f"placement_region {self.penguins.placement_region} must lie inside the domain [0, {lx}] x [0, {ly}] m")
        m = self.domain.open_boundary_margin
        if self.domain.domain_kind == "open_ice":
            bx0, bx1, by0, by1 = self.domain.body_bounds(self.penguins.body_radius)
            if x0 < bx0 or x1 > bx1 or y0 < by0 or y1 > by1:
                raise ValueError(f"placement_region {self.penguins.placement_region} must lie within [{bx0}, {bx1}] x "
                                 f"[{by0}, {by1}] m on open ice (the physical field, open_boundary_margin = {m} m "
                                 f"off the fringe band and the seam)")
            if self.penguins.placement in ("wall", "inflow"):
                raise ValueError(f"placement: {self.penguins.placement!r} needs a wall or an inflow; open ice has "
                                 "neither: choose 'random', 'clump' or 'line'")
        elif x0 < m or x1 > lx - m:
            raise ValueError(f"placement_region {self.penguins.placement_region} must keep x within [{m}, {lx - m}] m "
                             f"(open_boundary_margin = {m} m from the inflow and outflow)")
        self._check_weather_fits_the_domain()
        _limits.check(self)  # the run's cost, before anything is allocated (huddle_env.limits)

    def _check_weather_fits_the_domain(self) -> None:
        """The walled box takes the west wind only; on open ice a wind across x needs the cross fringe band."""
        w = self.air.weather
        if self.domain.domain_kind == "box":
            if isinstance(w, tuple):
                for t, _, direction, _ in w:
                    if direction != 0.0:
                        raise ValueError(f"weather: direction {direction:g}° at t = {t:g} s is not allowed on the "
                                         "walled box (domain_kind 'box': the wind enters from the west, direction "
                                         "0 only); use Scene.open_ice for a turning wind")
        elif self.air.turning and self.domain.cross_fringe_length == 0.0:
            raise ValueError(f"weather: {'random' if w == 'random' else 'a direction not 0 or 180°'} on open ice "
                             "needs cross_fringe_length > 0 (the band that removes the wake across the y seam); "
                             "Scene.open_ice(weather=...) sets it")

    def __getattr__(self, name: str) -> Any:
        # only called when ordinary lookup fails: a flat parameter name reads its section's field
        section = _FIELD_SECTION.get(name)
        if section is None:
            raise AttributeError(f"'Scene' has no attribute {name!r}; its parameters: {', '.join(sorted(_FIELD_SECTION))}")
        return getattr(getattr(self, section), name)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(_FIELD_SECTION))

    # ------------------------------------------------------------------ building
    @staticmethod
    def field_names() -> tuple[str, ...]:
        """All overridable field names (flat; each belongs to one section)."""
        return tuple(_FIELD_SECTION)

    def replace(self, **overrides: Any) -> Scene:
        """A copy with fields replaced by name; unknown names raise ``ValueError``.

        ``numerics="default" | "fast" | "quick" | "accurate" | "article" | "reference"`` applies a preset of
        :data:`NUMERICS_PRESETS` first; fields named beside it win.
        """
        per_section: dict[str, dict[str, Any]] = {}
        preset = overrides.pop("numerics", None)
        if preset is not None:
            if not isinstance(preset, str) or preset not in NUMERICS_PRESETS:
                meant = {"converged": "the field defaults are 'default'",
                         "training": "Scene.training's stepping is 'quick'"}
                hint = f" ({meant[preset]})" if isinstance(preset, str) and preset in meant else ""
                raise ValueError(f"numerics: {preset!r} is not a preset{hint}; choose one of {tuple(NUMERICS_PRESETS)}")
            # every field some preset sets starts from its default (NUMERICS_PRESETS["default"]), so that a preset
            # applied over another (Scene.training(numerics="accurate")) leaves none of the other's fields behind
            overrides = {**NUMERICS_PRESETS["default"], **NUMERICS_PRESETS[preset], **overrides}
        name = overrides.pop("name", self.name)
        weather = overrides.get("weather")
        if weather is not None and not (isinstance(weather, str) and weather == "random"):
            # a schedule (or its CSV) sets the wind and air at t = 0 unless they are named beside it
            rows = _check_weather(weather)
            overrides = {"wind_speed": rows[0][1], "air_temperature": rows[0][3], **overrides, "weather": rows}
        for key, value in overrides.items():
            if key not in _FIELD_SECTION:
                raise ValueError(f"unknown scene parameter {key!r}; allowed: {', '.join(sorted(_FIELD_SECTION))}")
            per_section.setdefault(_FIELD_SECTION[key], {})[key] = value
        changes = {sec: dataclasses.replace(getattr(self, sec), **kw) for sec, kw in per_section.items()}
        return dataclasses.replace(self, name=name, **changes)

    def get(self, key: str) -> Any:
        """Value of a field by its flat name."""
        if key not in _FIELD_SECTION:
            raise ValueError(f"unknown scene parameter {key!r}")
        return getattr(getattr(self, _FIELD_SECTION[key]), key)

    def as_dict(self) -> dict[str, Any]:
        """Flat {field: value} of every parameter (for configs and logs)."""
        return {"name": self.name, **{k: self.get(k) for k in _FIELD_SECTION}}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Scene:
        values = dict(values)
        return cls().replace(**values)

    @classmethod
    def paper(cls, n_penguins: int = 200, **overrides: Any) -> Scene:
        """The article's scene: 100 m × 50 m, 2 h, N = 100 / 200 / 800; the default numerics (Δ = 0.25 m,
        hybrid wind, ``numerics="default"``) unless another preset is named (``"fast"``: Δ = 0.5 m;
        ``"accurate"``, ``"reference"``: the article's stepping)."""
        return cls(name="paper").replace(n_penguins=n_penguins, **overrides)

    @classmethod
    def training(cls, n_penguins: int = 30, **overrides: Any) -> Scene:
        """A small, fast scene for learning: 40 m × 20 m, 30 min, with ``numerics="quick"`` unless the
        caller names another preset (``numerics="default"``: the paper scene's defaults, Δ = 0.25 m)."""
        base = dict(length_x=40.0, length_y=20.0, placement_region=(8.0, 26.0, 4.0, 16.0),
                    duration=1800.0, wind_spinup_time=16.0, n_penguins=n_penguins)
        overrides = {"numerics": "quick", **overrides}
        return cls(name="training").replace(**base).replace(**overrides)  # a numerics preset may set the grid

    @classmethod
    def open_ice(cls, n_penguins: int = 200, **overrides: Any) -> Scene:
        """Open ice: the paper scene's 100 m x 50 m field, birds, air and numerics with no boundary a bird can
        touch or shelter behind: periodic both ways, a fringe band of ``fringe_length`` beyond the field's east
        edge (length_x = 100 m + fringe_length) returns the wind to the far field and the air to ambient, so
        the wind that reaches the field is the uniform west wind at ``wind_speed`` and the ambient air.
        ``length_x`` named in the overrides is the whole periodic domain (field + fringe). The frame follows the
        colony (``follow_colony``: the fields and the birds shifted by whole cells back to the field's centre)."""
        fringe = overrides.get("fringe_length", default("fringe_length"))
        base = {"domain_kind": "open_ice", "length_x": 100.0 + fringe, "n_penguins": n_penguins, "follow_colony": True}
        weather = overrides.get("weather")
        if weather is not None and Air(**_air_of(weather)).turning:  # a wind across x: the north band too
            cross = overrides.get("cross_fringe_length", fringe)
            base.update(cross_fringe_length=cross, length_y=50.0 + cross)
        return cls(name="open_ice").replace(**{**base, **overrides})

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> Scene:
        presets = {"paper": cls.paper, "training": cls.training, "open_ice": cls.open_ice}
        if name not in presets:
            raise ValueError(f"scene: unknown preset {name!r}; choose one of {tuple(presets)}")
        return presets[name](**overrides)


def numerics_preset_of(scene: Scene) -> str:
    """The name of the :data:`NUMERICS_PRESETS` entry the scene's numerics match in every field a preset sets,
    or ``"custom"``."""
    base = NUMERICS_PRESETS["default"]
    flat = {k: getattr(getattr(scene, _FIELD_SECTION[k]), k) for k in base}
    for name, preset in NUMERICS_PRESETS.items():
        want = {**base, **preset}
        if all(flat[k] == want[k] for k in base):
            return name
    return "custom"


def _air_of(weather: Any) -> dict[str, Any]:
    """Air fields that hold ``weather`` (its first row's wind and air where it is a schedule)."""
    if isinstance(weather, str) and weather == "random":
        return {"weather": weather}
    rows = _check_weather(weather)
    return {"weather": rows, "wind_speed": rows[0][1], "air_temperature": rows[0][3]}


def default(name: str) -> Any:
    """The default of a scene parameter by its flat name (the field default of its section).

    The one source of the model's defaults: modules whose functions take a parameter as a keyword
    (``sph.density(h=...)``, ``thermal.huddle_drive(slope=...)``, ``WindSolver(cfl=...)``) read their
    default from here, so a function called without it uses the scene's value.
    """
    if name not in _FIELD_SECTION:
        raise ValueError(f"unknown scene parameter {name!r}; allowed: {', '.join(sorted(_FIELD_SECTION))}")
    cls = dict(SECTIONS)[_FIELD_SECTION[name]]
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


def parameter_table() -> str:
    """Markdown table of every scene parameter: section, name, default, unit, source, meaning."""
    rows = ["| section | parameter | default | unit | source | meaning |", "|---|---|---|---|---|---|"]
    for sec, cls in SECTIONS:
        for f in dataclasses.fields(cls):
            default = f.default
            rows.append(f"| {sec} | `{f.name}` | {default!r} | {f.metadata['unit']} | {f.metadata['source']} | {f.metadata['doc']} |")
    return "\n".join(rows)


def ranges_table() -> str:
    """Markdown table of every scene field with a physical range: section, name, range, unit, reason."""
    rows = ["| section | parameter | allowed range | unit | why |", "|---|---|---|---|---|"]
    for sec, cls in SECTIONS:
        for f in dataclasses.fields(cls):
            bounds = f.metadata.get("bounds")
            if bounds is not None:
                lo, hi, why = bounds
                rows.append(f"| {sec} | `{f.name}` | [{lo:g}, {hi:g}] | {f.metadata['unit']} | {why} |")
    return "\n".join(rows)


RANGES_BEGIN = "<!-- scene-ranges:begin (generated by `python benchmarks/readme.py`) -->"
RANGES_END = "<!-- scene-ranges:end -->"

README_BEGIN = "<!-- scene-parameters:begin (generated by `python benchmarks/readme.py`) -->"
README_END = "<!-- scene-parameters:end -->"
