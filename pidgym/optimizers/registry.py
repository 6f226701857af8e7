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

import importlib
import os
from typing import Any

import numpy as np

from pidgym.errors import UnknownNameError
from pidgym.optimizers.base import Optimizer
from pidgym.optimizers.config import make_config
from pidgym.optimizers.persistence import config_from_json, read_state_file
from pidgym.optimizers.resampling import ConstraintFn
from pidgym.optimizers.space import SearchSpace
from pidgym.registry import Registry, qualname

ENTRY_POINT_GROUP = "pidgym.optimizers"


def _check_optimizer(name: str, cls: Any) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Optimizer)):
        raise TypeError(f"can only register Optimizer subclasses, got {cls!r}")


def _name_class(name: str, cls: Any) -> None:
    if cls.__dict__.get("name", "") == "":
        cls.name = name


OPTIMIZERS: Registry[type[Optimizer]] = Registry(
    "optimizer", ENTRY_POINT_GROUP, _check_optimizer, _name_class
)
"""The optimiser registry (built-ins, decorator registrations and entry-point plug-ins)."""


def _add(name: str, cls: type[Optimizer]) -> None:
    OPTIMIZERS.add(name, cls)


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
    OPTIMIZERS.remove(name)


def load_plugins(refresh: bool = False) -> dict[str, str]:
    """Register every entry point of the group ``pidgym.optimizers``; return load errors.

    A plug-in that fails to import is skipped with a warning (and listed in the returned
    ``name -> error`` mapping) so that one broken package cannot break pidgym.
    """
    return OPTIMIZERS.load_plugins(refresh=refresh)


def available_optimizers(refresh: bool = False) -> list[str]:
    """Sorted registry names (built-ins and plug-ins); ``refresh`` re-reads entry points."""
    return OPTIMIZERS.names(refresh=refresh)


def get_optimizer_class(name: str) -> type[Optimizer]:
    """The class registered as ``name``; unknown names raise with a "did you mean"."""
    return OPTIMIZERS.get(name)


def resolve_class(name: str, class_path: str) -> type[Optimizer]:
    """Find the class of a saved state: by registry name, else by ``module:qualname``."""
    try:
        cls = get_optimizer_class(name)
        if qualname(cls) == class_path:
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


def load_optimizer(
    path: str | os.PathLike[str],
    constraint: ConstraintFn | None = None,
    *,
    expected: type[Optimizer] = Optimizer,
) -> Optimizer:
    """Rebuild an optimiser saved by :meth:`Optimizer.save_state`; it continues bit-identically.

    The class is found by its registry name, else by its ``module:qualname``
    (:func:`resolve_class`); ``expected`` (a subclass) is checked. The constraint callback is
    code, not state: pass it again.
    """
    meta, arrays = read_state_file(path)
    klass = resolve_class(meta["optimizer"], meta["class"])
    if not issubclass(klass, expected):
        raise TypeError(f"{path} holds a {klass.__name__}, not a {expected.__name__}")
    space = SearchSpace.from_config(meta["space"])
    config = klass.config_cls(**config_from_json(klass.config_cls, meta["config"]))
    seed = meta["seed"]
    if isinstance(seed, dict):
        seed = np.random.SeedSequence(seed["entropy"], spawn_key=tuple(seed["spawn_key"]))
    opt = klass(space, config=config, seed=seed, constraint=constraint)
    opt._restore(meta, arrays)
    return opt
