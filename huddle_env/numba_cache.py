"""Where numba keeps the compiled kernels, when they are stale, and one line on stderr while they compile.

Every ``@njit(cache=True)`` kernel of the package is cached in one directory per
user, shared by every process (training workers, sweep tasks, test runs), not in
the package's ``__pycache__``:

* ``$NUMBA_CACHE_DIR`` if the user set it (numba's own variable, left alone);
* else ``$XDG_CACHE_HOME/huddle_env/numba``, or ``~/.cache/huddle_env/numba``;
* in the portable mode (``HUDDLE_PORTABLE=1``) a ``portable`` folder inside it.

:func:`configure` runs when ``huddle_env`` is imported, before any of its modules
imports numba (numba reads ``NUMBA_CACHE_DIR`` into ``numba.config.CACHE_DIR`` on
its own import; if numba was imported first, ``numba.config.CACHE_DIR`` is set
directly, which its cache locator reads when a kernel module is imported).
Inside that directory numba keeps one folder per source directory
(``<dir name>_<sha1 of the dir>``), so two checkouts never share entries.

**Staleness.** numba invalidates a cached kernel when *its own* file's time
changes, not when a kernel it calls (and inlines) from another module changes:
editing :func:`huddle_env.colony.sph.project_pairs` would leave
:mod:`huddle_env.colony.bodies`' compiled sub-step stale. So :func:`configure`
hashes the sources of every kernel module of the package (every ``.py`` file
that defines a numba kernel), with the numba version and the compile mode, and
when the digest differs from the one stored beside the cache it deletes the
package's cached kernels: an edit anywhere recompiles everything once.

**Portable mode.** ``HUDDLE_PORTABLE=1`` (read at import) compiles every kernel
for a generic x86-64 CPU (``NUMBA_CPU_NAME=generic``) and without ``fastmath``,
so that the float operations are the same on every CPU kind (the default
compiles for the host's vector width with ``fastmath`` in the wind kernels,
and trajectories part across CPU kinds: docs/accuracy.md, "Reproducibility").

:func:`announce_if_cold` is called when a simulation is built: if the cache is
stale or some kernel module has no index file, it prints one line to stderr,
once per process. The check is a hash of the sources and a directory listing,
no numba call.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent
_announced = False

#: ``HUDDLE_PORTABLE=1``: generic CPU target and no fastmath (see the module docstring)
PORTABLE = os.environ.get("HUDDLE_PORTABLE", "0") not in ("", "0")
#: the ``fastmath`` flag of the kernels that use it (off in the portable mode)
FASTMATH = not PORTABLE
#: suffix of the stamp file that holds the digest of the kernel sources
_STAMP_SUFFIX = ".sources-sha256"


def kernel_sources() -> list[Path]:
    """The package's modules that define numba kernels (``njit``), sorted."""
    out = []
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        if path.name == Path(__file__).name:
            continue
        text = path.read_text(encoding="utf-8")
        if "njit" in text:
            out.append(path)
    return out


def sources_digest() -> str:
    """SHA-256 of every kernel module's source (path and bytes), the numba version and the compile mode."""
    h = hashlib.sha256()
    try:
        from importlib.metadata import version

        h.update(version("numba").encode())
    except Exception:  # pragma: no cover - numba is a core dependency
        pass
    h.update(b"portable" if PORTABLE else b"native")
    for path in kernel_sources():
        h.update(path.relative_to(_PACKAGE_DIR).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def default_cache_dir() -> Path:
    """The per-user directory: ``$XDG_CACHE_HOME/huddle_env/numba`` or ``~/.cache/huddle_env/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "huddle_env" / "numba"


def configure() -> Path:
    """Point numba's cache at the per-user directory unless ``NUMBA_CACHE_DIR`` is set, select the compile mode,
    and clear the package's cached kernels if their sources changed (:func:`clear_if_stale`); return the directory."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    path = Path(user) if user else default_cache_dir()
    if PORTABLE:
        path = path / "portable"
        os.environ.setdefault("NUMBA_CPU_NAME", "generic")
    if not user or PORTABLE:
        os.environ["NUMBA_CACHE_DIR"] = str(path)  # child processes inherit it
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: it has read the environment
        if not numba.config.CACHE_DIR or PORTABLE:
            numba.config.CACHE_DIR = str(path)
        if PORTABLE:
            numba.config.CPU_NAME = os.environ["NUMBA_CPU_NAME"]
    clear_if_stale()
    return path


def cache_dir() -> Path:
    """The directory numba uses now."""
    numba = sys.modules.get("numba")
    if numba is not None and numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR)
    return Path(os.environ.get("NUMBA_CACHE_DIR") or default_cache_dir())


def cache_folder_for(source_dir: Path) -> Path:
    """numba's cache folder for kernels defined in ``source_dir`` (its ``get_suitable_cache_subpath``)."""
    sub = str(source_dir)
    return cache_dir() / f"{source_dir.name}_{hashlib.sha1(sub.encode()).hexdigest()}"


def cache_folders() -> list[Path]:
    """The cache folders of the package's kernel modules, one per source directory."""
    return [cache_folder_for(d) for d in sorted({p.parent for p in kernel_sources()})]


def package_cache_dir() -> Path:
    """The cache folder of the package's top-level directory (:func:`cache_folders` lists them all)."""
    return cache_folder_for(_PACKAGE_DIR)


def stamp_path() -> Path:
    return cache_dir() / f"huddle_env_{hashlib.sha1(str(_PACKAGE_DIR).encode()).hexdigest()}{_STAMP_SUFFIX}"


def is_stale() -> bool:
    """True when the digest stored beside the cache is missing or is not the sources' digest now."""
    try:
        return stamp_path().read_text().strip() != sources_digest()
    except OSError:
        return True


def clear_if_stale() -> bool:
    """If the kernel sources changed since the cache was written, delete the package's cached kernels (index and
    data files older than now, so that a process compiling beside this one keeps what it writes) and store the new
    digest. Returns whether it cleared."""
    if not is_stale():
        return False
    now = time.time()
    for folder in cache_folders():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            if e.name.endswith((".nbi", ".nbc")):
                try:
                    if e.stat().st_mtime <= now:
                        os.unlink(e.path)
                except OSError:
                    pass
    stamp = stamp_path()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
        tmp.write_text(sources_digest() + "\n")
        os.replace(tmp, stamp)
    except OSError:  # a read-only cache: numba itself will not write there either
        pass
    return True


def is_cold() -> bool:
    """True when the cache is stale or some kernel module has no index file at least as new as its source."""
    if is_stale():
        return True
    listing: dict[Path, dict[str, float]] = {}
    for src in kernel_sources():
        folder = cache_folder_for(src.parent)
        if folder not in listing:
            try:
                listing[folder] = {e.name: e.stat().st_mtime for e in os.scandir(folder) if e.name.endswith(".nbi")}
            except OSError:
                return True
        entries = listing[folder]
        newest = max((t for n, t in entries.items() if n.startswith(src.stem + ".")), default=None)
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
    print(f"huddle_env: compiling the numba kernels, once per checkout: a minute or more "
          f"(benchmarks/results/cold_start.md; cache {cache_dir()})", file=sys.stderr, flush=True)
    return True
