"""The air-temperature solver: :class:`HeatSolver` (advance, budget, sampling)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from huddle_env.errors import NumericalInstabilityError, check_finite
from huddle_env.flow.boundaries import Boundary, Inflow, Periodic, validate_boundaries
from huddle_env.flow.fringe import Fringe
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat.codes import (
    ADVECTION_SCHEMES,
    DEFAULT_LIMITER,
    INFLOW,
    LIMITER_CODE,
    LIMITERS,
    PERIODIC,
    boundary_code,
)
from huddle_env.flow.heat.deposition import positive_finite, sample_centres
from huddle_env.flow.heat.explicit import advective_rate, boundary_outflow, combine, face_fluxes, lw_time_limit
from huddle_env.flow.heat.implicit import gs_solve, implicit_coefficients
from huddle_env.flow.roll import roll_cells
from huddle_env.scene import default as _scene_default


class HeatSolver:
    """Owns the air-temperature field T (°C, cell centres), its clock and heat budget.

    :param grid: the MAC grid (:class:`huddle_env.flow.grid.Grid`).
    :param boundaries: per-side specs (see :mod:`huddle_env.flow.boundaries`); missing sides are walls.
    The defaults are the scene's values (:mod:`huddle_env.scene`, their one home: ``eddy_diffusivity``, ``air_temperature``, ``layer_height``, ``air_density``, ``air_heat_capacity``, ``vertical_exchange_time``, ``heat_advection``, ``heat_cfl``, ``heat_tolerance``).

    :param diffusivity: κ_eff, m²/s.
    :param ambient: T_a, °C (also the inflow temperature unless Inflow.temperature).
    :param layer_height: H, m (penguin height).
    :param air_density: ρ_air, kg/m³.
    :param air_heat_capacity: c_air, J/(kg·°C).
    :param vertical_exchange_time: τ_v, s (inf = off).
    :param advection: ``"implicit"`` (backward-Euler donor cell, any step; default), ``"limited"``
        (TVD fluxes + SSP-RK2), ``"upwind"`` (donor cell + Euler) or ``"limited_lw"`` (single-stage
        Lax–Wendroff-type limited fluxes).
    :param limiter: ``"mc"`` (monotonised central, default), ``"koren"`` or ``"van_leer"`` (limited schemes only).
    :param cfl: fraction of the maximum-principle step limit, in (0, 1]; not used by
        ``"implicit"``, which is stable for any step.
    :param implicit_tolerance: ``"implicit"`` only: Gauss–Seidel stops when a round changes no
        cell by more than this, K.
    :param fringe: a :class:`~huddle_env.flow.fringe.Fringe` band whose rate λ(x) relaxes the air to the
        ambient (open ice: every side periodic); inside the implicit solve (a λΔt on the diagonal) with
        ``"implicit"``, an implicit relaxation after each step with the explicit schemes. The heat it removes
        is the budget's ``fringe_sink``. None (default): no band.
    """

    def __init__(self, grid: Grid, boundaries: Mapping[str, Boundary] | None = None, *,
                 diffusivity: float = _scene_default("eddy_diffusivity"),
                 ambient: float = _scene_default("air_temperature"),
                 layer_height: float = _scene_default("layer_height"),
                 air_density: float = _scene_default("air_density"),
                 air_heat_capacity: float = _scene_default("air_heat_capacity"),
                 vertical_exchange_time: float = _scene_default("vertical_exchange_time"),
                 advection: str = _scene_default("heat_advection"),
                 limiter: str = DEFAULT_LIMITER,
                 cfl: float = _scene_default("heat_cfl"),
                 implicit_tolerance: float = _scene_default("heat_tolerance"),
                 fringe: Fringe | None = None) -> None:
        if not isinstance(grid, Grid):
            raise ValueError(f"grid must be a huddle_env.flow.grid.Grid; got {type(grid).__name__}")
        self.grid = grid
        self.boundaries = validate_boundaries(boundaries)
        self.diffusivity = positive_finite("diffusivity", diffusivity, allow_zero=True)
        try:
            amb = float(ambient)
        except (TypeError, ValueError):
            raise ValueError(f"ambient must be a temperature in °C; got {ambient!r}") from None
        if not np.isfinite(amb):
            raise ValueError(f"ambient must be a finite temperature in °C; got {ambient!r}")
        self.ambient = amb
        self.layer_height = positive_finite("layer_height", layer_height)
        self.air_density = positive_finite("air_density", air_density)
        self.air_heat_capacity = positive_finite("air_heat_capacity", air_heat_capacity)
        self.vertical_exchange_time = positive_finite("vertical_exchange_time", vertical_exchange_time,
                                                       allow_inf=True)
        if advection not in ADVECTION_SCHEMES:
            raise ValueError(f"advection must be one of {ADVECTION_SCHEMES}; got {advection!r}")
        self.advection = advection
        if limiter not in LIMITERS:
            raise ValueError(f"limiter must be one of {LIMITERS}; got {limiter!r}")
        self.limiter = limiter
        c = positive_finite("cfl", cfl)
        if c > 1.0:
            raise ValueError(f"cfl must be in (0, 1] (fraction of the maximum-principle limit); got {cfl!r}")
        self.cfl = c
        self.implicit_tolerance = positive_finite("implicit_tolerance", implicit_tolerance)
        self.implicit_rounds = 0  # Gauss–Seidel rounds of the last implicit step
        if fringe is not None and not isinstance(fringe, Fringe):
            raise ValueError(f"fringe must be a huddle_env.flow.fringe.Fringe or None; got {fringe!r}")
        if fringe is not None and not all(isinstance(b, Periodic) for b in self.boundaries.values()):
            raise ValueError("fringe: a fringe band needs every side Periodic (open ice); got boundaries "
                             f"{ {k: type(b).__name__ for k, b in self.boundaries.items()} }")
        self.fringe = fringe
        if fringe is not None:
            rate = fringe.rate(grid.x_centres)
            if fringe.crossed:  # a band across y too: every column has fringe cells; λ per cell (the rates add)
                self._fringe_columns = np.arange(grid.nx)
                self._fringe_rate = rate[:, None] + fringe.rate_y(grid.y_centres)[None, :]
            else:
                self._fringe_columns = np.flatnonzero(rate > 0.0)
                self._fringe_rate = rate[self._fringe_columns][:, None]  # 1/s, per fringe column

        sides = ("west", "east", "south", "north")
        self._bcs = np.array([boundary_code(self.boundaries[s]) for s in sides], dtype=np.int64)
        t_in = []
        for s in sides:
            spec = self.boundaries[s]
            t = spec.temperature if isinstance(spec, Inflow) and spec.temperature is not None else amb
            t_in.append(float(t))
        self._t_bcs = np.array(t_in, dtype=np.float64)
        self._inflow_sides = np.array([isinstance(self.boundaries[s], Inflow) for s in sides])
        n_dirichlet = int(self._bcs[0] == INFLOW or self._bcs[1] == INFLOW) + \
            int(self._bcs[2] == INFLOW or self._bcs[3] == INFLOW)
        self._diffusion_rate = self.diffusivity * (4 + n_dirichlet) / grid.spacing**2  # 1/s
        self._limiter_code = 0 if advection in ("upwind", "implicit") else LIMITER_CODE[limiter]

        nx, ny = grid.shape
        self._T = np.full((nx, ny), amb)
        self._T1 = np.empty((nx, ny))
        self._fx = np.zeros((nx + 1, ny))
        self._fy = np.zeros((nx, ny + 1))
        if advection == "implicit":
            self._coef = np.zeros((6, nx, ny))  # diag, aw, ae, as, an, rhs_bc
            self._theta = np.zeros((nx, ny))
            self._rhs = np.zeros((nx, ny))
        self._no_source = np.zeros((nx, ny))  # source=0 (kept writable: one numba specialisation)
        self._source_factor = 1.0 / (self.air_density * self.air_heat_capacity * self.layer_height)
        self.time = 0.0
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def temperature(self) -> np.ndarray:
        """Air temperature at the cell centres, (nx, ny), °C: the state itself (a view). Writing into
        it changes the field without booking the change in :attr:`budget`; use :meth:`reset`."""
        return self._T

    @property
    def energy_per_kelvin(self) -> float:
        """ρ c H dA: heat (J) to warm one cell's air layer by 1 °C."""
        return self.air_density * self.air_heat_capacity * self.layer_height * self.grid.cell_area

    def heat_content(self) -> float:
        """Heat stored in the layer relative to ambient air, ρ c H Σ (T − T_a) dA, J."""
        return self.energy_per_kelvin * float(np.sum(self._T - self.ambient))

    @property
    def budget(self) -> dict[str, float]:
        """Heat budget since the last reset, J: released, stored_change (of :meth:`heat_content`, against the
        ambient now), boundary_outflow, vertical_loss, fringe_sink (the heat the fringe band removed; 0 without
        one), ambient_change (ρ c H A (T_a − T_a at the reset): the heat content the layer loses against an
        ambient that warms, :meth:`set_ambient`; 0 while the ambient holds), residual (= released −
        stored_change − boundary_outflow − vertical_loss − fringe_sink − ambient_change)."""
        stored = self.heat_content() - self._content0
        shift = self._ambient_change()
        residual = self._released - stored - self._outflow - self._vertical - self._fringe_sink - shift
        return {"released": self._released, "stored_change": stored,
                "boundary_outflow": self._outflow, "vertical_loss": self._vertical,
                "fringe_sink": self._fringe_sink, "ambient_change": shift, "residual": residual}

    def _ambient_change(self) -> float:
        if self.ambient == self._ambient0:
            return 0.0
        return self.energy_per_kelvin * self._T.size * (self.ambient - self._ambient0)

    def set_ambient(self, temperature: float) -> None:
        """The ambient air from now on, °C (a change of weather): what the fringe band and the vertical exchange
        relax the air to and every ``Inflow`` side's air. The heat content is measured against the ambient, so
        the budget books the change as ``ambient_change`` (the residual still closes); the floor of the
        air's bound check follows a colder ambient down."""
        try:
            amb = float(temperature)
        except (TypeError, ValueError):
            raise ValueError(f"ambient must be a temperature in °C; got {temperature!r}") from None
        if not math.isfinite(amb):
            raise ValueError(f"ambient must be a finite temperature in °C; got {temperature!r}")
        self.ambient = amb
        self._t_bcs[self._inflow_sides] = amb
        self._floor = min(float(self._floor), amb)

    _floor: float  # the bound check's floor, °C (reset sets it, set_ambient lowers it)

    #: the arrays :meth:`state_dict` returns (the rest is rebuilt or rewritten before it is read)
    STATE_ARRAYS = ("temperature",)

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        """What evolves, as (JSON scalars, arrays): the clock, the heat budget's terms, the subnormal floor's
        state, the last implicit step's rounds, and the temperature field."""
        scalars = {"time": float(self.time), "released": float(self._released), "outflow": float(self._outflow),
                   "vertical": float(self._vertical), "fringe": float(self._fringe_sink),
                   "content0": float(self._content0), "ambient": float(self.ambient),
                   "ambient0": float(self._ambient0),
                   "floor": float(self._floor), "floor_active": bool(self._floor_active),
                   "implicit_rounds": int(self.implicit_rounds)}
        return scalars, {"temperature": self._T}

    def load_state_dict(self, scalars: dict, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_dict` gave (values checked by the caller)."""
        self._T[...] = arrays["temperature"]
        self.time, self._released = scalars["time"], scalars["released"]
        self._outflow, self._vertical = scalars["outflow"], scalars["vertical"]
        self._fringe_sink = scalars["fringe"]
        self._content0, self._floor, self._floor_active = scalars["content0"], scalars["floor"], scalars["floor_active"]
        if scalars["ambient"] != self.ambient:  # set_ambient since the start: the inflow air follows it
            self._t_bcs[self._inflow_sides] = scalars["ambient"]
        self.ambient, self._ambient0 = scalars["ambient"], scalars["ambient0"]
        self.implicit_rounds = scalars["implicit_rounds"]

    def roll(self, cells_x: int, cells_y: int) -> None:
        """Translate the temperature by whole cells on the doubly periodic grid (open ice): what stood at cell
        (i + cells_x, j + cells_y) stands at (i, j) (huddle_env.flow.roll). The heat content is a sum over
        every cell, so the budget is unchanged (to the round-off of the sum's order). Every side must be
        Periodic (ValueError otherwise)."""
        if not all(isinstance(b, Periodic) for b in self.boundaries.values()):
            raise ValueError("roll: translating the air needs every side Periodic (open ice); got boundaries "
                             f"{ {s: type(b).__name__ for s, b in self.boundaries.items()} }")
        self._T[...] = roll_cells(self._T, cells_x, cells_y)

    def reset(self, temperature: np.ndarray | None = None) -> None:
        """Back to ambient air (or the given field, (nx, ny) °C); clock and budget zeroed."""
        if temperature is None:
            self._T[...] = self.ambient
        else:
            t = np.asarray(temperature, dtype=np.float64)
            if t.shape != self.grid.shape:
                raise ValueError(f"temperature must have shape {self.grid.shape}; got {t.shape}")
            if not np.all(np.isfinite(t)):
                raise ValueError("temperature must be finite (°C)")
            self._T[...] = t
        self.time = 0.0
        self._released = 0.0
        self._outflow = 0.0
        self._vertical = 0.0
        self._fringe_sink = 0.0
        self._ambient0 = self.ambient  # the ambient the heat content starts against (set_ambient moves it)
        self._content0 = self.heat_content()
        # physical floor: with heat sources only, no cell can get colder than the coldest of the
        # initial field, the ambient and the inflow air (a maximum-principle bound)
        self._floor = float(min(self._T.min(), self.ambient, self._t_bcs.min()))
        self._floor_active = True

    # ------------------------------------------------------------------ checks
    def _check_velocity(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = self.grid.shape
        try:
            u = np.asarray(u, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"u must be a ({nx + 1}, {ny}) array of face velocities, m/s; got {type(u).__name__}") from None
        try:
            v = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"v must be a ({nx}, {ny + 1}) array of face velocities, m/s; got {type(v).__name__}") from None
        if u.shape != (nx + 1, ny):
            raise ValueError(f"u must have shape {(nx + 1, ny)} (west/east faces, m/s); got {u.shape}")
        if v.shape != (nx, ny + 1):
            raise ValueError(f"v must have shape {(nx, ny + 1)} (south/north faces, m/s); got {v.shape}")
        return np.ascontiguousarray(u), np.ascontiguousarray(v)

    @property
    def floor_slack(self) -> float:
        """How far (K) T may fall below its physical floor before :meth:`_check_bounds` raises: round-off
        (1e-6 of the floor's magnitude) for the explicit schemes; for the implicit scheme also 1000 times
        ``implicit_tolerance``, since its Gauss–Seidel solve stops when a round changes T by less than the
        tolerance, and the conservative flux update built on that approximate solution can undershoot the
        floor by a few times the tolerance per step, accumulating over the steps (an undershoot of 1e-4 K was
        measured after 600 steps at 1e-5 K in a 20 m/s wind). An instability grows far past it."""
        slack = 1e-6 * max(1.0, abs(self._floor))
        if self.advection == "implicit":
            slack = max(slack, 1e3 * self.implicit_tolerance)
        return slack

    def _check_bounds(self) -> None:
        """Raise NumericalInstabilityError if T fell below its physical floor (see reset)."""
        if not self._floor_active:
            return
        tmin = float(self._T.min())
        if tmin < self._floor - self.floor_slack:
            idx = np.unravel_index(int(np.argmin(self._T)), self._T.shape)
            dx = self.grid.spacing
            raise NumericalInstabilityError(
                "air temperature", self.time, index=idx, position=((idx[0] + 0.5) * dx, (idx[1] + 0.5) * dx),
                value=tmin, hint=f"fell below {self._floor:.3f} °C, the coldest initial/ambient/inflow air, with only "
                                 f"heat sources (a step beyond the stable limit?)")

    def _check_source(self, source) -> np.ndarray:
        if np.isscalar(source) and source == 0:
            return self._no_source
        s = np.asarray(source, dtype=np.float64)
        if s.shape != self.grid.shape:
            raise ValueError(f"source must have shape {self.grid.shape} (W/m²); got {s.shape}")
        if self._floor_active and s.size and float(s.min()) < 0.0:
            self._floor_active = False  # a heat sink: the floor no longer bounds T
        if not math.isfinite(float(np.sum(s))) and not np.all(np.isfinite(s)):  # one reduction
            raise ValueError("source must be finite (W/m²); it holds NaN or inf")
        return np.ascontiguousarray(s)

    def _stable(self, u, v) -> float:
        if self.advection == "limited_lw":
            tau = lw_time_limit(u, v, self.grid.spacing, self._diffusion_rate)
            if math.isnan(tau) or not (
                    np.isfinite(u[-1]).all() and np.isfinite(v[:, -1]).all()):
                raise ValueError("u, v (face velocities) must be finite (m/s)")
            return self.cfl * tau
        if self.advection == "implicit":  # backward Euler with an M-matrix: stable for any step
            if not (math.isfinite(float(u.sum())) and math.isfinite(float(v.sum()))):
                raise ValueError("u, v (face velocities) must be finite (m/s)")
            return math.inf
        rate = advective_rate(u, v, self.advection == "upwind")
        if not np.isfinite(rate) or not (np.isfinite(u[-1]).all() and np.isfinite(v[:, -1]).all()):
            raise ValueError("u, v (face velocities) must be finite (m/s)")
        total = rate / self.grid.spacing + self._diffusion_rate
        return math.inf if total == 0.0 else self.cfl / total

    def stable_time_step(self, u, v) -> float:
        """Largest stable step (s) for these face velocities (m/s): the maximum-principle
        limit of advection and explicit diffusion, times ``cfl``; inf with no flow and κ = 0."""
        u, v = self._check_velocity(u, v)
        return self._stable(u, v)

    # ------------------------------------------------------------------ stepping
    def step(self, dt: float, u, v, source=0.0) -> None:
        """Advance by one step of ``dt`` s with face velocities u, v (m/s) and heat source
        ``source`` ((nx, ny) W/m², or 0). Raises ValueError if dt exceeds the stable step."""
        u, v = self._check_velocity(u, v)
        s = self._check_source(source)
        dt = self._check_dt(dt)
        limit = self._stable(u, v)
        if dt > limit * (1.0 + 1e-12):
            raise ValueError(f"dt = {dt!r} s exceeds the stable time step {limit!r} s "
                             f"(advection={self.advection!r}, cfl={self.cfl})")
        self._step(dt, u, v, s)

    @staticmethod
    def _check_dt(dt) -> float:
        try:
            d = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a time step in s; got {dt!r}") from None
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"dt must be finite and > 0 (s); got {dt!r}")
        return d

    def advance(self, duration: float, u, v, source=0.0) -> int:
        """Advance by ``duration`` s in equal stable sub-steps (u, v, source frozen);
        returns the number of sub-steps (0 for duration 0)."""
        try:
            d = float(duration)
        except (TypeError, ValueError):
            raise ValueError(f"duration must be a time in s; got {duration!r}") from None
        if not (np.isfinite(d) and d >= 0):
            raise ValueError(f"duration must be finite and ≥ 0 (s); got {duration!r}")
        if d == 0.0:
            return 0
        u, v = self._check_velocity(u, v)
        s = self._check_source(source)
        limit = self._stable(u, v)
        n = 1 if not np.isfinite(limit) else max(1, int(math.ceil(d / limit * (1.0 - 1e-12))))
        dt = d / n
        for _ in range(n):
            self._step(dt, u, v, s)
        return n

    def _step(self, dt: float, u: np.ndarray, v: np.ndarray, s: np.ndarray) -> None:
        if self.advection == "implicit":
            return self._step_implicit(dt, u, v, s)
        T, T1, fx, fy = self._T, self._T1, self._fx, self._fy
        dx = self.grid.spacing
        amb = self.ambient
        lim = self._limiter_code
        per_x = bool(self._bcs[0] == PERIODIC)
        per_y = bool(self._bcs[2] == PERIODIC)
        decay = math.exp(-dt / self.vertical_exchange_time)
        lw = dt / dx if self.advection == "limited_lw" else 0.0
        face_fluxes(T, u, v, amb, self.diffusivity, dx, lim, lw, self._bcs, self._t_bcs, fx, fy)
        out1 = boundary_outflow(fx, fy, per_x, per_y)
        if lim == 0 or lw > 0.0:  # donor cell or Lax–Wendroff-type limited: forward Euler
            lost, excess, src = combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0,
                                         decay, amb, T)
            boundary = out1
        else:  # SSP-RK2 (Heun)
            combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0, 1.0, amb, T1)
            face_fluxes(T1, u, v, amb, self.diffusivity, dx, lim, 0.0, self._bcs, self._t_bcs, fx, fy)
            out2 = boundary_outflow(fx, fy, per_x, per_y)
            lost, excess, src = combine(T, T1, fx, fy, s, self._source_factor, dt, dx, 0.5, 0.5,
                                         decay, amb, T)
            boundary = 0.5 * (out1 + out2)
        if self.fringe is not None:  # open ice: the band's implicit relaxation to the ambient, split
            cols = self._fringe_columns
            theta = T[cols] - amb
            removed = theta * (self._fringe_rate * dt / (1.0 + self._fringe_rate * dt))
            T[cols] -= removed
            self._fringe_sink += self.energy_per_kelvin * float(removed.sum())
        self._finish_step(dt, excess, src, boundary, lost)

    def _finish_step(self, dt: float, excess: float, src: float, boundary: float, lost: float) -> None:
        """Clock, finiteness and bound checks, and the budget terms of one step (any scheme)."""
        self.time += dt
        if not np.isfinite(excess):
            check_finite("air temperature", self._T, self.time, spacing=self.grid.spacing)
            raise NumericalInstabilityError("air temperature", self.time, hint="non-finite heat content")
        e = self.energy_per_kelvin
        self._released += dt * src * self.grid.cell_area
        self._outflow += e * dt * boundary / self.grid.spacing
        self._vertical += e * lost
        self._check_bounds()

    def _step_implicit(self, dt: float, u: np.ndarray, v: np.ndarray, s: np.ndarray) -> None:
        """Backward Euler, donor cell + diffusion, then a conservative flux update.

        1. θ* ≈ solution of ``θ/decay + Δt/Δ div F(θ) = θ_old + Δt S`` (Gauss–Seidel, warm
           start from the current field; the matrix is an M-matrix, so the exact solution obeys
           the maximum principle for any Δt);
        2. T_new = T_old − Δt/Δ div F(θ*) + Δt S, then the exact vertical decay — the same
           update as the explicit schemes with the fluxes of θ*: every face flux leaves one cell
           and enters the next, so the budget closes to round-off whether or not the
           iteration has fully converged (the defect is at most ``implicit_tolerance``).
        """
        T, T1, fx, fy = self._T, self._T1, self._fx, self._fy
        dx = self.grid.spacing
        amb = self.ambient
        per_x = bool(self._bcs[0] == PERIODIC)
        per_y = bool(self._bcs[2] == PERIODIC)
        decay = math.exp(-dt / self.vertical_exchange_time)
        c = self._coef
        th_bc = self._t_bcs - amb
        implicit_coefficients(u, v, self.diffusivity, dx, dt, decay, self._bcs, th_bc, c[0], c[1], c[2], c[3],
                               c[4], c[5])
        if self.fringe is not None:  # open ice: λΔt θ on the diagonal (the band relaxes θ to 0 implicitly)
            cols = self._fringe_columns
            c[0][cols] = 1.0 / (1.0 / c[0][cols] + self._fringe_rate * dt)
        th, rhs = self._theta, self._rhs
        np.subtract(T, amb, out=th)
        np.multiply(s, dt * self._source_factor, out=rhs)
        rhs += th
        rhs += c[5]
        rounds, _ = gs_solve(th, rhs, c[0], c[1], c[2], c[3], c[4], per_x, per_y, self.implicit_tolerance, 500)
        self.implicit_rounds = int(rounds)
        np.add(th, amb, out=T1)
        face_fluxes(T1, u, v, amb, self.diffusivity, dx, 0, 0.0, self._bcs, self._t_bcs, fx, fy)
        boundary = boundary_outflow(fx, fy, per_x, per_y)
        lost, excess, src = combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0, decay, amb, T)
        if self.fringe is not None:  # the band's sink λΔt θ* (after the decay, as the solve has it: T − T_a = θ*)
            cols = self._fringe_columns
            removed = (decay * dt) * self._fringe_rate * th[cols]
            T[cols] -= removed
            self._fringe_sink += self.energy_per_kelvin * float(removed.sum())
        self._finish_step(dt, excess, src, boundary, lost)

    # ------------------------------------------------------------------ sampling
    def sample(self, points) -> np.ndarray:
        """Bilinear interpolation of T (°C) between cell centres at ``points`` ((n, 2), m);
        clamped to the outermost centres (wrapped on periodic sides)."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2) (m); got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite (m)")
        out = np.empty(p.shape[0])
        sample_centres(self._T, np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), self.grid.spacing,
                        bool(self._bcs[0] == PERIODIC), bool(self._bcs[2] == PERIODIC), out)
        return out
