"""How blocked the channel is: the narrowest open cross-section a flow across the domain must pass."""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit


@njit(cache=True)
def narrowest_open_path(open_width):  # pragma: no cover - numba
    """Least total of ``open_width`` (na, nc) over the 8-connected paths of cells from ``[:, 0]`` to
    ``[:, nc − 1]`` (Dijkstra from every cell of ``[:, 0]``): the narrowest open cross-section that a
    flow along the first axis must pass (an 8-connected chain of closed cells blocks the 4-connected
    flux of the faces)."""
    na, nc = open_width.shape
    dist = np.full((na, nc), np.inf)
    heap = [(0.0, 0, 0)]
    heap.pop()
    for i in range(na):
        dist[i, 0] = open_width[i, 0]
        heapq.heappush(heap, (open_width[i, 0], i, 0))
    while len(heap) > 0:
        d, i, j = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        if j == nc - 1:
            return d
        for ii in range(max(i - 1, 0), min(i + 2, na)):
            for jj in range(max(j - 1, 0), min(j + 2, nc)):
                nd = d + open_width[ii, jj]
                if nd < dist[ii, jj]:
                    dist[ii, jj] = nd
                    heapq.heappush(heap, (nd, ii, jj))
    return np.inf
