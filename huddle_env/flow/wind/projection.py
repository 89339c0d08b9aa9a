"""Penalisation and projection: the implicit Brinkman step, the divergence, the pressure-increment correction, the pressure refill under moved bodies, and the fused passes around the Poisson solve."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from huddle_env.flow.fringe import relax_faces, relax_rows
from huddle_env.flow.wind.advection import predictor, predictor_parallel
from huddle_env.flow.wind.ghosts import OUTFLOW, PERIODIC, fill_ghosts, sync_periodic
from huddle_env.numba_cache import FASTMATH, variant


def _add_pressure_py(pp, phi, scale, codes):
    """pp[1:-1, 1:-1] += scale * phi, then the ghost cells of the padded pressure (Neumann: copy,
    Dirichlet at an outflow face: negate, periodic: wrap)."""
    nx, ny = phi.shape
    for i in prange(nx):
        for j in range(ny):
            pp[i + 1, j + 1] += scale * phi[i, j]
    cw, ce, cs, cn = codes[0], codes[1], codes[2], codes[3]
    for J in range(1, ny + 1):
        pp[0, J] = pp[nx, J] if cw == PERIODIC else (-pp[1, J] if cw == OUTFLOW else pp[1, J])
        pp[nx + 1, J] = pp[1, J] if ce == PERIODIC else (-pp[nx, J] if ce == OUTFLOW else pp[nx, J])
    for I in range(0, nx + 2):
        pp[I, 0] = pp[I, ny] if cs == PERIODIC else (-pp[I, 1] if cs == OUTFLOW else pp[I, 1])
        pp[I, ny + 1] = pp[I, 1] if cn == PERIODIC else (-pp[I, ny] if cn == OUTFLOW else pp[I, ny])


_add_pressure = njit(cache=True)(_add_pressure_py)
_add_pressure_parallel = njit(cache=True, parallel=True)(variant(_add_pressure_py, "parallel"))


@njit(cache=True)
def penalise(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v):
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
    for i in prange(nx):
        for j in range(ny):
            out[i, j] = (up[i + 2, j + 1] - up[i + 1, j + 1] + vp[i + 1, j + 2] - vp[i + 1, j + 1]) * inv_h


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _correct_edges(up, vp, phi, inv_h, ilo, ihi, jlo, jhi, cw, cs, umax, vmax, total):  # pragma: no cover - numba
    """The boundary part of :func:`_correct`: the faces on the domain's edges corrected, then counted into
    the extremes and the probe."""
    nx, ny = phi.shape
    if ilo == 0:  # west face: periodic or Dirichlet (outflow) ghost
        for j in range(ny):
            lo = phi[nx - 1, j] if cw == PERIODIC else -phi[0, j]
            up[1, j + 1] -= (phi[0, j] - lo) * inv_h
    if ihi == nx:  # east outflow face: ghost −φ
        for j in range(ny):
            up[nx + 1, j + 1] += 2.0 * phi[nx - 1, j] * inv_h
    if jlo == 0:
        for i in range(nx):
            lo = phi[i, ny - 1] if cs == PERIODIC else -phi[i, 0]
            vp[i + 1, 1] -= (phi[i, 0] - lo) * inv_h
    if jhi == ny:
        for i in range(nx):
            vp[i + 1, ny + 1] += 2.0 * phi[i, ny - 1] * inv_h
    # boundary faces (prescribed or corrected above); a periodic axis has one boundary face (the last is the
    # first, synchronised after this kernel)
    i_last = 1 if cw == PERIODIC else nx + 1
    for j in range(ny):
        for I in (1, i_last):
            x = up[I, j + 1]
            total += x
            umax = max(umax, abs(x))
    j_last = 1 if cs == PERIODIC else ny + 1
    for i in range(nx):
        for J in (1, j_last):
            x = vp[i + 1, J]
            total += x
            vmax = max(vmax, abs(x))
    return umax, vmax, total


def _correct_py(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn):
    """u <- u − ∇φ on the unknown faces (ghost φ by the pressure conditions of the module docstring).

    Returns (max |u|, max |v|, sum of u and v): the new extremes for
    :meth:`WindSolver.stable_time_step` and a finiteness probe (NaN/inf
    propagate into the sum), gathered in the same pass: per column (the columns
    are independent: ``prange``, split between threads in :data:`_correct_parallel`),
    then over the columns (a maximum is exact in any order); the edges after
    (:func:`_correct_edges`).
    """
    nx, ny = phi.shape
    inv_h = 1.0 / h
    col_u = np.zeros(nx)
    col_v = np.zeros(nx)
    col_t = np.zeros(nx)
    for i in prange(nx):
        m = 0.0
        t = 0.0
        if i > 0:
            r = up[i + 1]
            p = phi[i]
            q = phi[i - 1]
            for j in range(ny):
                x = r[j + 1] - (p[j] - q[j]) * inv_h
                r[j + 1] = x
                t += x
                m = max(m, abs(x))
        col_u[i] = m
        m = 0.0
        r = vp[i + 1]
        p = phi[i]
        for j in range(1, ny):
            x = r[j + 1] - (p[j] - p[j - 1]) * inv_h
            r[j + 1] = x
            t += x
            m = max(m, abs(x))
        col_v[i] = m
        col_t[i] = t
    return _correct_edges(up, vp, phi, inv_h, ilo, ihi, jlo, jhi, cw, cs, col_u.max(), col_v.max(), col_t.sum())


@njit(cache=True)
def refill_sweeps(p, valid, todo, sweeps):  # pragma: no cover - numba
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


divergence = njit(cache=True, fastmath=FASTMATH)(_divergence_py)
divergence_parallel = njit(cache=True, fastmath=FASTMATH, parallel=True)(variant(_divergence_py, "parallel"))


_correct = njit(cache=True, fastmath=FASTMATH)(_correct_py)
_correct_parallel = njit(cache=True, fastmath=FASTMATH, parallel=True)(variant(_correct_py, "parallel"))


# The step's kernels fused around the pressure solve (the only part left to scipy): on a small grid
# the Python between a dozen compiled calls cost as much as their arithmetic (80 x 40 cells: 355 us a
# step, of which ~180 us kernels). Each fused kernel calls the same kernels in the same order: the
# arithmetic, and so the trajectory, is unchanged bit for bit (tests/test_wind.py).
def _penalise_divergence_py(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                            px, py, h, rhs):  # pragma: no cover - numba
    """One projection pass up to the Poisson right-hand side: penalise, synchronise, divergence."""
    penalise(up, vp, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v)
    sync_periodic(up, vp, px, py)
    divergence(up, vp, h, rhs)


penalise_divergence = njit(cache=True)(_penalise_divergence_py)


def _hybrid_to_rhs_py(up, vp, pp, us, vs, zero_pressure, codes, wall_speed, prof_w, prof_e, prof_s, prof_n,
                      dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi, px, py,
                      fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                      rhs):  # pragma: no cover - numba
    """A hybrid-scheme step up to its first Poisson solve: ghosts, predictor into (us, vs), then the
    first pass's penalisation and divergence (what ``WindSolver._step`` did call by call)."""
    if zero_pressure:
        pp[:, :] = 0.0
    fill_ghosts(up, vp, codes, wall_speed, prof_w, prof_e, prof_s, prof_n)
    force_u[:] = 0.0
    force_v[:] = 0.0
    predictor(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi)
    sync_periodic(us, vs, px, py)
    penalise_divergence(us, vs, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                         px, py, h, rhs)


