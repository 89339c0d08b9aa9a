"""Shared fixtures: tiny scenes that run in well under a second per episode."""

from __future__ import annotations

#: a tiny training scene: 4 penguins in a 10 m x 6 m box at 0.5 m
#: (with the strong drive slope 0.02 (m/s²)/°C: birds walk at the cap, so seconds of simulated
#: time exercise motion, contacts and the moving obstacle mask; the calibrated 4e-4 takes minutes)
TINY_SCENE = dict(scene="training", n_penguins=4, length_x=10.0, length_y=6.0,
                  placement_region=(2.0, 7.0, 1.0, 5.0), wind_spinup_time=2.0, drive_slope=0.02)
#: env keywords for the tiny scene: 1 s decisions, 6 decisions an episode
TINY_ENV = dict(TINY_SCENE, decision_interval=1.0, max_cycles=6)

#: the tiny scene on open ice: a 10 m field and a 6 m fringe band, periodic both ways, birds kept 2 m off the band
#: and the seam
TINY_OPEN_ICE_ENV = dict(scene="open_ice", n_penguins=4, length_x=16.0, length_y=8.0, fringe_length=6.0,
                         grid_spacing=0.5, placement_region=(3.0, 7.0, 3.0, 5.0), wind_spinup_time=2.0,
                         drive_slope=0.02, decision_interval=1.0, max_cycles=6)


def framed_checkpoint(meta: dict, arrays: dict) -> bytes:
    """A checkpoint file's bytes made from (meta, arrays) by hand, as ``huddle_env.sim.checkpoint.write`` frames
    them (magic, version, length, SHA-256, the zip): for tests that store a state the writer would not."""
    import hashlib
    import io
    import json
    import zipfile

    import numpy as np

    from huddle_env.sim import checkpoint

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("state.json", json.dumps(meta))
        for name, arr in arrays.items():
            member = io.BytesIO()
            np.save(member, np.asarray(arr), allow_pickle=False)
            zf.writestr(name + ".npy", member.getvalue())
    payload = buf.getvalue()
    return (checkpoint.CHECKPOINT_MAGIC + bytes([checkpoint.CHECKPOINT_VERSION]) + len(payload).to_bytes(8, "little")
            + hashlib.sha256(payload).digest() + payload)
