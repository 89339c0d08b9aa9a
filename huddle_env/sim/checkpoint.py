"""Checkpoints of a :class:`~huddle_env.sim.simulation.Simulation` as data: arrays and JSON, no pickle.

A checkpoint file is a frame around an ``.npz`` archive::

    b"HUDDLECK" | version (1 byte) | payload length (8 bytes, little-endian) | SHA-256 of the payload (32 bytes) | payload

The payload is a zip archive in NumPy's ``.npz`` layout, its members stored uncompressed:
``state.json`` (the scene as :meth:`Scene.as_dict`, the scalar state, the random generator's
``bit_generator.state``) and one ``<name>.npy`` per array (float64, C order). ``numpy.load``
opens the payload as it is. Only a regular file is read, and its size is bounded before any byte
is (:func:`max_checkpoint_bytes`, the largest state the limits of :mod:`huddle_env.limits` allow),
then against what its scene needs. The digest only detects damage (anyone can compute it); what keeps
a crafted file from running code is that nothing on the load path can: JSON is parsed with
:func:`json.loads`, each array's header (dtype, shape, byte count) is checked against what the
scene implies before the array is read with ``allow_pickle=False``, and every value is checked
(types, ranges, finiteness, bodies inside the walls; the clock a whole number of coupling steps, the next
wind refresh within one interval of it, speeds and temperatures in range, the exposure recomputed)
before a solver sees it.

What is stored is what evolves: positions, velocities, counters, the temperature field and its
budget, the wind's faces, pressure, predictor buffers, last obstacle mask and forces, the Verlet
list's build positions, the random stream, and the exposure (T_wc, heat loss, ...) the next step
starts from. What follows from the scene is rebuilt: grid, boundaries, Poisson solver, the wind's
face masks, the Verlet pairs (found again from their build positions), the current solid fraction
(from the positions), and the work arrays every step rewrites before reading them. The
continuation is bit for bit (tests/test_checkpoint.py).

Version 1 files (a pickle inside the same frame) are refused: unpickling can run code from the file.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from huddle_env.colony.bodies import BodyIntegrator
from huddle_env.errors import CheckpointError
from huddle_env.flow.heat.solver import HeatSolver
from huddle_env.flow.wind.solver import WindSolver
from huddle_env.validation import read_limited

#: First bytes of a checkpoint file, then the format version.
CHECKPOINT_MAGIC = b"HUDDLECK"
#: Version 2: the ``.npz`` + JSON payload described above (version 1 was a pickle; refused).
CHECKPOINT_VERSION = 2
#: ``state.json`` must declare this format name.
FORMAT = "huddle_env.Simulation"
#: Largest ``state.json`` read, bytes (a checkpoint's is ~3 kB).
MAX_JSON_BYTES = 1 << 20
#: Largest ``.npy`` header accepted, bytes (NumPy writes 128).
MAX_NPY_HEADER = 4096

#: Most archive members read (a checkpoint has at most 27)
MAX_MEMBERS = 64
#: bytes an archive adds per member beyond its data (local header, central directory entry, names, .npy
#: header), an upper bound
MEMBER_OVERHEAD = 512

_HEAD = len(CHECKPOINT_MAGIC) + 1 + 8 + 32
_F8 = np.dtype("<f8")


# --------------------------------------------------------------------------- what is stored
#: archive member names of each component's arrays: a prefix before the component's own names
_PREFIX = {"simulation": "", "heat": "heat_", "wind": "wind_", "bodies": ""}

#: JSON value kinds: "float" (finite), "float>=0", "int>=0", "bool", "str"; "?..." also allows null
_SIM_KEYS = {"time": "float>=0", "n_steps": "int>=0", "wind_refreshes": "int>=0",
             "wind_refreshes_skipped": "int>=0", "inflow_speed": "float>=0", "inflow_changed": "bool",
             "heat_count": "int>=0", "next_refresh": "?float", "wind_direction": "float", "weather_changed": "bool",
             "weather": None, "frame_offset_x": "float", "frame_offset_y": "float", "frame_shifts": "int>=0"}
_HEAT_KEYS = {"time": "float>=0", "released": "float", "outflow": "float", "vertical": "float", "fringe": "float",
              "content0": "float", "ambient": "float", "ambient0": "float", "floor": "float", "floor_active": "bool", "implicit_rounds": "int>=0"}
_WIND_KEYS = {"time": "float>=0", "last_dt": "?float>=0", "umax": "float>=0", "vmax": "float>=0",
              "initial_speed": "float>=0"}
_BODY_KEYS = {"has_list": "bool", "neighbour_builds": "int>=0"}
_RNG_KEYS = {"bit_generator": "str", "state": {"state": "int>=0", "inc": "int>=0"}, "has_uint32": "int>=0",
             "uinteger": "int>=0"}
_TOP_KEYS = {"format": "str", "version": "int>=0", "scene": None, "seed": "?int>=0", "rng": _RNG_KEYS,
             "simulation": _SIM_KEYS, "heat": _HEAT_KEYS, "wind": None, "bodies": _BODY_KEYS}


def _state(sim) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(state.json, arrays) of a simulation: its components' :meth:`state_dict` parts, with the scene, the seed
    and the random stream."""
    bg = sim.rng.bit_generator
    if type(bg) is not np.random.PCG64:
        raise ValueError(f"sim.rng must be a numpy Generator on PCG64 (np.random.default_rng) to be "
                         f"checkpointed; got {type(bg).__name__}")
    meta: dict[str, Any] = {"format": FORMAT, "version": CHECKPOINT_VERSION, "scene": sim.scene.as_dict(),
                            "seed": None if sim.seed is None else int(sim.seed), "rng": bg.state}
    arrays: dict[str, np.ndarray] = {}
    for part, (scalars, values) in sim.state_dict().items():
        meta[part] = scalars
        arrays.update({_PREFIX[part] + name: value for name, value in values.items()})
    return meta, arrays


