"""Air temperature of the layer the penguins stand in (docs/model.md, "Air temperature").

    ∂T/∂t + ∇·(u (T − T_a)) = κ_eff ∇²T + q / (ρ_air c_air H) − (T − T_a) / τ_v

solved by finite volumes on the cell centres of the MAC grid
(:mod:`huddle_env.grid`), with the face velocities ``u`` (nx + 1, ny) and
``v`` (nx, ny + 1) of the wind solver. The advective flux is written relative
to ambient, ``u_f (T_f − T_a)``: for a divergence-free flow it is the same
equation as ``u·∇T``, and for any flow a uniform ambient field stays exactly
uniform and the heat budget (energy relative to ambient air) closes to
round-off, because every face flux leaves one cell and enters its neighbour
(or is booked as boundary outflow).

Face fluxes (per metre of face, °C·m/s), face ``f`` between cells L and R
with the flow from L to R (and far upwind cell LL)::

      LL        L    f    R
    +-----+-----+----|----+        a = T_L − T_LL (upwind slope)
    |  ·  |  ·  |    >    |  ·     b = T_R − T_L  (downwind slope)
    +-----+-----+----|----+        T_f = T_L + ½ φ(a, b)   (limited)
                     u_f           T_f = T_L               (upwind, donor cell)
    F_f = u_f (T_f − T_a) − κ (T_R − T_L) / Δ

``φ`` is a TVD limiter (van Leer, MC or Koren; all have φ/b ≤ 2 and
φ/a ≤ 2), which makes every update a convex combination of neighbouring
values under the step limit below: a discrete maximum principle, no new
extrema, for a divergence-free flow without source.

Boundaries (ghost faces, non-periodic sides)::

    Inflow   advective flux of the inflow temperature T_in (Inflow.temperature,
             else T_a) while air enters; the interior value if the flow leaves;
             diffusion against T_in as a Dirichlet value half a cell out.
    Outflow  upwind advective outflow; ambient air (zero flux relative to
             ambient) when the flow reverses; zero diffusive flux.
    Wall     zero flux (whatever the face velocity says).
    Periodic wrap (face 0 and face nx are the same face).

Time stepping. ``advection="limited"`` uses Heun's method (SSP-RK2:
second order in time, each stage a convex combination, so the maximum
principle carries over); ``"upwind"`` uses forward Euler (the classic donor
cell scheme); ``"limited_lw"`` is a single-stage Lax–Wendroff-type limited
scheme (face value T_L + ½ (1 − |u_f|Δt/Δ) φ, forward Euler): the cheapest and
least diffusive for a wind along a grid axis, but without the cross-derivative
term it is anisotropic in an oblique wind (cross-wind numerical diffusion
0.05–0.4 m²/s at 45°, anti-diffusion along it; see
benchmarks/results/heat_advection.md), so it is not the default. The stable
step (per cell, minimum over cells)::

    limited:    Δt ≤ cfl / ( Σ_faces |u_f| / Δ + κ (4 + n_D) / Δ² )
    upwind:     Δt ≤ cfl / ( max(Σ_in |u_f|, Σ_out |u_f|) / Δ + κ (4 + n_D) / Δ² )
    limited_lw: Δt ≤ cfl · τ,  τ the largest step with Σ_in c_f + Σ_out c_f (1 − c_f)
                + τ κ (4 + n_D)/Δ² ≤ 1 and c_f = |u_f| τ/Δ ≤ 1

(n_D: the largest number of Dirichlet inflow faces of one cell, 0–2.) With
``cfl = 1`` these are exactly the convex-combination bounds; the default
``cfl = 0.9`` keeps a 10 % margin. For a uniform 1-D flow they are Courant
numbers u Δt/Δ of 0.45 (limited) and 0.9 (upwind, limited_lw). The vertical exchange
is integrated exactly, after the transport step (stable for any τ_v).

``advection="implicit"`` (default, the scene's ``heat_advection``): backward Euler with donor-cell advection and
central diffusion, ``θ/decay + Δt/Δ div F(θ) = θ_old + Δt S`` (θ = T − T_a).
Its matrix is an M-matrix for any Δt, so it is unconditionally stable and
monotone (no new extrema): the step is set by accuracy, not by the gap jets
of 12–14 m/s that cap the explicit steps at ~0.01 s on a 0.25 m grid. It is
solved by symmetric Gauss–Seidel (four sweep orders per round, warm-started
from the current field; 2–10 rounds at Courant numbers of 10–100, since
donor cell is nearly triangular in the flow direction), and the new field is
then formed from the *fluxes* of the iterate exactly as in the explicit
schemes, so the budget closes to round-off even before full convergence.
Backward Euler adds a numerical diffusion ~u²Δt/2 where the wind is fast
(outside the huddle, where the heat is blown away anyway); inside a huddle
the penalised flow is ~1e-4 m/s and the scheme is accurate there. Its error
against the explicit reference is measured in benchmarks/runtime_vs_error.py.

Heat budget (J, for the layer of height H): ``released`` = ∫ Σ q dA dt,
``stored_change`` = change of ρ c H Σ (T − T_a) dA, ``boundary_outflow`` =
net heat carried out through the sides (advective + diffusive),
``vertical_loss`` = heat given to the air above; ``residual`` = released −
stored_change − boundary_outflow − vertical_loss (round-off).
"""

