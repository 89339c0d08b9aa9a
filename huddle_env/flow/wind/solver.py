"""The wind solver: :class:`WindSolver` (one step, the stable step, advance, settle, the solid force)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import cast

import numpy as np

from huddle_env import threads as _threads
from huddle_env.errors import check_finite
from huddle_env.flow.boundaries import SIDES, Inflow, Wall, check_net_inflow, validate_boundaries, with_profile
from huddle_env.flow.fringe import Fringe, relax_faces, relax_rows
from huddle_env.flow.grid import Grid
from huddle_env.flow.pressure import PoissonSolver, axis_kind
from huddle_env.flow.roll import roll_cells, roll_padded
from huddle_env.flow.wind import bounds, parameters
from huddle_env.flow.wind.advection import predictor_limited
from huddle_env.flow.wind.ghosts import (
    INFLOW,
    OUTFLOW,
    PERIODIC,
    SLIP,
    WALL,
    boundary_code,
    far_indices,
    fill_ghosts,
    sync_periodic,
)
from huddle_env.flow.wind.obstacles import (
    cell_force_density,
    column_blockage,
    cut_blockage,
    penalised_faces,
    refill_vacated_pressure,
)
from huddle_env.flow.wind.parameters import (
    _LIMITER_COEFFICIENTS,
    DEFAULT_ADVECTION,
    DEFAULT_CFL,
    DEFAULT_LIMITER,
    DEFAULT_PENALTY_TIME,
    DEFAULT_PROJECTION_ITERATIONS,
    _number,
)
from huddle_env.flow.wind.projection import (
    divergence,
    divergence_parallel,
    finish_pass,
    finish_pass_parallel,
    hybrid_fringe_to_rhs,
    hybrid_fringe_to_rhs_parallel,
    hybrid_to_rhs,
    hybrid_to_rhs_parallel,
    penalise,
    penalise_divergence,
    penalise_divergence_parallel,
)
from huddle_env.flow.wind.sampling import sample_faces


class WindSolver:
    """Incompressible wind on a MAC grid with Brinkman obstacles (see the module docstring).

    :param shape: (nx, ny) cells.
    :param spacing: cell side Δ, m (> 0).
    :param viscosity: kinematic (effective) viscosity ν, m²/s (>= 0).
    :param density: air density ρ, kg/m³ (> 0); scales ``pressure`` and the forces only.
    :param boundaries: ``{side: spec}`` for west/east/south/north (missing sides: no-slip wall).
    :param solid: solid fraction χ at cell centres, (nx, ny) in [0, 1], or None.
    :param penalty_time: Brinkman relaxation time η, s (> 0); default :data:`DEFAULT_PENALTY_TIME`.
    :param projection_iterations: penalise/project passes per step (>= 1); default the scene's
        ``projection_iterations``.
    :param cfl: safety factor in (0, 1] on the stable step used by :meth:`advance`; default the
        scene's ``wind_cfl``.
    :param body_force: uniform acceleration (fx, fy), m/s² (e.g. a pressure gradient driving a periodic channel).
    :param velocity: initial field passed to :meth:`reset`.
    :param advection: momentum advection scheme, ``"limited"`` (TVD-limited MUSCL face values
        + Heun) or ``"hybrid"`` (central / donor-cell blend, forward Euler); module docstring;
        default the scene's ``wind_advection``.
    :param limiter: limiter of the limited scheme, ``"koren"`` (default) or ``"mc"``.
    :param incremental_pressure: True (default): the predictor carries the last
        step's pressure gradient and the projection solves for the increment
        (van Kan); False: classical Chorin (the projection supplies the whole
        pressure each step), kept for comparison — it leaks ~dt·∇p/ρ through
        the solid (benchmarks/results/wind_convergence.md, leak table).
    :param fringe: a :class:`~huddle_env.flow.fringe.Fringe` band returning the wind to its far field
        (open ice: every side periodic, no inflow); None (default): no band.
    """

    def __init__(self, shape: tuple[int, int], spacing: float, viscosity: float, density: float = 1.0,
                 boundaries: Mapping | None = None, solid: np.ndarray | None = None,
                 penalty_time: float = DEFAULT_PENALTY_TIME,
                 projection_iterations: int = DEFAULT_PROJECTION_ITERATIONS, cfl: float = DEFAULT_CFL,
                 body_force: tuple[float, float] = (0.0, 0.0), velocity=None, incremental_pressure: bool = True,
                 advection: str = DEFAULT_ADVECTION, limiter: str = DEFAULT_LIMITER, fringe: Fringe | None = None):
        checked = parameters.checked(spacing, viscosity, density, penalty_time, cfl, projection_iterations,
                                     incremental_pressure, advection, limiter, body_force)
        if isinstance(shape, (str, bytes)) or not hasattr(shape, "__len__") or len(shape) != 2:
            raise ValueError(f"shape must be a pair of cell counts (nx, ny); got {shape!r}")
        self.grid = Grid(cast("tuple[int, int]", tuple(shape)), checked.pop("spacing"))  # Grid checks the rest
        self.viscosity: float = checked["viscosity"]
        self.density: float = checked["density"]
        self.penalty_time: float = checked["penalty_time"]
        self.cfl: float = checked["cfl"]
        self.projection_iterations: int = checked["projection_iterations"]
        self.incremental_pressure: bool = checked["incremental_pressure"]
        self.advection: str = checked["advection"]
        self.limiter: str = checked["limiter"]
        self.body_force: tuple[float, float] = checked["body_force"]
        self.boundaries = validate_boundaries(boundaries)

        g = self.grid
        nx, ny, h = g.nx, g.ny, g.spacing
        b = self.boundaries
        self._codes = np.array([boundary_code(b[s]) for s in SIDES], dtype=np.int64)
        self._wall_speed = np.array([bc.velocity if isinstance(bc, Wall) else 0.0 for bc in (b[s] for s in SIDES)])
        self._wall_max = float(np.abs(self._wall_speed).max())
        self._bound_cache: tuple[tuple | None, float] = (None, math.inf)  # (inputs, speed_bound())
        # (inputs, the bound of _column_speed_scale()): the check reads it every step
        self._column_cache: tuple[tuple | None, float] = (None, math.inf)
        along = {"west": g.y_centres, "east": g.y_centres, "south": g.x_centres, "north": g.x_centres}
        self._profiles = {s: (bc.speed(along[s]) if isinstance(bc, Inflow) else np.zeros(along[s].shape))
                          for s, bc in ((s, b[s]) for s in SIDES)}
        # largest |inflow speed| per side (the speed bound reads it every step; set_inflow updates it)
        self._profile_max = {s: float(np.abs(p).max()) if p.size else 0.0 for s, p in self._profiles.items()}
        cw, ce, cs, cn = self._code_ints = tuple(int(c) for c in self._codes)
        # range of unknown (computed) faces per axis
        self._ilo = 0 if cw in (OUTFLOW, PERIODIC) else 1
        self._ihi = nx if ce == OUTFLOW else nx - 1
        self._jlo = 0 if cs in (OUTFLOW, PERIODIC) else 1
        self._jhi = ny if cn == OUTFLOW else ny - 1
        self._px = cw == PERIODIC
        self._py = cs == PERIODIC
        cond = {WALL: "N", SLIP: "N", INFLOW: "N", OUTFLOW: "D", PERIODIC: "P"}
        kinds = (axis_kind(cond[cw], cond[ce]), axis_kind(cond[cs], cond[cn]))
        if OUTFLOW not in (cw, ce, cs, cn):
            check_net_inflow(self._profiles, h, "boundaries")
        self._poisson = PoissonSolver((nx, ny), h, kinds)
        if fringe is not None and not isinstance(fringe, Fringe):
            raise ValueError(f"fringe must be a huddle_env.flow.fringe.Fringe or None; got {fringe!r}")
        if fringe is not None and not (self._px and self._py):
            raise ValueError("fringe: a fringe band needs every side Periodic (open ice); got boundaries "
                             f"{ {s: type(b[s]).__name__ for s in SIDES} }")
        self._fringe = fringe
        if fringe is not None:
            self._fringe_rate_u = np.ascontiguousarray(fringe.rate(g.x_faces))
            self._fringe_rate_v = np.ascontiguousarray(fringe.rate(g.x_centres))
            # the band across y, per row (empty without one: the step is the east band's alone)
            self._fringe_rate_uy = np.ascontiguousarray(fringe.rate_y(g.y_centres)) if fringe.crossed else np.zeros(0)
            self._fringe_rate_vy = np.ascontiguousarray(fringe.rate_y(g.y_faces)) if fringe.crossed else np.zeros(0)

        self._up = np.zeros((nx + 3, ny + 2))
        self._vp = np.zeros((nx + 2, ny + 3))
        self._us = np.zeros_like(self._up)
        self._vs = np.zeros_like(self._vp)
        # Heun's intermediate stage (limited scheme) and the far-upwind stencil indices
        self._u1 = np.zeros_like(self._up)
        self._v1 = np.zeros_like(self._vp)
        self._far = (far_indices(nx + 3, nx, self._px), far_indices(ny + 2, ny, self._py),
                     far_indices(nx + 2, nx, self._px), far_indices(ny + 3, ny, self._py))
        self._rhs = np.zeros((nx, ny))
        self._pp = np.zeros((nx + 2, ny + 2))  # padded pressure, Pa
        self.time = 0.0
        self._last_dt: float | None = None
        self._umax = 0.0
        self._vmax = 0.0
        self.set_solid(solid)
        self.reset(velocity)

    # ----------------------------------------------------------------- state

    @property
    def u(self) -> np.ndarray:
        """x velocity on west/east faces, (nx + 1, ny), m/s (a view of the solver's state)."""
        return self._up[1:-1, 1:-1]

    @property
    def v(self) -> np.ndarray:
        """y velocity on south/north faces, (nx, ny + 1), m/s (a view of the solver's state)."""
        return self._vp[1:-1, 1:-1]

    @property
    def pressure(self) -> np.ndarray:
        """Dynamic pressure p at cell centres, (nx, ny), Pa (ρ × the kinematic pressure); p = 0 at an
        outflow face, zero-mean increments where every side is Neumann/periodic. A view."""
        return self._pp[1:-1, 1:-1]

    @property
    def solid(self) -> np.ndarray:
        """Solid fraction χ at cell centres, (nx, ny)."""
        return self._chi

    #: the arrays that are state: padded faces and pressure, the obstacle mask the wind last saw, the last step's
    #: forces on it, and the predictor's buffers (us, vs: they swap with the faces every step and entries of them
    #: are read again before being rewritten). Heun's stage and the Poisson right-hand side are rewritten before
    #: every read, so they are not state.
    STATE_ARRAYS = ("up", "vp", "us", "vs", "pp", "chi", "force_u", "force_v")

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        """What evolves, as (JSON scalars, arrays): the clock, the last step, the speed extremes, and
        :attr:`STATE_ARRAYS`."""
        scalars = {"time": float(self.time), "last_dt": None if self._last_dt is None else float(self._last_dt),
                   "umax": float(self._umax), "vmax": float(self._vmax), "initial_speed": float(self._initial_speed)}
        return scalars, {name: getattr(self, "_" + name) for name in self.STATE_ARRAYS}

    def load_state_dict(self, scalars: dict, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_dict` gave, onto a solver built round the same obstacle mask (values
        checked by the caller; the forces must have one entry per penalised face: ValueError otherwise)."""
        for name in ("force_u", "force_v"):
            want = getattr(self, "_" + name).shape
            if arrays[name].shape != want:
                raise ValueError(f"wind_{name}: shape {arrays[name].shape}; the stored obstacle mask has "
                                 f"{want[0]} penalised faces")
        for name in self.STATE_ARRAYS:
            setattr(self, "_" + name, arrays[name])
        self.time, self._last_dt = scalars["time"], scalars["last_dt"]
        self._umax, self._vmax, self._initial_speed = scalars["umax"], scalars["vmax"], scalars["initial_speed"]

    def set_solid(self, solid: np.ndarray | None) -> None:
        """Set the obstacle mask: solid fraction χ ∈ [0, 1] at cell centres, (nx, ny), or None (no solid)."""
        g = self.grid
        nx, ny = g.shape
        if solid is None:
            chi = np.zeros((nx, ny))
        else:
            chi = np.asarray(solid, dtype=float)
            if chi.shape != (nx, ny):
                raise ValueError(f"solid must have shape {(nx, ny)} (cell centres); got {chi.shape}")
            if not np.all(np.isfinite(chi)):
                raise ValueError("solid must be finite; got NaN or inf entries")
            lo, hi = float(chi.min()), float(chi.max())
            if lo < 0.0 or hi > 1.0:
                raise ValueError(f"solid must lie in [0, 1]; got values in [{lo!r}, {hi!r}]")
            chi = chi.copy()
        old = getattr(self, "_chi", None)
        self._chi = chi
        # blockage: the narrowest open cross-section across each axis sets how fast the inflow must pass.
        # Per grid column (cheap; what the pressure refill scales with) here; along the narrowest cut
        # (speed_bound) when first asked for
        self._column_blockage = column_blockage(chi, g.spacing, g.lengths)
        self._cut_blockage: tuple[float, float] | None = None
        if old is not None:
            self._refill_pressure(old, chi)
        self._penalise_faces()

    def _penalise_faces(self) -> None:
        """The penalised faces of the mask χ now (χ > 0 on the face) with their solid fraction, the forces on
        them zeroed."""
        (self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v,
         self._chi_v) = penalised_faces(self._chi, self._px, self._py, self._ilo, self._ihi, self._jlo, self._jhi)
        self._force_u = np.zeros(self._fi_u.shape[0])
        self._force_v = np.zeros(self._fi_v.shape[0])

    def roll(self, cells_x: int, cells_y: int) -> None:
        """Translate the whole state by whole cells on the doubly periodic grid (open ice): what stood at cell
        (i + cells_x, j + cells_y) stands at (i, j), the faces, pressure, predictor buffers, obstacle mask and
        the penalised faces' forces alike (huddle_env.flow.roll): a permutation of the values, so the field
        is the same field, moved. Every side must be Periodic (ValueError otherwise)."""
        if not (self._px and self._py):
            raise ValueError("roll: translating the wind needs every side Periodic (open ice); got boundaries "
                             f"{ {s: type(b).__name__ for s, b in self.boundaries.items()} }")
        nx, ny = self.grid.shape
        fu, fv = np.zeros((nx, ny)), np.zeros((nx, ny))  # the periodic faces 0..n-1 (face n is face 0)
        fu[self._fi_u, self._fj_u] = self._force_u
        fv[self._fi_v, self._fj_v] = self._force_v
        for name in ("_up", "_vp", "_us", "_vs", "_pp"):
            getattr(self, name)[...] = roll_padded(getattr(self, name), cells_x, cells_y, (nx, ny))
        self._chi = roll_cells(self._chi, cells_x, cells_y)
        self._column_blockage = column_blockage(self._chi, self.grid.spacing, self.grid.lengths)
        self._cut_blockage = None
        self._penalise_faces()
        self._force_u[...] = roll_cells(fu, cells_x, cells_y)[self._fi_u, self._fj_u]
        self._force_v[...] = roll_cells(fv, cells_x, cells_y)[self._fi_v, self._fj_v]

    #: a pressure above this many ρ U² (U the speed scale) in a cell a body is leaving is a stale penalty
    #: pressure (see :meth:`_refill_pressure`)
    PENALTY_PRESSURE_FACTOR = 100.0

    def _refill_pressure(self, old: np.ndarray, new: np.ndarray, sweeps: int = 50) -> None:
        """Give cells that the solid has left (χ > 0 before, 0 now), and every mostly fluid cell (χ < 0.5)
        that holds a penalty pressure above ``PENALTY_PRESSURE_FACTOR`` ρU² (far above any dynamic pressure
        of the flow: a body pressed against the inflow holds ~1e5 Pa; ρU² ~ 35 Pa), the pressure of their
        fluid neighbours (:func:`~huddle_env.flow.wind.obstacles.refill_vacated_pressure`)."""
        bound = self.PENALTY_PRESSURE_FACTOR * self.density * max(self._column_speed_scale(), 1.0) ** 2
        refill_vacated_pressure(self.pressure, old, new, bound, sweeps)  # a view of the padded array's interior

    def reset(self, velocity=None, project: bool = True) -> None:
        """Set the velocity field and the clock to 0.

        :param velocity: None (uniform field equal to the mean inflow speed of
            the west/east/south/north inflows, or zero), a pair of face arrays
            ``(u (nx+1, ny), v (nx, ny+1))``, or a callable ``f(x, y) -> (u, v)``
            evaluated at the u-face and v-face positions (m -> m/s).
        :param project: make the field discretely divergence-free (and apply the
            boundary conditions) with one projection.
        """
        g = self.grid
        u = self.u
        v = self.v
        if velocity is None:
            ux = 0.0
            vy = 0.0
            if self._codes[0] == INFLOW:
                ux = float(self._profiles["west"].mean())
            elif self._codes[1] == INFLOW:
                ux = -float(self._profiles["east"].mean())
            if self._codes[2] == INFLOW:
                vy = float(self._profiles["south"].mean())
            elif self._codes[3] == INFLOW:
                vy = -float(self._profiles["north"].mean())
            if self._fringe is not None:  # open ice: the far field
                ux, vy = self._fringe.velocity
            u[...] = ux
            v[...] = vy
        else:
            u[...], v[...] = g.face_values(velocity)
        self._apply_boundaries(self._up, self._vp)
        self._us[...] = self._up
        self._vs[...] = self._vp
        self._u1[...] = self._up
        self._v1[...] = self._vp
        self.time = 0.0
        self._pp[...] = 0.0
        self._force_u[...] = 0.0
        self._force_v[...] = 0.0
        self._last_dt = None
        if project:
            self._project(self._up, self._vp, 1.0, passes=1)
            self._apply_boundaries(self._up, self._vp)
            self._pp[...] = 0.0
        self._umax = float(np.abs(self.u).max())
        self._vmax = float(np.abs(self.v).max())
        self._initial_speed = max(self._umax, self._vmax)

    # ----------------------------------------------------------------- bounds and inflow

    #: the physical speed bound as a multiple of the speed scale (huddle_env.flow.wind.bounds)
    SPEED_BOUND_FACTOR = bounds.SPEED_BOUND_FACTOR

    @property
    def _blockage(self) -> tuple[float, float]:
        """(side length / narrowest open cross-section) across x and across y
        (:func:`~huddle_env.flow.wind.obstacles.cut_blockage`), computed for the mask's first
        :meth:`speed_bound` after :meth:`set_solid`, then kept."""
        if self._cut_blockage is None:
            self._cut_blockage = cut_blockage(self._chi, self.grid.spacing, self.grid.lengths)
        return self._cut_blockage

    def speed_bound(self) -> float:
        """Largest physical face speed, m/s: ``SPEED_BOUND_FACTOR`` × the speed scale of the problem.

        The scale is the largest of the inflow speeds times the blockage of the obstacles (side
        length / narrowest open cross-section across the flow along any path of cells, ``_blockage``:
        a line of bodies across the channel, straight or slanting, forces the whole inflow through
        its gaps, so that mass conservation sets the mean speed across them), the moving-wall
        speeds, the field's speed at the last :meth:`reset`, and, with a body force f, both √(|f| L)
        and the Poiseuille speed |f| L²/(8ν) of the longest side L. Each :meth:`step` raises
        :class:`NumericalInstabilityError` when a face exceeds it.
        """
        key = (self._initial_speed, self._blockage, self.body_force, self.viscosity, *self._profile_max.values(),
               self.far_field)
        if key == self._bound_cache[0]:
            return self._bound_cache[1]
        bound = self._speed_bound(self._blockage)
        self._bound_cache = (key, bound)
        return bound

    def _column_speed_scale(self) -> float:
        """The speed scale of :meth:`speed_bound` with the blockage of the most blocked straight grid
        column (χ counted as the closed fraction of a cell): never above the scale along the narrowest
        cut, and cheap (the pressure refill's scale; the per-step check's first test)."""
        key = (self._initial_speed, self._column_blockage, self.body_force, self.viscosity,
               *self._profile_max.values(), self.far_field)
        if key != self._column_cache[0]:
            self._column_cache = (key, self._speed_bound(self._column_blockage))
        return self._column_cache[1] / self.SPEED_BOUND_FACTOR

    def _speed_bound(self, blockage: tuple[float, float]) -> float:
        return bounds.speed_bound(blockage, self._initial_speed, self._wall_max, self._profile_max, self.far_field,
                                  self.body_force, self.viscosity, self.grid.lengths)

    @property
    def fringe(self) -> Fringe | None:
        """The fringe band (open ice), or None."""
        return self._fringe

    @property
    def far_field(self) -> tuple[float, float] | None:
        """The far-field wind (U∞, V∞) the fringe returns the flow to, m/s; None without a fringe."""
        return None if self._fringe is None else self._fringe.velocity

    def set_far_field(self, velocity: tuple[float, float], shift: bool = False) -> None:
        """Change the far-field wind (U∞, V∞), m/s, the fringe returns the flow to (open ice only).

        :param shift: also add the change (ΔU, ΔV) to the whole field (every face, uniform, so still
            divergence free): the air far from the obstacles takes the new wind at once, as the box's does
            when its inflow changes (the projection carries an inflow across the box; on a periodic domain only
            the band changes the mean flow, and a cross wind would reach the field by advection alone); the
            obstacles' penalisation removes the shift inside them over the next steps."""
        if self._fringe is None:
            raise ValueError("set_far_field: this wind has no fringe band (only open ice has a far field); "
                             "change a boxed wind with set_inflow")
        old = self._fringe.velocity
        self._fringe = self._fringe.with_velocity(velocity)
        if shift:
            du, dv = self._fringe.velocity[0] - old[0], self._fringe.velocity[1] - old[1]
            if du != 0.0:
                self._up += du
            if dv != 0.0:
                self._vp += dv
            self._umax = float(np.abs(self.u).max())
            self._vmax = float(np.abs(self.v).max())

    def set_inflow(self, side: str, profile) -> None:
        """Change the normal speed of an ``Inflow`` side between steps (a gust, a turning wind).

        :param side: ``"west"``, ``"east"``, ``"south"`` or ``"north"``; must be an ``Inflow``.
        :param profile: speed into the domain, m/s: a finite number, a callable of the coordinate
            along the side (as :class:`~huddle_env.flow.boundaries.Inflow`), or an array of one value per
            boundary face along the side.

        The inflow temperature is kept. With no ``Outflow`` side the net inflow must stay zero.
        """
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}; got {side!r}")
        old = self.boundaries[side]
        if not isinstance(old, Inflow):
            raise ValueError(f"side {side!r} is a {type(old).__name__}, not an Inflow; only an Inflow's speed can be set")
        along = self.grid.y_centres if side in ("west", "east") else self.grid.x_centres
        new, speed = with_profile(side, old, profile, along)
        if OUTFLOW not in self._codes:
            check_net_inflow({**self._profiles, side: speed}, self.grid.spacing, f"set_inflow({side!r})")
        self._profiles[side] = speed
        self._profile_max[side] = float(np.abs(speed).max()) if speed.size else 0.0
        self.boundaries = {**self.boundaries, side: new}
        # every buffer: the step's work arrays carry the prescribed faces into the projection
        for up, vp in ((self._up, self._vp), (self._us, self._vs), (self._u1, self._v1)):
            self._apply_boundaries(up, vp)

    def _apply_boundaries(self, up, vp):
        p = self._profiles
        fill_ghosts(up, vp, self._codes, self._wall_speed, p["west"], p["east"], p["south"], p["north"])

    # ----------------------------------------------------------------- stepping

    def stable_time_step(self) -> float:
        """Largest stable step, s: ``cfl`` × the monotonicity bound of the advection scheme (module docstring).

        Uses the current max |u|, |v| (and the prescribed boundary speeds); the
        implicit penalisation adds no limit.
        """
        wall = self._wall_max
        return bounds.stable_time_step(self.advection, self.grid.spacing, self.viscosity, max(self._umax, wall),
                                       max(self._vmax, wall), self.body_force, self.cfl)

    def step(self, dt: float) -> None:
        """Advance one step of ``dt`` s; ``dt`` must not exceed :meth:`stable_time_step`."""
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
            raise TypeError(f"dt must be a time step in s (a number); got {dt!r}")
        limit = self.stable_time_step()
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite positive time in s; got {dt!r}")
        if dt > limit * (1.0 + 1e-12):
            raise ValueError(f"dt = {dt!r} s exceeds the stable time step {limit!r} s "
                             f"(cfl = {self.cfl}, viscosity = {self.viscosity} m²/s, "
                             f"max |u| = {max(self._umax, self._vmax):.4g} m/s)")
        self._step(dt)

    def _step(self, dt: float) -> None:
        """One step of ``dt`` s, already checked against the stable step (:meth:`step`, :meth:`advance`)."""
        h = self.grid.spacing
        threaded = _threads.parallel(self.grid.nx * self.grid.ny) > 1  # huddle_env.threads: the same result
        if self.advection == "hybrid" and self._fringe is not None:  # open ice: the fringe after the predictor
            p = self._profiles
            fu, fv = self._fringe.velocity
            (hybrid_fringe_to_rhs_parallel if threaded else hybrid_fringe_to_rhs)(self._up, self._vp, self._pp, self._us, self._vs, not self.incremental_pressure,
                                 self._codes, self._wall_speed, p["west"], p["east"], p["south"], p["north"],
                                 float(dt), self.viscosity, h, self.body_force[0], self.body_force[1], self.density,
                                 self._ilo, self._ihi, self._jlo, self._jhi, self._px, self._py,
                                 self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v, self._chi_v,
                                 dt / self.penalty_time, self.density / dt, self._force_u, self._force_v,
                                 self._fringe_rate_u, self._fringe_rate_v, self._fringe_rate_uy,
                                 self._fringe_rate_vy, fu, fv, self._rhs)
            probe = self._project(self._us, self._vs, dt, penalise=True, prepared=True)
        elif self.advection == "hybrid":  # everything up to the first Poisson solve in one compiled call
            p = self._profiles
            (hybrid_to_rhs_parallel if threaded else hybrid_to_rhs)(self._up, self._vp, self._pp, self._us, self._vs, not self.incremental_pressure,
                           self._codes, self._wall_speed, p["west"], p["east"], p["south"], p["north"],
                           float(dt), self.viscosity, h, self.body_force[0], self.body_force[1], self.density,
                           self._ilo, self._ihi, self._jlo, self._jhi, self._px, self._py,
                           self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v, self._chi_v,
                           dt / self.penalty_time, self.density / dt, self._force_u, self._force_v, self._rhs)
            probe = self._project(self._us, self._vs, dt, penalise=True, prepared=True)
        else:
            if not self.incremental_pressure:
                self._pp[...] = 0.0
            self._apply_boundaries(self._up, self._vp)
            self._force_u[...] = 0.0
            self._force_v[...] = 0.0
            args = (float(dt), self.viscosity, h, self.body_force[0], self.body_force[1], self.density,
                    self._ilo, self._ihi, self._jlo, self._jhi)
            # Heun (SSP-RK2) on the explicit terms, one projection per step: stage 1 forward Euler into
            # (u1, v1), penalised and given its ghosts; stage 2 u* = ½ u^n + ½ (u1 + dt RHS(u1)). The
            # momentum the stage-1 penalisation removes enters u* with weight ½: counted in the force.
            lim = _LIMITER_COEFFICIENTS[self.limiter]
            base = (self._up, self._vp)
            predictor_limited(self._up, self._vp, self._pp, self._u1, self._v1, *args, *self._far, base,
                               0.0, 1.0, *lim)
            sync_periodic(self._u1, self._v1, self._px, self._py)
            penalise(self._u1, self._v1, self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v,
                      self._chi_v, dt / self.penalty_time, 0.5 * self.density / dt, self._force_u, self._force_v)
            self._apply_boundaries(self._u1, self._v1)
            predictor_limited(self._u1, self._v1, self._pp, self._us, self._vs, *args, *self._far, base,
                               0.5, 0.5, *lim)
            sync_periodic(self._us, self._vs, self._px, self._py)
            if self._fringe is not None:  # open ice: the implicit fringe step on u*
                fu, fv = self._fringe.velocity
                relax_faces(self._us, self._vs, self._fringe_rate_u, self._fringe_rate_v, float(dt), fu, fv)
                relax_rows(self._us, self._vs, self._fringe_rate_uy, self._fringe_rate_vy, float(dt), fu, fv)
                sync_periodic(self._us, self._vs, self._px, self._py)
            probe = self._project(self._us, self._vs, dt, penalise=True)
        self._up, self._us = self._us, self._up
        self._vp, self._vs = self._vs, self._vp
        self._check(probe, self.time + dt)
        self.time += dt
        self._last_dt = dt

    def _project(self, up, vp, dt, penalise=False, passes=None, prepared=False):
        """``passes`` × (penalise, project) on the padded arrays; sets ``pressure`` (Pa).

        Also refreshes max |u|, max |v| (for :meth:`stable_time_step`) and
        returns a finiteness probe: the sum of all u and v (from the last
        correction), NaN or inf as soon as any face is (φ enters every face through ∇φ).
        ``prepared``: the first pass's penalisation and divergence are already in ``_rhs``.
        """
        passes = self.projection_iterations if passes is None else passes
        h = self.grid.spacing
        cw, ce, cs, cn = self._code_ints
        threads = _threads.parallel(self.grid.nx * self.grid.ny)
        div, pen_div, finish = ((divergence_parallel, penalise_divergence_parallel, finish_pass_parallel)
                                if threads > 1 else (divergence, penalise_divergence, finish_pass))
        for m in range(passes):
            if not (prepared and m == 0):
                if penalise:
                    pen_div(up, vp, self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v,
                                         self._chi_v, dt / self.penalty_time, self.density / dt, self._force_u,
                                         self._force_v, self._px, self._py, h, self._rhs)
                else:
                    div(up, vp, h, self._rhs)
            phi = self._poisson.solve(self._rhs)
            self._umax, self._vmax, probe = finish(up, vp, phi, h, self._ilo, self._ihi, self._jlo, self._jhi,
                                                         cw, ce, cs, cn, self._px, self._py, self._pp,
                                                         self.density / dt, self._codes)
        return float(probe)

    def _check(self, probe, time):
        if np.isfinite(probe):
            fastest = max(self._umax, self._vmax)
            # the bound along straight columns first: cheap, and never above the bound along the narrowest cut
            self._column_speed_scale()
            if fastest <= self._column_cache[1]:
                return
            bound = self.speed_bound()
            if fastest <= bound:
                return
            bounds.raise_past_bound(self.u, self.v, bound, self.grid.spacing, time)
            return
        h = self.grid.spacing
        check_finite("wind u", self.u, time, h, staggering=(0.0, 0.5))
        check_finite("wind v", self.v, time, h, staggering=(0.5, 0.0))
        check_finite("pressure", self.pressure, time, h)
        check_finite("wind u", np.array([probe]), time)  # overflow of the probe itself

    def advance(self, duration: float) -> int:
        """Advance ``duration`` s of simulated time in stable steps; returns the number of steps."""
        duration = _number("duration", duration, "a finite time >= 0 in s", lambda x: x >= 0)
        end = self.time + duration
        n = 0
        while end - self.time > 1e-12 * max(1.0, abs(end)):
            # equal steps over what is left (no tiny last step: the force estimate is per step)
            left = end - self.time
            limit = self.stable_time_step()
            dt = left / max(1.0, np.ceil(left / limit * (1.0 - 1e-12))) if np.isfinite(limit) else left
            self._step(float(min(dt, limit)))  # within the limit by construction: step() would recompute it
            n += 1
        return n

    def settle(self, iterations: int = 10, dt: float | None = None) -> None:
        """Extra penalise/project passes at fixed time (cuts the Brinkman leak in dense clusters).

        :param iterations: passes (>= 1).
        :param dt: step used in the penalisation factor dt/η, s (default: the last step, or the stable step).
        """
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
            raise ValueError(f"iterations must be an integer >= 1; got {iterations!r}")
        dt = self._last_dt or self.stable_time_step() if dt is None else dt
        dt = _number("dt", dt, "a finite positive time in s", lambda x: x > 0)
        self._force_u[...] = 0.0
        self._force_v[...] = 0.0
        probe = self._project(self._up, self._vp, dt, penalise=True, passes=int(iterations))
        self._check(probe, self.time)

    # ----------------------------------------------------------------- diagnostics

    def divergence(self) -> np.ndarray:
        """Discrete divergence at cell centres, (nx, ny), 1/s."""
        out = np.empty(self.grid.shape)
        divergence(self._up, self._vp, self.grid.spacing, out)
        return out

    def velocity_at_cells(self) -> np.ndarray:
        """Cell-centred velocity (average of the two faces), (nx, ny, 2), m/s."""
        u, v = self.u, self.v
        out = np.empty(self.grid.shape + (2,))
        np.add(u[:-1], u[1:], out=out[..., 0])
        np.add(v[:, :-1], v[:, 1:], out=out[..., 1])
        out *= 0.5
        return out

    def padded_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """The face arrays with their ghost layers filled by the boundary conditions (views, not
        copies: read only), for compiled samplers such as :func:`huddle_env.coupling.ring_wind`."""
        self._apply_boundaries(self._up, self._vp)
        return self._up, self._vp

    def sample(self, points: np.ndarray) -> np.ndarray:
        """Bilinear velocity (n, 2), m/s, at points (n, 2), m, from the face arrays.

        Points outside the domain are clamped to it; near a boundary the ghost
        faces supply the boundary condition (e.g. 0 on a no-slip wall).
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2) in m; got {pts.shape}")
        self._apply_boundaries(self._up, self._vp)
        out = np.empty((pts.shape[0], 2))
        sample_faces(self._up, self._vp, self.grid.spacing, np.ascontiguousarray(pts[:, 0]),
                      np.ascontiguousarray(pts[:, 1]), out)
        return out

    def solid_force_density(self) -> np.ndarray:
        """Force of the wind on the solid per unit volume, (nx, ny, 2), N/m³, from the last step.

        Per face it is the momentum the penalisation removed, ρ (u_before − u_after)/dt
        (summed over the passes). Each face's value is split half-half between
        its two cells (a boundary face gives all of it to its one cell; a
        periodic face is shared by the first and last cell). Times the cell
        area Δ² and summed it equals :meth:`solid_force` (N per metre of height).
        """
        return cell_force_density(self._force_u, self._force_v, (self._fi_u, self._fj_u, self._fi_v, self._fj_v),
                                  self.grid.shape, self._px, self._py)

    def solid_force(self) -> np.ndarray:
        """Total force of the wind on the solid, (2,), N per metre of height (last step)."""
        a = self.grid.cell_area
        return np.array([self._force_u.sum() * a, self._force_v.sum() * a])
