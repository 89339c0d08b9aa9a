"""The implicit scheme: backward-Euler donor-cell coefficients and the Gauss–Seidel solve."""

from __future__ import annotations

import numba as nb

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
def implicit_coefficients(u, v, kappa, dx, dt, decay, bcs, th_bc, diag, aw, ae, as_, an, rhs_bc):
    """Matrix of the backward-Euler donor-cell step in θ = T − T_a (5-point, an M-matrix).

    Row (i, j): ``d θ_ij + aw θ_W + ae θ_E + as θ_S + an θ_N = θ_old + Δt S + rhs_bc``; ``diag`` holds
    1/d (the Gauss–Seidel sweeps multiply by it: a multiplication, not a division, on their critical path),
    from ``θ/decay + Δt/Δ · div F(θ) = θ_old + Δt S`` with the donor-cell + diffusion
    face fluxes of :func:`face_fluxes` (limiter 0) and the same boundary treatment.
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
def gs_solve(th, rhs, diag, aw, ae, as_, an, per_x, per_y, tol, max_rounds):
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
