"""Tuning problems: a plant paired with a gain space, one batched objective and constraints.

A problem knows the plant; the optimisers do not (they only see ``space``, ``fitness`` and an
optional cheap ``constraint``). Every registered problem works with every registered
optimiser through :func:`pidgym.optimizers.minimize`.

Registered problems (:func:`available_problems`)
------------------------------------------------
``delta-monje``
    The Delta paper's problem (eq. 29): minimise the flat-phase cost J (eq. 24) of
    ``L = C/s²`` over ``(Kp, Ti, Td)`` with ``Tf`` from eq. 23, subject to the violation vector
    ``[stability, PM, ω_cg below, ω_cg above, T, S]`` of
    :func:`pidgym.controllers.frequency.monje_evaluate`. Option ``constraints``:
    ``"resample"`` (default, the paper's "repeat until feasible": the violation is the cheap
    ask-time constraint, infeasible proposals are re-drawn up to ``max_resample = 50`` times,
    whatever is still infeasible is ranked by Deb's rules) or ``"deb"`` (no re-drawing; the
    fitness returns ``(J, violations)`` and Deb's feasibility rules rank them). Frequency
    analysis only: no noise. Held-out score: the best gains simulated in the robust scenario
    on ``n`` unseen noise seeds (mean RMS joint error, deg), so reports show tracking errors.
``delta-tracking``
    Beyond the paper: minimise the Delta episode cost (default mean RMS joint error, robust
    scenario) by simulation, with one fixed noise seed per run. Option ``constraints``:
    ``"none"`` (default), ``"resample"`` or ``"deb"`` adds the frequency specifications as
    constraints; rows that violate them are *not simulated* (they are ranked by violation
    alone, Deb's rule 2, and get the constant cost ``2·DIVERGED_COST``). Held-out score: the
    same cost on ``n`` unseen noise seeds (``heldout_randomize=True``: also random payload
    and plant masses, :class:`~pidgym.envs.delta_task.DeltaRandomization`).
``exo-fitness``
    The exoskeleton's eq. 33 on the step test, six gains, ``default`` preset. Options
    ``preset`` (``"default"``/``"paper"``), ``test`` (``"step"``, ``"sinusoid"`` or ``"both"``
    = the mean of the two tests' costs), ``shared_gains``. Held-out score: eq. 33 on ``n``
    randomised scenario draws (:class:`~pidgym.envs.exo_scenarios.ExoRandomization`: start
    posture, amplitude, duration, payload, interface stiffness).
``exo-fitness-both``, ``exo-fitness-paper``
    ``exo-fitness`` with ``test="both"`` / ``preset="paper"``.

The exoskeleton problems import :mod:`pidgym.envs.exo_scenarios` only when built, so the
Delta problems work without it.

Seeds and held-out draws
------------------------
A problem never draws random numbers for tuning except through the ``noise_seed`` handed to
:meth:`TuningProblem.make_fitness` (fixed for the whole run: every candidate sees the same
noise). Held-out draws come from one fixed stream, ``SeedSequence(HELDOUT_ENTROPY)``, the same
for every run and every optimiser (common random numbers: differences between runs come from
the gains alone); the tuning noise seed is excluded from it, and the first ``n`` draws are the
same for every ``n``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, UnknownNameError
from pidgym.optimizers.space import SearchSpace

HELDOUT_ENTROPY = 20_261_214
"""Entropy of the one held-out stream (noise seeds and scenario draws) shared by all runs."""

NOISE_SEED_HIGH = 2**31 - 1

Fitness = Callable[[np.ndarray], Any]


def heldout_rng() -> np.random.Generator:
    """A fresh generator on the held-out stream (the same draws every time)."""
    return np.random.default_rng(np.random.SeedSequence(HELDOUT_ENTROPY))


def heldout_noise_seeds(n: int, exclude: int | None = None) -> np.ndarray:
    """The first ``n`` held-out noise seeds (never equal to ``exclude``), ``(n,)`` int64."""
    rng = heldout_rng()
    out: list[int] = []
    while len(out) < n:
        s = int(rng.integers(0, NOISE_SEED_HIGH))
        if s != exclude and s not in out:
            out.append(s)
    return np.array(out, dtype=np.int64)


def _stats(scores: np.ndarray) -> dict[str, Any]:
    s = np.asarray(scores, dtype=float)
    if s.size == 0:
        return {"n": 0, "scores": []}
    q1, med, q3 = np.percentile(s, [25, 50, 75])
    return {
        "n": int(s.size),
        "mean": float(s.mean()),
        "median": float(med),
        "iqr": float(q3 - q1),
        "std": float(s.std(ddof=1)) if s.size > 1 else 0.0,
        "min": float(s.min()),
        "max": float(s.max()),
        "scores": s.tolist(),
    }


# =============================================================================== base class
class TuningProblem(ABC):
    """A plant-specific gain-tuning problem (see the module docstring).

    Attributes
    ----------
    name : str
        Registry name.
    plant : str
        ``"delta"`` or ``"exo"``.
    space : SearchSpace
        The gain box (physical units).
    options : dict
        The resolved options (JSON-ready), part of every run's configuration.
    constraint : callable or None
        Cheap ask-time constraint ``X (n, dim) -> violation (n, m)`` for the optimiser.
    optimizer_defaults : dict
        Optimiser config defaults the problem asks for (e.g. ``max_resample``); a user's
        ``--config`` overrides them.
    cost_label, heldout_label : str
        What the tuning cost and the held-out score measure (with units), for reports.
    """

    name: str = ""
    plant: str = ""
    cost_label: str = "cost"
    heldout_label: str = "held-out cost"
    uses_noise: bool = False

    def __init__(self) -> None:
        self.space: SearchSpace
        self.options: dict[str, Any] = {}
        self.constraint: Callable[[np.ndarray], np.ndarray] | None = None
        self.optimizer_defaults: dict[str, Any] = {}

    @abstractmethod
    def make_fitness(self, noise_seed: int) -> Fitness:
        """Batched fitness ``X (n, dim) -> f (n,)`` or ``(f, violation (n, m))``."""

    @abstractmethod
    def heldout(self, x: np.ndarray, n: int, noise_seed: int) -> dict[str, Any]:
        """Re-score the gains ``x (dim,)`` on ``n`` unseen draws: ``{"n", "mean", "median",
        "iqr", "std", "min", "max", "scores", "kind"}`` (plus plant extras)."""

    @abstractmethod
    def evaluate_record(self, x: np.ndarray, noise_seed: int) -> dict[str, Any]:
        """The record ``pidgym evaluate <plant>`` prints/writes for the gains ``x``."""

    def reference_gains(self) -> dict[str, np.ndarray]:
        """Published gains to compare tuned ones with (label -> ``(dim,)``), if any."""
        return {}

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: name, plant, options, search space."""
        return {
            "name": self.name,
            "plant": self.plant,
            "options": dict(self.options),
            "space": self.space.to_config(),
            "cost": self.cost_label,
            "heldout": self.heldout_label,
        }


