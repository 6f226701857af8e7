"""Train one SB3 gain-tuning policy and score it on held-out scenarios (single-file experiment).

Example::

    python scripts/train_rl.py --env-id ExoPID-v0 --algo sac --timesteps 1024 --out runs/exo_sac

Same job as ``pidgym train-rl``; all logic lives in :mod:`pidgym.rl` (nothing copied here).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field, fields
from pathlib import Path


@dataclass
class Args:
    env_id: str = "DeltaPID-v0"
    """registered pidgym env id (DeltaPID-v0 or ExoPID-v0)"""
    algo: str = "ppo"
    """ppo, sac or td3"""
    timesteps: int = 2048
    """episode budget (one env step = one closed-loop episode)"""
    seed: int = 0
    """seed of the policy, the replay/rollout sampling and the envs (sub-env i gets seed + i)"""
    n_envs: int = 32
    """episodes per batched simulation call"""
    env_kwargs: str = "{}"
    """env constructor arguments as JSON, e.g. '{"randomize": true}'"""
    n_eval: int = 5
    """held-out scenarios the trained policy is scored on (not part of the budget)"""
    out: Path = field(default_factory=lambda: Path("runs/train_rl"))
    """output folder (model.zip, config.json, trace.jsonl, heldout.json)"""


def parse_args() -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        default = f.default_factory() if callable(f.default_factory) else f.default
        p.add_argument(f"--{f.name.replace('_', '-')}", type=type(default), default=default)
    return Args(**vars(p.parse_args()))


def main() -> None:
    from pidgym.rl.evaluate import ScenarioSet, evaluate_policy, heldout_seeds
    from pidgym.rl.policies import SB3GainPolicy
    from pidgym.rl.train import TrainConfig, train

    args = parse_args()
    cfg = TrainConfig(
        env_id=args.env_id,
        algo=args.algo,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        env_kwargs=json.loads(args.env_kwargs),
    )
    res = train(cfg, args.out, progress=True)
    task = res.venv.task
    scen = ScenarioSet.from_env_seeds(task, heldout_seeds(args.n_eval))
    ev = evaluate_policy(SB3GainPolicy(res.model, task.space), task, scen)
    print(f"{res.episodes} episodes in {res.seconds:.1f} s; held-out mean cost {ev.mean_cost:.6g}")
    (args.out / "heldout.json").write_text(json.dumps(ev.summary(), indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
