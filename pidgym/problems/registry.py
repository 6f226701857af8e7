"""The problem registry: the plants' problems, ``register_problem`` and entry-point plug-ins.

A registered problem is a :class:`ProblemInfo`: a :class:`~pidgym.problems.base.Problem`
subclass (or factory) plus fixed default options. Plant packages declare theirs in their
catalogue (``PROBLEMS``, a sequence of :class:`ProblemDeclaration`-shaped mappings; see
:func:`pidgym.registry.catalogue_entries`), read on the first lookup; the problem class is
imported only when the problem is built. A single third-party problem may also register
through the entry-point group ``pidgym.problems``, whose object is a ``Problem`` subclass or a
``ProblemInfo``::

    [project.entry-points."pidgym.problems"]
    my-heater = "my_package.problems:HeaterProblem"

A loop spec file (``*.toml``) names the problem that a catalogue declares as its
``SPEC_PROBLEM``, with the option ``spec`` set to the file.

Every consumer — ``pidgym tune``/``campaign``/``report``/``evaluate``, the Gymnasium envs,
``train-rl``/``compare-rl`` — builds problems with :func:`make_problem` by name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from pidgym.errors import ConfigError
from pidgym.problems.base import Problem
from pidgym.registry import Registry, catalogue_entries

ENTRY_POINT_GROUP = "pidgym.problems"


@dataclass(frozen=True)
class ProblemInfo:
    """A registered problem: its class (or factory), fixed option defaults, a description."""

    factory: Callable[..., Problem]
    description: str = ""
    defaults: Mapping[str, Any] = field(default_factory=dict)

    @property
    def family(self) -> str:
        """The plant family of the problem class (``""`` if unknown)."""
        return str(getattr(self.factory, "family", ""))


def _as_info(name: str, obj: Any) -> None:
    if isinstance(obj, ProblemInfo):
        return
    if isinstance(obj, type) and issubclass(obj, Problem):
        return
    if callable(obj):
        return
    raise TypeError(f"problem {name!r}: expected a Problem subclass or a ProblemInfo, got {obj!r}")


class LazyProblem:
    """A problem class named by ``"module:Class"``, imported on first use."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.__module__, _, self.__qualname__ = path.partition(":")

    def load(self) -> Any:
        """The problem class itself (imports its module)."""
        module, _, name = self.path.partition(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, **options: Any) -> Any:
        return self.load()(**options)

    def __getattr__(self, attr: str) -> Any:
        if attr in ("OPTIONS", "RANDOMIZED_OPTIONS", "family", "heldout_key", "__doc__"):
            return getattr(self.load(), attr)
        raise AttributeError(attr)


DECLARATION_KEYS = frozenset({"name", "target", "description", "defaults"})
"""Keys of one problem declaration in a catalogue's ``PROBLEMS``: ``name`` (str), ``target``
(``"module:Class"``), optional ``description`` (str) and ``defaults`` (option mapping)."""


def _register_declared(registry: Registry[Any]) -> None:
    """Register every problem that a plant catalogue declares (lazily imported)."""
    lazy: dict[str, LazyProblem] = {}
    for plant, declarations in catalogue_entries("PROBLEMS"):
        for decl in declarations:
            extra = set(decl) - DECLARATION_KEYS
            if extra or not {"name", "target"} <= set(decl):
                raise ConfigError(
                    f"plant catalogue {plant!r}: a problem declaration needs 'name' and "
                    f"'target' and only {sorted(DECLARATION_KEYS)}; got {sorted(decl)}"
                )
            factory = lazy.setdefault(decl["target"], LazyProblem(decl["target"]))
            registry.add(
                decl["name"],
                ProblemInfo(factory, decl.get("description", ""), dict(decl.get("defaults", {}))),
            )


def spec_problem() -> str:
    """The problem a loop spec file (``*.toml``) names (a catalogue's ``SPEC_PROBLEM``)."""
    names = [name for _, name in catalogue_entries("SPEC_PROBLEM")]
    if not names:
        raise ConfigError("no installed plant takes a loop spec file (*.toml)")
    return names[0]


PROBLEMS: Registry[Any] = Registry(
    "tuning problem", ENTRY_POINT_GROUP, _as_info, builtins=_register_declared
)
"""Name -> :class:`ProblemInfo` (plug-ins may register a bare ``Problem`` subclass)."""


def register_problem(
    name: str,
    factory: Callable[..., Problem],
    *,
    description: str = "",
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Register ``factory`` (a Problem subclass) under ``name`` with fixed ``defaults``."""
    PROBLEMS.add(name, ProblemInfo(factory, description, dict(defaults or {})))


def is_spec_file(name: Any) -> bool:
    """Whether ``name`` names a loop spec file (``*.toml``) rather than a registered problem."""
    return isinstance(name, str) and name.lower().endswith(".toml")


def problem_info(name: str) -> ProblemInfo:
    """The registry entry of ``name`` (clear error with "did you mean" when unknown); a loop
    spec file ``*.toml`` is the problem ``loop`` with that spec."""
    if is_spec_file(name):
        base = problem_info(spec_problem())
        return ProblemInfo(base.factory, f"user loop {name}", {"spec": name})
    obj = PROBLEMS.get(name)
    if isinstance(obj, ProblemInfo):
        return obj
    doc = (obj.__doc__ or "").strip().splitlines()
    return ProblemInfo(obj, doc[0] if doc else "", {})


def available_problems() -> list[str]:
    """Names of the registered problems (sorted)."""
    return PROBLEMS.names()


def make_problem(name: str | Problem, **options: Any) -> Problem:
    """Build the problem registered as ``name`` with ``options`` (validated by its typed
    options: unknown keys, wrong types and bad values are one-line errors naming the option).

    A :class:`Problem` instance is returned as is (``options`` must then be empty).
    """
    if isinstance(name, Problem):
        if options:
            raise ConfigError(
                f"options {sorted(options)} given together with a built problem {name.name!r}"
            )
        return name
    info = problem_info(name)
    cls = info.factory
    key = name if is_spec_file(name) else name.lower()
    try:
        if hasattr(cls, "load") and not isinstance(cls, type):
            cls = cls.load()  # a lazily imported built-in
        problem = _build(cls, key, {**info.defaults, **options})
    except ImportError as exc:
        raise ConfigError(f"tuning problem {key!r} is not available: {exc}") from exc
    return problem


def _build(cls: Callable[..., Problem], key: str, options: dict[str, Any]) -> Problem:
    # the name is known before __init__ so that option errors name the problem
    if isinstance(cls, type) and issubclass(cls, Problem):
        problem = cls.__new__(cls)
        problem.name = key
        problem.__init__(**options)  # type: ignore[misc]
        return problem
    problem = cls(**options)
    problem.name = key
    return problem


def check_problem_options(name: str, options: Mapping[str, Any], owner: str) -> dict[str, Any]:
    """Validate ``options`` of problem ``name`` without building it (every option's type,
    range and check, e.g. a waypoint file's size); returns the resolved options.

    A problem class without declared options accepts anything (returned as given)."""
    info = problem_info(name)
    opts = getattr(info.factory, "OPTIONS", None)
    if opts is None:
        return {**info.defaults, **options}
    return opts.resolve({**info.defaults, **options}, owner)


def problem_accepts(name: str, option: str) -> bool:
    """Whether problem ``name`` declares the option ``option``."""
    factory = problem_info(name).factory
    opts = getattr(factory, "OPTIONS", None)
    return opts is not None and option in opts
