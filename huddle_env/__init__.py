"""huddle_env: a coupled fluid–behaviour simulation of emperor-penguin huddling.

Physics modules (``grid``, ``boundaries``, ``wind``, ``heat``, ``sph``,
``thermal``, ``metrics``, ``scene``, ``simulation``) import neither gymnasium
nor pettingzoo; the environments live in ``huddle_v0`` and ``focal``.
"""

import os as _os

# numba's default threading layer spins ~3 ms per parallel loop on this kind of
# machine; the workqueue layer does not. Users may still override it.
_os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

__version__ = "0.1.0"
