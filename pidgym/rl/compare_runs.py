"""The runs of an RL-vs-optimisers comparison (:mod:`pidgym.rl.compare`).

Optimiser runs (:class:`OptimizerRun`) advance in lockstep so that their proposals share
batched simulation calls (:func:`run_lockstep`; each run's ask/tell sequence is that of its own
``minimize`` call), with the seeds of the per-context runs and the comparison's optimiser
config overrides; an RL run trains once and snapshots its gains at the checkpoints
(``_rl_run``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym.problems import Problem, objective_batch, score
from pidgym.problems.heldout import NOISE_SEED_HIGH
from pidgym.rl.compare_config import CompareConfig
from pidgym.rl.evaluate import ScenarioSet


# ============================================================ optimisers in lockstep
@dataclass
class OptimizerRun:
    """One optimiser run on one fixed context (lockstep bookkeeping)."""

    name: str
    seed: int | np.random.SeedSequence
    context: Any
    noise_seed: int
    budget: int
    block: int | None = None
    opt: Any = None
    f: list[np.ndarray] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)

    def best_of_first(self, c: int) -> np.ndarray:
        """The best gains among the first ``c`` evaluated rows (= a run with budget ``c``)."""
        f = np.concatenate(self.f)[:c]
        x = np.concatenate(self.x)[:c]
        return x[int(np.argmin(f))].copy()

    @property
    def n_evals(self) -> int:
        return int(sum(len(f) for f in self.f))


def per_context_seeds(seed: int, context: int) -> tuple[np.random.SeedSequence, int]:
    """``(optimizer seed, training noise seed)`` of the per-context run ``(seed, context)``:
    children of ``SeedSequence([seed, context])``, so runs never share a stream."""
    opt_ss, noise_ss = np.random.SeedSequence([int(seed), int(context)]).spawn(2)
    return opt_ss, int(noise_ss.generate_state(1, dtype=np.uint32)[0]) % NOISE_SEED_HIGH


def optimizer_config(name: str, budget: int) -> dict[str, Any]:
    """Config overrides used in the comparison (IBAS: ``max_iter = budget // 3``)."""
    if name == "ibas":
        return {"max_iter": max(1, -(-int(budget) // 3))}
    return {}


def run_lockstep(
    problem: Problem, runs: Sequence[OptimizerRun], progress: Callable[[int], None] | None = None
) -> None:
    """Advance every run until its budget (or its own stop rule); one batched call per round.

    Each run's ask/tell sequence is exactly that of ``minimize(context_fitness(problem, context,
    noise_seed), problem.space, name, budget, seed=seed)``.
    """
    from pidgym.optimizers import make_optimizer

    for r in runs:
        if r.opt is None:
            r.opt = make_optimizer(
                r.name, problem.space, seed=r.seed, **optimizer_config(r.name, r.budget)
            )
    while True:
        active = [r for r in runs if r.opt.n_evals < r.budget and not r.opt.stop()]
        if not active:
            return
        Xs, ctxs, noise = [], [], []
        for r in active:
            X = r.opt.ask()
            X = X[: r.budget - r.opt.n_evals]
            Xs.append(X)
            ctxs.extend([r.context] * len(X))
            noise.extend([r.noise_seed] * len(X))
        allX = np.concatenate(Xs, axis=0)
        batch = objective_batch(problem, allX, ctxs, np.asarray(noise, dtype=np.int64))
        cost = score(batch, problem)
        k = 0
        for r, X in zip(active, Xs, strict=True):
            f = cost[k : k + len(X)]
            k += len(X)
            r.opt.tell(X, f)
            r.f.append(f.copy())
            r.x.append(X.copy())
        if progress is not None:
            progress(len(allX))


# ============================================================ RL with checkpoints
def _rl_run(
    cfg: CompareConfig,
    algo: str,
    seed: int,
    env_kwargs: Mapping[str, Any],
    scen: ScenarioSet,
    ckpts: Sequence[int],
    progress: bool,
) -> dict[str, Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    from pidgym.rl.policies import SB3GainPolicy
    from pidgym.rl.train import TrainConfig, train

    tc = TrainConfig(
        env_id=cfg.env_id,
        algo=algo,
        timesteps=int(cfg.budget),
        seed=int(seed),
        n_envs=cfg.n_envs,
        env_kwargs=dict(env_kwargs),
        hyperparams=dict(cfg.hyperparams.get(algo, {})),
    )
    policy_snaps: dict[int, np.ndarray] = {}
    best_snaps: dict[int, np.ndarray] = {}

    class Snap(BaseCallback):
        def _snap(self) -> None:
            # the policy after the updates paid for by n episodes, recorded under the
            # actual n at the first chance at or after each checkpoint
            n = int(self.num_timesteps)
            due = [c for c in ckpts if c <= n and not any(k >= c for k in policy_snaps)]
            if due and n not in policy_snaps:
                venv = self.training_env
                pol = SB3GainPolicy(self.model, venv.problem.space)
                policy_snaps[n] = pol.gains(scen.observations)
                if venv.best_gains is not None:
                    best_snaps[n] = np.repeat(venv.best_gains[None], len(scen), axis=0)

        def _on_rollout_start(self) -> None:
            self._snap()

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self._snap()

    res = train(tc, None, progress=progress, callbacks=[Snap()])
    return {
        "episodes": res.episodes,
        "seconds": res.seconds,
        "policy": policy_snaps,
        "best_seen": best_snaps,
    }
