"""Checkpoints are data: tests as an attacker, and the bit-for-bit resume.

- pickles that run code (a ``__reduce__`` to os.system, the dotted-name reach-through
  ``huddle_env.<module>`` / ``pickle.loads`` around an inner pickle, builtins and numpy gadgets) in the
  old version-1 frame, in the current frame, bare, inside the archive (as state.json, as an object
  array, as an extra member): every one refused with CheckpointError, and the marker file the payload
  would create never exists;
- archives with valid digests but wrong contents: members missing, extra, repeated, compressed;
  arrays of the wrong dtype, order, shape or byte count (oversized and truncated members), NaN,
  bodies outside the walls; JSON with wrong types, extra or missing keys, repeated keys, bad nesting;
  a fuzz of damaged members and JSON values: CheckpointError or a valid Simulation, nothing else;
- resume: the restored state equals the saved one attribute by attribute (wind, heat, bodies,
  random stream), and the continuation is bit for bit, for windy, calm, reference-coupled and
  gusty (set_wind_speed) runs.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from huddle_env import Scene, Simulation
from huddle_env.sim.checkpoint import CHECKPOINT_MAGIC, CHECKPOINT_VERSION, MAX_JSON_BYTES, CheckpointError

from .conftest import TINY_SCENE

FIELDS = {k: v for k, v in TINY_SCENE.items() if k != "scene"}
HEAD = len(CHECKPOINT_MAGIC) + 1 + 8 + 32


def tiny(**kw) -> Scene:
    return Scene.training(**{**FIELDS, "n_penguins": 6, **kw})


# ------------------------------------------------------------------ helpers: files as an attacker builds them
def frame(payload: bytes, version: int = CHECKPOINT_VERSION) -> bytes:
    """Magic, version, length and a correct SHA-256 around any payload (anyone can compute the digest)."""
    return (CHECKPOINT_MAGIC + bytes([version]) + len(payload).to_bytes(8, "little")
            + hashlib.sha256(payload).digest() + payload)


def unpack(data: bytes) -> tuple[dict, dict[str, bytes]]:
    """(state.json as a dict, {member name: bytes}) of a checkpoint."""
    with zipfile.ZipFile(io.BytesIO(data[HEAD:])) as zf:
        members = {i.filename: zf.read(i) for i in zf.infolist()}
    return json.loads(members["state.json"]), members


def pack(members: dict[str, bytes], meta: dict | None = None, compression=zipfile.ZIP_STORED,
         extra: list[tuple[str, bytes]] = ()) -> bytes:
    """A framed archive of ``members`` (state.json replaced by ``meta`` if given), digest recomputed."""
    members = dict(members)
    if meta is not None:
        members["state.json"] = json.dumps(meta).encode()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for name, raw in [*members.items(), *extra]:
            zf.writestr(name, raw)
    return frame(buf.getvalue())


def npy(arr: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, allow_pickle=allow_pickle)
    return buf.getvalue()


def load_bytes(tmp_path, data: bytes, name: str = "crafted.ck"):
    p = tmp_path / name
    p.write_bytes(data)
    return Simulation.load(p)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> bytes:
    """A windy checkpoint past a wind refresh, with a Verlet list and heat pending (heat_every = 5)."""
    sim = Simulation(tiny(wind_refresh_interval=2.0), seed=8)
    sim.run(until=3.0)
    assert sim._bodies.neighbour_list is not None and sim._heat_count > 0
    return sim.save(tmp_path_factory.mktemp("good") / "good.ck").read_bytes()


# ------------------------------------------------------------------ payloads that run code when unpickled
class _System:
    """``__reduce__`` to os.system: unpickling runs a shell command."""

    def __init__(self, command: str) -> None:
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


def _unicode(s: str) -> bytes:  # SHORT_BINUNICODE
    raw = s.encode()
    return b"\x8c" + bytes([len(raw)]) + raw


def reach_through(module: str, inner: bytes) -> bytes:
    """Protocol 4: STACK_GLOBAL ``module`` / ``pickle.loads`` (a dotted name, resolved attribute by
    attribute, so any allowed module that imports pickle hands over the real loader), called on ``inner``."""
    return (b"\x80\x04" + _unicode(module) + _unicode("pickle.loads") + b"\x93"
            + b"B" + len(inner).to_bytes(4, "little") + inner + b"\x85R.")


def gadgets(marker) -> dict[str, bytes]:
    """Pickles that create ``marker`` when loaded by an unrestricted unpickler."""
    cmd = f"touch {marker}"
    py = f"open({str(marker)!r}, 'w').close()"
    inner = pickle.dumps(_System(cmd))
    return {
        "reduce_os_system": inner,
        "reach_through_simulation": reach_through("huddle_env.sim.simulation", inner),
        "reach_through_vector": reach_through("huddle_env.envs.vector", inner),
        "builtins_eval": f"cbuiltins\neval\n(V{py}\ntR.".encode(),
        "builtins_exec": f"cbuiltins\nexec\n(V{py}\ntR.".encode(),
        "builtins_getattr_import": (f"cbuiltins\ngetattr\n(cbuiltins\n__import__\n(Vos\ntRVsystem\ntR(V{cmd}\ntR.")
        .encode(),
        "numpy_runstring": f"cnumpy.testing._private.utils\nrunstring\n(V{py}\n(dtR.".encode(),
    }


GADGETS = list(gadgets("m"))


def test_the_gadgets_are_armed(tmp_path):
    """Control: each payload does run code under plain pickle (so the refusals below refuse a live attack)."""
    for name, payload in gadgets(tmp_path / "armed").items():
        if name == "reach_through_simulation":
            continue  # huddle_env.sim.simulation no longer imports pickle: that door is gone
        marker = tmp_path / "armed"
        pickle.loads(payload)
        assert marker.exists(), name
        marker.unlink()


@pytest.mark.parametrize("gadget", GADGETS)
def test_old_pickle_checkpoints_are_refused_unread(tmp_path, gadget):
    marker = tmp_path / "marker"
    with pytest.raises(CheckpointError, match="version 1 is a pickle.*re-create it.*Simulation.save"):
        load_bytes(tmp_path, frame(gadgets(marker)[gadget], version=1))
    assert not marker.exists()


def test_a_genuine_old_checkpoint_is_refused_with_the_way_to_re_create_it(tmp_path):
    sim = Simulation(tiny(), seed=1)
    with pytest.raises(CheckpointError, match="no longer loads .*run the simulation again"):
        load_bytes(tmp_path, frame(pickle.dumps(sim), version=1))


@pytest.mark.parametrize("gadget", GADGETS)
def test_pickles_in_the_current_frame_or_bare_are_refused(tmp_path, gadget):
    marker = tmp_path / "marker"
    payload = gadgets(marker)[gadget]
    with pytest.raises(CheckpointError, match="not an .npz archive"):
        load_bytes(tmp_path, frame(payload))
    with pytest.raises(CheckpointError, match="not a huddle_env checkpoint"):
        load_bytes(tmp_path, payload)
    assert not marker.exists()


@pytest.mark.parametrize("gadget", GADGETS)
def test_pickles_inside_the_archive_are_refused(tmp_path, good, gadget):
    marker = tmp_path / "marker"
    payload = gadgets(marker)[gadget]
    meta, members = unpack(good)
    with pytest.raises(CheckpointError, match="state.json is not JSON"):
        load_bytes(tmp_path, pack({**members, "state.json": payload}))
    with pytest.raises(CheckpointError, match="unexpected member"):
        load_bytes(tmp_path, pack(members, extra=[("evil.pkl", payload)]))
    with pytest.raises(CheckpointError, match="unexpected member"):
        load_bytes(tmp_path, pack(members, extra=[("evil.npy", npy(np.array([_System(f"touch {marker}")]),
                                                                   allow_pickle=True))]))
    assert not marker.exists()


def test_an_object_array_is_refused_unread(tmp_path, good):
    marker = tmp_path / "marker"
    meta, members = unpack(good)
    evil = np.empty((6, 2), dtype=object)
    evil[...] = _System(f"touch {marker}")
    with pytest.raises(CheckpointError, match="positions.npy: dtype object"):
        load_bytes(tmp_path, pack({**members, "positions.npy": npy(evil, allow_pickle=True)}))
    assert not marker.exists()


# ------------------------------------------------------------------ well-framed archives with wrong contents
def _header_claiming(shape, dtype="<f8", data=b"", fortran=False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": fortran, "shape": shape})
    return buf.getvalue() + data


def _member_cases(members):
    t = np.frombuffer(members["heat_temperature.npy"][128:], "<f8").reshape(20, 12)
    return {
        "oversized": ({"heat_temperature.npy": members["heat_temperature.npy"] + b"\0" * 8}, "oversized member"),
        "truncated": ({"heat_temperature.npy": members["heat_temperature.npy"][:-8]}, "truncated member"),
        "header only": ({"heat_temperature.npy": members["heat_temperature.npy"][:128]}, "truncated member"),
        "huge shape": ({"energy_lost.npy": _header_claiming((10**12,))}, r"shape \(1000000000000,\)"),
        "float32": ({"energy_lost.npy": npy(np.zeros(6, np.float32))}, "dtype float32"),
        "big endian": ({"energy_lost.npy": npy(np.zeros(6, ">f8"))}, "dtype >f8"),
        "int64": ({"energy_lost.npy": npy(np.zeros(6, np.int64))}, "dtype int64"),
        "fortran": ({"heat_temperature.npy": npy(np.asfortranarray(t))}, "Fortran order"),
        "wrong shape": ({"positions.npy": npy(np.zeros((5, 2)))}, r"shape \(5, 2\); this scene needs \(6, 2\)"),
        "not npy": ({"t_wc.npy": b"hello"}, "not a .npy array"),
        "npy 3.0": ({"t_wc.npy": b"\x93NUMPY\x03\x00" + b"\0" * 120}, "format version 3.0"),
        "nan": ({"t_wc.npy": npy(np.full(6, np.nan))}, "NaN or inf"),
        "outside the walls": ({"positions.npy": npy(np.full((6, 2), 1e6))}, "inside the domain"),
        "verlet outside": ({"verlet_origin.npy": npy(np.full((6, 2), -3.0))}, "inside the domain"),
        "solid above 1": ({"wind_chi.npy": npy(np.full((20, 12), 2.0))}, "solid must lie in"),
        "forces": ({"wind_force_u.npy": npy(np.zeros(3))}, "penalised faces"),
        "forces too long": ({"wind_force_u.npy": npy(np.zeros(10**6))}, "at most"),
    }


@pytest.mark.parametrize("case", list(_member_cases({"heat_temperature.npy": b"\0" * 2048})))
def test_bad_members_are_refused(tmp_path, good, case):
    meta, members = unpack(good)
    change, match = _member_cases(members)[case]
    with pytest.raises(CheckpointError, match=match):
        load_bytes(tmp_path, pack({**members, **change}))


def test_missing_extra_repeated_and_compressed_members_are_refused(tmp_path, good):
    meta, members = unpack(good)
    with pytest.raises(CheckpointError, match="missing member.*'wind_up.npy'"):
        load_bytes(tmp_path, pack({k: v for k, v in members.items() if k != "wind_up.npy"}))
    with pytest.raises(CheckpointError, match="missing member 'state.json'"):
        load_bytes(tmp_path, pack({k: v for k, v in members.items() if k != "state.json"}))
    with pytest.raises(CheckpointError, match="unexpected member.*'extra.npy'"):
        load_bytes(tmp_path, pack(members, extra=[("extra.npy", npy(np.zeros(3)))]))
    with pytest.raises(CheckpointError, match="unexpected member.*'notes.txt'"):
        load_bytes(tmp_path, pack(members, extra=[("notes.txt", b"hi")]))
    with pytest.raises(CheckpointError, match="'t_wc.npy' twice"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
            data = pack(members, extra=[("t_wc.npy", members["t_wc.npy"])])
        load_bytes(tmp_path, data)
    with pytest.raises(CheckpointError, match="compressed or encrypted"):  # no zip bombs: members are stored
        load_bytes(tmp_path, pack(members, compression=zipfile.ZIP_DEFLATED))
    # a calm checkpoint holds no wind members; the windy scene needs them
    calm = Simulation(tiny(wind_speed=0.0), seed=2).save(tmp_path / "calm.ck").read_bytes()
    cmeta, cmembers = unpack(calm)
    with pytest.raises(CheckpointError, match="unexpected member.*'wind_chi.npy'"):
        load_bytes(tmp_path, pack({**cmembers, **{k: v for k, v in members.items() if k.startswith("wind_")}}))


def _set(meta: dict, path: tuple, value) -> dict:
    meta = json.loads(json.dumps(meta))
    obj = meta
    for key in path[:-1]:
        obj = obj[key]
    if value is _DELETE:
        del obj[path[-1]]
    else:
        obj[path[-1]] = value
    return meta


_DELETE = object()
JSON_CASES = [
    (("simulation", "time"), "0", "time must be a finite number >= 0"),
    (("simulation", "time"), float("nan"), "time must be a finite number"),
    (("simulation", "time"), -1.0, "time must be a finite number >= 0"),
    (("simulation", "n_steps"), 1.5, "n_steps must be an integer >= 0"),
    (("simulation", "n_steps"), True, "n_steps must be an integer >= 0"),
    (("simulation", "inflow_changed"), 1, "inflow_changed must be true or false"),
    (("simulation", "heat_count"), 99, "heat_count 99 must be below heat_every"),
    (("simulation", "next_refresh"), None, "next_refresh must be null exactly when there is no wind"),
    (("simulation", "__class__"), "os.system", r"unknown key\(s\) '__class__'"),
    (("heat", "released"), None, "released must be a finite number; got None"),
    (("heat", "extra"), 1.0, r"heat: unknown key\(s\) 'extra'"),
    (("heat", "time"), _DELETE, r"missing key\(s\) 'time'"),
    (("wind", "last_dt"), "x", "last_dt must be a finite number >= 0 or null"),
    (("wind",), None, "wind must be null exactly when the scene is calm"),
    (("wind",), [1, 2], "wind must be a JSON object"),
    (("wind", "umax"), _DELETE, "missing key"),
    (("bodies", "has_list"), "yes", "has_list must be true or false"),
    (("seed",), "7", "seed must be an integer >= 0 or null"),
    (("seed",), -1, "seed must be an integer >= 0"),
    (("rng", "bit_generator"), "MT19937", "only 'PCG64'"),
    (("rng", "state", "state"), 2**130, "below 2\\*\\*128"),
    (("rng", "state", "inc"), 1.0, "inc must be an integer"),
    (("rng", "has_uint32"), 2, "has_uint32 must be 0 or 1"),
    (("rng", "state"), "0", "must be a JSON object"),
    (("format",), "pickle", "declares format 'pickle'"),
    (("version",), 1, "version 1"),
    (("__reduce__",), ["os", "system"], r"unknown key\(s\) '__reduce__'"),
    (("scene", "bogus"), 1, r"scene: unknown key\(s\) 'bogus'"),
    (("scene", "duration"), _DELETE, r"scene: missing key\(s\) 'duration'"),
    (("scene", "grid_spacing"), "0.5", "grid_spacing must be a number"),
    (("scene", "placement"), "evil", "placement: 'evil' is not allowed"),
    (("scene", "name"), 5, "scene name must be a string"),
    (("scene", "n_penguins"), {"$ref": "x"}, "is not a scene value"),
    (("scene", "placement_region"), [0, 1, "2", 3], "is not a scene value"),
    (("scene", "n_penguins"), 7, r"shape \(6, 2\); this scene needs \(7, 2\)"),
    (("scene", "length_x"), 1e9, "cells|shape"),  # refused before any array or solver is built for the scene
    (("scene", "wind_speed"), 0.0, "wind must be null exactly when the scene is calm"),
    (("scene", "neighbour_skin"), 0.0, "keeps no Verlet list"),
]


@pytest.mark.parametrize("path, value, match", JSON_CASES, ids=[".".join(c[0]) + "=" + repr(c[1])[:20] for c in JSON_CASES])
def test_json_of_wrong_types_or_keys_is_refused(tmp_path, good, path, value, match):
    meta, members = unpack(good)
    with pytest.raises(CheckpointError, match=match):
        load_bytes(tmp_path, pack(members, _set(meta, path, value)))


def test_json_documents_that_are_not_a_state_are_refused(tmp_path, good):
    meta, members = unpack(good)
    text = json.dumps(meta)
    cases = {
        "repeated key": (text[:-1] + ', "seed": 3}', "repeats the key 'seed'"),
        "a list": ("[1, 2, 3]", "state.json must be a JSON object"),
        "deep nesting": ("[" * 100_000 + "]" * 100_000, "state.json is not JSON|must be a JSON object"),
        "not utf-8": (b"\xff\xfe{}", "state.json is not JSON"),
        "oversized": (" " * (MAX_JSON_BYTES + 1) + text, "at most"),
        "empty": ("", "state.json is not JSON"),
    }
    for _name, (raw, match) in cases.items():
        raw = raw if isinstance(raw, bytes) else raw.encode()
        with pytest.raises(CheckpointError, match=match):
            load_bytes(tmp_path, pack({**members, "state.json": raw}))


# ------------------------------------------------------------------ fuzz: damage behind a valid digest
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _loads_or_refuses(tmp_path, data: bytes) -> None:
    """A damaged but well-framed file gives CheckpointError or a valid Simulation: never another error."""
    try:
        sim = load_bytes(tmp_path, data)
    except CheckpointError:
        return
    assert isinstance(sim, Simulation) and np.all(np.isfinite(sim.positions))


@FUZZ
@given(data=st.data())
def test_fuzz_damaged_members(tmp_path, good, data):
    meta, members = unpack(good)
    name = data.draw(st.sampled_from(sorted(members)))
    raw = bytearray(members[name])
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        pos = data.draw(st.integers(0, max(0, len(raw) - 1)))
        if kind == "flip" and raw:
            raw[pos] ^= data.draw(st.integers(1, 255))
        elif kind == "cut":
            del raw[pos:pos + data.draw(st.integers(1, 64))]
        else:
            raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=16))
    _loads_or_refuses(tmp_path, pack({**members, name: bytes(raw)}))


_JSON_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=8),
                            lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
                            max_leaves=6)


def _paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))


@FUZZ
@given(data=st.data())
def test_fuzz_json_values(tmp_path, good, data):
    meta, members = unpack(good)
    path = data.draw(st.sampled_from(sorted(_paths(meta))))
    _loads_or_refuses(tmp_path, pack(members, _set(meta, path, data.draw(_JSON_VALUES))))


# ------------------------------------------------------------------ resume bit for bit
def _same(x, y, where: str) -> None:
    from huddle_env.colony.bodies import BodyIntegrator
    from huddle_env.flow.heat import HeatSolver
    from huddle_env.flow.wind import WindSolver

    if isinstance(x, (WindSolver, HeatSolver, BodyIntegrator)):
        assert_same_state(x, y, where)
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape, where
        assert x.tobytes() == y.tobytes(), where
    elif isinstance(x, np.random.Generator):
        assert x.bit_generator.state == y.bit_generator.state, where
    elif isinstance(x, dict):
        assert x.keys() == y.keys(), where
        for k in x:
            _same(x[k], y[k], f"{where}[{k!r}]")
    elif isinstance(x, (tuple, list)):
        assert len(x) == len(y), where
        for k, (a, b) in enumerate(zip(x, y)):
            _same(a, b, f"{where}[{k}]")
    elif x is None or isinstance(x, (bool, int, float, str, np.generic, Scene)):
        assert x == y or (x != x and y != y), (where, x, y)
    else:  # built from the scene (grid, Poisson solver, boundary specs): the same kind of object
        assert type(x) is type(y), where


#: caches, recomputed on demand (not state)
CACHES = {"_bound_cache", "_column_cache", "_cut_blockage", "_density"}
#: work arrays every step rewrites before reading them: not stored (test_work_arrays_are_scratch)
SCRATCH = {"sim": {"_source"}, "sim.wind": {"_u1", "_v1", "_rhs"},
           "sim.heat": {"_T1", "_fx", "_fy", "_coef", "_theta", "_rhs"}}


def assert_same_state(a, b, where: str = "sim") -> None:
    va, vb = vars(a), vars(b)
    assert va.keys() == vb.keys(), (where, va.keys() ^ vb.keys())
    for k in va.keys() - CACHES - SCRATCH.get(where, set()):
        _same(va[k], vb[k], f"{where}.{k}")


def _fingerprint(sim: Simulation) -> bytes:
    parts = [sim.positions, sim.velocities, sim.heat.temperature, sim.t_wc, sim.energy_lost, sim.relocating,
             sim._relocation_dir,
             np.array([sim.time, sim.heat.budget["released"], sim.wind_refreshes, sim.neighbour_builds])]
    if sim.wind is not None:
        parts += [sim.wind.u, sim.wind.v, sim.wind.pressure, np.array([sim.wind.time])]
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts)


def _gust(sim):
    sim.set_wind_speed(sim.inflow_speed * 1.5)


def _relocating(sim):
    """Two birds mid-relocation (walking, pushing), with their directions: state the continuation reads."""
    sim.relocating[:2] = (1, 2)
    sim._relocation_dir[:2] = ((0.6, 0.8), (-1.0, 0.0))


RESUMES = {
    "wind, refreshes": (dict(wind_refresh_interval=2.0), 3.0, None),
    "calm": (dict(wind_speed=0.0), 3.0, None),
    "reference coupling": (dict(numerics="reference", length_x=10.0, length_y=6.0, wind_spinup_time=0.2), 0.2, None),
    "limited, periodic, gust": (dict(wind_advection="limited", side_walls="periodic", wind_refresh_interval=2.0,
                                     heat_advection="limited"), 2.0, _gust),
    "no-slip, upwind heat, every step": (dict(side_walls="noslip", heat_advection="upwind", heat_every=1,
                                              wind_refresh_interval=0.0), 2.0, None),
    "relocation on, birds relocating": (dict(relocation_drive=0.05, wind_refresh_interval=2.0), 2.0, _relocating),
}


@pytest.mark.parametrize("case", list(RESUMES))
def test_resume_restores_every_state_and_continues_bit_for_bit(tmp_path, case):
    overrides, until, before_save = RESUMES[case]
    sim = Simulation(tiny(**overrides), seed=3)
    sim.run(until=until)
    if before_save is not None:
        before_save(sim)
    resumed = Simulation.load(sim.save(tmp_path / "mid.ck"))
    assert_same_state(sim, resumed)
    for _ in range(12):
        sim.step()
        resumed.step()
        assert _fingerprint(sim) == _fingerprint(resumed)
    assert_same_state(sim, resumed)
    assert sim.rng.random() == resumed.rng.random()


@pytest.mark.parametrize("case", list(RESUMES))
def test_work_arrays_are_scratch(tmp_path, case):
    """What is not stored is rewritten before it is read: poisoned after the restore, the run is the same."""
    overrides, until, before_save = RESUMES[case]
    sim = Simulation(tiny(**overrides), seed=4)
    sim.run(until=until)
    if before_save is not None:
        before_save(sim)
    resumed = Simulation.load(sim.save(tmp_path / "mid.ck"))
    for where, names in SCRATCH.items():
        obj = {"sim": resumed, "sim.wind": resumed.wind, "sim.heat": resumed.heat}[where]
        for name in names:
            if obj is not None and hasattr(obj, name):
                getattr(obj, name)[...] = 1e30
    for _ in range(25):
        sim.step()
        resumed.step()
        assert _fingerprint(sim) == _fingerprint(resumed)


def test_payload_is_an_npz_numpy_opens_without_pickle(good):
    with np.load(io.BytesIO(good[HEAD:]), allow_pickle=False) as z:
        assert z["positions"].shape == (6, 2) and z["positions"].dtype == np.float64
        assert json.loads(z["state.json"])["format"] == "huddle_env.Simulation"
