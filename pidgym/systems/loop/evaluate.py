"""One batched evaluation of a :class:`~pidgym.systems.loop.spec.LoopSpec` for a population.

:func:`evaluate_loop` simulates the spec's test(s) (:mod:`pidgym.systems.loop.simulate`) and
analyses the loop (:mod:`pidgym.analysis.loop_analysis`) for every row of ``X (n, dim)``;
:func:`space` gives the matching :class:`pidgym.optimizers.SearchSpace`.

**Cost** ``(n,)``: the objective (``iae``/``ise``/``itae`` of the load response, the setpoint
response, or ``w_load J_load + w_setpoint J_setpoint`` for ``both``). A row whose simulation
diverged or whose cost is not finite gets :data:`PENALTY` (finite, far above any real cost).

**Violations** ``(n, k)``, columns :func:`violation_names`, ``>= 0`` and 0 when met:

* ``stability``: 0 for a stable loop (spectral radius < 1, no divergence), else
  ``max(ρ − 1, 0) + 1e-3``;
* ``ms_max``, ``mt_max``, ``noise_gain_max``: ``max(0, value − limit)``;
* ``gm_min_db``: ``max(0, limit − gm_upper) + max(0, limit + gm_lower)`` (dB; both the
  upper and, for conditionally stable loops, the lower margin);
* ``pm_min_deg``: ``max(0, limit − PM)``; ``wc_min``: ``max(0, limit − ω_c)``;
  ``wc_max``: ``max(0, ω_c − limit)``; no gain crossover counts as the limit itself;
* ``overshoot_max`` (%), ``settling_max`` (s): of the setpoint response (settling: of the load
  response for a pure load test); not settled counts as ``horizon − limit`` (at least 1e-3).

Non-finite violations are replaced by :data:`BIG_VIOLATION`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from pidgym.analysis.loop_analysis import LoopAnalysis, analyze_loop, analyze_structure_loop
from pidgym.analysis.lti import DiscretePlant, LTIPlant, discretize, stack_discrete
from pidgym.controllers.loop_pid import loop_pid_discrete_controller, parallel_gains
from pidgym.controllers.structure_base import DiscreteController
from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers import SearchSpace
from pidgym.systems.loop.ode_plant import linearize
from pidgym.systems.loop.ode_simulate import simulate_ode_loop
from pidgym.systems.loop.simulate import noise_matrix, simulate_loop
from pidgym.systems.loop.spec import CONSTRAINTS, LoopSpec

PENALTY = 1e9
"""Cost of a diverged or non-finite row."""
BIG_VIOLATION = 1e6
"""Stand-in for a non-finite violation."""


def space(spec: LoopSpec) -> SearchSpace:
    """The search box of ``spec``: gain names, bounds and log flags in column order."""
    names = spec.gain_names
    lo = [spec.bounds[k][0] for k in names]
    hi = [spec.bounds[k][1] for k in names]
    return SearchSpace(lo, hi, names=names, log=[spec.log[k] for k in names])


def violation_names(spec: LoopSpec) -> tuple[str, ...]:
    """Column names of the violation matrix: ``stability`` then the spec's constraints."""
    return ("stability",) + tuple(k for k in CONSTRAINTS if k in spec.constraints)


def needed_figures(spec: LoopSpec) -> tuple[str, ...]:
    """Figure groups of :func:`~pidgym.analysis.loop_analysis.analyze_loop` the spec needs."""
    c = spec.constraints
    margins = any(k in c for k in ("gm_min_db", "pm_min_deg", "wc_min", "wc_max"))
    need = {"ms": "ms_max" in c, "mt": "mt_max" in c, "noise_gain": "noise_gain_max" in c,
            "margins": margins}  # fmt: skip
    return tuple(k for k, v in need.items() if v)


def loop_controller(spec: LoopSpec, X: Any) -> tuple[np.ndarray, DiscreteController]:
    """The checked parameter rows of ``X (n, dim)`` (columns ``spec.gain_names``) and the
    discrete realisation the loop runs: the PI/PID's parallel gains ``(n, 4)`` and
    :func:`~pidgym.controllers.loop_pid.loop_pid_discrete_controller`, or the structure's
    rows ``(n, k)`` and its ``discretize`` at the control period."""
    if spec.structure is None:
        G = parallel_gains(spec.controller, X)
        return G, loop_pid_discrete_controller(G, spec.controller)
    P = spec.structure.check(X)
    return P, spec.structure.discretize(P, spec.controller.period)


