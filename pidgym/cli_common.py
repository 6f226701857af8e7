"""Command-line helpers shared by the generic commands and the plants' ``evaluate``/
``reproduce`` hooks: ``k=v`` parsing, argument types, tables, output paths, result files."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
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


# ------------------------------------------------------------------------------- validation
# argparse ``type=`` functions: argparse prints "argument --flag: <message>" and exits 2.
SEED_MAX = 2**63 - 1
"""Largest accepted ``--seed``: seeds travel as signed 64-bit integers (noise seed arrays)."""


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def seed_int(text: str) -> int:
    """``--seed`` value: an integer in ``[0, 2**63 - 1]``."""
    v = _int(text)
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"a seed must be an integer in [0, 2**63 - 1], got {text}")
    return v


def positive_int(text: str) -> int:
    """An integer ``>= 1`` (counts such as ``--workers``, ``--budget``)."""
    v = _int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return v


MAX_SEED_COUNT = 1_000_000
"""Most seeds a campaign accepts (``--seeds N``): the run list is built in memory."""


def seed_count(text: str) -> int:
    """``--seeds N`` of a campaign: an integer in ``[1, MAX_SEED_COUNT]``."""
    v = _int(text)
    if not 1 <= v <= MAX_SEED_COUNT:
        raise argparse.ArgumentTypeError(
            f"must be an integer in [1, {MAX_SEED_COUNT}] (seeds 0..N-1), got {text}"
        )
    return v


def nonneg_int(text: str) -> int:
    """An integer ``>= 0`` (``--n-eval``, ``--heldout``; 0 = skip)."""
    v = _int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text}")
    return v


def nonneg_float(text: str) -> float:
    """A finite number ``>= 0``."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return v


def _writable_dir(d: Path, flag: str, path: Path) -> None:
    """Raise :class:`ConfigError` unless a file can be created in the existing folder ``d``."""
    try:
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot write in {d} ({exc.strerror})") from None


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_out_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check that ``path`` is, or can become, a writable folder (before any work starts).

    Raises
    ------
    ConfigError
        ``path`` is an existing file, lies under a file, or its folder is not writable; the
        message names ``flag`` and ``path``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{flag} {path}: is an existing file, not a folder; give a folder")
    base = _existing_ancestor(path)
    if not base.is_dir():
        raise ConfigError(f"{flag} {path}: {base} is a file, so no folder can be made under it")
    _writable_dir(base, flag, path)
    return path


def check_out_file(path: str | os.PathLike[str], flag: str = "--json") -> Path:
    """Check that the output file ``path`` can be written (not a folder, folder writable).

    Raises
    ------
    ConfigError
        ``path`` is an existing folder, its parent is a file, or the parent is not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is an existing folder; give a file name")
    base = _existing_ancestor(path.parent)
    if not base.is_dir():
        raise ConfigError(f"{flag} {path}: {base} is a file, so {path} cannot be created")
    _writable_dir(base, flag, path)
    return path


def check_existing_dir(path: str | os.PathLike[str], flag: str) -> Path:
    """Check that ``path`` is an existing folder (inputs such as ``pidgym report DIR``)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{flag} {path}: no such folder")
    if not path.is_dir():
        raise ConfigError(f"{flag} {path}: is a file, not a folder")
    return path
