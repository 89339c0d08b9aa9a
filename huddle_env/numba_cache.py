"""Where numba keeps the compiled kernels, keyed by their sources, and one line on stderr while they compile.

Every ``@njit(cache=True)`` kernel of the package is cached in one directory per
user, shared by every process (training workers, sweep tasks, test runs), not in
the package's ``__pycache__``. The *base* directory is

* ``$NUMBA_CACHE_DIR`` if the user set it;
* else ``$XDG_CACHE_HOME/huddle_env/numba``, or ``~/.cache/huddle_env/numba``;

and the kernels live in a folder of it named by the sources' digest,
``<base>/src-<digest>`` (``portable-src-<digest>`` in the portable mode), which
:func:`configure` hands to numba (``NUMBA_CACHE_DIR``; the base is passed on to
child processes as ``HUDDLE_NUMBA_CACHE_BASE``). :func:`configure` runs when
``huddle_env`` is imported, before any of its modules imports numba. Inside that
folder numba keeps one folder per source directory (``<dir name>_<sha1 of the
dir>``), so two checkouts never share entries.

**Staleness.** numba invalidates a cached kernel when *its own* file's time
changes, not when a kernel it calls (and inlines) from another module changes:
editing :func:`huddle_env.colony.sph.project_pairs` would leave
:mod:`huddle_env.colony.bodies`' compiled sub-step stale. The digest covers the
sources of every kernel module of the package (every ``.py`` file that defines a
numba kernel), the numba version and the compile mode, so an edit anywhere moves
every kernel to a new folder: nothing compiled from other sources is ever loaded,
even from a process that started before the edit and compiles after it. The
folders this checkout used before are removed when it moves on.

**Portable mode.** ``HUDDLE_PORTABLE=1`` (read at import) compiles every kernel
for a generic x86-64 CPU (``NUMBA_CPU_NAME=generic``) and without ``fastmath``,
so that the compiled float operations are the same on every CPU kind (the
default compiles for the host's vector width with ``fastmath`` in the wind
kernels, and trajectories part across CPU kinds: docs/environment.md,
"Reproducibility").

:func:`announce_if_cold` is called when a simulation is built: if this digest's
folder lacks the kernels of some source directory, it prints one line to stderr,
once per process. The check is a directory listing, no numba call.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

_PACKAGE_DIR = Path(os.path.abspath(__file__)).parent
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
    """SHA-256 of every kernel module's source (path and bytes), this module's, the numba version and the compile mode."""
    h = hashlib.sha256()
    try:
        from importlib.metadata import version

        h.update(version("numba").encode())
    except Exception:  # pragma: no cover - numba is a core dependency
        pass
    h.update(b"portable" if PORTABLE else b"native")
    h.update(Path(__file__).read_bytes())  # variant() decides what some kernels compile
    for path in kernel_sources():
        h.update(path.relative_to(_PACKAGE_DIR).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def default_cache_dir() -> Path:
    """The per-user base directory: ``$XDG_CACHE_HOME/huddle_env/numba`` or ``~/.cache/huddle_env/numba``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "huddle_env" / "numba"


#: the environment variable that carries the base directory to child processes (their NUMBA_CACHE_DIR is the
#: digest's folder)
BASE_VARIABLE = "HUDDLE_NUMBA_CACHE_BASE"


def base_dir() -> Path:
    """The base directory: the one a parent process passed on, else the user's ``NUMBA_CACHE_DIR``, else
    :func:`default_cache_dir`."""
    return Path(os.environ.get(BASE_VARIABLE) or os.environ.get("NUMBA_CACHE_DIR") or default_cache_dir())


def folder_name(digest: str | None = None) -> str:
    """The name of the digest's folder in the base directory."""
    return f"{'portable-' if PORTABLE else ''}src-{(digest or sources_digest())[:16]}"


def configure() -> Path:
    """Point numba's cache at the folder of the sources' digest in the base directory, select the compile mode, and
    remove the folders this checkout used for other sources; return the folder."""
    base = base_dir()
    digest = sources_digest()
    path = base / folder_name(digest)
    os.environ[BASE_VARIABLE] = str(base)
    os.environ["NUMBA_CACHE_DIR"] = str(path)  # child processes inherit it (and the base)
    if PORTABLE:
        os.environ.setdefault("NUMBA_CPU_NAME", "generic")
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: it has read the environment
        numba.config.CACHE_DIR = str(path)
        if PORTABLE:
            numba.config.CPU_NAME = os.environ["NUMBA_CPU_NAME"]
    _forget_other_sources(base, digest)
    return path


def cache_dir() -> Path:
    """The folder numba uses now (the digest's folder once :func:`configure` ran)."""
    numba = sys.modules.get("numba")
    if numba is not None and numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR)
    return Path(os.environ.get("NUMBA_CACHE_DIR") or base_dir() / folder_name())


