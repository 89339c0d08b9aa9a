"""numba's cache lives in one per-user directory (or NUMBA_CACHE_DIR), in a folder named by the kernel sources'
digest (numba itself tracks only the file of the kernel it loads, not the kernels it inlined), and a cold cache is
announced once."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from huddle_env import numba_cache

ROOT = Path(__file__).resolve().parents[1]

#: import the package, compile one small cached kernel (thermal), print where its cache folder is
CHILD = """
import numpy as np
from huddle_env.colony import thermal
from huddle_env import numba_cache
from pathlib import Path
thermal.wind_chill_and_heat_loss(np.full(3, -20.0), np.full(3, 5.0), 37.0, 1.0, 0.1)
print(numba_cache.cache_folder_for(Path(thermal.__file__).resolve().parent))
"""


def _child_env(root: Path = ROOT, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "HUDDLE_PORTABLE", numba_cache.BASE_VARIABLE)}
    env["PYTHONPATH"] = str(root)
    env.update(extra)
    return env


def _run(env: dict[str, str], code: str = CHILD, cwd: Path | None = None) -> str:
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300,
                         cwd=cwd)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_kernels_cached_in_the_user_cache_dir(tmp_path):
    """Without NUMBA_CACHE_DIR the index files land in $XDG_CACHE_HOME/huddle_env/numba/src-<digest>/<dir>_<hash>."""
    folder = Path(_run(_child_env(XDG_CACHE_HOME=str(tmp_path))))
    assert folder.parent == tmp_path / "huddle_env" / "numba" / numba_cache.folder_name()
    assert folder.name.startswith("colony_")
    assert list(folder.glob("thermal._chill_and_loss-*.nbi")), sorted(os.listdir(folder))


def test_numba_cache_dir_wins(tmp_path):
    """A user's NUMBA_CACHE_DIR is the base the kernels are cached under."""
    mine = tmp_path / "mine"
    folder = Path(_run(_child_env(XDG_CACHE_HOME=str(tmp_path / "xdg"), NUMBA_CACHE_DIR=str(mine))))
    assert folder.parent == mine / numba_cache.folder_name()
    assert list(folder.glob("thermal._chill_and_loss-*.nbi"))
    assert not (tmp_path / "xdg").exists()


def test_default_dir_is_home_cache_without_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert numba_cache.default_cache_dir() == tmp_path / ".cache" / "huddle_env" / "numba"


def test_kernel_sources_are_every_module_with_a_kernel():
    found = {p.relative_to(ROOT / "huddle_env").as_posix() for p in numba_cache.kernel_sources()}
    assert {"colony/bodies.py", "colony/sph.py", "colony/relocation.py", "coupling.py", "flow/pressure.py",
            "flow/wind/projection.py", "flow/heat/implicit.py"} <= found
    for path in (ROOT / "huddle_env").rglob("*.py"):
        rel = path.relative_to(ROOT / "huddle_env").as_posix()
        if path.name != "numba_cache.py" and ("@njit" in path.read_text() or "nb.njit" in path.read_text()):
            assert rel in found, rel


#: two kernel modules of a copied package: the second calls (and numba inlines into its machine code) the first
PROBE_A = "from numba import njit\n\n\n@njit(cache=True)\ndef value():\n    return {value}\n"
PROBE_B = ("from numba import njit\n\nfrom huddle_env.colony.probe_a import value\n\n\n@njit(cache=True)\n"
           "def twice():\n    return 2.0 * value()\n")
PROBE_CHILD = "import huddle_env\nfrom huddle_env.colony.probe_b import twice\nprint(twice())\n"


