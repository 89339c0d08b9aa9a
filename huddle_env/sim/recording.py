"""A run's recording: metrics and snapshots at a fixed interval of simulated time (:meth:`Simulation.record`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Recording:
    """Time series of metrics and snapshots kept by :meth:`Simulation.record`."""

    every: float
    next_time: float = 0.0
    times: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    t_wc: list = field(default_factory=list)
    heat_loss: list = field(default_factory=list)
    wind_speed: list = field(default_factory=list)
    air_temperature: list = field(default_factory=list)
    snapshot_stride: int = 1

    def wind_directions(self) -> np.ndarray:
        """(T, 2) unit vectors the far-field wind blew toward at each frame (its ``wind_direction_deg`` column):
        the per-frame wind of huddle_env.analysis.class_history, perimeter_flow and huddle_drift."""
        rad = np.radians(np.array([row["wind_direction_deg"] for row in self.rows], dtype=float))
        return np.column_stack([np.cos(rad), np.sin(rad)])

    def frame_offsets(self) -> np.ndarray:
        """(T, 2) offsets of the simulation's frame on the ground at each frame, m (its ``frame_offset_x_m`` and
        ``frame_offset_y_m`` columns; zeros unless the frame follows the colony, ``Scene.follow_colony``)."""
        return np.array([[row.get("frame_offset_x_m", 0.0), row.get("frame_offset_y_m", 0.0)] for row in self.rows],
                        dtype=float).reshape(-1, 2)

    def ground_positions(self) -> np.ndarray:
        """(T, N, 2) positions on the ground, m: each frame's positions + its frame offset (the positions
        themselves are in the simulation's frame, which follows the colony on open ice). What a huddle's drift
        is measured on."""
        return np.array(self.positions, dtype=float) + self.frame_offsets()[:, None, :]

    def save(self, path: str | Path) -> Path:
        """Write everything to an ``.npz`` (metric columns as ``metric_<name>`` arrays; ``positions`` in the
        simulation's frame, ``ground_positions`` on the ground: :meth:`ground_positions`)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = sorted({k for row in self.rows for k, v in row.items() if np.isscalar(v)})
        arrays = {f"metric_{k}": np.array([row.get(k, np.nan) for row in self.rows], dtype=float) for k in cols}
        np.savez_compressed(path, times=np.array(self.times), positions=np.array(self.positions),
                            ground_positions=self.ground_positions(),
                            t_wc=np.array(self.t_wc), heat_loss=np.array(self.heat_loss),
                            wind_speed=np.array(self.wind_speed), air_temperature=np.array(self.air_temperature),
                            **arrays)  # type: ignore[arg-type]  # numpy's stub: a ** key could be allow_pickle
        return path
