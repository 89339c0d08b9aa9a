"""2-D incompressible Navier–Stokes wind on the staggered (MAC) grid (docs/model.md, "Wind").

    ∂u/∂t + ∇·(u u) = −∇p/ρ + ν ∇²u + f − (χ/η) u,      ∇·u = 0

One step of :class:`WindSolver` (projection method, first order in time):

1. ghost values from the boundary specs (see below);
2. explicit predictor ``u* = u + dt R(u)``, ``R(u) = −∇·(u u) + ν ∇²u + f − ∇p^n/ρ``,
   advection in flux form. At each flux point the advecting speed ``a`` is
   the mean of the two neighbouring faces (discretely divergence-free over
   the momentum cell) and the transported velocity is

       q_f = q_c + w (q_up − q_c),   w = max(0, 1 − 2ν/(|a|Δ)),

   q_c the central (mean) value and q_up an upwind-biased value: the blend
   is central where the cell Péclet number |a|Δ/ν <= 2 (all the verification
   cases) and weighs q_up more as it grows. Two choices of q_up
   (``advection=``):

   - ``"limited"``: the TVD-limited MUSCL face value from the
     upwind side, ``q_up = q_L + ½ ψ(r) (q_R − q_L)``, r = (q_L − q_LL)/(q_R − q_L)
     (mirrored for a < 0), with the Koren limiter
     ψ = max(0, min(2r, (2 + r)/3, 2)) (the κ = 1/3 third-order upwind-biased
     value where smooth) or MC ψ = max(0, min(2r, (1 + r)/2, 2))
     (``limiter=``). The far point q_LL is wrapped on a periodic axis and
     clamped (repeating q_L: donor cell) next to other boundaries. Time
     stepping: Heun (SSP-RK2) on R with one projection per step,
     ``u1 = P_χ(u + dt R(u))``, ``u* = ½ u + ½ (u1 + dt R(u1))`` (P_χ the
     implicit penalisation of step 3; the lagged pressure gradient is the same
     in both stages). Forward Euler would add the anti-diffusion −a² dt/2 of
     a centred-in-space explicit scheme (≈ 0.05 m²/s at a = 5 m/s and the
     huddle's step 0.004 s, more than ν_eff = 0.02); Heun cancels it;
   - ``"hybrid"`` (default, the scene's ``wind_advection``): q_up = donor cell, forward Euler: the numerical diffusion
     added is ``max(0, |a| Δ/2 − ν)``, first-order donor cell at high cell
     Reynolds number (~0.6 m²/s at the huddle, 30 x ν_eff: boundary layers of
     the scheme, not of ν_eff; benchmarks/results/wind_advection.md).
3. Brinkman penalisation, implicit: ``u ← u / (1 + dt χ/η)`` on every face
   with solid fraction χ > 0 (face χ = mean of the two cells);
4. projection of the pressure *increment* (van Kan's incremental scheme):
   ``L φ = ∇·u``, ``u ← u − ∇φ``, ``p ← p + ρ φ/dt``, with the exact
   transform solver of :mod:`huddle_env.pressure` (divergence at round-off
   afterwards). With ``incremental_pressure=False`` the last pressure is not
   carried (classical Chorin: ``p = ρ φ/dt``).

Why incremental: classical penalise-then-project leaves a flow of ~dt·∇p/ρ
inside a dense cluster of obstacles (the "Brinkman leak") at every
step, because the projection re-fills the penalised cells. With the last
pressure gradient in the predictor, the increment φ → 0 in a steady flow and
the steady state is the discrete Brinkman balance ``(χ/η) u = R − ∇p/ρ``:
the leak left is the Darcy flow ``η ∇p/(ρ χ)``, proportional to η (measured,
benchmarks/results/wind_convergence.md: mean speed inside a dense huddle
1.2e-4 m/s at the default η = 1e-5 s against 7e-2 m/s for Chorin, falling ∝ η),
at no extra pressure solve.

Steps 3–4 are repeated ``projection_iterations`` times per step (alternating
projections onto "solenoidal" and "zero in the solid"), which cuts the
transient part of the leak further; :meth:`WindSolver.settle` does the same
passes without advancing time.

Solid force: the momentum the penalisation removes, ρ (u_before − u_after)/dt
per face (summed over the passes). Summed over the passes this telescopes to
ρ[(u* − u^{n+1})/dt − ∇(p^{n+1} − p^n)/ρ] on the solid faces: the
implicit Brinkman force of the coupled system, so it is consistent at any
number of passes (measured: the dense-huddle drag agrees to < 0.1 % from 1 to
20 passes, and within 3 % for classical Chorin). It is the force of the last
step; :meth:`WindSolver.advance` takes equal steps, so no short last step
distorts it. With the limited scheme the momentum removed by the penalisation
of Heun's first stage enters u* with weight ½ and is counted with that weight.

Stability (``stable_time_step``), max over the field, ``cfl`` times:

- hybrid: the explicit update is monotone (all neighbour weights >= 0) when
  ``dt · 2 (max(ν, |u|Δ/2) + max(ν, |v|Δ/2)) / Δ² <= 1`` (this contains both
  the advective CFL and the explicit-diffusion limit);
- limited: ``dt (2 (|u| + |v|)/Δ + 4ν/Δ²) <= 1``. Derivation: with 0 <= ψ <= 2
  and 0 <= ψ/r <= 2 the limited upwind update of one axis is
  q − (a dt/Δ) C (q_i − q_{i−1}) with 0 <= C <= 2 (Harten's incremental form),
  so with the explicit diffusion (weight ν dt/Δ² per neighbour) every weight
  of the forward-Euler stage is >= 0 when Σ_axes 2|a| dt/Δ + 4ν dt/Δ² <= 1;
  where the blend weighs central by 1 − w the central part's downstream
  weight −(1 − w)|a|/(2Δ) is exactly cancelled by the diffusion (the hybrid
  argument). Heun is a convex combination of two such stages, so the bound
  carries over. Half the hybrid's step at high cell Reynolds number, two
  explicit stages per step, one pressure solve.

A body force ``f`` adds ``dt <= sqrt(2Δ/|f|)``. The implicit penalisation has
no limit.

Boundary specs (:mod:`huddle_env.boundaries`), per side:

- ``Inflow(profile)``: normal face velocity prescribed (into the domain),
  tangential velocity 0 at the face (ghost ``−interior``); pressure Neumann;
- ``Outflow()``: the normal face velocity is advanced with a zero-gradient
  ghost, tangential velocity zero-gradient; pressure Dirichlet φ = 0 at the
  face, so the outflow face takes whatever flux the interior needs;
- ``Wall(slip=False, velocity=U)``: normal velocity 0, tangential ghost
  ``2U − interior`` (no slip, moving lid); ``Wall(slip=True)``: ghost
  ``= interior`` (free slip); pressure Neumann;
- ``Periodic()``: wrap; the first and last face of the axis are the same face.

Padded storage: ``u`` lives in ``_up[1:-1, 1:-1]`` of an ``(nx+3, ny+2)``
array, ``v`` in ``_vp[1:-1, 1:-1]`` of ``(nx+2, ny+3)``; the extra rows and
columns are ghost faces::

      j = ny   . . . . . . . .   u ghost row (tangential), from the north spec
      j = 0..ny-1  [ u faces i = 0..nx ]   with ghost columns i = -1 and nx+1
      j = -1   . . . . . . . .   u ghost row, from the south spec

Units: velocity m/s, ``pressure`` dynamic pressure in Pa (ρ × kinematic pressure),
forces N per metre of height (2-D), force density N/m³.

The solid is assumed at rest (penguins walk at <= 0.5 m/s in a 5 m/s wind).
"""

