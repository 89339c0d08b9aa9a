"""Where numba keeps the compiled kernels, and one line on stderr while they compile the first time.

Every ``@njit(cache=True)`` kernel of the package is cached in one directory per
user, shared by every process (training workers, sweep tasks, test runs), not in
the package's ``__pycache__``:

* ``$NUMBA_CACHE_DIR`` if the user set it (numba's own variable, left alone);
* else ``$XDG_CACHE_HOME/huddle_env/numba``, or ``~/.cache/huddle_env/numba``.

:func:`configure` runs when ``huddle_env`` is imported, before any of its modules
imports numba (numba reads ``NUMBA_CACHE_DIR`` into ``numba.config.CACHE_DIR`` on
its own import; if numba was imported first, ``numba.config.CACHE_DIR`` is set
directly, which its cache locator reads when a kernel module is imported).
Inside that directory numba keeps one folder per package location
(``huddle_env_<sha1 of the folder>``), so two checkouts never share entries.

:func:`announce_if_cold` is called when a simulation is built: if some kernel
module has no index file (``<module>.<function>-<line>.py<ver>.nbi``) at least
as new as its source, it prints ``huddle_env: compiling kernels, once, ~20 s
(cache <dir>)`` to stderr, once per process. The check is a directory listing,
no numba call.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

#: the package's modules with cached kernels (their index files mark a warm cache)
KERNEL_MODULES = ("bodies", "coupling", "heat", "pressure", "sph", "thermal", "wind")

_PACKAGE_DIR = Path(__file__).resolve().parent
_announced = False


def default_cache_dir() -> Path:
    """The per-user directory: ``$XDG_CACHE_HOME/huddle_env/numba`` or ``~/.cache/huddle_env/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "huddle_env" / "numba"


def configure() -> Path:
    """Point numba's cache at the per-user directory unless ``NUMBA_CACHE_DIR`` is set; return the directory."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    path = Path(user) if user else default_cache_dir()
    if not user:
        os.environ["NUMBA_CACHE_DIR"] = str(path)  # child processes inherit it
    numba = sys.modules.get("numba")
    if numba is not None and not numba.config.CACHE_DIR:  # imported before us: it has read the environment
        numba.config.CACHE_DIR = str(path)
    return path


def cache_dir() -> Path:
    """The directory numba uses now."""
    numba = sys.modules.get("numba")
    if numba is not None and numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR)
    return Path(os.environ.get("NUMBA_CACHE_DIR") or default_cache_dir())


def package_cache_dir() -> Path:
    """This package's folder inside the cache (numba's ``get_suitable_cache_subpath`` of its modules)."""
    sub = str(_PACKAGE_DIR)
    return cache_dir() / f"{_PACKAGE_DIR.name}_{hashlib.sha1(sub.encode()).hexdigest()}"


def is_cold() -> bool:
    """True when some kernel module has no index file at least as new as its source."""
    folder = package_cache_dir()
    try:
        entries = {e.name: e.stat().st_mtime for e in os.scandir(folder) if e.name.endswith(".nbi")}
    except OSError:
        return True
    for mod in KERNEL_MODULES:
        src = _PACKAGE_DIR / f"{mod}.py"
        newest = max((t for n, t in entries.items() if n.startswith(mod + ".")), default=None)
        if newest is None or newest < src.stat().st_mtime:
            return True
    return False


def announce_if_cold() -> bool:
    """Print the compiling line to stderr once per process if the cache is cold; return whether it printed."""
    global _announced
    if _announced:
        return False
    _announced = True
    if not is_cold():
        return False
    print(f"huddle_env: compiling kernels, once, ~20 s (cache {package_cache_dir()})", file=sys.stderr, flush=True)
    return True


#: a scene small enough to run in a fraction of a second once compiled (4 birds, 10 m × 6 m)
_WARM_FIELDS = dict(n_penguins=4, length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0),
                    wind_spinup_time=2.0)


def warm(scene: str = "paper", **fields) -> float:
    """Compile (or load) the kernels a ``scene`` preset runs, in this process, on a tiny copy of it: 35 simulated s,
    past the first wind refresh. Called by a driver before it starts workers, so that they all load the kernels
    from the cache instead of each compiling them. Returns the wall time, s."""
    import time

    from .scene import Scene
    from .simulation import Simulation

    t0 = time.perf_counter()
    Simulation(Scene.preset(scene, **{**_WARM_FIELDS, **fields}), seed=0).run(until=35.0)
    return time.perf_counter() - t0
