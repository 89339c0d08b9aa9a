"""The three jobs as console scripts: ``huddle-rollout``, ``huddle-train``, ``huddle-evaluate`` (pyproject.toml).

Each entry point resolves, its parser answers ``--help`` under the script's name, and the modules it needs are
in the installed package set (``pip install .`` puts them in site-packages, so the scripts run from anywhere).
"""

from __future__ import annotations

import fnmatch
import importlib
import json
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SCRIPTS = PYPROJECT["project"]["scripts"]


def test_the_three_jobs_are_console_scripts():
    assert set(SCRIPTS) == {"huddle-rollout", "huddle-train", "huddle-evaluate"}


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_entry_point_modules_are_installed_packages(name):
    module = SCRIPTS[name].split(":")[0]
    include = PYPROJECT["tool"]["setuptools"]["packages"]["find"]["include"]
    assert any(fnmatch.fnmatch(module.split(".")[0], pat) for pat in include), (module, include)


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_entry_point_answers_help_under_its_own_name(name, monkeypatch, capsys):
    module, func = SCRIPTS[name].split(":")
    if module.startswith("agents"):
        pytest.importorskip("stable_baselines3")
    mod = importlib.import_module(module)
    assert callable(getattr(mod, func))
    monkeypatch.setattr(sys, "argv", [f"/somewhere/bin/{name}", "--help"])
    with pytest.raises(SystemExit) as info:
        getattr(mod, func)()
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: {name} ")
    assert "--out" in out


def test_rollout_entry_point_runs_and_exits_zero(monkeypatch, tmp_path, capsys):
    """The console script's function returns 0 (``sys.exit(cli())`` is success), not main's summary dict."""
    from baselines.rollout import cli

    out = tmp_path / "r"
    monkeypatch.setattr(sys, "argv", ["huddle-rollout", "--scene", "training", "--penguins", "3", "--minutes", "0.2",
                                      "--no-progress", "--out", str(out), "--set", "length_x=10.0", "length_y=6.0",
                                      "placement_region=(2,7,1,5)", "wind_spinup_time=2.0"])
    assert cli() == 0
    assert json.loads((out / "summary.json").read_text())["n_penguins"] == 3
