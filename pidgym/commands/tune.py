"""tune one gain set: one problem x optimiser x seed, with checkpoints and --resume

``pidgym tune PROBLEM --optimizer NAME [--budget N] [--max-iterations N] [--seed S]
[--config k=v,...] [--problem-option k=v,...] [--heldout N] --out DIR [--resume]``

``pidgym tune PROBLEM --rule amigo|simc|zn_step|zn_ultimate|lambda [--rule-option k=v,...]
--out DIR``: a classic rule's gains as a run record (:mod:`pidgym.tuning.rules`; LTI loops).

The result folder holds ``config.json``, ``checkpoint.npz``, ``history.csv`` and
``best.json`` (see :mod:`pidgym.tuning.runner`). A campaign run with the same problem,
optimiser, seed and settings gives the same ``best.json`` bit for bit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pidgym.cli_common import (
    check_out_dir,
    fmt,
    nonneg_int,
    positive_int,
    seed_int,
    table,
)
from pidgym.errors import ConfigError
from pidgym.options import parse_options
from pidgym.problems import available_problems, problem_info
from pidgym.problems.registry import check_problem_options
from pidgym.tuning.runner import DEFAULT_HELDOUT, RunSpec, run_tuning


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym tune``."""
    p.add_argument(
        "problem", metavar="PROBLEM", help=f"tuning problem: {', '.join(available_problems())}"
    )
    p.add_argument(
        "--optimizer",
        default=None,
        metavar="NAME",
        help="registered optimiser (pso, de, psode, ga, bas, ibas, or a plug-in)",
    )
    p.add_argument(
        "--rule",
        default=None,
        metavar="RULE",
        help="a classic tuning rule instead of an optimiser: amigo, simc, zn_step, "
        "zn_ultimate, lambda (LTI loop problems)",
    )
    p.add_argument(
        "--rule-option",
        action="append",
        default=None,
        metavar="k=v,...",
        help="rule options, e.g. tau_c=0.5 (simc), lam=2 (lambda), experiment=relay",
    )
    p.add_argument(
        "--budget",
        type=positive_int,
        default=2500,
        metavar="N",
        help="maximum fitness evaluations (default 2500)",
    )
    p.add_argument(
        "--max-iterations",
        type=positive_int,
        default=None,
        metavar="N",
        help="maximum iterations; iteration 1 is the initial population",
    )
    p.add_argument("--seed", type=seed_int, default=0, metavar="S", help="run seed (default 0)")
    p.add_argument(
        "--config",
        action="append",
        default=None,
        metavar="k=v,...",
        help="optimiser config overrides, e.g. pop_size=30,c1=1.5 (repeatable)",
    )
    p.add_argument(
        "--problem-option",
        action="append",
        default=None,
        metavar="k=v,...",
        help="problem options, e.g. constraints=deb,ms_max_db=6 (repeatable)",
    )
    p.add_argument(
        "--goal",
        action="append",
        default=None,
        metavar="GOAL",
        help="hard tuning goal, e.g. ms<=1.6, gm>=6db, pm>=45 (repeatable; docs/goals.md)",
    )
    p.add_argument(
        "--objective",
        "--objectives",
        dest="objectives",
        action="append",
        default=None,
        metavar="NAME[,NAME...]",
        help="goal(s) to minimise, e.g. iae, or j,ms for a Pareto front (use --optimizer nsga2)",
    )
    p.add_argument(
        "--model-set",
        default=None,
        metavar="NAME",
        help="evaluate the goals over a model set the problem declares (docs/goals.md)",
    )
    p.add_argument(
        "--aggregate",
        default=None,
        choices=("worst", "mean", "cvar"),
        help="objective over the model set (default worst; hard goals always worst)",
    )
    p.add_argument(
        "--heldout",
        type=nonneg_int,
        default=DEFAULT_HELDOUT,
        metavar="N",
        help="unseen noise seeds/scenario draws to re-score the best on "
        f"(default {DEFAULT_HELDOUT})",
    )
    p.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=5,
        metavar="N",
        help="iterations between checkpoints (default 5)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="result folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in DIR")
    p.add_argument("--force", action="store_true", help="overwrite a finished run in DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def spec_from_args(args: argparse.Namespace) -> RunSpec:
    """The :class:`RunSpec` of the command line."""
    options = parse_options(args.problem_option, what="problem option")
    check_problem_options(args.problem, options, "--problem-option")  # before any work
    options.update(goal_options(args, options))
    return RunSpec(
        problem=args.problem,
        optimizer=args.optimizer.lower(),
        seed=args.seed,
        budget=args.budget,
        max_iterations=args.max_iterations,
        config=parse_options(args.config, what="config key"),
        problem_options=options,
        heldout=args.heldout,
        checkpoint_every=args.checkpoint_every,
    )


def goal_options(args: argparse.Namespace, options: dict) -> dict:
    """Problem options of ``--goal``, ``--objective(s)``, ``--model-set``, ``--aggregate``
    (parsed now, so a bad goal is a one-line error naming it)."""
    from pidgym.errors import ConfigError
    from pidgym.problems.goals import parse_goals, parse_objectives

    out: dict = {}
    flags = {
        "goals": ("--goal", getattr(args, "goal", None)),
        "objectives": ("--objective", getattr(args, "objectives", None)),
        "model_set": ("--model-set", getattr(args, "model_set", None)),
        "aggregate": ("--aggregate", getattr(args, "aggregate", None)),
    }
    for key, (flag, value) in flags.items():
        if value is None:
            continue
        if key in options:
            raise ConfigError(f"{flag} and --problem-option {key}= both given; use one")
        if key == "goals":
            value = [g.text for g in parse_goals(value, flag)]
        elif key == "objectives":
            value = [g.text for g in parse_objectives(value, flag)]
        out[key] = value
    return out


def run(args: argparse.Namespace) -> int:
    """``pidgym tune``."""
    check_out_dir(args.out, "--out")
    if (args.rule is None) == (args.optimizer is None):
        raise ConfigError("give exactly one of --optimizer NAME or --rule RULE")
    if args.rule is not None:
        return _run_rule(args)
    spec = spec_from_args(args)
    rec = run_tuning(
        spec,
        args.out,
        resume=args.resume,
        force=args.force,
        progress=False if args.no_progress else None,
    )
    print(
        f"{spec.run_id}: {rec['n_evals']} evaluations, {rec['n_iters']} iterations "
        f"(stopped: {', '.join(rec['stop_reasons']) or '-'})"
    )
    print(table(["gain", "value"], [[k, v] for k, v in rec["best_gains"].items()]))
    print(
        f"tuning cost ({rec['cost_label']}): {fmt(rec['best_cost'], 6)}; "
        f"violation {fmt(rec['best_violation'])}; feasible {rec['feasible']}"
    )
    ho = rec["heldout"]
    if ho.get("n"):
        print(
            f"held-out ({rec['heldout_label']}, {ho['n']} {ho.get('kind', 'draws')}): "
            f"median {fmt(ho['median'])}, IQR {fmt(ho['iqr'])}, mean {fmt(ho['mean'])}, "
            f"max {fmt(ho['max'])}, diverged {ho.get('diverged', 0)}"
        )
    pf = rec.get("pareto")
    if pf:
        knee = ", ".join(
            f"{o} = {fmt(v)}" for o, v in zip(pf["objectives"], pf["knee_f"], strict=True)
        )
        print(f"Pareto front: {pf['size']} designs in {args.out / 'pareto.csv'}; knee: {knee}")
    print(f"wrote {args.out / 'best.json'}, {args.out / 'history.csv'}, {args.out / 'config.json'}")
    return 0


def _run_rule(args: argparse.Namespace) -> int:
    """``pidgym tune PROBLEM --rule RULE``."""
    from pidgym.tuning.rules import run_rule

    problem_info(args.problem)
    rec = run_rule(
        args.problem,
        args.rule.lower(),
        args.out,
        parse_options(args.problem_option, what="problem option"),
        parse_options(args.rule_option, what="rule option"),
    )
    r = rec["rule"]
    print(f"{rec['run_id']}: {r['citation']}; model {r['model'].get('type')} ({r['experiment']})")
    print(table(["gain", "value"], [[k, v] for k, v in rec["best_gains"].items()]))
    ms = (rec["evaluate"].get("metrics") or {}).get("ms")
    print(
        f"tuning cost ({rec['cost_label']}): {fmt(rec['best_cost'], 6)}; Ms {fmt(ms)}; "
        f"feasible {rec['feasible']}"
    )
    print(f"wrote {args.out / 'best.json'}, {args.out / 'config.json'}")
    return 0