from __future__ import annotations

import math
from typing import Mapping

import numba as nb
import numpy as np

from .boundaries import Boundary, Inflow, Outflow, Periodic, Wall, validate_boundaries
from .errors import NumericalInstabilityError, check_finite
from .grid import Grid
from .scene import default as _scene_default

__all__ = ["HeatSolver", "deposit_heat", "parameter_table", "ADVECTION_SCHEMES", "LIMITERS", "HEAT_DEFAULTS"]

#: Parameter defaults: name -> (default, unit, meaning). The model's values have their home in
#: :mod:`huddle_env.scene` and are read from there; HeatSolver's signature reads them from here.
HEAT_DEFAULTS = {
    "diffusivity": (_scene_default("eddy_diffusivity"), "m²/s",
                    "effective (eddy) diffusivity κ_eff (the scene's `eddy_diffusivity`)"),
    "ambient": (_scene_default("air_temperature"), "°C",
                "ambient air and default inflow temperature (the scene's `air_temperature`)"),
    "layer_height": (_scene_default("layer_height"), "m",
                     "air layer the heat mixes into = penguin height H (the scene's `layer_height`)"),
    "air_density": (_scene_default("air_density"), "kg/m³", "ρ_air (the scene's `air_density`)"),
    "air_heat_capacity": (_scene_default("air_heat_capacity"), "J/(kg·°C)",
                          "c_air (the scene's `air_heat_capacity`)"),
    "vertical_exchange_time": (_scene_default("vertical_exchange_time"), "s",
                               "τ_v, exchange with the air above; inf = off (the scene's `vertical_exchange_time`)"),
    "advection": (_scene_default("heat_advection"), "-",
                  "'implicit' = backward-Euler donor cell, stable for any step (the scene's `heat_advection`); "
                  "'limited' = TVD limited upwind-biased fluxes + SSP-RK2 (isotropic, least diffusive "
                  "in an oblique wind); 'upwind' = donor cell + Euler; 'limited_lw' = single-stage "
                  "Lax–Wendroff-type limited (cheaper, anisotropic)"),
    "limiter": ("mc", "-", "face-value limiter of the limited schemes: 'mc', 'koren', 'van_leer' "
                "(mc is the least diffusive in benchmarks/results/heat_advection.md)"),
    "cfl": (_scene_default("heat_cfl"), "-",
            "fraction of the convex-combination (maximum principle) step limit (the scene's `heat_cfl`)"),
    "implicit_tolerance": (_scene_default("heat_tolerance"), "K",
                           "implicit scheme: Gauss–Seidel stops when a round changes no cell by more than this "
                           "(the scene's `heat_tolerance`)"),
}

def parameter_table() -> str:
    """Markdown table of the heat parameters, generated from :data:`HEAT_DEFAULTS`."""
    rows = ["| parameter | default | unit | meaning and source |", "|---|---|---|---|"]
    for name, (default, unit, source) in HEAT_DEFAULTS.items():
        rows.append(f"| `{name}` | {default!r} | {unit} | {source} |")
    return "\n".join(rows)


ADVECTION_SCHEMES = ("limited", "limited_lw", "upwind", "implicit")
LIMITERS = ("koren", "van_leer", "mc")
_LIMITER_CODE = {name: k + 1 for k, name in enumerate(LIMITERS)}  # 0 = no limiter (upwind)

# boundary codes of the kernels
_PERIODIC, _WALL, _INFLOW, _OUTFLOW = 0, 1, 2, 3


def _bc_code(spec: Boundary) -> int:
    if isinstance(spec, Periodic):
        return _PERIODIC
    if isinstance(spec, Wall):
        return _WALL
    if isinstance(spec, Inflow):
        return _INFLOW
    if isinstance(spec, Outflow):
        return _OUTFLOW
    raise ValueError(f"unknown boundary spec {spec!r}")


# --------------------------------------------------------------------------- kernels
# Serial kernels (``nb.prange`` runs as ``range``): a parallel region costs a thread hand-off per call,
# which on a loaded 2-core machine (RL training: env processes + learner) measured 2.3 ms per call
# against 0.27 ms serial for the training scene's 80 x 40 face fluxes; the wind's kernels are serial
# for the same reason (benchmarks/results/wind_step.md).


@nb.njit(cache=True, inline="always")
def _face_coefficients(vel_out, interior, bc, th_bc, c, k):
    """(diagonal part, right-hand side part, neighbour coefficient) of one face of a cell for the
    backward-Euler donor-cell operator; ``vel_out`` is the face velocity along the outward normal."""
    if interior:
        return c * (max(vel_out, 0.0) + k), 0.0, c * (min(vel_out, 0.0) - k)
    if bc == 2:  # inflow: T_in enters, Dirichlet diffusion half a cell out
        return c * (max(vel_out, 0.0) + 2 * k), c * (-min(vel_out, 0.0) + 2 * k) * th_bc, 0.0
    if bc == 3:  # outflow: upwind out, ambient in
        return c * max(vel_out, 0.0), 0.0, 0.0
    return 0.0, 0.0, 0.0  # wall


