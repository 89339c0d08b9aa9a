"""The observation/reward normaliser of a trained model as data, read back without pickle.

``agents.train`` writes, beside ``model.zip``, the statistics of its SB3 ``VecNormalize``:

- ``vecnormalize.npz``: ``obs_mean``, ``obs_var`` (float64, one value per observation component)
  and ``ret_mean``, ``ret_var`` (float64 scalars, the discounted-return statistics);
- ``vecnormalize.json``: ``obs_count``, ``ret_count``, ``clip_obs``, ``clip_reward``, ``epsilon``,
  ``gamma``, ``norm_obs``, ``norm_reward`` (and a format name and version).

(``model_best.zip`` goes with ``vecnormalize_best.npz`` / ``.json``.) :meth:`NormaliserStats.load`
reads them with ``numpy.load(allow_pickle=False)`` and ``json.loads``, checking names, dtypes,
shapes, types and ranges. A ``vecnormalize.pkl`` (SB3's own format, a pickle: loading it can run
code from the file) is refused. The model itself, an SB3 ``.zip``, holds pickled objects that
SB3 unpickles on load: load only models you trust.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "agents.VecNormalizeStats"
VERSION = 1
#: largest statistics file read, bytes (a 10-component observation's are ~1 kB)
MAX_BYTES = 1 << 20
_ARRAYS = ("obs_mean", "obs_var", "ret_mean", "ret_var")
_KEYS = {"format": str, "version": int, "obs_count": float, "ret_count": float, "clip_obs": float,
         "clip_reward": float, "epsilon": float, "gamma": float, "norm_obs": bool, "norm_reward": bool}


class NormaliserError(ValueError):
    """Normaliser statistics that are missing, a pickle, damaged or not statistics."""


@dataclass(frozen=True)
class NormaliserStats:
    """VecNormalize's statistics and settings; :meth:`normalize_obs` is VecNormalize's, bit for bit."""

    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: float
    ret_var: float
    ret_count: float
    clip_obs: float
    clip_reward: float
    epsilon: float
    gamma: float
    norm_obs: bool
    norm_reward: bool

    @classmethod
    def from_vecnormalize(cls, vn: Any) -> NormaliserStats:
        """The statistics of an SB3 ``VecNormalize`` (Box observations)."""
        return cls(obs_mean=np.array(vn.obs_rms.mean, dtype=np.float64), obs_var=np.array(vn.obs_rms.var, dtype=np.float64),
                   obs_count=float(vn.obs_rms.count), ret_mean=float(vn.ret_rms.mean), ret_var=float(vn.ret_rms.var),
                   ret_count=float(vn.ret_rms.count), clip_obs=float(vn.clip_obs), clip_reward=float(vn.clip_reward),
                   epsilon=float(vn.epsilon), gamma=float(vn.gamma), norm_obs=bool(vn.norm_obs),
                   norm_reward=bool(vn.norm_reward))

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """``clip((obs − mean) / sqrt(var + epsilon), ±clip_obs)`` as float32 (unchanged if ``norm_obs`` is off)."""
        if not self.norm_obs:
            return np.array(obs, copy=True)
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                       -self.clip_obs, self.clip_obs).astype(np.float32)

    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``<stem>.npz`` and ``<stem>.json``; returns both paths."""
        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        npz, js = stem.with_name(stem.name + ".npz"), stem.with_name(stem.name + ".json")
        with open(npz, "wb") as fh:
            np.savez(fh, obs_mean=self.obs_mean, obs_var=self.obs_var, ret_mean=np.float64(self.ret_mean),
                     ret_var=np.float64(self.ret_var))
        meta = {"format": FORMAT, "version": VERSION, **{k: getattr(self, k) for k in _KEYS if k not in ("format", "version")}}
        js.write_text(json.dumps(meta, indent=1) + "\n")
        return npz, js

    @classmethod
    def load(cls, stem: str | Path) -> NormaliserStats:
        """Read ``<stem>.npz`` and ``<stem>.json`` (no pickle); :class:`NormaliserError` if anything is off."""
        stem = Path(stem)
        npz, js = stem.with_name(stem.name + ".npz"), stem.with_name(stem.name + ".json")
        pkl = stem.with_name(stem.name + ".pkl")
        if not (npz.exists() and js.exists()):
            if pkl.exists():
                raise NormaliserError(pickle_refusal(pkl))
            raise NormaliserError(f"{stem}: no normaliser statistics ({npz.name} and {js.name} expected)")
        for p in (npz, js):
            if not p.is_file():
                raise NormaliserError(f"{p}: not a regular file")
            if p.stat().st_size > MAX_BYTES:
                raise NormaliserError(f"{p}: {p.stat().st_size} bytes; normaliser statistics are at most {MAX_BYTES}")
        meta = _read_json(js)
        arrays = _read_npz(npz)
        n = arrays["obs_mean"].shape
        if arrays["obs_var"].shape != n or arrays["ret_mean"].shape != () or arrays["ret_var"].shape != ():
            raise NormaliserError(f"{npz}: obs_mean and obs_var must be 1-D of one length, ret_mean and ret_var "
                                  f"scalars; got shapes {[arrays[k].shape for k in _ARRAYS]}")
        if np.any(arrays["obs_var"] < 0) or arrays["ret_var"] < 0:
            raise NormaliserError(f"{npz}: variances must be >= 0")
        return cls(obs_mean=arrays["obs_mean"], obs_var=arrays["obs_var"], ret_mean=float(arrays["ret_mean"]),
                   ret_var=float(arrays["ret_var"]), **{k: meta[k] for k in _KEYS if k not in ("format", "version")})