def analyze(
    spec: LoopSpec,
    plant: LTIPlant,
    rows: np.ndarray,
    controller: DiscreteController,
    *,
    sampled: bool,
    dplant: DiscretePlant | None = None,
    figures: Sequence[str] | None = None,
) -> LoopAnalysis:
    """The loop's frequency figures for the rows of :func:`loop_controller` on ``plant``:
    the PI/PID path of :func:`~pidgym.analysis.loop_analysis.analyze_loop`, or
    :func:`~pidgym.analysis.loop_analysis.analyze_structure_loop` (exact ``C(jω)``
    continuous, the simulated realisation sampled)."""
    if spec.structure is None:
        return analyze_loop(
            plant, rows, spec.controller, sampled=sampled, dplant=dplant, figures=figures
        )
    return analyze_structure_loop(
        plant, spec.structure, rows, spec.controller, sampled=sampled, dplant=dplant,
        figures=figures, controller=controller,
    )  # fmt: skip


FIGURE_FIELDS = (
    "ms",
    "mt",
    "noise_gain",
    "disk_margin",
    "gain_margin_db",
    "gm_upper_db",
    "gm_lower_db",
    "phase_margin_deg",
    "crossover_rad_s",
    "spectral_radius",
)
"""The :class:`~pidgym.analysis.loop_analysis.LoopAnalysis` fields a loop evaluation reports."""


def sampled_figures(spec: LoopSpec, X: Any, plant: LTIPlant | None = None) -> dict[str, Any]:
    """The figures of :data:`FIGURE_FIELDS` and ``stable`` of the sampled-data loop (the
    discrete realisation that is simulated, the ZOH plant with its dead time) for every row
    of ``X``, each ``(n,)``; ``plant`` defaults to the spec's (or its linearisation)."""
    if plant is None:
        plant = spec.plant if spec.model is None else linearize(spec.model)
    rows, dc = loop_controller(spec, X)
    a = analyze(spec, plant, rows, dc, sampled=True)
    out: dict[str, Any] = {f: getattr(a, f) for f in FIGURE_FIELDS}
    out["stable"] = a.stable
    return out


def _experiments(spec: LoopSpec) -> list[tuple[str, float, float, float]]:
    """(name, setpoint, load, weight) of every test run."""
    w_l, w_s = spec.weights
    a_l, a_s = spec.amplitudes
    if spec.test == "load-step":
        return [("load", 0.0, a_l, 1.0)]
    if spec.test == "setpoint-step":
        return [("setpoint", a_s, 0.0, 1.0)]
    return [("load", 0.0, a_l, w_l), ("setpoint", a_s, 0.0, w_s)]


def _groups(plants: Sequence[LTIPlant] | None, n: int) -> tuple[list[LTIPlant], np.ndarray]:
    if plants is None:
        return [], np.zeros(n, np.int64)
    if len(plants) != n:
        raise ShapeError(f"plants must have one LTIPlant per row ({n}), got {len(plants)}")
    uniq: list[LTIPlant] = []
    idx = np.empty(n, np.int64)
    seen: dict[int, int] = {}
    for i, p in enumerate(plants):
        if not isinstance(p, LTIPlant):
            raise ConfigError(f"plants[{i}] must be an LTIPlant, got {type(p).__name__}")
        if id(p) not in seen:
            seen[id(p)] = len(uniq)
            uniq.append(p)
        idx[i] = seen[id(p)]
    return uniq, idx


@functools.lru_cache(maxsize=64)
def _stacked(dps: tuple[DiscretePlant, ...]) -> dict[str, np.ndarray]:
    """:func:`stack_discrete` cached per tuple of (immutable) sampled plants."""
    return stack_discrete(list(dps))