@nb.njit(cache=True)
def _implicit_coefficients(u, v, kappa, dx, dt, decay, bcs, th_bc, diag, aw, ae, as_, an, rhs_bc):
    """Matrix of the backward-Euler donor-cell step in θ = T − T_a (5-point, an M-matrix).

    Row (i, j): ``d θ_ij + aw θ_W + ae θ_E + as θ_S + an θ_N = θ_old + Δt S + rhs_bc``; ``diag`` holds
    1/d (the Gauss–Seidel sweeps multiply by it: a multiplication, not a division, on their critical path),
    from ``θ/decay + Δt/Δ · div F(θ) = θ_old + Δt S`` with the donor-cell + diffusion
    face fluxes of :func:`_face_fluxes` (limiter 0) and the same boundary treatment.
    """
    nx, ny = diag.shape
    c = dt / dx
    k = kappa / dx
    per_x = bcs[0] == 0
    per_y = bcs[2] == 0
    for i in range(nx):
        for j in range(ny):
            # each face: outward normal speed; interior faces couple to the neighbour
            d0, r0, ae[i, j] = _face_coefficients(u[i + 1, j], i < nx - 1 or per_x, bcs[1], th_bc[1], c, k)
            d1, r1, aw[i, j] = _face_coefficients(-u[i, j], i > 0 or per_x, bcs[0], th_bc[0], c, k)
            d2, r2, an[i, j] = _face_coefficients(v[i, j + 1], j < ny - 1 or per_y, bcs[3], th_bc[3], c, k)
            d3, r3, as_[i, j] = _face_coefficients(-v[i, j], j > 0 or per_y, bcs[2], th_bc[2], c, k)
            diag[i, j] = 1.0 / (1.0 / decay + d0 + d1 + d2 + d3)  # stored inverted: the sweeps multiply
            rhs_bc[i, j] = r0 + r1 + r2 + r3


#: |θ| below which the Gauss–Seidel iterate is set to 0, K. θ* only sets the fluxes of the conservative
#: update (the budget closes whatever it is); T itself (≈ −25 °C, ulp 3.6e-15 K) cannot hold such a deviation.
_FLUSH = 1e-100


@nb.njit(cache=True, inline="always")
def _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, j, jm, jp, change):
    new = (rhs[i, j] - aw[i, j] * th[im, j] - ae[i, j] * th[ip, j] - as_[i, j] * th[i, jm]
           - an[i, j] * th[i, jp]) * inv[i, j]
    if abs(new) < _FLUSH:  # upwind of the heat θ decays by ~κ/(uΔ) a cell into subnormals: ~100x slower arithmetic
        new = 0.0
    dd = abs(new - th[i, j])
    th[i, j] = new
    return dd if dd > change else change


@nb.njit(cache=True)
def _gs_sweep(th, rhs, inv, aw, ae, as_, an, per_x, per_y, di, dj):
    """One Gauss–Seidel sweep in the order (di, dj) = (±1, ±1); returns the largest change (K).
    ``inv`` is the inverted diagonal. The first and last cell of a column are done apart from the
    interior ones, so the inner loop has no boundary branches."""
    nx, ny = th.shape
    change = 0.0
    for ii in range(nx):
        i = ii if di > 0 else nx - 1 - ii
        im = i - 1 if i > 0 else (nx - 1 if per_x else 0)
        ip = i + 1 if i < nx - 1 else (0 if per_x else nx - 1)
        if ny == 1:
            change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, 0, 0, 0, change)
            continue
        s_lo = ny - 1 if per_y else 0  # south neighbour of j = 0
        n_hi = 0 if per_y else ny - 1  # north neighbour of j = ny - 1
        if dj > 0:
            change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, 0, s_lo, 1, change)
            for j in range(1, ny - 1):
                change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, j, j - 1, j + 1, change)
            change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, ny - 1, ny - 2, n_hi, change)
        else:
            change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, ny - 1, ny - 2, n_hi, change)
            for j in range(ny - 2, 0, -1):
                change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, j, j - 1, j + 1, change)
            change = _gs_cell(th, rhs, inv, aw, ae, as_, an, i, im, ip, 0, s_lo, 1, change)
    return change


@nb.njit(cache=True)
def _gs_solve(th, rhs, diag, aw, ae, as_, an, per_x, per_y, tol, max_rounds):
    """Symmetric Gauss–Seidel (four sweep orders a round) from the guess in ``th`` until the
    largest change of a round is below ``tol`` (K); returns (rounds, last change)."""
    for it in range(max_rounds):
        ch = 0.0
        ch = max(ch, _gs_sweep(th, rhs, diag, aw, ae, as_, an, per_x, per_y, 1, 1))
        ch = max(ch, _gs_sweep(th, rhs, diag, aw, ae, as_, an, per_x, per_y, -1, 1))
        ch = max(ch, _gs_sweep(th, rhs, diag, aw, ae, as_, an, per_x, per_y, 1, -1))
        ch = max(ch, _gs_sweep(th, rhs, diag, aw, ae, as_, an, per_x, per_y, -1, -1))
        if ch < tol:
            return it + 1, ch
    return max_rounds, ch