def pickle_refusal(pkl: Path) -> str:
    """The one-line refusal of a pickled VecNormalize, with how to re-create the statistics."""
    stem = pkl.with_suffix("")
    return (f"{pkl}: normaliser statistics in SB3's pickle format, which agents.evaluate does not load (unpickling "
            f"can run code from the file); re-create them as {stem.name}.npz + {stem.name}.json: train again with "
            f"agents.train, or, for a file you trust, convert it once with agents.normaliser.NormaliserStats"
            f".from_vecnormalize(<the unpickled VecNormalize>).save({str(stem)!r})")


def _read_json(path: Path) -> dict[str, Any]:
    from huddle_env.validation import no_duplicate_keys, read_limited

    try:
        raw = read_limited(path, MAX_BYTES)  # a regular file, its size checked before it is read
    except ValueError as err:
        raise NormaliserError(str(err)) from None
    try:
        meta = json.loads(raw.decode("utf-8"), object_pairs_hook=no_duplicate_keys)
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise NormaliserError(f"{path}: not JSON ({type(err).__name__}: {err})") from None
    if not isinstance(meta, dict):
        raise NormaliserError(f"{path}: must hold a JSON object; got {type(meta).__name__}")
    extra, missing = sorted(meta.keys() - _KEYS.keys()), sorted(_KEYS.keys() - meta.keys())
    if extra or missing:
        raise NormaliserError(f"{path}: unknown keys {extra}, missing keys {missing}")
    for key, kind in _KEYS.items():
        value = meta[key]
        ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
        if ok and kind is float:
            ok = math.isfinite(value) and (value >= 0 if key == "gamma" else value > 0) and (key != "gamma" or value <= 1)
        if not ok:
            allowed = {bool: "true or false", str: "a string", int: "an integer",
                       float: "a number in [0, 1]" if key == "gamma" else "a finite number > 0"}[kind]
            raise NormaliserError(f"{path}: {key} must be {allowed}; got {value!r}"[:300])
    if meta["format"] != FORMAT or meta["version"] != VERSION:
        raise NormaliserError(f"{path}: format {meta['format']!r} version {meta['version']!r}; expected {FORMAT!r} "
                              f"version {VERSION}")
    return meta


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with zipfile.ZipFile(path) as zf:  # sizes first: np.load would decompress whatever a member claims
            infos = zf.infolist()
    except zipfile.BadZipFile as err:
        raise NormaliserError(f"{path}: not an .npz archive ({err})") from None
    names = sorted(i.filename for i in infos)
    if names != sorted(k + ".npy" for k in _ARRAYS):
        raise NormaliserError(f"{path}: members {names}; expected {sorted(k + '.npy' for k in _ARRAYS)}")
    if any(i.file_size > MAX_BYTES for i in infos):
        raise NormaliserError(f"{path}: a member is larger than {MAX_BYTES} bytes")
    out = {}
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in _ARRAYS:
                a = z[k]
                if a.dtype != np.float64 or a.ndim > 1 or not np.all(np.isfinite(a)):
                    raise NormaliserError(f"{path}: {k} must be finite float64 (1-D or scalar); got {a.dtype} "
                                          f"of shape {a.shape}")
                out[k] = a
    except NormaliserError:
        raise
    except Exception as err:  # an object array (allow_pickle=False refuses it), a damaged member, ...
        raise NormaliserError(f"{path}: unreadable ({type(err).__name__}: {err})") from None
    return out
