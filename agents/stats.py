"""Interval estimates for the selfish-huddle experiment: bootstrap over independent units, and Student's t.

With a handful of units (5 training seeds) a percentile bootstrap covers less than its nominal level (it
ignores the spread's own uncertainty); :func:`t_interval` gives the t-interval of the mean beside it, and
:func:`bootstrap_ci` also offers scipy's BCa (``method="BCa"``, ``scipy.stats.bootstrap``).

The unit of replication is the training seed (a trained condition) or the test start seed (a
condition with nothing trained: the rule, random, standing still); a unit's value is its mean over
the test start seeds. Paired differences pair two conditions unit by unit (the same training seed
and the same test start seeds) before the bootstrap, so the start-to-start variation common to both
cancels.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

#: resamples of the percentile bootstrap and its fixed RNG seed (the same data give the same interval)
N_BOOT = 10_000
BOOT_SEED = 12345


def bootstrap_ci(values: Any, level: float = 0.95, n_boot: int = N_BOOT, seed: int = BOOT_SEED,
                 statistic: Callable[[np.ndarray], np.ndarray] | None = None,
                 method: str = "percentile") -> tuple[float, float, float]:
    """(estimate, low, high): the statistic of ``values`` and its percentile-bootstrap interval.

    ``n_boot`` resamples of the units with replacement (``numpy.random.default_rng(seed)``), the
    statistic (default: the mean) of each, and the (1 − level)/2 and (1 + level)/2 quantiles of those.
    NaN values are dropped; no values give (nan, nan, nan); one value gives a zero-width interval.

    :param values: 1-D numbers, one per independent unit.
    :param level: confidence level in (0, 1).
    :param statistic: maps a (n_boot, n) array to (n_boot,) along axis 1 (default ``mean(axis=1)``).
    :param method: ``"percentile"`` (the resampling above) or ``"BCa"`` (``scipy.stats.bootstrap``'s
        bias-corrected and accelerated interval of the same statistic, ``n_boot`` resamples, the same seed;
        all-equal values give the zero-width interval).
    """
    if method not in ("percentile", "BCa"):
        raise ValueError(f"method must be 'percentile' or 'BCa'; got {method!r}")
    if not (isinstance(level, float) and 0.0 < level < 1.0):
        raise ValueError(f"level must be a float in (0, 1); got {level!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 1:
        raise ValueError(f"n_boot must be an integer >= 1; got {n_boot!r}")
    x = np.asarray(values, dtype=float).reshape(-1)
    x = x[np.isfinite(x)]
    stat = statistic if statistic is not None else (lambda a: a.mean(axis=1))
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    est = float(stat(x[None, :])[0])
    if x.size == 1 or np.all(x == x[0]):
        return est, est, est
    if method == "BCa":
        from scipy import stats as sps

        def along(a: np.ndarray, axis: int = -1) -> np.ndarray:  # the statistic over the last axis of any batch
            a = np.moveaxis(np.asarray(a, dtype=float), axis, -1)
            return np.asarray(stat(a.reshape(-1, a.shape[-1]))).reshape(a.shape[:-1])

        res = sps.bootstrap((x,), along, n_resamples=int(n_boot), confidence_level=level, method="BCa",
                            random_state=np.random.default_rng(seed), vectorized=True)
        return est, float(res.confidence_interval.low), float(res.confidence_interval.high)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(int(n_boot), x.size))
    boots = stat(x[idx])
    lo, hi = np.quantile(boots, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return est, float(lo), float(hi)


def t_interval(values: Any, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): Student's t-interval of the mean of ``values`` (one per independent unit), mean ± t_{n−1}
    s/√n. NaN values are dropped; no values give (nan, nan, nan); one value, or all equal, a zero-width interval."""
    if not (isinstance(level, float) and 0.0 < level < 1.0):
        raise ValueError(f"level must be a float in (0, 1); got {level!r}")
    x = np.asarray(values, dtype=float).reshape(-1)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if x.size == 1:
        return m, m, m
    from scipy import stats as sps

    half = float(sps.t.ppf(0.5 + level / 2.0, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m, m - half, m + half


def _finite_means(groups: dict[Any, list[float]]) -> dict[Any, float]:
    """{unit: mean of its finite values} (NaN for a unit with none)."""
    out = {}
    for u, vals in groups.items():
        v = np.asarray(vals, dtype=float)
        v = v[np.isfinite(v)]
        out[u] = float(v.mean()) if v.size else float("nan")
    return out


def unit_means(rows: list[Mapping[str, Any]], key: str, unit: str = "train_seed",
               within: str = "eval_seed") -> dict[Any, float]:
    """{unit: mean of ``key`` over its rows} (rows of one condition; NaN values skipped)."""
    acc: dict[Any, list[float]] = {}
    for r in rows:
        acc.setdefault(r[unit], []).append(float(r[key]))
    return _finite_means(acc)


def paired_differences(a: list[Mapping[str, Any]], b: list[Mapping[str, Any]], key_a: str,
                       key_b: str | None = None) -> dict[Any, float]:
    """Per-unit mean of (a − b) over the test start seeds both hold.

    ``a`` and ``b`` are rows (``train_seed``, ``eval_seed``, metrics) of two conditions. When both are
    trained on the same training seeds the pairs are (train seed, test seed) and the units are the
    training seeds; when ``b`` has nothing trained (one row per test seed, ``train_seed`` −1) every
    row of ``a`` is paired with ``b``'s row of the same test seed; when neither is trained the units
    are the test seeds. Returns {unit: mean difference}.
    """
    key_b = key_a if key_b is None else key_b
    b_trained = any(r["train_seed"] >= 0 for r in b)
    a_trained = any(r["train_seed"] >= 0 for r in a)
    if a_trained != b_trained and not a_trained:
        raise ValueError("paired_differences: pass the trained condition as a (a − b with b untrained)")
    index = {(r["train_seed"] if b_trained else -1, r["eval_seed"]): float(r[key_b]) for r in b}
    acc: dict[Any, list[float]] = {}
    for r in a:
        k = (r["train_seed"] if b_trained else -1, r["eval_seed"])
        if k not in index:
            continue
        unit = r["train_seed"] if a_trained else r["eval_seed"]
        acc.setdefault(unit, []).append(float(r[key_a]) - index[k])
    return _finite_means(acc)


#: resamples of the group-effect permutation test and its RNG seed
N_PERM = 10_000
PERM_SEED = 54321


def group_effect(heat: Any, n_perm: int = N_PERM, seed: int = PERM_SEED) -> dict[str, float]:
    """Does one group of a colony fare consistently better than the others? ``heat``: (starts, groups), each
    group's mean heat loss per bird in each test episode of one unit (one colony of policies).

    The statistic is the spread of the groups' means over the starts (largest − smallest, W). Under the null
    hypothesis that no group's policy does better than another's, which group a bird's position favours in
    one episode is luck, so the group labels are exchangeable within each start: the test permutes them,
    independently per start, ``n_perm`` times (``numpy.random.default_rng(seed)``). Returns the observed
    ``spread``, the mean spread of the permutations ``null_spread`` (what luck alone gives), ``excess``
    (spread − null_spread), the permutation ``p`` ((1 + #{perm ≥ observed}) / (1 + n_perm)) and
    ``best_minus_rest`` (the best group's mean − the other groups' mean, W: < 0 means that group loses less;
    the best is picked after the fact, so it is < 0 under the null too: ``null_best_minus_rest`` is its mean
    over the permutations).
    The test is coarse with few starts: a group better in every one of S starts among G groups gives
    p ≈ G · G^−S at best (5 starts of 4 groups: 1/256).
    """
    h = np.asarray(heat, dtype=float)
    if h.ndim != 2 or h.shape[1] < 2 or h.shape[0] < 1 or not np.isfinite(h).all():
        raise ValueError(f"heat must be a finite (starts, groups >= 2) array; got shape {h.shape}")
    if isinstance(n_perm, bool) or not isinstance(n_perm, (int, np.integer)) or n_perm < 1:
        raise ValueError(f"n_perm must be an integer >= 1; got {n_perm!r}")
    means = h.mean(axis=0)
    spread = float(np.ptp(means))
    rng = np.random.default_rng(seed)
    perm = rng.permuted(np.broadcast_to(h, (n_perm, *h.shape)), axis=2)  # each start's labels shuffled alone
    null = np.ptp(perm.mean(axis=1), axis=1)
    g = h.shape[1]

    def best_minus_rest(m: np.ndarray) -> np.ndarray:  # the best group (chosen after the fact) − the others' mean
        lo = m.min(axis=-1)
        return lo - (m.sum(axis=-1) - lo) / (g - 1)

    pm = perm.mean(axis=1)
    return {"spread": spread, "null_spread": float(null.mean()), "excess": spread - float(null.mean()),
            "p": float((1 + np.count_nonzero(null >= spread - 1e-12)) / (1 + n_perm)),
            "best_minus_rest": float(best_minus_rest(means)),
            "null_best_minus_rest": float(best_minus_rest(pm).mean())}