from __future__ import annotations

import heapq
import math
from typing import Mapping

import numpy as np
from numba import njit

from .boundaries import SIDES, Inflow, Outflow, Periodic, Wall, validate_boundaries
from .errors import NumericalInstabilityError, check_finite
from .grid import Grid
from .pressure import PoissonSolver, axis_kind
from .scene import default as _scene_default

__all__ = ["WindSolver", "Inflow", "Outflow", "Wall", "Periodic", "ADVECTION_SCHEMES", "LIMITERS",
           "DEFAULT_ADVECTION", "DEFAULT_LIMITER", "DEFAULT_PENALTY_TIME", "DEFAULT_CFL",
           "DEFAULT_PROJECTION_ITERATIONS"]

#: Brinkman relaxation time η, s. Implicit, so any η is stable. With the
#: incremental projection the flow left inside a solid is the Darcy leak
#: η ∇p/(ρ χ): measured in a dense huddle of 50 touching discs at Δ = 0.25 m,
#: 5 m/s (mean / max speed inside, m/s): η = 1e-3: 1.1e-2 / 7.2e-2;
#: 1e-4: 1.0e-3 / 7.8e-3; 1e-5: 1.1e-4 / 7.9e-4; 1e-6: 4.4e-5 / 1.5e-4, with the
#: drag unchanged (114.2 N/m) from 1e-4 down. 1e-5 s: a leak of ~1e-4 m/s
#: at one pressure solve per step; below it the
#: leak stops falling ∝ η (the transient dominates).
DEFAULT_PENALTY_TIME = 1e-5
#: Safety factor on the monotonicity bound (<= 1 is stable for the linearised
#: scheme): the scene's ``wind_cfl`` (benchmarks/results/wind_step.md).
DEFAULT_CFL = _scene_default("wind_cfl")
#: Penalise/project passes per step: the scene's ``projection_iterations``. 1 (one pressure solve
#: per step) is enough with the incremental projection (leak table in
#: benchmarks/results/wind_convergence.md); more passes cut the transient
#: leak after the obstacles move, at one pressure solve each.
DEFAULT_PROJECTION_ITERATIONS = _scene_default("projection_iterations")
#: Momentum advection schemes: "limited" (TVD-limited MUSCL face values + Heun / SSP-RK2) and
#: "hybrid" (central blended with donor cell at cell Péclet number > 2, forward Euler).
ADVECTION_SCHEMES = ("limited", "hybrid")
#: Default advection scheme: the scene's ``wind_advection`` (benchmarks/results/wind_advection.md).
DEFAULT_ADVECTION = _scene_default("wind_advection")
#: Face-value limiters of the limited scheme.
LIMITERS = ("koren", "mc")
#: Default limiter (benchmarks/results/wind_advection.md).
DEFAULT_LIMITER = "koren"
_LIMITER_COEFFICIENTS = {"koren": (1.0 / 6.0, 1.0 / 3.0), "mc": (0.25, 0.25)}

_WALL, _SLIP, _INFLOW, _OUTFLOW, _PERIODIC = 0, 1, 2, 3, 4


def _code(spec) -> int:
    if isinstance(spec, Wall):
        return _SLIP if spec.slip else _WALL
    if isinstance(spec, Inflow):
        return _INFLOW
    if isinstance(spec, Outflow):
        return _OUTFLOW
    return _PERIODIC


# --------------------------------------------------------------------------- kernels


@njit(cache=True)
def _fill_ghosts(up, vp, codes, wall_speed, prof_w, prof_e, prof_s, prof_n):
    """Boundary faces and ghost faces of the padded velocity arrays from the side codes.

    ``codes``/``wall_speed`` ordered west, east, south, north; ``prof_*`` the
    inflow speed into the domain along each side (unused unless Inflow).
    """
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    cw, ce, cs, cn = codes[0], codes[1], codes[2], codes[3]
    # --- x-direction: normal u faces and ghost columns (all rows of the padded arrays)
    for J in range(1, ny + 1):
        if cw == _INFLOW:
            up[1, J] = prof_w[J - 1]
        elif cw == _WALL or cw == _SLIP:
            up[1, J] = 0.0
        if ce == _INFLOW:
            up[nx + 1, J] = -prof_e[J - 1]
        elif ce == _WALL or ce == _SLIP:
            up[nx + 1, J] = 0.0
        if cw == _PERIODIC:
            up[nx + 1, J] = up[1, J]
            up[0, J] = up[nx, J]
            up[nx + 2, J] = up[2, J]
        else:
            up[0, J] = up[1, J] if cw == _OUTFLOW else up[2, J]
            up[nx + 2, J] = up[nx + 1, J] if ce == _OUTFLOW else up[nx, J]
    for J in range(0, ny + 3):
        a = vp[1, J]
        if cw == _WALL:
            vp[0, J] = 2.0 * wall_speed[0] - a
        elif cw == _SLIP or cw == _OUTFLOW:
            vp[0, J] = a
        elif cw == _INFLOW:
            vp[0, J] = -a
        else:
            vp[0, J] = vp[nx, J]
        b = vp[nx, J]
        if ce == _WALL:
            vp[nx + 1, J] = 2.0 * wall_speed[1] - b
        elif ce == _SLIP or ce == _OUTFLOW:
            vp[nx + 1, J] = b
        elif ce == _INFLOW:
            vp[nx + 1, J] = -b
        else:
            vp[nx + 1, J] = vp[1, J]
    # --- y-direction: normal v faces and ghost rows (all columns, so corners are filled)
    for I in range(0, nx + 2):
        if I >= 1 and I <= nx:
            if cs == _INFLOW:
                vp[I, 1] = prof_s[I - 1]
            elif cs == _WALL or cs == _SLIP:
                vp[I, 1] = 0.0
            if cn == _INFLOW:
                vp[I, ny + 1] = -prof_n[I - 1]
            elif cn == _WALL or cn == _SLIP:
                vp[I, ny + 1] = 0.0
        if cs == _PERIODIC:
            vp[I, ny + 1] = vp[I, 1]
            vp[I, 0] = vp[I, ny]
            vp[I, ny + 2] = vp[I, 2]
        else:
            vp[I, 0] = vp[I, 1] if cs == _OUTFLOW else vp[I, 2]
            vp[I, ny + 2] = vp[I, ny + 1] if cn == _OUTFLOW else vp[I, ny]
    for I in range(0, nx + 3):
        a = up[I, 1]
        if cs == _WALL:
            up[I, 0] = 2.0 * wall_speed[2] - a
        elif cs == _SLIP or cs == _OUTFLOW:
            up[I, 0] = a
        elif cs == _INFLOW:
            up[I, 0] = -a
        else:
            up[I, 0] = up[I, ny]
        b = up[I, ny]
        if cn == _WALL:
            up[I, ny + 1] = 2.0 * wall_speed[3] - b
        elif cn == _SLIP or cn == _OUTFLOW:
            up[I, ny + 1] = b
        elif cn == _INFLOW:
            up[I, ny + 1] = -b
        else:
            up[I, ny + 1] = up[I, 1]


@njit(cache=True, inline="always", fastmath=True)
def _flux(a, q_low, q_high, nu_over_h):
    """Advective flux a·q at a flux point (m²/s²): central, minus the donor-cell diffusion
    ``max(0, |a|Δ/2 − ν) (q_high − q_low)/Δ``, written with ν/Δ."""
    return a * 0.5 * (q_low + q_high) - max(0.0, 0.5 * abs(a) - nu_over_h) * (q_high - q_low)


