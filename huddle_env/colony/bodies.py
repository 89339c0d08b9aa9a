"""The penguins' bodies: contact force, semi-implicit step, hard core, walls, in one compiled call.

:class:`BodyIntegrator` runs the ``n_sub`` body sub-steps of one coupling step
of :meth:`huddle_env.sim.simulation.Simulation.step` in one numba call. Per
sub-step of h = dt / n_sub, s::

    pairs   Verlet list within contact_distance + skin (rebuilt once a bird has
            moved more than skin/2 since the build; skin = 0: a search every sub-step)
    a       = a_drive + Σ_j k (d_c − max(r_ij, d_hc)) e_ij   soft contact, pairs with 0 < r_ij < d_c
    v*      = (v + h a) / (1 + h/τ)                         velocity relaxation, implicit
    v*     <- v* · min(1, v_max/|v*|)                        walking-speed cap
    x*      = clip(x + h v*, walls)                          move (symplectic Euler)
    x'      = hard-core projection of x* (sph.project_pairs, walls as a constraint)
    v'      = (x' − x)/h, capped again                       velocity of the realised move
    walked += |x' − x|

(the model's body law: docs/model.md, section "Bodies"). The relaxation makes penguins stop
within a few τ when nothing drives them and gives a terminal speed a·τ; taking v' from the
corrected positions removes the velocity a bird pressed against its neighbours cannot realise.
The results are bit-for-bit those of the same loop written with numpy (same operations in the
same order: the contact forces are summed per bird in sorted pair order as ``np.bincount`` does,
the hard core is the same ``sph.project_pairs``, the neighbour search returns exactly the pair
set of :func:`sph.neighbour_pairs`), which tests/reference_bodies.py keeps as the reference
(tests/test_bodies.py).

Units: positions m, velocities m/s, accelerations m/s², times s, distances m.
Pair lists are two int64 arrays ``(i, j)`` with ``i < j``, sorted by (i, j).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from huddle_env.colony import (
    sph,  # _advance inlines sph's kernels: huddle_env.numba_cache recompiles it when they change
)
from huddle_env.validation import as_positions as _as_positions
from huddle_env.validation import non_negative as _non_negative
from huddle_env.validation import positive as _positive

_CELL_MARGIN = 1e-6
"""Relative margin of the cell size over the search radius (dimensionless): a pair that passes the
strict test dx² + dy² < radius² is in the same or in adjacent cells despite the round-off of the cell index."""


# --------------------------------------------------------------------------- neighbour search
@njit(cache=True)
def _neighbour_pairs(x, radius):  # pragma: no cover - numba
    """All pairs with dx² + dy² < radius² (dx = x_i - x_j), i < j, sorted by (i, j): a cell list.

    Same pair set as :func:`sph.neighbour_pairs` (which proposes candidates with a k-d tree and
    applies the same strict test). Cells of side >= radius·(1 + 1e-6), at most 16N + 256 of them
    (larger cells for sparse or far-flung points); a point's candidates are the points of higher
    index in its own and the 8 surrounding cells, sorted before the test.

    :param x: (N, 2) float64 positions, m (finite).
    :param radius: search radius, m (> 0).
    :return: ``(i, j)``, two int64 arrays.
    """
    n = x.shape[0]
    if n < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    r2 = radius * radius
    x_lo = x[0, 0]
    x_hi = x[0, 0]
    y_lo = x[0, 1]
    y_hi = x[0, 1]
    for p in range(1, n):
        x_lo = min(x_lo, x[p, 0])
        x_hi = max(x_hi, x[p, 0])
        y_lo = min(y_lo, x[p, 1])
        y_hi = max(y_hi, x[p, 1])
    span_x = x_hi - x_lo
    span_y = y_hi - y_lo
    max_cells = 16.0 * n + 256.0
    cell = radius * (1.0 + _CELL_MARGIN)
    # grow the cells until there are few enough (ends at inf = one cell if the spans overflow)
    while (span_x / cell + 1.0) * (span_y / cell + 1.0) > max_cells:
        cell *= 2.0
    nx = 1
    ny = 1
    if span_x / cell < max_cells:
        nx = int(span_x / cell) + 1
    if span_y / cell < max_cells:
        ny = int(span_y / cell) + 1
    cx = np.empty(n, dtype=np.int64)
    cy = np.empty(n, dtype=np.int64)
    for p in range(n):
        qx = (x[p, 0] - x_lo) / cell
        qy = (x[p, 1] - y_lo) / cell
        cx[p] = int(qx) if qx < nx else nx - 1  # (also catches NaN from an infinite cell)
        cy[p] = int(qy) if qy < ny else ny - 1
    # counting sort into cells, ascending index within a cell
    n_cells = nx * ny
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for p in range(n):
        start[cy[p] * nx + cx[p] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, dtype=np.int64)
    for p in range(n):
        c = cy[p] * nx + cx[p]
        members[fill[c]] = p
        fill[c] += 1
    out_i = np.empty(8 * n, dtype=np.int64)
    out_j = np.empty(8 * n, dtype=np.int64)
    n_out = 0
    cand = np.empty(n, dtype=np.int64)
    for i in range(n):
        n_cand = 0
        for gy in range(max(cy[i] - 1, 0), min(cy[i] + 2, ny)):
            for gx in range(max(cx[i] - 1, 0), min(cx[i] + 2, nx)):
                c = gy * nx + gx
                for m in range(start[c], start[c + 1]):
                    j = members[m]
                    if j > i:
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        if dx * dx + dy * dy < r2:
                            cand[n_cand] = j
                            n_cand += 1
        if n_cand == 0:
            continue
        for m in range(1, n_cand):  # insertion sort: the few candidates of one point
            c = cand[m]
            q = m - 1
            while q >= 0 and cand[q] > c:
                cand[q + 1] = cand[q]
                q -= 1
            cand[q + 1] = c
        if n_out + n_cand > out_i.shape[0]:
            size = max(2 * out_i.shape[0], n_out + n_cand)
            grown_i = np.empty(size, dtype=np.int64)
            grown_j = np.empty(size, dtype=np.int64)
            grown_i[:n_out] = out_i[:n_out]
            grown_j[:n_out] = out_j[:n_out]
            out_i = grown_i
            out_j = grown_j
        for m in range(n_cand):
            out_i[n_out] = i
            out_j[n_out] = cand[m]
            n_out += 1
    return out_i[:n_out].copy(), out_j[:n_out].copy()


def clip_drive(drive: np.ndarray) -> np.ndarray:
    """The drive a bird walks with, from a requested (N, 2) drive in units of ``max_drive``: each component
    clipped to [−1, 1], then the vector to norm 1 (a new float64 array)."""
    arr = np.clip(np.asarray(drive, dtype=np.float64), -1.0, 1.0)
    norm = np.hypot(arr[:, 0], arr[:, 1])
    return arr / np.maximum(norm, 1.0)[:, None]


def neighbour_pairs(positions: ArrayLike, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs closer than ``radius`` (dx² + dy² < radius², i < j), sorted by (i, j): the compiled cell list.

    The pair set of :func:`sph.neighbour_pairs`, found without a k-d tree (the search used inside
    :meth:`BodyIntegrator.advance`).

    :param positions: (N, 2), m.
    :param radius: interaction radius, m (> 0).
    :return: ``(i, j)``, two int64 arrays of equal length.
    """
    x = np.ascontiguousarray(_as_positions("positions", positions), dtype=np.float64)
    radius = _positive("radius", radius, "m")
    return _neighbour_pairs(x, radius)


