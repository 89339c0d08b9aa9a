"""The machine line every benchmark table starts with (CPU model, cores, Python, numba, the package's commit)."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The package's commit (short hash, ``+changes`` when the tree differs from it), or ``unknown``."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"
    return (head + ("+changes" if dirty else "")) if head else "unknown"


def machine() -> str:
    """``"<CPU model>, <n> cores, Python <version>, numba <version>; commit <hash>, <date>"`` (model from
    ``lscpu``, else ``platform.processor()``)."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")
    except OSError:
        model = platform.processor()
    try:
        import numba

        nb = f", numba {numba.__version__}"
    except ImportError:  # pragma: no cover - a core dependency
        nb = ""
    return (f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}{nb}; commit {commit()}, "
            f"{datetime.date.today().isoformat()}")