# =============================================================================== Delta
def _delta_spec(measure: str):
    from pidgym.controllers.frequency import MonjeSpec

    return MonjeSpec(measure=measure)


def _delta_scenario(name: str, waypoints: Any):
    from pidgym.envs.delta_scenarios import make_scenario
    from pidgym.trajectories.delta_path import Waypoints

    overrides: dict[str, Any] = {}
    if waypoints is not None:
        if isinstance(waypoints, Waypoints):
            overrides["waypoints"] = waypoints
        elif isinstance(waypoints, str | Path):
            if str(waypoints) not in ("", "table3"):
                overrides["waypoints"] = Waypoints.from_csv(Path(waypoints))
        else:
            overrides["waypoints"] = Waypoints.from_array(waypoints)
    return make_scenario(name, **overrides)


def _waypoints_option(waypoints: Any) -> Any:
    """JSON form of the ``waypoints`` option (a path, ``None`` or the array's rows)."""
    if waypoints is None or isinstance(waypoints, str):
        return waypoints
    if isinstance(waypoints, Path):
        return str(waypoints)
    from pidgym.trajectories.delta_path import Waypoints

    if isinstance(waypoints, Waypoints):
        return np.column_stack([waypoints.t, waypoints.X]).tolist()
    return np.asarray(waypoints, dtype=float).tolist()


