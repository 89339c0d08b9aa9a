"""Fast exact Poisson solve for the pressure projection on the MAC grid.

Solves the discrete (5-point, cell-centred) Poisson equation ``L phi = rhs``
on an ``(nx, ny)`` grid of square cells, with one boundary condition per side
chosen by the wind's boundary types:

- ``"N"`` homogeneous Neumann at the boundary face (walls, inflow: the normal
  velocity is prescribed, so the projection must not change it);
- ``"D"`` homogeneous Dirichlet ``phi = 0`` at the boundary face (outflow);
- ``"P"`` periodic (both ends of the axis).

The operator is separable, so it is diagonalised exactly by one real
trigonometric transform per axis (scipy.fft): Neumann–Neumann by the DCT-II,
Dirichlet–Dirichlet by the DST-II, Neumann–Dirichlet by the DCT-IV,
Dirichlet–Neumann by the DST-IV, periodic by the real FFT. The eigenvalue of
the second difference for a mode of phase ``theta`` is ``-(2 - 2 cos theta)/dx²``.
The solve is exact to round-off (no iteration), so a projection with it leaves a
discrete divergence at round-off. Ghost-cell rules matching this operator (use
them in the gradient): Neumann ``phi[-1] = phi[0]``, Dirichlet
``phi[-1] = -phi[0]``, periodic ``phi[-1] = phi[n-1]``.

Cost: the transforms dominate on large grids, and pocketfft is slow on lengths
with a large prime factor — a transform along y of 707 = 7 · 101 cells took
37 ms on a 1414-row grid against 9.5 ms for 720 (``benchmarks/scaling.py``);
``scipy.fft.next_fast_len(n, real=True)`` gives the nearest fast length.

For a pure Neumann/periodic problem the constant mode is singular; its
coefficient is set to zero (the solution has zero mean), which is exact when
``sum(rhs) == 0`` (compatible data).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.fft as sfft
from numba import njit

#: (transform, type, phase of mode k) per axis kind; phase(k, n) in radians.
_KINDS = {
    "NN": ("dct", 2, lambda k, n: np.pi * k / n),
    "DD": ("dst", 2, lambda k, n: np.pi * (k + 1) / n),
    "ND": ("dct", 4, lambda k, n: np.pi * (k + 0.5) / n),
    "DN": ("dst", 4, lambda k, n: np.pi * (k + 0.5) / n),
}


def axis_kind(low: str, high: str) -> str:
    """Combine the low-end and high-end condition of one axis ('N', 'D' or 'P') into a kind."""
    if (low == "P") != (high == "P"):
        raise ValueError(f"periodic axis needs both ends periodic; got {low!r}, {high!r}")
    if low == "P":
        return "P"
    kind = low + high
    if kind not in _KINDS:
        raise ValueError(f"unknown axis kind {kind!r}; allowed: N, D, P per end")
    return kind


try:  # scipy.fft's own kernels, called without its dispatch layers (~40 us a call on a 80 x 40 grid)
    from scipy.fft._pocketfft import pypocketfft as _pocketfft
except ImportError:  # pragma: no cover - another scipy layout: the public functions are used
    _pocketfft = None


#: an in-place transform along axis 1 of a 2-D array, returning the transformed array
_Transform = Callable[[np.ndarray], np.ndarray]


def _direct_transforms(name: str, typ: int, workers: int = 1) -> tuple[_Transform, _Transform] | None:
    """(forward, inverse) in-place transforms along axis 1 that call pocketfft directly with the
    arguments ``scipy.fft.{d,id}{ct,st}(x, type=typ, axis=1, overwrite_x=True, workers=workers)`` pass it
    (norm "backward": no scaling forward, 1/(2n) back; an inverse DCT/DST-II is a type III), or None
    when this scipy has no such module or the result differs from the public function by one bit."""
    if _pocketfft is None:
        return None
    f = _pocketfft.dct if name == "dct" else _pocketfft.dst
    inv_type = {2: 3, 3: 2}.get(typ, typ)

    def forward(x):
        return f(x, typ, (1,), 0, x, workers, None)

    def inverse(x):
        return f(x, inv_type, (1,), 2, x, workers, None)

    pub_f = sfft.dct if name == "dct" else sfft.dst
    pub_i = sfft.idct if name == "dct" else sfft.idst
    x = np.random.default_rng(0).standard_normal((5, 7))
    try:
        same = (np.array_equal(forward(x.copy()), pub_f(x.copy(), type=typ, axis=1, workers=workers))
                and np.array_equal(inverse(x.copy()), pub_i(x.copy(), type=typ, axis=1, workers=workers)))
    except Exception:  # noqa: BLE001 - a changed private signature: use the public functions
        return None
    return (forward, inverse) if same else None


class _LineTransforms:
    """The forward/inverse transform along y of the lines solve: pocketfft called directly where
    :func:`_direct_transforms` allows it, else scipy.fft's public functions. Pickles as its
    arguments (the closures are rebuilt), so a solver travels with a simulation's checkpoint."""

    forward: _Transform
    inverse: _Transform

    def __init__(self, name: str, typ: int, workers: int) -> None:
        self.args = (name, typ, workers)
        self._build()

    def _build(self) -> None:
        name, typ, workers = self.args
        pair = _direct_transforms(name, typ, workers)
        self.direct = pair is not None  # pocketfft called directly (else the public scipy.fft functions)
        if pair is None:
            f = sfft.dct if name == "dct" else sfft.dst
            fi = sfft.idct if name == "dct" else sfft.idst
            pair = (lambda x: f(x, type=typ, axis=1, overwrite_x=True, workers=workers),
                    lambda x: fi(x, type=typ, axis=1, overwrite_x=True, workers=workers))
        self.forward, self.inverse = pair

    def __getstate__(self) -> tuple:
        return self.args

    def __setstate__(self, state: tuple) -> None:
        self.args = tuple(state)
        self._build()


