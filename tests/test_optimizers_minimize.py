"""``minimize``: budget accounting, stop rules, callbacks, checkpoints and resume after a kill."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers import SearchSpace, available_optimizers, make_optimizer, minimize

SPACE = SearchSpace([-5.0] * 4, [5.0] * 4)
SHIFT = np.array([1.5, -2.0, 2.5, -1.0])
BUILTINS = ["pso", "de", "psode", "ga", "bas", "ibas"]


def sphere(X: np.ndarray) -> np.ndarray:
    return ((X - SHIFT) ** 2).sum(axis=1)


class KilledError(Exception):
    pass


def _same(a, b) -> None:
    assert a.best_f == b.best_f
    np.testing.assert_array_equal(a.best_x, b.best_x)
    assert (a.n_evals, a.n_iters, a.best_violation) == (b.n_evals, b.n_iters, b.best_violation)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.stop_reasons == b.stop_reasons


CONFIGS = [(n, {"max_iter": 400} if n == "ibas" else None) for n in BUILTINS]


@pytest.mark.parametrize("name,config", CONFIGS + [("psode", {"sync": False})])
def test_resume_after_interruption_equals_uninterrupted(name, config, tmp_path: Path) -> None:
    budget = 1003  # not a multiple of any batch size: the last batch is truncated
    full = minimize(
        sphere,
        SPACE,
        name,
        budget,
        seed=3,
        config=config,
        checkpoint=tmp_path / "a.npz",
        checkpoint_every=5,
    )
    calls = {"n": 0}

    def dying(X):
        calls["n"] += X.shape[0]
        if calls["n"] > 611:
            raise KilledError
        return sphere(X)

    ck = tmp_path / "b.npz"
    with pytest.raises(KilledError):
        minimize(
            dying,
            SPACE,
            name,
            budget,
            seed=3,
            config=config,
            checkpoint=ck,
            checkpoint_every=5,
            resume=True,
        )
    assert ck.exists()
    resumed = minimize(
        sphere,
        SPACE,
        name,
        budget,
        seed=3,
        config=config,
        checkpoint=ck,
        checkpoint_every=5,
        resume=True,
    )
    _same(full, resumed)
    assert resumed.n_evals == budget
    # resuming a finished run returns the same result without evaluating anything
    again = minimize(
        lambda X: pytest.fail("evaluated"),
        SPACE,
        name,
        budget,
        seed=3,
        config=config,
        checkpoint=ck,
        resume=True,
    )
    _same(full, again)


_KILL_SCRIPT = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    from pidgym.optimizers import SearchSpace, minimize
    space = SearchSpace([-5.0] * 4, [5.0] * 4)
    shift = np.array([1.5, -2.0, 2.5, -1.0])
    CONFIG = {"psode": {"sync": False}, "ibas": {"max_iter": 500}}
    n = [0]
    def fit(X):
        n[0] += X.shape[0]
        if n[0] > int(sys.argv[3]):
            os._exit(17)  # like SIGKILL: no finally blocks, no atexit
        return ((X - shift) ** 2).sum(axis=1)
    minimize(fit, space, sys.argv[1], 1500, seed=5, checkpoint=sys.argv[2],
             checkpoint_every=2, resume=True, config=CONFIG[sys.argv[1]])
    """
)