def _predictor_py(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi):
    """Explicit advection + diffusion + body force: padded (up, vp) -> padded (us, vs) on the unknown faces.

    Flux form, one fused loop per component. (Computing each flux once with
    row buffers was measured slower: the fused loop vectorises better.)
    """
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    inv_h = 1.0 / h
    k = nu * inv_h * inv_h
    nu = nu * inv_h  # _flux takes ν/Δ
    g = dt * inv_h / rho  # pressure gradient factor (incremental projection: the last step's p)
    for I in range(ilo + 1, ihi + 2):
        for J in range(1, ny + 1):
            uc = up[I, J]
            fe = _flux(0.5 * (uc + up[I + 1, J]), uc, up[I + 1, J], nu)
            fw = _flux(0.5 * (up[I - 1, J] + uc), up[I - 1, J], uc, nu)
            fn = _flux(0.5 * (vp[I - 1, J + 1] + vp[I, J + 1]), uc, up[I, J + 1], nu)
            fs = _flux(0.5 * (vp[I - 1, J] + vp[I, J]), up[I, J - 1], uc, nu)
            lap = up[I + 1, J] + up[I - 1, J] + up[I, J + 1] + up[I, J - 1] - 4.0 * uc
            us[I, J] = uc + dt * ((fw - fe + fs - fn) * inv_h + k * lap + fx) - g * (pp[I, J] - pp[I - 1, J])
    # v faces: the inner loop runs over all faces j = 0..ny (constant bounds let LLVM prove the indices
    # non-negative and vectorise); the prescribed boundary faces are restored after it.
    for I in range(1, nx + 1):
        for J in range(1, ny + 2):
            vc = vp[I, J]
            fn = _flux(0.5 * (vc + vp[I, J + 1]), vc, vp[I, J + 1], nu)
            fs = _flux(0.5 * (vp[I, J - 1] + vc), vp[I, J - 1], vc, nu)
            fe = _flux(0.5 * (up[I + 1, J - 1] + up[I + 1, J]), vc, vp[I + 1, J], nu)
            fw = _flux(0.5 * (up[I, J - 1] + up[I, J]), vp[I - 1, J], vc, nu)
            lap = vp[I + 1, J] + vp[I - 1, J] + vp[I, J + 1] + vp[I, J - 1] - 4.0 * vc
            vs[I, J] = vc + dt * ((fw - fe + fs - fn) * inv_h + k * lap + fy) - g * (pp[I, J] - pp[I, J - 1])
        if jlo > 0:
            vs[I, 1] = vp[I, 1]
        if jhi < ny:
            vs[I, ny + 1] = vp[I, ny + 1]


@njit(cache=True, inline="always", fastmath=True)
def _half_slope(du, dd, c_up, c_down):
    """½ ψ(r)·dd, branch-free: half the limited slope from the upwind difference ``du`` and the downwind one
    ``dd`` (r = du/dd), ψ = max(0, min(2r, 2 (c_up r + c_down), 2)). Koren: (c_up, c_down) = (1/6, 1/3),
    ψ = max(0, min(2r, (2 + r)/3, 2)), the κ = 1/3 face value q + (du + 2 dd)/6 where smooth;
    MC: (1/4, 1/4), ψ = max(0, min(2r, (1 + r)/2, 2)). Opposite signs (an extremum) give 0."""
    s = np.copysign(1.0, dd)
    return s * max(0.0, min(s * du, s * (c_up * du + c_down * dd), s * dd))


@njit(cache=True, inline="always", fastmath=True)
def _limited_flux(a, q_ll, q_l, q_r, q_rr, nu2_over_h, c_up, c_down):
    """Advective flux a·q_f (m²/s²) at the flux point between q_l and q_r.

    q_f = q_c + w (q_m − q_c): q_c = ½(q_l + q_r) the central value, q_m the limited upwind-biased
    (MUSCL) value ``q_l + ½ψ (q_r − q_l)`` for a >= 0 (mirrored for a < 0), and
    w = max(0, 1 − 2ν/(|a|Δ)) the hybrid blend (central at cell Péclet number <= 2), written
    division-free with ``nu2_over_h`` = 2ν/Δ. The upwind side is chosen by selects (no branch).
    """
    qc = 0.5 * (q_l + q_r)
    left = a >= 0.0
    q_up = q_l if left else q_r
    q_far = q_ll if left else q_rr
    q_down = q_r if left else q_l
    qm = q_up + _half_slope(q_up - q_far, q_down - q_up, c_up, c_down)
    return a * qc + np.copysign(max(0.0, abs(a) - nu2_over_h), a) * (qm - qc)


@njit(cache=True, inline="always", fastmath=True)
def _u_update(up, vp, pp, I, J, im2, ip2, jm2, jp2, dt, inv_h, k, nu2, g, fx, c_up, c_down):
    """u + dt RHS(u) at the padded u face (I, J), limited advection (far points im2, ip2, jm2, jp2)."""
    uc = up[I, J]
    fe = _limited_flux(0.5 * (uc + up[I + 1, J]), up[I - 1, J], uc, up[I + 1, J], up[ip2, J], nu2, c_up, c_down)
    fw = _limited_flux(0.5 * (up[I - 1, J] + uc), up[im2, J], up[I - 1, J], uc, up[I + 1, J], nu2, c_up, c_down)
    fn = _limited_flux(0.5 * (vp[I - 1, J + 1] + vp[I, J + 1]), up[I, J - 1], uc, up[I, J + 1], up[I, jp2],
                       nu2, c_up, c_down)
    fs = _limited_flux(0.5 * (vp[I - 1, J] + vp[I, J]), up[I, jm2], up[I, J - 1], uc, up[I, J + 1],
                       nu2, c_up, c_down)
    lap = up[I + 1, J] + up[I - 1, J] + up[I, J + 1] + up[I, J - 1] - 4.0 * uc
    return uc + dt * ((fw - fe + fs - fn) * inv_h + k * lap + fx) - g * (pp[I, J] - pp[I - 1, J])


@njit(cache=True, inline="always", fastmath=True)
def _v_update(up, vp, pp, I, J, im2, ip2, jm2, jp2, dt, inv_h, k, nu2, g, fy, c_up, c_down):
    """v + dt RHS(v) at the padded v face (I, J), limited advection (far points im2, ip2, jm2, jp2)."""
    vc = vp[I, J]
    fn = _limited_flux(0.5 * (vc + vp[I, J + 1]), vp[I, J - 1], vc, vp[I, J + 1], vp[I, jp2], nu2, c_up, c_down)
    fs = _limited_flux(0.5 * (vp[I, J - 1] + vc), vp[I, jm2], vp[I, J - 1], vc, vp[I, J + 1], nu2, c_up, c_down)
    fe = _limited_flux(0.5 * (up[I + 1, J - 1] + up[I + 1, J]), vp[I - 1, J], vc, vp[I + 1, J], vp[ip2, J],
                       nu2, c_up, c_down)
    fw = _limited_flux(0.5 * (up[I, J - 1] + up[I, J]), vp[im2, J], vp[I - 1, J], vc, vp[I + 1, J],
                       nu2, c_up, c_down)
    lap = vp[I + 1, J] + vp[I - 1, J] + vp[I, J + 1] + vp[I, J - 1] - 4.0 * vc
    return vc + dt * ((fw - fe + fs - fn) * inv_h + k * lap + fy) - g * (pp[I, J] - pp[I, J - 1])


