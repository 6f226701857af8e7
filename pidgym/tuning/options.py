"""Typed ``key=value`` option parsing for ``--config`` and ``--problem-option``."""

from __future__ import annotations

from typing import Any

from pidgym.errors import ConfigError


def parse_value(text: str) -> Any:
    """``"50"`` -> 50, ``"0.5"`` -> 0.5, ``"true"``/``"false"`` -> bool, ``"none"`` -> None,
    anything else -> the string (quotes stripped)."""
    t = text.strip()
    low = t.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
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