hybrid_to_rhs = njit(cache=True)(_hybrid_to_rhs_py)


def _finish_pass_py(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn, px, py, pp, scale, codes):  # pragma: no cover
    """The rest of a projection pass: correct by ∇φ, synchronise, add the pressure; returns
    (max |u|, max |v|, finiteness probe) as :func:`_correct`."""
    umax, vmax, probe = _correct(up, vp, phi, h, ilo, ihi, jlo, jhi, cw, ce, cs, cn)
    sync_periodic(up, vp, px, py)
    _add_pressure(pp, phi, scale, codes)
    return umax, vmax, probe


finish_pass = njit(cache=True)(_finish_pass_py)


def _hybrid_fringe_to_rhs_py(up, vp, pp, us, vs, zero_pressure, codes, wall_speed, prof_w, prof_e, prof_s, prof_n,
                             dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi, px, py,
                             fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                             rate_u, rate_v, rate_uy, rate_vy, target_u, target_v, rhs):  # pragma: no cover - numba
    """:func:`hybrid_to_rhs` with the implicit fringe step (huddle_env.flow.fringe) between the predictor and
    the penalisation: open ice only (the box's step is :func:`hybrid_to_rhs`, unchanged)."""
    if zero_pressure:
        pp[:, :] = 0.0
    fill_ghosts(up, vp, codes, wall_speed, prof_w, prof_e, prof_s, prof_n)
    force_u[:] = 0.0
    force_v[:] = 0.0
    predictor(up, vp, pp, us, vs, dt, nu, h, fx, fy, rho, ilo, ihi, jlo, jhi)
    sync_periodic(us, vs, px, py)
    relax_faces(us, vs, rate_u, rate_v, dt, target_u, target_v)
    relax_rows(us, vs, rate_uy, rate_vy, dt, target_u, target_v)  # the band across y (empty rates: none)
    sync_periodic(us, vs, px, py)
    penalise_divergence(us, vs, fi_u, fj_u, chi_u, fi_v, fj_v, chi_v, factor, rho_over_dt, force_u, force_v,
                         px, py, h, rhs)


hybrid_fringe_to_rhs = njit(cache=True)(_hybrid_fringe_to_rhs_py)


# The threaded step (huddle_env.threads: grids of at least PARALLEL_MIN_CELLS cells, more than one thread): the
# fused kernels above, each the same source calling the threaded predictor, divergence and correction (their
# column loops split between threads) in the same order. The same on any thread count above one; the threaded
# leaf kernels round apart from the serial ones in the last bits (tests/test_threads.py).
penalise_divergence_parallel = njit(cache=True)(variant(_penalise_divergence_py, "parallel",
                                                        divergence=divergence_parallel))
_THREADED = {"predictor": predictor_parallel, "penalise_divergence": penalise_divergence_parallel}
hybrid_to_rhs_parallel = njit(cache=True)(variant(_hybrid_to_rhs_py, "parallel", **_THREADED))
hybrid_fringe_to_rhs_parallel = njit(cache=True)(variant(_hybrid_fringe_to_rhs_py, "parallel", **_THREADED))
finish_pass_parallel = njit(cache=True)(variant(_finish_pass_py, "parallel", _correct=_correct_parallel,
                                                _add_pressure=_add_pressure_parallel))