def _predictor_limited_py(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi,
                          xu2, yu2, xv2, yv2, base, w_base, w_new, c_up, c_down):
    """One forward-Euler stage of the limited scheme, blended: ``out = w_base·base + w_new·(q + dt·RHS(q))``
    on the unknown faces (q = padded (up, vp); RHS = limited advection + diffusion + body force − ∇p/ρ).

    ``xu2[I] = (I − 2, I + 2)`` wrapped (periodic) or clamped (else) padded indices of the far
    upwind points of u along x (likewise ``yu2``, ``xv2``, ``yv2``); a clamped far point repeats its
    neighbour, so the flux next to a non-periodic boundary is donor cell. ``base`` is a pair of padded
    arrays (stage 2 of Heun: the field at the start of the step); ``c_up, c_down`` the limiter
    (:func:`_half_slope`). The inner loops use J ± 2 directly away from the first and last row (they
    vectorise) and the index tables on those rows.
    """
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    ub, vb = base
    inv_h = 1.0 / h
    k = nu * inv_h * inv_h
    nu2 = 2.0 * nu * inv_h
    g = dt * inv_h / rho
    for I in range(ilo + 1, ihi + 2):
        im2 = xu2[I, 0]
        ip2 = xu2[I, 1]
        for J in (1, ny):
            new = _u_update(up, vp, pp, I, J, im2, ip2, yu2[J, 0], yu2[J, 1], dt, inv_h, k, nu2, g, fx, c_up, c_down)
            us[I, J] = w_base * ub[I, J] + w_new * new
        for J in range(2, ny):
            new = _u_update(up, vp, pp, I, J, im2, ip2, J - 2, J + 2, dt, inv_h, k, nu2, g, fx, c_up, c_down)
            us[I, J] = w_base * ub[I, J] + w_new * new
    for I in range(1, nx + 1):
        im2 = xv2[I, 0]
        ip2 = xv2[I, 1]
        for J in (1, ny + 1):
            new = _v_update(up, vp, pp, I, J, im2, ip2, yv2[J, 0], yv2[J, 1], dt, inv_h, k, nu2, g, fy, c_up, c_down)
            vs[I, J] = w_base * vb[I, J] + w_new * new
        for J in range(2, ny + 1):
            new = _v_update(up, vp, pp, I, J, im2, ip2, J - 2, J + 2, dt, inv_h, k, nu2, g, fy, c_up, c_down)
            vs[I, J] = w_base * vb[I, J] + w_new * new
        if jlo > 0:
            vs[I, 1] = w_base * vb[I, 1] + w_new * vp[I, 1]
        if jhi < ny:
            vs[I, ny + 1] = w_base * vb[I, ny + 1] + w_new * vp[I, ny + 1]


def _far_indices(size: int, n: int, periodic: bool) -> np.ndarray:
    """(size, 2) int64: padded indices I − 2 and I + 2 along one axis of a padded array of ``size``
    entries (padded index = unique index + 1, ``n`` unique entries), wrapped on a periodic axis,
    clamped to the array otherwise."""
    idx = np.arange(size)[:, None] + np.array([-2, 2])[None, :]
    if periodic:
        return ((idx - 1) % n + 1).astype(np.int64)
    return np.clip(idx, 0, size - 1).astype(np.int64)


@njit(cache=True)
def _add_pressure(pp, phi, scale, codes):
    """pp[1:-1, 1:-1] += scale * phi, then the ghost cells of the padded pressure (Neumann: copy,
    Dirichlet at an outflow face: negate, periodic: wrap)."""
    nx, ny = phi.shape
    for i in range(nx):
        for j in range(ny):
            pp[i + 1, j + 1] += scale * phi[i, j]
    cw, ce, cs, cn = codes[0], codes[1], codes[2], codes[3]
    for J in range(1, ny + 1):
        pp[0, J] = pp[nx, J] if cw == _PERIODIC else (-pp[1, J] if cw == _OUTFLOW else pp[1, J])
        pp[nx + 1, J] = pp[1, J] if ce == _PERIODIC else (-pp[nx, J] if ce == _OUTFLOW else pp[nx, J])
    for I in range(0, nx + 2):
        pp[I, 0] = pp[I, ny] if cs == _PERIODIC else (-pp[I, 1] if cs == _OUTFLOW else pp[I, 1])
        pp[I, ny + 1] = pp[I, 1] if cn == _PERIODIC else (-pp[I, ny] if cn == _OUTFLOW else pp[I, ny])


@njit(cache=True)
def _sync_periodic(up, vp, px, py):
    """Copy the first face of a periodic axis onto the last (they are the same face)."""
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    if px:
        for J in range(up.shape[1]):
            up[nx + 1, J] = up[1, J]
    if py:
        for I in range(vp.shape[0]):
            vp[I, ny + 1] = vp[I, 1]


@njit(cache=True)
def _penalise(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v):
    """Implicit Brinkman step u <- u/(1 + dt χ/η) on the listed solid faces; accumulate ρ Δu/dt (N/m³)."""
    for k in range(fi_u.shape[0]):
        I = fi_u[k] + 1
        J = fj_u[k] + 1
        before = up[I, J]
        after = before / (1.0 + factor * chi_u[k])
        up[I, J] = after
        force_u[k] += rho_over_dt * (before - after)
    for k in range(fi_v.shape[0]):
        I = fi_v[k] + 1
        J = fj_v[k] + 1
        before = vp[I, J]
        after = before / (1.0 + factor * chi_v[k])
        vp[I, J] = after
        force_v[k] += rho_over_dt * (before - after)


def _divergence_py(up, vp, h, out):
    """Discrete divergence (1/s) of the padded face velocities at cell centres, into ``out`` (nx, ny)."""
    nx, ny = out.shape
    inv_h = 1.0 / h
    for i in range(nx):
        for j in range(ny):
            out[i, j] = (up[i + 2, j + 1] - up[i + 1, j + 1] + vp[i + 1, j + 2] - vp[i + 1, j + 1]) * inv_h