# --------------------------------------------------------------------------- one sub-step's pieces
@njit(cache=True)
def _cap_speed(v, max_speed):  # pragma: no cover - numba
    """In place: v_p <- v_p · (max_speed/|v_p|) where |v_p| > max_speed ."""
    for p in range(v.shape[0]):
        speed = math.hypot(v[p, 0], v[p, 1])
        if speed > max_speed:
            s = max_speed / speed
            v[p, 0] *= s
            v[p, 1] *= s


@njit(cache=True)
def _contact(x, acc_drive, pi, pj, d_hc, d_c, k, acc):  # pragma: no cover - numba
    """acc = acc_drive + soft contact acceleration over the pairs (pi, pj), m/s².

    Per pair with 0 < r < d_c: f = k (d_c - max(r, d_hc)) · (x_i - x_j)/r; the forces are summed per
    bird in pair order into a_i (pairs' first members) and a_j (second members), as ``np.bincount``
    does, and the contact term is a_i - a_j.
    """
    n = x.shape[0]
    fa = np.zeros((n, 2))
    fb = np.zeros((n, 2))
    for q in range(pi.shape[0]):
        i = pi[q]
        j = pj[q]
        dx = x[i, 0] - x[j, 0]
        dy = x[i, 1] - x[j, 1]
        r = math.hypot(dx, dy)
        if r < d_c and r > 0.0:
            ex = dx / r
            ey = dy / r
            mag = k * (d_c - (r if r >= d_hc else d_hc))
            fx = mag * ex
            fy = mag * ey
            fa[i, 0] += fx
            fa[i, 1] += fy
            fb[j, 0] += fx
            fb[j, 1] += fy
    for p in range(n):
        acc[p, 0] = acc_drive[p, 0] + (fa[p, 0] - fb[p, 0])
        acc[p, 1] = acc_drive[p, 1] + (fa[p, 1] - fb[p, 1])


