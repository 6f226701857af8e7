"""The one evaluator: every gain policy scored by the same function on the same scenarios.

A :class:`ScenarioSet` is a fixed, seeded list of episodes — contexts (scenarios), their
observations and their measurement-noise seeds. :func:`evaluate_policy` asks a
:class:`~pidgym.rl.policies.GainPolicy` for its gains on the set's observations and simulates
all episodes in **one** batched :meth:`Task.evaluate` call: the very function the
environments reward with and the optimisers minimise. A PPO policy, a SAC policy, an
optimiser's fixed gains and a per-context table are therefore scored identically.

Held-out scenarios
------------------
:meth:`ScenarioSet.from_env_seeds` reproduces exactly what ``env.reset(seed=s)`` of the
single env draws (context, then noise seed, both from the env's ``np_random``), so scenario
``j`` of ``from_env_seeds(task, seeds)`` is the episode a single env reset with ``seeds[j]``
would play. :func:`heldout_seeds` gives seeds from a range no training run uses (training
envs are seeded ``seed + i`` with small ``seed``; optimisers use a fixed noise seed ``< 2**16``).
:meth:`ScenarioSet.fixed` is one context (the task's tuning scenario by default) under
explicit noise seeds — with ``noise_seeds=[S]`` it is the episode ``pidgym evaluate … --seed S``
simulates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from pidgym.envs.base import NOISE_SEED_HIGH, EpisodeBatch, Task
from pidgym.errors import ConfigError
from pidgym.rl.policies import GainPolicy

HELDOUT_SEED_BASE = 1_000_003
"""First held-out scenario seed (far from the small seeds training runs use)."""


def heldout_seeds(n: int, base: int = HELDOUT_SEED_BASE) -> list[int]:
    """``n`` held-out scenario seeds ``base, base + 1, …``."""
    if int(n) < 1:
        raise ConfigError(f"need at least one held-out scenario, got n={n}")
    return [int(base) + j for j in range(int(n))]


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """A fixed list of ``n`` episodes to score policies on.

    Attributes
    ----------
    contexts : tuple
        One task context per episode.
    noise_seeds : ndarray of int, shape (n,)
    observations : ndarray of float32, shape (n, obs_dim)
        ``task.observe`` of each context.
    label : str
    seeds : tuple of int or None
        The env seeds the episodes were drawn with (``from_env_seeds``), else ``None``.
    """

    contexts: tuple[Any, ...]
    noise_seeds: np.ndarray
    observations: np.ndarray
    label: str = "scenarios"
    seeds: tuple[int, ...] | None = field(default=None)

    def __len__(self) -> int:
        return len(self.contexts)

    @classmethod
    def from_env_seeds(
        cls, task: Task, seeds: Sequence[int], label: str = "held-out"
    ) -> ScenarioSet:
        """The episodes single envs reset with ``seed = seeds[j]`` would play."""
        contexts, noise = [], []
        for s in seeds:
            rng, _ = seeding.np_random(int(s))
            contexts.append(task.draw_context(rng, None))
            noise.append(int(rng.integers(0, NOISE_SEED_HIGH)))
        return cls._build(task, contexts, noise, label, tuple(int(s) for s in seeds))

    @classmethod
    def fixed(
        cls,
        task: Task,
        noise_seeds: Sequence[int],
        context: Any | None = None,
        label: str = "fixed",
    ) -> ScenarioSet:
        """One context (default: ``task.default_context()``) under each noise seed."""
        ctx = task.default_context() if context is None else context
        return cls._build(task, [ctx] * len(noise_seeds), list(noise_seeds), label, None)

    @classmethod
    def _build(
        cls,
        task: Task,
        contexts: list[Any],
        noise: list[int],
        label: str,
        seeds: tuple[int, ...] | None,
    ) -> ScenarioSet:
        if not contexts:
            raise ConfigError("a scenario set needs at least one episode")
        obs = np.stack([task.observe(c) for c in contexts]).astype(np.float32)
        return cls(tuple(contexts), np.asarray(noise, dtype=np.int64), obs, label, seeds)

    def subset(self, index: Sequence[int]) -> ScenarioSet:
        """The episodes at ``index``."""
        idx = list(index)
        return ScenarioSet(
            tuple(self.contexts[i] for i in idx),
            self.noise_seeds[idx],
            self.observations[idx],
            self.label,
            None if self.seeds is None else tuple(self.seeds[i] for i in idx),
        )


@dataclass
class PolicyEvaluation:
    """Scores of one policy on one :class:`ScenarioSet`.

    Attributes
    ----------
    cost : ndarray, shape (n,)
        Episode cost per scenario (the task's one cost function).
    diverged : ndarray of bool, shape (n,)
    gains : ndarray, shape (n, dim)
        The gains the policy chose per scenario (physical units).
    batch : EpisodeBatch
        Every metric of every episode.
    """

    cost: np.ndarray
    diverged: np.ndarray
    gains: np.ndarray
    batch: EpisodeBatch

    @property
    def mean_cost(self) -> float:
        """Mean cost over the scenarios."""
        return float(np.mean(self.cost))

    @property
    def median_cost(self) -> float:
        """Median cost over the scenarios."""
        return float(np.median(self.cost))

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (per-scenario costs, mean, median, divergence count)."""
        return {
            "cost": self.cost.tolist(),
            "mean_cost": self.mean_cost,
            "median_cost": self.median_cost,
            "n_diverged": int(self.diverged.sum()),
            "gains": self.gains.tolist(),
        }


def evaluate_gains(task: Task, gains: np.ndarray, scenarios: ScenarioSet) -> EpisodeBatch:
    """Simulate physical ``gains`` ``(n, dim)`` (one row per scenario) in one batched call."""
    g = np.atleast_2d(np.asarray(gains, dtype=float))
    if g.shape[0] != len(scenarios):
        raise ConfigError(f"got {g.shape[0]} gain rows for {len(scenarios)} scenarios")
    return task.evaluate(g, list(scenarios.contexts), scenarios.noise_seeds.copy())


def evaluate_policy(policy: GainPolicy, task: Task, scenarios: ScenarioSet) -> PolicyEvaluation:
    """Score ``policy`` on ``scenarios`` with the task's episode cost (module docstring)."""
    if policy.space != task.space:
        raise ConfigError(f"the policy acts in {policy.space!r}, the task needs {task.space!r}")
    gains = np.asarray(policy.gains(scenarios.observations), dtype=float)
    batch = evaluate_gains(task, gains, scenarios)
    return PolicyEvaluation(batch.cost.copy(), batch.diverged.copy(), gains, batch)


def evaluate_many(
    policies: Sequence[GainPolicy], task: Task, scenarios: ScenarioSet
) -> list[PolicyEvaluation]:
    """Score several policies on the same scenarios in **one** batched simulation call.

    Equal to calling :func:`evaluate_policy` for each (rows are independent), but the
    simulator's per-call overhead is paid once.
    """
    if not policies:
        return []
    n = len(scenarios)
    gains = []
    for p in policies:
        if p.space != task.space:
            raise ConfigError(f"a policy acts in {p.space!r}, the task needs {task.space!r}")
        gains.append(np.asarray(p.gains(scenarios.observations), dtype=float))
    allg = np.concatenate(gains, axis=0)
    tiled = ScenarioSet(
        scenarios.contexts * len(policies),
        np.tile(scenarios.noise_seeds, len(policies)),
        np.tile(scenarios.observations, (len(policies), 1)),
        scenarios.label,
    )
    batch = evaluate_gains(task, allg, tiled)
    out = []
    for k in range(len(policies)):
        idx = np.arange(k * n, (k + 1) * n)
        sub = batch.select(idx)
        out.append(PolicyEvaluation(sub.cost.copy(), sub.diverged.copy(), gains[k], sub))
    return out
