"""The exoskeleton's tuning problem: PID on the interaction torque (Liu et al., IJAM 2024).

Registered as ``exo`` / ``exo-fitness`` (eq. 33 on the step test, six gains, ``default``
preset), ``exo-fitness-both`` (mean of the step and sinusoid tests) and ``exo-fitness-paper``
(the reconstruction's ``paper`` preset); ``ExoPID-v0`` is this problem. Options: ``preset``,
``test`` (``step``, ``sinusoid``, ``both`` = the mean of the two tests' costs while tuning,
``mixed`` = one test drawn per env episode), ``shared_gains`` (one (kp, ki, kd) triple for both
joints), ``randomize`` (env episodes drawn from :class:`ExoRandomization`),
``heldout_randomize`` (held-out scores on randomised scenarios, default; otherwise the nominal
tests, deterministic: the model has no noise), ``controller`` (``pid``, the exoskeleton's
own PID, default; or any registered structure — ``fopid``, ``pid2dof``, ``adrc``, a plug-in —
per joint, :mod:`pidgym.systems.exo.structure`) with ``controller_options`` and
``control_period``, and the goal options of every problem
(``goals``, ``objectives``, ``model_set``, ``aggregate``, ``cvar_level``; the goals and model
sets of :mod:`pidgym.systems.exo.goals`, docs/goals.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.errors import ConfigError
from pidgym.optimizers.space import SearchSpace
from pidgym.options import Option, OptionSet
from pidgym.problems.base import GOAL_OPTIONS, Problem
from pidgym.problems.batch import EpisodeBatch
from pidgym.problems.model_sets import ModelSet
from pidgym.systems.exo.frequency_goals import frequency_goal_values
from pidgym.systems.exo.goals import (
    EXO_GOAL_NAMES,
    EXO_GOAL_UNITS,
    FREQUENCY_GOALS,
    STEP_GOALS,
    combine_tests,
    episode_goal_values,
    exo_model_set,
    model_contexts,
    series_for,
)
from pidgym.systems.exo.pid import GAIN_NAMES, check_gains
from pidgym.systems.exo.scenarios import (
    _OBS_HIGH,
    _OBS_LOW,
    DIVERGENCE_PENALTY,
    GAIN_LOWER,
    GAIN_UPPER,
    METRIC_KEYS,
    TESTS,
    ExoContext,
    ExoPreset,
    ExoRandomization,
    episode_batch,
    get_preset,
    paper_zn_gains,
)
from pidgym.systems.exo.simulate_contexts import params_for, simulate_contexts
from pidgym.systems.exo.structure import exo_structure

EXO_OPTIONS = OptionSet(
    [
        Option(
            "preset",
            str,
            "default",
            "model preset (or an ExoPreset)",
            choices=("paper", "default"),
            accept=(ExoPreset,),
        ),
        Option(
            "scenario",
            str,
            None,
            "campaign scenario = the preset",
            choices=("paper", "default"),
            none_ok=True,
        ),
        Option(
            "test",
            str,
            "step",
            "human test motion",
            choices=("step", "sinusoid", "both", "mixed"),
        ),
        Option("shared_gains", bool, False, "one (kp, ki, kd) triple for both joints"),
        Option("randomize", bool, False, "draw each env episode's scenario"),
        Option("heldout_randomize", bool, True, "held-out scores on randomised scenarios"),
        Option(
            "randomization",
            str,
            None,
            "randomisation ranges (an ExoRandomization)",
            none_ok=True,
            accept=(ExoRandomization,),
        ),
        Option(
            "controller",
            str,
            "pid",
            "controller structure per joint (pid, pid2dof, fopid, adrc, a plug-in)",
        ),
        Option(
            "controller_options",
            dict,
            None,
            "further options of the structure (e.g. order for fopid)",
            none_ok=True,
        ),
        Option(
            "control_period",
            float,
            None,
            "sampling period of a structure's law, s (default: the preset's, else dt)",
            none_ok=True,
        ),
        *GOAL_OPTIONS,
    ]
)


class ExoProblem(Problem):
    """The exoskeleton gain-tuning problem (module docstring)."""

    OPTIONS = EXO_OPTIONS
    RANDOMIZED_OPTIONS = {"randomize": True, "test": "mixed"}
    family = "exo"
    heldout_key = 2
    divergence_penalty = DIVERGENCE_PENALTY
    cost_unit = "rad²"
    heldout_label = "eq. 33 on randomised scenarios (rad²)"
    GOAL_NAMES = EXO_GOAL_NAMES
    GOAL_UNITS = EXO_GOAL_UNITS
    """Units of the goals whose library unit is the problem's own (``itae``, ``peak_u`` …)."""

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        o = self.options
        if o["scenario"] is not None:  # a campaign "scenario" selects the preset
            o["preset"] = o["scenario"]
        self.preset = get_preset(o["preset"])
        o["preset"] = self.preset.name
        self.test = o["test"]
        self.randomization = o["randomization"] or ExoRandomization()
        o["randomization"] = None if o["randomization"] is None else vars(self.randomization)
        self.structure = exo_structure(
            o["controller"],
            params=self.preset.params,
            q0=self.preset.q0,
            config=self.preset.controller,
            dt=self.preset.dt,
            options=o["controller_options"],
            control_period=o["control_period"],
            shared=bool(o["shared_gains"]),
        )
        self.controller = self.preset.controller
        if self.structure is not None:
            self.controller = self.structure.config
            self.space = self.structure.search_space()
        elif o["control_period"] is not None:
            raise ConfigError(
                "control_period applies to a controller structure; the exoskeleton's PID takes "
                "the preset's"
            )
        elif o["shared_gains"]:
            self.space = SearchSpace(GAIN_LOWER, GAIN_UPPER, names=("kp", "ki", "kd"), log=True)
        else:
            self.space = SearchSpace(
                np.tile(GAIN_LOWER, 2), np.tile(GAIN_UPPER, 2), names=GAIN_NAMES, log=True
            )
        self.observation_space = gym.spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)
        which = "step + sinusoid" if self.test == "both" else self.test
        self.cost_label = f"eq. 33 fitness, {which}, {self.preset.name} preset (rad²)"
        if not o["heldout_randomize"]:
            self.heldout_label = "eq. 33 on the nominal tests (rad²)"
        self.model_set = exo_model_set(o["model_set"])
        if isinstance(o["model_set"], ModelSet | Mapping):
            o["model_set"] = self.model_set.to_config()
        step_only = [g.text for g in self.goals + self.objectives if g.name in STEP_GOALS]
        if step_only and all(c.test != "step" for c in self.tuning_contexts()):
            raise ConfigError(
                f"goal(s) {step_only} need a step test; use test='step' or 'both' "
                f"(got test={self.test!r})"
            )

    # ---------------------------------------------------------------- contexts
    def nominal_context(self, test: str | None = None) -> ExoContext:
        """The preset's nominal step or sinusoid test."""
        p = self.preset
        t = test or (self.test if self.test in TESTS else "step")
        if t == "sinusoid":
            return ExoContext(
                "sinusoid", p.q0, p.sin_amplitude, 0.0, p.sin_frequency, 0.0, p.params.kf
            )
        return ExoContext("step", p.q0, p.step_amplitude, p.step_duration, 0.5, 0.0, p.params.kf)

    def default_context(self) -> ExoContext:
        """The nominal test (the step for ``"both"``/``"mixed"``)."""
        return self.nominal_context()

    def tuning_contexts(self) -> list[ExoContext]:
        """The nominal test, or both nominal tests for ``test="both"``."""
        if self.test == "both":
            return [self.nominal_context(t) for t in TESTS]
        return [self.nominal_context()]

    def draw_context(
        self, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> ExoContext:
        """Draw one episode's scenario.

        ``options`` may hold ``{"context": ExoContext}`` (used as is) or ``{"test": name}``.
        """
        opts = dict(options or {})
        if "context" in opts:
            ctx = opts["context"]
            if not isinstance(ctx, ExoContext):
                raise ConfigError(
                    f"options['context'] must be an ExoContext, got {type(ctx).__name__}"
                )
            return ctx
        unknown = sorted(set(opts) - {"test"})
        if unknown:
            raise ConfigError(f"unknown reset option(s) {unknown}; valid: ['context', 'test']")
        test = opts.get("test", self.test)
        return self._draw(rng, test, self.options["randomize"])

    def _draw(self, rng: np.random.Generator, test: str, randomize: bool) -> ExoContext:
        if test in ("mixed", "both"):
            test = TESTS[int(rng.integers(0, len(TESTS)))]
        if test not in TESTS:
            raise ConfigError(f"unknown test {test!r}; valid: {list(TESTS)}")
        nominal = self.nominal_context(test)
        if not randomize:
            return nominal
        r = self.randomization
        q0 = rng.uniform(r.q0_low, r.q0_high)
        amp = rng.uniform(*r.amplitude, size=2) * rng.choice([-1.0, 1.0], size=2)
        duration = float(rng.uniform(*r.duration)) if nominal.duration > 0.0 else 0.0
        freq = float(rng.uniform(*r.frequency))
        return ExoContext(
            test=test,
            q0=(float(q0[0]), float(q0[1])),
            amplitude=(float(amp[0]), float(amp[1])),
            duration=duration if test == "step" else 0.0,
            frequency=freq if test == "sinusoid" else nominal.frequency,
            payload_kg=float(rng.uniform(*r.payload_kg)),
            kf=float(rng.uniform(*r.kf)),
        )

    def heldout_contexts(self, n: int) -> list[ExoContext]:
        """Randomised scenarios (``heldout_randomize``) or the tuning contexts cycled."""
        if not self.options["heldout_randomize"]:
            return super().heldout_contexts(n)
        rng = self.heldout_context_rng()
        test = "mixed" if self.test == "both" else self.test
        return [self._draw(rng, test, True) for _ in range(int(n))]

    def observe(self, context: ExoContext) -> np.ndarray:
        """float32 description of ``context`` (``OBS_NAMES`` of the scenarios module)."""
        c = context
        obs = np.array(
            [
                c.test == "step",
                c.test == "sinusoid",
                c.q0[0],
                c.q0[1],
                c.amplitude[0],
                c.amplitude[1],
                c.duration,
                c.frequency,
                c.payload_kg,
                c.kf / 1000.0,
            ],
            dtype=np.float32,
        )
        return np.clip(obs, _OBS_LOW, _OBS_HIGH)

    # ---------------------------------------------------------------- evaluation
    def simulate(self, gains: Any, contexts: Sequence[ExoContext], series: str | None = None):
        """The raw simulation result of ``gains`` on ``contexts`` (``series``: which time
        series to record, see :func:`~pidgym.systems.exo.simulate_contexts.simulate_contexts`);
        with a controller structure, ``gains`` are its parameter rows (:attr:`space`)."""
        if self.structure is None:
            return simulate_contexts(self.preset, check_gains(gains), contexts, series=series)
        law = self.structure.discretize(self.check_gains(gains))
        return simulate_contexts(
            self.preset, None, contexts, series=series, controller=self.controller, law=law
        )

    def evaluate(
        self,
        X: np.ndarray,
        contexts: Sequence[ExoContext],
        noise_seeds: Sequence[int] | np.ndarray | None = None,
    ) -> EpisodeBatch:
        """Simulate and score ``n`` episodes (``noise_seeds`` is unused: the model has no noise)."""
        g = self.check_gains(X)
        if len(contexts) != g.shape[0]:
            raise ConfigError(f"got {len(contexts)} contexts for {g.shape[0]} gain rows")
        batch = episode_batch(self.simulate(g, contexts), contexts)
        batch.extra["contexts"] = list(contexts)
        return batch

    # ---------------------------------------------------------------- goals
    def goal_contexts(self) -> tuple[list[ExoContext], int]:
        """``(contexts (k·c,), c)``: every model of the model set (none: the nominal plant) on
        each of the ``c`` tuning tests, ordered (model, test)."""
        tests = self.tuning_contexts()
        if self.model_set is None:
            return tests, len(tests)
        models, names = self.model_set.draw(), self.model_set.names
        per_test = [model_contexts(c, models, names) for c in tests]
        return [per_test[j][i] for i in range(len(models)) for j in range(len(tests))], len(tests)

    def goal_values(
        self, X: np.ndarray, names: Sequence[str], noise_seed: int = 0
    ) -> dict[str, np.ndarray]:
        """Goals ``name -> (n, k)`` over the ``k`` models (docs/goals.md): population × models
        × tests in one batched
        :func:`~pidgym.systems.exo.simulate_contexts.simulate_contexts` call, the frequency
        goals in one :func:`~pidgym.systems.exo.goals.frequency_goal_values` call on every
        model's linearisation at its posture (``noise_seed`` is unused: the model
        has no noise)."""
        X = self.check_gains(X)
        n = X.shape[0]
        ctxs, c = self.goal_contexts()
        freq = [k for k in names if k in FREQUENCY_GOALS]
        names = [k for k in names if k not in FREQUENCY_GOALS]
        cols: dict[str, np.ndarray] = {}
        if freq:
            plants = [params_for(self.preset, ctx) for ctx in ctxs]
            q0 = np.array([ctx.q0 for ctx in ctxs], dtype=float)
            cols.update(frequency_goal_values(X, plants, q0, self.controller, freq, self.structure))
        if not names:
            return combine_tests(cols, c)
        rows = np.tile(X, (len(ctxs), 1))
        row_ctx = [ctx for ctx in ctxs for _ in range(n)]
        res = self.simulate(rows, row_ctx, series=series_for(names))
        batch = episode_batch(res, row_ctx)
        params = {id(ctx): params_for(self.preset, ctx) for ctx in ctxs}
        vals = episode_goal_values(res, batch, [params[id(ctx)] for ctx in row_ctx], names)
        cols.update({k: v.reshape(len(ctxs), n).T for k, v in vals.items()})
        return combine_tests(cols, c)

    # ---------------------------------------------------------------- records
    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        """The record of ``pidgym evaluate exo`` for row ``i``."""
        metrics: dict[str, Any] = {}
        for key in METRIC_KEYS:
            metrics[key] = [float(v) for v in batch.metrics[key][i]]  # NaN -> JSON null
            if key in batch.reasons[i]:
                metrics[f"{key}_reason"] = batch.reasons[i][key]
        t_div = float(batch.metrics["t_diverged_s"][i])
        structure = {}
        if self.structure is not None:
            structure = {"controller": self.structure.name, "control_period_s": self.structure.ts}
        return {
            "gains": self.gains_dict(np.atleast_2d(X)[i]),
            **structure,
            "preset": self.preset.name,
            "test": batch.extra["contexts"][i].test,
            "seed": int(seed),
            "cost": float(batch.cost[i]),
            "diverged": bool(batch.diverged[i]),
            "t_diverged_s": t_div if np.isfinite(t_div) else None,
            "t_diverged_s_reason": batch.reasons[i].get("t_diverged_s", ""),
            "metrics": metrics,
        }

    def record_contexts(self) -> list[ExoContext]:
        return self.tuning_contexts()

    def combine_records(self, records: list[dict[str, Any]]) -> dict[str, Any]:
        """The one test's record, or for ``test="both"`` the mean cost and both records."""
        if len(records) == 1:
            return records[0]
        return {
            "gains": records[0]["gains"],
            "preset": self.preset.name,
            "test": "both",
            "seed": records[0]["seed"],
            "cost": float(np.mean([r["cost"] for r in records])),
            "diverged": any(r["diverged"] for r in records),
            "tests": records,
        }

    def heldout_extras(self, batch: EpisodeBatch, noise_seeds: np.ndarray) -> dict[str, Any]:
        return {
            "kind": "randomised scenarios" if self.options["heldout_randomize"] else "nominal tests"
        }

    # ---------------------------------------------------------------- reports
    def reference_gains(self) -> dict[str, np.ndarray]:
        """The paper's Ziegler-Nichols gains (docs/exoskeleton.md); none for a structure."""
        if self.structure is not None:
            return {}
        return {"paper Z-N": paper_zn_gains(shared=bool(self.options["shared_gains"]))}

    def figures(
        self, gains: Mapping[str, np.ndarray], out_dir: Path, prefix: str = ""
    ) -> dict[str, Path]:
        """Step and sinusoid responses of both joints for each gain set."""
        from pidgym.systems.exo.plots import plot_best_responses

        labels = list(gains)
        X = np.stack([np.asarray(gains[k], dtype=float) for k in labels])
        figs = {}
        for test in TESTS:
            ctx = self.nominal_context(test)
            res = self.simulate(X, [ctx] * len(labels))
            figs[f"{test}_response"] = plot_best_responses(
                res,
                labels,
                f"Best gains, {test} test, {self.preset.name} preset",
                Path(out_dir) / f"{prefix}{test}_response.png",
            )
        return figs
