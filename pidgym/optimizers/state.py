"""Saving and restoring the whole state of an :class:`~pidgym.optimizers.Optimizer` (a mixin).

:meth:`~StateMixin.state_dict` gathers the per-run attributes a subclass lists in
``state_keys`` and the base bookkeeping (best point, history, Pareto archive, hypervolume
records, counters, the PCG64 state); :meth:`~StateMixin.save_state` writes them with
:mod:`pidgym.optimizers.persistence`; :func:`pidgym.optimizers.registry.load_optimizer` rebuilds
an optimiser from such a file that continues bit-identically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.optimizers.archive import ParetoArchive
from pidgym.optimizers.persistence import (
    STATE_FORMAT,
    STATE_VERSION,
    config_to_json,
    seed_to_json,
    write_state_file,
)
from pidgym.optimizers.space import SearchSpace


class StateMixin:
    """``state_dict``, ``save_state``, ``load_state`` and the restore they share."""

    name: str
    state_keys: tuple[str, ...]
    dim: int
    space: SearchSpace
    rng: np.random.Generator
    n_evals: int
    n_iters: int
    n_tells: int
    n_obj: int
    _best_x: np.ndarray | None
    _best_f: float
    _best_v: float
    _hist: list[tuple[float, float]]
    _pending: Any
    _archive: ParetoArchive | None
    _ref_point: np.ndarray | None
    _hv_every: int
    _hv_next: int
    _hv_hist: list[tuple[float, float]]

    def state_dict(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The whole state as ``(meta, arrays)``: JSON-ready metadata and named arrays."""
        if self._pending is not None:
            raise RuntimeError(
                "cannot save the state while an ask() is pending; save between tell() and ask()"
            )
        arrays: dict[str, np.ndarray] = {}
        kinds: dict[str, str] = {}
        scalars: dict[str, Any] = {}
        for key in self.state_keys:
            value = getattr(self, key)
            if isinstance(value, np.ndarray):
                arrays[f"state.{key}"] = value
                kinds[key] = "array"
            elif isinstance(value, float | np.floating):
                arrays[f"state.{key}"] = np.array(value, dtype=np.float64)
                kinds[key] = "float"
            elif value is None or isinstance(value, bool | int | str | np.integer | np.bool_):
                scalars[key] = value.item() if isinstance(value, np.generic) else value
                kinds[key] = "json"
            else:
                raise TypeError(f"state attribute {key!r} has unsupported type {type(value)}")
        arrays["base.best_f"] = np.array(self._best_f)
        arrays["base.best_v"] = np.array(self._best_v)
        if self._best_x is not None:
            arrays["base.best_x"] = self._best_x
        arrays["base.history"] = np.array(self._hist, dtype=float).reshape(-1, 2)
        if self._archive is not None:
            arrays["base.archive_x"] = self._archive.X
            arrays["base.archive_f"] = self._archive.F
            arrays["base.archive_v"] = self._archive.V
        if self._ref_point is not None:
            arrays["base.ref_point"] = self._ref_point
            arrays["base.hv_history"] = np.array(self._hv_hist, dtype=float).reshape(-1, 2)
        seed = seed_to_json(self.seed)
        meta = {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "optimizer": self.name,
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "config": config_to_json(self.config),
            "space": self.space.to_config(),
            "seed": seed,
            "rng": self.rng.bit_generator.state,
            "counters": {"n_evals": self.n_evals, "n_iters": self.n_iters, "n_tells": self.n_tells},
            "objectives": {
                "n_obj": self.n_obj,
                "hv_every": self._hv_every,
                "hv_next": self._hv_next,
            },  # fmt: skip
            "kinds": kinds,
            "scalars": scalars,
        }
        return meta, arrays

    def save_state(self, path: str | os.PathLike[str]) -> Path:
        """Write the whole state to ``path`` (format: :mod:`pidgym.optimizers.persistence`).

        An uncompressed zip of ``meta.json`` (format tag, version, registry name, class path,
        config, search space, seed, the PCG64 bit-generator state, counters) and one ``.npy``
        per state array (``state.<key>``, ``base.best_x``, ``base.best_f``, ``base.best_v``,
        ``base.history``); no pickle, bit-exact, written atomically.
        """
        meta, arrays = self.state_dict()
        return write_state_file(path, meta, arrays)

    def _restore(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        for key, kind in meta["kinds"].items():
            if kind == "array":
                setattr(self, key, np.array(arrays[f"state.{key}"]))  # writable copy
            elif kind == "float":
                setattr(self, key, float(arrays[f"state.{key}"]))
            else:
                setattr(self, key, meta["scalars"][key])
        self.rng.bit_generator.state = meta["rng"]
        c = meta["counters"]
        self.n_evals, self.n_iters, self.n_tells = c["n_evals"], c["n_iters"], c["n_tells"]
        self._best_f = float(arrays["base.best_f"])
        self._best_v = float(arrays["base.best_v"])
        bx = arrays.get("base.best_x")
        self._best_x = None if bx is None else np.array(bx)
        self._hist = [(float(a), float(b)) for a, b in arrays["base.history"]]
        obj = meta.get("objectives", {})  # absent in files written before multi-objective
        self.n_obj = int(obj.get("n_obj", 1 if self.n_evals else 0))
        self._hv_every = int(obj.get("hv_every", 1))
        self._hv_next = int(obj.get("hv_next", 0))
        self._archive = None
        if "base.archive_f" in arrays:
            self._archive = ParetoArchive(self.dim, self.n_obj)
            self._archive.restore(
                arrays["base.archive_x"], arrays["base.archive_f"], arrays["base.archive_v"]
            )
        self._ref_point = None
        self._hv_hist = []
        if "base.ref_point" in arrays:
            self._ref_point = np.array(arrays["base.ref_point"], dtype=float)
            self._hv_hist = [(float(a), float(b)) for a, b in arrays["base.hv_history"]]
        self._pending = None
