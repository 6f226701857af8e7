"""RL baseline: SB3 VecEnv adapter, training smoke runs, determinism, the one evaluator."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import pidgym  # noqa: E402,F401  (registers the environments)
from pidgym.cli import main  # noqa: E402
from pidgym.errors import ConfigError  # noqa: E402
from pidgym.problems.heldout import heldout_noise_seeds  # noqa: E402
from pidgym.rl.evaluate import (  # noqa: E402
    ScenarioSet,
    evaluate_many,
    evaluate_policy,
)
from pidgym.rl.policies import ContextTablePolicy, FixedGainsPolicy, SB3GainPolicy  # noqa: E402
from pidgym.rl.train import TrainConfig, load_run, train  # noqa: E402
from pidgym.rl.vecenv import BatchedGainVecEnv, make_vec_env  # noqa: E402
from pidgym.systems.delta.problem import DeltaProblem  # noqa: E402
from pidgym.systems.exo.problem import ExoProblem  # noqa: E402

pytestmark = pytest.mark.rl

PAPER = {"kp": 1853.4, "ti": 1073.7, "td": 0.0413}


@pytest.fixture(scope="module")
def wp_csv(tmp_path_factory, short_path):
    path = tmp_path_factory.mktemp("wp") / "short.csv"
    rows = ["t,x,y,z"] + [
        ",".join(repr(float(v)) for v in (t, *p))
        for t, p in zip(short_path.times, short_path.points, strict=True)
    ]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- adapter
@pytest.mark.parametrize("randomize", [False, True])
def test_delta_adapter_matches_single_envs_including_a_diverging_row(short_path, randomize):
    n, seed = 4, 11
    venv = make_vec_env(
        "DeltaPID-v0", n, {"waypoints": short_path, "randomize": randomize}, reward="neg_cost"
    )
    venv.seed(seed)
    obs = venv.reset()
    actions = np.array(
        [[0.2, 0.8, -0.3], [-1.0, -1.0, 1.0], [0.5, 0.5, 0.0], [1.0, -0.9, -0.9]], np.float32
    )
    nobs, rew, dones, infos = venv.step(actions)
    assert dones.all() and venv.n_episodes == n
    assert any(info["diverged"] for info in infos) and not all(info["diverged"] for info in infos)
    for i in range(n):
        env = gym.make("DeltaPID-v0", waypoints=short_path, randomize=randomize)
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(o, obs[i])
        o2, r, term, trunc, info = env.step(actions[i])
        assert term and not trunc
        assert infos[i]["cost"] == info["cost"]
        assert rew[i] == np.float32(r)
        assert infos[i]["diverged"] == info["diverged"]
        np.testing.assert_array_equal(infos[i]["gains"], info["gains"])
        np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
        # SAME_STEP autoreset: the returned observation is the next episode's
        assert nobs[i].shape == o.shape
    assert venv.best_cost == min(info["cost"] for info in infos)


def test_exo_adapter_matches_single_envs():
    n, seed = 3, 5
    venv = make_vec_env("ExoPID-v0", n, {"randomize": True, "test": "mixed"}, reward="neg_cost")
    venv.seed(seed)
    obs = venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (n, 6)).astype(np.float32)
    _, rew, _, infos = venv.step(actions)
    for i in range(n):
        env = gym.make("ExoPID-v0", randomize=True, test="mixed")
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(o, obs[i])
        _, r, _, _, info = env.step(actions[i])
        assert infos[i]["cost"] == info["cost"] and rew[i] == np.float32(r)


def test_log_reward_is_a_monotone_transform_of_the_cost(short_path):
    venv = make_vec_env("DeltaPID-v0", 3, {"waypoints": short_path})
    venv.seed(0)
    venv.reset()
    _, rew, _, infos = venv.step(np.array([[0.2, 0.8, -0.3], [-1, -1, 1], [0.5, 0.5, 0.0]]))
    cost = np.array([i["cost"] for i in infos])
    np.testing.assert_allclose(rew, -np.log(cost + 1e-12), rtol=1e-6)
    assert [i["episode"]["r"] for i in infos] == list(-cost)


def test_adapter_rejects_other_envs_and_rewards(short_path):
    with pytest.raises(ConfigError, match="GainTuningVectorEnv"):
        BatchedGainVecEnv(gym.make_vec("CartPole-v1", num_envs=2))
    venv = gym.make_vec(
        "DeltaPID-v0", num_envs=2, vectorization_mode="vector_entry_point", waypoints=short_path
    )
    with pytest.raises(ConfigError, match="unknown reward"):
        BatchedGainVecEnv(venv, reward="cost")


def test_sb3_vecenv_checker_style_rollout(short_path):
    from stable_baselines3.common.vec_env import VecEnv

    venv = make_vec_env("DeltaPID-v0", 2, {"waypoints": short_path})
    assert isinstance(venv, VecEnv)
    assert venv.observation_space.shape == (10,) and venv.action_space.shape == (3,)
    assert venv.get_attr("num_envs") == [2, 2]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


# ----------------------------------------------------------------------------- training
def _cfg(algo: str, short_path, seed: int = 0, timesteps: int = 128) -> TrainConfig:
    return TrainConfig(
        env_id="DeltaPID-v0",
        algo=algo,
        timesteps=timesteps,
        seed=seed,
        n_envs=16,
        env_kwargs={"waypoints": short_path},
    )


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_smoke_training_counts_every_episode(short_path, algo):
    res = train(_cfg(algo, short_path, timesteps=200))
    step = 32 if algo == "ppo" else 16
    assert res.episodes == (200 // step) * step == res.venv.n_episodes
    assert res.venv.trace[-1][0] == res.episodes
    assert np.isfinite(res.venv.best_cost)


def test_budget_below_one_update_is_a_clear_error(short_path):
    with pytest.raises(ConfigError, match="below one ppo update"):
        _cfg("ppo", short_path, timesteps=10).episodes()
    with pytest.raises(ConfigError, match="unknown algorithm"):
        TrainConfig(env_id="DeltaPID-v0", algo="dqn").validate()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_same_seed_gives_the_same_policy_and_evaluation(short_path, algo):
    task = DeltaProblem(waypoints=short_path)
    scen = ScenarioSet.from_env_seeds(task, [1_000_003, 1_000_004, 1_000_005])
    outs = []
    for seed in (3, 3, 4):
        res = train(_cfg(algo, short_path, seed=seed, timesteps=96))
        pol = SB3GainPolicy(res.model, res.venv.problem.space)
        outs.append((pol.actions(scen.observations), evaluate_policy(pol, task, scen).cost))
    np.testing.assert_array_equal(outs[0][0], outs[1][0])
    np.testing.assert_array_equal(outs[0][1], outs[1][1])
    assert not np.array_equal(outs[0][0], outs[2][0])


def test_saved_run_loads_and_predicts_the_same(short_path, tmp_path):
    res = train(_cfg("sac", short_path, timesteps=64), tmp_path)
    for name in ("model.zip", "config.json", "trace.jsonl"):
        assert (tmp_path / name).exists()
    model, cfg = load_run(tmp_path)
    assert cfg.algo == "sac" and cfg.timesteps == 64
    obs = np.tile(res.venv.problem.observe(res.venv.problem.default_context()), (2, 1))
    a1, _ = res.model.predict(obs, deterministic=True)
    a2, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)


def test_train_rl_cli_writes_model_config_and_heldout(wp_csv, tmp_path):
    out = tmp_path / "run"
    code = main(
        [
            "train-rl",
            "DeltaPID-v0",
            "--algo",
            "ppo",
            "--timesteps",
            "64",
            "--n-envs",
            "16",
            "--waypoints",
            str(wp_csv),
            "--n-eval",
            "2",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["episodes"] == 64 and meta["config"]["env_kwargs"]["waypoints"] == str(wp_csv)
    held = json.loads((out / "heldout.json").read_text())
    assert len(held["cost"]) == 2 and held["heldout_noise_seeds"] == heldout_noise_seeds(2).tolist()


# ----------------------------------------------------------------------------- evaluator
def test_fixed_gains_score_identically_to_pidgym_evaluate(wp_csv, tmp_path):
    from pidgym.systems.delta.path import Waypoints

    task = DeltaProblem(scenario="robust", waypoints=Waypoints.from_csv(wp_csv))
    pol = FixedGainsPolicy(PAPER, task.space, label="paper")
    for seed in (0, 7):
        js = tmp_path / f"eval{seed}.json"
        gains = ",".join(f"{k}={v}" for k, v in PAPER.items())
        assert (
            main(
                [
                    "evaluate",
                    "delta",
                    "--gains",
                    gains,
                    "--scenario",
                    "robust",
                    "--waypoints",
                    str(wp_csv),
                    "--seed",
                    str(seed),
                    "--json",
                    str(js),
                ]
            )
            == 0
        )
        rec = json.loads(js.read_text())
        ev = evaluate_policy(pol, task, ScenarioSet.fixed(task, [seed]))
        assert ev.cost[0] == rec["cost"]
        assert list(ev.batch.metrics["rms_joint_deg"][0]) == rec["metrics"]["rms_joint_deg"]


def test_fixed_exo_gains_score_identically_to_pidgym_evaluate_exo(tmp_path):
    g = {"kp1": 30.5, "ki1": 1.2, "kd1": 0.98, "kp2": 25.6, "ki2": 1.26, "kd2": 0.118}
    js = tmp_path / "exo.json"
    text = ",".join(f"{k}={v}" for k, v in g.items())
    assert main(["evaluate", "exo", "--gains", text, "--json", str(js)]) == 0
    rec = json.loads(js.read_text())
    task = ExoProblem(preset="default", test="step")
    ev = evaluate_policy(
        FixedGainsPolicy(list(g.values()), task.space), task, ScenarioSet.fixed(task, [0])
    )
    assert ev.cost[0] == rec["cost"]


def test_scenario_set_reproduces_env_resets(short_path):
    task = DeltaProblem(waypoints=short_path, randomize=True)
    scen = ScenarioSet.from_env_seeds(task, [3, 9])
    for j, s in enumerate((3, 9)):
        env = gym.make("DeltaPID-v0", waypoints=short_path, randomize=True)
        obs, info = env.reset(seed=s)
        np.testing.assert_array_equal(scen.observations[j], obs)
        assert scen.noise_seeds[j] == info["noise_seed"]
        _, r, _, _, _ = env.step(np.zeros(3, np.float32))
        zero = FixedGainsPolicy(task.space.from_action(np.zeros(3)), task.space)
        assert evaluate_policy(zero, task, scen.subset([j])).cost[0] == -r


def test_evaluate_many_equals_separate_evaluations(short_path):
    task = DeltaProblem(waypoints=short_path, randomize=True)
    scen = ScenarioSet.from_env_seeds(task, [1_000_003, 1_000_004, 1_000_005])
    pols = [
        FixedGainsPolicy(PAPER, task.space),
        FixedGainsPolicy([500.0, 5.0, 0.01], task.space),
        ContextTablePolicy(
            scen.observations,
            np.array([[900, 10, 0.02], [1e3, 20, 0.03], [2e3, 30, 0.04]]),
            task.space,
        ),
    ]
    many = evaluate_many(pols, task, scen)
    for p, ev in zip(pols, many, strict=True):
        single = evaluate_policy(p, task, scen)
        np.testing.assert_allclose(ev.cost, single.cost, rtol=1e-12)


def test_policies_as_sb3_predictors_and_bad_input():
    task = DeltaProblem()
    pol = FixedGainsPolicy(PAPER, task.space)
    obs = task.observe(task.default_context())
    act, state = pol.predict(obs)
    assert state is None and act.shape == (3,) and np.all(np.abs(act) <= 1)
    np.testing.assert_allclose(task.space.from_action(act), pol.value, rtol=1e-5)
    with pytest.raises(ConfigError, match="missing"):
        FixedGainsPolicy({"kp": 1.0}, task.space)
    with pytest.raises(ValueError, match="NaN"):
        FixedGainsPolicy([np.nan, 1.0, 0.1], task.space)
    table = ContextTablePolicy(obs[None], np.array([[1e3, 10.0, 0.02]]), task.space)
    with pytest.raises(KeyError, match="no gains"):
        table.gains(obs[None] + 1)
    other = ExoProblem()
    with pytest.raises(ConfigError, match="acts in"):
        evaluate_policy(pol, other, ScenarioSet.fixed(other, [0]))