class _DeltaBase(TuningProblem):
    plant = "delta"

    def __init__(
        self,
        *,
        scenario: str = "robust",
        tf: str = "eq23",
        measure: str = "linear",
        waypoints: Any = None,
        ms_max_db: float | None = None,
    ) -> None:
        super().__init__()
        from pidgym.envs.delta_task import delta_space

        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}
        self.ms_max_db = None if ms_max_db is None else float(ms_max_db)

        self.scenario_name = str(scenario)
        self.tf_mode = tf
        self.space = delta_space(tf)  # type: ignore[arg-type]
        self.spec = _delta_spec(measure)
        self.scenario = _delta_scenario(self.scenario_name, waypoints)
        self.options = {
            "scenario": self.scenario_name,
            "tf": tf,
            "measure": measure,
            "waypoints": _waypoints_option(waypoints),
            "ms_max_db": self.ms_max_db,
        }

    # -- helpers
    def gains(self, X: np.ndarray):
        from pidgym.envs.delta_task import gains_from_vectors

        return gains_from_vectors(self.space.check(np.atleast_2d(X), "gains"))

    _CACHE_MAX = 200_000

    def monje_rows(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(J (n,), violations (n, m))`` of the rows of ``X``, memoised per row.

        The violation columns are the six of :data:`~pidgym.controllers.frequency.VIOLATION_NAMES`
        plus, with the option ``ms_max_db``, ``max(0, peak|S| - ms_max_db)`` (dB). The cache
        (keyed by the exact bytes of a row) makes the optimisers' re-sampling loops and the
        fitness after an ask-time check cost one frequency analysis per distinct row.
        """
        from pidgym.controllers.frequency import monje_evaluate

        X = np.atleast_2d(np.asarray(X, dtype=float))
        keys = [row.tobytes() for row in X]
        cache = self._cache
        new = [i for i, k in enumerate(keys) if k not in cache]
        if new:
            uniq = list(dict.fromkeys(keys[i] for i in new))
            first = {k: i for i, k in reversed(list(enumerate(keys)))}
            rows = X[[first[k] for k in uniq]]
            g = self.gains(rows)
            fr = monje_evaluate(g.kp, g.ti, g.td, g.tf, spec=self.spec)
            viol = fr.violations
            if self.ms_max_db is not None:
                extra = np.maximum(0.0, np.asarray(fr.peak_s_db, dtype=float) - self.ms_max_db)
                viol = np.column_stack([viol, np.where(np.isfinite(extra), extra, 1e3)])
            if len(cache) + len(uniq) > self._CACHE_MAX:
                cache.clear()
            for j, k in enumerate(uniq):
                cache[k] = (float(fr.flat_phase_j[j]), viol[j].copy())
        J = np.array([cache[k][0] for k in keys])
        V = np.stack([cache[k][1] for k in keys])
        return J, V

    def violations(self, X: np.ndarray) -> np.ndarray:
        """Monje violation vectors ``(n, m)`` of the rows of ``X`` (see :meth:`monje_rows`)."""
        return self.monje_rows(X)[1]

    def _simulate(self, X: np.ndarray, contexts: list, seeds: np.ndarray, frequency: bool):
        from pidgym.envs.delta_task import evaluate_delta

        return evaluate_delta(
            self.gains(X),
            contexts,
            np.asarray(seeds),
            self.cost_name,
            self.spec if frequency else None,
        )

    cost_name = "rms_joint_deg"

    def reference_gains(self) -> dict[str, np.ndarray]:
        """The paper's eq. 32 gains (Tf from eq. 23 when searched free: the printed 0.0041)."""
        from pidgym.commands.delta import PAPER_STANDARD as P

        x = [P["kp"], P["ti"], P["td"]] + ([P["tf"]] if self.tf_mode == "free" else [])
        return {"paper eq. 32": np.array(x, dtype=float)}

    def _heldout_contexts(self, n: int, randomize: bool) -> list:
        if not randomize:
            return [self.scenario] * n
        from pidgym.envs.delta_task import DeltaTask

        task = DeltaTask(scenario=self.scenario, tf=self.tf_mode, randomize=True, frequency=False)  # type: ignore[arg-type]
        rng = np.random.default_rng(np.random.SeedSequence(HELDOUT_ENTROPY, spawn_key=(1,)))
        return [task.draw_context(rng) for _ in range(n)]

    def _record_and_heldout(
        self, x: np.ndarray, n: int, record_seed: int, exclude: int | None, randomize: bool
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """One batched simulation: the evaluate record (row 0) and ``n`` held-out rows."""
        from pidgym.commands.delta import result_record

        x = np.asarray(x, dtype=float).reshape(1, -1)
        seeds = np.concatenate([[record_seed], heldout_noise_seeds(n, exclude=exclude)])
        contexts = [self.scenario] + self._heldout_contexts(n, randomize)
        X = np.repeat(x, n + 1, axis=0)
        batch = self._simulate(X, contexts, seeds, frequency=True)
        g = self.gains(x)
        from pidgym.controllers.pid import PIDGains

        g0 = PIDGains.parallel(float(g.kp[0]), float(g.ki[0]), float(g.kd[0]), float(g.tf[0]))
        rec = result_record(g0, self.scenario, int(record_seed), batch, 0)
        ho = _stats(batch.cost[1:])
        ho["kind"] = "noise seeds + random masses/payload" if randomize else "noise seeds"
        ho["scenario"] = self.scenario_name
        ho["noise_seeds"] = seeds[1:].tolist()
        ho["diverged"] = int(batch.diverged[1:].sum())
        if n:
            rms = batch.metrics["rms_joint_deg"][1:]
            ho["rms_joint_deg_median"] = (
                np.nanmedian(rms, axis=0).tolist() if np.isfinite(rms).any() else None
            )
            cart = batch.metrics["rms_cartesian_mm"][1:]
            ho["rms_cartesian_mm_median"] = (
                np.nanmedian(cart, axis=0).tolist() if np.isfinite(cart).any() else None
            )
        return rec, ho


class DeltaMonjeProblem(_DeltaBase):
    """``delta-monje``: the paper's frequency-domain problem (module docstring).

    Parameters
    ----------
    constraints : {"resample", "deb"}
        Constraint handling (module docstring).
    max_resample : int
        Re-draws of an infeasible proposal in ``"resample"`` mode (notes §5.5: N_try = 50).
    tf : {"eq23", "free"}
        Tf from eq. 23 (D = 3, the paper) or searched (D = 4).
    measure : {"linear", "log"}
        J over ω (as printed) or over log10 ω (:class:`MonjeSpec`).
    scenario : str
        Delta scenario of the held-out simulation (``robust``: the paper's Table VI case).
    waypoints : path, array or None
        Path of the held-out simulation (default Table III).
    ms_max_db : float or None
        Beyond the paper: also require the peak sensitivity ``max|S(jω)| <= ms_max_db`` dB (a
        seventh violation column). The paper's specs (25)-(28) admit conditionally stable
        designs with strong integral action (lower gain margin ≈ -0.3 dB, peak |S| ≈ 30 dB)
        whose J is lower than the ridge optimum's and which diverge in simulation; 6 dB
        excludes them. ``None`` (default) is the paper's problem.
    """

    name = "delta-monje"
    cost_label = "flat-phase cost J (eq. 24, rad²·rad/s)"
    heldout_label = "robust-scenario tracking cost (mean RMS joint error, deg)"

    def __init__(
        self,
        *,
        constraints: str = "resample",
        max_resample: int = 50,
        tf: str = "eq23",
        measure: str = "linear",
        scenario: str = "robust",
        waypoints: Any = None,
        ms_max_db: float | None = None,
    ) -> None:
        super().__init__(
            scenario=scenario, tf=tf, measure=measure, waypoints=waypoints, ms_max_db=ms_max_db
        )
        if constraints not in ("resample", "deb"):
            raise ConfigError(
                f"delta-monje: constraints must be 'resample' or 'deb', got {constraints!r}"
            )
        self.mode = constraints
        self.options.update(constraints=constraints, max_resample=int(max_resample))
        if constraints == "resample":
            self.constraint = self.violations
            self.optimizer_defaults = {"max_resample": int(max_resample)}
        if measure == "log":
            self.cost_label = "flat-phase cost J over log10 ω (rad²·dec)"

    def make_fitness(self, noise_seed: int) -> Fitness:
        mode = self.mode

        def fitness(X: np.ndarray):
            J, V = self.monje_rows(X)
            if mode == "deb":
                return J, V
            return J

        return fitness

    def heldout(self, x: np.ndarray, n: int, noise_seed: int) -> dict[str, Any]:
        return self._record_and_heldout(x, n, 0, 0, False)[1]

    def evaluate_record(self, x: np.ndarray, noise_seed: int) -> dict[str, Any]:
        return self._record_and_heldout(x, 0, 0, 0, False)[0]

    def record_and_heldout(self, x: np.ndarray, n: int, noise_seed: int):
        """``(evaluate_record, heldout)`` from one batched simulation (seed 0 for the record,
        as ``pidgym evaluate delta`` uses by default)."""
        return self._record_and_heldout(x, n, 0, 0, False)


class DeltaTrackingProblem(_DeltaBase):
    """``delta-tracking``: tune by simulation (module docstring).

    Parameters
    ----------
    scenario : str
        Delta scenario preset (``robust`` by default).
    cost : str
        Episode cost (:data:`pidgym.envs.delta_task.COSTS`).
    constraints : {"none", "resample", "deb"}
        Frequency specifications as constraints (module docstring).
    max_resample : int
        Re-draws in ``"resample"`` mode.
    tf, measure, waypoints
        As for :class:`DeltaMonjeProblem`.
    noise_seed : int or None
        Fixed tuning noise seed for every run (``None``: derived from the run's seed).
    heldout_randomize : bool
        Held-out draws also randomise payload and plant masses.
    ms_max_db : float or None
        Peak-sensitivity constraint, as for :class:`DeltaMonjeProblem` (only with
        ``constraints != "none"``).
    """

    name = "delta-tracking"
    uses_noise = True

    def __init__(
        self,
        *,
        scenario: str = "robust",
        cost: str = "rms_joint_deg",
        constraints: str = "none",
        max_resample: int = 50,
        tf: str = "eq23",
        measure: str = "linear",
        waypoints: Any = None,
        noise_seed: int | None = None,
        heldout_randomize: bool = False,
        ms_max_db: float | None = None,
    ) -> None:
        from pidgym.envs.delta_task import COSTS

        super().__init__(
            scenario=scenario, tf=tf, measure=measure, waypoints=waypoints, ms_max_db=ms_max_db
        )
        if cost not in COSTS:
            raise ConfigError(f"delta-tracking: unknown cost {cost!r}; valid: {list(COSTS)}")
        if constraints not in ("none", "resample", "deb"):
            raise ConfigError(
                "delta-tracking: constraints must be 'none', 'resample' or 'deb', "
                f"got {constraints!r}"
            )
        self.cost_name = cost
        self.mode = constraints
        self.fixed_noise_seed = None if noise_seed is None else int(noise_seed)
        self.heldout_randomize = bool(heldout_randomize)
        self.options.update(
            cost=cost,
            constraints=constraints,
            max_resample=int(max_resample),
            noise_seed=self.fixed_noise_seed,
            heldout_randomize=self.heldout_randomize,
        )
        unit = "mm" if cost == "rms_cartesian_mm" else ("deg²·s" if cost == "ise_joint" else "deg")
        self.cost_label = f"{scenario} tracking cost ({cost}, {unit})"
        self.heldout_label = f"{self.cost_label} on unseen noise seeds"
        if constraints == "resample":
            self.constraint = self.violations
            self.optimizer_defaults = {"max_resample": int(max_resample)}

    def tuning_noise_seed(self, derived: int) -> int:
        return derived if self.fixed_noise_seed is None else self.fixed_noise_seed

    def make_fitness(self, noise_seed: int) -> Fitness:
        from pidgym.envs.delta_task import DIVERGED_COST

        seed = self.tuning_noise_seed(noise_seed)
        mode = self.mode

        def fitness(X: np.ndarray):
            X = np.atleast_2d(np.asarray(X, dtype=float))
            n = X.shape[0]
            f = np.full(n, 2.0 * DIVERGED_COST)
            viol = None
            ok = np.ones(n, dtype=bool)
            if mode != "none":
                viol = self.violations(X)  # constraints first: infeasible rows are not simulated
                ok = ~(viol > 0).any(axis=1)
            idx = np.flatnonzero(ok)
            if idx.size:
                f[idx] = self._simulate(
                    X[idx], [self.scenario] * idx.size, np.full(idx.size, seed), False
                ).cost
            if mode == "deb":
                return f, viol
            return f

        return fitness

    def record_and_heldout(self, x: np.ndarray, n: int, noise_seed: int):
        seed = self.tuning_noise_seed(noise_seed)
        return self._record_and_heldout(x, n, seed, seed, self.heldout_randomize)

    def heldout(self, x: np.ndarray, n: int, noise_seed: int) -> dict[str, Any]:
        return self.record_and_heldout(x, n, noise_seed)[1]

    def evaluate_record(self, x: np.ndarray, noise_seed: int) -> dict[str, Any]:
        return self.record_and_heldout(x, 0, noise_seed)[0]


# =============================================================================== exoskeleton
class ExoFitnessProblem(TuningProblem):
    """``exo-fitness``: eq. 33 of the exoskeleton (module docstring).

    Parameters
    ----------
    preset : {"default", "paper"}
    test : {"step", "sinusoid", "both"}
    shared_gains : bool
        One (kp, ki, kd) triple for both joints (D = 3) instead of six gains.
    heldout_randomize : bool
        Held-out scenarios drawn from :class:`ExoRandomization` (default); ``False`` re-scores
        on the nominal test only (deterministic: the model has no noise).
    """

    name = "exo-fitness"
    plant = "exo"
    cost_label = "eq. 33 fitness (mean squared q_M - q_H, rad²)"
    heldout_label = "eq. 33 on randomised scenarios (rad²)"

    def __init__(
        self,
        *,
        preset: str = "default",
        test: str = "step",
        shared_gains: bool = False,
        heldout_randomize: bool = True,
        scenario: str | None = None,
    ) -> None:
        super().__init__()
        from pidgym.envs.exo_scenarios import ExoTask

        if scenario is not None:  # a campaign "scenario" selects the preset
            preset = scenario
        if test not in ("step", "sinusoid", "both"):
            raise ConfigError(
                f"exo-fitness: test must be 'step', 'sinusoid' or 'both', got {test!r}"
            )
        self.preset_name = str(preset)
        self.test = test
        task_test = "mixed" if test == "both" else test
        self.task = ExoTask(preset=preset, test=task_test, shared_gains=bool(shared_gains))
        self.heldout_task = ExoTask(
            preset=preset, test=task_test, shared_gains=bool(shared_gains), randomize=True
        )
        self.space = self.task.space
        self.heldout_randomize = bool(heldout_randomize)
        self.options = {
            "preset": self.preset_name,
            "test": test,
            "shared_gains": bool(shared_gains),
            "heldout_randomize": self.heldout_randomize,
        }
        tests = ("step", "sinusoid") if test == "both" else (test,)
        self.contexts = [self.task.nominal_context(t) for t in tests]
        which = "step + sinusoid" if test == "both" else test
        self.cost_label = f"eq. 33 fitness, {which}, {preset} preset (rad²)"

    def reference_gains(self) -> dict[str, np.ndarray]:
        """The paper's Ziegler-Nichols gains (reconstruction §3)."""
        from pidgym.envs.exo_scenarios import paper_zn_gains

        return {"paper Z-N": paper_zn_gains(shared=bool(self.options["shared_gains"]))}

    def _costs(self, X: np.ndarray, contexts: list) -> np.ndarray:
        return self.task.evaluate(X, contexts).cost

    def make_fitness(self, noise_seed: int) -> Fitness:
        ctxs = self.contexts

        def fitness(X: np.ndarray) -> np.ndarray:
            X = np.atleast_2d(self.space.check(X, "gains"))
            n = X.shape[0]
            rows = np.concatenate([X] * len(ctxs), axis=0)
            contexts = [c for c in ctxs for _ in range(n)]
            return self._costs(rows, contexts).reshape(len(ctxs), n).mean(axis=0)

        return fitness

    def heldout(self, x: np.ndarray, n: int, noise_seed: int) -> dict[str, Any]:
        x = np.asarray(x, dtype=float).reshape(1, -1)
        if self.heldout_randomize:
            rng = np.random.default_rng(np.random.SeedSequence(HELDOUT_ENTROPY, spawn_key=(2,)))
            contexts = [self.heldout_task.draw_context(rng) for _ in range(n)]
        else:
            contexts = [self.contexts[i % len(self.contexts)] for i in range(n)]
        if n == 0:
            return _stats(np.array([]))
        batch = self.task.evaluate(np.repeat(x, n, axis=0), contexts)
        ho = _stats(batch.cost)
        ho["kind"] = "randomised scenarios" if self.heldout_randomize else "nominal tests"
        ho["diverged"] = int(batch.diverged.sum())
        return ho

    def evaluate_record(self, x: np.ndarray, noise_seed: int) -> dict[str, Any]:
        from pidgym.envs.exo_scenarios import METRIC_KEYS

        x = np.asarray(x, dtype=float).reshape(1, -1)
        records = []
        for ctx in self.contexts:
            batch = self.task.evaluate(x, [ctx])
            info = batch.info(0)
            metrics: dict[str, Any] = {}
            for k in METRIC_KEYS:
                v = info.get(k)
                metrics[k] = None if v is None else np.asarray(v, dtype=float).tolist()
                if f"{k}_reason" in info:
                    metrics[f"{k}_reason"] = info[f"{k}_reason"]
            records.append(
                {
                    "gains": dict(zip(self.space.names, x[0].tolist(), strict=True)),
                    "preset": self.preset_name,
                    "test": ctx.test,
                    "seed": 0,
                    "cost": float(batch.cost[0]),
                    "diverged": bool(batch.diverged[0]),
                    "metrics": metrics,
                }
            )
        if len(records) == 1:
            return records[0]
        return {
            "gains": records[0]["gains"],
            "preset": self.preset_name,
            "test": "both",
            "cost": float(np.mean([r["cost"] for r in records])),
            "diverged": any(r["diverged"] for r in records),
            "tests": records,
        }


# =============================================================================== registry
@dataclass(frozen=True)
class ProblemInfo:
    """A registered problem: factory, plant and a one-line description."""

    name: str
    factory: Callable[..., TuningProblem]
    plant: str
    description: str
    defaults: Mapping[str, Any]


_PROBLEMS: dict[str, ProblemInfo] = {}


def register_problem(
    name: str,
    factory: Callable[..., TuningProblem],
    *,
    plant: str,
    description: str,
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Register a problem factory under ``name`` (``defaults`` are fixed keyword options)."""
    key = name.lower()
    if key in _PROBLEMS and _PROBLEMS[key].factory is not factory:
        raise ConfigError(f"a tuning problem named {key!r} is already registered")
    _PROBLEMS[key] = ProblemInfo(key, factory, plant, description, dict(defaults or {}))


def available_problems() -> list[str]:
    """Names of the registered problems (sorted)."""
    return sorted(_PROBLEMS)


def problem_info(name: str) -> ProblemInfo:
    """The registry entry of ``name`` (clear error for an unknown name)."""
    try:
        return _PROBLEMS[name.lower()]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name.lower(), list(_PROBLEMS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownNameError(
            f"unknown tuning problem {name!r}{hint}; valid: {available_problems()}"
        ) from None


def make_problem(name: str, **options: Any) -> TuningProblem:
    """Build a registered problem with ``options`` (unknown options are errors)."""
    info = problem_info(name)
    kwargs = {**info.defaults, **options}
    try:
        problem = info.factory(**kwargs)
    except TypeError:
        import inspect

        params = [
            p for p in inspect.signature(info.factory).parameters if p not in ("self", "kwargs")
        ]
        unknown = sorted(set(kwargs) - set(params))
        if unknown:
            raise ConfigError(
                f"unknown option(s) {unknown} for tuning problem {info.name!r}; valid: {params}"
            ) from None
        raise
    except ImportError as exc:
        raise ConfigError(f"tuning problem {info.name!r} is not available: {exc}") from exc
    problem.name = info.name
    return problem


def problem_accepts(name: str, option: str) -> bool:
    """Whether the factory of problem ``name`` takes the keyword ``option``."""
    import inspect

    return option in inspect.signature(problem_info(name).factory).parameters


register_problem(
    "delta-monje",
    DeltaMonjeProblem,
    plant="delta",
    description="Delta paper eq. 29: min flat-phase J over (Kp, Ti, Td), Tf eq. 23, Monje specs",
)
register_problem(
    "delta-tracking",
    DeltaTrackingProblem,
    plant="delta",
    description="Delta: min simulated tracking cost (robust scenario), frequency specs optional",
)
register_problem(
    "exo-fitness",
    ExoFitnessProblem,
    plant="exo",
    description="exoskeleton eq. 33 on the step test, 6 gains, default preset",
)
register_problem(
    "exo-fitness-both",
    ExoFitnessProblem,
    plant="exo",
    description="exoskeleton eq. 33, mean of the step and sinusoid tests, default preset",
    defaults={"test": "both"},
)
register_problem(
    "exo-fitness-paper",
    ExoFitnessProblem,
    plant="exo",
    description="exoskeleton eq. 33 on the step test, the reconstruction's paper preset",
    defaults={"preset": "paper"},
)


def record_and_heldout(problem: TuningProblem, x: np.ndarray, n: int, noise_seed: int):
    """``(evaluate_record, heldout)`` for the gains ``x`` (one batched call when possible)."""
    if hasattr(problem, "record_and_heldout"):
        return problem.record_and_heldout(x, n, noise_seed)  # type: ignore[attr-defined]
    return problem.evaluate_record(x, noise_seed), problem.heldout(x, n, noise_seed)


def finite_or_none(v: float) -> float | None:
    """``v`` if finite, else ``None`` (for JSON)."""
    return v if math.isfinite(v) else None