@njit(cache=True)
def _max_abs_diff(a, b):  # pragma: no cover - numba
    """max |a - b| over all components (0 for no points), as ``np.max(np.abs(a - b), initial=0.0)``."""
    m = 0.0
    for p in range(a.shape[0]):
        for c in range(2):
            d = abs(a[p, c] - b[p, c])
            if d > m:
                m = d
    return m


@njit(cache=True)
def _resolve(x, d_hc, iterations, tol, box, use_list, nl_i, nl_j, nl_x, nl_radius):  # pragma: no cover
    """In place: the hard-core projection of sph.resolve_overlaps (x already clipped into ``box``).

    With ``use_list`` the Verlet list (nl_i, nl_j) built at nl_x with radius nl_radius is tried
    first (while no point is farther than (nl_radius - d_hc)/2 from nl_x); otherwise, and after
    every status-2 return of ``project_pairs``, a fresh search within 1.5 d_hc. The budget of
    ``iterations`` sweeps is shared by all searches.
    """
    skin = 0.5 * d_hc
    done = 0
    reuse = use_list and nl_radius > d_hc
    while done < iterations:
        if reuse:
            reuse = False
            shift = 0.5 * (nl_radius - d_hc)
            if _max_abs_diff(x, nl_x) > shift:
                continue  # moved too far since the list was built: search afresh
            pi = nl_i
            pj = nl_j
            x_ref = nl_x
        else:
            pi, pj = _neighbour_pairs(x, d_hc + skin)
            if pi.size == 0:
                break
            x_ref = x.copy()
            shift = 0.5 * skin
        sweeps, status, _residual = sph.project_pairs(x, x_ref, pi, pj, d_hc, iterations - done, tol, shift, box)
        done += sweeps
        if status != 2:
            break


@njit(cache=True)
def _advance(x0, v0, acc_drive, h, n_sub, d_hc, d_c, k, vmax, tau, box, skin, iterations, tol,
             has_list, nl_i, nl_j, nl_x, walked):  # pragma: no cover - numba
    """``n_sub`` body sub-steps of h, s, each bird's distance added to ``walked`` (N,) in place; returns
    (x, v, walked, has_list, nl_i, nl_j, nl_x, builds). Calls in sequence on the returned state make the
    same sub-steps as one call with their sum (:meth:`BodyIntegrator.advance_checked` chunks them)."""
    n = x0.shape[0]
    x = x0.copy()
    v = v0.copy()
    acc = np.empty((n, 2))
    v_new = np.empty((n, 2))
    x_new = np.empty((n, 2))
    builds = 0
    use_list = skin > 0.0
    nl_radius = d_c + skin
    relax = 1.0 + h / tau
    for _ in range(n_sub):
        # pairs for the contact force (Simulation._neighbour_list)
        if use_list:
            if (not has_list) or _max_abs_diff(x, nl_x) > 0.5 * skin:
                nl_i, nl_j = _neighbour_pairs(x, nl_radius)
                nl_x = x.copy()
                has_list = True
                builds += 1
            pi = nl_i
            pj = nl_j
        else:
            pi, pj = _neighbour_pairs(x, d_c)
        _contact(x, acc_drive, pi, pj, d_hc, d_c, k, acc)
        # relaxation, cap, move, clip into the walls, hard core, v from the move, cap
        for p in range(n):
            v_new[p, 0] = (v[p, 0] + h * acc[p, 0]) / relax
            v_new[p, 1] = (v[p, 1] + h * acc[p, 1]) / relax
        _cap_speed(v_new, vmax)
        for p in range(n):
            for c in range(2):
                xc = x[p, c] + h * v_new[p, c]
                lo = box[2 * c]
                hi = box[2 * c + 1]
                if xc < lo:
                    xc = lo
                elif xc > hi:
                    xc = hi
                x_new[p, c] = xc
        _resolve(x_new, d_hc, iterations, tol, box, use_list, nl_i, nl_j, nl_x, nl_radius)
        for p in range(n):
            dx = x_new[p, 0] - x[p, 0]
            dy = x_new[p, 1] - x[p, 1]
            v[p, 0] = dx / h
            v[p, 1] = dy / h
            walked[p] += math.hypot(dx, dy)
        _cap_speed(v, vmax)
        x, x_new = x_new, x
    return x, v, walked, has_list, nl_i, nl_j, nl_x, builds


