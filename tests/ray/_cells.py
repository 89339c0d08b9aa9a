"""Cell functions for the sweep tests (imported by Ray workers): flaky, failing, and killable cells."""

from __future__ import annotations

import os
import time
from pathlib import Path

from huddle_env.tools.sweep import rule_cell


def _attempt(cell) -> int:
    """Count this attempt of the cell in its state folder; return the attempt number (1, 2, ...)."""
    folder = Path(cell["state_dir"])
    name = "_".join(f"{k}{v}" for k, v in cell["fields"].items()) + f"_s{cell['seed']}"
    with open(folder / f"{name}.attempts", "a") as fh:
        fh.write(f"{os.getpid()}\n")
    return len((folder / f"{name}.attempts").read_text().split())


def flaky_cell(cell):
    """Raises on its first attempt, then runs the rule."""
    if _attempt(cell) == 1:
        raise RuntimeError("flaky cell: first attempt fails")
    return rule_cell(cell)


def failing_cell(cell):
    """Always raises for air_temperature == 0; the rule otherwise."""
    _attempt(cell)
    if cell["fields"]["air_temperature"] == 0:
        raise RuntimeError("bad cell: air at 0 C")
    return rule_cell(cell)


def killable_cell(cell):
    """The cell air 0 °C, calm, seed 0: on its first attempt, writes its pid to ``<state_dir>/victim.pid`` and waits to be killed; then the rule."""
    f = cell["fields"]
    if _attempt(cell) == 1 and f["air_temperature"] == 0 and f["wind_speed"] == 0 and cell["seed"] == 0:
        pid_file = Path(cell["state_dir"]) / "victim.pid"
        tmp = pid_file.with_suffix(".tmp")
        tmp.write_text(str(os.getpid()))
        tmp.rename(pid_file)  # whole, for the reader
        time.sleep(300)  # the test kills this process
        raise RuntimeError("not killed")
    return rule_cell(cell)
