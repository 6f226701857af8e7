"""The optimiser state file: a zip of ``meta.json`` and ``.npy`` arrays (no pickle).

Layout (version 1), written atomically by :func:`write_state_file`:

* ``meta.json`` — UTF-8 JSON: ``format`` (``"pidgym-optimizer-state"``), ``version``,
  ``optimizer`` (registry name), ``class`` (``module:qualname``), ``config`` (dataclass
  fields), ``space`` (:meth:`SearchSpace.to_config`), ``seed``, ``rng`` (the bit generator's
  state dict; PCG64 ``state``/``inc`` are plain integers), ``counters``, ``kinds`` and
  ``scalars`` (integer, boolean and string state);
* ``<name>.npy`` — one NumPy array per entry of ``arrays`` (float64 keeps floats bit-exact).

The file is an uncompressed zip, so ``numpy.load(path, allow_pickle=False)`` opens it too.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.jsonio import atomic_write_bytes
from pidgym.optimizers.config import OptimizerConfig

STATE_FORMAT = "pidgym-optimizer-state"
STATE_VERSION = 1


def write_state_file(
    path: str | os.PathLike[str], meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> Path:
    """Write ``meta`` (JSON) and ``arrays`` to ``path`` atomically (temporary file + rename)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.writestr("meta.json", json.dumps(meta, indent=1, allow_nan=False))
        for key, arr in arrays.items():
            item = io.BytesIO()
            np.lib.format.write_array(item, np.asarray(arr), allow_pickle=False)
            zf.writestr(f"{key}.npy", item.getvalue())
    return atomic_write_bytes(path, buf.getvalue())


def read_state_file(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read ``(meta, arrays)`` from a state file written by :meth:`Optimizer.save_state`."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path, "r") as zf:
            meta = json.loads(zf.read("meta.json").decode("utf-8"))
            arrays = {}
            for info in zf.infolist():
                if info.filename.endswith(".npy"):
                    with zf.open(info) as fh:
                        arr = np.lib.format.read_array(io.BytesIO(fh.read()), allow_pickle=False)
                    arrays[info.filename[:-4]] = arr
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not a pidgym optimizer state file") from exc
    if meta.get("format") != STATE_FORMAT:
        raise ConfigError(f"{path} is not a pidgym optimizer state file (format tag missing)")
    if meta.get("version") != STATE_VERSION:
        raise ConfigError(
            f"{path} has state format version {meta.get('version')}, this pidgym reads "
            f"version {STATE_VERSION}"
        )
    return meta, arrays


def seed_to_json(seed: Any) -> Any:
    """JSON form of a seed: int, None, ``{"entropy", "spawn_key"}`` or a repr string."""
    if isinstance(seed, np.random.SeedSequence):
        return {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)}
    if isinstance(seed, np.integer):
        return int(seed)
    if seed is None or isinstance(seed, int):
        return seed
    return repr(seed)


def config_to_json(config: OptimizerConfig) -> dict[str, Any]:
    out = {}
    for k, v in config.to_dict().items():
        if isinstance(v, tuple):
            v = list(v)
        if isinstance(v, float) and not np.isfinite(v):
            v = {"float": repr(v)}
        out[k] = v
    return out


def config_from_json(config_cls: type[OptimizerConfig], d: dict[str, Any]) -> dict[str, Any]:
    types = {f.name: f.type for f in dataclasses.fields(config_cls)}
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and set(v) == {"float"}:
            v = float(v["float"])
        elif isinstance(v, list) and "tuple" in str(types.get(k, "")):
            v = tuple(v)
        out[k] = v
    return out