def evaluate_loop(
    spec: LoopSpec,
    X: Any,
    noise_seeds: Any = None,
    plants: Sequence[LTIPlant] | None = None,
    full: bool = True,
    ode_backend: str = "auto",
    parallel: bool = False,
    record: bool = False,
) -> dict[str, Any]:
    """Cost, violations and metrics of every row of ``X (n, dim)`` (columns ``spec.gain_names``).

    Parameters
    ----------
    spec : LoopSpec
        An LTI loop (``spec.plant``) or a nonlinear one (``spec.model``, an
        :class:`~pidgym.systems.loop.ode_plant.ODEPlant`: simulated by
        :mod:`pidgym.systems.loop.ode_simulate` around its operating point ``u0``; the
        frequency figures use :func:`pidgym.systems.loop.ode_plant.linearize`).
    X : array_like, shape (n, dim)
    noise_seeds : array_like of int, shape (n,), optional
        Seeds of the measurement noise per row (required when ``spec.noise > 0``; the same
        seeds give the same noise in every test).
    plants : sequence of LTIPlant, length n, optional
        One plant per row (robust tuning over a model set) instead of ``spec.plant``; all must
        have the same number of states.
    full : bool
        Compute every frequency figure (default). ``False`` computes only stability and the
        figures the constraints need (the fast path for optimisers); the others are NaN.
    ode_backend : {"auto", "numba", "numpy"}
        Backend of :func:`pidgym.systems.loop.ode_simulate.simulate_ode_loop` for a nonlinear model.
    parallel : bool
        Spread the LTI simulation over the numba threads (same numbers).
    record : bool
        Also return ``series``: per test name (``"load"``, ``"setpoint"``) a dict with ``t``
        ``(N + 1,)`` s, ``y`` and ``u`` ``(n, N + 1)`` (deviation from the operating point for a
        nonlinear model).

    Returns
    -------
    dict
        ``cost (n,)``, ``violations (n, k)``, ``violation_names`` (k,), ``metrics`` (dict of
        ``(n,)`` arrays), ``reasons`` (n,) strings explaining NaN metrics.
    """
    G, dc = loop_controller(spec, X)
    n = G.shape[0]
    h = spec.controller.period
    n_steps = int(round(spec.horizon / h))
    model = spec.model
    if model is not None and plants is not None:
        raise ConfigError("plants (one per row) is only supported for LTI plants, not a model")
    uniq, pidx = _groups(plants, n)
    if not uniq:
        uniq = [spec.plant if model is None else linearize(model)]
    dps = [discretize(p, h) for p in uniq]
    stacked = _stacked(tuple(dps))
    noise = None
    if spec.noise > 0:
        if noise_seeds is None:
            raise ConfigError("noise_seeds (n,) are required when test.noise > 0")
        seeds = np.asarray(noise_seeds).reshape(-1)
        if seeds.shape != (n,):
            raise ShapeError(f"noise_seeds must have shape ({n},), got {seeds.shape}")
        noise = noise_matrix(seeds, n_steps, spec.noise)

    metrics: dict[str, np.ndarray] = {}
    cost = np.zeros(n)
    diverged = np.zeros(n, bool)
    peak_u = np.zeros(n)
    sq_u = np.zeros(n)
    tv_u = np.zeros(n)
    exps = _experiments(spec)
    series: dict[str, dict[str, np.ndarray]] = {}
    for name, r, d, w in exps:
        if model is None:
            res = simulate_loop(
                stacked, None, spec.controller, spec.horizon, setpoint=r, load=d, noise=noise,
                pidx=pidx, parallel=parallel, record=record, controller=dc,
            )  # fmt: skip
        else:
            res = simulate_ode_loop(
                model, None, spec.controller, spec.horizon, setpoint=r, load=d, noise=noise,
                backend=ode_backend, record=record, controller=dc,
            )  # fmt: skip
        for k, v in res.metrics.items():
            metrics[f"{name}_{k}"] = v
        if record:
            series[name] = {"t": res.t, "y": res.y, "u": res.u}
        cost += w * res.metrics[spec.objective]
        diverged |= res.metrics["diverged"]
        peak_u = np.maximum(peak_u, res.metrics["peak_u"])
        sq_u += res.metrics["rms_u"] ** 2 / len(exps)
        tv_u += res.metrics["tv_u"]
    for k in ("iae", "ise", "itae"):
        metrics[k] = sum(w * metrics[f"{nm}_{k}"] for nm, _, _, w in exps)
    metrics["peak_u"], metrics["rms_u"], metrics["tv_u"] = peak_u, np.sqrt(sq_u), tv_u
    main = "setpoint" if spec.test != "load-step" else "load"
    metrics["overshoot_pct"] = metrics[f"{main}_overshoot_pct"]
    metrics["settling_time_s"] = metrics[f"{main}_settling_time_s"]
    metrics["diverged"] = diverged

    fields = FIGURE_FIELDS
    out = {f: np.empty(n) for f in fields}
    figs = None if full else needed_figures(spec)
    stable = np.zeros(n, bool)
    reasons = [""] * n
    for j, (p, dp) in enumerate(zip(uniq, dps, strict=True)):
        rows = np.flatnonzero(pidx == j)
        a = analyze(spec, p, G[rows], dc.take(rows), sampled=spec.sampled, dplant=dp, figures=figs)
        for f in fields:
            out[f][rows] = getattr(a, f)
        stable[rows] = a.stable
        for i, why in zip(rows, a.reasons, strict=True):
            reasons[i] = why
    metrics.update(out)
    metrics["stable"] = stable
    for i in np.flatnonzero(diverged):
        reasons[i] = "; ".join(filter(None, [reasons[i], "simulation diverged"]))

    bad = diverged | ~np.isfinite(cost)
    cost = np.where(bad, PENALTY, cost)
    viol = _violations(spec, metrics, stable & ~diverged)
    out_d: dict[str, Any] = {
        "cost": cost,
        "violations": viol,
        "violation_names": violation_names(spec),
        "metrics": metrics,
        "reasons": tuple(reasons),
    }
    if record:
        out_d["series"] = series
    return out_d


