"""numba's cache lives in one per-user directory (or NUMBA_CACHE_DIR), and a cold cache is announced once."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from huddle_env import numba_cache

ROOT = Path(__file__).resolve().parents[1]

#: import the package, compile one small cached kernel (thermal), print where the cache is
CHILD = """
import numpy as np
from huddle_env.colony import thermal
from huddle_env import numba_cache
thermal.wind_chill_and_heat_loss(np.full(3, -20.0), np.full(3, 5.0), 37.0, 1.0, 0.1)
print(numba_cache.package_cache_dir())
"""


def _child_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env["PYTHONPATH"] = str(ROOT)
    env.update(extra)
    return env


def _run(env: dict[str, str]) -> str:
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_kernels_cached_in_the_user_cache_dir(tmp_path):
    """Without NUMBA_CACHE_DIR the index files land in $XDG_CACHE_HOME/huddle_env/numba/huddle_env_<hash>."""
    folder = Path(_run(_child_env(XDG_CACHE_HOME=str(tmp_path))))
    assert folder.parent == tmp_path / "huddle_env" / "numba"
    assert folder.name.startswith("huddle_env_")
    assert list(folder.glob("thermal._chill_and_loss-*.nbi")), sorted(os.listdir(folder))


def test_numba_cache_dir_wins(tmp_path):
    """A user's NUMBA_CACHE_DIR is numba's own setting and stays in force."""
    mine = tmp_path / "mine"
    folder = Path(_run(_child_env(XDG_CACHE_HOME=str(tmp_path / "xdg"), NUMBA_CACHE_DIR=str(mine))))
    assert folder.parent == mine
    assert list(folder.glob("thermal._chill_and_loss-*.nbi"))
    assert not (tmp_path / "xdg").exists()


def test_default_dir_is_home_cache_without_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert numba_cache.default_cache_dir() == tmp_path / ".cache" / "huddle_env" / "numba"


@pytest.fixture
def fake_cache(monkeypatch, tmp_path):
    """A package cache folder in tmp_path, with an index file per kernel module, newer than the sources."""
    monkeypatch.setattr(_numba_cache, "cache_dir", lambda: tmp_path)
    folder = numba_cache.package_cache_dir()
    folder.mkdir(parents=True)
    newest_src = max((ROOT / "huddle_env" / f"{m}.py").stat().st_mtime for m in numba_cache.KERNEL_MODULES)
    for m in numba_cache.KERNEL_MODULES:
        f = folder / f"{m}._kernel-10.py311.nbi"
        f.write_bytes(b"")
        os.utime(f, (newest_src + 10, newest_src + 10))
    return folder


def test_cold_detection(fake_cache):
    assert not numba_cache.is_cold()
    old = fake_cache / "wind._kernel-10.py311.nbi"
    os.utime(old, (0, 0))  # an index older than its source: numba will recompile
    assert numba_cache.is_cold()
    old.unlink()
    assert numba_cache.is_cold()


def test_cold_detection_empty(monkeypatch, tmp_path):
    monkeypatch.setattr(_numba_cache, "cache_dir", lambda: tmp_path / "absent")
    assert numba_cache.is_cold()


def test_announced_once_per_process(fake_cache, monkeypatch, capsys):
    (fake_cache / "heat._kernel-10.py311.nbi").unlink()
    monkeypatch.setattr(_numba_cache, "_announced", False)
    assert numba_cache.announce_if_cold()
    assert not numba_cache.announce_if_cold()
    err = capsys.readouterr().err
    assert err.count("compiling kernels, once") == 1 and str(fake_cache) in err


def test_warm_cache_is_silent(fake_cache, monkeypatch, capsys):
    monkeypatch.setattr(_numba_cache, "_announced", False)
    assert not numba_cache.announce_if_cold()
    assert capsys.readouterr().err == ""
