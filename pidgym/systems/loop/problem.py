"""A user's own loop as a Problem: any LTI plant (transfer function, state space, dead time)
under a PI/PID or any controller structure (FOPID, ADRC, 2-DOF PID, plug-ins), or a nonlinear
ODE under a PI/PID, with frequency-domain constraints (docs/loops.md).

Built from a :class:`~pidgym.systems.loop.spec.LoopSpec` — a loop spec TOML file
(``spec="my_loop.toml"``; ``pidgym evaluate/tune/campaign`` take the path in place of a
problem name) or :func:`loop_problem` from a python-control system in one call. Without a
spec the problem is the Åström–Hägglund benchmark ``1/(s+1)^4`` under PI, load-step IAE,
``Ms <= 1.4`` (registered as ``loop``; ``LoopPID-v0`` is its env).

Objective: the spec's (IAE/ISE/ITAE of the load and/or setpoint responses); constraints: the
spec's (Ms, Mt, gain and phase margins, crossover band, noise gain, overshoot, settling time)
plus closed-loop stability, handled by Deb's feasibility rules by default
(``constraints="deb"``). A diverged or unstable row costs
:data:`~pidgym.systems.loop.evaluate.PENALTY`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.analysis.lti import LTIPlant
from pidgym.options import Option, OptionSet
from pidgym.problems.base import CONSTRAINT_OPTIONS, GOAL_OPTIONS, Problem
from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.loop.evaluate import PENALTY, evaluate_loop, sampled_figures, space
from pidgym.systems.loop.goals import LOOP_GOAL_NAMES, loop_goal_values, loop_model_set
from pidgym.systems.loop.spec import LoopSpec, load_loop_spec, loop_from_tf

FREQUENCY_KEYS = (
    "phase_margin_deg",
    "crossover_rad_s",
    "gain_margin_db",
    "gm_upper_db",
    "gm_lower_db",
    "ms",
    "mt",
    "noise_gain",
    "disk_margin",
    "spectral_radius",
)
"""Frequency figures of the record (Delta key names where they mean the same)."""

METRIC_KEYS = ("iae", "ise", "itae", "overshoot_pct", "settling_time_s", "peak_u", "rms_u", "tv_u")


def default_spec() -> LoopSpec:
    """``1/(s+1)^4`` under PI at 10 ms, unit load step, 40 s, load IAE, ``Ms <= 1.4``."""
    import control

    plant = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
    return loop_from_tf(plant, structure="pi", period=0.01, horizon=40.0, ms_max=1.4)


LOOP_OPTIONS = OptionSet(
    [
        Option(
            "spec",
            str,
            None,
            "loop spec TOML file (or a LoopSpec); default: 1/(s+1)^4, PI, Ms <= 1.4",
            none_ok=True,
            accept=(LoopSpec, Path),
        ),
        CONSTRAINT_OPTIONS[0].__class__(
            **{**vars(CONSTRAINT_OPTIONS[0]), "default": "deb"}  # loops always have stability
        ),
        CONSTRAINT_OPTIONS[1],
        *GOAL_OPTIONS,
    ]
)


class LoopProblem(Problem):
    """A user loop (module docstring)."""

    OPTIONS = LOOP_OPTIONS
    RANDOMIZED_OPTIONS: Mapping[str, Any] = {}
    family = "loop"
    heldout_key = 3
    divergence_penalty = PENALTY
    skip_infeasible = False
    GOAL_NAMES = LOOP_GOAL_NAMES

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        spec = self.options["spec"]
        if spec is None:
            self.spec = default_spec()
        elif isinstance(spec, LoopSpec):
            self.spec = spec
            self.options["spec"] = "<LoopSpec>"
        else:
            self.spec = load_loop_spec(spec)
            self.options["spec"] = str(spec)
        self.model_set = loop_model_set(self.options["model_set"])
        if self.model_set is not None:
            self.options["model_set"] = self.model_set.to_config()
        self._use_spec()

    def _use_spec(self) -> None:
        """Search space, observation space and labels of :attr:`spec`."""
        self.space = space(self.spec)
        self.observation_space = gym.spaces.Box(-1e6, 1e6, shape=(3,), dtype=np.float32)
        s = self.spec
        self.uses_noise = s.noise > 0
        what = {"load-step": "load", "setpoint-step": "setpoint", "both": "load + setpoint"}
        self.cost_label = f"{s.objective.upper()} of the {what[s.test]} response"
        self.cost_unit = {"iae": "·s", "ise": "²·s", "itae": "·s²"}[s.objective]
        self.heldout_label = self.cost_label + (" on unseen noise seeds" if self.uses_noise else "")

    # ---------------------------------------------------------------- contexts
    def default_context(self) -> Any:
        """The spec's plant (the LTI plant, or the nonlinear model)."""
        return self.spec.plant

    def draw_context(self, rng: np.random.Generator, options: Mapping[str, Any] | None = None):
        """The spec's plant (a user loop has no scenario distribution)."""
        return self.spec.plant

    def observe(self, context: Any) -> np.ndarray:
        """``[|P(j·1e-3)|, dead time (s), control period (s)]`` of the plant, float32."""
        if context is None:
            return np.array([0.0, 0.0, self.spec.controller.period], dtype=np.float32)
        k = float(np.abs(context.frequency_response(np.array([1e-3]))[0]))
        obs = np.array([k, context.delay, self.spec.controller.period], dtype=np.float32)
        return np.clip(np.nan_to_num(obs), self.observation_space.low, self.observation_space.high)

    # ---------------------------------------------------------------- evaluation
    def _run(self, X: np.ndarray, contexts, noise_seeds, full: bool, record: bool = False):
        plants = None
        if contexts is not None and any(c is not self.spec.plant for c in contexts):
            plants = list(contexts)
        seeds = None if self.spec.noise == 0 else np.asarray(noise_seeds)
        return evaluate_loop(self.spec, X, seeds, plants=plants, full=full, record=record)

    def evaluate(
        self, X: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """Every test of the spec and the frequency figures, for every row."""
        x = self.check_gains(X)
        r = self._run(x, contexts, noise_seeds, full=True)
        metrics = {
            k: np.asarray(v, dtype=float)
            for k, v in r["metrics"].items()
            if np.ndim(v) == 1 and k not in ("diverged", "stable")
        }
        reasons = []
        for i in range(x.shape[0]):
            why = r["reasons"][i]
            reasons.append(
                {k: why for k, v in metrics.items() if not np.isfinite(v[i])} if why else {}
            )
        return EpisodeBatch(
            cost=r["cost"],
            diverged=np.asarray(r["metrics"]["diverged"], dtype=bool),
            metrics=metrics,
            reasons=reasons,
            extra={
                "violation_names": r["violation_names"],
                "stable": np.asarray(r["metrics"]["stable"], dtype=bool),
                "contexts": list(contexts),
            },
            violations=r["violations"],
        )

    def violations(self, X: np.ndarray) -> np.ndarray:
        """Stability and the spec's constraints ``(n, k)`` (fast path: only what they need)."""
        return self._run(self.check_gains(X), None, self._seeds(X), full=False)["violations"]

    def _seeds(self, X: np.ndarray, seed: int = 0) -> np.ndarray:
        return np.full(np.atleast_2d(X).shape[0], int(seed))

    def goal_values(self, X: np.ndarray, names, noise_seed: int) -> dict[str, np.ndarray]:
        """Goals ``name -> (n, k)`` over the model set (:mod:`pidgym.systems.loop.goals`)."""
        seeds = self._seeds(X, noise_seed) if self.spec.noise > 0 else None
        return loop_goal_values(self.spec, self.check_gains(X), names, self.model_set, seeds)

    def evaluate_objective(
        self, X: np.ndarray, contexts: Sequence[Any], noise_seeds: Sequence[int] | np.ndarray
    ) -> EpisodeBatch:
        """The optimisers' fast path: cost and violations as :meth:`evaluate` gives them, with
        only the frequency figures the constraints need (no metrics)."""
        x = self.check_gains(X)
        r = self._run(x, contexts, noise_seeds, full=False)
        return EpisodeBatch(
            cost=r["cost"],
            diverged=np.asarray(r["metrics"]["diverged"], dtype=bool),
            extra={"violation_names": r["violation_names"], "contexts": list(contexts)},
            violations=r["violations"],
        )

    # ---------------------------------------------------------------- records
    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        """Gains, cost, frequency figures (Delta key names), the loop's metrics, violations.

        ``frequency`` holds the figures of the analysed loop (continuous with the structure's
        exact ``C(jω)`` unless the spec says ``sampled``), ``frequency_sampled`` those of the
        sampled-data loop with the discrete realisation that is simulated."""

        def val(key: str) -> Any:
            v = batch.metrics.get(key)
            return None if v is None or not np.isfinite(v[i]) else float(v[i])

        names = batch.extra["violation_names"]
        viol = batch.violations[i]
        freq = {k: val(k) for k in FREQUENCY_KEYS}
        freq["stable"] = bool(batch.extra["stable"][i])
        ctx = batch.extra["contexts"][i] if i < len(batch.extra["contexts"]) else None
        sam = sampled_figures(
            self.spec, np.atleast_2d(X)[i : i + 1], ctx if isinstance(ctx, LTIPlant) else None
        )
        freq_s = {k: _finite(sam[k][0]) if k in sam else None for k in FREQUENCY_KEYS}
        freq_s["stable"] = bool(sam["stable"][0])
        metrics = {k: val(k) for k in (*METRIC_KEYS, "ms", "mt")}
        for k in batch.metrics:
            if k.startswith(("load_", "setpoint_")):
                metrics[k] = val(k)
        for k, why in batch.reasons[i].items():
            if k in metrics and metrics[k] is None:
                metrics[f"{k}_reason"] = why
        return {
            "gains": self.gains_dict(np.atleast_2d(X)[i]),
            "seed": int(seed),
            "cost": float(batch.cost[i]),
            "diverged": bool(batch.diverged[i]),
            "feasible": bool(np.all(viol <= 0)),
            "violations": {n: float(v) for n, v in zip(names, viol, strict=True)},
            "controller": self.controller_record(),
            "frequency": freq,
            "frequency_sampled": freq_s,
            "metrics": metrics,
        }

    def controller_record(self) -> dict[str, Any]:
        """What rebuilds the simulated controller from a record's gains (``pidgym export``):
        ``structure``, ``period`` (s), ``u_min``/``u_max`` (None for no limit), and the
        structure's ``options`` (its public attributes) or the PI/PID's ``form``,
        ``filter``, ``tf`` (None: a gain column), ``b``, ``c``."""
        c = self.spec.controller
        out: dict[str, Any] = {"structure": self.spec.structure_name, "period": c.period}
        out.update({k: (None if np.isinf(v) else float(v))
                    for k, v in (("u_min", c.u_min), ("u_max", c.u_max))})  # fmt: skip
        if self.spec.structure is None:
            out.update(form=c.form, filter=c.filter, tf=c.tf, b=c.b, c=c.c)
        else:
            st = self.spec.structure
            out["options"] = {k: v for k, v in vars(st).items() if not k.startswith("_")}
        return out

    def record_summary(self, record: Mapping[str, Any]) -> list[tuple[str, Any]]:
        if not record:
            return []
        m, f = record.get("metrics") or {}, record.get("frequency") or {}
        return [
            ("cost", record.get("cost")),
            ("Ms", m.get("ms")),
            ("Mt", m.get("mt")),
            ("PM (deg)", f.get("phase_margin_deg")),
            ("GM (dB)", f.get("gain_margin_db")),
            ("ω_c (rad/s)", f.get("crossover_rad_s")),
            ("feasible", record.get("feasible")),
        ]

    def figures(
        self, gains: Mapping[str, np.ndarray], out_dir: Path, prefix: str = ""
    ) -> dict[str, Path]:
        """The test responses (output and control signal) of each gain set."""
        from pidgym.systems.loop.plots import plot_loop_responses

        labels = list(gains)
        X = np.stack([np.asarray(gains[k], dtype=float) for k in labels])
        r = self._run(X, None, self._seeds(X), full=False, record=True)
        return {
            name: plot_loop_responses(
                s, labels, f"{name} response", Path(out_dir) / f"{prefix}{name}_response.png"
            )
            for name, s in r["series"].items()
        }


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def loop_problem(plant: Any, **kwargs: Any) -> LoopProblem:
    """A :class:`LoopProblem` from a python-control plant in one call: keywords of
    :func:`~pidgym.systems.loop.spec.loop_from_tf` (``structure="pi", delay=1.0,
    ms_max=1.4``; ``structure="fopid"``, ``"adrc"``, ``"pid2dof"`` or a plug-in with
    ``omega_c``, ``tf``, ``options``) and the problem's options (``goals``, ``objectives``,
    ``model_set``, …)."""
    problem_options = {k: kwargs.pop(k) for k in list(kwargs) if k in LOOP_OPTIONS}
    prob = LoopProblem.__new__(LoopProblem)
    prob.name = "loop"
    prob.__init__(spec=loop_from_tf(plant, **kwargs), **problem_options)
    return prob
