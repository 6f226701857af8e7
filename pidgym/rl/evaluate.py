"""The one evaluator: every gain policy scored by the same function on the same scenarios.

A :class:`ScenarioSet` is a fixed, seeded list of episodes — contexts (scenarios), their
observations and their measurement-noise seeds. :func:`evaluate_policy` asks a
:class:`~pidgym.rl.policies.GainPolicy` for its gains on the set's observations, simulates
all episodes in **one** batched :meth:`Problem.evaluate` call and scores them with
:func:`pidgym.problems.score`: the very number the environments reward with (``-score``) and
the optimisers minimise. A PPO policy, a SAC policy, an
optimiser's fixed gains and a per-context table are therefore scored identically.

Held-out scenarios
------------------
:meth:`ScenarioSet.heldout` draws ``n`` episodes from the one held-out stream
(:mod:`pidgym.problems.heldout`) — contexts from the problem's own child of the stream (the
env's scenario distribution), noise seeds from its root — the same episodes a campaign's
held-out score uses, and never seen in training (envs draw from ``reset(seed)``).
:meth:`ScenarioSet.from_env_seeds` reproduces exactly what ``env.reset(seed=s)`` of the
single env draws (context, then noise seed, both from the env's ``np_random``).
:meth:`ScenarioSet.fixed` is one context (the problem's tuning scenario by default) under
explicit noise seeds — with ``noise_seeds=[S]`` it is the episode ``pidgym evaluate … --seed S``
simulates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from pidgym.errors import ConfigError
from pidgym.problems import EpisodeBatch, Problem, score
from pidgym.problems.heldout import NOISE_SEED_HIGH, heldout_noise_seeds
from pidgym.rl.policies import GainPolicy


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """A fixed list of ``n`` episodes to score policies on.

    Attributes
    ----------
    contexts : tuple
        One problem context per episode.
    noise_seeds : ndarray of int, shape (n,)
    observations : ndarray of float32, shape (n, obs_dim)
        ``problem.observe`` of each context.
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
    def heldout(cls, problem: Problem, n: int, label: str = "held-out") -> ScenarioSet:
        """``n`` episodes from the one held-out stream (module docstring)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
            raise ConfigError(f"need at least one held-out scenario, got n={n!r}")
        rng = problem.heldout_context_rng()
        contexts = [problem.draw_context(rng) for _ in range(int(n))]
        noise = heldout_noise_seeds(int(n)).tolist()
        return cls._build(problem, contexts, noise, label, None)

    @classmethod
    def from_env_seeds(
        cls, problem: Problem, seeds: Sequence[int], label: str = "held-out"
    ) -> ScenarioSet:
        """The episodes single envs reset with ``seed = seeds[j]`` would play."""
        contexts, noise = [], []
        for s in seeds:
            rng, _ = seeding.np_random(int(s))
            contexts.append(problem.draw_context(rng, None))
            noise.append(int(rng.integers(0, NOISE_SEED_HIGH)))
        return cls._build(problem, contexts, noise, label, tuple(int(s) for s in seeds))

    @classmethod
    def fixed(
        cls,
        problem: Problem,
        noise_seeds: Sequence[int],
        context: Any | None = None,
        label: str = "fixed",
    ) -> ScenarioSet:
        """One context (default: ``problem.default_context()``) under each noise seed."""
        ctx = problem.default_context() if context is None else context
        return cls._build(problem, [ctx] * len(noise_seeds), list(noise_seeds), label, None)

    @classmethod
    def _build(
        cls,
        problem: Problem,
        contexts: list[Any],
        noise: list[int],
        label: str,
        seeds: tuple[int, ...] | None,
    ) -> ScenarioSet:
        if not contexts:
            raise ConfigError("a scenario set needs at least one episode")
        obs = np.stack([problem.observe(c) for c in contexts]).astype(np.float32)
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
        The score per scenario (:func:`pidgym.problems.score`: the problem's objective, the
        episode cost unless it minimises a metric).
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


def evaluate_gains(problem: Problem, gains: np.ndarray, scenarios: ScenarioSet) -> EpisodeBatch:
    """Simulate physical ``gains`` ``(n, dim)`` (one row per scenario) in one batched call."""
    g = np.atleast_2d(np.asarray(gains, dtype=float))
    if g.shape[0] != len(scenarios):
        raise ConfigError(f"got {g.shape[0]} gain rows for {len(scenarios)} scenarios")
    return problem.evaluate(g, list(scenarios.contexts), scenarios.noise_seeds.copy())


def evaluate_policy(
    policy: GainPolicy, problem: Problem, scenarios: ScenarioSet
) -> PolicyEvaluation:
    """Score ``policy`` on ``scenarios`` with :func:`pidgym.problems.score` (module docstring)."""
    if policy.space != problem.space:
        raise ConfigError(
            f"the policy acts in {policy.space!r}, the problem needs {problem.space!r}"
        )
    gains = np.asarray(policy.gains(scenarios.observations), dtype=float)
    batch = evaluate_gains(problem, gains, scenarios)
    return PolicyEvaluation(score(batch, problem), batch.diverged.copy(), gains, batch)


def evaluate_many(
    policies: Sequence[GainPolicy], problem: Problem, scenarios: ScenarioSet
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
        if p.space != problem.space:
            raise ConfigError(f"a policy acts in {p.space!r}, the problem needs {problem.space!r}")
        gains.append(np.asarray(p.gains(scenarios.observations), dtype=float))
    allg = np.concatenate(gains, axis=0)
    tiled = ScenarioSet(
        scenarios.contexts * len(policies),
        np.tile(scenarios.noise_seeds, len(policies)),
        np.tile(scenarios.observations, (len(policies), 1)),
        scenarios.label,
    )
    batch = evaluate_gains(problem, allg, tiled)
    out = []
    for k in range(len(policies)):
        idx = np.arange(k * n, (k + 1) * n)
        sub = batch.select(idx)
        out.append(PolicyEvaluation(score(sub, problem), sub.diverged.copy(), gains[k], sub))
    return out