@nb.njit(cache=True, inline="always")
def _limited_slope(a, b, limiter):
    """½·φ(a, b): half the limited slope from the upwind slope a and the downwind slope b."""
    if a * b <= 0.0:
        return 0.0
    if limiter == 2:  # van Leer (harmonic mean)
        return a * b / (a + b)
    aa = abs(a)
    ab = abs(b)
    if limiter == 1:  # Koren (kappa = 1/3): psi(r) = min(2r, (2 + r)/3, 2), r = a/b, in slope form
        m = min(2.0 * aa, (aa + 2.0 * ab) / 3.0, 2.0 * ab)  # kappa = 1/3 face value, limited
    else:  # MC: min(2r, (1 + r)/2, 2)
        m = min(2.0 * aa, 0.5 * (aa + ab), 2.0 * ab)
    return 0.5 * m if b > 0.0 else -0.5 * m


@nb.njit(cache=True, inline="always")
def _interior_flux(t_ll, t_l, t_r, t_rr, vel, ambient, kappa_dx, limiter, lw):
    """Flux (°C·m/s, +ve from L to R) through the face between cells L and R.

    ``lw`` = Δt/Δ for the Lax–Wendroff-type limited face value T_L + ½ (1 − |u|Δt/Δ) φ
    (single-stage scheme), 0 for the MUSCL face value T_L + ½ φ.
    """
    if vel >= 0.0:
        tf = t_l
        if limiter > 0:
            tf += (1.0 - vel * lw) * _limited_slope(t_l - t_ll, t_r - t_l, limiter)
    else:
        tf = t_r
        if limiter > 0:
            tf += (1.0 + vel * lw) * _limited_slope(t_r - t_rr, t_l - t_r, limiter)
    return vel * (tf - ambient) - kappa_dx * (t_r - t_l)


@nb.njit(cache=True, inline="always")
def _boundary_flux(bc, t_in_cell, vel_out, t_bc, ambient, kappa_dx):
    """Outward flux (°C·m/s) through a boundary face of a non-periodic side.

    ``vel_out`` is the face velocity along the outward normal, ``t_in_cell``
    the adjacent interior cell, ``t_bc`` the inflow temperature.
    """
    if bc == 1:  # wall
        return 0.0
    if bc == 2:  # inflow: T_in enters, Dirichlet diffusion half a cell out
        tf = t_in_cell if vel_out > 0.0 else t_bc
        return vel_out * (tf - ambient) - 2.0 * kappa_dx * (t_bc - t_in_cell)
    # outflow: upwind out, ambient in, no diffusion
    if vel_out > 0.0:
        return vel_out * (t_in_cell - ambient)
    return 0.0


@nb.njit(cache=True)
def _face_fluxes(T, u, v, ambient, kappa, dx, limiter, lw, bcs, t_bcs, fx, fy):
    """Fill fx (nx + 1, ny) and fy (nx, ny + 1) with the face fluxes (°C·m/s, +x / +y).

    bcs, t_bcs: codes and inflow temperatures of (west, east, south, north).
    """
    nx, ny = T.shape
    kdx = kappa / dx
    per_x = bcs[0] == 0
    per_y = bcs[2] == 0
    # x faces: face i between cells i-1 and i
    for i in nb.prange(nx + 1):
        if i == 0 or i == nx:
            if per_x:
                if i == nx:
                    continue
                for j in range(ny):
                    fx[0, j] = _interior_flux(T[nx - 2, j], T[nx - 1, j], T[0, j], T[1, j],
                                              u[0, j], ambient, kdx, limiter, lw)
            elif i == 0:
                for j in range(ny):
                    fx[0, j] = -_boundary_flux(bcs[0], T[0, j], -u[0, j], t_bcs[0], ambient, kdx)
            else:
                for j in range(ny):
                    fx[nx, j] = _boundary_flux(bcs[1], T[nx - 1, j], u[nx, j], t_bcs[1], ambient, kdx)
            continue
        il = i - 1
        ir = i
        ill = il - 1
        irr = ir + 1
        if ill < 0:
            ill = nx - 1 if per_x else 0
        if irr > nx - 1:
            irr = 0 if per_x else nx - 1
        for j in range(ny):
            fx[i, j] = _interior_flux(T[ill, j], T[il, j], T[ir, j], T[irr, j], u[i, j],
                                      ambient, kdx, limiter, lw)
    if per_x:
        for j in range(ny):
            fx[nx, j] = fx[0, j]
    # y faces: face j between cells j-1 and j
    for i in nb.prange(nx):
        if per_y:
            fy[i, 0] = _interior_flux(T[i, ny - 2], T[i, ny - 1], T[i, 0], T[i, 1], v[i, 0],
                                      ambient, kdx, limiter, lw)
            fy[i, ny] = fy[i, 0]
        else:
            fy[i, 0] = -_boundary_flux(bcs[2], T[i, 0], -v[i, 0], t_bcs[2], ambient, kdx)
            fy[i, ny] = _boundary_flux(bcs[3], T[i, ny - 1], v[i, ny], t_bcs[3], ambient, kdx)
        # first and last interior faces (their far cell may lie outside)
        for j in range(1, ny):
            jll = j - 2
            jrr = j + 1
            if jll < 0:
                jll = ny - 1 if per_y else 0
            if jrr > ny - 1:
                jrr = 0 if per_y else ny - 1
            fy[i, j] = _interior_flux(T[i, jll], T[i, j - 1], T[i, j], T[i, jrr], v[i, j],
                                      ambient, kdx, limiter, lw)