def _violations(spec: LoopSpec, m: dict[str, np.ndarray], ok: np.ndarray) -> np.ndarray:
    names = violation_names(spec)
    n = ok.shape[0]
    V = np.zeros((n, len(names)))
    V[:, 0] = np.where(ok, 0.0, np.maximum(m["spectral_radius"] - 1.0, 0.0) + 1e-3)
    c = spec.constraints
    with np.errstate(invalid="ignore"):
        for j, key in enumerate(names[1:], start=1):
            lim = c[key]
            if key in ("ms_max", "mt_max", "noise_gain_max"):
                val = {"ms_max": m["ms"], "mt_max": m["mt"], "noise_gain_max": m["noise_gain"]}[key]
                v = np.maximum(0.0, val - lim)
            elif key == "gm_min_db":
                v = np.maximum(0.0, lim - m["gm_upper_db"]) + np.maximum(
                    0.0, lim + m["gm_lower_db"]
                )
            elif key == "pm_min_deg":
                v = np.where(np.isnan(m["phase_margin_deg"]), abs(lim),
                             np.maximum(0.0, lim - m["phase_margin_deg"]))  # fmt: skip
            elif key == "wc_min":
                wc = m["crossover_rad_s"]
                v = np.where(np.isnan(wc), abs(lim), np.maximum(0.0, lim - wc))
            elif key == "wc_max":
                wc = m["crossover_rad_s"]
                v = np.where(np.isnan(wc), abs(lim), np.maximum(0.0, wc - lim))
            elif key == "overshoot_max":
                v = np.maximum(0.0, np.nan_to_num(m["overshoot_pct"], nan=0.0) - lim)
            else:  # settling_max
                ts = m["settling_time_s"]
                v = np.where(np.isnan(ts), max(spec.horizon - lim, 1e-3), np.maximum(0.0, ts - lim))
            V[:, j] = v
    V[~np.isfinite(V)] = BIG_VIOLATION
    return V


def loop_fitness(spec: LoopSpec, rng: np.random.Generator | None = None) -> Any:
    """``fitness(X) -> (cost, violations)`` for :func:`pidgym.optimizers.minimize`.

    Uses the fast path (``full=False``). With measurement noise (``spec.noise > 0``) every call
    draws one noise seed per row from ``rng`` (required then).
    """
    if spec.noise > 0 and rng is None:
        raise ConfigError("loop_fitness needs rng (a numpy Generator) when test.noise > 0")

    def fitness(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seeds = None if spec.noise == 0 else rng.integers(0, 2**63 - 1, np.shape(X)[0])
        r = evaluate_loop(spec, X, seeds, full=False)
        return r["cost"], r["violations"]

    return fitness
