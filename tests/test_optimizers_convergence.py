"""Convergence of every built-in optimiser on shifted sphere, Rosenbrock, Rastrigin, Ackley.

Protocol
--------
* Box ``[-5, 5]^dim`` (dim 3 and 6); the optimum of each problem is drawn per seed with every
  coordinate 0.2-0.35 box widths from the centre (random sign), so BAS and IBAS, which start at
  the centre, must travel (:func:`pidgym.optimizers.benchmark_functions.shifted_problem`).
* 5 seeds (problem seed = optimiser seed = 0..4); the statistic is the **median** final error
  ``f(best) - 0`` over the seeds, robust to one unlucky run of a stochastic method.
* Budgets: population methods (PSO, DE, PSO-DE, GA) 1000 evaluations per dimension (3000 /
  6000; the Delta paper's 50 x 50 = 2500 is of this order). BAS/IBAS: 150 iterations = 450
  evaluations in 3-D and 300 iterations = 900 in 6-D, because BAS's geometric step decay
  (0.95^k) has frozen the beetle by then (the step is 0.5 * 0.95^150 = 2e-4 box widths) —
  extra budget changes nothing; IBAS's ``max_iter`` is set to the same iteration count so its
  eq. 40 schedule spans the run. (The exo paper itself uses 100 iterations.)
* Thresholds: about 3-10x the median we measured for that algorithm (margin for platform /
  numpy differences) and, for every case, the test asserts that uniform random search with
  the same budget (seeds 1000..1004) has a median error *above* the threshold, so a threshold
  cannot be met by sampling alone. Single-beetle BAS/IBAS are local searchers; their
  Rosenbrock/Rastrigin thresholds are loose but still beat random search by 2x or more.
"""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.optimizers import minimize
from pidgym.optimizers.benchmark_functions import shifted_problem

SEEDS = range(5)
POP_BUDGET = {3: 3000, 6: 6000}
BEETLE_ITERS = {3: 150, 6: 300}

# (algorithm, function, dim) -> threshold on the median final error
THRESHOLDS: dict[tuple[str, str, int], float] = {}
_T = {
    3: {
        "sphere": {
            "pso": 1e-4,
            "de": 1e-4,
            "psode": 1e-4,
            "psode-async": 1e-4,
            "ga": 1e-2,
            "bas": 1e-2,
            "ibas": 0.15,
        },
        "rosenbrock": {
            "pso": 1.0,
            "de": 0.1,
            "psode": 1.0,
            "psode-async": 2.0,
            "ga": 2.0,
            "bas": 10.0,
            "ibas": 10.0,
        },
        "rastrigin": {
            "pso": 1.0,
            "de": 1.5,
            "psode": 1.5,
            "psode-async": 1.0,
            "ga": 0.5,
            "bas": 6.0,
            "ibas": 8.5,
        },
        "ackley": {
            "pso": 0.05,
            "de": 0.05,
            "psode": 0.05,
            "psode-async": 0.05,
            "ga": 0.2,
            "bas": 1.0,
            "ibas": 1.5,
        },
    },
    6: {
        "sphere": {"pso": 1e-4, "de": 1e-4, "psode": 1e-4, "ga": 1e-2, "bas": 1e-2, "ibas": 0.5},
        "rosenbrock": {
            "pso": 10.0,
            "de": 10.0,
            "psode": 10.0,
            "ga": 10.0,
            "bas": 200.0,
            "ibas": 200.0,
        },
        "rastrigin": {"pso": 8.0, "de": 14.0, "psode": 8.0, "ga": 4.0, "bas": 30.0, "ibas": 30.0},
        "ackley": {"pso": 0.05, "de": 0.05, "psode": 0.05, "ga": 0.3, "bas": 1.0, "ibas": 3.0},
    },
}
for _dim, _fns in _T.items():
    for _fn, _algos in _fns.items():
        for _algo, _thr in _algos.items():
            THRESHOLDS[(_algo, _fn, _dim)] = _thr


def _setup(algo: str, dim: int) -> tuple[str, int, dict]:
    if algo in ("bas", "ibas"):
        it = BEETLE_ITERS[dim]
        return algo, 3 * it, ({"max_iter": it} if algo == "ibas" else {})
    if algo == "psode-async":
        return "psode", POP_BUDGET[dim], {"sync": False}
    return algo, POP_BUDGET[dim], {}


def median_error(algo: str, fn: str, dim: int) -> tuple[float, float]:
    name, budget, config = _setup(algo, dim)
    errs, rand = [], []
    for s in SEEDS:
        prob = shifted_problem(fn, dim, s)
        res = minimize(prob, prob.space, name, budget, seed=s, config=config)
        assert res.n_evals <= budget
        errs.append(res.best_f)
        X = prob.space.sample(np.random.default_rng(1000 + s), budget)
        rand.append(float(prob(X).min()))
    return float(np.median(errs)), float(np.median(rand))


def _cases(dim: int):
    out = []
    for (algo, fn, d), thr in THRESHOLDS.items():
        if d != dim:
            continue
        marks = [pytest.mark.slow] if (dim == 6 or algo == "psode-async") else []
        out.append(pytest.param(algo, fn, dim, thr, id=f"{algo}-{fn}-{dim}d", marks=marks))
    return out


@pytest.mark.parametrize(("algo", "fn", "dim", "thr"), _cases(3) + _cases(6))
def test_converges_and_beats_random_search(algo: str, fn: str, dim: int, thr: float) -> None:
    med, rand_med = median_error(algo, fn, dim)
    assert rand_med > thr, f"threshold {thr} is met by random search ({rand_med:.3g})"
    assert med <= thr, f"{algo} median error {med:.3g} > {thr} on {fn} {dim}-D"


def test_shift_is_far_from_the_centre() -> None:
    for s in range(20):
        p = shifted_problem("sphere", 6, s)
        off = np.abs(p.x_opt - p.space.center) / p.space.width
        assert np.all(off >= 0.2) and np.all(off <= 0.35)
        assert p(p.x_opt[None])[0] == 0.0
    r = shifted_problem("rosenbrock", 3, 0)
    assert r(r.x_opt[None])[0] == 0.0