def test_an_edit_to_a_called_kernel_recompiles_its_callers(tmp_path):
    """Edit a kernel in a copy of the package: a fresh process computes with the edit, although the caller's own
    file did not change (numba alone would load the caller's stale machine code from its cache)."""
    pkg = tmp_path / "src" / "huddle_env"
    shutil.copytree(ROOT / "huddle_env", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "colony" / "probe_a.py").write_text(PROBE_A.format(value="1.5"))
    (pkg / "colony" / "probe_b.py").write_text(PROBE_B)
    env = _child_env(tmp_path / "src", NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert _run(env, PROBE_CHILD, cwd=tmp_path) == "3.0"
    assert _run(env, PROBE_CHILD, cwd=tmp_path) == "3.0"  # loaded from the cache
    caller_index = list((tmp_path / "cache").glob("src-*/colony_*/probe_b.twice-*.nbi"))
    assert caller_index, "the caller was not cached"
    (pkg / "colony" / "probe_a.py").write_text(PROBE_A.format(value="4.0"))
    assert _run(env, PROBE_CHILD, cwd=tmp_path) == "8.0"


def test_digest_follows_every_kernel_source(monkeypatch, tmp_path):
    pkg = tmp_path / "huddle_env"
    shutil.copytree(ROOT / "huddle_env", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(numba_cache, "_PACKAGE_DIR", pkg)
    before = numba_cache.sources_digest()
    sph = pkg / "colony" / "sph.py"
    sph.write_text(sph.read_text() + "\n# an edit\n")
    assert numba_cache.sources_digest() != before


def test_a_child_process_keeps_its_parents_folder(tmp_path):
    """The base passes to child processes (a worker started by the package), so they share the parent's folder,
    in the portable mode too."""
    code = ("import os, subprocess, sys\nimport huddle_env\nfrom huddle_env import numba_cache\n"
            "child = subprocess.run([sys.executable, '-c', 'import huddle_env; from huddle_env import numba_cache; "
            "print(numba_cache.cache_dir())'], capture_output=True, text=True, env=os.environ).stdout.strip()\n"
            "print(numba_cache.cache_dir() == __import__('pathlib').Path(child))\n")
    for portable in ("0", "1"):
        out = _run(_child_env(XDG_CACHE_HOME=str(tmp_path), HUDDLE_PORTABLE=portable), code)
        assert out == "True", (portable, out)


@pytest.fixture
def fake_cache(monkeypatch, tmp_path):
    """A digest folder in tmp_path with an index file in every source directory's folder."""
    monkeypatch.setattr(numba_cache, "cache_dir", lambda: tmp_path / numba_cache.folder_name())
    for folder in numba_cache.cache_folders():
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "kernel._kernel-10.py311.nbi").write_bytes(b"")
    return tmp_path


def test_cold_detection(fake_cache):
    assert not numba_cache.is_cold()
    victim = numba_cache.cache_folders()[0] / "kernel._kernel-10.py311.nbi"
    victim.unlink()  # a source directory whose kernels are not cached: they compile
    assert numba_cache.is_cold()


def test_cold_detection_empty(monkeypatch, tmp_path):
    monkeypatch.setattr(numba_cache, "cache_dir", lambda: tmp_path / "absent")
    assert numba_cache.is_cold()


def test_moving_on_removes_this_checkouts_old_folders_only(tmp_path):
    base = tmp_path / "base"
    old = base / numba_cache.folder_name("0" * 64)
    mine = [old / f.name for f in numba_cache.cache_folders()]
    for f in mine:
        f.mkdir(parents=True)
        (f / "k.nbi").write_bytes(b"")
    other = old / "someone_else_0123"
    other.mkdir()
    numba_cache.stamp_path(base).write_text("0" * 64)
    numba_cache._forget_other_sources(base, numba_cache.sources_digest())
    assert not any(f.exists() for f in mine) and other.exists()
    assert numba_cache.stamp_path(base).read_text().strip() == numba_cache.sources_digest()


def test_announced_once_per_process(fake_cache, monkeypatch, capsys):
    (numba_cache.cache_folders()[-1] / "kernel._kernel-10.py311.nbi").unlink()
    monkeypatch.setattr(numba_cache, "_announced", False)
    assert numba_cache.announce_if_cold()
    assert not numba_cache.announce_if_cold()
    err = capsys.readouterr().err
    assert err.count("compiling the numba kernels") == 1 and str(fake_cache) in err
    assert "cold_start.md" in err


def test_warm_cache_is_silent(fake_cache, monkeypatch, capsys):
    monkeypatch.setattr(numba_cache, "_announced", False)
    assert not numba_cache.announce_if_cold()
    assert capsys.readouterr().err == ""


def test_compiling_line_is_followed_by_progress(monkeypatch, capsys):
    import numba
    from numba.core import event

    monkeypatch.setattr(numba_cache, "PROGRESS_EVERY_S", 0.0)
    listener = numba_cache._report_progress()

    @numba.njit
    def _fresh(x):  # compiled here: one compile event
        return x * 3 + 1

    try:
        assert _fresh(2) == 7
    finally:
        event.unregister("numba:compile", listener)
    err = capsys.readouterr().err
    assert "huddle_env: compiling: " in err and "kernels compiled" in err


def test_compiling_line_states_the_measured_cold_start():
    """COLD_START_S is the paper scene's cold-start median wall time in cold_start.md, rounded to 5 s."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "cold_start.md").read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| **paper scene: cold median**"))
    wall = float(row.split("|")[4].strip().strip("*"))
    assert numba_cache.COLD_START_S == 5 * round(wall / 5)


def test_every_kernel_has_its_own_cache_entry():
    """numba's on-disk cache keys a kernel by its function's module, qualified name and first line, not by its
    flags: two njit of one Python function (a serial and a parallel variant) would load each other's machine code.
    Every dispatcher of the package's kernel modules is keyed apart (numba_cache.variant makes the copies)."""
    import importlib

    from numba.core.registry import CPUDispatcher

    keys: dict[tuple, str] = {}
    root = numba_cache._PACKAGE_DIR.parent
    for path in numba_cache.kernel_sources():
        name = ".".join(path.relative_to(root).with_suffix("").parts)
        module = importlib.import_module(name)
        for attr, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                f = obj.py_func
                key = (f.__code__.co_filename, f.__qualname__, f.__code__.co_firstlineno)
                assert key not in keys or keys[key] == attr, f"{name}: {attr} and {keys[key]} share a cache entry"
                keys.setdefault(key, attr)
    assert len(keys) > 20


def _double(x):
    return 2 * x


def _calls_double(x):
    return _double(x) + 1


def test_variant_sees_the_calls_it_is_given_and_refuses_names_the_function_does_not_read():
    """numba_cache.variant(func, suffix, name=obj): the copy reads obj where func reads the global name (how a
    fused kernel's threaded copy calls the threaded leaf kernels); func itself is unchanged; a name func does not
    read is refused."""
    copy = numba_cache.variant(_calls_double, "triple", _double=lambda x: 3 * x)
    assert (copy(2), _calls_double(2)) == (7, 5)
    assert copy.__qualname__ == "_calls_double_triple" and copy.__code__.co_name == "_calls_double_triple"
    with pytest.raises(ValueError, match="not globals it reads"):
        numba_cache.variant(_calls_double, "x", _triple=_double)