@nb.njit(cache=True)
def _boundary_outflow(fx, fy, per_x, per_y):
    """Net outward boundary flux integrated along the sides / Δ (°C·m/s summed over faces)."""
    nx = fy.shape[0]
    ny = fx.shape[1]
    total = 0.0
    if not per_x:
        for j in range(ny):
            total += fx[nx, j] - fx[0, j]
    if not per_y:
        for i in range(nx):
            total += fy[i, ny] - fy[i, 0]
    return total


@nb.njit(cache=True)
def _combine(T0, T1, fx, fy, source, source_factor, dt, dx, w0, w1, decay, ambient, out):
    """out = w0·T0 + w1·(T1 − Δt/Δ·div F + Δt·source·source_factor), then the exact vertical decay.

    Reads each cell of T0/T1 only for the same cell of out (so out may alias T0 or T1).
    Returns (Σ (T_pre − T_post) of the decay, Σ (T_post − T_a), Σ source).
    """
    nx, ny = T0.shape
    c = dt / dx
    cs = dt * source_factor
    lost = 0.0
    excess = 0.0
    released = 0.0
    if decay == 1.0:
        for i in nb.prange(nx):
            for j in range(ny):
                t = w0 * T0[i, j] + w1 * (
                    T1[i, j] - c * (fx[i + 1, j] - fx[i, j] + fy[i, j + 1] - fy[i, j]) + cs * source[i, j])
                out[i, j] = t
                excess += t - ambient
                released += source[i, j]
    else:
        for i in nb.prange(nx):
            for j in range(ny):
                t = w0 * T0[i, j] + w1 * (
                    T1[i, j] - c * (fx[i + 1, j] - fx[i, j] + fy[i, j + 1] - fy[i, j]) + cs * source[i, j])
                t_post = ambient + (t - ambient) * decay
                lost += t - t_post
                out[i, j] = t_post
                excess += t_post - ambient
                released += source[i, j]
    return lost, excess, released


@nb.njit(cache=True)
def _advective_rate(u, v, upwind):
    """max over cells of the advective inverse time scale × Δ (m/s); NaN if any velocity is NaN.

    limited: Σ_faces |u_f|; upwind: max(Σ_in, Σ_out). (Wall faces are counted with the
    velocity given there, normally 0.)
    """
    nx = v.shape[0]
    ny = u.shape[1]
    worst = 0.0
    check = 0.0
    for i in nb.prange(nx):
        for j in range(ny):
            uw = u[i, j]
            ue = u[i + 1, j]
            vs = v[i, j]
            vn = v[i, j + 1]
            if upwind:
                s_out = max(ue, 0.0) + max(-uw, 0.0) + max(vn, 0.0) + max(-vs, 0.0)
                s_in = max(-ue, 0.0) + max(uw, 0.0) + max(-vn, 0.0) + max(vs, 0.0)
                s = max(s_out, s_in)
            else:
                s = abs(uw) + abs(ue) + abs(vs) + abs(vn)
            worst = max(worst, s)
            check += uw + vs
    if not math.isfinite(check):
        return math.nan
    return worst


@nb.njit(cache=True, inline="always")
def _cell_weight(i, j, x, y, r2, dx, nsub, smooth):
    """Share of a disc of radius² r2 at (x, y) in cell (i, j): sub-grid points inside
    (disc) or the biweight summed over them (smooth)."""
    x0 = i * dx
    y0 = j * dx
    # nearest and farthest points of the cell from the centre
    nxp = min(max(x, x0), x0 + dx) - x
    nyp = min(max(y, y0), y0 + dx) - y
    if nxp * nxp + nyp * nyp >= r2:
        return 0.0
    fxp = max(abs(x - x0), abs(x - x0 - dx))
    fyp = max(abs(y - y0), abs(y - y0 - dx))
    if not smooth and fxp * fxp + fyp * fyp < r2:
        return float(nsub * nsub)  # wholly inside the disc
    h = dx / nsub
    w = 0.0
    for a in range(nsub):
        sx = x0 + (a + 0.5) * h - x
        for b in range(nsub):
            sy = y0 + (b + 0.5) * h - y
            d2 = sx * sx + sy * sy
            if d2 < r2:
                if smooth:
                    q = 1.0 - d2 / r2
                    w += q * q
                else:
                    w += 1.0
    return w


