"""The exact Poisson solve of the pressure projection: both methods against the discrete operator."""

import pickle

import numpy as np
import pytest

from huddle_env.flow.pressure import PoissonSolver

KINDS = ["NN", "DD", "ND", "DN"]


def apply_laplacian(phi: np.ndarray, h: float, kinds: tuple[str, str]) -> np.ndarray:
    """The 5-point Laplacian with the solver's ghost rules: N φ₋₁ = φ₀, D φ₋₁ = −φ₀, P wrap."""
    out = np.zeros_like(phi)
    for axis, kind in enumerate(kinds):
        p = np.moveaxis(phi, axis, 0)
        if kind == "P":
            lo, hi = p[-1:], p[:1]
        else:
            lo = p[:1] * (1.0 if kind[0] == "N" else -1.0)
            hi = p[-1:] * (1.0 if kind[1] == "N" else -1.0)
        ext = np.concatenate([lo, p, hi], axis=0)
        out += np.moveaxis(ext[:-2] - 2.0 * ext[1:-1] + ext[2:], 0, axis) / h**2
    return out


@pytest.mark.parametrize("kx", KINDS + ["P"])
@pytest.mark.parametrize("ky", KINDS + ["P"])
def test_solution_satisfies_the_discrete_equation(kx, ky):
    rng = np.random.default_rng(hash((kx, ky)) % 2**32)
    shape, h = (24, 14), 0.5
    rhs = rng.normal(size=shape)
    singular = kx in ("NN", "P") and ky in ("NN", "P")
    if singular:
        rhs -= rhs.mean()  # compatible data
    methods = ["transform"] + (["lines"] if "P" not in (kx, ky) else []) + (["cyclic"] if kx == ky == "P" else [])
    sols = []
    for method in methods:
        solver = PoissonSolver(shape, h, (kx, ky), method=method)
        assert solver.method == method
        phi = solver.solve(rhs.copy())
        res = apply_laplacian(phi, h, (kx, ky)) - rhs
        assert np.max(np.abs(res)) < 1e-10 * np.max(np.abs(rhs)) / h**0
        if singular:
            assert abs(phi.mean()) < 1e-12 * np.max(np.abs(phi))  # the zero-mean solution
        sols.append(phi)
    if len(sols) == 2:
        np.testing.assert_allclose(sols[1], sols[0], rtol=0, atol=1e-11 * np.max(np.abs(sols[0])))


def test_auto_picks_lines_unless_an_axis_is_periodic_and_lines_refuses_periodic():
    assert PoissonSolver((8, 6), 1.0, ("ND", "NN")).method == "lines"
    assert PoissonSolver((8, 6), 1.0, ("P", "NN")).method == "transform"
    assert PoissonSolver((8, 6), 1.0, ("ND", "P")).method == "transform"
    with pytest.raises(ValueError, match="lines"):
        PoissonSolver((8, 6), 1.0, ("ND", "P"), method="lines")
    with pytest.raises(ValueError, match="method"):
        PoissonSolver((8, 6), 1.0, ("ND", "NN"), method="fft")


def test_auto_picks_cyclic_lines_when_both_axes_are_periodic():
    assert PoissonSolver((8, 6), 1.0, ("P", "P")).method == "cyclic"
    with pytest.raises(ValueError, match="method 'cyclic' needs both axes periodic"):
        PoissonSolver((8, 6), 1.0, ("P", "NN"), method="cyclic")
    solver = pickle.loads(pickle.dumps(PoissonSolver((16, 10), 0.5, ("P", "P"))))
    rhs = np.random.default_rng(3).normal(size=(16, 10))
    rhs -= rhs.mean()
    phi = solver.solve(rhs.copy())
    assert np.max(np.abs(apply_laplacian(phi, 0.5, ("P", "P")) - rhs)) < 1e-12 * np.max(np.abs(rhs))


@pytest.mark.parametrize("ky", ["NN", "DD", "ND", "DN"])
def test_direct_pocketfft_path_is_the_public_scipy_path_bit_for_bit(ky, monkeypatch):
    """The lines solve calls pocketfft without scipy.fft's dispatch; with the module missing it
    falls back to the public functions, and both give the same bits."""
    import huddle_env.flow.pressure as pr

    rhs = np.random.default_rng(3).standard_normal((12, 9))
    rhs -= rhs.mean()
    fast = PoissonSolver((12, 9), 0.5, ("NN", ky), method="lines")
    assert fast._line_transforms.direct  # the direct path (this scipy has it)
    monkeypatch.setattr(pr, "_pocketfft", None)
    public = PoissonSolver((12, 9), 0.5, ("NN", ky), method="lines")
    assert pr._direct_transforms("dct", 2) is None
    assert not public._line_transforms.direct
    np.testing.assert_array_equal(fast.solve(rhs.copy()), public.solve(rhs.copy()))
    monkeypatch.undo()
    copy = pickle.loads(pickle.dumps(fast))  # rebuilt on unpickling
    assert copy._line_transforms.direct
    np.testing.assert_array_equal(copy.solve(rhs.copy()), fast.solve(rhs.copy()))
