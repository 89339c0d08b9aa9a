"""The integer codes the heat kernels read: boundary kinds, limiters."""

from __future__ import annotations

from huddle_env.flow.boundaries import Boundary, Inflow, Outflow, Periodic, Wall

ADVECTION_SCHEMES = ("limited", "limited_lw", "upwind", "implicit")


LIMITERS = ("koren", "van_leer", "mc")


#: the limited schemes' face-value limiter: mc, the least diffusive (benchmarks/results/heat_advection.md)
DEFAULT_LIMITER = "mc"


LIMITER_CODE = {name: k + 1 for k, name in enumerate(LIMITERS)}  # 0 = no limiter (upwind)


# boundary codes of the kernels
PERIODIC, WALL, INFLOW, OUTFLOW = 0, 1, 2, 3


def boundary_code(spec: Boundary) -> int:
    if isinstance(spec, Periodic):
        return PERIODIC
    if isinstance(spec, Wall):
        return WALL
    if isinstance(spec, Inflow):
        return INFLOW
    if isinstance(spec, Outflow):
        return OUTFLOW
    raise ValueError(f"unknown boundary spec {spec!r}")
