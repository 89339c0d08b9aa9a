"""The explicit schemes: limited and upwind face fluxes, their combination (SSP-RK2, Lax–Wendroff-type), the outflow through the boundary, and the step limits."""

from __future__ import annotations

import math

import numba as nb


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
def face_fluxes(T, u, v, ambient, kappa, dx, limiter, lw, bcs, t_bcs, fx, fy):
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
def boundary_outflow(fx, fy, per_x, per_y):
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
def combine(T0, T1, fx, fy, source, source_factor, dt, dx, w0, w1, decay, ambient, out):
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
def advective_rate(u, v, upwind):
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


@nb.njit(cache=True, error_model="numpy")
def lw_time_limit(u, v, dx, diffusion_rate):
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
