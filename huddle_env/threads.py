"""How many threads one scene's kernels may use: the one ``threads`` setting.

The wind's kernels (the predictor, the divergence, the correction pass) run over the columns of the
grid in ``threads`` threads (numba ``prange``) when the grid has at least :data:`PARALLEL_MIN_CELLS`
cells; below it, and with one thread, the serial kernels run. The pressure's transforms stay on one
thread (scipy.fft's workers measured slower on every grid of the paper scene). Every threaded kernel computes each cell with the same arithmetic as the
serial one and only splits the columns between threads (the maxima it gathers are exact in any
order), so a trajectory is **the same bit for bit whatever the thread count** (tests/test_threads.py).
The heat's Gauss–Seidel solve and the bodies stay serial (a parallel Gauss–Seidel order would change
the iterates). On this project's 2-core machine the threaded kernels gain at most a few per cent
(benchmarks/results/threads.md: the stencils are bound by the shared cache's bandwidth there).

The setting, in order: :func:`set_threads` (or ``--threads`` on the command lines), the environment
variable ``HUDDLE_ENV_THREADS``, else every core this process may run on (:func:`available`). Worker
processes (the vector env's, the sweeps', the experiment's) are given their share,
:func:`share`, so that processes times threads never exceed the cores.
"""

from __future__ import annotations

import os

ENV = "HUDDLE_ENV_THREADS"

#: grids smaller than this many cells run the serial kernels whatever the setting: from here (the default grid,
#: 400 x 200) an OpenMP region's 2–4 µs hand-off is under 2 % of the predictor's 240 µs and a tenth of the
#: divergence's 37 µs; on 20 000 cells it is a third of the divergence's 11 µs (benchmarks/results/threads.md)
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
    """The thread count set now (:func:`set_threads`, else ``HUDDLE_ENV_THREADS``, else :func:`available`)."""
    global _threads
    if _threads is None:
        raw = os.environ.get(ENV)
        _threads = available() if raw in (None, "") else _checked(raw, ENV)
    return _threads


def set_threads(n: int) -> int:
    """Use ``n`` threads in this process from now on (1 … :func:`available`); returns the previous count."""
    global _threads
    n = _checked(n, "threads")
    before = current()
    _threads = n
    return before


def share(workers: int) -> int:
    """The threads each of ``workers`` processes gets: the cores divided between them, at least 1."""
    return max(1, available() // max(1, int(workers)))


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
