"""ExoPID-v0: both checkers, vector env == single envs (incl. a diverging row), task, presets."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest

import pidgym  # noqa: F401  (registers the environments)
from pidgym.cli import main
from pidgym.errors import ConfigError, UnknownNameError
from pidgym.systems.exo.problem import ExoProblem
from pidgym.systems.exo.scenarios import (
    DEFAULT,
    PAPER,
    PRESETS,
    ExoContext,
    exo_ziegler_nichols,
    get_preset,
)

DIVERGING = np.array([-1, -1, -1, -1, -1, 0], dtype=np.float32)  # diverges under "paper"


@pytest.mark.parametrize("kwargs", [{}, {"shared_gains": True, "randomize": True, "test": "mixed"}])
def test_checkers_pass_without_warnings(kwargs):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("ExoPID-v0", **kwargs)
        check_env(env.unwrapped)
        sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
        sb3.check_env(env.unwrapped)


def test_spaces_and_info():
    env = gym.make("ExoPID-v0")
    assert env.action_space.shape == (6,) and env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    _, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
    assert terminated and not truncated and reward == pytest.approx(-info["cost"])
    for key in (
        "rmse_rad",
        "mae_rad",
        "max_error_rad",
        "overshoot_pct",
        "rise_time_s",
        "settling_time_s",
        "peak_current_a",
        "mse_rad2",
        "gains",
    ):
        assert key in info
    assert np.shape(info["rmse_rad"]) == (2,)
    shared = gym.make("ExoPID-v0", shared_gains=True)
    assert shared.action_space.shape == (3,)


def test_vector_env_equals_single_envs_with_diverging_row():
    n = 3
    venv = gym.make_vec(
        "ExoPID-v0", num_envs=n, vectorization_mode="vector_entry_point", preset="paper"
    )
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = venv.reset(seed=11)
    actions = np.stack([DIVERGING, np.zeros(6, np.float32), np.full(6, 0.5, np.float32)])
    _, rewards, term, _, info = venv.step(actions)
    assert term.all()
    div = info["final_info"]["diverged"]
    assert div.tolist() == [True, False, False]
    for i in range(n):
        env = gym.make("ExoPID-v0", preset="paper")
        o, _ = env.reset(seed=11 + i)
        np.testing.assert_array_equal(o, obs[i])
        _, r, *_, inf = env.step(actions[i])
        assert r == rewards[i]
        assert inf["diverged"] == div[i]
    assert -20.0 <= rewards[0] <= -10.0


def test_randomized_contexts_are_seeded():
    task = ExoProblem(preset="default", randomize=True, test="mixed")
    a = [task.draw_context(np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]
    ctxs = [task.draw_context(np.random.default_rng(s)) for s in range(20)]
    assert {c.test for c in ctxs} == {"step", "sinusoid"}
    assert len({c.payload_kg for c in ctxs}) == 20
    b = task.evaluate(task.space.center[None].repeat(4, 0), ctxs[:4])
    assert np.isfinite(b.cost).all()
    for obs in map(task.observe, ctxs):
        assert task.observation_space.contains(obs)


def test_task_options_and_errors():
    task = ExoProblem(preset="paper")
    ctx = ExoContext("sinusoid")
    assert task.draw_context(np.random.default_rng(0), {"context": ctx}) is ctx
    assert task.draw_context(np.random.default_rng(0), {"test": "sinusoid"}).test == "sinusoid"
    with pytest.raises(ConfigError):
        task.draw_context(np.random.default_rng(0), {"payload": 1.0})
    with pytest.raises(UnknownNameError):
        get_preset("papper")
    with pytest.raises(ConfigError):
        ExoProblem(test="ramp")
    env = gym.make("ExoPID-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(6, np.nan, dtype=np.float32))


def test_presets_are_documented_differences():
    assert set(PRESETS) == {"paper", "default"}
    p, d = PAPER.params, DEFAULT.params
    assert np.isinf(p.current_limit) and np.isinf(p.voltage_limit) and not p.back_emf
    assert p.jacobian_at == "human" and PAPER.step_duration == 0.0 and PAPER.dt == 1e-4
    assert d.current_limit == 10.0 and d.voltage_limit == 24.0 and d.back_emf and d.armature_lag
    assert d.jacobian_at == "robot" and DEFAULT.step_duration == 0.3
    assert (
        DEFAULT.controller.derivative == "filtered" and DEFAULT.controller.anti_windup == "backcalc"
    )
    with pytest.raises(AttributeError):
        PAPER.params.kf = 1.0  # type: ignore[misc]


def test_default_preset_is_worth_tuning():
    """The issue's item 5 in miniature: Z-N (paper's and ours) far from a good grid point."""
    task = ExoProblem(preset="default")
    ours, ult = exo_ziegler_nichols("default")
    assert all(u.ku > 0 and u.tu > 0 for u in ult)
    good = np.array([1.0, 10.0, 0.2236, 1.0, 10.0, 0.2236])
    b = task.evaluate(
        np.stack([task.space.lower, good, [30.5, 1.2, 0.98, 25.6, 1.26, 0.118], ours]),
        [task.default_context()] * 4,
    )
    assert not b.diverged.any()
    assert b.cost[0] / b.cost[1] > 10
    assert b.cost[2] > 100 * b.cost[1] and b.cost[3] > 100 * b.cost[1]


def test_paper_preset_has_no_ultimate_gain():
    with pytest.raises(ConfigError, match="no ultimate gain"):
        exo_ziegler_nichols("paper", k_hi=1e3)


def test_cli_evaluate_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(
        [
            "evaluate",
            "exo",
            "--gains",
            "kp1=30.5,ki1=1.2,kd1=0.98,kp2=25.6,ki2=1.26,kd2=0.118",
            "--preset",
            "paper",
            "--test",
            "step",
            "--seed",
            "3",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    rec = json.loads(out.read_text())
    assert {"gains", "preset", "test", "cost", "diverged", "metrics", "provenance"} <= set(rec)
    assert rec["preset"] == "paper" and rec["test"] == "step" and rec["diverged"] is False
    for key in (
        "rmse_rad",
        "mae_rad",
        "max_error_rad",
        "overshoot_pct",
        "rise_time_s",
        "settling_time_s",
        "peak_current_a",
    ):
        assert len(rec["metrics"][key]) == 2
    assert rec["cost"] == pytest.approx(0.0150, abs=2e-4)
    rc = main(
        ["evaluate", "exo", "--gains", "kp=1,ki=1,kd=0.1", "--test", "sinusoid", "--json", str(out)]
    )
    rec = json.loads(out.read_text())
    assert rc == 0 and rec["metrics"]["overshoot_pct"] == [None, None]
    assert "not a step test" in rec["metrics"]["overshoot_pct_reason"]
    assert main(["evaluate", "exo", "--gains", "kp=1,ki=1"]) == 2
    assert main(["evaluate", "exo", "--gains", "kp=-1,ki=1,kd=1"]) == 2


@pytest.mark.slow
def test_cli_reproduce(tmp_path, capsys):
    assert main(["reproduce", "exo", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "Table III" in text and "RECONSTRUCTED" in text
    assert (tmp_path / "default_fig8_step_shoulder.png").exists()
    assert (tmp_path / "paper_fig11_sinusoid_elbow.png").exists()
    assert (tmp_path / "exo_reproduce.json").exists()
