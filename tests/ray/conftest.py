"""Tests that need Ray (``pip install -e ".[ray,test]"``): marked ``ray``, deselected by the default run.

    python -m pytest -m ray tests/ray -p no:cacheprovider
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def pytest_ignore_collect(collection_path, config):
    """Not collected at all (Ray not even imported) unless the run selects ``-m ray``."""
    expr = config.getoption("markexpr") or ""
    if collection_path.suffix == ".py" and collection_path.name.startswith("test_") and \
            ("ray" not in expr or "not ray" in expr):
        return True
    return None


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).parent
    for item in items:
        if here in Path(item.fspath).parents:
            item.add_marker(pytest.mark.ray)


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray node with 2 CPUs for the session; its workers import this checkout (tests.ray._cells)."""
    ray = pytest.importorskip("ray")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
    os.environ.pop("RAY_ADDRESS", None)
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", object_store_memory=100 * 2 ** 20)
    yield ray
    ray.shutdown()