@pytest.mark.parametrize("name", ["psode", "ibas"])
def test_resume_after_hard_kill_of_the_process(name: str, tmp_path: Path) -> None:
    ck = tmp_path / "ck.npz"
    script = tmp_path / "run.py"
    script.write_text(_KILL_SCRIPT)
    env = dict(os.environ)
    for kill_at in (400, 900):  # killed twice, resumed from the checkpoint each time
        proc = subprocess.run(
            [sys.executable, str(script), name, str(ck), str(kill_at)],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 17, proc.stderr
    assert ck.exists()
    config = {"psode": {"sync": False}, "ibas": {"max_iter": 500}}[name]
    resumed = minimize(
        sphere,
        SPACE,
        name,
        1500,
        seed=5,
        checkpoint=ck,
        checkpoint_every=2,
        resume=True,
        config=config,
    )
    full = minimize(sphere, SPACE, name, 1500, seed=5, config=config)
    _same(full, resumed)


def test_resume_refuses_a_different_run(tmp_path: Path) -> None:
    ck = tmp_path / "ck.npz"
    minimize(sphere, SPACE, "de", 200, seed=1, checkpoint=ck)
    with pytest.raises(ConfigError, match="optimizer"):
        minimize(sphere, SPACE, "pso", 200, seed=1, checkpoint=ck, resume=True)
    with pytest.raises(ConfigError, match="config"):
        minimize(sphere, SPACE, "de", 200, seed=1, checkpoint=ck, resume=True, config={"F": 0.7})
    with pytest.raises(ConfigError, match="seed"):
        minimize(sphere, SPACE, "de", 200, seed=2, checkpoint=ck, resume=True)
    with pytest.raises(ConfigError, match="written for"):
        minimize(
            sphere,
            SearchSpace([-4.0] * 4, [5.0] * 4),
            "de",
            200,
            seed=1,
            checkpoint=ck,
            resume=True,
        )
    # without resume the checkpoint is simply overwritten by a fresh run
    res = minimize(sphere, SPACE, "pso", 100, seed=1, checkpoint=ck)
    assert res.optimizer == "pso" and res.n_evals == 100


@pytest.mark.parametrize("name", BUILTINS)
def test_budget_is_never_exceeded(name: str) -> None:
    seen = []

    def fit(X):
        seen.append(X.shape[0])
        return sphere(X)

    for budget in (1, 2, 51, 98):
        seen.clear()
        res = minimize(fit, SPACE, name, budget, seed=0)
        assert sum(seen) == res.n_evals == budget
        assert res.stop_reasons[0] == "budget"


def test_max_iters_target_and_callbacks() -> None:
    res = minimize(sphere, SPACE, "pso", 10_000, max_iters=7)
    assert res.n_iters == 7 and res.n_evals == 7 * 50 and "max_iters" in res.stop_reasons
    res = minimize(sphere, SPACE, "de", 100_000, target=1e-3)
    assert res.best_f <= 1e-3 and res.stop_reasons == ("target",) and res.n_evals < 100_000
    seen = []

    def cb(opt):
        seen.append(opt.n_evals)
        return opt.n_iters >= 3

    res = minimize(sphere, SPACE, "ga", 10_000, callbacks=[cb])
    assert res.n_iters == 3 and res.stop_reasons[0] == "callback"
    assert seen == [30, 59, 88]  # 30 random, then 29 offspring + 1 elite per generation


def test_algorithm_stop_reason_ends_the_run() -> None:
    res = minimize(sphere, SPACE, "ibas", 10_000, config={"max_iter": 20})
    assert res.n_iters == 20 and res.n_evals == 60 and res.stop_reasons == ("max_iter",)


def test_fitness_with_violation_and_cheap_constraint() -> None:
    def fit(X):
        return sphere(X), np.maximum(X[:, :2] - 1.0, 0.0)  # x0 <= 1, x1 <= 1 (per constraint)

    def cheap(X):
        return np.maximum(X[:, 2] - 2.0, 0.0)  # x2 <= 2

    res = minimize(fit, SPACE, "psode", 4000, constraint=cheap, config={"max_resample": 10})
    assert res.feasible
    np.testing.assert_allclose(res.best_x, [1.0, -2.0, 2.0, -1.0], atol=2e-2)


def test_bad_arguments_and_fitness_shapes() -> None:
    with pytest.raises(ShapeError, match="one value per row"):
        minimize(lambda X: np.zeros((X.shape[0], 1)), SPACE, "de", 100)
    with pytest.raises(ShapeError, match="tuple of length 3"):
        minimize(lambda X: (sphere(X), 0, 0), SPACE, "de", 100)
    with pytest.raises(ConfigError, match="budget"):
        minimize(sphere, SPACE, "de", 0)
    with pytest.raises(ConfigError, match="config only"):
        minimize(sphere, SPACE, make_optimizer("de", SPACE), 100, config={"F": 0.3})
    with pytest.raises(ConfigError, match="searches"):
        minimize(sphere, SearchSpace([0.0], [1.0]), make_optimizer("de", SPACE), 100)
    with pytest.raises(TypeError, match="registry name"):
        minimize(sphere, SPACE, 3, 100)


def test_optimizer_object_and_three_line_usage() -> None:
    opt = make_optimizer("ibas", SPACE, seed=2, max_iter=300)
    res = minimize(sphere, SPACE, opt, 900, progress=False)
    assert res.n_evals == opt.n_evals == 900
    assert "ibas" in available_optimizers()
    assert res.as_dict()["best_gains"].keys() == {"x0", "x1", "x2", "x3"}
    res2 = minimize(sphere, SPACE, make_optimizer("ibas", SPACE, seed=2, max_iter=300), 900)
    _same(res, res2)


def test_seedsequence_seeds_checkpoint_and_resume(tmp_path: Path) -> None:
    child = np.random.SeedSequence(2**70 + 12345).spawn(3)[2]  # big entropy, spawn key (2,)
    full = minimize(sphere, SPACE, "de", 700, seed=child)
    ck = tmp_path / "ck.npz"
    n = {"k": 0}

    def dying(X):
        n["k"] += X.shape[0]
        if n["k"] > 400:
            raise KilledError
        return sphere(X)

    with pytest.raises(KilledError):
        minimize(dying, SPACE, "de", 700, seed=child, checkpoint=ck, checkpoint_every=2)
    twin = np.random.SeedSequence(2**70 + 12345).spawn(3)[2]
    _same(full, minimize(sphere, SPACE, "de", 700, seed=twin, checkpoint=ck, resume=True))
    other = np.random.SeedSequence(2**70 + 12345).spawn(3)[1]
    with pytest.raises(ConfigError, match="seed"):
        minimize(sphere, SPACE, "de", 700, seed=other, checkpoint=ck, resume=True)