def _correct_py(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn):
    """u <- u − ∇φ on the unknown faces (ghost φ by the pressure conditions of the module docstring).

    Returns (max |u|, max |v|, sum of u and v): the new extremes for
    :meth:`WindSolver.stable_time_step` and a finiteness probe (NaN/inf
    propagate into the sum), gathered in the same pass. Interior faces run in
    branch-free loops with eight running maxima (they vectorise); boundary
    faces after.
    """
    nx, ny = phi.shape
    inv_h = 1.0 / h
    lu = np.zeros(8)
    lv = np.zeros(8)
    total = 0.0
    mu = ny - ny % 8
    for i in range(1, nx):
        r = up[i + 1]
        p = phi[i]
        q = phi[i - 1]
        for j0 in range(0, mu, 8):
            for l in range(8):
                j = j0 + l
                x = r[j + 1] - (p[j] - q[j]) * inv_h
                r[j + 1] = x
                total += x
                y = abs(x)
                if y > lu[l]:
                    lu[l] = y
        for j in range(mu, ny):
            x = r[j + 1] - (p[j] - q[j]) * inv_h
            r[j + 1] = x
            total += x
            y = abs(x)
            if y > lu[0]:
                lu[0] = y
    nv = ny - 1  # interior v faces j = 1 .. ny-1
    mv = nv - nv % 8
    for i in range(nx):
        r = vp[i + 1]
        p = phi[i]
        for j0 in range(0, mv, 8):
            for l in range(8):
                j = j0 + l + 1
                x = r[j + 1] - (p[j] - p[j - 1]) * inv_h
                r[j + 1] = x
                total += x
                y = abs(x)
                if y > lv[l]:
                    lv[l] = y
        for j in range(mv + 1, ny):
            x = r[j + 1] - (p[j] - p[j - 1]) * inv_h
            r[j + 1] = x
            total += x
            y = abs(x)
            if y > lv[0]:
                lv[0] = y
    if ilo == 0:  # west face: periodic or Dirichlet (outflow) ghost
        for j in range(ny):
            lo = phi[nx - 1, j] if cw == _PERIODIC else -phi[0, j]
            up[1, j + 1] -= (phi[0, j] - lo) * inv_h
    if ihi == nx:  # east outflow face: ghost −φ
        for j in range(ny):
            up[nx + 1, j + 1] += 2.0 * phi[nx - 1, j] * inv_h
    if jlo == 0:
        for i in range(nx):
            lo = phi[i, ny - 1] if cs == _PERIODIC else -phi[i, 0]
            vp[i + 1, 1] -= (phi[i, 0] - lo) * inv_h
    if jhi == ny:
        for i in range(nx):
            vp[i + 1, ny + 1] += 2.0 * phi[i, ny - 1] * inv_h
    umax = lu.max()
    vmax = lv.max()
    # boundary faces (prescribed or corrected above); a periodic axis has one boundary face (the last is the
    # first, synchronised after this kernel)
    i_last = 1 if cw == _PERIODIC else nx + 1
    for j in range(ny):
        for I in (1, i_last):
            x = up[I, j + 1]
            total += x
            umax = max(umax, abs(x))
    j_last = 1 if cs == _PERIODIC else ny + 1
    for i in range(nx):
        for J in (1, j_last):
            x = vp[i + 1, J]
            total += x
            vmax = max(vmax, abs(x))
    return umax, vmax, total


@njit(cache=True)
def _refill_sweeps(p, valid, todo, sweeps):  # pragma: no cover - numba
    """Up to ``sweeps`` Jacobi sweeps: every ``todo`` cell with a ``valid`` 4-neighbour takes the mean
    of those neighbours (as of the sweep's start) and becomes valid; cells left after the last
    sweep get 0 (no fluid anywhere near). In place on p (pressure), valid, todo."""
    nx, ny = p.shape
    ri = np.empty(nx * ny, dtype=np.int64)
    rj = np.empty(nx * ny, dtype=np.int64)
    rv = np.empty(nx * ny)
    for _ in range(sweeps):
        n_todo = 0
        n_ready = 0
        for i in range(nx):
            for j in range(ny):
                if not todo[i, j]:
                    continue
                n_todo += 1
                acc = 0.0
                cnt = 0.0
                if i > 0 and valid[i - 1, j]:
                    acc += p[i - 1, j]
                    cnt += 1.0
                if i < nx - 1 and valid[i + 1, j]:
                    acc += p[i + 1, j]
                    cnt += 1.0
                if j > 0 and valid[i, j - 1]:
                    acc += p[i, j - 1]
                    cnt += 1.0
                if j < ny - 1 and valid[i, j + 1]:
                    acc += p[i, j + 1]
                    cnt += 1.0
                if cnt > 0.0:
                    ri[n_ready] = i
                    rj[n_ready] = j
                    rv[n_ready] = acc / cnt
                    n_ready += 1
        if n_todo == 0:
            return
        for k in range(n_ready):
            p[ri[k], rj[k]] = rv[k]
            valid[ri[k], rj[k]] = True
            todo[ri[k], rj[k]] = False
    for i in range(nx):
        for j in range(ny):
            if todo[i, j]:
                p[i, j] = 0.0


@njit(cache=True)
def _narrowest_open_path(open_width):  # pragma: no cover - numba
    """Least total of ``open_width`` (na, nc) over the 8-connected paths of cells from ``[:, 0]`` to
    ``[:, nc − 1]`` (Dijkstra from every cell of ``[:, 0]``): the narrowest open cross-section that a
    flow along the first axis must pass (an 8-connected chain of closed cells blocks the 4-connected
    flux of the faces)."""
    na, nc = open_width.shape
    dist = np.full((na, nc), np.inf)
    heap = [(0.0, 0, 0)]
    heap.pop()
    for i in range(na):
        dist[i, 0] = open_width[i, 0]
        heapq.heappush(heap, (open_width[i, 0], i, 0))
    while len(heap) > 0:
        d, i, j = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        if j == nc - 1:
            return d
        for ii in range(max(i - 1, 0), min(i + 2, na)):
            for jj in range(max(j - 1, 0), min(j + 2, nc)):
                nd = d + open_width[ii, jj]
                if nd < dist[ii, jj]:
                    dist[ii, jj] = nd
                    heapq.heappush(heap, (nd, ii, jj))
    return np.inf


@njit(cache=True)
def _sample_faces(up, vp, h, px, py, out):
    """Bilinear velocity at points (n, 2) m from the padded face arrays (ghosts included)."""
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    for k in range(px.shape[0]):
        x = px[k] / h
        y = py[k] / h
        # u at (i, j + 1/2): padded index (i + 1, j + 1)
        s = x + 1.0
        t = y + 0.5
        i0 = min(max(int(np.floor(s)), 0), nx + 1)
        j0 = min(max(int(np.floor(t)), 0), ny)
        a = min(max(s - i0, 0.0), 1.0)
        b = min(max(t - j0, 0.0), 1.0)
        out[k, 0] = ((1 - a) * (1 - b) * up[i0, j0] + a * (1 - b) * up[i0 + 1, j0]
                     + (1 - a) * b * up[i0, j0 + 1] + a * b * up[i0 + 1, j0 + 1])
        s = x + 0.5
        t = y + 1.0
        i0 = min(max(int(np.floor(s)), 0), nx)
        j0 = min(max(int(np.floor(t)), 0), ny + 1)
        a = min(max(s - i0, 0.0), 1.0)
        b = min(max(t - j0, 0.0), 1.0)
        out[k, 1] = ((1 - a) * (1 - b) * vp[i0, j0] + a * (1 - b) * vp[i0 + 1, j0]
                     + (1 - a) * b * vp[i0, j0 + 1] + a * b * vp[i0 + 1, j0 + 1])


# Serial kernels: parallel=True (prange over columns of the divergence, and an
# a column-parallel predictor) measured slower on the 2-core test machine
# (benchmarks/results/wind_step.md). fastmath=True is safe for the instability
# check: NaN/inf still propagate through the arithmetic into the probe sum, which
# is tested in Python.
_predictor = njit(cache=True, fastmath=True)(_predictor_py)
_predictor_limited = njit(cache=True, fastmath=True)(_predictor_limited_py)
_divergence = njit(cache=True, fastmath=True)(_divergence_py)
_correct = njit(cache=True, fastmath=True)(_correct_py)


# The step's kernels fused around the pressure solve (the only part left to scipy): on a small grid
# the Python between a dozen compiled calls cost as much as their arithmetic (80 x 40 cells: 355 us a
# step, of which ~180 us kernels). Each fused kernel calls the same kernels in the same order: the
# arithmetic, and so the trajectory, is unchanged bit for bit (tests/test_wind.py).
@njit(cache=True)
def _penalise_divergence(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                         px, py, h, rhs):  # pragma: no cover - numba
    """One projection pass up to the Poisson right-hand side: penalise, synchronise, divergence."""
    _penalise(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v)
    _sync_periodic(up, vp, px, py)
    _divergence(up, vp, h, rhs)


