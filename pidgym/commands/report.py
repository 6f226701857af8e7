"""write DIR/report.md (figures, rank statistics, best gains) from a campaign folder

``pidgym report DIR [--success-tol F] [--no-figures]``; see :mod:`pidgym.tuning.report`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pidgym.tuning.report import write_report


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym report``."""
    p.add_argument("dir", type=Path, metavar="DIR", help="campaign folder (holds runs.jsonl)")
    p.add_argument(
        "--success-tol",
        type=float,
        default=None,
        metavar="F",
        help="success = feasible and within F (relative) of the best cost "
        "(default: the spec's, 0.05)",
    )
    p.add_argument("--no-figures", action="store_true", help="tables and statistics only")


def run(args: argparse.Namespace) -> int:
    """``pidgym report``."""
    path = write_report(args.dir, success_tolerance=args.success_tol, figures=not args.no_figures)
    print(f"wrote {path} and {args.dir / 'report.json'} (figures in {args.dir / 'figures'})")
    return 0