class _DeferredInterrupt:
    """While a chunked advance runs: Ctrl-C (SIGINT) is recorded, not raised inside a compiled call (which
    would leave the call's result with an exception set), and raised as KeyboardInterrupt between chunks.
    Only where Python's own SIGINT handler is in place, in the main thread; elsewhere nothing changes."""

    def __enter__(self) -> list:
        self.pending: list = []
        self._saved = None
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._saved = signal.signal(signal.SIGINT, lambda signum, frame: self.pending.append(signum))
        return self.pending

    def __exit__(self, *exc) -> None:
        if self._saved is not None:
            signal.signal(signal.SIGINT, self._saved)


# --------------------------------------------------------------------------- public class
def _as_state(name: str, value: ArrayLike, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n, 2):
        raise ValueError(f"{name} must have shape ({n}, 2) like positions; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return np.ascontiguousarray(arr, dtype=np.float64)


class BodyIntegrator:
    """The body sub-steps of a coupling step, compiled: bit-for-bit the loop of ``Simulation.step``.

    Holds the Verlet neighbour list between calls (as ``Simulation._neighbour_list``), so one
    instance serves one crowd for a whole run. Its state is plain numpy arrays and numbers
    (picklable with the simulation's checkpoints).

    :param hard_core_distance: d_hc, m (> 0): the soft force's plateau and the projection's minimum distance.
    :param contact_distance: d_c > d_hc, m: range of the soft contact repulsion.
    :param stiffness: k, s⁻² (>= 0): contact acceleration per metre of compression.
    :param max_speed: walking-speed cap, m/s (> 0).
    :param damping_time: τ of dv/dt = a - v/τ, s (> 0, ``inf`` = no relaxation).
    :param bounds: (x_lo, x_hi, y_lo, y_hi), m: walls for the centres (lo <= hi; ±inf = no wall).
    :param skin: Verlet skin, m (>= 0; ``Scene.numerics.neighbour_skin``): the contact / overlap list
        (radius d_c + skin) is reused until a bird has moved more than skin/2 since its build;
        0 = a fresh search every sub-step.
    :param overlap_iterations: most projection sweeps per sub-step (integer >= 1); default 200.
    :param overlap_tolerance: largest overlap of the hard core left, m (>= 0); default 1e-4.

    Attributes: the parameters above (floats; ``bounds`` a tuple of 4 floats, ``overlap_iterations``
    an int), ``neighbour_builds`` (int, Verlet-list builds so far, counted as in
    ``Simulation._neighbour_list``) and the list itself, see :attr:`neighbour_list`.
    """

    #: bird sub-steps (birds x sub-steps) per compiled call, at most: a few tenths of a second of work, after
    #: which the call returns to Python (Ctrl-C is seen there); every scene of the presets takes one call
    CHUNK_BIRD_STEPS = 200_000

    def __init__(
        self,
        *,
        hard_core_distance: float,
        contact_distance: float,
        stiffness: float,
        max_speed: float,
        damping_time: float,
        bounds: tuple[float, float, float, float],
        skin: float,
        overlap_iterations: int = sph.OVERLAP_ITERATIONS,
        overlap_tolerance: float = sph.OVERLAP_TOLERANCE,
    ) -> None:
        self.hard_core_distance = _positive("hard_core_distance", hard_core_distance, "m")
        self.contact_distance = _positive("contact_distance", contact_distance, "m")
        if self.contact_distance <= self.hard_core_distance:
            raise ValueError(f"contact_distance must be > hard_core_distance = {self.hard_core_distance!r} m; "
                             f"got {contact_distance!r}")
        self.stiffness = _non_negative("stiffness", stiffness, "s⁻²")
        self.max_speed = _positive("max_speed", max_speed, "m/s")
        self.damping_time = _non_negative("damping_time", damping_time, "s", allow_inf=True)
        if self.damping_time == 0:
            raise ValueError(f"damping_time must be > 0 s (inf for none); got {damping_time!r}")
        try:
            box = np.asarray(bounds, dtype=float)
        except (TypeError, ValueError):
            box = None
        if box is None or box.shape != (4,) or np.any(np.isnan(box)) or box[1] < box[0] or box[3] < box[2]:
            raise ValueError(f"bounds must be (x_lo, x_hi, y_lo, y_hi) with lo <= hi, m; got {bounds!r}")
        self.bounds = tuple(float(b) for b in box)
        self._box = np.array(self.bounds, dtype=np.float64)
        self.skin = _non_negative("skin", skin, "m")
        if isinstance(overlap_iterations, (bool, np.bool_)) or not isinstance(overlap_iterations, (int, np.integer)) \
                or overlap_iterations < 1:
            raise ValueError(f"overlap_iterations must be an integer >= 1; got {overlap_iterations!r}")
        self.overlap_iterations = int(overlap_iterations)
        self.overlap_tolerance = _non_negative("overlap_tolerance", overlap_tolerance, "m")
        self.neighbour_builds = 0
        self.reset()

    def reset(self) -> None:
        """Forget the Verlet list (the next sub-step builds one); ``neighbour_builds`` is kept."""
        self._has_list = False
        self._nl_i = np.zeros(0, dtype=np.int64)
        self._nl_j = np.zeros(0, dtype=np.int64)
        self._nl_origin = np.zeros((0, 2))

    #: the arrays :meth:`state_dict` returns (the pairs follow from them)
    STATE_ARRAYS = ("verlet_origin",)

    def state_dict(self) -> tuple[dict, dict[str, np.ndarray]]:
        """What evolves, as (JSON scalars, arrays): whether a Verlet list is kept, its builds so far, and the
        positions of its build (the pairs follow from them: :meth:`load_state_dict` finds them again)."""
        scalars = {"has_list": bool(self._has_list), "neighbour_builds": int(self.neighbour_builds)}
        return scalars, {"verlet_origin": self._nl_origin if self._has_list else np.zeros((0, 2))}

    def load_state_dict(self, scalars: dict, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_dict` gave (values checked by the caller); the pairs are found again."""
        self.neighbour_builds = int(scalars["neighbour_builds"])
        self.reset()
        if scalars["has_list"]:
            origin = np.ascontiguousarray(arrays["verlet_origin"], dtype=np.float64)
            self._nl_i, self._nl_j = neighbour_pairs(origin, self.contact_distance + self.skin)
            self._nl_origin = origin
            self._has_list = True

    def translate(self, dx: float, dy: float) -> None:
        """Move the Verlet list's build positions by (dx, dy), m, as every bird is moved (the frame that follows
        the colony, huddle_env.sim.frame): the pairs and the distance each bird has moved since the build are
        unchanged."""
        if self._has_list:
            self._nl_origin = self._nl_origin + np.array([dx, dy])

    @property
    def neighbour_list(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
        """The Verlet list ``(i, j, origin, radius)``: every pair closer than radius = d_c + skin, m, at the
        positions ``origin`` (N, 2), m, of its build; ``None`` before the first build (or with skin = 0)."""
        if not self._has_list:
            return None
        return self._nl_i, self._nl_j, self._nl_origin, self.contact_distance + self.skin

    def advance(
        self, positions: ArrayLike, velocities: ArrayLike, acc_drive: ArrayLike, dt: float, n_sub: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n_sub`` body sub-steps of dt / n_sub, s, under the constant acceleration ``acc_drive``.

        Per sub-step: a = acc_drive + contact acceleration (pairs from the Verlet list),
        then the semi-implicit step with the hard core and the walls (the module docstring).
        The Verlet list carries over between calls (a list built for another number of birds is dropped).

        :param positions: (N, 2), m; not modified.
        :param velocities: (N, 2), m/s; not modified.
        :param acc_drive: (N, 2) acceleration besides the contacts (drive + SPH pressure), m/s², held
            constant over the sub-steps.
        :param dt: coupling step, s (> 0).
        :param n_sub: number of sub-steps (integer >= 1).
        :return: ``(positions, velocities, walked)``: new (N, 2) arrays, m and m/s, and the (N,)
            distance each bird walked, m (sum over the sub-steps of |x_new - x_old|).
        """
        x = np.ascontiguousarray(_as_positions("positions", positions), dtype=np.float64)
        n = x.shape[0]
        v = _as_state("velocities", velocities, n)
        a = _as_state("acc_drive", acc_drive, n)
        dt = _positive("dt", dt, "s")
        if isinstance(n_sub, (bool, np.bool_)) or not isinstance(n_sub, (int, np.integer)) or n_sub < 1:
            raise ValueError(f"n_sub must be an integer >= 1; got {n_sub!r}")
        return self.advance_checked(x, v, a, dt / int(n_sub), int(n_sub))

    def advance_checked(self, x: np.ndarray, v: np.ndarray, acc_drive: np.ndarray, h: float, n_sub: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`advance` for arguments already checked by the caller, with the sub-step ``h`` = dt / n_sub
        given: (N, 2) C-contiguous float64 finite ``x``, ``v``, ``acc_drive``, ``h`` > 0, ``n_sub`` >= 1
        (what :meth:`huddle_env.sim.simulation.Simulation.step` passes every coupling step). The same result."""
        has_list = self._has_list and self._nl_origin.shape == x.shape
        nl_i, nl_j, nl_x = self._nl_i, self._nl_j, np.ascontiguousarray(self._nl_origin, dtype=np.float64)
        walked = np.zeros(x.shape[0])
        # in chunks of at most CHUNK_BIRD_STEPS bird sub-steps: each compiled call returns to Python, where
        # Ctrl-C (KeyboardInterrupt) is seen; the chunks make the same sub-steps in the same order
        chunk = max(1, self.CHUNK_BIRD_STEPS // max(1, x.shape[0]))
        left = int(n_sub)
        builds_total = 0
        stop: Any = _DeferredInterrupt() if left > chunk else contextlib.nullcontext([])
        with stop as pending:
            while left > 0:
                if pending:  # Ctrl-C during the last chunk, raised between chunks: the state is as before the call
                    raise KeyboardInterrupt
                m = min(chunk, left)
                x, v, walked, has_list, nl_i, nl_j, nl_x, builds = _advance(
                    x, v, acc_drive, h, m, self.hard_core_distance, self.contact_distance, self.stiffness,
                    self.max_speed, self.damping_time, self._box, self.skin,
                    self.overlap_iterations, self.overlap_tolerance, has_list, nl_i, nl_j, nl_x, walked)
                builds_total += int(builds)
                left -= m
            if pending:
                raise KeyboardInterrupt
        self._has_list = bool(has_list)
        self._nl_i, self._nl_j, self._nl_origin = nl_i, nl_j, nl_x
        self.neighbour_builds += builds_total
        return x, v, walked

    def __repr__(self) -> str:
        return (f"BodyIntegrator(hard_core_distance={self.hard_core_distance!r}, contact_distance="
                f"{self.contact_distance!r}, stiffness={self.stiffness!r}, max_speed={self.max_speed!r}, "
                f"damping_time={self.damping_time!r}, bounds={self.bounds!r}, skin={self.skin!r}, "
                f"overlap_iterations={self.overlap_iterations!r}, overlap_tolerance={self.overlap_tolerance!r})")
