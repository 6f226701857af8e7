"""write DIR/report.md (figures, rank statistics, best gains) from a campaign or compare-rl folder

``pidgym report DIR [--success-tol F] [--no-figures]``. A campaign folder (``runs.jsonl``) gets the
campaign report of :mod:`pidgym.tuning.report`; RL comparisons found under DIR
(``rl_compare_*.json`` from ``pidgym compare-rl``) add the section of :mod:`pidgym.rl.report`
(which needs no torch). A folder with only RL comparisons gets a report of that section alone.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pidgym.cli_common import check_existing_dir, nonneg_float
from pidgym.tuning.report import write_report


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym report``."""
    p.add_argument("dir", type=Path, metavar="DIR", help="campaign folder (holds runs.jsonl)")
    p.add_argument(
        "--success-tol",
        type=nonneg_float,
        default=None,
        metavar="F",
        help="success = feasible and within F (relative) of the best cost "
        "(default: the spec's, 0.05)",
    )
    p.add_argument("--no-figures", action="store_true", help="tables and statistics only")


def run(args: argparse.Namespace) -> int:
    """``pidgym report``."""
    from pidgym.errors import ConfigError
    from pidgym.jsonio import atomic_write_text
    from pidgym.rl.report import write_rl_report_section

    out: Path = check_existing_dir(args.dir, "DIR")
    has_runs = (out / "runs.jsonl").exists()
    rl_md = write_rl_report_section(out)
    if not has_runs and not rl_md:
        raise ConfigError(
            f"{out} holds neither a campaign (runs.jsonl) nor RL comparisons (rl_compare_*.json)"
        )
    path = out / "report.md"
    if has_runs:
        path = write_report(out, success_tolerance=args.success_tol, figures=not args.no_figures)
        print(f"wrote {path} and {out / 'report.json'} (figures in {out / 'figures'})")
    if rl_md:
        text = (
            path.read_text(encoding="utf-8") + "\n\n" if has_runs else f"# Report: {out.name}\n\n"
        )
        atomic_write_text(path, text + rl_md.rstrip() + "\n")
        print(f"wrote the RL comparison section into {path}")
    return 0
