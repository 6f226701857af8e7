"""The Delta robot's tuning problem: CTC + filtered PID (Pak, Kong & Ri, Robotica 2022).

One class, three registered problems (:mod:`pidgym.problems.registry`):

``delta`` / ``delta-tracking``
    Minimise the simulated episode cost (default: mean RMS joint error in degrees, robust
    scenario) over the standard-form gains ``(kp, ti, td)`` with ``Tf`` from eq. 23
    (``tf="free"``: ``(kp, ti, td, tf)``), one fixed noise seed per run. ``DeltaPID-v0`` is
    this problem. Option ``constraints`` adds the frequency specifications (below); rows that
    violate them are not simulated and cost ``2 × DIVERGED_COST``. Held-out score: the same
    cost on unseen noise seeds (``heldout_randomize=True``: also random payload and masses).
``delta-monje``
    The paper's problem (eq. 29): minimise the flat-phase cost J (eq. 24) of ``L = C/s²``
    subject to the violation vector ``[stability, PM, ω_cg below, ω_cg above, T, S]`` of
    :func:`pidgym.systems.delta.monje.monje_evaluate` (``constraints="resample"``: the paper's
    "repeat until feasible"). Frequency analysis only: no simulation while tuning. Held-out
    score: the gains simulated in the robust scenario on unseen noise seeds (mean RMS joint
    error, deg).

With ``ms_max_db`` the violation vector gains a seventh column ``max(0, peak|S| − ms_max_db)``
(dB): the paper's specs admit conditionally stable designs (lower gain margin ≈ −0.3 dB, peak
|S| ≈ 30 dB) that diverge in simulation; 6 dB excludes them (docs/campaigns.md).

The options are in :mod:`pidgym.systems.delta.options`, the memoised frequency constraints
and goal values in :mod:`pidgym.systems.delta.constraints`, records and reports in
:mod:`pidgym.systems.delta.reports`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.errors import ConfigError
from pidgym.problems.base import Problem
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.model_sets import ModelSet
from pidgym.systems.delta.constraints import DeltaConstraints
from pidgym.systems.delta.episode import (
    DIVERGED_COST,
    OBS_NAMES,
    DeltaRandomization,
    delta_space,
    evaluate_delta,
    evaluate_delta_structure,
    gains_from_vectors,
)
from pidgym.systems.delta.goals import DELTA_GOAL_NAMES, delta_model_set
from pidgym.systems.delta.monje import MonjeSpec
from pidgym.systems.delta.options import DELTA_OPTIONS, _structure, _waypoints
from pidgym.systems.delta.record import waypoints_option
from pidgym.systems.delta.reports import DeltaReports
from pidgym.systems.delta.scenarios import SCENARIOS, DeltaScenario, make_scenario

__all__ = ["DELTA_OPTIONS", "SCENARIOS", "DeltaProblem"]

_OBS_HIGH = np.array([5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 10.0, 10.0, 10.0, 1.0], dtype=np.float32)


class DeltaProblem(DeltaConstraints, DeltaReports, Problem):
    """The Delta robot's gain-tuning problem (module docstring; constraints and goals from
    :class:`~pidgym.systems.delta.constraints.DeltaConstraints`, records and reports from
    :class:`~pidgym.systems.delta.reports.DeltaReports`).

    Parameters
    ----------
    **options
        :data:`DELTA_OPTIONS` (``scenario``, ``tf``, ``cost``, ``objective``, ``constraints``,
        ``max_resample``, ``measure``, ``waypoints``, ``ms_max_db``, ``noise_seed``,
        ``heldout_randomize``, ``randomize``, ``frequency``, ``payload``, ``feedforward``,
        ``substeps``, ``randomization``).
    """

    OPTIONS = DELTA_OPTIONS
    family = "delta"
    heldout_key = 1
    divergence_penalty = DIVERGED_COST
    GOAL_NAMES = DELTA_GOAL_NAMES
    _CACHE_MAX = 200_000

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        o = self.options
        self._waypoints = _waypoints(o["waypoints"])
        o["waypoints"] = waypoints_option(o["waypoints"])
        overrides: dict[str, Any] = {}
        if self._waypoints is not None:
            overrides["waypoints"] = self._waypoints
        for key in ("payload", "feedforward", "substeps"):
            if o[key] is not None:
                overrides[key] = o[key]
        sc = o["scenario"]
        if isinstance(sc, DeltaScenario):
            payload = overrides.pop("payload", None)
            self.scenario = replace(sc, **overrides) if overrides else sc
            if payload is not None:
                self.scenario = self.scenario.with_payload(payload)
            o["scenario"] = sc.name
        else:
            self.scenario = make_scenario(sc, **overrides)
        self.randomization = o["randomization"] or DeltaRandomization()
        o["randomization"] = None if o["randomization"] is None else vars(self.randomization)
        self.structure = _structure(o["controller"], o["tf"], o["controller_options"])
        self.space = (
            delta_space(o["tf"]) if self.structure is None else self.structure.search_space()
        )
        self.spec = MonjeSpec(measure=o["measure"])
        self.model_set = delta_model_set(o["model_set"])
        if isinstance(o["model_set"], ModelSet | Mapping):
            o["model_set"] = self.model_set.to_config()
        self._models: tuple | None = None
        self._goal_cache: dict[tuple[bytes, str], np.ndarray] = {}
        self.objective = o["objective"]
        self.heldout_objective = "cost"
        self.uses_noise = self.objective == "cost"
        self.skip_infeasible = self.objective == "cost"
        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}
        self.observation_space = gym.spaces.Box(
            np.zeros(len(OBS_NAMES), dtype=np.float32), _OBS_HIGH, dtype=np.float32
        )
        cost = o["cost"]
        unit = "mm" if cost == "rms_cartesian_mm" else ("deg²·s" if cost == "ise_joint" else "deg")
        tracking = f"{self.scenario.name} tracking cost ({cost}, {unit})"
        if self.objective == "flat_phase_j":
            self.cost_label = "flat-phase cost J (eq. 24, rad²·rad/s)"
            if o["measure"] == "log":
                self.cost_label = "flat-phase cost J over log10 ω (rad²·dec)"
            self.cost_unit = "rad²·rad/s"
            self.heldout_label = "robust-scenario tracking cost (mean RMS joint error, deg)"
        else:
            self.cost_label = tracking
            self.cost_unit = unit
            self.heldout_label = f"{tracking} on unseen noise seeds"

    # ---------------------------------------------------------------- contexts
    def default_context(self) -> DeltaScenario:
        """The fixed scenario (used for tuning)."""
        return self.scenario

    def draw_context(
        self, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> DeltaScenario:
        """The episode's scenario: the fixed one, randomised if asked; ``options`` may set
        ``payload`` (kg) explicitly."""
        sc = self.scenario
        if self.options["randomize"]:
            sc = self._randomized(sc, rng)
        if options:
            unknown = sorted(set(options) - {"payload"})
            if unknown:
                raise ConfigError(f"unknown reset option(s) {unknown}; valid: ['payload']")
            if "payload" in options:
                sc = sc.with_payload(float(options["payload"]))
        return sc

    def _randomized(self, sc: DeltaScenario, rng: np.random.Generator) -> DeltaScenario:
        r = self.randomization
        scale = rng.uniform(r.mass_scale[0], r.mass_scale[1], size=4)
        m4 = float(rng.uniform(*r.payload_kg))
        p = sc.plant
        plant = replace(
            p,
            m1=p.m1 * scale[0],
            m1j=p.m1j * scale[1],
            m2=p.m2 * scale[2],
            m3=p.m3 * scale[3],
            m4=m4,
        )
        return replace(sc, plant=plant, name=f"{sc.name}+random")

    def heldout_contexts(self, n: int) -> list[DeltaScenario]:
        """The fixed scenario ``n`` times, or (``heldout_randomize``) random masses/payload."""
        if not self.options["heldout_randomize"]:
            return [self.scenario] * int(n)
        rng = self.heldout_context_rng()
        return [self._randomized(self.scenario, rng) for _ in range(int(n))]

    def observe(self, context: DeltaScenario) -> np.ndarray:
        """float32 vector of ``OBS_NAMES``: payload, plant/model mass ratios, noise,
        disturbance amplitudes, feed-forward flag."""
        p, m = context.plant, context.model

        def ratio(a: float, b: float) -> float:
            return a / b if b > 0 else 1.0

        obs = np.array(
            [
                p.m4,
                ratio(p.m1, m.m1),
                ratio(p.m1j, m.m1j),
                ratio(p.m2, m.m2),
                ratio(p.m3, m.m3),
                context.noise_deg,
                *context.disturbance_amplitude,
                1.0 if context.feedforward else 0.0,
            ],
            dtype=np.float32,
        )
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    # ---------------------------------------------------------------- evaluation
    def gains(self, X: np.ndarray):
        """Physical gain rows ``(n, dim)`` -> :class:`~pidgym.controllers.pid.PIDGains` ``(n,)``
        (the filtered PID of eq. 22 only)."""
        if self.structure is not None:
            raise ConfigError(f"gains() is for the PID; this problem runs {self.structure.name}")
        return gains_from_vectors(self.check_gains(X))

    def _simulate(self, x, contexts, seeds, spec, keep_series=False) -> EpisodeBatch:
        if self.structure is None:
            g = gains_from_vectors(x)
            return evaluate_delta(g, contexts, seeds, self.options["cost"], spec, keep_series)
        return evaluate_delta_structure(
            self.structure, x, contexts, seeds, self.options["cost"], spec, keep_series
        )

    def evaluate(
        self,
        X: np.ndarray,
        contexts: Sequence[DeltaScenario],
        noise_seeds: Sequence[int] | np.ndarray,
        keep_series: bool = False,
    ) -> EpisodeBatch:
        """Simulate every row (grouped into batched kernel calls by shared settings)."""
        x = self.check_gains(X)
        n = x.shape[0]
        if len(contexts) != n or len(noise_seeds) != n:
            raise ConfigError(
                f"got {n} gain rows, {len(contexts)} contexts and {len(noise_seeds)} noise seeds"
            )
        spec = self.spec if self.options["frequency"] or self.objective != "cost" else None
        batch = self._simulate(x, list(contexts), np.asarray(noise_seeds), spec, keep_series)
        batch.extra["contexts"] = list(contexts)
        if self.constraint_mode != "none":
            batch.violations = self.violations(x)
        return batch

    def evaluate_objective(
        self,
        X: np.ndarray,
        contexts: Sequence[DeltaScenario],
        noise_seeds: Sequence[int] | np.ndarray,
    ) -> EpisodeBatch:
        """What :func:`pidgym.problems.score` reads, cheaply: J from the (memoised) frequency
        analysis alone (no simulation; the batch's cost is J, ``extra["simulated"]`` false),
        or the simulated episodes without the frequency figures."""
        x = self.check_gains(X)
        if self.objective == "flat_phase_j":
            J = self.monje_rows(x)[0]
            return EpisodeBatch(
                cost=J,
                diverged=np.zeros(x.shape[0], dtype=bool),
                metrics={"flat_phase_j": J},
                extra={"simulated": False, "contexts": list(contexts)},
            )
        return self._simulate(x, list(contexts), np.asarray(noise_seeds), None)

    def tuning_noise_seed(self, derived: int) -> int:
        """The option ``noise_seed`` if set, else the run's derived seed."""
        fixed = self.options["noise_seed"]
        return int(derived) if fixed is None else int(fixed)
