"""One registry class for everything pidgym looks up by name.

Problems, optimisers, Delta scenarios and exoskeleton presets are all found through a
:class:`Registry`: names are case-insensitive, an unknown name raises
:class:`~pidgym.errors.UnknownNameError` with a "did you mean" and the valid names, a
duplicate name raises (re-registering the very same object, e.g. after ``importlib.reload``,
is allowed), and third-party packages add entries through an entry-point group without
touching pidgym::

    [project.entry-points."pidgym.problems"]
    my-heater = "my_package.problems:HeaterProblem"

Entry points are read lazily on the first lookup of a missing name and again on
``names(refresh=True)``. A plug-in that fails to import is skipped with a warning (its error
is kept in :attr:`Registry.plugin_errors`), so one broken package cannot break pidgym.

Plant packages declare what they add to the generic registries in a *catalogue*: a module
named by the entry-point group ``pidgym.systems`` (the built-in plants are listed in pidgym's
own ``pyproject.toml`` the same way a third-party plant lists itself)::

    [project.entry-points."pidgym.systems"]
    my-robot = "my_package.catalogue"

Each registry reads the one attribute of every catalogue it cares about
(:func:`catalogue_entries`): ``PROBLEMS`` (the problem registry), ``ENVS`` and
``SCHEDULE_ENVS`` (the Gymnasium ids), ``SEGMENTERS`` (scheduling), ``COMMANDS`` (the plant's
``evaluate``/``reproduce`` hooks). An attribute may be a callable returning the value.
docs/architecture.md lists the attributes and their types.

This module sits at the bottom of the package (it imports nothing of pidgym's but the error
types), so every layer may use it.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import warnings
from collections.abc import Callable, Iterator
from importlib import metadata
from types import ModuleType
from typing import Any, Generic, TypeVar

from pidgym.errors import ConfigError, UnknownNameError

T = TypeVar("T")


def qualname(obj: object) -> str:
    """``module:qualname`` of a class or function (how entry points spell objects)."""
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', repr(obj))}"


class Registry(Generic[T]):
    """A strict, case-insensitive name -> object registry with entry-point plug-ins.

    Parameters
    ----------
    kind : str
        What the entries are, for messages (``"optimizer"``, ``"tuning problem"``, ...).
    group : str, optional
        Entry-point group read for plug-ins (``"pidgym.problems"``); ``None``: no plug-ins.
    check : callable, optional
        ``check(name, obj)`` raising ``TypeError`` for objects of the wrong kind.
    on_add : callable, optional
        ``on_add(name, obj)`` called after every registration (plug-ins included).
    builtins : callable, optional
        ``builtins(registry)`` registers the built-in entries; called once, before the first
        lookup (so the catalogues that declare them are read only when needed).
    """

    def __init__(
        self,
        kind: str,
        group: str | None = None,
        check: Callable[[str, T], None] | None = None,
        on_add: Callable[[str, T], None] | None = None,
        builtins: Callable[[Registry[T]], None] | None = None,
    ) -> None:
        self.kind = kind
        self.group = group
        self._check = check
        self._on_add = on_add
        self._builtins = builtins
        self._items: dict[str, T] = {}
        self._loaded = False
        self.plugin_errors: dict[str, str] = {}

    # ------------------------------------------------------------------ writing
    def add(self, name: str, obj: T) -> T:
        """Register ``obj`` under ``name``; returns ``obj`` (usable as a decorator body)."""
        if not isinstance(name, str):
            raise TypeError(f"{self.kind} name must be a string, got {type(name).__name__}")
        key = name.lower()
        if not key or key != key.strip():
            raise ConfigError(f"invalid {self.kind} name {name!r}")
        if self._check is not None:
            self._check(key, obj)
        old = self._items.get(key)
        if old is not None and old is not obj and qualname(old) != qualname(obj):
            raise ConfigError(
                f"a {self.kind} named {key!r} is already registered ({qualname(old)}); "
                "choose another name or remove the old entry first"
            )
        self._items[key] = obj
        if self._on_add is not None:
            self._on_add(key, obj)
        return obj

    def remove(self, name: str) -> None:
        """Forget ``name`` (for notebooks and tests); unknown names are ignored."""
        self._items.pop(name.lower(), None)

    def decorator(self, name: str | None = None) -> Callable[[T], T]:
        """``@registry.decorator("name")`` registers the decorated object."""

        def deco(obj: T) -> T:
            return self.add(name or getattr(obj, "__name__", "").lower(), obj)

        return deco

    # ------------------------------------------------------------------ plug-ins
    def load_plugins(self, refresh: bool = False) -> dict[str, str]:
        """Register every entry point of :attr:`group`; return ``name -> load error``."""
        self._load_builtins()
        if self.group is None or (self._loaded and not refresh):
            return dict(self.plugin_errors)
        self._loaded = True
        importlib.invalidate_caches()
        for ep in metadata.entry_points(group=self.group):
            key = ep.name.lower()
            if key in self._items and qualname(self._items[key]) == ep.value.replace(" ", ""):
                continue
            try:
                self.add(key, ep.load())
                self.plugin_errors.pop(key, None)
            except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break pidgym
                self.plugin_errors[key] = f"{type(exc).__name__}: {exc}"
                warnings.warn(
                    f"could not load pidgym {self.kind} plug-in {ep.name!r} ({ep.value}): {exc}",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return dict(self.plugin_errors)

    def _load_builtins(self) -> None:
        if self._builtins is not None:
            builtins, self._builtins = self._builtins, None
            builtins(self)

    # ------------------------------------------------------------------ reading
    def names(self, refresh: bool = False) -> list[str]:
        """Sorted registered names (built-ins and plug-ins)."""
        self.load_plugins(refresh=refresh)
        return sorted(self._items)

    def get(self, name: str) -> T:
        """The object registered as ``name``; unknown names raise with a "did you mean"."""
        if not isinstance(name, str):
            raise TypeError(f"{self.kind} name must be a string, got {type(name).__name__}")
        key = name.lower()
        self._load_builtins()
        if key not in self._items:
            self.load_plugins()
        if key not in self._items and self.group is not None:
            self.load_plugins(refresh=True)
        if key not in self._items:
            valid = sorted(self._items)
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UnknownNameError(f"unknown {self.kind} {name!r}{hint}; valid: {valid}")
        return self._items[key]

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        self._load_builtins()
        if name.lower() not in self._items:
            self.load_plugins()
        return name.lower() in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, group={self.group!r}, {len(self._items)} entries)"


# ---------------------------------------------------------------------- plant catalogues
SYSTEMS_GROUP = "pidgym.systems"
"""Entry-point group naming each plant package's catalogue module."""


