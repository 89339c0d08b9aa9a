"""huddle_env: a coupled fluid–behaviour simulation of emperor-penguin huddling.

Layout (docs/environment.md, "Layout"): ``flow`` (grid, boundaries, pressure, wind, air
temperature), ``colony`` (SPH perception, bodies, thermal exposure, placement, relocation),
``coupling`` (the grid and the birds), ``scene`` (every parameter's one home), ``sim``
(simulation, checkpoints, recordings), ``analysis`` (measures, rendering), ``envs``
(PettingZoo and Gymnasium environments, observations, policies), ``tools`` (README
generation, CLI plumbing, sweeps). The physics imports neither gymnasium nor pettingzoo;
the environments are registered here as ``huddle-v0`` (PettingZoo, :mod:`huddle_env.huddle_v0`)
and ``huddle_env/HuddleFocal-v0`` (Gymnasium).
"""

import os as _os

# the threaded kernels (huddle_env.threads) hand off to OpenMP in ~2 us a region, to numba's workqueue layer in
# ~90 us (benchmarks/results/threads.md): OpenMP first where numba finds it. Only a process that runs threaded
# starts a pool (a worker process runs serial kernels). Users may still set NUMBA_THREADING_LAYER.
_os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

# compiled kernels in one per-user cache shared by every process (huddle_env/numba_cache.py)
from huddle_env import numba_cache

numba_cache.configure()

__version__ = "0.1.0"


def __getattr__(name: str):
    # lazy: ``import huddle_env.scene`` must not pull in numba kernels or gymnasium
    if name == "Scene":
        from huddle_env.scene import Scene

        return Scene
    if name in ("Simulation", "REFERENCE_NUMERICS", "Recording"):
        from huddle_env.sim import simulation

        return getattr(simulation, name)
    if name in ("CheckpointError", "NumericalInstabilityError"):
        from huddle_env import errors

        return getattr(errors, name)
    raise AttributeError(f"module 'huddle_env' has no attribute {name!r}")


def _register() -> None:
    try:
        import gymnasium
        import pettingzoo
    except ImportError:  # pragma: no cover - both are core dependencies
        return

    if "huddle_env/HuddleFocal-v0" not in gymnasium.registry:
        gymnasium.register(id="huddle_env/HuddleFocal-v0", entry_point="huddle_env.envs.focal:HuddleFocalEnv")
    if "huddle-v0" not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", "huddle-v0", entry_point="huddle_env.huddle_v0:parallel_env")
        pettingzoo.register("aec", "huddle-v0", entry_point="huddle_env.huddle_v0:env")


_register()

__all__ = ["CheckpointError", "NumericalInstabilityError", "REFERENCE_NUMERICS", "Recording", "Scene", "Simulation",
           "__version__"]
