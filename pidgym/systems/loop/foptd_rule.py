"""A contextual problem over first-order-plus-dead-time plants: learning a PI or PID tuning rule.

Contexts are FOPTD plants ``K e^{-sL}/(1 + sT)`` (:class:`FOPTDPlant`) with

* ``K`` log-uniform in :data:`K_RANGE` (plant units per controller unit),
* ``τ = L/(L + T)`` uniform in :data:`TAU_RANGE` (the normalised dead time of Åström &
  Hägglund 2006, *Advanced PID Control*, sec. 7.2), and
* ``L + T`` log-uniform in :data:`TAR_RANGE` (s; ``L = τ (L+T)``, ``T = (1 - τ)(L+T)``).

**Normalisation.** Gains are scale-free: ``kp_n = K kp``, ``ki_n = K ki (L + T)`` and (PID,
option ``structure="pid"``) ``kd_n = K kd/(L + T)``. With time ``t' = t/(L+T)`` the loop is
that of ``e^{-τ s'}/(1 + (1-τ) s')`` under ``kp_n + ki_n/s' + kd_n s'/(1 + Tf_n s')``, and
the load-step IAE is ``K (L+T) IAE_n``. The PID's derivative filter is fixed in normalised
time, ``Tf_n =`` :data:`TF_N` (two control periods; physical ``Tf = TF_N (L+T)``). So the
problem searches ``(kp_n, ki_n[, kd_n])`` and scores
``IAE_n`` on the normalised plant (a rule learned here applies to any ``K, L, T``); ``Ms``
is invariant under the scaling. The observation is ``[τ, log10 K]`` (``K`` is irrelevant to
the normalised gains; it is observed so a policy can be checked to ignore it).

**Objective** (the env's reward is its negative): ``IAE_n + 20 max(0, Ms - ms_max)``; an
unstable loop costs :data:`UNSTABLE_COST`, and ``IAE_n`` is capped at that value. A
feasible design has ``Ms <= ms_max`` and a stable loop.

Simulation: unit load step at the plant input, control period ``0.01`` and horizon ``60`` in
normalised time (``τ >= 0.1``: at least 10 samples per dead time).

Held-out plants (:meth:`FOPTDRuleProblem.heldout_plants`) come from the held-out stream;
training draws (:meth:`draw_context`) reject any ``τ`` within :data:`EXCLUSION` of a held-out
``τ``, so no held-out plant (in normalised form) is ever a training plant.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.analysis.lti import LTIPlant, as_lti_plant
from pidgym.optimizers.space import SearchSpace
from pidgym.options import Option, OptionSet
from pidgym.problems.base import Problem
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.heldout import heldout_rng
from pidgym.systems.loop.evaluate import evaluate_loop
from pidgym.systems.loop.spec import LoopSpec, loop_from_tf

K_RANGE = (0.1, 10.0)
TAU_RANGE = (0.1, 0.9)
TAR_RANGE = (0.1, 100.0)
KP_RANGE = (0.01, 20.0)
KI_RANGE = (0.01, 100.0)
KD_RANGE = (0.001, 10.0)
TF_N = 0.02
"""Normalised derivative filter time constant of the PID (``2 PERIOD``)."""
PERIOD = 0.01
HORIZON = 60.0
UNSTABLE_COST = 100.0
MS_WEIGHT = 20.0
EXCLUSION = 1e-3
N_HELDOUT = 60
HELDOUT_KEY = 7


@dataclass(frozen=True)
class FOPTDPlant:
    """``K e^{-sL}/(1 + sT)``: gain K, time constant T (s), dead time L (s)."""

    K: float
    T: float
    L: float

    @property
    def tau(self) -> float:
        """Normalised dead time ``L/(L+T)``."""
        return self.L / (self.L + self.T)

    def _scale(self, dim: int) -> np.ndarray:
        tar = self.L + self.T
        return np.array([self.K, self.K * tar, self.K / tar][:dim])

    def to_physical(self, gn: np.ndarray) -> np.ndarray:
        """Normalised ``(kp_n, ki_n[, kd_n])`` ``(..., 2 or 3)`` -> physical ``(kp, ki[, kd])``."""
        gn = np.asarray(gn, dtype=float)
        return gn / self._scale(gn.shape[-1])

    def to_normalised(self, g: np.ndarray) -> np.ndarray:
        """Physical ``(kp, ki[, kd])`` ``(..., 2 or 3)`` -> normalised ``(kp_n, ki_n[, kd_n])``."""
        g = np.asarray(g, dtype=float)
        return g * self._scale(g.shape[-1])


def draw_plant(rng: np.random.Generator) -> FOPTDPlant:
    """One plant from the documented ranges (module docstring)."""
    K = float(np.exp(rng.uniform(*np.log(K_RANGE))))
    tau = float(rng.uniform(*TAU_RANGE))
    tar = float(np.exp(rng.uniform(*np.log(TAR_RANGE))))
    return FOPTDPlant(K, (1.0 - tau) * tar, tau * tar)


@functools.lru_cache(maxsize=4096)
def normalised_plant(tau: float) -> LTIPlant:
    """``e^{-τ s}/(1 + (1-τ) s)`` as an :class:`LTIPlant` (cached per ``τ``)."""
    return as_lti_plant(([1.0], [1.0 - tau, 1.0]), tau, PERIOD)


OPTIONS = OptionSet(
    [
        Option("ms_max", float, 1.4, "sensitivity-peak limit", low=1.0, low_exclusive=True),
        Option(
            "structure", str, "pi", "controller: pi or pid (Tf_n = TF_N)", choices=("pi", "pid")
        ),
    ]
)


class FOPTDRuleProblem(Problem):
    """Normalised PI/PID gains for a random FOPTD plant (module docstring)."""

    OPTIONS = OPTIONS
    RANDOMIZED_OPTIONS: Mapping[str, Any] = {}
    family = "foptd"
    heldout_key = HELDOUT_KEY
    skip_infeasible = False
    divergence_penalty = UNSTABLE_COST

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        self.ms_max = float(self.options["ms_max"])
        self.structure = str(self.options["structure"])
        ranges = [KP_RANGE, KI_RANGE, KD_RANGE][: 3 if self.structure == "pid" else 2]
        self.space = SearchSpace(
            [r[0] for r in ranges], [r[1] for r in ranges],
            names=("kp_n", "ki_n", "kd_n")[: len(ranges)], log=[True] * len(ranges),
        )  # fmt: skip
        self.observation_space = gym.spaces.Box(
            np.array([0.0, -2.0], np.float32), np.array([1.0, 2.0], np.float32)
        )
        self.cost_label = f"normalised load IAE + {MS_WEIGHT:g} (Ms - {self.ms_max:g})+"
        self.heldout_label = self.cost_label + " on held-out plants"
        self._heldout = self.heldout_plants(N_HELDOUT)
        self._heldout_tau = np.array([p.tau for p in self._heldout])

    def spec(self, tau: float) -> LoopSpec:
        """The normalised loop of ``τ`` (PI or PID, ``Ms <= ms_max``)."""
        tf = TF_N if self.structure == "pid" else None
        return loop_from_tf(([1.0], [1.0 - tau, 1.0]), structure=self.structure, delay=tau,
                            period=PERIOD, horizon=HORIZON, tf=tf, ms_max=self.ms_max)  # fmt: skip

    # ------------------------------------------------------------- contexts
    def heldout_plants(self, n: int) -> list[FOPTDPlant]:
        """``n`` held-out plants from the held-out stream (the same on every call)."""
        rng = heldout_rng(HELDOUT_KEY)
        return [draw_plant(rng) for _ in range(int(n))]

    def is_heldout(self, plant: FOPTDPlant) -> bool:
        """Whether ``plant``'s ``τ`` is within :data:`EXCLUSION` of a held-out plant's."""
        return bool(np.any(np.abs(self._heldout_tau - plant.tau) < EXCLUSION))

    def default_context(self) -> FOPTDPlant:
        """``τ = 0.5``, ``K = 1``, ``L + T = 1``."""
        return FOPTDPlant(1.0, 0.5, 0.5)

    def draw_context(self, rng: np.random.Generator, options: Mapping[str, Any] | None = None):
        """A training plant: a draw whose ``τ`` is not near a held-out one."""
        while True:
            p = draw_plant(rng)
            if not self.is_heldout(p):
                return p

    def heldout_contexts(self, n: int) -> list[FOPTDPlant]:
        return [self._heldout[i % len(self._heldout)] for i in range(int(n))] if n else []

    def observe(self, context: FOPTDPlant) -> np.ndarray:
        """``[τ, log10 K]`` (float32)."""
        return np.array([context.tau, np.log10(context.K)], dtype=np.float32)

    # ------------------------------------------------------------- evaluation
    def evaluate(
        self, X: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """Normalised gains ``X (n, 2)``, one plant per row, simulated in one batched call."""
        x = self.check_gains(X)
        n = x.shape[0]
        plants = [normalised_plant(float(c.tau)) for c in contexts]
        r = evaluate_loop(self.spec(0.5), x, plants=plants, full=False)
        m = r["metrics"]
        stable = np.asarray(m["stable"], bool) & ~np.asarray(m["diverged"], bool)
        iae = np.minimum(np.nan_to_num(m["iae"], nan=UNSTABLE_COST), UNSTABLE_COST)
        ms = np.asarray(m["ms"], dtype=float)
        over = np.maximum(0.0, np.nan_to_num(ms, nan=np.inf) - self.ms_max)
        cost = np.where(stable, iae + MS_WEIGHT * np.minimum(over, 5.0), UNSTABLE_COST)
        feasible = stable & (over <= 0)
        return EpisodeBatch(
            cost=cost,
            diverged=~stable,
            metrics={
                "iae_n": np.where(stable, iae, np.nan),
                "ms": ms,
                "feasible": feasible.astype(float),
            },  # fmt: skip
            reasons=[{} for _ in range(n)],
            extra={"contexts": list(contexts)},
        )

    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        c = batch.extra["contexts"][i]
        ms = float(batch.metrics["ms"][i])
        return {
            "gains": self.gains_dict(np.atleast_2d(X)[i]),
            "plant": {"K": c.K, "T": c.T, "L": c.L, "tau": c.tau},
            "cost": float(batch.cost[i]),
            "iae_n": float(batch.metrics["iae_n"][i]),
            "ms": ms if np.isfinite(ms) else None,
            "feasible": bool(batch.metrics["feasible"][i]),
        }
