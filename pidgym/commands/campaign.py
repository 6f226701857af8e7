"""run a tuning campaign (problems x optimizers x seeds) from a TOML spec; re-run to resume

``pidgym campaign SPEC.toml --out DIR [--seeds N] [--executor inprocess|process|ray]
[--workers N] [--address ADDR] [--retry-errors] [--report]``

``SPEC`` is a TOML file or the name of a shipped spec (``pidgym campaign --list``). Records
go to ``DIR/runs.jsonl`` and ``DIR/summary.csv``; see :mod:`pidgym.tuning.campaign`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pidgym.cli_common import (
    check_out_dir,
    positive_int,
    seed_count,
    table,
)
from pidgym.errors import ConfigError
from pidgym.tuning.campaign import CampaignSpec, run_campaign
from pidgym.tuning.campaign_spec import shipped_specs
from pidgym.tuning.executors import EXECUTORS


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym campaign``."""
    p.add_argument("spec", nargs="?", metavar="SPEC", help="TOML spec file or shipped spec name")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="campaign folder (default results/campaigns/<spec name>)",
    )
    p.add_argument(
        "--seeds",
        type=seed_count,
        default=None,
        metavar="N",
        help="use seeds 0..N-1 instead of the spec's",
    )
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="process",
        help="where runs execute (default process: a local pool)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="parallel runs (default: all cores)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="Ray cluster address (e.g. auto or ray://host:10001); ray executor only",
    )
    p.add_argument("--retry-errors", action="store_true", help="re-run runs recorded with an error")
    p.add_argument("--report", action="store_true", help="write DIR/report.md when done")
    p.add_argument("--list", action="store_true", help="list the shipped specs and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """``pidgym campaign``."""
    if args.list:
        for name, path in shipped_specs().items():
            spec = CampaignSpec.load(path)
            print(f"{name}: {spec.description or ''} ({path})")
        return 0
    if not args.spec:
        raise ConfigError("give a campaign spec (a TOML file or a shipped name; see --list)")
    spec = CampaignSpec.load(args.spec)
    if args.seeds is not None:
        spec = spec.with_seeds(args.seeds)
    out = check_out_dir(args.out or Path("results/campaigns") / spec.name, "--out")
    n = len(spec.runs())
    print(
        f"campaign {spec.name!r}: {len(spec.problems)} problem(s) x "
        f"{len(spec.optimizers)} optimizer(s) x "
        f"{len(spec.seeds)} seed(s)"
        + (f" x {len(spec.scenarios)} scenario(s)" if spec.scenarios else "")
        + f" = {n} runs -> {out} (executor {args.executor})"
    )
    t0 = time.perf_counter()
    records = run_campaign(
        spec,
        out,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=False if args.no_progress else None,
        retry_errors=args.retry_errors,
    )
    dt = time.perf_counter() - t0
    ok = [r for r in records if r.get("status") == "ok"]
    bad = [r for r in records if r.get("status") != "ok"]
    print(f"{len(ok)} ok, {len(bad)} failed, {n - len(records)} missing; {dt:.1f} s")
    rows = []
    for r in bad[:10]:
        rows.append([r["run_id"], r.get("error", "")[:100]])
    if rows:
        print(table(["failed run", "error"], rows))
    print(f"records: {out / 'runs.jsonl'}, {out / 'summary.csv'}")
    if args.report:
        from pidgym.tuning.report import write_report

        path = write_report(out)
        print(f"report: {path}")
    return 0 if not bad else 1
