"""Typed options: every problem, env, scenario and campaign option is declared once.

An :class:`Option` says what one keyword accepts — its type, range, allowed values — and an
:class:`OptionSet` resolves a mapping of them: unknown keys, wrong types, values out of range
and NaN are a one-line :class:`~pidgym.errors.ConfigError` naming the option, the value and
what is allowed. Python keyword arguments and TOML values are **not** converted: ``"false"``
for a ``bool`` option is an error, never ``True``. Only the command line's ``key=value``
strings (``--problem-option``, ``--config``) are parsed, strictly, by :func:`parse_value`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.errors import ConfigError

_MISSING = object()


def _type_name(kind: type) -> str:
    names = {bool: "a boolean (true/false)", int: "an integer", float: "a number", str: "a string"}
    return names.get(kind, "a table (key = value mapping)")


@dataclass(frozen=True)
class Option:
    """One typed option.

    Attributes
    ----------
    name : str
    kind : {bool, int, float, str}
        The accepted type (``int`` accepts no bool; ``float`` accepts ints, no bool, no NaN).
    default : Any
        Value when the option is not given.
    doc : str
        One line: meaning and units.
    choices : tuple, optional
        Allowed values (strings).
    low, high : float, optional
        Inclusive range of numbers.
    low_exclusive : bool
        ``low`` itself is not allowed.
    none_ok : bool
        ``None`` is allowed (means "off"/"derived").
    accept : tuple of type
        Further Python types taken as they are (e.g. a scenario object).
    convert : callable, optional
        Applied to accepted ``accept``-type values (e.g. a path to a string).
    check : callable, optional
        ``check(value, owner)`` on the validated value, raising
        :class:`~pidgym.errors.ConfigError` for values the type and range cannot express
        (e.g. a waypoint file whose sampled path would not fit in memory).
    """

    name: str
    kind: type
    default: Any = None
    doc: str = ""
    choices: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    low_exclusive: bool = False
    none_ok: bool = False
    accept: tuple[type, ...] = ()
    convert: Callable[[Any], Any] | None = None
    check: Callable[[Any, str], None] | None = None

    def allowed(self) -> str:
        """What is allowed, in words."""
        if self.choices is not None:
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            text = _type_name(self.kind)
            if self.low is not None or self.high is not None:
                lo = "-inf" if self.low is None else f"{self.low:g}"
                hi = "inf" if self.high is None else f"{self.high:g}"
                text += f" in {'(' if self.low_exclusive else '['}{lo}, {hi}]"
        if self.accept:
            text += " or " + " / ".join(t.__name__ for t in self.accept)
        if self.none_ok:
            text += " or none"
        return text

    def validate(self, value: Any, owner: str) -> Any:
        """``value`` if allowed (numbers as Python ``int``/``float``), else a ConfigError."""
        out = self._validate_type(value, owner)
        if self.check is not None and out is not None:
            self.check(out, f"{owner}: option {self.name}")
        return out

    def _validate_type(self, value: Any, owner: str) -> Any:

        def bad(why: str = "") -> ConfigError:
            why = f" ({why})" if why else ""
            return ConfigError(
                f"{owner}: option {self.name}={value!r} is not allowed{why}; "
                f"expected {self.allowed()}"
            )

        if value is None:
            if self.none_ok:
                return None
            raise bad()
        if self.accept and isinstance(value, self.accept):
            return self.convert(value) if self.convert is not None else value
        if self.kind is bool:
            if not isinstance(value, bool | np.bool_):
                raise bad()
            return bool(value)
        if self.kind is int:
            if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
                raise bad()
            out: Any = int(value)
        elif self.kind is float:
            if isinstance(value, bool | np.bool_) or not isinstance(
                value, int | float | np.integer | np.floating
            ):
                raise bad()
            out = float(value)
            if not math.isfinite(out):
                raise bad("not finite")
        elif self.kind is str:
            if not isinstance(value, str):
                raise bad()
            out = value
        elif self.kind is dict:
            if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
                raise bad()
            out = dict(value)
        else:  # pragma: no cover - declaration error
            raise TypeError(f"unsupported option kind {self.kind!r}")
        if self.choices is not None and out not in self.choices:
            raise bad()
        if self.low is not None and (out < self.low or (self.low_exclusive and out == self.low)):
            raise bad("out of range")
        if self.high is not None and out > self.high:
            raise bad("out of range")
        return out


class OptionSet:
    """The options of one owner (a problem, an env, a campaign section)."""

    def __init__(self, options: Iterable[Option]) -> None:
        self.options: dict[str, Option] = {}
        for o in options:
            if o.name in self.options:
                raise ValueError(f"option {o.name!r} declared twice")
            self.options[o.name] = o

    def __contains__(self, name: object) -> bool:
        return name in self.options

    def __iter__(self):
        return iter(self.options.values())

    @property
    def names(self) -> list[str]:
        """Declared option names, in declaration order."""
        return list(self.options)

    def extend(self, options: Iterable[Option]) -> OptionSet:
        """A new set with more options (a name given again replaces the old declaration)."""
        merged = dict(self.options)
        for o in options:
            merged[o.name] = o
        return OptionSet(merged.values())

    def resolve(self, values: Mapping[str, Any], owner: str) -> dict[str, Any]:
        """Every option's value: the given ones validated, the others their defaults."""
        unknown = sorted(set(values) - set(self.options))
        if unknown:
            raise ConfigError(
                f"{owner}: unknown option(s) {unknown}; valid: {sorted(self.options)}"
            )
        out: dict[str, Any] = {}
        for name, opt in self.options.items():
            out[name] = opt.validate(values[name], owner) if name in values else opt.default
        return out

    def describe(self) -> list[dict[str, Any]]:
        """JSON-ready declarations (for ``--help`` text and docs)."""
        return [
            {"name": o.name, "default": o.default, "allowed": o.allowed(), "doc": o.doc}
            for o in self.options.values()
        ]


# ----------------------------------------------------------------- command-line strings
def parse_value(text: str) -> Any:
    """Strictly parse one command-line value: ``true``/``false`` -> bool, ``none``/``null``
    -> None, integers, numbers (``nan``/``inf`` too, so that the option rejects them by name),
    else the string (surrounding quotes stripped). Nothing else is read as a boolean."""
    t = text.strip()
    low = t.lower()
    if low == "true":
        return True
    if low == "false":
        return False
    if low in ("none", "null"):
        return None
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        pass
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    return t


def parse_options(items: list[str] | str | None, *, what: str = "option") -> dict[str, Any]:
    """Parse ``["a=1,b=x", "c=true"]`` (or one string) into a typed dict; duplicates raise."""
    if items is None:
        return {}
    if isinstance(items, str):
        items = [items]
    out: dict[str, Any] = {}
    for item in items:
        for part in (p.strip() for p in item.split(",")):
            if not part:
                continue
            if "=" not in part:
                raise ConfigError(f"malformed {what} {part!r}: expected key=value")
            key, value = (s.strip() for s in part.split("=", 1))
            if not key:
                raise ConfigError(f"malformed {what} {part!r}: empty key")
            if key in out:
                raise ConfigError(f"{what} {key!r} given twice")
            out[key] = parse_value(value)
    return out


def get_option(values: Mapping[str, Any], name: str, default: Any = _MISSING) -> Any:
    """``values[name]`` with a clear error when it is missing and has no default."""
    if name in values:
        return values[name]
    if default is _MISSING:
        raise ConfigError(f"missing option {name!r}")
    return default
