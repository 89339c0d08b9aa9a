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
   transform solver of :mod:`huddle_env.flow.pressure` (divergence at round-off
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

Boundary specs (:mod:`huddle_env.flow.boundaries`), per side:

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

from huddle_env.flow.boundaries import Inflow, Outflow, Periodic, Wall
from huddle_env.flow.wind.parameters import (
    ADVECTION_SCHEMES,
    DEFAULT_ADVECTION,
    DEFAULT_CFL,
    DEFAULT_LIMITER,
    DEFAULT_PENALTY_TIME,
    DEFAULT_PROJECTION_ITERATIONS,
    LIMITERS,
)
from huddle_env.flow.wind.solver import WindSolver

__all__ = ["WindSolver", "Inflow", "Outflow", "Wall", "Periodic", "ADVECTION_SCHEMES", "LIMITERS",
           "DEFAULT_ADVECTION", "DEFAULT_LIMITER", "DEFAULT_PENALTY_TIME", "DEFAULT_CFL",
           "DEFAULT_PROJECTION_ITERATIONS"]