def _source_dirs() -> list[Path]:
    # numba names a source directory's folder from os.path.abspath of the file (not the resolved path)
    return sorted({Path(os.path.abspath(p)).parent for p in kernel_sources()})


def cache_folder_for(source_dir: Path) -> Path:
    """numba's cache folder for kernels defined in ``source_dir`` (its ``get_suitable_cache_subpath``)."""
    sub = str(source_dir)
    return cache_dir() / f"{source_dir.name}_{hashlib.sha1(sub.encode()).hexdigest()}"


def cache_folders() -> list[Path]:
    """The cache folders of the package's kernel modules, one per source directory."""
    return [cache_folder_for(d) for d in _source_dirs()]


def stamp_path(base: Path | None = None) -> Path:
    """Where this checkout notes the digest it last used (in the base directory)."""
    checkout = hashlib.sha1(os.path.abspath(_PACKAGE_DIR).encode()).hexdigest()
    return (base or base_dir()) / f"huddle_env_{checkout}{'-portable' if PORTABLE else ''}{_STAMP_SUFFIX}"


def _forget_other_sources(base: Path, digest: str) -> None:
    """When this checkout's digest moved on, remove its folders under the digest it used before (other checkouts'
    folders there are kept), and note the new one."""
    stamp = stamp_path(base)
    try:
        before = stamp.read_text().strip()
    except OSError:
        before = ""
    if before == digest:
        return
    if before:
        old = base / folder_name(before)
        for d in _source_dirs():
            shutil.rmtree(old / f"{d.name}_{hashlib.sha1(str(d).encode()).hexdigest()}", ignore_errors=True)
        try:
            old.rmdir()  # only when no other checkout keeps kernels there
        except OSError:
            pass
    try:
        base.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:  # a read-only cache: numba itself will not write there either
        pass


def is_cold() -> bool:
    """True when some source directory of the package's kernels has no index file in the digest's folder (its
    kernels compile in this process)."""
    for folder in cache_folders():
        try:
            if not any(e.name.endswith(".nbi") for e in os.scandir(folder)):
                return True
        except OSError:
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
    print(f"huddle_env: compiling the numba kernels for these sources, once: about {COLD_START_S:g} s on a 2-core "
          f"machine (benchmarks/results/cold_start.md; cache {cache_dir()})", file=sys.stderr, flush=True)
    _report_progress()
    return True


#: wall time of a cold start of the paper scene's first minute on the project's 2-core machine, s (its median in
#: benchmarks/results/cold_start.md, which a test compares with this)
COLD_START_S = 50
#: s between the progress lines while kernels compile
PROGRESS_EVERY_S = 10.0


def _report_progress():
    """While kernels compile in this process: a line on stderr every :data:`PROGRESS_EVERY_S` s with the count
    compiled so far (numba's compile events; a kernel loaded from the cache sends none). Returns the listener."""
    import time

    from numba.core import event

    start = time.perf_counter()
    state = {"n": 0, "last": start}

    class _Progress(event.Listener):
        def on_start(self, ev) -> None:
            pass

        def on_end(self, ev) -> None:
            state["n"] += 1
            now = time.perf_counter()
            if now - state["last"] >= PROGRESS_EVERY_S:
                state["last"] = now
                print(f"huddle_env: compiling: {state['n']} kernels compiled so far, {now - start:.0f} s after the "
                      "compiling line", file=sys.stderr, flush=True)

    listener = _Progress()
    event.register("numba:compile", listener)
    return listener


def variant(func, suffix: str, **calls):
    """A copy of the Python function ``func`` named ``<qualname>_<suffix>``, for a second ``njit`` of one source
    with other flags (``parallel=True``): numba's on-disk cache keys a kernel by its function's qualified name and
    line, not by its flags, so two compilations of one function would load each other's machine code.

    ``calls``: globals of ``func`` the copy sees as other objects (``divergence=divergence_parallel``): a fused
    kernel written once that calls the threaded leaf kernels in its threaded copy. The copy reads ``func``'s
    globals as they are when it is made, with these replaced."""
    import types

    missing = sorted(set(calls) - set(func.__code__.co_names))
    if missing:
        raise ValueError(f"variant({func.__name__}): {missing} are not globals it reads")
    glob = {**func.__globals__, **calls} if calls else func.__globals__
    copy = types.FunctionType(func.__code__.replace(co_name=f"{func.__name__}_{suffix}"), glob,
                              f"{func.__name__}_{suffix}", func.__defaults__, func.__closure__)
    copy.__qualname__ = f"{func.__qualname__}_{suffix}"
    copy.__doc__ = func.__doc__
    copy.__module__ = func.__module__
    return copy