@njit(cache=True)
def _line_solve(x, cp, inv):  # pragma: no cover - numba
    """In place: the tridiagonal solves along axis 0 (sub- and super-diagonal 1) of every column,
    from the factors ``cp`` (c'), ``inv`` (1 / pivot) of :meth:`PoissonSolver._factor_lines`."""
    nx, ny = x.shape
    for j in range(ny):
        x[0, j] = x[0, j] * inv[0, j]
    for i in range(1, nx):
        for j in range(ny):
            x[i, j] = (x[i, j] - x[i - 1, j]) * inv[i, j]
    for i in range(nx - 2, -1, -1):
        for j in range(ny):
            x[i, j] = x[i, j] - cp[i, j] * x[i + 1, j]


class PoissonSolver:
    """Exact transform solver of ``L phi = rhs`` with ``L`` the 5-point Laplacian (1/m²).

    :param shape: (nx, ny) cells.
    :param spacing: cell side, m.
    :param kinds: (x kind, y kind), each ``"NN"``, ``"DD"``, ``"ND"``, ``"DN"`` or ``"P"``
        (first letter: low end, i.e. west or south).
    :param workers: threads scipy.fft may use (default 1: two threads measured slower on every grid of the
        paper scene, benchmarks/results/threads.md; each line is transformed alike whatever their number).
    :param method: ``"lines"`` (transform along y, a tridiagonal solve along x per mode: half the
        transforms; x and y not periodic), ``"cyclic"`` (both axes periodic: a real FFT along y, a cyclic
        tridiagonal solve along x per mode by Sherman–Morrison), ``"transform"`` (one transform per axis)
        or ``"auto"`` (lines where allowed, cyclic with both axes periodic). All are exact to round-off.
    """

    def __init__(self, shape: tuple[int, int], spacing: float, kinds: tuple[str, str], workers: int | None = None,
                 method: str = "auto"):
        self.shape = (int(shape[0]), int(shape[1]))
        self.spacing = float(spacing)
        self.kinds = tuple(kinds)
        for kind in self.kinds:
            if kind != "P" and kind not in _KINDS:
                raise ValueError(f"kinds: unknown axis kind {kind!r}; allowed: NN, DD, ND, DN, P")
        if workers is None:
            workers = 1
        self.workers = int(workers)
        if method not in ("auto", "lines", "cyclic", "transform"):
            raise ValueError(f"method must be 'auto', 'lines', 'cyclic' or 'transform'; got {method!r}")
        lines_ok = "P" not in self.kinds and self.shape[0] >= 2
        if method == "lines" and not lines_ok:
            raise ValueError(f"method 'lines' needs non-periodic axes and nx >= 2; got kinds {self.kinds}, shape {self.shape}")
        cyclic_ok = self.kinds == ("P", "P") and self.shape[0] >= 3
        if method == "cyclic" and not cyclic_ok:
            raise ValueError(f"method 'cyclic' needs both axes periodic and nx >= 3; got kinds {self.kinds}, shape {self.shape}")
        if method == "cyclic" or (method == "auto" and cyclic_ok):
            self.method = "cyclic"
        else:
            self.method = "lines" if (method == "lines" or (method == "auto" and lines_ok)) else "transform"
        self.periodic_axes = tuple(a for a in (0, 1) if self.kinds[a] == "P")
        self.real_axes = tuple(a for a in (0, 1) if self.kinds[a] != "P")
        # Eigenvalues of -L in transform space, in the layout the forward transform produces.
        lam = []
        for a in (0, 1):
            n = self.shape[a]
            if self.kinds[a] == "P":
                if a == self.periodic_axes[-1]:  # rfftn halves the last transformed axis
                    k = np.arange(n // 2 + 1)
                else:
                    k = np.arange(n)
                theta = 2.0 * np.pi * k / n
            else:
                theta = _KINDS[self.kinds[a]][2](np.arange(n), n)
            lam.append((2.0 - 2.0 * np.cos(theta)) / self.spacing**2)
        eig = lam[0][:, None] + lam[1][None, :]
        self.singular = all(k in ("NN", "P") for k in self.kinds)
        with np.errstate(divide="ignore"):
            inv = -1.0 / eig
        if self.singular:
            inv[0, 0] = 0.0
        self._inverse_eigenvalues = inv
        if self.method == "lines":
            self._factor_lines(lam[1])
            name, typ, _ = _KINDS[self.kinds[1]]
            self._line_transforms = _LineTransforms(name, typ, self.workers)
        elif self.method == "cyclic":
            self._factor_cyclic(lam[1])

    def _factor_cyclic(self, lam_y: np.ndarray) -> None:
        """Factors of the cyclic lines solve: for every y mode m (a real and an imaginary column each) the
        periodic x operator Δ² L_x − Δ² λ_m (diagonal d = −2 − Δ² λ_m, off-diagonals and corners 1), by
        Sherman–Morrison (Numerical Recipes' cyclic): a tridiagonal T with the diagonal d − γ at the first row
        and d − 1/γ at the last (γ = −d), z = T⁻¹ (γ, 0, …, 0, 1), and x = y − z (y₀ + y_{n−1}/γ)/(1 + z₀ +
        z_{n−1}/γ). The m = 0 line is singular (the constant): φ₀ is pinned to 0 (a Dirichlet line, z = 0),
        then its mean removed, the zero-mean solution of the transform method."""
        nx = self.shape[0]
        h2 = self.spacing ** 2
        modes = lam_y.shape[0]
        d = -2.0 - lam_y * h2
        gamma = -d
        diag = np.repeat(np.tile(d, (nx, 1)), 2, axis=1)  # (nx, 2 modes): real, imaginary column of each mode
        g2 = np.repeat(gamma, 2)
        diag[0] -= g2
        diag[-1] -= 1.0 / np.where(g2 != 0.0, g2, 1.0)
        sup0 = np.ones(2 * modes)
        diag[:, :2] = -2.0  # m = 0: φ₀ pinned (row 0 alone, then a Dirichlet line)
        diag[0, :2] = 1.0
        sup0[:2] = 0.0
        cp = np.empty_like(diag)
        inv = np.empty_like(diag)
        inv[0] = 1.0 / diag[0]
        cp[0] = sup0 * inv[0]
        for i in range(1, nx):
            inv[i] = 1.0 / (diag[i] - cp[i - 1])
            cp[i] = inv[i]
        z = np.zeros((nx, 2 * modes))
        z[0] = g2
        z[-1] = 1.0
        z[:, :2] = 0.0
        _line_solve(z, cp, inv)
        z[:, :2] = 0.0
        self._cp, self._inv, self._h2 = cp, inv, h2
        self._z = z
        self._inv_gamma = np.where(g2 != 0.0, 1.0 / np.where(g2 != 0.0, g2, 1.0), 0.0)
        self._inv_den = np.zeros(2 * modes)
        self._inv_den[2:] = 1.0 / (1.0 + z[0, 2:] + z[-1, 2:] * self._inv_gamma[2:])

    def _factor_lines(self, lam_y: np.ndarray) -> None:
        """Thomas factors of (Δ² L_x − Δ² λ_m) for every y-mode m: sub/super-diagonal 1, diagonal −2
        inside, −1 at a Neumann end and −3 at a Dirichlet end (ghosts φ₋₁ = ±φ₀)."""
        nx, ny = self.shape
        h2 = self.spacing ** 2
        lo, hi = self.kinds[0][0], self.kinds[0][1]
        diag = np.full((nx, ny), -2.0) - (lam_y * h2)[None, :]
        diag[0] += 1.0 if lo == "N" else -1.0
        diag[-1] += 1.0 if hi == "N" else -1.0
        # NN x NN: the constant mode is singular: pin phi_0 = 0 in the m = 0 line (no super-diagonal in
        # that row), then remove its mean in _solve_lines
        self._pin = self.kinds[0] == "NN" and self.kinds[1] == "NN"
        sup0 = np.ones(ny)
        if self._pin:
            diag[0, 0] = 1.0
            sup0[0] = 0.0
        cp = np.empty((nx, ny))
        inv = np.empty((nx, ny))
        inv[0] = 1.0 / diag[0]
        cp[0] = sup0 * inv[0]
        for i in range(1, nx):
            inv[i] = 1.0 / (diag[i] - cp[i - 1])  # sub- and super-diagonal 1
            cp[i] = inv[i]
        self._cp = cp
        self._inv = inv
        self._h2 = h2

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``phi`` with ``L phi = rhs`` (``rhs`` in 1/s gives ``phi`` in m²/s). ``rhs`` may be overwritten."""
        if self.method == "lines":
            return self._solve_lines(rhs)
        if self.method == "cyclic":
            return self._solve_cyclic(rhs)
        x = rhs
        w = self.workers
        for a in self.real_axes:
            name, typ, _ = _KINDS[self.kinds[a]]
            f = sfft.dct if name == "dct" else sfft.dst
            x = f(x, type=typ, axis=a, overwrite_x=True, workers=w)
        if self.periodic_axes:
            x = sfft.rfftn(x, axes=self.periodic_axes, workers=w)
        np.multiply(x, self._inverse_eigenvalues, out=x)
        if self.periodic_axes:
            s = [self.shape[a] for a in self.periodic_axes]
            x = sfft.irfftn(x, s=s, axes=self.periodic_axes, overwrite_x=True, workers=w)
        for a in reversed(self.real_axes):
            name, typ, _ = _KINDS[self.kinds[a]]
            f = sfft.idct if name == "dct" else sfft.idst
            x = f(x, type=typ, axis=a, overwrite_x=True, workers=w)
        return x

    def _solve_lines(self, rhs: np.ndarray) -> np.ndarray:
        t = self._line_transforms
        forward, inverse = t.forward, t.inverse
        x = forward(np.ascontiguousarray(rhs, dtype=np.float64))
        x *= self._h2
        if self._pin:  # compatible data: drop the mean of the m = 0 line (as the transform drops the (0, 0) mode)
            x[:, 0] -= x[:, 0].mean()
            x[0, 0] = 0.0
        _line_solve(x, self._cp, self._inv)
        if self._pin:
            x[:, 0] -= x[:, 0].mean()
        return inverse(x)

    def _solve_cyclic(self, rhs: np.ndarray) -> np.ndarray:
        ny = self.shape[1]
        c = sfft.rfft(np.asarray(rhs, dtype=np.float64), axis=1, workers=self.workers)
        x = c.view(np.float64)  # (nx, 2 modes): real and imaginary columns
        x *= self._h2
        x[0, :2] = 0.0  # the constant: φ₀ pinned (compatible data: row 0 of the m = 0 line is implied)
        _line_solve(x, self._cp, self._inv)
        fact = (x[0] + x[-1] * self._inv_gamma) * self._inv_den
        x -= self._z * fact[None, :]
        x[:, :2] -= x[:, :2].mean(axis=0)
        return sfft.irfft(c, n=ny, axis=1, workers=self.workers)
