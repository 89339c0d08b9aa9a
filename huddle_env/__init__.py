"""huddle_env: a coupled fluid–behaviour simulation of emperor-penguin huddling.

Physics modules (``grid``, ``boundaries``, ``wind``, ``heat``, ``sph``,
``thermal``, ``metrics``, ``scene``, ``simulation``) import neither gymnasium
nor pettingzoo; the environments live in ``huddle_v0`` and ``focal``.
"""

__version__ = "0.1.0"
