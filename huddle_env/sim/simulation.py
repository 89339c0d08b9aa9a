"""The coupled simulation: wind ↔ air temperature ↔ penguins (docs/model.md, "Coupling and time stepping").

One coupling step (``Scene.numerics.coupling_dt``), in the article's order
(Fig. 5):

1. wind refresh, if due (and unless nothing the wind sees has changed:
   ``wind_refresh_tolerance``, ``wind_refresh_solid_tolerance``): the obstacle mask χ is rebuilt from the bodies and
   the wind advanced for ``wind_settle_time`` (or, in the reference
   configuration, ``wind_refresh_interval = 0``, time-marched every step);
2. exposure: air temperature T_i at each penguin, wind speed V_i averaged on a
   ring just outside its body, T_exp,i = T_i, wind chill T_wc,i, heat loss
   MR_i = C (T_b − T_wc,i) A;
3. heat: MR_i deposited into the air over ``heat_deposition_radius`` and the
   temperature advanced (implicit, frozen wind) — every ``heat_every`` coupling
   steps, with the heat lost over those steps entering at once as their mean power
   (energy exact: released into the air + :attr:`Simulation.heat_pending` = lost);
4. behaviour: drive b(T_wc,i) ê_i (or the caller's ``drive``), plus the body
   law, integrated with ``body_dt`` sub-steps.

Multi-rate: the wind, the heat and the bodies each take their own stable
steps. The fully coupled reference is one call away:
``Simulation(scene.replace(**REFERENCE_NUMERICS))``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from huddle_env import analysis, limits, numba_cache
from huddle_env.colony import sph, thermal
from huddle_env.colony.bodies import BodyIntegrator, clip_drive
from huddle_env.colony.placement import check_positions, initial_positions
from huddle_env.colony.relocation import relocation_directions
from huddle_env.coupling import ramp_width_for_reach, ring_offset_cells, ring_offsets, ring_wind, solid_fraction
from huddle_env.errors import check_finite
from huddle_env.flow.boundaries import Inflow, Outflow, Periodic, Wall
from huddle_env.flow.fringe import Fringe
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat import HeatSolver, deposit_heat
from huddle_env.scene import NUMERICS_PRESETS, WEATHER_RANDOM, Scene
from huddle_env.sim import checkpoint, frame, wind_coupling
from huddle_env.sim import state as sim_state
from huddle_env.sim.recording import Recording
from huddle_env.weather import Schedule, random_schedule, unit_vector, wind_vector

if TYPE_CHECKING:  # imported where it is built: a calm scene never builds a wind solver
    from huddle_env.flow.wind import WindSolver

#: Overrides that turn any scene into the fully coupled reference (docs/model.md, "Coupling and time
#: stepping"): the article's 0.25 m grid with the limited wind scheme, every field on the article's
#: 0.02 s step and the wind time-marched every step (``Scene.replace(numerics="reference")`` does the same).
REFERENCE_NUMERICS: dict[str, Any] = dict(NUMERICS_PRESETS["reference"])


def boundaries_for(scene: Scene) -> dict:
    """The boundary specs of a scene: wind in from the west, out to the east, side walls per ``side_walls``;
    on open ice every side periodic (the fringe band, :func:`fringe_for`, drives the wind)."""
    if scene.domain.domain_kind == "open_ice":
        return {side: Periodic() for side in ("west", "east", "south", "north")}
    side = {"slip": Wall(slip=True), "noslip": Wall(), "periodic": Periodic()}[scene.domain.side_walls]
    return {"west": Inflow(scene.air.wind_speed, temperature=scene.air.air_temperature),
            "east": Outflow(), "south": side, "north": side}


def fringe_for(scene: Scene, wind_speed: float | None = None) -> Fringe | None:
    """The fringe band of an open-ice scene (None for the box): ``fringe_length`` at the domain's east end (and
    ``cross_fringe_length`` at its north end), peak rate ``fringe_strength``, far field the wind at ``wind_speed``
    (default the scene's) toward the weather's direction at t = 0 (0, the west wind, without weather)."""
    d = scene.domain
    if d.domain_kind != "open_ice":
        return None
    speed = scene.air.wind_speed if wind_speed is None else wind_speed
    w = scene.air.weather
    direction = w[0][2] if isinstance(w, tuple) else 0.0
    return Fringe(start=d.length_x - d.fringe_length, length=d.fringe_length, strength=d.fringe_strength,
                  velocity=wind_vector(float(speed), direction), cross_start=d.length_y - d.cross_fringe_length,
                  cross_length=d.cross_fringe_length)


#: the entropy that sets weather="random"'s stream apart from the run's own (a run's seed s draws its weather
#: from np.random.default_rng([s, WEATHER_STREAM]), so its placement and relocation draws are unchanged)
WEATHER_STREAM = 0x57EA


def weather_for(scene: Scene, seed: int | None) -> Schedule | None:
    """The weather schedule of a run: None (constant), the scene's schedule, or, for weather='random', one drawn
    from the run's seed within :data:`~huddle_env.scene.WEATHER_RANDOM` (direction 0 on the walled box)."""
    w = scene.air.weather
    if w is None or isinstance(w, tuple):
        return w
    rng = np.random.default_rng(None if seed is None else [int(seed), WEATHER_STREAM])
    return random_schedule(rng, scene.numerics.duration, (scene.air.wind_speed, scene.air.air_temperature),
                           WEATHER_RANDOM, turning=scene.domain.domain_kind == "open_ice")


class Simulation:
    """One coupled run of a :class:`~huddle_env.scene.Scene`.

    :param scene: the scene (frozen).
    :param seed: seed of the run's random stream (initial placement); the same
        seed gives the same trajectory bit for bit on the same machine.
    :param positions: optional (N, 2) body centres at t = 0, m, instead of the scene's placement
        (a warm start, e.g. from another run on another grid).
    :param air_temperature: optional initial air temperature, °C: an (nx, ny) array on this
        scene's grid, or a callable ``T(points (M, 2) m) -> (M,)`` sampled at the cell centres
        (``other_sim.heat.sample`` regrids another run's field). The heat budget starts from it.
    """

    def __init__(self, scene: Scene, seed: int | None = None, positions: Any = None,
                 air_temperature: Any = None) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a huddle_env.Scene; got {type(scene).__name__}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or None; got {seed!r}")
        if positions is None:  # the birds fit their placement: checked before anything is allocated
            limits.check(scene, placement=True)
        numba_cache.announce_if_cold()  # one line on stderr while the kernels compile the first time
        self.scene = scene
        self.seed = seed
        a, p = scene.air, scene.penguins
        nm = scene.numerics
        self._assemble()
        self.rng = np.random.default_rng(seed)
        if positions is None:
            self.positions = initial_positions(scene, self.rng)
        else:  # a warm start: bodies where the caller says (e.g. another run's state)
            self.positions = check_positions(scene, np.array(positions, dtype=np.float64), "positions")
        self.velocities = np.zeros_like(self.positions)
        n = p.n_penguins
        self.time = 0.0
        self.n_steps = 0
        self.energy_lost = np.zeros(n)        # J, cumulative metabolic heat lost per penguin
        self.distance_walked = np.zeros(n)    # m, cumulative
        self.last_step_energy = np.zeros(n)   # J lost over the last coupling step
        self.last_step_distance = np.zeros(n)  # m walked over the last coupling step
        self.wind_refreshes = 0
        self.frame_offset = np.zeros(2)  # m, (x, y): ground position = position + this (follow_colony, sim.frame)
        self.frame_shifts = 0            # shifts of the frame so far
        self._recording: Recording | None = None
        solid_fraction(self.grid, self.positions, p.body_radius, out=self._chi, ramp_width=self._ramp_width)
        # the wind: only when there is some
        self.wind: WindSolver | None = None
        if a.wind_speed > 0.0:
            self.wind = self._make_wind(self._chi)
            if nm.wind_spinup_time > 0:
                self.wind.advance(nm.wind_spinup_time)
            self._next_refresh = nm.wind_refresh_interval
            self._refreshed_at = self.positions.copy()  # body positions the wind last saw
        self.wind_refreshes_skipped = 0
        self.inflow_speed = float(a.wind_speed)  # m/s, the west inflow now (set_wind_speed changes it)
        self._inflow_changed = False
        self.weather = weather_for(scene, seed)  # the schedule the run follows (None: constant weather)
        self.wind_direction = 0.0 if self.weather is None else self.weather[0][2]  # degrees, the wind toward
        self._weather_changed = False  # the far field moved since the wind was last re-solved
        self._heat_pending = np.zeros(n)  # J lost by each penguin since the last temperature step
        self._heat_count = 0              # coupling steps since the last temperature step
        if air_temperature is not None:
            if callable(air_temperature):  # T(points (M, 2) m) -> (M,) °C, e.g. another run's heat.sample
                xc, yc = np.meshgrid(self.grid.x_centres, self.grid.y_centres, indexing="ij")
                field_ = np.asarray(air_temperature(np.column_stack([xc.ravel(), yc.ravel()])), dtype=np.float64)
                if field_.size != xc.size:
                    raise ValueError(f"air_temperature(points) must return one value per point; got shape {field_.shape}")
                field_ = field_.reshape(self.grid.shape)
            else:
                field_ = air_temperature
            try:
                self.heat.reset(field_)  # validates shape and finiteness; the budget starts here
            except ValueError as err:
                raise ValueError(f"air_temperature: {err}") from None
        self.relocating = np.zeros(n, dtype=np.int8)  # relocation state per bird (huddle_env.colony.relocation)
        self._relocation_dir = np.zeros((n, 2))
        self._update_exposure()

    def _assemble(self) -> None:
        """Build what follows from the scene alone: grid, boundaries, body integrator (no Verlet list yet),
        temperature solver (ambient air), buffers and the exposure ring. The wind solver needs an obstacle
        mask: :meth:`_make_wind`. (:meth:`__init__` and :func:`huddle_env.sim.checkpoint.read` both start here.)"""
        scene = self.scene
        d, a, p, b, nm = scene.domain, scene.air, scene.penguins, scene.behaviour, scene.numerics
        self.grid = Grid(d.shape, d.grid_spacing)
        limit = sph.stable_body_time_step(contact_stiffness=b.contact_stiffness, damping_time=b.damping_time)
        if nm.body_dt > limit:
            raise ValueError(f"body_dt = {nm.body_dt} s exceeds the stable body step {limit:.4g} s "
                             f"(contact_stiffness = {b.contact_stiffness} 1/s², damping_time = {b.damping_time} s)")
        self._boundaries = boundaries_for(scene)
        self._fringe = fringe_for(scene)
        self._chi = np.zeros(self.grid.shape)  # solid fraction of the bodies now (solid_fraction fills it)
        self._ramp_width = ramp_width_for_reach(p.solid_reach, self.grid.spacing)  # m, the χ ramp (solid_reach)
        self._bodies = BodyIntegrator(  # the body sub-steps in one compiled call (Verlet list inside)
            hard_core_distance=b.hard_core_distance, contact_distance=b.contact_distance,
            stiffness=b.contact_stiffness, max_speed=b.max_speed, damping_time=b.damping_time,
            bounds=d.body_bounds(p.body_radius), skin=nm.neighbour_skin)
        self._zero_u = np.zeros((self.grid.nx + 1, self.grid.ny))
        self._zero_v = np.zeros((self.grid.nx, self.grid.ny + 1))
        self.heat = HeatSolver(self.grid, self._boundaries, diffusivity=a.eddy_diffusivity,
                               ambient=a.air_temperature, layer_height=a.layer_height,
                               air_density=a.air_density, air_heat_capacity=a.air_heat_capacity,
                               vertical_exchange_time=a.vertical_exchange_time,
                               advection=nm.heat_advection, cfl=nm.heat_cfl, implicit_tolerance=nm.heat_tolerance,
                               fringe=self._fringe)
        self._source = np.zeros(self.grid.shape)
        self._ring = ring_offsets(p.body_radius, self.grid.spacing,
                                  offset_cells=ring_offset_cells(p.exposure_offset, self.grid.spacing))

    def _make_wind(self, solid: np.ndarray) -> WindSolver:
        """A new wind solver of the scene (the mean inflow, projected; not spun up) around the obstacle mask ``solid``."""
        from huddle_env.flow.wind import WindSolver  # imported here: a calm scene never builds a wind solver

        a, nm = self.scene.air, self.scene.numerics
        return WindSolver(shape=self.grid.shape, spacing=self.grid.spacing, viscosity=a.eddy_viscosity,
                          density=a.air_density, boundaries=self._boundaries, solid=solid,
                          projection_iterations=nm.projection_iterations, cfl=nm.wind_cfl,
                          advection=nm.wind_advection, fringe=self._fringe)

    # ----------------------------------------------------------------- state
    @property
    def n_penguins(self) -> int:
        return self.scene.penguins.n_penguins

    @property
    def heat_pending(self) -> float:
        """Heat the penguins have lost since the air temperature was last advanced, J (0 when
        ``heat_every`` = 1, or right after a temperature step): released + pending = lost."""
        return float(self._heat_pending.sum())

    @property
    def air_temperature(self) -> np.ndarray:
        """(nx, ny) air temperature at cell centres, °C."""
        return self.heat.temperature

    @property
    def solid(self) -> np.ndarray:
        """(nx, ny) solid fraction of the bodies the wind currently sees."""
        return self._chi

    def wind_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """Face velocities (u, v) of the wind, m/s (zeros in a calm scene)."""
        if self.wind is None:
            return self._zero_u, self._zero_v
        return self.wind.u, self.wind.v

    def wind_speed_field(self) -> np.ndarray:
        """(nx, ny) wind speed at cell centres, m/s."""
        if self.wind is None:
            return np.zeros(self.grid.shape)
        uv = self.wind.velocity_at_cells()
        return np.hypot(uv[..., 0], uv[..., 1])

    # -------------------------------------------------------------- exposure
    def _update_exposure(self) -> None:
        """Sample T and V at the penguins; set t_exp, t_wc, heat_loss (docs/model.md, "Exposure and heat loss")."""
        p = self.scene.penguins
        x = self.positions
        self.air_at_penguins = self.heat.sample(x)
        if self.wind is None:
            self.wind_at_penguins = np.zeros_like(x)
            self.exposure_wind_speed = np.zeros(len(x))
        else:
            # the ring of exposure_ring, sampled and averaged as ring_average does, in one compiled pass
            up, vp = self.wind.padded_faces()
            self.wind_at_penguins, self.exposure_wind_speed = ring_wind(self.grid, x, self._ring, up, vp, self._chi)
        self.t_exp = self.air_at_penguins.copy()
        # wind_chill + metabolic_heat_loss, compiled (the scene's parameters were checked when it was built; the
        # ring's speeds are means of |u| >= 0)
        self.t_wc, self.heat_loss = np.empty(len(x)), np.empty(len(x))
        thermal.wind_chill_and_heat_loss_into(self.t_exp, self.exposure_wind_speed, float(p.body_temperature),
                                              float(p.conductance), float(p.exposed_area), self.t_wc, self.heat_loss)
        self._density: np.ndarray | None = None  # local_density, computed when first asked for
        check_finite("penguin wind chill", self.t_wc, self.time)

    def _relocation_radius(self) -> float:
        """Distance from the centre of mass within which birds belong to the huddle, m (huddle_env.colony.relocation)."""
        b = self.scene.behaviour
        return math.sqrt(self.n_penguins / (math.pi * b.sph_rest_density)) + b.relocation_reach

    def _update_relocation(self) -> None:
        """Advance who is relocating from the exposure now (huddle_env.colony.relocation); off at relocation_drive 0.
        Called before each step that follows the rule (a caller's drive leaves the state alone)."""
        b = self.scene.behaviour
        if b.relocation_drive > 0.0:
            radius = self._relocation_radius()
            draws = self.rng.random(self.n_penguins)  # one per bird and step: the decision to leave
            p_start = -math.expm1(-self.scene.numerics.coupling_dt / b.relocation_wait)
            self._relocation_dir = relocation_directions(
                self.positions, self.t_wc, self.relocating, draws, start_probability=p_start,
                lower=b.lower_critical_temperature,
                margin=b.relocation_margin, radius=radius, inward=b.relocation_inward, push=b.relocation_push,
                wind_direction=self.wind_unit_vector)  # the leeward side of the wind now

    @property
    def local_density(self) -> np.ndarray:
        """(N,) SPH density with the perception smoothing length h, birds/m²."""
        if self._density is None:
            if self.n_penguins <= sph.DIRECT_DENSITY_MAX_N:  # sph.density's compiled path, without its checks
                self._density = np.empty(self.n_penguins)
                sph.density_direct(np.ascontiguousarray(self.positions), np.ones(self.n_penguins),
                                    self.scene.behaviour.smoothing_length, self._density)
            else:
                self._density = sph.density(self.positions, self.scene.behaviour.smoothing_length)
        return self._density

    def rule_drive(self) -> np.ndarray:
        """The *rule with relocation*, the simulation's built-in rule: the article's b(T_wc) ê as a drive in
        [−1, 1]² (units of ``max_drive``), (N, 2), except that relocating birds (``relocation_drive`` > 0,
        huddle_env.colony.relocation) walk round the huddle instead (the *article rule* alone, from an
        observation: :class:`huddle_env.envs.policies.ArticleRulePolicy`)."""
        b = self.scene.behaviour
        mag = thermal.huddle_drive(self.t_wc, lower=b.lower_critical_temperature, upper=b.upper_critical_temperature,
                                   slope=b.drive_slope, max_drive=b.max_drive)
        mag = np.asarray(mag)
        if b.relocation_drive > 0.0 and b.relocation_cohesion > 0.0:  # huddle birds close ranks
            rel = self.positions - self.positions.mean(axis=0)
            near = rel[:, 0] ** 2 + rel[:, 1] ** 2 <= self._relocation_radius() ** 2
            mag = np.where(near & (self.t_wc <= b.upper_critical_temperature),
                           np.maximum(mag, b.relocation_cohesion), mag)
        e = sph.huddle_direction(self.positions, mode=b.direction, h=b.smoothing_length)
        drive = (mag[:, None] / b.max_drive) * e
        if b.relocation_drive > 0.0 and self.relocating.any():  # walking round the huddle (or pushing in) instead
            moving = self.relocating != 0
            drive[moving] = (b.relocation_drive / b.max_drive) * self._relocation_dir[moving]
        return drive

    def _next_rule_drive(self) -> np.ndarray:
        """The rule's drive for the coming step: the relocation state advanced first, then :meth:`rule_drive`."""
        self._update_relocation()
        return self.rule_drive()

    def _validate_drive(self, drive: Any) -> np.ndarray:
        n = self.n_penguins
        raw = np.asarray(drive)
        if raw.dtype.kind not in "biuf":
            raise TypeError(f"drive must hold real numbers, shape ({n}, 2); got dtype {raw.dtype}")
        try:
            arr = np.asarray(drive, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"drive must be a numeric array of shape ({n}, 2); got {type(drive).__name__}") from None
        if arr.shape != (n, 2):
            raise ValueError(f"drive must have shape ({n}, 2); got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise ValueError(f"drive holds NaN or inf (penguin {bad}); drives must be finite, in [-1, 1]")
        return clip_drive(arr)

    # ------------------------------------------------------------------ step
    def step(self, drive: np.ndarray | None = None) -> None:
        """Advance one coupling step.

        :param drive: optional (N, 2) drives in [−1, 1] (values clipped, then
            the vector clipped to norm 1), in units of ``max_drive``: replaces the
            built-in rule b(T_wc) ê (what the environment's actions use).
        """
        self._step(self._next_rule_drive() if drive is None else self._validate_drive(drive))

    def steps(self, n: int, drive: np.ndarray | None = None,
              follow_rule: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``n`` coupling steps with one drive (validated once; None: the rule, re-evaluated
        every step) — what an environment's decision does. ``follow_rule``: optional (N,) booleans, the
        birds that follow the built-in rule (relocation included), re-evaluated every step, whatever
        their row of ``drive`` holds; the others keep ``drive``. Returns the (N,) heat lost, J, and the
        (N,) distance walked, m, summed over the ``n`` steps (the same sums as adding
        ``last_step_energy`` / ``last_step_distance`` after each :meth:`step`)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an integer >= 1 (coupling steps); got {n!r}")
        fixed = None if drive is None else self._validate_drive(drive)
        mask = None
        if follow_rule is not None and fixed is not None:
            mask = np.asarray(follow_rule)
            if mask.dtype != np.bool_ or mask.shape != (self.n_penguins,):
                raise ValueError(f"follow_rule must be a boolean array of shape ({self.n_penguins},); "
                                 f"got dtype {mask.dtype}, shape {mask.shape}")
            if mask.all():
                fixed, mask = None, None
            elif not mask.any():
                mask = None
        energy = np.zeros(self.n_penguins)
        dist = np.zeros(self.n_penguins)
        for _ in range(int(n)):
            if mask is not None:
                assert fixed is not None  # a mask only with a drive
                step_drive = fixed.copy()
                step_drive[mask] = self._next_rule_drive()[mask]
                self._step(step_drive)
            else:
                self._step(self._next_rule_drive() if fixed is None else fixed)
            energy += self.last_step_energy
            dist += self.last_step_distance
        return energy, dist

    def _step(self, drive: np.ndarray) -> None:
        """One coupling step with a validated (N, 2) drive, in the model's order (docs/model.md, "Coupling and
        time stepping"): the heat lost enters the air, the bodies move, the wind sees the new obstacles, the
        birds' exposure is sampled, and the step is recorded if due."""
        dt = self.scene.numerics.coupling_dt
        self._heat_phase(dt)
        self._body_phase(drive, dt)
        if self.weather is not None:
            wind_coupling.weather_phase(self)
        wind_coupling.wind_phase(self, dt)
        self._update_exposure()
        if self.scene.domain.follow_colony:  # open ice: the frame follows the colony (huddle_env.sim.frame)
            frame.follow_colony(self)
        if self._recording is not None and self.time >= self._recording.next_time - 1e-9:
            self._record_now()

    def _heat_phase(self, dt: float) -> None:
        """The heat the birds lose this step into the air, and the air temperature advanced (every ``heat_every``
        coupling steps, multi-rate: the heat of those steps enters at once, at the positions now, as its mean
        power; energy exact)."""
        k = self.scene.numerics.heat_every
        power: np.ndarray | None = self.heat_loss  # k = 1: this step's heat as is (no round trip through J)
        if k > 1:
            self._heat_pending += self.heat_loss * dt
            self._heat_count += 1
            power = self._heat_pending / (k * dt) if self._heat_count == k else None
        if power is not None:
            deposit_heat(self.grid, self.positions, power, self.scene.penguins.heat_deposition_radius, out=self._source)
            u, v = self.wind_faces()
            self.heat.advance(k * dt, u, v, self._source)
            self._heat_pending[...] = 0.0
            self._heat_count = 0
        self.last_step_energy = self.heat_loss * dt
        self.energy_lost += self.last_step_energy

    def _body_phase(self, drive: np.ndarray, dt: float) -> None:
        """The bodies moved by the drive (and the SPH pressure, if on) over ``body_dt`` sub-steps: contact force,
        semi-implicit step, hard core, walls as a constraint of the projection, in one compiled call
        (huddle_env.colony.bodies; the arrays are the simulation's own: float64, (N, 2), C-contiguous; the drive
        was validated, the positions checked finite after every step); the clock advances."""
        b, nm = self.scene.behaviour, self.scene.numerics
        acc_drive = b.max_drive * drive
        if b.sph_pressure_stiffness > 0.0:
            acc_drive = acc_drive + sph.pressure_acceleration(
                self.positions, h=b.smoothing_length, stiffness=b.sph_pressure_stiffness,
                rest_density=b.sph_rest_density)
        n_sub = max(1, int(math.ceil(dt / nm.body_dt - 1e-9)))
        self.positions, self.velocities, walked = self._bodies.advance_checked(
            self.positions, self.velocities, np.ascontiguousarray(acc_drive, dtype=np.float64), dt / n_sub, n_sub)
        check_finite("penguin positions", self.positions, self.time + dt)
        self.last_step_distance = walked
        self.distance_walked += walked
        self.time += dt
        self.n_steps += 1

    @property
    def wind_unit_vector(self) -> tuple[float, float]:
        """The unit vector the far-field wind blows toward now (the weather's direction; (1, 0) without one)."""
        return unit_vector(self.wind_direction)

    def solid_change(self) -> float:
        """Relative L1 change of the solid fraction since the wind last saw it: Σ|χ − χ_wind| / Σ χ_wind
        (0 in a calm scene or with no solid; what ``wind_refresh_solid_tolerance`` is compared with)."""
        if self.wind is None:
            return 0.0
        seen = self.wind.solid
        total = float(seen.sum())
        return float(np.abs(self._chi - seen).sum()) / total if total > 0.0 else 0.0

    def _refresh_wind(self) -> None:
        """Re-solve the wind round the bodies now (:func:`huddle_env.sim.wind_coupling.refresh`)."""
        wind_coupling.refresh(self)

    def _set_wind(self, wind: WindSolver, speed: float, shift: bool = False) -> None:
        """The wind's speed from now on (:func:`huddle_env.sim.wind_coupling.set_wind`)."""
        wind_coupling.set_wind(self, wind, speed, shift)

    @property
    def neighbour_builds(self) -> int:
        """Builds of the Verlet neighbour list so far (``neighbour_skin`` > 0; with 0, a search every sub-step)."""
        return self._bodies.neighbour_builds

    def set_wind_speed(self, speed: float) -> None:
        """Change the inflow wind speed from now on (a gust hook): the west inflow blows at ``speed`` m/s.

        The wind is re-solved at the next coupling step whatever the refresh schedule (then on the
        schedule again). The inflow temperature and the wind's direction are unchanged; a run with
        ``weather`` sets the speed from its schedule at every step. A calm scene (``wind_speed = 0``) has
        no wind solver: build the scene with a wind to vary it.

        Example, a gust of ±50 % with a 2-minute period::

            for k in range(n_steps):
                sim.set_wind_speed(5.0 * (1 + 0.5 * math.sin(2 * math.pi * sim.time / 120)))
                sim.step()
        """
        if isinstance(speed, bool) or not isinstance(speed, (int, float, np.integer, np.floating)) \
                or not math.isfinite(speed) or speed < 0:
            raise ValueError(f"speed must be a finite wind speed >= 0 in m/s; got {speed!r}")
        if self.wind is None:
            raise ValueError("set_wind_speed: this scene was built calm (wind_speed = 0), so it has no wind "
                             "solver; build the scene with wind_speed > 0 to vary the wind")
        if float(speed) == self.inflow_speed:
            return
        self._set_wind(self.wind, float(speed))
        self.inflow_speed = float(speed)
        self._inflow_changed = True

    def run(self, until: float | None = None, progress: bool = False) -> Simulation:
        """Step until simulated time ``until`` (s; default: the scene's duration)."""
        until = self.scene.numerics.duration if until is None else until
        if not isinstance(until, (int, float, np.integer, np.floating)) or not math.isfinite(until) or until < 0:
            raise ValueError(f"until must be a finite simulated time >= 0 in s; got {until!r}")
        dt = self.scene.numerics.coupling_dt
        n = max(0, int(math.ceil((until - self.time) / dt - 1e-9)))
        if self.n_steps + n > limits.LIMITS["coupling_steps_per_run"]:
            raise ValueError(f"until = {until!r} s gives {self.n_steps + n:.3g} coupling steps of {dt:g} s; at most "
                             f"{limits.LIMITS['coupling_steps_per_run']:.3g} (limit coupling_steps_per_run in "
                             "huddle_env.limits)")
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=n, unit="step", desc=f"{self.scene.name} N={self.n_penguins}", mininterval=0.5)
        try:
            for _ in range(n):
                self.step()
                if bar is not None:
                    bar.update(1)
                    if self.n_steps % 50 == 0:
                        bar.set_postfix(t_min=f"{self.time / 60:.1f}", tnz=f"{self.tnz_fraction():.2f}")
        finally:
            if bar is not None:
                bar.close()
        return self

    # ------------------------------------------------------------ checkpoint
    #: per-penguin arrays that are state (huddle_env.sim.state)
    STATE_ARRAYS = sim_state.STATE_ARRAYS
    #: the exposure arrays, which follow from the positions, the air and the wind (:meth:`_update_exposure`)
    _EXPOSURE = sim_state.EXPOSURE

    def state_dict(self) -> dict[str, tuple[dict | None, dict[str, np.ndarray]]]:
        """The whole state that evolves, by component (:func:`huddle_env.sim.state.state_dict`)."""
        return sim_state.state_dict(self)

    @classmethod
    def from_state_dict(cls, scene: Scene, seed: int | None, rng_state: dict,
                        state: dict[str, tuple[dict | None, dict[str, np.ndarray]]]) -> Simulation:
        """A simulation of ``scene`` given a :meth:`state_dict` (and the random generator's
        ``bit_generator.state``, PCG64): rebuilt from the scene, then each component given its part, the values
        checked (:func:`huddle_env.sim.state.load`: ValueError)."""
        sim = cls.__new__(cls)
        sim.scene = scene
        sim.seed = seed
        sim._assemble()
        sim_state.load(sim, rng_state, state, fringe_for(scene))
        return sim

    def save(self, path: str | Path) -> Path:
        """Write a checkpoint: the whole state (fields, bodies, clocks, random stream) as data.

        Format (:mod:`huddle_env.sim.checkpoint`): ``HUDDLECK`` magic, version (1 byte), payload length
        (8 bytes), SHA-256 of the payload (32 bytes), payload: an ``.npz`` archive of the arrays and
        ``state.json`` (the scene, the scalar state, the random generator's state). A recording in
        progress is not included (:meth:`Recording.save` writes it). Restoring with :meth:`load`
        continues the run bit for bit. The file is replaced atomically: a failed save leaves the
        previous one intact.
        """
        return checkpoint.write(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Simulation:
        """Restore a checkpoint written by :meth:`save`; nothing in the file is executed (no pickle).

        Raises :class:`CheckpointError` for anything else: truncated or corrupted files, another
        version (the pickle checkpoints of version 1 included), members missing or unexpected,
        arrays of the wrong dtype or shape, JSON of the wrong types or with unknown keys.
        """
        return checkpoint.read(cls, path)

    # --------------------------------------------------------------- metrics
    def tnz_fraction(self) -> float:
        b = self.scene.behaviour
        return float(np.mean(thermal.in_thermoneutral_zone(self.t_wc, lower=b.lower_critical_temperature,
                                                           upper=b.upper_critical_temperature)))

    def metrics(self) -> dict[str, Any]:
        """Huddle and thermal metrics now (docs/model.md, "Metrics"): see :func:`huddle_env.analysis.huddle_summary`;
        huddles linked at the scene's :func:`~huddle_env.analysis.huddle_contact_distance` (4 body radii), which is
        also the perimeter rule's neighbourhood."""
        b = self.scene.behaviour
        link = analysis.huddle_contact_distance(self.scene.penguins.body_radius)
        out = analysis.huddle_summary(self.positions, self.t_wc, self.t_exp, self.heat_loss,
                                      wind_direction=self.wind_unit_vector, contact_distance=link,
                                      neighbour_radius=link,
                                      lower=b.lower_critical_temperature, upper=b.upper_critical_temperature)
        out["time_s"] = self.time
        out["mean_heat_loss_w"] = float(np.mean(self.heat_loss))
        out["mean_speed_m_s"] = float(np.mean(np.hypot(self.velocities[:, 0], self.velocities[:, 1])))
        out["max_air_temperature"] = float(np.max(self.heat.temperature))
        out["wind_refreshes"] = self.wind_refreshes
        out["wind_direction_deg"] = float(self.wind_direction)  # the weather now (per frame in a recording)
        out["far_wind_speed_m_s"] = float(self.inflow_speed)
        out["ambient_temperature_c"] = float(self.heat.ambient)
        out["frame_offset_x_m"] = float(self.frame_offset[0])  # the frame's place on the ground (follow_colony)
        out["frame_offset_y_m"] = float(self.frame_offset[1])
        return out

    def record(self, every: float = 60.0, snapshot_stride: int = 1) -> Recording:
        """Start recording metrics and snapshots every ``every`` simulated s; returns the :class:`Recording`."""
        if not (isinstance(every, (int, float)) and math.isfinite(every) and every > 0):
            raise ValueError(f"every must be a finite time > 0 in s; got {every!r}")
        if isinstance(snapshot_stride, bool) or not isinstance(snapshot_stride, (int, np.integer)) \
                or not 1 <= snapshot_stride <= max(self.grid.shape):
            raise ValueError(f"snapshot_stride must be an integer in [1, {max(self.grid.shape)}] (every that many "
                             f"cells of the {self.grid.shape[0]} x {self.grid.shape[1]} grid); got {snapshot_stride!r}")
        self._recording = Recording(every=float(every), next_time=self.time, snapshot_stride=int(snapshot_stride))
        self._record_now()
        return self._recording

    def _record_now(self) -> None:
        rec = self._recording
        assert rec is not None  # called once record() has started a recording
        rec.times.append(self.time)
        rec.rows.append({k: v for k, v in self.metrics().items() if np.isscalar(v)})
        rec.positions.append(self.positions.copy())
        rec.t_wc.append(self.t_wc.copy())
        rec.heat_loss.append(self.heat_loss.copy())
        s = rec.snapshot_stride
        rec.wind_speed.append(self.wind_speed_field()[::s, ::s].astype(np.float32))
        rec.air_temperature.append(self.heat.temperature[::s, ::s].astype(np.float32))
        while rec.next_time <= self.time + 1e-9:
            rec.next_time += rec.every
