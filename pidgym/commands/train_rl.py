"""train an SB3 gain-tuning policy (PPO, SAC, TD3) on a pidgym env (needs pidgym[rl])

``pidgym train-rl ENV_ID --algo ppo|sac|td3 [--timesteps N] [--seed S] --out DIR``

The budget ``--timesteps`` counts simulated episodes (one env step = one closed-loop episode).
The run saves ``model.zip``, ``config.json`` and ``trace.jsonl`` in ``DIR`` and scores the
trained (deterministic) policy on held-out scenarios with the one evaluator
(:mod:`pidgym.rl.evaluate`), writing ``heldout.json``; those scoring episodes are reported
separately and are not part of the training budget. SB3/torch are imported only inside
:func:`run`, so the CLI itself works without the RL extra.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from pidgym.cli_common import (
    check_out_dir,
    nonneg_int,
    positive_int,
    seed_int,
)
from pidgym.errors import ConfigError


def env_id_arg(text: str) -> str:
    """``ENV_ID``: one of the registered pidgym environments (the message lists them)."""
    from pidgym.envs.registration import ENV_IDS, SCHEDULE_ENV_IDS

    valid = (*ENV_IDS, *SCHEDULE_ENV_IDS)
    if text not in valid:
        raise argparse.ArgumentTypeError(f"unknown env id {text!r}; valid: {', '.join(valid)}")
    return text


def parse_env_kwargs(text: str | None, flag: str = "--env-kwargs") -> dict[str, Any]:
    """``--env-kwargs`` (or ``flag``) JSON object -> dict (clear error for bad JSON)."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{flag} must be a JSON object, e.g. '{{\"key\": 1}}': {exc}") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{flag} must be a JSON object (a dict), got {text!r}")
    return value


def add_env_arguments(p: argparse.ArgumentParser) -> None:
    """Env selection flags shared with ``compare-rl``."""
    p.add_argument(
        "env_id",
        type=env_id_arg,
        metavar="ENV_ID",
        help="a registered env id (pidgym envs: pidgym.envs.registration.ENV_IDS, "
        "SCHEDULE_ENV_IDS)",
    )
    p.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="env constructor arguments as JSON, e.g. '{\"randomize\": true}'",
    )
    p.add_argument(
        "--waypoints",
        type=Path,
        default=None,
        metavar="FILE",
        help="CSV waypoints (t,x,y,z) for an env whose problem has a waypoints option "
        "(the env kwarg waypoints)",
    )
    p.add_argument(
        "--n-envs",
        type=positive_int,
        default=32,
        help="episodes per batched simulation call (default 32)",
    )


def env_kwargs_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``--env-kwargs`` plus ``--waypoints`` (kept JSON-able: the path as a string)."""
    kw = parse_env_kwargs(args.env_kwargs)
    if args.waypoints is not None:
        if not args.waypoints.exists():
            raise FileNotFoundError(f"waypoint file {args.waypoints} does not exist")
        kw["waypoints"] = str(args.waypoints)
        from pidgym.envs.registration import ENV_PROBLEMS, SCHEDULE_ENV_PROBLEMS
        from pidgym.problems.registry import check_problem_options

        problem = {**ENV_PROBLEMS, **SCHEDULE_ENV_PROBLEMS}.get(args.env_id)
        if problem is not None:  # the problem's own check (e.g. the path's size), named by flag
            check_problem_options(problem, {"waypoints": kw["waypoints"]}, "--waypoints")
    return kw


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym train-rl``."""
    add_env_arguments(p)
    p.add_argument("--algo", choices=("ppo", "sac", "td3"), default="ppo")
    p.add_argument(
        "--timesteps",
        type=positive_int,
        default=2048,
        help="episode budget (rounded down to the algorithm's granularity; default 2048)",
    )
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument(
        "--reward",
        choices=("neg_log_cost", "neg_cost"),
        default="neg_log_cost",
        help="training reward transform (evaluation always uses the cost)",
    )
    p.add_argument(
        "--hyperparams",
        default=None,
        metavar="JSON",
        help="SB3 hyperparameter overrides as JSON, e.g. '{\"learning_rate\": 3e-4}'",
    )
    p.add_argument(
        "--n-eval",
        type=nonneg_int,
        default=5,
        help="held-out scenarios to score the trained policy on (default 5; 0 = skip)",
    )
    add_gamma_argument(p)
    p.add_argument("--tensorboard", action="store_true", help="write TensorBoard logs in DIR/tb")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def gamma_arg(text: str) -> float:
    """``--gamma``: a discount in ``[0, 1)``."""
    try:
        g = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--gamma must be a number in [0, 1), got {text!r}"
        ) from None
    if not 0.0 <= g < 1.0:
        raise argparse.ArgumentTypeError(f"--gamma must be in [0, 1), got {text}")
    return g