def _split(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, tuple[Any, dict[str, np.ndarray]]]:
    """The inverse of :func:`_state`'s flattening: component -> (scalars, arrays)."""
    state: dict[str, tuple[Any, dict[str, np.ndarray]]] = {}
    taken: set[str] = set()
    for part, component in (("heat", HeatSolver), ("wind", WindSolver), ("bodies", BodyIntegrator)):
        own = component.STATE_ARRAYS
        names = {name: _PREFIX[part] + name for name in own if _PREFIX[part] + name in arrays}
        state[part] = (meta[part], {name: arrays[member] for name, member in names.items()})
        taken.update(names.values())
    state["simulation"] = (meta["simulation"], {k: v for k, v in arrays.items() if k not in taken})
    return state


def _expected_arrays(cls, scene, meta: dict[str, Any]) -> dict[str, tuple[int, ...] | None]:
    """Member name -> shape every array must have (all float64) for this scene and state (``cls``: the
    :class:`~huddle_env.sim.simulation.Simulation` class, whose ``STATE_ARRAYS`` are its per-penguin arrays)."""
    n = scene.penguins.n_penguins
    nx, ny = scene.domain.shape
    out: dict[str, tuple[int, ...] | None] = {name.lstrip("_"): (n, *tail) for name, tail in cls.STATE_ARRAYS.items()}
    out["relocating"] = (n,)
    out["heat_temperature"] = (nx, ny)
    out["verlet_origin"] = (n, 2) if meta["bodies"]["has_list"] else (0, 2)
    if meta["wind"] is not None:
        out["refreshed_at"] = (n, 2)
        out.update({"wind_up": (nx + 3, ny + 2), "wind_vp": (nx + 2, ny + 3), "wind_us": (nx + 3, ny + 2),
                    "wind_vs": (nx + 2, ny + 3), "wind_pp": (nx + 2, ny + 2), "wind_chi": (nx, ny),
                    # one entry per penalised face: at most every face (checked exactly once the mask is set)
                    "wind_force_u": None, "wind_force_v": None})
    return out


# --------------------------------------------------------------------------- writing
def write(sim, path: str | Path) -> Path:
    """Write ``sim``'s checkpoint to ``path`` (atomically: a temporary file, then a rename)."""
    meta, arrays = _state(sim)
    expected = _expected_arrays(type(sim), sim.scene, meta)
    assert expected.keys() == arrays.keys()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.writestr("state.json", json.dumps(meta, indent=1, sort_keys=True))
        for name, arr in arrays.items():
            a = np.asarray(arr)
            if a.dtype != np.float64 or (expected[name] is not None and a.shape != expected[name]):
                raise ValueError(f"checkpoint: {name} is a {a.dtype} array of shape {a.shape}; "
                                 f"expected float64 {expected[name]}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"checkpoint: {name} holds NaN or inf; a simulation's state is finite")
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(a, dtype=_F8), allow_pickle=False)
            zf.writestr(name + ".npy", member.getvalue())
    payload = buf.getvalue()
    header = CHECKPOINT_MAGIC + bytes([CHECKPOINT_VERSION]) + len(payload).to_bytes(8, "little")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(header + hashlib.sha256(payload).digest() + payload)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


