"""Compile (or load) the kernels a scene runs before workers start, so that they load them from the cache."""

from __future__ import annotations

import time

from huddle_env.scene import Scene
from huddle_env.sim.simulation import Simulation

#: a scene small enough to run in a fraction of a second once compiled (4 birds, 10 m × 6 m)
WARM_FIELDS = dict(n_penguins=4, length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0),
                   wind_spinup_time=2.0)


def warm_kernels(scene: str = "paper", **fields) -> float:
    """Compile (or load) the kernels a ``scene`` preset runs, in this process, on a tiny copy of it: 35 simulated s,
    past the first wind refresh. Called by a driver before it starts workers, so that they all load the kernels
    from the cache instead of each compiling them. Returns the wall time, s."""
    t0 = time.perf_counter()
    Simulation(Scene.preset(scene, **{**WARM_FIELDS, **fields}), seed=0).run(until=35.0)
    return time.perf_counter() - t0
