"""How many threads one scene's kernels use: the one ``threads`` setting.

With more than one thread, the wind's kernels (the predictor, the divergence, the correction pass) run
with the grid's columns split between the threads (numba ``prange``) when the grid has at least
:data:`PARALLEL_MIN_CELLS` cells; below it, and with one thread, the serial kernels run. The
pressure's transforms stay on one thread (scipy.fft's workers measured slower on every grid of the
paper scene), and so do the heat's Gauss–Seidel solve (a parallel order would change the iterates)
and the bodies. On this project's 2-core machine two threads run the stencils 1.5–1.7x faster on the
default grid and a whole wind step 1.19x; on 0.5 m they gain nothing (benchmarks/results/threads.md).

**What is reproducible.** A threaded run is the same bit for bit whatever the thread count above one
(each face is computed by the same compiled arithmetic, only on another thread; tests/test_threads.py).
The threaded kernels are compiled apart from the serial ones, and their floating-point rounding differs
in the last bits (a face within a few ulp), so a threaded trajectory parts from the serial one as a
chaotic huddle amplifies those bits (the 2-h outcome within its seed spread: two_hour.md). The default
is therefore **one thread**: the serial kernels every committed result was made with.

The setting, in order: :func:`set_threads` (or ``--threads`` on ``huddle-rollout``), the environment
variable ``HUDDLE_ENV_THREADS``, else 1. Worker processes (the vector env's, the experiment's, the
sweeps') get at most their share of the cores, :func:`share`, so that processes times threads never
exceed the cores.
"""

from __future__ import annotations

import os

ENV = "HUDDLE_ENV_THREADS"

#: grids smaller than this many cells run the serial kernels whatever the setting: on the default grid (400 x 200)
#: two threads run a wind step 1.19x faster, on 20 000 cells (0.5 m) 0.89x (benchmarks/results/threads.md)
PARALLEL_MIN_CELLS = 80_000

_threads: int | None = None
_numba_threads: int | None = None  # what numba's pool was last set to (only ever by parallel())


def available() -> int:
    """The cores this process may run on (its CPU affinity; ``os.cpu_count()`` where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


def _checked(value, source: str) -> int:
    limit = available()
    try:
        n = int(value) if not isinstance(value, bool) and float(value) == int(value) else None
    except (TypeError, ValueError, OverflowError):
        n = None
    if n is None or not 1 <= n <= limit:
        raise ValueError(f"{source} must be an integer in [1, {limit}] (the cores this process may run on); "
                         f"got {value!r}")
    return n


def current() -> int:
    """The thread count set now (:func:`set_threads`, else ``HUDDLE_ENV_THREADS``, else 1)."""
    global _threads
    if _threads is None:
        raw = os.environ.get(ENV)
        _threads = 1 if raw in (None, "") else _checked(raw, ENV)
    return _threads


def set_threads(n: int) -> int:
    """Use ``n`` threads in this process from now on (1 … :func:`available`); returns the previous count."""
    global _threads
    n = _checked(n, "threads")
    before = current()
    _threads = n
    return before


def share(workers: int) -> int:
    """The threads each of ``workers`` processes gets: this process's setting, at most the cores divided between
    them, at least 1."""
    return max(1, min(current(), available() // max(1, int(workers))))


def parallel(cells: int) -> int:
    """The threads a grid of ``cells`` cells runs its kernels in now: 1 (the serial kernels) with one thread set
    or below :data:`PARALLEL_MIN_CELLS`; else the setting (at most numba's ``NUMBA_NUM_THREADS``), numba's pool
    sized to it. A process that never runs threaded never starts numba's pool (fork-safe workers)."""
    global _numba_threads
    n = current()
    if n <= 1 or cells < PARALLEL_MIN_CELLS:
        return 1
    import numba

    n = min(n, int(numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]  # set at numba import
    if n > 1 and _numba_threads != n:
        numba.set_num_threads(n)
        _numba_threads = n
    return n


def _after_fork_in_child() -> None:
    """A process forked after its parent started numba's pool runs serial kernels (an OpenMP pool does not
    survive a fork: the child would abort in its first threaded region)."""
    global _threads, _numba_threads
    if _numba_threads is not None:
        _threads = 1
        _numba_threads = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
