"""Helpers shared by the command implementations: ``k=v`` parsing, tables, result files."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pidgym.errors import ConfigError
from pidgym.jsonio import write_json
from pidgym.provenance import provenance


def parse_kv(text: str, *, what: str = "value") -> dict[str, float]:
    """Parse ``"kp=1853.4,ti=1073.7"`` into ``{"kp": 1853.4, "ti": 1073.7}`` (floats).

    Raises :class:`ConfigError` for a malformed pair, a duplicate key or a non-numeric value.
    """
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        if "=" not in part:
            raise ConfigError(f"malformed {what} {part!r}: expected key=value (e.g. kp=1853.4)")
        key, value = (s.strip() for s in part.split("=", 1))
        if key in out:
            raise ConfigError(f"{what} {key!r} given twice")
        try:
            out[key] = float(value)
        except ValueError:
            raise ConfigError(f"{what} {key!r} has a non-numeric value {value!r}") from None
    if not out:
        raise ConfigError(f"no {what}s given")
    return out


def require_keys(
    values: Mapping[str, float], required: Sequence[str], optional: Sequence[str] = ()
) -> None:
    """Raise :class:`ConfigError` naming missing and unknown keys."""
    missing = [k for k in required if k not in values]
    unknown = sorted(set(values) - set(required) - set(optional))
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"missing {missing}")
        if unknown:
            parts.append(f"unknown {unknown}")
        raise ConfigError(
            "; ".join(parts)
            + f" (expected {list(required)}"
            + (f" and optionally {list(optional)})" if optional else ")")
        )


def fmt(value: Any, digits: int = 4) -> str:
    """Format a number for a table (``-`` for None/NaN)."""
    if value is None:
        return "-"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "-"
    if abs(v) >= 10**digits:
        return f"{v:.{digits}g}"
    if abs(v) >= 1000:
        return f"{v:.1f}"
    return f"{v:.{digits}g}"


def table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A plain-text table with aligned columns."""
    text_rows = [[str(h) for h in headers]] + [
        [c if isinstance(c, str) else fmt(c) for c in r] for r in rows
    ]
    widths = [max(len(r[i]) for r in text_rows) for i in range(len(headers))]
    lines = []
    for n, r in enumerate(text_rows):
        lines.append(
            "  ".join(
                c.rjust(w) if i else c.ljust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def write_result(path: str | Path, record: Mapping[str, Any]) -> Path:
    """Atomically write a result record with provenance as NaN-free JSON."""
    rec = dict(record)
    rec.setdefault("provenance", provenance())
    return write_json(path, rec)
