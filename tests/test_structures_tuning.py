"""Every built-in optimiser improves on its initial best for every controller structure
(the Delta problem with ``controller=…`` on a short path, the simulated tracking cost)."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.optimizers import make_optimizer
from pidgym.problems import make_fitness, make_problem

OPTIMIZERS = ("pso", "de", "psode", "ga", "bas", "ibas")


@pytest.mark.parametrize("structure", ["pid", "pid2dof", "fopid", "adrc"])
def test_every_optimizer_improves_on_its_initial_best(structure, short_path_csv):
    prob = make_problem("delta", controller=structure, waypoints=short_path_csv)
    fitness = make_fitness(prob, 0)
    for name in OPTIMIZERS:
        opt = (
            make_optimizer(name, prob.space, seed=3, pop_size=8)
            if name
            not in (
                "bas",
                "ibas",
            )
            else make_optimizer(name, prob.space, seed=3)
        )
        X = opt.ask()
        f = fitness(X)
        opt.tell(X, f)
        first = best = float(np.min(f))
        evals = len(X)
        while evals < 120 and not opt.stop():
            X = opt.ask()
            f = fitness(X)
            opt.tell(X, f)
            best = min(best, float(np.min(f)))
            evals += len(X)
        assert best < first, (structure, name, first, best)
        assert opt.result.best_f == best


@pytest.mark.parametrize("structure, dim", [("fopid", 5), ("adrc", 3), ("pid2dof", 5)])
def test_structure_envs_pass_both_checkers(structure, dim, short_path):
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env as gym_check_env

    import pidgym  # noqa: F401  (registers the environments)

    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make("DeltaPID-v0", controller=structure, waypoints=short_path)
    assert env.action_space.shape == (dim,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)
        sb3_checker.check_env(
            gym.make("DeltaPID-v0", controller=structure, waypoints=short_path, randomize=True)
        )
