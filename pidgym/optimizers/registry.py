"""The optimiser registry: built-ins, ``@register_optimizer`` and entry-point plug-ins.

Third-party packages register optimisers without touching pidgym, either

* in code, with the :func:`register_optimizer` decorator, or
* declaratively, with an entry point in the group ``pidgym.optimizers`` whose name is the
  registry name and whose object is the :class:`~pidgym.optimizers.Optimizer` subclass::

      [project.entry-points."pidgym.optimizers"]
      my-es = "my_package.es:MyES"

Entry points are read in one place (:func:`load_plugins`), lazily on the first lookup and
again on ``available_optimizers(refresh=True)``. Names are lower case; a duplicate name raises
(re-registering the very same class, e.g. after ``importlib.reload``, is allowed).
"""

from __future__ import annotations

import difflib
import importlib
import warnings
from importlib import metadata
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, UnknownNameError
from pidgym.optimizers.base import ConstraintFn, Optimizer
from pidgym.optimizers.config import make_config
from pidgym.optimizers.space import SearchSpace

ENTRY_POINT_GROUP = "pidgym.optimizers"

_REGISTRY: dict[str, type[Optimizer]] = {}
_PLUGINS_LOADED = False
_PLUGIN_ERRORS: dict[str, str] = {}


def _qualname(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _add(name: str, cls: type[Optimizer]) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Optimizer)):
        raise TypeError(f"can only register Optimizer subclasses, got {cls!r}")
    key = name.lower()
    if not key or key != key.strip():
        raise ConfigError(f"invalid optimizer name {name!r}")
    old = _REGISTRY.get(key)
    if old is not None and _qualname(old) != _qualname(cls):
        raise ConfigError(
            f"an optimizer named {key!r} is already registered ({_qualname(old)}); "
            "choose another name or call unregister_optimizer() first"
        )
    _REGISTRY[key] = cls
    if cls.__dict__.get("name", "") == "":
        cls.name = key


def register_optimizer(
    name: str | type[Optimizer] | None = None, cls: type[Optimizer] | None = None
):
    """Register an :class:`Optimizer` subclass under ``name`` (decorator or plain call).

    Usage: ``@register_optimizer("my-es")``, ``@register_optimizer`` (uses ``cls.name`` or the
    lower-cased class name) or ``register_optimizer("my-es", MyES)``.
    """
    if isinstance(name, type):  # bare decorator
        _add(name.__dict__.get("name") or name.__name__.lower(), name)
        return name
    if cls is not None:
        _add(name or cls.__dict__.get("name") or cls.__name__.lower(), cls)
        return cls

    def deco(klass: type[Optimizer]) -> type[Optimizer]:
        _add(name or klass.__dict__.get("name") or klass.__name__.lower(), klass)
        return klass

    return deco


def unregister_optimizer(name: str) -> None:
    """Remove ``name`` from the registry (for notebooks and tests)."""
    _REGISTRY.pop(name.lower(), None)


def load_plugins(refresh: bool = False) -> dict[str, str]:
    """Register every entry point of the group ``pidgym.optimizers``; return load errors.

    A plug-in that fails to import is skipped with a warning (and listed in the returned
    ``name -> error`` mapping) so that one broken package cannot break pidgym.
    """
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED and not refresh:
        return dict(_PLUGIN_ERRORS)
    _PLUGINS_LOADED = True
    importlib.invalidate_caches()
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        key = ep.name.lower()
        if key in _REGISTRY and _qualname(_REGISTRY[key]) == ep.value.replace(" ", ""):
            continue
        try:
            cls = ep.load()
            _add(key, cls)
            _PLUGIN_ERRORS.pop(key, None)
        except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break pidgym
            _PLUGIN_ERRORS[key] = f"{type(exc).__name__}: {exc}"
            warnings.warn(
                f"could not load pidgym optimizer plug-in {ep.name!r} ({ep.value}): {exc}",
                RuntimeWarning,
                stacklevel=2,
            )
    return dict(_PLUGIN_ERRORS)


def available_optimizers(refresh: bool = False) -> list[str]:
    """Sorted registry names (built-ins and plug-ins); ``refresh`` re-reads entry points."""
    load_plugins(refresh=refresh)
    return sorted(_REGISTRY)


def get_optimizer_class(name: str) -> type[Optimizer]:
    """The class registered as ``name``; unknown names raise with a "did you mean"."""
    if not isinstance(name, str):
        raise TypeError(f"optimizer name must be a string, got {type(name).__name__}")
    key = name.lower()
    if key not in _REGISTRY:
        load_plugins()
    if key not in _REGISTRY:
        load_plugins(refresh=True)
    if key not in _REGISTRY:
        valid = sorted(_REGISTRY)
        close = difflib.get_close_matches(key, valid, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise UnknownNameError(f"unknown optimizer {name!r}.{hint} Registered optimizers: {valid}")
    return _REGISTRY[key]


def resolve_class(name: str, class_path: str) -> type[Optimizer]:
    """Find the class of a saved state: by registry name, else by ``module:qualname``."""
    try:
        cls = get_optimizer_class(name)
        if _qualname(cls) == class_path:
            return cls
    except UnknownNameError:
        pass
    module, _, qual = class_path.partition(":")
    try:
        obj: Any = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UnknownNameError(
            f"cannot find optimizer {name!r} ({class_path}) to restore; install or register it"
        ) from exc
    return obj


def make_optimizer(
    name: str,
    space: SearchSpace,
    seed: int | np.random.SeedSequence | None = 0,
    *,
    constraint: ConstraintFn | None = None,
    **config: Any,
) -> Optimizer:
    """Build the optimiser registered as ``name`` with config overrides.

    Parameters
    ----------
    name : str
        Registry name, e.g. ``"pso"``, ``"de"``, ``"psode"``, ``"ga"``, ``"bas"``, ``"ibas"``.
    space : SearchSpace
        The box to search.
    seed : int, SeedSequence or None
        Seed of the optimiser's generator (same seed -> bit-identical run).
    constraint : callable, optional
        Cheap ask-time constraint, see :class:`~pidgym.optimizers.Optimizer`.
    **config
        Overrides of the algorithm's frozen config dataclass (``pop_size=30``, ...). Unknown
        keys raise :class:`~pidgym.optimizers.base.UnknownOptionError` listing the valid ones.
    """
    cls = get_optimizer_class(name)
    cfg = make_config(cls.config_cls, name, **config)
    return cls(space, config=cfg, seed=seed, constraint=constraint)
