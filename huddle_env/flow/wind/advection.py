"""The momentum predictors: the hybrid (central / donor-cell blend, forward Euler) and the limited (TVD MUSCL face values, Heun) schemes."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from huddle_env.numba_cache import FASTMATH, variant


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _flux(a, q_low, q_high, nu_over_h):
    """Advective flux a·q at a flux point (m²/s²): central, minus the donor-cell diffusion
    ``max(0, |a|Δ/2 − ν) (q_high − q_low)/Δ``, written with ν/Δ."""
    return a * 0.5 * (q_low + q_high) - max(0.0, 0.5 * abs(a) - nu_over_h) * (q_high - q_low)


def _predictor_py(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi):
    """Explicit advection + diffusion + body force: padded (up, vp) -> padded (us, vs) on the unknown faces.

    Flux form, one fused loop per component; the columns I are independent (``prange``: a loop in the
    serial kernel, split between threads in :data:`predictor_parallel`). (Computing each flux once with
    row buffers was measured slower: the fused loop vectorises better.)
    """
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    inv_h = 1.0 / h
    k = nu * inv_h * inv_h
    nu = nu * inv_h  # _flux takes ν/Δ
    g = dt * inv_h / rho  # pressure gradient factor (incremental projection: the last step's p)
    for I in prange(ilo + 1, ihi + 2):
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
    for I in prange(1, nx + 1):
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


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _half_slope(du, dd, c_up, c_down):
    """½ ψ(r)·dd, branch-free: half the limited slope from the upwind difference ``du`` and the downwind one
    ``dd`` (r = du/dd), ψ = max(0, min(2r, 2 (c_up r + c_down), 2)). Koren: (c_up, c_down) = (1/6, 1/3),
    ψ = max(0, min(2r, (2 + r)/3, 2)), the κ = 1/3 face value q + (du + 2 dd)/6 where smooth;
    MC: (1/4, 1/4), ψ = max(0, min(2r, (1 + r)/2, 2)). Opposite signs (an extremum) give 0."""
    s = np.copysign(1.0, dd)
    return s * max(0.0, min(s * du, s * (c_up * du + c_down * dd), s * dd))


@njit(cache=True, inline="always", fastmath=FASTMATH)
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


@njit(cache=True, inline="always", fastmath=FASTMATH)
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


@njit(cache=True, inline="always", fastmath=FASTMATH)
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


# fastmath (numba_cache.FASTMATH) is safe for the instability check: NaN/inf still propagate through the
# arithmetic into the probe sum, which is tested in Python. ``predictor_parallel``: the same source with its
# columns split between threads (huddle_env.threads; the same arithmetic per face, so the same result bit for
# bit: tests/test_threads.py); below huddle_env.threads.PARALLEL_MIN_CELLS the serial kernel runs.
predictor = njit(cache=True, fastmath=FASTMATH)(_predictor_py)
predictor_parallel = njit(cache=True, fastmath=FASTMATH, parallel=True)(variant(_predictor_py, "parallel"))


predictor_limited = njit(cache=True, fastmath=FASTMATH)(_predictor_limited_py)