@njit(cache=True)
def _hybrid_to_rhs(up, vp, pp, us, vs, zero_pressure, codes, wall_speed, prof_w, prof_e, prof_s, prof_n,
                   dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi, px, py,
                   fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                   rhs):  # pragma: no cover - numba
    """A hybrid-scheme step up to its first Poisson solve: ghosts, predictor into (us, vs), then the
    first pass's penalisation and divergence (what ``WindSolver._step`` did call by call)."""
    if zero_pressure:
        pp[:, :] = 0.0
    _fill_ghosts(up, vp, codes, wall_speed, prof_w, prof_e, prof_s, prof_n)
    force_u[:] = 0.0
    force_v[:] = 0.0
    _predictor(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi)
    _sync_periodic(us, vs, px, py)
    _penalise_divergence(us, vs, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                         px, py, h, rhs)


@njit(cache=True)
def _finish_pass(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn, px, py, pp, scale, codes):  # pragma: no cover
    """The rest of a projection pass: correct by ∇φ, synchronise, add the pressure; returns
    (max |u|, max |v|, finiteness probe) as :func:`_correct`."""
    umax, vmax, probe = _correct(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn)
    _sync_periodic(up, vp, px, py)
    _add_pressure(pp, phi, scale, codes)
    return umax, vmax, probe


# --------------------------------------------------------------------------- solver


