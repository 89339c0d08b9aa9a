"""Air temperature of the layer the penguins stand in (docs/model.md, "Air temperature").

    ∂T/∂t + ∇·(u (T − T_a)) = κ_eff ∇²T + q / (ρ_air c_air H) − (T − T_a) / τ_v

solved by finite volumes on the cell centres of the MAC grid
(:mod:`huddle_env.flow.grid`), with the face velocities ``u`` (nx + 1, ny) and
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
the penalised flow is ~1e-4 m/s and the scheme is accurate there. Its
numerical diffusion against the explicit schemes is measured in
benchmarks/heat_advection.py, its effect on the 2-h outcome against the
finest grid in benchmarks/convergence_2h.py.

Heat budget (J, for the layer of height H): ``released`` = ∫ Σ q dA dt,
``stored_change`` = change of ρ c H Σ (T − T_a) dA, ``boundary_outflow`` =
net heat carried out through the sides (advective + diffusive),
``vertical_loss`` = heat given to the air above; ``residual`` = released −
stored_change − boundary_outflow − vertical_loss (round-off).
"""

from huddle_env.flow.heat.codes import ADVECTION_SCHEMES, DEFAULT_LIMITER, LIMITERS
from huddle_env.flow.heat.deposition import deposit_heat
from huddle_env.flow.heat.solver import HeatSolver

__all__ = ["HeatSolver", "deposit_heat", "ADVECTION_SCHEMES", "LIMITERS", "DEFAULT_LIMITER"]