@nb.njit(cache=True, error_model="numpy")
def _lw_time_limit(u, v, dx, diffusion_rate):
    """Largest Δt (s) keeping every cell's update of the single-stage limited (Lax–Wendroff
    type) scheme a convex combination: per cell Σ_in c_f + Σ_out c_f (1 − c_f) + Δt·D ≤ 1
    and c_f ≤ 1, with c_f = |u_f| Δt/Δ. NaN if a velocity is NaN.

    Per cell: the smaller root 2/(a + √(a² − 4b)) of b τ² − a τ + 1 (a = Σ|u_f|/Δ + D,
    b = Σ_out u_f²/Δ²), capped at Δ/max|u_f|; with a² ≤ 4b there is no root and 2/a is
    still a valid (for a divergence-free cell, not smaller than the cap) step.
    """
    nx = v.shape[0]
    ny = u.shape[1]
    best = math.inf
    check = 0.0
    inv_dx = 1.0 / dx
    for i in nb.prange(nx):
        for j in range(ny):
            uw = u[i, j]
            ue = u[i + 1, j]
            vs = v[i, j]
            vn = v[i, j + 1]
            check += uw + vs
            a = (abs(uw) + abs(ue) + abs(vs) + abs(vn)) * inv_dx + diffusion_rate  # 1/s
            pe = max(ue, 0.0)
            pw = max(-uw, 0.0)
            pn = max(vn, 0.0)
            ps = max(-vs, 0.0)
            b = (pe * pe + pw * pw + pn * pn + ps * ps) * (inv_dx * inv_dx)  # 1/s²
            tau = 2.0 / (a + math.sqrt(max(a * a - 4.0 * b, 0.0)))
            vmax = max(max(abs(uw), abs(ue)), max(abs(vs), abs(vn)))
            best = min(best, min(tau, dx / vmax))
    if not math.isfinite(check):
        return math.nan
    return best


@nb.njit(cache=True, inline="always")
def _centre_weights(f, n, periodic):
    """(i0, i1, w) of the bilinear weights along one axis at the cell-centre coordinate f (cells):
    wrapped on a periodic axis, clamped to the outermost centres otherwise."""
    if periodic:
        fl = np.floor(f)
        i0 = int(fl) % n
        return i0, (i0 + 1) % n, f - fl
    f = min(max(f, 0.0), n - 1.0)
    i0 = min(int(np.floor(f)), n - 2)
    return i0, i0 + 1, f - i0


@nb.njit(cache=True)
def _sample_centres(T, px, py, dx, per_x, per_y, out):
    """Bilinear interpolation of T between cell centres at the points (px, py), m: clamped to the
    outermost centres, wrapped on a periodic side (see :meth:`HeatSolver.sample`)."""
    nx, ny = T.shape
    for k in range(px.shape[0]):
        i0, i1, wx = _centre_weights(px[k] / dx - 0.5, nx, per_x)
        j0, j1, wy = _centre_weights(py[k] / dx - 0.5, ny, per_y)
        out[k] = ((1 - wx) * ((1 - wy) * T[i0, j0] + wy * T[i0, j1])
                  + wx * ((1 - wy) * T[i1, j0] + wy * T[i1, j1]))


@nb.njit(cache=True)
def _deposit(positions, power, radius, dx, nx, ny, smooth, out):
    """Spread each power (W) over a disc / biweight kernel; out in W/m² (accumulated)."""
    area = dx * dx
    lx = nx * dx
    ly = ny * dx
    n = positions.shape[0]
    for k in range(n):
        p = power[k]
        if p == 0.0:
            continue
        x = min(max(positions[k, 0], 0.0), lx)
        y = min(max(positions[k, 1], 0.0), ly)
        r = radius[k]
        i0 = min(max(int(math.floor(x / dx)), 0), nx - 1)
        j0 = min(max(int(math.floor(y / dx)), 0), ny - 1)
        total = 0.0
        ia = ib = ja = jb = 0
        r2 = r * r
        # sub-grid points per cell side: ≥ 4 across the radius, at most 16
        nsub = min(max(int(math.ceil(4.0 * dx / r)), 1), 16) if r > 0.0 else 1
        if r > 0.0:
            ia = max(int(math.floor((x - r) / dx)), 0)
            ib = min(int(math.floor((x + r) / dx)), nx - 1)
            ja = max(int(math.floor((y - r) / dx)), 0)
            jb = min(int(math.floor((y + r) / dx)), ny - 1)
            for i in range(ia, ib + 1):
                for j in range(ja, jb + 1):
                    total += _cell_weight(i, j, x, y, r2, dx, nsub, smooth)
        if total <= 0.0:  # radius below the sub-grid: the containing cell takes it all
            out[i0, j0] += p / area
            continue
        scale = p / (total * area)
        for i in range(ia, ib + 1):
            for j in range(ja, jb + 1):
                w = _cell_weight(i, j, x, y, r2, dx, nsub, smooth)
                if w > 0.0:
                    out[i, j] += w * scale


# --------------------------------------------------------------------------- API


def _positive_finite(name: str, value, allow_zero: bool = False, allow_inf: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {value!r}") from None
    ok = (x >= 0 if allow_zero else x > 0) and (np.isfinite(x) or (allow_inf and x == math.inf))
    if not ok:
        what = "≥ 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {what}{' (inf allowed)' if allow_inf else ' and finite'}; "
                         f"got {value!r}")
    return x


