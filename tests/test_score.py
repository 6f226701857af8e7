"""One score: the env reward, the fitness, the evaluator, compare-rl and tune agree.

Regression: with ``objective="flat_phase_j"`` on the Delta (``delta-monje``) the env rewarded
``-J`` (≈ -0.00214) while the RL evaluator and the compare-rl optimiser runs scored the same
gains by the simulated tracking cost (≈ 3.8 deg). Every consumer now reads
:func:`pidgym.problems.score`; the checks below compare each consumer against ``score`` of an
independently evaluated batch (``problem.evaluate``, never the consumer's own shortcut).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidgym.envs.gain_env import GainTuningEnv, GainTuningVectorEnv
from pidgym.errors import ConfigError
from pidgym.problems import (
    EpisodeBatch,
    context_fitness,
    heldout_scenarios,
    heldout_score,
    make_fitness,
    make_problem,
    record_seed,
    score,
)
from pidgym.rl.compare_runs import OptimizerRun, run_lockstep
from pidgym.rl.evaluate import ScenarioSet, evaluate_many, evaluate_policy
from pidgym.rl.policies import FixedGainsPolicy
from pidgym.tuning import RunSpec, run_tuning

SHORT_PATH = [[0.0, 0.0, 0.0, -0.508], [0.5, 0.05, 0.0, -0.6], [1.0, 0.0, 0.05, -0.6]]

CASES = {
    "delta-monje": ("delta-monje", {"waypoints": SHORT_PATH}),
    "delta-flat-j": ("delta", {"objective": "flat_phase_j", "waypoints": SHORT_PATH}),
    "delta": ("delta", {"waypoints": SHORT_PATH}),
    "exo": ("exo", {}),
    "loop": ("loop", {}),
}
ACTION = np.array([0.3, -0.2, 0.1, 0.25, -0.1, 0.05, 0.2, -0.3])


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    name, options = CASES[request.param]
    return request.param, name, options, make_problem(name, **options)


def _action(problem) -> np.ndarray:
    return ACTION[: problem.space.dim].astype(np.float32)


def _reference_score(problem, x: np.ndarray, contexts, seeds) -> np.ndarray:
    """``score`` of one full ``evaluate`` call (the independent reference)."""
    X = np.repeat(np.atleast_2d(x), len(contexts), axis=0)
    return score(problem.evaluate(X, list(contexts), np.asarray(seeds)), problem)


def test_env_reward_evaluator_and_fitness_give_one_number(case):
    label, name, options, problem = case
    a = _action(problem)
    env = GainTuningEnv(name, **options)
    env.reset(seed=7)
    _, reward, _, _, info = env.step(a)
    x = info["gains"]
    scen = ScenarioSet.from_env_seeds(problem, [7])
    ref = _reference_score(problem, x, scen.contexts, scen.noise_seeds)
    assert reward == -ref[0]
    # the RL evaluator and compare-rl's scoring path
    ev = evaluate_policy(FixedGainsPolicy(x, problem.space), problem, scen)
    assert ev.cost[0] == ref[0]
    assert evaluate_many([FixedGainsPolicy(x, problem.space)], problem, scen)[0].cost[0] == ref[0]
    # the vector env rewards the same
    venv = GainTuningVectorEnv(2, problem=name, **options)
    venv.reset(seed=7)
    _, rewards, *_ = venv.step(np.stack([a, a]))
    assert rewards[0] == -ref[0]
    # one-context fitness (compare-rl's optimisers) on the env's episode
    f = context_fitness(problem, scen.contexts[0], int(scen.noise_seeds[0]))(x[None, :])
    assert f[0] == ref[0]


def test_tuning_fitness_is_the_score_on_the_tuning_contexts(case):
    label, name, options, problem = case
    x = problem.space.from_action(_action(problem))
    seed = 11
    out = make_fitness(problem, seed)(x[None, :])
    f = out[0] if isinstance(out, tuple) else out
    noise = problem.tuning_noise_seed(seed)
    ctxs = problem.tuning_contexts()
    ref = np.mean(_reference_score(problem, x, ctxs, [noise] * len(ctxs)))
    if problem.constraint_mode != "none" and problem.skip_infeasible:
        viol = problem.violations(x[None, :])
        if (viol > 0).any():  # Deb's rule 2: an infeasible row is not simulated
            ref = 2.0 * problem.divergence_penalty
    assert f[0] == pytest.approx(ref, rel=0, abs=0)


def test_compare_rl_optimiser_runs_are_scored_by_score(case):
    label, name, options, problem = case
    ctx, noise = problem.default_context(), 123
    run = OptimizerRun("de", 0, ctx, noise, budget=4)
    run_lockstep(problem, [run])
    X, f = np.concatenate(run.x), np.concatenate(run.f)
    ref = score(problem.evaluate(X, [ctx] * len(X), np.full(len(X), noise)), problem)
    np.testing.assert_array_equal(f, ref)


def test_flat_phase_j_reward_is_minus_j_everywhere():
    """The reported case: the env reward is -J and the evaluator prints J, not the RMS error."""
    problem = make_problem("delta-monje", waypoints=SHORT_PATH)
    env = GainTuningEnv(problem)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(problem.space.dim, dtype=np.float32))
    scen = ScenarioSet.from_env_seeds(problem, [0])
    ev = evaluate_policy(FixedGainsPolicy(info["gains"], problem.space), problem, scen)
    J = problem.monje_rows(info["gains"][None, :])[0]
    assert ev.cost[0] == -reward == J[0] == info["flat_phase_j"]
    assert ev.batch.cost[0] != J[0]  # the tracking cost is another number (the held-out one)


@pytest.mark.parametrize("label", ["delta-monje", "loop"])
def test_tune_best_cost_is_the_score_of_best_x(tmp_path, label):
    name, options = CASES[label]
    opts = dict(options)
    if label == "delta-monje":
        opts["constraints"] = "deb"
    spec = RunSpec(
        problem=name,
        optimizer="de",
        seed=3,
        budget=40,
        config={"pop_size": 10},
        problem_options=opts,
        heldout=3,
    )
    rec = run_tuning(spec, tmp_path / label)
    problem = make_problem(name, **opts)
    x = np.asarray(rec["best_x"])
    noise = json.loads((tmp_path / label / "config.json").read_text())["seeds"]
    seed = problem.tuning_noise_seed(noise["tuning_noise_seed"])
    ctxs = problem.tuning_contexts()
    ref = np.mean(_reference_score(problem, x, ctxs, [seed] * len(ctxs)))
    assert rec["best_cost"] == ref
    # the held-out score is the score of the held-out batch (the problem's heldout_objective)
    rseed = record_seed(problem, seed)
    hctx, hseeds = heldout_scenarios(problem, 3, exclude=seed if problem.uses_noise else rseed)
    hbatch = problem.evaluate(np.repeat(x[None, :], 3, axis=0), hctx, hseeds)
    assert rec["heldout"]["scores"] == heldout_score(hbatch, problem).tolist()
    assert rec["heldout"]["scores"] == hbatch.cost.tolist()  # the Delta's: tracking cost


def test_heldout_score_reads_the_heldout_objective():
    """The Delta's J is a property of the nominal model (the same on every held-out episode):
    its held-out score is the simulated tracking cost; otherwise it is the objective."""
    batch = EpisodeBatch(
        cost=np.array([3.0, 4.0]),
        diverged=np.zeros(2, dtype=bool),
        metrics={"flat_phase_j": np.array([0.1, 0.2]), "vec": np.ones((2, 3))},
    )
    j = make_problem("delta-monje", waypoints=SHORT_PATH)
    np.testing.assert_array_equal(score(batch, j), [0.1, 0.2])
    np.testing.assert_array_equal(heldout_score(batch, j), [3.0, 4.0])
    loop = make_problem("loop")
    np.testing.assert_array_equal(score(batch, loop), [3.0, 4.0])
    np.testing.assert_array_equal(heldout_score(batch, loop), [3.0, 4.0])
    with pytest.raises(ConfigError, match="objective"):
        score(batch, loop, "rms_joint_deg")
    with pytest.raises(ConfigError, match="one number per row"):
        score(batch, loop, "vec")


def test_scheduling_env_refuses_a_metric_objective():
    from pidgym.envs.schedule_env import ScheduleEnv

    with pytest.raises(ConfigError, match="objective='cost'"):
        ScheduleEnv("delta", objective="flat_phase_j", waypoints=SHORT_PATH)


def test_every_registered_problem_satisfies_the_protocol():
    """Generic code relies on ProblemProtocol; the base class's former mixin members are free
    functions now (a built Delta problem had 61 public members)."""
    from pidgym.problems import ProblemProtocol, available_problems, problem_info

    for name in available_problems():
        if not problem_info(name).factory.__module__.startswith("pidgym."):
            continue  # plug-ins registered by other tests
        assert isinstance(make_problem(name), ProblemProtocol), name
    delta = make_problem("delta")
    for gone in ("objective_of", "objective_values", "make_fitness", "goal_losses", "record_at"):
        assert not hasattr(delta, gone)