# --------------------------------------------------------------------------- reading
def read(cls, path: str | Path):
    """Restore the :class:`Simulation` (``cls``) checkpointed in ``path``; :class:`CheckpointError` otherwise."""
    path = Path(path)
    data = _read_bounded(path)
    payload = _unframe(path, data)
    try:
        meta, scene, arrays = _read_payload(cls, payload)
        return cls.from_state_dict(scene, meta["seed"], meta["rng"], _split(meta, arrays))
    except (CheckpointError, ValueError) as err:  # ValueError: a value a component refused
        raise CheckpointError(f"{path}: {err}") from None
    except Exception as err:  # anything the checks above did not foresee is still a bad checkpoint
        raise CheckpointError(f"{path}: not a valid checkpoint ({type(err).__name__}: {err})") from None


def max_checkpoint_bytes() -> int:
    """The largest checkpoint any scene within the limits in force can have (huddle_env.limits), bytes."""
    from huddle_env import limits

    cells, birds = limits.LIMITS["grid_cells"], limits.LIMITS["penguins"]
    # per cell: the temperature, the wind's 5 face and centre fields, its mask and 2 force entries (<= faces)
    per_cell = 10 * _F8.itemsize
    return int(_HEAD + MAX_JSON_BYTES + MAX_MEMBERS * MEMBER_OVERHEAD + per_cell * (cells + 4 * math.sqrt(cells) + 16)
               + 32 * _F8.itemsize * birds)


def _read_bounded(path: Path) -> bytes:
    """The bytes of a regular file, its size checked against :func:`max_checkpoint_bytes` before any is read
    (a FIFO, a device or a directory is refused without blocking)."""
    try:
        return read_limited(path, max_checkpoint_bytes(), "a checkpoint of a scene within the limits (huddle_env.limits)")
    except ValueError as err:
        raise CheckpointError(str(err)) from None


def _unframe(path: Path, data: bytes) -> bytes:
    if len(data) < _HEAD or not data.startswith(CHECKPOINT_MAGIC):
        hint = " (it looks like a bare pickle, which huddle_env does not load)" if data[:1] == b"\x80" else ""
        raise CheckpointError(f"{path}: not a huddle_env checkpoint (bad magic or too short){hint}")
    version = data[len(CHECKPOINT_MAGIC)]
    if version == 1:
        raise CheckpointError(
            f"{path}: checkpoint version 1 is a pickle, which huddle_env no longer loads (unpickling can run "
            "code from the file); re-create it: run the simulation again from its scene and seed with this "
            "huddle_env and call Simulation.save")
    if version != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path}: checkpoint version {version}; this huddle_env reads version {CHECKPOINT_VERSION}")
    off = len(CHECKPOINT_MAGIC) + 1
    length = int.from_bytes(data[off:off + 8], "little")
    payload = data[_HEAD:]
    if len(payload) != length:
        raise CheckpointError(f"{path}: truncated checkpoint ({len(payload)} of {length} payload bytes)"
                              if len(payload) < length else
                              f"{path}: corrupted checkpoint ({len(payload) - length} bytes past the payload)")
    if hashlib.sha256(payload).digest() != data[off + 8:_HEAD]:
        raise CheckpointError(f"{path}: corrupted checkpoint (SHA-256 mismatch)")
    return payload