def deposit_heat(grid: Grid, positions, power_w, radius, out: np.ndarray | None = None,
                 kernel: str = "disc") -> np.ndarray:
    """Heat source q (W/m², (nx, ny)) of penguins spread over discs of the given radius.

    Each penguin's power is spread over the cells its disc covers, weighted by
    the covered area (counted on a sub-grid of n × n points per cell, n =
    ceil(4Δ/R) clipped to 1–16, so ≥ 4 points across the radius; cells wholly
    inside count fully; ``kernel="smooth"`` weights by the biweight
    (1 − r²/R²)² instead),
    and renormalised over the cells inside the domain, so that every penguin
    deposits exactly its power: Σ q dA = Σ power to round-off, at the domain
    edge and for any radius. A radius too small to cover a sub-grid point (or
    0) puts the power into the containing cell. Positions outside the domain
    are clamped to its edge.

    :param positions: (n, 2) penguin positions, m.
    :param power_w: (n,) or scalar heat released per penguin, W.
    :param radius: (n,) or scalar kernel radius, m (article: the body, 0.25 m... h/2).
    :param out: optional (nx, ny) float64 array to write into (overwritten).
    :return: q, (nx, ny) W/m².
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"positions must have shape (n, 2) (m); got {pos.shape}")
    n = pos.shape[0]
    if not np.all(np.isfinite(pos)):
        raise ValueError("positions must be finite (m)")
    power = np.asarray(power_w, dtype=np.float64)
    if power.ndim == 0:
        power = np.full(n, float(power))
    if power.shape != (n,):
        raise ValueError(f"power_w must be a scalar or have shape ({n},) (W); got {power.shape}")
    if not np.all(np.isfinite(power)):
        raise ValueError("power_w must be finite (W)")
    rad = np.asarray(radius, dtype=np.float64)
    if rad.ndim == 0:
        rad = np.full(n, float(rad))
    if rad.shape != (n,):
        raise ValueError(f"radius must be a scalar or have shape ({n},) (m); got {rad.shape}")
    if not np.all(np.isfinite(rad)) or np.any(rad < 0):
        raise ValueError(f"radius must be finite and ≥ 0 (m); got {radius!r}")
    if kernel not in ("disc", "smooth"):
        raise ValueError(f"kernel must be 'disc' or 'smooth'; got {kernel!r}")
    if out is None:
        out = np.zeros(grid.shape)
    else:
        if not isinstance(out, np.ndarray) or out.shape != grid.shape or out.dtype != np.float64:
            raise ValueError(f"out must be a float64 array of shape {grid.shape}")
        out[...] = 0.0
    _deposit(np.ascontiguousarray(pos), np.ascontiguousarray(power), np.ascontiguousarray(rad),
             grid.spacing, grid.nx, grid.ny, kernel == "smooth", out)
    return out


class HeatSolver:
    """Owns the air-temperature field T (°C, cell centres), its clock and heat budget.

    :param grid: the MAC grid (:class:`huddle_env.grid.Grid`).
    :param boundaries: per-side specs (see :mod:`huddle_env.boundaries`); missing sides are walls.
    The defaults are :data:`HEAT_DEFAULTS` (the scene's values, ``huddle_env.scene``).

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
    """

    def __init__(self, grid: Grid, boundaries: Mapping[str, Boundary] | None = None, *,
                 diffusivity: float = HEAT_DEFAULTS["diffusivity"][0],
                 ambient: float = HEAT_DEFAULTS["ambient"][0],
                 layer_height: float = HEAT_DEFAULTS["layer_height"][0],
                 air_density: float = HEAT_DEFAULTS["air_density"][0],
                 air_heat_capacity: float = HEAT_DEFAULTS["air_heat_capacity"][0],
                 vertical_exchange_time: float = HEAT_DEFAULTS["vertical_exchange_time"][0],
                 advection: str = HEAT_DEFAULTS["advection"][0],
                 limiter: str = HEAT_DEFAULTS["limiter"][0],
                 cfl: float = HEAT_DEFAULTS["cfl"][0],
                 implicit_tolerance: float = HEAT_DEFAULTS["implicit_tolerance"][0]) -> None:
        if not isinstance(grid, Grid):
            raise ValueError(f"grid must be a huddle_env.grid.Grid; got {type(grid).__name__}")
        self.grid = grid
        self.boundaries = validate_boundaries(boundaries)
        self.diffusivity = _positive_finite("diffusivity", diffusivity, allow_zero=True)
        try:
            amb = float(ambient)
        except (TypeError, ValueError):
            raise ValueError(f"ambient must be a temperature in °C; got {ambient!r}") from None
        if not np.isfinite(amb):
            raise ValueError(f"ambient must be a finite temperature in °C; got {ambient!r}")
        self.ambient = amb
        self.layer_height = _positive_finite("layer_height", layer_height)
        self.air_density = _positive_finite("air_density", air_density)
        self.air_heat_capacity = _positive_finite("air_heat_capacity", air_heat_capacity)
        self.vertical_exchange_time = _positive_finite("vertical_exchange_time", vertical_exchange_time,
                                                       allow_inf=True)
        if advection not in ADVECTION_SCHEMES:
            raise ValueError(f"advection must be one of {ADVECTION_SCHEMES}; got {advection!r}")
        self.advection = advection
        if limiter not in LIMITERS:
            raise ValueError(f"limiter must be one of {LIMITERS}; got {limiter!r}")
        self.limiter = limiter
        c = _positive_finite("cfl", cfl)
        if c > 1.0:
            raise ValueError(f"cfl must be in (0, 1] (fraction of the maximum-principle limit); got {cfl!r}")
        self.cfl = c
        self.implicit_tolerance = _positive_finite("implicit_tolerance", implicit_tolerance)
        self.implicit_rounds = 0  # Gauss–Seidel rounds of the last implicit step

        sides = ("west", "east", "south", "north")
        self._bcs = np.array([_bc_code(self.boundaries[s]) for s in sides], dtype=np.int64)
        t_in = []
        for s in sides:
            spec = self.boundaries[s]
            t = spec.temperature if isinstance(spec, Inflow) and spec.temperature is not None else amb
            t_in.append(float(t))
        self._t_bcs = np.array(t_in, dtype=np.float64)
        n_dirichlet = int(self._bcs[0] == _INFLOW or self._bcs[1] == _INFLOW) + \
            int(self._bcs[2] == _INFLOW or self._bcs[3] == _INFLOW)
        self._diffusion_rate = self.diffusivity * (4 + n_dirichlet) / grid.spacing**2  # 1/s
        self._limiter_code = 0 if advection in ("upwind", "implicit") else _LIMITER_CODE[limiter]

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
        """Heat budget since the last reset, J: released, stored_change, boundary_outflow,
        vertical_loss, residual (= released − stored_change − boundary_outflow − vertical_loss)."""
        stored = self.heat_content() - self._content0
        residual = self._released - stored - self._outflow - self._vertical
        return {"released": self._released, "stored_change": stored,
                "boundary_outflow": self._outflow, "vertical_loss": self._vertical,
                "residual": residual}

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
            tau = _lw_time_limit(u, v, self.grid.spacing, self._diffusion_rate)
            if math.isnan(tau) or not (
                    np.isfinite(u[-1]).all() and np.isfinite(v[:, -1]).all()):
                raise ValueError("u, v (face velocities) must be finite (m/s)")
            return self.cfl * tau
        if self.advection == "implicit":  # backward Euler with an M-matrix: stable for any step
            if not (math.isfinite(float(u.sum())) and math.isfinite(float(v.sum()))):
                raise ValueError("u, v (face velocities) must be finite (m/s)")
            return math.inf
        rate = _advective_rate(u, v, self.advection == "upwind")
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
        per_x = bool(self._bcs[0] == _PERIODIC)
        per_y = bool(self._bcs[2] == _PERIODIC)
        decay = math.exp(-dt / self.vertical_exchange_time)
        lw = dt / dx if self.advection == "limited_lw" else 0.0
        _face_fluxes(T, u, v, amb, self.diffusivity, dx, lim, lw, self._bcs, self._t_bcs, fx, fy)
        out1 = _boundary_outflow(fx, fy, per_x, per_y)
        if lim == 0 or lw > 0.0:  # donor cell or Lax–Wendroff-type limited: forward Euler
            lost, excess, src = _combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0,
                                         decay, amb, T)
            boundary = out1
        else:  # SSP-RK2 (Heun)
            _combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0, 1.0, amb, T1)
            _face_fluxes(T1, u, v, amb, self.diffusivity, dx, lim, 0.0, self._bcs, self._t_bcs, fx, fy)
            out2 = _boundary_outflow(fx, fy, per_x, per_y)
            lost, excess, src = _combine(T, T1, fx, fy, s, self._source_factor, dt, dx, 0.5, 0.5,
                                         decay, amb, T)
            boundary = 0.5 * (out1 + out2)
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
        per_x = bool(self._bcs[0] == _PERIODIC)
        per_y = bool(self._bcs[2] == _PERIODIC)
        decay = math.exp(-dt / self.vertical_exchange_time)
        c = self._coef
        th_bc = self._t_bcs - amb
        _implicit_coefficients(u, v, self.diffusivity, dx, dt, decay, self._bcs, th_bc, c[0], c[1], c[2], c[3],
                               c[4], c[5])
        th, rhs = self._theta, self._rhs
        np.subtract(T, amb, out=th)
        np.multiply(s, dt * self._source_factor, out=rhs)
        rhs += th
        rhs += c[5]
        rounds, _ = _gs_solve(th, rhs, c[0], c[1], c[2], c[3], c[4], per_x, per_y, self.implicit_tolerance, 500)
        self.implicit_rounds = int(rounds)
        np.add(th, amb, out=T1)
        _face_fluxes(T1, u, v, amb, self.diffusivity, dx, 0, 0.0, self._bcs, self._t_bcs, fx, fy)
        boundary = _boundary_outflow(fx, fy, per_x, per_y)
        lost, excess, src = _combine(T, T, fx, fy, s, self._source_factor, dt, dx, 0.0, 1.0, decay, amb, T)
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
        _sample_centres(self._T, np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), self.grid.spacing,
                        bool(self._bcs[0] == _PERIODIC), bool(self._bcs[2] == _PERIODIC), out)
        return out