@functools.lru_cache(maxsize=1)
def system_catalogues() -> tuple[tuple[str, ModuleType], ...]:
    """``(name, catalogue module)`` of every plant declared in :data:`SYSTEMS_GROUP`, by name.

    A catalogue that fails to import is skipped with a ``RuntimeWarning`` naming it, like a
    broken plug-in. Cached; :func:`refresh_catalogues` reads the entry points again.
    """
    out: dict[str, ModuleType] = {}
    for ep in metadata.entry_points(group=SYSTEMS_GROUP):
        try:
            module = importlib.import_module(ep.value.strip())
        except Exception as exc:  # noqa: BLE001 - a broken plant must not break pidgym
            warnings.warn(
                f"could not load pidgym plant catalogue {ep.name!r} ({ep.value}): {exc}",
                RuntimeWarning,
                stacklevel=2,
            )
            continue
        out.setdefault(ep.name.lower(), module)
    return tuple(sorted(out.items()))


def refresh_catalogues() -> None:
    """Forget the cached catalogues (after installing a plant package in a running process)."""
    system_catalogues.cache_clear()


def catalogue_entries(attribute: str) -> list[tuple[str, Any]]:
    """``(plant, value)`` of ``attribute`` in every catalogue that defines it.

    A callable attribute is called (catalogues that compute their entries, e.g. one problem per
    member of a plant family). See :func:`system_catalogues`.
    """
    out: list[tuple[str, Any]] = []
    for name, module in system_catalogues():
        value = getattr(module, attribute, None)
        if value is None:
            continue
        out.append((name, value() if callable(value) else value))
    return out


def catalogue_mapping(attribute: str) -> dict[str, Any]:
    """The mappings that the catalogues declare under ``attribute`` (e.g. ``ENVS``: env id ->
    problem), merged into one ``dict`` in catalogue-name order."""
    out: dict[str, Any] = {}
    for _, mapping in catalogue_entries(attribute):
        out.update(mapping)
    return out
