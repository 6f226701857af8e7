"""Shared defaults for plant problems: the base class a plant package may build on.

:class:`Problem` resolves the typed options once, parses the goal options, sets up the
constraint mode and gives the defaults of :class:`~pidgym.problems.protocol.ProblemProtocol`
a plant need not change: contexts (the default context for tuning, cycled for held-out), no
constraints, no goals, a record of one context, no figures, a generic description. A plant
implements ``default_context``, ``draw_context``, ``observe``, ``evaluate`` and ``record``
and sets ``space`` and ``observation_space``.

Generic code never calls more than the protocol: the score, the fitness, goals and
violations, records and held-out scores are free functions of :mod:`pidgym.problems`
(:mod:`~pidgym.problems.score`, :mod:`~pidgym.problems.fitness`,
:mod:`~pidgym.problems.records`).

Seeds
-----
Tuning uses one noise seed per run (:meth:`Problem.tuning_noise_seed`); every candidate sees
the same noise. Held-out re-scoring uses the one held-out stream
(:mod:`pidgym.problems.heldout`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers.space import SearchSpace
from pidgym.options import Option, OptionSet
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.fitness import all_violations
from pidgym.problems.goal_options import GOAL_OPTIONS, parse_goal_options
from pidgym.problems.heldout import heldout_rng

__all__ = [
    "CONSTRAINT_OPTIONS",
    "GOAL_OPTIONS",
    "Problem",
    "finite_or_none",
    "require",
]

CONSTRAINT_OPTIONS = (
    Option(
        "constraints",
        str,
        "none",
        "constraint handling: none, resample (the optimiser re-draws) or deb (feasibility rules)",
        choices=("none", "resample", "deb"),
    ),
    Option("max_resample", int, 50, "re-draws of an infeasible proposal (resample)", low=0),
)
"""Options of every problem with cheap constraints."""


class Problem(ABC):
    """A plant's gain-tuning problem (see the module docstring).

    Subclasses declare :attr:`OPTIONS`, set :attr:`space` and :attr:`observation_space` in
    ``__init__`` (after ``super().__init__(**options)``) and implement the abstract methods.

    Attributes
    ----------
    name : str
        Registry name (set by :func:`~pidgym.problems.registry.make_problem`).
    family : str
        The plant family, recorded with every run (data, never branched on).
    options : dict
        The resolved, validated options (JSON-ready), part of every run's configuration.
    space : SearchSpace
        The gain box (physical units).
    observation_space : gymnasium.spaces.Box
        What :meth:`observe` returns.
    objective : str
        What :func:`~pidgym.problems.score` reads: ``"cost"`` or a metric key.
    heldout_objective : str or None
        What held-out episodes are scored by; ``None``: the objective.
    goals, objectives : tuple of Goal
        Hard goals and goals to minimise (options ``goals``, ``objectives``).
    constraint_mode : {"none", "resample", "deb"}
        How violations are used (:mod:`pidgym.problems.fitness`; hard goals imply ``deb``).
    constraint : callable or None
        Cheap ask-time constraint for the optimiser (``constraints="resample"``).
    optimizer_defaults : dict
        Optimiser config defaults the problem asks for (``max_resample``).
    cost_label, heldout_label, cost_unit : str
        What the tuning objective and the held-out score measure, for reports.
    divergence_penalty : float
        Base penalty of a diverged episode (a diverged run costs between it and twice it).
    heldout_key : int
        Child of the held-out stream this family's scenario draws come from.
    uses_noise : bool
        Whether episodes depend on the noise seed.
    skip_infeasible : bool
        Infeasible rows are not evaluated (module docstring).
    """

    OPTIONS: OptionSet = OptionSet([])
    RANDOMIZED_OPTIONS: Mapping[str, Any] = {"randomize": True}
    """Options that make env episodes draw random scenarios (``compare-rl``, randomized)."""
    name: str = ""
    family: str = ""
    heldout_key: int = 0
    uses_noise: bool = False
    skip_infeasible: bool = True
    divergence_penalty: float = 1.0
    cost_label: str = "cost"
    heldout_label: str = "held-out cost"
    cost_unit: str = ""
    GOAL_NAMES: tuple[str, ...] = ()
    """Goals of :data:`pidgym.problems.goals.GOALS` this problem computes (:meth:`goal_values`)."""

    def __init__(self, **options: Any) -> None:
        owner = f"problem {self.name or type(self).__name__}"
        self.options: dict[str, Any] = self.OPTIONS.resolve(options, owner)
        self.space: SearchSpace
        self.observation_space: gym.spaces.Box
        self.objective: str = "cost"
        self.heldout_objective: str | None = None
        self.constraint: Callable[[np.ndarray], np.ndarray] | None = None
        self.optimizer_defaults: dict[str, Any] = {}
        mode = self.options.get("constraints", "none")
        self.constraint_mode: str = mode
        self.goals, self.objectives = parse_goal_options(self.options, self.GOAL_NAMES, owner)
        if self.goals and mode == "none":
            mode = self.constraint_mode = "deb"  # hard goals need a constraint mode
        if mode == "resample":
            self.constraint = partial(all_violations, self)
            self.optimizer_defaults = {"max_resample": int(self.options["max_resample"])}

    # ---------------------------------------------------------------- contexts
    @abstractmethod
    def default_context(self) -> Any:
        """The fixed context used for tuning and for ``pidgym evaluate``."""

    @abstractmethod
    def draw_context(
        self, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> Any:
        """Draw one episode's context (randomised if the problem's options say so)."""

    @abstractmethod
    def observe(self, context: Any) -> np.ndarray:
        """float32 observation describing ``context`` (inside :attr:`observation_space`)."""

    def contexts(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` context draws from ``rng``."""
        return [self.draw_context(rng) for _ in range(int(n))]

    def tuning_contexts(self) -> list[Any]:
        """The contexts the tuning objective averages over (default: the default context)."""
        return [self.default_context()]

    def heldout_contexts(self, n: int) -> list[Any]:
        """``n`` held-out contexts: the tuning contexts cycled (subclasses randomise)."""
        ctxs = self.tuning_contexts()
        return [ctxs[i % len(ctxs)] for i in range(int(n))]

    def heldout_context_rng(self) -> np.random.Generator:
        """The held-out stream's generator for this family's scenario draws."""
        return heldout_rng(self.heldout_key)

    # ---------------------------------------------------------------- evaluation
    def check_gains(self, X: Any) -> np.ndarray:
        """``X`` as a finite ``(n, dim)`` float array (bounds are for searching, not checked)."""
        arr = np.atleast_2d(self.space.check(X, "gains"))
        if arr.ndim != 2:
            raise ShapeError(f"gains must be (n, {self.space.dim}), got shape {arr.shape}")
        return arr

    @abstractmethod
    def evaluate(
        self, X: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """Simulate gains ``X (n, dim)`` (physical units), one context and noise seed per row,
        in one batched call."""

    def violations(self, X: np.ndarray) -> np.ndarray:
        """Cheap constraint violations ``(n, k)`` (``>= 0``) of gain rows; none by default."""
        return np.zeros((np.atleast_2d(X).shape[0], 0))

    def tuning_noise_seed(self, derived: int) -> int:
        """The noise seed a tuning run uses, given the one derived from its seed."""
        return int(derived)

    # ---------------------------------------------------------------- goals
    def goal_values(self, X: np.ndarray, names: Sequence[str], noise_seed: int) -> dict:
        """Goal values ``name -> (n, k)`` of gain rows over the problem's ``k`` models, in the
        units of :data:`pidgym.problems.goals.GOALS`; none by default."""
        raise ConfigError(f"problem {self.name or type(self).__name__} computes no goals")

    # ---------------------------------------------------------------- records
    @abstractmethod
    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        """The JSON record ``pidgym evaluate`` writes for row ``i`` of ``batch`` (gains
        ``X[i]``, noise seed ``seed``)."""

    def record_contexts(self) -> list[Any]:
        """Contexts of the ``evaluate`` record (default: the default context)."""
        return [self.default_context()]

    def combine_records(self, records: list[dict[str, Any]]) -> dict[str, Any]:
        """One record from the records of :meth:`record_contexts` (default: the only one)."""
        return records[0]

    def heldout_extras(self, batch: EpisodeBatch, noise_seeds: np.ndarray) -> dict[str, Any]:
        """Family-specific additions to the held-out summary (``kind`` at least)."""
        return {"kind": "noise seeds" if self.uses_noise else "held-out contexts"}

    # ---------------------------------------------------------------- reports
    def reference_gains(self) -> dict[str, np.ndarray]:
        """Published gains to compare tuned ones with (label -> ``(dim,)``), if any."""
        return {}

    def figures(
        self, gains: Mapping[str, np.ndarray], out_dir: Path, prefix: str = ""
    ) -> dict[str, Path]:
        """Plant-specific figures of labelled gain vectors (PNG files in ``out_dir``)."""
        return {}

    def record_summary(self, record: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """``(column, value)`` pairs of an ``evaluate`` record for report tables."""
        if not record:
            return []
        return [("cost", record.get("cost")), ("diverged", record.get("diverged"))]

    def gains_dict(self, x: np.ndarray) -> dict[str, float]:
        """Gains ``x (dim,)`` by name."""
        return dict(zip(self.space.names, np.asarray(x, dtype=float).tolist(), strict=True))

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: name, family, options, search space, labels."""
        return {
            "name": self.name,
            "plant": self.family,
            "options": dict(self.options),
            "space": self.space.to_config(),
            "cost": self.cost_label,
            "heldout": self.heldout_label,
        }


def finite_or_none(v: float) -> float | None:
    """``v`` if finite, else ``None`` (for JSON)."""
    return v if math.isfinite(v) else None


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition``."""
    if not condition:
        raise ConfigError(message)