def _read_payload(cls, payload: bytes) -> tuple[dict[str, Any], Any, dict[str, np.ndarray]]:
    """Parse and check the archive: state.json, then every array against what the scene implies."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(payload))
    except zipfile.BadZipFile as err:
        raise CheckpointError(f"payload is not an .npz archive ({err})") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise CheckpointError(f"archive holds {len(infos)} members; a checkpoint has at most {MAX_MEMBERS}")
        names = [i.filename for i in infos]
        twice = [n for n, c in Counter(names).items() if c > 1]
        if twice:
            raise CheckpointError(f"archive holds {twice[0]!r} twice")
        for info in infos:
            if info.flag_bits & 0x1 or info.compress_type != zipfile.ZIP_STORED or info.compress_size != info.file_size:
                raise CheckpointError(f"member {info.filename!r} is compressed or encrypted; checkpoint members are stored")
        if "state.json" not in names:
            raise CheckpointError("missing member 'state.json'")
        info = zf.getinfo("state.json")
        if info.file_size > MAX_JSON_BYTES:
            raise CheckpointError(f"state.json is {info.file_size} bytes; at most {MAX_JSON_BYTES} are read")
        meta = _parse_json(zf.read(info))
        scene = _scene_from(meta["scene"])
        _check_meta(meta, scene)
        expected = _expected_arrays(cls, scene, meta)
        members = {n[:-4] for n in names if n.endswith(".npy")}
        unexpected = sorted(n for n in names if n != "state.json" and not n.endswith(".npy"))
        unexpected += sorted(n + ".npy" for n in members - expected.keys())
        if unexpected:
            raise CheckpointError(f"unexpected member(s) {', '.join(map(repr, unexpected))}")
        missing = sorted(expected.keys() - members)
        if missing:
            raise CheckpointError(f"missing member(s) {', '.join(repr(m + '.npy') for m in missing)}")
        n_faces = (scene.domain.shape[0] + 1) * scene.domain.shape[1] + scene.domain.shape[0] * (scene.domain.shape[1] + 1)
        most = info.file_size + sum(MEMBER_OVERHEAD + _F8.itemsize * (n_faces if shape is None else math.prod(shape))
                                    for shape in expected.values()) + MEMBER_OVERHEAD
        if len(payload) > most:
            raise CheckpointError(f"payload is {len(payload)} bytes; this scene's state needs at most {most}")
        arrays = {name: _read_array(zf, name, shape, n_faces) for name, shape in expected.items()}
    return meta, scene, arrays


def _read_array(zf: zipfile.ZipFile, name: str, shape: tuple[int, ...] | None, max_len: int) -> np.ndarray:
    """One ``.npy`` member: header checked (float64, C order, ``shape`` or, for None, 1-D of at most
    ``max_len``; exact byte count) before the data is read with ``allow_pickle=False``."""
    member = name + ".npy"
    info = zf.getinfo(member)
    with zf.open(info) as fh:
        try:
            major, minor = np.lib.format.read_magic(fh)
            if (major, minor) == (1, 0):
                got_shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh, max_header_size=MAX_NPY_HEADER)
            elif (major, minor) == (2, 0):
                got_shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh, max_header_size=MAX_NPY_HEADER)
            else:
                raise CheckpointError(f"{member}: .npy format version {major}.{minor}; 1.0 or 2.0 expected")
        except CheckpointError:
            raise
        except Exception as err:
            raise CheckpointError(f"{member}: not a .npy array ({type(err).__name__}: {err})") from None
        header_len = fh.tell()
    if dtype != _F8:
        raise CheckpointError(f"{member}: dtype {dtype}; checkpoint arrays are float64 ('<f8')")
    if fortran:
        raise CheckpointError(f"{member}: Fortran order; checkpoint arrays are stored in C order")
    if shape is None:
        if len(got_shape) != 1 or got_shape[0] > max_len:
            raise CheckpointError(f"{member}: shape {got_shape}; expected one value per penalised face (1-D, "
                                  f"at most {max_len})")
    elif tuple(got_shape) != shape:
        raise CheckpointError(f"{member}: shape {tuple(got_shape)}; this scene needs {shape}")
    size = header_len + math.prod(got_shape) * _F8.itemsize
    if info.file_size != size:
        raise CheckpointError(f"{member}: {info.file_size} bytes; its header implies {size} "
                              f"({'oversized' if info.file_size > size else 'truncated'} member)")
    with zf.open(info) as fh:
        arr = np.lib.format.read_array(fh, allow_pickle=False, max_header_size=MAX_NPY_HEADER)
        if fh.read(1):
            raise CheckpointError(f"{member}: bytes past the array (oversized member)")
    if not np.all(np.isfinite(arr)):
        raise CheckpointError(f"{member}: holds NaN or inf; a simulation's state is finite")
    return arr


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:  # linear: one dict insertion per key
        if key in out:
            raise CheckpointError(f"state.json repeats the key {key!r}")
        out[key] = value
    return out


def _parse_json(raw: bytes) -> dict[str, Any]:
    try:
        meta = json.loads(raw.decode("utf-8"), object_pairs_hook=_no_duplicates)
    except CheckpointError:
        raise
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise CheckpointError(f"state.json is not JSON ({type(err).__name__}: {err})") from None
    heat = meta.get("heat") if isinstance(meta, dict) else None
    if isinstance(heat, dict) and "fringe" not in heat and meta.get("scene", {}).get("domain_kind", "box") == "box":
        heat["fringe"] = 0.0  # written before the heat state had the fringe band's sink: a box has none
    simulation = meta.get("simulation") if isinstance(meta, dict) else None
    if isinstance(simulation, dict) and not {"wind_direction", "weather_changed", "weather"} & simulation.keys():
        simulation.update(wind_direction=0.0, weather_changed=False, weather=None)  # written before the weather
    if isinstance(simulation, dict) and not {"frame_offset_x", "frame_offset_y", "frame_shifts"} & simulation.keys():
        simulation.update(frame_offset_x=0.0, frame_offset_y=0.0, frame_shifts=0)  # written before the frame followed
    if isinstance(heat, dict) and "ambient" not in heat and "ambient0" not in heat:
        # written before the weather: the ambient held at the scene's air temperature
        t_air = meta.get("scene", {}).get("air_temperature") if isinstance(meta.get("scene"), dict) else None
        if isinstance(t_air, float):
            heat["ambient"] = heat["ambient0"] = t_air
    _check_object(meta, _TOP_KEYS, "state.json")
    if meta["format"] != FORMAT or meta["version"] != CHECKPOINT_VERSION:
        raise CheckpointError(f"state.json declares format {meta['format']!r} version {meta['version']!r}; "
                              f"expected {FORMAT!r} version {CHECKPOINT_VERSION}")
    if meta["wind"] is not None:
        _check_object(meta["wind"], _WIND_KEYS, "state.json wind")
    return meta


def _check_object(obj: Any, spec: dict[str, Any], where: str) -> None:
    """``obj`` is a JSON object with exactly the keys of ``spec``, each of its kind (None: checked elsewhere)."""
    if not isinstance(obj, dict):
        raise CheckpointError(f"{where} must be a JSON object; got {type(obj).__name__}")
    extra = sorted(obj.keys() - spec.keys())
    if extra:
        raise CheckpointError(f"{where}: unknown key(s) {', '.join(map(repr, extra))}")
    missing = sorted(spec.keys() - obj.keys())
    if missing:
        raise CheckpointError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")
    for key, kind in spec.items():
        value = obj[key]
        if isinstance(kind, dict):
            _check_object(value, kind, f"{where} {key}")
        elif kind is not None:
            _check_value(value, kind, f"{where} {key}")


def _check_value(value: Any, kind: str, where: str) -> None:
    optional = kind.startswith("?")
    if optional:
        if value is None:
            return
        kind = kind[1:]
    if kind == "bool":
        ok = isinstance(value, bool)
    elif kind == "str":
        ok = isinstance(value, str)
    elif kind == "int>=0":
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
    else:  # "float", "float>=0": a JSON number with a fraction or exponent, finite
        ok = isinstance(value, float) and math.isfinite(value) and (kind == "float" or value >= 0.0)
    if not ok:
        allowed = {"bool": "true or false", "str": "a string", "int>=0": "an integer >= 0",
                   "float": "a finite number", "float>=0": "a finite number >= 0"}[kind]
        shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
        raise CheckpointError(f"{where} must be {allowed}{' or null' if optional else ''}; got {shown}")


def _scene_from(values: Any):
    from huddle_env.scene import Scene

    if not isinstance(values, dict):
        raise CheckpointError(f"state.json scene must be a JSON object; got {type(values).__name__}")
    keys = {"name", *Scene.field_names()}
    for key, before in (("weather", None), ("cross_fringe_length", 0.0),  # written before the weather
                        ("follow_colony", False), ("follow_distance", 1.0)):  # before the frame followed
        values.setdefault(key, before)
    extra, missing = sorted(values.keys() - keys), sorted(keys - values.keys())
    if extra or missing:
        raise CheckpointError("state.json scene: " + "; ".join(
            s for s in (f"unknown key(s) {', '.join(map(repr, extra))}" if extra else "",
                        f"missing key(s) {', '.join(map(repr, missing))}" if missing else "") if s))
    if not isinstance(values["name"], str):
        raise CheckpointError(f"state.json scene name must be a string; got {values['name']!r}")
    for key, value in values.items():  # JSON scalars only (placement_region: a list of 4 numbers)
        if key == "placement_region":
            ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        elif key == "weather":  # null, "random" or a list of rows of 4 numbers
            ok = value is None or value == "random" or (isinstance(value, list) and all(
                isinstance(row, list) and len(row) == 4
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row) for row in value))
        else:
            ok = isinstance(value, (str, int, float))
        if not ok:
            raise CheckpointError(f"state.json scene {key}: {value!r} is not a scene value")
    try:
        return Scene.from_dict(values)
    except ValueError as err:
        raise CheckpointError(f"state.json scene: {err}") from None


def _check_meta(meta: dict[str, Any], scene) -> None:
    """Checks of the JSON state that need the scene."""
    sim, rng = meta["simulation"], meta["rng"]
    if rng["bit_generator"] != "PCG64":
        raise CheckpointError(f"state.json rng bit_generator {rng['bit_generator']!r}; only 'PCG64' is read")
    for key, top in (("state", 1 << 128), ("inc", 1 << 128)):
        if rng["state"][key] >= top:
            raise CheckpointError(f"state.json rng state {key} must be below 2**128")
    if rng["has_uint32"] > 1 or rng["uinteger"] >= 1 << 32:
        raise CheckpointError("state.json rng has_uint32 must be 0 or 1 and uinteger below 2**32")
    if (meta["wind"] is None) != (scene.air.wind_speed == 0.0):
        raise CheckpointError("state.json wind must be null exactly when the scene is calm (wind_speed = 0)")
    if (sim["next_refresh"] is None) != (meta["wind"] is None):
        raise CheckpointError("state.json simulation next_refresh must be null exactly when there is no wind")
    if sim["heat_count"] >= scene.numerics.heat_every:
        raise CheckpointError(f"state.json simulation heat_count {sim['heat_count']} must be below heat_every = "
                              f"{scene.numerics.heat_every}")
    _check_clocks(meta, scene)
    if meta["bodies"]["has_list"] and scene.numerics.neighbour_skin == 0.0:
        raise CheckpointError("state.json bodies has_list is true but the scene keeps no Verlet list (neighbour_skin = 0)")


def _check_clocks(meta: dict[str, Any], scene) -> None:
    """The scalar state against the scene, as a fresh run's: the clock a whole number of coupling steps within
    the run's limit, the next wind refresh consistent with it, the inflow within the scene's wind speeds."""
    from huddle_env import limits
    from huddle_env.scene import MAX_WIND_SPEED

    sim = meta["simulation"]
    nm = scene.numerics
    n, t, dt = sim["n_steps"], sim["time"], nm.coupling_dt
    most = limits.LIMITS["coupling_steps_per_run"]
    if n > most:
        raise CheckpointError(f"state.json simulation n_steps {n} is more than the {most:.3g} coupling steps a run "
                              "may take (limit coupling_steps_per_run in huddle_env.limits)")
    if abs(t - n * dt) > 1e-6 * max(1.0, n * dt):
        raise CheckpointError(f"state.json simulation time {t!r} s is not n_steps x coupling_dt = {n} x {dt} s")
    if sim["wind_refreshes"] + sim["wind_refreshes_skipped"] > n + 1:
        raise CheckpointError(f"state.json simulation counts {sim['wind_refreshes']} wind refreshes and "
                              f"{sim['wind_refreshes_skipped']} skipped in {n} coupling steps")
    if sim["inflow_speed"] > MAX_WIND_SPEED:
        raise CheckpointError(f"state.json simulation inflow_speed {sim['inflow_speed']!r} m/s is outside "
                              f"[0, {MAX_WIND_SPEED:g}] m/s")
    nxt = sim["next_refresh"]
    if nxt is not None:
        every = nm.wind_refresh_interval
        if every == 0.0:
            ok = nxt == 0.0
        else:
            slack = 1e-6 * max(1.0, t)
            ok = t - slack < nxt <= t + every + slack
        if not ok:
            raise CheckpointError(f"state.json simulation next_refresh {nxt!r} s is not within one "
                                  f"wind_refresh_interval = {every} s after the time {t!r} s")
    wind = meta["wind"]
    if wind is not None:
        for key in ("umax", "vmax", "initial_speed"):
            if wind[key] > limits.WIND_SPEED_FACTOR * MAX_WIND_SPEED:
                raise CheckpointError(f"state.json wind {key} {wind[key]!r} m/s is past the wind solver's bound "
                                      f"{limits.WIND_SPEED_FACTOR * MAX_WIND_SPEED:g} m/s")
    heat_t = meta["heat"]["time"]
    if heat_t > t + 1e-6 * max(1.0, t):
        raise CheckpointError(f"state.json heat time {heat_t!r} s is ahead of the simulation's {t!r} s")
