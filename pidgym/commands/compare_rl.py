"""compare RL policies with optimisers on the same env, cost and episode budget (needs pidgym[rl])

``pidgym compare-rl ENV_ID --algos ppo,sac --optimizers psode,ibas --seeds N --budget EPISODES
--out DIR [--setting fixed|randomized|both]``

Writes, per setting, ``rl_compare_<env>_<setting>.json``, ``…_curves.csv``, ``…_curves.png``
(held-out cost vs episode evaluations, median and IQR over seeds) and ``…_table.md`` (final
costs per held-out scenario, evaluations to reach within 5 % of the best optimiser) into DIR;
``pidgym report DIR`` picks them up. See :mod:`pidgym.rl.compare` for the protocol.

With a **scheduling env** (``DeltaSchedule-v0``, ``ExoSchedule-v0``, docs/scheduling.md) it
compares the RL algorithms with optimised fixed gains, per-segment schedules and a table keyed
by the known scheduling variable at equal episode budgets on held-out episodes
(:mod:`pidgym.rl.schedule_compare`; ``--methods``, ``--optimizers`` = the one optimiser of those
methods, default ``de``; ``--n-eval`` held-out episodes, default 20) and writes
``schedule_compare_<env>.json`` (resumable), ``…_table.md``, ``…_summary.json``,
``…_heldout.csv``, ``…_heldout.png`` and ``…_gains.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pidgym.cli_common import check_out_dir, positive_int
from pidgym.commands.train_rl import (
    add_env_arguments,
    add_gamma_argument,
    env_kwargs_from_args,
    parse_env_kwargs,
)
from pidgym.errors import ConfigError


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym compare-rl``."""
    add_env_arguments(p)
    p.add_argument(
        "--algos",
        type=_names,
        default=("ppo", "sac"),
        help="comma-separated SB3 algorithms (ppo,sac,td3; default ppo,sac)",
    )
    p.add_argument(
        "--optimizers",
        type=_names,
        default=None,
        help="comma-separated optimiser names (default psode,ibas; scheduling envs: the one "
        "optimiser of --methods, default de)",
    )
    p.add_argument(
        "--methods",
        type=_names,
        default=("fixed", "table", "segment", "segment-rel"),
        help="scheduling envs only: optimised parametrisations (fixed,table,segment,"
        "segment-rel,table-rel; default fixed,table,segment,segment-rel)",
    )
    p.add_argument(
        "--per-candidate",
        type=positive_int,
        default=5,
        help="scheduling envs only: training episodes per optimiser candidate (default 5)",
    )
    p.add_argument("--seeds", type=positive_int, default=5, help="seeds per method (default 5)")
    p.add_argument(
        "--budget",
        type=positive_int,
        default=2500,
        help="episodes (= evaluations) per run, RL's counting every simulated one "
        "(default 2500, the most this machine runs in reasonable time)",
    )
    p.add_argument("--setting", choices=("fixed", "randomized", "both"), default="both")
    p.add_argument(
        "--n-eval",
        type=positive_int,
        default=None,
        help="held-out scenarios (default 5; randomized: also the per-context runs' "
        "contexts; scheduling envs: held-out episodes, default 20)",
    )
    p.add_argument(
        "--per-context-budget",
        type=positive_int,
        default=500,
        help="evaluations per context of the per-context optimiser runs (default 500)",
    )
    p.add_argument(
        "--hyperparams",
        default=None,
        metavar="JSON",
        help='per-algorithm SB3 overrides, e.g. \'{"ppo": {"learning_rate": 3e-4}}\'',
    )
    add_gamma_argument(p)
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    """``pidgym compare-rl``."""
    check_out_dir(args.out, "--out")
    env_kwargs = env_kwargs_from_args(args)
    hp = parse_env_kwargs(args.hyperparams, "--hyperparams") if args.hyperparams else {}
    try:
        from pidgym.rl.compare import CompareConfig, file_stem, run_comparison, table_markdown
        from pidgym.rl.train import is_schedule_env
    except ImportError as exc:
        raise ConfigError(
            f"compare-rl needs the RL extra (pip install 'pidgym[rl]'): {exc}"
        ) from None
    if is_schedule_env(args.env_id):
        return _run_schedule(args, env_kwargs, hp)
    if args.gamma is not None:
        hp = {**hp, **{a: {"gamma": args.gamma, **hp.get(a, {})} for a in args.algos}}

    settings = ("fixed", "randomized") if args.setting == "both" else (args.setting,)
    progress = not args.no_progress and bool(getattr(sys.stderr, "isatty", lambda: False)())
    for setting in settings:
        cfg = CompareConfig(
            env_id=args.env_id,
            setting=setting,
            algos=args.algos,
            optimizers=args.optimizers if args.optimizers is not None else ("psode", "ibas"),
            seeds=args.seeds,
            budget=args.budget,
            n_eval=args.n_eval if args.n_eval is not None else 5,
            per_context_budget=args.per_context_budget,
            n_envs=args.n_envs,
            env_kwargs=env_kwargs,
            hyperparams=hp,
        )
        print(
            f"{args.env_id}, {setting} scenario: {', '.join(cfg.algos + cfg.optimizers)}, "
            f"{cfg.seeds} seeds, budget {cfg.budget} episodes"
        )
        res = run_comparison(cfg, args.out, progress=progress)
        print(table_markdown(res))
        print(
            f"wrote {args.out / (file_stem(args.env_id, setting) + '.json')} (+ _curves.png, "
            f"_curves.csv, _table.md) in {res['seconds']:.0f} s"
        )
    return 0


def _run_schedule(args: argparse.Namespace, env_kwargs: dict, hp: dict) -> int:
    """``pidgym compare-rl`` on a scheduling env (module docstring)."""
    from pidgym.rl.report_schedule import file_stem, table_markdown
    from pidgym.rl.schedule_compare import ScheduleCompareConfig, run_schedule_comparison

    opts = args.optimizers if args.optimizers is not None else ("de",)
    if len(opts) != 1:
        raise ConfigError(
            f"--optimizers takes one optimiser for a scheduling env (it tunes every method), "
            f"got {','.join(opts)}"
        )
    cfg = ScheduleCompareConfig(
        env_id=args.env_id,
        env_kwargs=env_kwargs,
        methods=tuple(args.methods),
        algos=tuple(args.algos),
        seeds=args.seeds,
        budget=args.budget,
        n_heldout=args.n_eval if args.n_eval is not None else 20,
        per_candidate=args.per_candidate,
        optimizer=opts[0],
        n_envs=args.n_envs,
        gamma=args.gamma,
        hyperparams=hp,
    )
    print(
        f"{args.env_id}: {', '.join(cfg.methods + cfg.algos)}, {cfg.seeds} seeds, "
        f"budget {cfg.budget} episodes, {cfg.n_heldout} held-out episodes"
    )
    res = run_schedule_comparison(cfg, args.out)
    print(table_markdown(res))
    stem = file_stem(args.env_id)
    print(f"wrote {args.out / (stem + '.json')} (+ _table.md, _summary.json, _heldout.csv/png, "
          "_gains.png)")  # fmt: skip
    return 0