def add_gamma_argument(p: argparse.ArgumentParser) -> None:
    """``--gamma`` (shared with ``compare-rl``)."""
    p.add_argument(
        "--gamma",
        type=gamma_arg,
        default=None,
        help="RL discount in [0, 1) (default: 0 for one-step envs, 0.99 for scheduling envs)",
    )


def run(args: argparse.Namespace) -> int:
    """``pidgym train-rl``."""
    check_out_dir(args.out, "--out")
    env_kwargs = env_kwargs_from_args(args)
    hp = parse_env_kwargs(args.hyperparams, "--hyperparams") if args.hyperparams else {}
    try:
        from pidgym.rl.evaluate import ScenarioSet, evaluate_policy
        from pidgym.rl.policies import SB3GainPolicy
        from pidgym.rl.train import TrainConfig, train
    except ImportError as exc:
        raise ConfigError(
            f"train-rl needs the RL extra (pip install 'pidgym[rl]'): {exc}"
        ) from None
    from pidgym.cli_common import fmt, write_result

    cfg = TrainConfig(
        env_id=args.env_id,
        algo=args.algo,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        env_kwargs=env_kwargs,
        hyperparams=hp,
        reward=args.reward,
        tensorboard=args.tensorboard,
        gamma=args.gamma,
    )
    progress = not args.no_progress and bool(getattr(sys.stderr, "isatty", lambda: False)())
    res = train(cfg, args.out, progress=progress)
    print(
        f"{cfg.algo} on {cfg.env_id}: {res.episodes} episodes in {res.seconds:.1f} s "
        f"({1e3 * res.seconds / max(res.episodes, 1):.1f} ms/episode), "
        f"best cost seen {fmt(res.venv.best_cost)}"
    )
    if args.n_eval > 0 and res.venv.multi_step:
        from pidgym.rl.schedule_compare import heldout_scores, sb3_act

        sc = heldout_scores(cfg.env_id, env_kwargs, sb3_act(res.model), args.n_eval)
        write_result(
            args.out / "heldout.json",
            {"env_id": cfg.env_id, "algo": cfg.algo, "seed": cfg.seed, "episodes": res.episodes,
             "gain_names": list(res.venv.problem.space.names), **sc},
        )  # fmt: skip
        print(
            f"held-out ({args.n_eval} scheduling episodes, not counted in the budget): mean cost "
            f"{fmt(sc['heldout_mean'])}"
        )
    elif args.n_eval > 0:
        problem = res.venv.problem
        scen = ScenarioSet.heldout(problem, args.n_eval)
        ev = evaluate_policy(SB3GainPolicy(res.model, problem.space, label=cfg.algo), problem, scen)
        write_result(
            args.out / "heldout.json",
            {
                "env_id": cfg.env_id,
                "algo": cfg.algo,
                "seed": cfg.seed,
                "episodes": res.episodes,
                "heldout_noise_seeds": scen.noise_seeds.tolist(),
                "gain_names": list(problem.space.names),
                **ev.summary(),
            },
        )
        print(
            f"held-out ({args.n_eval} scenarios, not counted in the budget): mean cost "
            f"{fmt(ev.mean_cost)}, median {fmt(ev.median_cost)}, diverged {int(ev.diverged.sum())}"
        )
    print(f"wrote {args.out / 'model.zip'} and {args.out / 'config.json'}")
    return 0