def _number(name, value, allowed, ok):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {allowed}; got {value!r}") from None
    if not np.isfinite(x) or not ok(x):
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return x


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
    """

    def __init__(self, shape: tuple[int, int], spacing: float, viscosity: float, density: float = 1.0,
                 boundaries: Mapping | None = None, solid: np.ndarray | None = None,
                 penalty_time: float = DEFAULT_PENALTY_TIME,
                 projection_iterations: int = DEFAULT_PROJECTION_ITERATIONS, cfl: float = DEFAULT_CFL,
                 body_force: tuple[float, float] = (0.0, 0.0), velocity=None, incremental_pressure: bool = True,
                 advection: str = DEFAULT_ADVECTION, limiter: str = DEFAULT_LIMITER):
        if isinstance(spacing, bool):
            raise ValueError(f"spacing must be a finite positive length in m; got {spacing!r}")
        spacing = _number("spacing", spacing, "a finite positive length in m", lambda x: x > 0)
        if isinstance(shape, (str, bytes)) or not hasattr(shape, "__len__") or len(shape) != 2:
            raise ValueError(f"shape must be a pair of cell counts (nx, ny); got {shape!r}")
        self.grid = Grid(tuple(shape), spacing)
        self.viscosity = _number("viscosity", viscosity, "a finite kinematic viscosity >= 0 in m²/s",
                                 lambda x: x >= 0)
        self.density = _number("density", density, "a finite density > 0 in kg/m³", lambda x: x > 0)
        self.penalty_time = _number("penalty_time", penalty_time, "a finite relaxation time > 0 in s",
                                    lambda x: x > 0)
        self.cfl = _number("cfl", cfl, "a safety factor in (0, 1]", lambda x: 0 < x <= 1)
        if (isinstance(projection_iterations, bool) or not isinstance(projection_iterations, (int, np.integer))
                or projection_iterations < 1):
            raise ValueError(f"projection_iterations must be an integer >= 1; got {projection_iterations!r}")
        self.projection_iterations = int(projection_iterations)
        if not isinstance(incremental_pressure, (bool, np.bool_)):
            raise ValueError(f"incremental_pressure must be a bool; got {incremental_pressure!r}")
        self.incremental_pressure = bool(incremental_pressure)
        if not isinstance(advection, str) or advection not in ADVECTION_SCHEMES:
            raise ValueError(f"advection must be one of {ADVECTION_SCHEMES}; got {advection!r}")
        self.advection = advection
        if not isinstance(limiter, str) or limiter not in LIMITERS:
            raise ValueError(f"limiter must be one of {LIMITERS}; got {limiter!r}")
        self.limiter = limiter
        try:
            bf = np.asarray(body_force, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"body_force must be a finite pair (fx, fy) in m/s²; got {body_force!r}") from None
        if bf.shape != (2,) or not np.all(np.isfinite(bf)):
            raise ValueError(f"body_force must be a finite pair (fx, fy) in m/s²; got {body_force!r}")
        self.body_force = (float(bf[0]), float(bf[1]))
        self.boundaries = validate_boundaries(boundaries)

        g = self.grid
        nx, ny, h = g.nx, g.ny, g.spacing
        b = self.boundaries
        self._codes = np.array([_code(b[s]) for s in SIDES], dtype=np.int64)
        self._wall_speed = np.array([b[s].velocity if isinstance(b[s], Wall) else 0.0 for s in SIDES])
        self._wall_max = float(np.abs(self._wall_speed).max())
        self._bound_cache = (None, math.inf)  # (inputs, speed_bound())
        self._column_cache = (None, math.inf)  # (inputs, the bound of _column_speed_scale()): the check reads it every step
        along = {"west": g.y_centres, "east": g.y_centres, "south": g.x_centres, "north": g.x_centres}
        self._profiles = {s: (b[s].speed(along[s]) if isinstance(b[s], Inflow) else np.zeros(along[s].shape))
                          for s in SIDES}
        # largest |inflow speed| per side (the speed bound reads it every step; set_inflow updates it)
        self._profile_max = {s: float(np.abs(p).max()) if p.size else 0.0 for s, p in self._profiles.items()}
        cw, ce, cs, cn = self._code_ints = tuple(int(c) for c in self._codes)
        # range of unknown (computed) faces per axis
        self._ilo = 0 if cw in (_OUTFLOW, _PERIODIC) else 1
        self._ihi = nx if ce == _OUTFLOW else nx - 1
        self._jlo = 0 if cs in (_OUTFLOW, _PERIODIC) else 1
        self._jhi = ny if cn == _OUTFLOW else ny - 1
        self._px = cw == _PERIODIC
        self._py = cs == _PERIODIC
        cond = {_WALL: "N", _SLIP: "N", _INFLOW: "N", _OUTFLOW: "D", _PERIODIC: "P"}
        kinds = (axis_kind(cond[cw], cond[ce]), axis_kind(cond[cs], cond[cn]))
        if _OUTFLOW not in (cw, ce, cs, cn):
            net = h * (self._profiles["west"].sum() + self._profiles["east"].sum()
                       + self._profiles["south"].sum() + self._profiles["north"].sum())
            scale = h * sum(np.abs(p).sum() for p in self._profiles.values()) + 1e-300
            if abs(net) > 1e-12 * scale:
                raise ValueError(f"boundaries: net inflow {net!r} m²/s with no Outflow side; an incompressible "
                                 "flow needs the inflow balanced or an Outflow side")
        self._poisson = PoissonSolver((nx, ny), h, kinds)

        self._up = np.zeros((nx + 3, ny + 2))
        self._vp = np.zeros((nx + 2, ny + 3))
        self._us = np.zeros_like(self._up)
        self._vs = np.zeros_like(self._vp)
        # Heun's intermediate stage (limited scheme) and the far-upwind stencil indices
        self._u1 = np.zeros_like(self._up)
        self._v1 = np.zeros_like(self._vp)
        self._far = (_far_indices(nx + 3, nx, self._px), _far_indices(ny + 2, ny, self._py),
                     _far_indices(nx + 2, nx, self._px), _far_indices(ny + 3, ny, self._py))
        self._rhs = np.zeros((nx, ny))
        self._pp = np.zeros((nx + 2, ny + 2))  # padded pressure, Pa
        self.time = 0.0
        self._last_dt = None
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
        h = g.spacing
        open_x = float((1.0 - chi).sum(axis=1).min()) * h  # open width of the most blocked column
        open_y = float((1.0 - chi).sum(axis=0).min()) * h
        lx, ly = g.lengths
        self._column_blockage = (ly / max(open_x, 1e-3 * h), lx / max(open_y, 1e-3 * h))
        self._cut_blockage = None
        if old is not None:
            self._refill_pressure(old, chi)
        # face solid fraction: mean of the two cells (one cell at a non-periodic boundary face)
        cu = np.empty((nx + 1, ny))
        cu[1:-1] = 0.5 * (chi[:-1] + chi[1:])
        if self._px:
            cu[0] = cu[-1] = 0.5 * (chi[-1] + chi[0])
        else:
            cu[0], cu[-1] = chi[0], chi[-1]
        cv = np.empty((nx, ny + 1))
        cv[:, 1:-1] = 0.5 * (chi[:, :-1] + chi[:, 1:])
        if self._py:
            cv[:, 0] = cv[:, -1] = 0.5 * (chi[:, -1] + chi[:, 0])
        else:
            cv[:, 0], cv[:, -1] = chi[:, 0], chi[:, -1]
        # only faces the solver computes (not prescribed boundary faces, not the duplicate periodic face)
        iu_hi = nx - 1 if self._px else self._ihi
        jv_hi = ny - 1 if self._py else self._jhi
        mu = np.zeros_like(cu, dtype=bool)
        mu[self._ilo:iu_hi + 1] = cu[self._ilo:iu_hi + 1] > 0
        mv = np.zeros_like(cv, dtype=bool)
        mv[:, self._jlo:jv_hi + 1] = cv[:, self._jlo:jv_hi + 1] > 0
        self._fi_u, self._fj_u = (a.astype(np.int64) for a in np.nonzero(mu))
        self._fi_v, self._fj_v = (a.astype(np.int64) for a in np.nonzero(mv))
        self._chi_u = cu[mu].copy()
        self._chi_v = cv[mv].copy()
        self._force_u = np.zeros(self._fi_u.shape[0])
        self._force_v = np.zeros(self._fi_v.shape[0])

    #: a pressure above this many ρ U² (U the speed scale) in a cell a body is leaving is a stale penalty
    #: pressure (see :meth:`_refill_pressure`)
    PENALTY_PRESSURE_FACTOR = 100.0

    def _refill_pressure(self, old: np.ndarray, new: np.ndarray, sweeps: int = 50) -> None:
        """Give cells that the solid has left (χ > 0 before, 0 now), and every mostly fluid cell (χ < 0.5)
        that holds a penalty pressure above ``PENALTY_PRESSURE_FACTOR`` ρU², the pressure of their
        fluid neighbours.

        Inside a penalised body the incremental pressure is whatever balances the Brinkman term
        (against an inflow: ~1e4 Pa, a thousand times ρU²); left in a cell that turns fluid, its
        gradient would kick the next step by hundreds of m/s. Each sweep assigns to every vacated
        cell the mean of its already-valid 4-neighbours (fluid before, or filled), so the field is
        continued smoothly from the fluid side.
        """
        p = self.pressure  # view of the padded array's interior
        vacated = (old > 0.0) & (new == 0.0)
        # cells the solid has mostly (not wholly) left that still hold a penalty pressure: far above any
        # dynamic pressure of the flow (a body pressed against the inflow holds ~1e5 Pa; ρU² ~ 35 Pa)
        bound = self.PENALTY_PRESSURE_FACTOR * self.density * max(self._column_speed_scale(), 1.0) ** 2
        # (also fluid pockets the bodies trapped against the inflow: same pressure, same kick once opened)
        stale = (new < 0.5) & (np.abs(p) > bound)
        vacated |= stale
        if not vacated.any():
            return
        valid = (old == 0.0) & ~vacated & (np.abs(p) <= bound)
        _refill_sweeps(p, valid, vacated.copy(), int(sweeps))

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
        nx, ny = g.shape
        u = self.u
        v = self.v
        if velocity is None:
            ux = 0.0
            vy = 0.0
            if self._codes[0] == _INFLOW:
                ux = float(self._profiles["west"].mean())
            elif self._codes[1] == _INFLOW:
                ux = -float(self._profiles["east"].mean())
            if self._codes[2] == _INFLOW:
                vy = float(self._profiles["south"].mean())
            elif self._codes[3] == _INFLOW:
                vy = -float(self._profiles["north"].mean())
            u[...] = ux
            v[...] = vy
        elif callable(velocity):
            xu, yu = np.meshgrid(g.x_faces, g.y_centres, indexing="ij")
            xv, yv = np.meshgrid(g.x_centres, g.y_faces, indexing="ij")
            u[...] = np.asarray(velocity(xu, yu)[0], dtype=float)
            v[...] = np.asarray(velocity(xv, yv)[1], dtype=float)
        else:
            uu, vv = (np.asarray(a, dtype=float) for a in velocity)
            if uu.shape != u.shape or vv.shape != v.shape:
                raise ValueError(f"velocity must be face arrays of shapes {u.shape} and {v.shape}; "
                                 f"got {uu.shape} and {vv.shape}")
            u[...] = uu
            v[...] = vv
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
            raise ValueError("velocity must be finite")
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

    #: A wind faster than this many times its speed scale (:meth:`speed_bound`) has left its physical
    #: bounds. Measured here: flow round obstacles reaches ~3x the inflow in the gaps of a scattered
    #: colony at Δ = 0.5 m and a steady ~11x in the partly solid cells of a 10 000-bird colony on a 1 m
    #: grid (tests/stress n10000); the blow-ups this check exists for reached 30-100x (150-500 m/s at
    #: U = 5 m/s) and an unstable step grows without limit.
    SPEED_BOUND_FACTOR = 20.0

    @property
    def _blockage(self) -> tuple[float, float]:
        """(side length / narrowest open cross-section) across x and across y, each ≥ 1 without obstacles.

        The cross-section is the least open width (Δ per cell with χ = 0: every face of a cell with
        χ > 0 is penalised, and at the default η a penalised face is closed to the flow) over the
        8-connected paths of cells from one side to the opposite one (:func:`_narrowest_open_path`),
        not only the straight grid columns: a wall of bodies slanting across the channel forces the
        inflow through its gaps as a straight one does. With a periodic axis the path need not close
        on itself across the seam: a narrower (never wider) width than the narrowest closed loop.
        Computed for the mask's first :meth:`speed_bound` after :meth:`set_solid`, then kept."""
        if self._cut_blockage is None:
            g = self.grid
            h = g.spacing
            lx, ly = g.lengths
            open_width = np.where(self._chi == 0.0, h, 0.0)
            open_x = float(_narrowest_open_path(open_width))  # south to north: crossed by the west-east flow
            open_y = float(_narrowest_open_path(np.ascontiguousarray(open_width.T)))
            self._cut_blockage = (ly / max(open_x, 1e-3 * h), lx / max(open_y, 1e-3 * h))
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
        key = (self._initial_speed, self._blockage, self.body_force, self.viscosity, *self._profile_max.values())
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
               *self._profile_max.values())
        if key != self._column_cache[0]:
            self._column_cache = (key, self._speed_bound(self._column_blockage))
        return self._column_cache[1] / self.SPEED_BOUND_FACTOR

    def _speed_bound(self, blockage: tuple[float, float]) -> float:
        pr = self._profile_max
        bx, by = blockage
        scale = max(self._initial_speed, float(np.abs(self._wall_speed).max()),
                    max(pr["west"], pr["east"]) * bx, max(pr["south"], pr["north"]) * by)
        f = float(np.hypot(*self.body_force))
        if f > 0:
            length = max(self.grid.lengths)
            scale = max(scale, math.sqrt(f * length),
                        f * length * length / (8.0 * self.viscosity) if self.viscosity > 0 else math.inf)
        return self.SPEED_BOUND_FACTOR * scale if scale > 0 else math.inf

    def set_inflow(self, side: str, profile) -> None:
        """Change the normal speed of an ``Inflow`` side between steps (a gust, a turning wind).

        :param side: ``"west"``, ``"east"``, ``"south"`` or ``"north"``; must be an ``Inflow``.
        :param profile: speed into the domain, m/s: a finite number, a callable of the coordinate
            along the side (as :class:`~huddle_env.boundaries.Inflow`), or an array of one value per
            boundary face along the side.

        The inflow temperature is kept. With no ``Outflow`` side the net inflow must stay zero.
        """
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}; got {side!r}")
        old = self.boundaries[side]
        if not isinstance(old, Inflow):
            raise ValueError(f"side {side!r} is a {type(old).__name__}, not an Inflow; only an Inflow's speed can be set")
        g = self.grid
        along = g.y_centres if side in ("west", "east") else g.x_centres
        if isinstance(profile, np.ndarray) and profile.ndim > 0:
            speed = np.asarray(profile, dtype=float)
            if speed.shape != along.shape:
                raise ValueError(f"profile for {side!r} must have shape {along.shape} (one speed per face); "
                                 f"got {speed.shape}")
            if not np.all(np.isfinite(speed)):
                raise ValueError(f"profile for {side!r} must be finite (m/s)")
            new = Inflow(lambda s, _v=speed.copy(): _v, temperature=old.temperature)
        else:
            new = Inflow(profile, temperature=old.temperature)  # validates a number or a callable
            speed = new.speed(along)
        if _OUTFLOW not in self._codes:
            others = sum(float(p.sum()) for s2, p in self._profiles.items() if s2 != side)
            h = g.spacing
            net = h * (others + float(speed.sum()))
            if abs(net) > 1e-12 * (h * (abs(others) + float(np.abs(speed).sum())) + 1e-300):
                raise ValueError(f"set_inflow({side!r}): net inflow {net!r} m²/s with no Outflow side")
        self._profiles[side] = np.array(speed, dtype=float)
        self._profile_max[side] = float(np.abs(speed).max()) if speed.size else 0.0
        self.boundaries = {**self.boundaries, side: new}
        # every buffer: the step's work arrays carry the prescribed faces into the projection
        for up, vp in ((self._up, self._vp), (self._us, self._vs), (self._u1, self._v1)):
            self._apply_boundaries(up, vp)

    def _apply_boundaries(self, up, vp):
        p = self._profiles
        _fill_ghosts(up, vp, self._codes, self._wall_speed, p["west"], p["east"], p["south"], p["north"])

    # ----------------------------------------------------------------- stepping

    def stable_time_step(self) -> float:
        """Largest stable step, s: ``cfl`` × the monotonicity bound of the advection scheme (module docstring).

        Uses the current max |u|, |v| (and the prescribed boundary speeds); the
        implicit penalisation adds no limit.
        """
        h = self.grid.spacing
        nu = self.viscosity
        wall = self._wall_max
        umax = max(self._umax, wall)
        vmax = max(self._vmax, wall)
        if self.advection == "hybrid":
            d = max(nu, 0.5 * umax * h) + max(nu, 0.5 * vmax * h)
            limit = np.inf if d == 0 else h * h / (2.0 * d)
        else:
            rate = 2.0 * (umax + vmax) / h + 4.0 * nu / (h * h)
            limit = np.inf if rate == 0 else 1.0 / rate
        if self.body_force != (0.0, 0.0):
            f = np.hypot(*self.body_force)
            if f > 0:
                limit = min(limit, np.sqrt(2.0 * h / f))
        return self.cfl * limit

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
        if self.advection == "hybrid":  # everything up to the first Poisson solve in one compiled call
            p = self._profiles
            _hybrid_to_rhs(self._up, self._vp, self._pp, self._us, self._vs, not self.incremental_pressure,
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
            _predictor_limited(self._up, self._vp, self._pp, self._u1, self._v1, *args, *self._far, base,
                               0.0, 1.0, *lim)
            _sync_periodic(self._u1, self._v1, self._px, self._py)
            _penalise(self._u1, self._v1, self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v,
                      self._chi_v, dt / self.penalty_time, 0.5 * self.density / dt, self._force_u, self._force_v)
            self._apply_boundaries(self._u1, self._v1)
            _predictor_limited(self._u1, self._v1, self._pp, self._us, self._vs, *args, *self._far, base,
                               0.5, 0.5, *lim)
            _sync_periodic(self._us, self._vs, self._px, self._py)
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
        for m in range(passes):
            if not (prepared and m == 0):
                if penalise:
                    _penalise_divergence(up, vp, self._fi_u, self._fj_u, self._chi_u, self._fi_v, self._fj_v,
                                         self._chi_v, dt / self.penalty_time, self.density / dt, self._force_u,
                                         self._force_v, self._px, self._py, h, self._rhs)
                else:
                    _divergence(up, vp, h, self._rhs)
            phi = self._poisson.solve(self._rhs)
            self._umax, self._vmax, probe = _finish_pass(up, vp, phi, h, self._ilo, self._ihi, self._jlo, self._jhi,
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
            h = self.grid.spacing
            for name, arr, stag in (("wind u", self.u, (0.0, 0.5)), ("wind v", self.v, (0.5, 0.0))):
                k = np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape)
                if abs(arr[k]) > bound:
                    pos = ((k[0] + stag[0]) * h, (k[1] + stag[1]) * h)
                    raise NumericalInstabilityError(
                        name, time, index=k, position=pos, value=float(arr[k]),
                        hint=f"|{name[-1]}| exceeds the physical bound {bound:.4g} m/s "
                             f"({self.SPEED_BOUND_FACTOR:g} x the speed scale; see WindSolver.speed_bound); "
                             "the step is past the scheme's stability limit")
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
        _divergence(self._up, self._vp, self.grid.spacing, out)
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
        _sample_faces(self._up, self._vp, self.grid.spacing, np.ascontiguousarray(pts[:, 0]),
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
        nx, ny = self.grid.shape
        fu = np.zeros((nx + 1, ny))
        fu[self._fi_u, self._fj_u] = self._force_u
        fv = np.zeros((nx, ny + 1))
        fv[self._fi_v, self._fj_v] = self._force_v
        out = np.empty((nx, ny, 2))
        out[..., 0] = 0.5 * (fu[:-1] + fu[1:])
        out[..., 1] = 0.5 * (fv[:, :-1] + fv[:, 1:])
        if self._px:
            out[-1, :, 0] += 0.5 * fu[0]
        else:
            out[0, :, 0] += 0.5 * fu[0]
            out[-1, :, 0] += 0.5 * fu[-1]
        if self._py:
            out[:, -1, 1] += 0.5 * fv[:, 0]
        else:
            out[:, 0, 1] += 0.5 * fv[:, 0]
            out[:, -1, 1] += 0.5 * fv[:, -1]
        return out

    def solid_force(self) -> np.ndarray:
        """Total force of the wind on the solid, (2,), N per metre of height (last step)."""
        a = self.grid.cell_area
        return np.array([self._force_u.sum() * a, self._force_v.sum() * a])
