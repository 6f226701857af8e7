"""What a plant implements: the :class:`ProblemProtocol` generic code relies on.

The envs, tuning, RL and commands see a plant only through these members and the free
functions of :mod:`pidgym.problems` over ``(problem, batch)``: :func:`~pidgym.problems.score`
(the one number minimised), the fitness, goal losses and violations
(:mod:`pidgym.problems.fitness`), records and held-out scores
(:mod:`pidgym.problems.records`). :class:`pidgym.problems.base.Problem` is a base class with
shared defaults for plant packages (option handling, contexts cycled for held-out, no
constraints, no goals, records of one context, no figures); a plant may satisfy the protocol
without it.

Optional capabilities are discovered, not inherited:

``evaluate_objective(X, contexts, noise_seeds) -> EpisodeBatch``
    a cheaper batch from which :func:`~pidgym.problems.score` reads the same numbers as from
    ``evaluate`` (:mod:`pidgym.problems.score`);
``goal_values(X, names, noise_seed) -> dict``
    goal values ``name -> (n, k)`` over the ``k`` models (``goals``/``objectives`` options);
``heldout_objective : str``
    what held-out episodes are scored by, when not the objective;
``GOAL_UNITS : dict``
    the problem's own units of goals whose library unit is "problem unit" (Pareto labels);
``plant_tf`` or ``spec.plant``
    a continuous LTI plant ``(num, den, delay)`` or state space, for the classical tuning
    rules (:func:`pidgym.tuning.rules.lti_plant_of`);
scheduling segments
    a segmenter registered for the problem's ``family``
    (:func:`pidgym.envs.registration.register_segmenter`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from pidgym.optimizers.space import SearchSpace
from pidgym.problems.batch import EpisodeBatch

__all__ = ["ProblemProtocol"]


@runtime_checkable
class ProblemProtocol(Protocol):
    """A plant's gain-tuning problem, as generic code uses it (module docstring).

    Attributes
    ----------
    name, family : str
        Registry name; plant family (recorded with every run, never branched on).
    options : dict
        Resolved, validated, JSON-ready options.
    space : SearchSpace
        The controller parameters' box (physical units); actions map through it.
    observation_space : gymnasium.spaces.Box
        What :meth:`observe` returns.
    objective : str
        What :func:`~pidgym.problems.score` reads: ``"cost"`` or a metric key.
    goals, objectives : tuple
        Parsed hard goals and goals to minimise (empty without the options).
    constraint_mode : {"none", "resample", "deb"}
        How violations are used (:mod:`pidgym.problems.fitness`).
    constraint : callable or None
        Ask-time constraint ``X -> violations (n, k)`` for the optimiser (``"resample"``).
    optimizer_defaults : dict
        Optimiser config defaults the problem asks for.
    skip_infeasible : bool
        Infeasible rows are not evaluated by the fitness.
    uses_noise : bool
        Whether episodes depend on the noise seed.
    divergence_penalty : float
        Base cost of a diverged episode.
    cost_label, heldout_label, cost_unit : str
        What the score and the held-out score measure, for reports.
    """

    name: str
    family: str
    options: dict[str, Any]
    space: SearchSpace
    observation_space: gym.spaces.Box
    objective: str
    goals: tuple[Any, ...]
    objectives: tuple[Any, ...]
    constraint_mode: str
    constraint: Callable[[np.ndarray], np.ndarray] | None
    optimizer_defaults: dict[str, Any]
    skip_infeasible: bool
    uses_noise: bool
    divergence_penalty: float
    cost_label: str
    heldout_label: str
    cost_unit: str

    # ---------------------------------------------------------------- contexts
    def default_context(self) -> Any:
        """The fixed context of tuning and ``pidgym evaluate``."""
        ...

    def draw_context(
        self, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> Any:
        """One episode's context drawn from ``rng`` (env ``reset``)."""
        ...

    def observe(self, context: Any) -> np.ndarray:
        """float32 observation of ``context``, inside :attr:`observation_space`."""
        ...

    def contexts(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` context draws from ``rng``."""
        ...

    def tuning_contexts(self) -> list[Any]:
        """The contexts the tuning score averages over."""
        ...

    def heldout_contexts(self, n: int) -> list[Any]:
        """``n`` held-out contexts (from :meth:`heldout_context_rng` when random)."""
        ...

    def heldout_context_rng(self) -> np.random.Generator:
        """The held-out stream's generator for this family's context draws."""
        ...

    def tuning_noise_seed(self, derived: int) -> int:
        """The noise seed a tuning run uses, given the one derived from its seed."""
        ...

    # ---------------------------------------------------------------- evaluation
    def check_gains(self, X: Any) -> np.ndarray:
        """``X`` as a finite ``(n, dim)`` float array, or a one-line error."""
        ...

    def evaluate(
        self, X: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """Gain rows ``X (n, dim)``, one context and noise seed each, in one batched call."""
        ...

    def violations(self, X: np.ndarray) -> np.ndarray:
        """Cheap constraint violations ``(n, k)``, ``>= 0`` (``k = 0``: none)."""
        ...

    # ---------------------------------------------------------------- records
    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        """The JSON record of row ``i`` of ``batch`` (``pidgym evaluate``)."""
        ...

    def record_contexts(self) -> list[Any]:
        """Contexts of the ``evaluate`` record."""
        ...

    def combine_records(self, records: list[dict[str, Any]]) -> dict[str, Any]:
        """One record from those of :meth:`record_contexts`."""
        ...

    def heldout_extras(self, batch: EpisodeBatch, noise_seeds: np.ndarray) -> dict[str, Any]:
        """Plant additions to the held-out summary (``kind`` at least)."""
        ...

    def figures(
        self, gains: Mapping[str, np.ndarray], out_dir: Path, prefix: str = ""
    ) -> dict[str, Path]:
        """Plant figures of labelled gain vectors (PNG files in ``out_dir``)."""
        ...

    def reference_gains(self) -> dict[str, np.ndarray]:
        """Published gains to compare tuned ones with (label -> ``(dim,)``)."""
        ...

    def record_summary(self, record: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """``(column, value)`` pairs of a record for report tables."""
        ...

    def gains_dict(self, x: np.ndarray) -> dict[str, float]:
        """Gains ``x (dim,)`` by name."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (name, family, options, space, labels)."""
        ...
