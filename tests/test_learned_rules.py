"""The contextual FOPTD problem ``foptd-rule`` behind the learned tuning rules."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.envs.gain_env import GainTuningEnv
from pidgym.problems import make_problem
from pidgym.systems.loop.evaluate import evaluate_loop
from pidgym.systems.loop.foptd_rule import EXCLUSION, K_RANGE, TAR_RANGE, TAU_RANGE, FOPTDPlant
from pidgym.systems.loop.spec import loop_from_tf


def test_gymnasium_and_sb3_checkers_pass():
    from gymnasium.utils.env_checker import check_env

    env = GainTuningEnv("foptd-rule")
    check_env(env, skip_render_check=True)
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(GainTuningEnv("foptd-rule"), warn=True)


def test_heldout_plants_are_never_training_plants():
    p = make_problem("foptd-rule")
    held = p.heldout_plants(60)
    assert [h.tau for h in held] == [h.tau for h in make_problem("foptd-rule").heldout_plants(60)]
    htau = np.array([h.tau for h in held])
    rng = np.random.default_rng(123)
    train = [p.draw_context(rng) for _ in range(3000)]
    ttau = np.array([t.tau for t in train])
    assert np.abs(ttau[:, None] - htau[None, :]).min() >= EXCLUSION
    for t in train:  # the documented ranges
        assert K_RANGE[0] <= t.K <= K_RANGE[1]
        assert TAU_RANGE[0] <= t.tau <= TAU_RANGE[1]
        assert TAR_RANGE[0] <= t.L + t.T <= TAR_RANGE[1] * (1 + 1e-12)


def test_normalised_iae_scales_to_the_physical_loop():
    # time scaling t' = t/(L+T): the physical loop, sampled at PERIOD (L+T), gives
    # IAE = K (L+T) IAE_n and the same Ms
    p = make_problem("foptd-rule")
    plant = FOPTDPlant(K=3.0, T=6.0, L=2.0)
    gn = np.array([[0.4, 0.5]])
    b = p.evaluate(gn, [plant], np.zeros(1))
    tar = plant.L + plant.T
    spec = loop_from_tf(([plant.K], [plant.T, 1.0]), structure="pi", delay=plant.L,
                        period=0.01 * tar, horizon=60.0 * tar, ms_max=1.4)  # fmt: skip
    r = evaluate_loop(spec, plant.to_physical(gn))
    assert r["metrics"]["iae"][0] == pytest.approx(plant.K * tar * b.metrics["iae_n"][0], rel=1e-9)
    assert r["metrics"]["ms"][0] == pytest.approx(b.metrics["ms"][0], rel=1e-6)
    np.testing.assert_allclose(plant.to_normalised(plant.to_physical(gn)), gn)


def test_ms_penalty_and_instability():
    p = make_problem("foptd-rule")
    plant = FOPTDPlant(1.0, 0.5, 0.5)
    b = p.evaluate(np.array([[0.2, 0.3], [5.0, 20.0]]), [plant] * 2, np.zeros(2))
    assert b.metrics["feasible"][0] == 1.0 and b.cost[0] == pytest.approx(b.metrics["iae_n"][0])
    assert b.diverged[1] and b.cost[1] == 100.0


def test_pid_normalisation_and_pi_limit():
    # PID: kd_n = K kd/(L+T) and Tf = TF_N (L+T) make the physical loop the normalised one in
    # time t/(L+T): IAE = K (L+T) IAE_n, same Ms; with kd = 0 the PID is the PI exactly
    from pidgym.systems.loop.foptd_rule import TF_N

    p = make_problem("foptd-rule", structure="pid")
    assert p.space.names == ("kp_n", "ki_n", "kd_n") and p.space.dim == 3
    plant = FOPTDPlant(K=0.5, T=3.0, L=1.0)
    gn = np.array([[0.6, 0.7, 0.15], [0.6, 0.7, 0.0]])
    b = p.evaluate(gn, [plant] * 2, np.zeros(2))
    tar = plant.L + plant.T
    spec = loop_from_tf(([plant.K], [plant.T, 1.0]), structure="pid", delay=plant.L,
                        period=0.01 * tar, horizon=60.0 * tar, tf=TF_N * tar,
                        ms_max=1.4)  # fmt: skip
    r = evaluate_loop(spec, plant.to_physical(gn))
    np.testing.assert_allclose(r["metrics"]["iae"], plant.K * tar * b.metrics["iae_n"], rtol=1e-9)
    np.testing.assert_allclose(r["metrics"]["ms"], b.metrics["ms"], rtol=1e-6)
    np.testing.assert_allclose(plant.to_normalised(plant.to_physical(gn)), gn)
    pi = make_problem("foptd-rule").evaluate(gn[1:, :2], [plant], np.zeros(1))
    assert b.metrics["iae_n"][1] == pytest.approx(pi.metrics["iae_n"][0], rel=1e-12)
    # the integrated error of a unit load step is IE = 1/ki (Åström & Hägglund 2006,
    # Advanced PID Control, load disturbance attenuation): IAE >= 1/ki_n, with equality for
    # these well-damped (non-oscillating) responses
    assert b.metrics["iae_n"] == pytest.approx([1 / 0.7, 1 / 0.7], rel=2e-3)


def test_pid_env_passes_the_checkers():
    from gymnasium.utils.env_checker import check_env

    env = GainTuningEnv("foptd-rule", structure="pid")
    assert env.action_space.shape == (3,)
    check_env(env, skip_render_check=True)
