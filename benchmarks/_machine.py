"""The machine line every benchmark table starts with (CPU model, cores, Python)."""

from __future__ import annotations

import os
import platform
import subprocess


def machine() -> str:
    """``"<CPU model>, <n> cores, Python <version>"`` (model from ``lscpu``, else ``platform.processor()``)."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")
    except OSError:
        model = platform.processor()
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"
