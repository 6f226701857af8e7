"""A user's own loop through every pidgym tool: TOML spec, CLI, Python, env, optimisers, RL."""

from __future__ import annotations

import json
from pathlib import Path

import control
import gymnasium as gym
import numpy as np
import pytest

import pidgym  # noqa: F401  (registers the environments)
from pidgym.cli import main
from pidgym.optimizers import available_optimizers, minimize
from pidgym.problems import make_fitness, make_problem
from pidgym.systems.loop.problem import loop_problem

EXAMPLE = Path(__file__).resolve().parent.parent / "docs" / "examples" / "loop_4th_order.toml"


def _toml(tmp_path: Path, text: str) -> str:
    p = tmp_path / "loop.toml"
    p.write_text(text, encoding="utf-8")
    return str(p)


PI_TOML = """
[plant]
num = [1.0]
den = [1.0, 3.0, 3.0, 1.0]
[controller]
structure = "pi"
period = 0.01
[test]
kind = "load-step"
horizon = 30.0
[constraints]
ms_max = 1.6
"""


def test_evaluate_toml_agrees_with_python_control(tmp_path):
    """``pidgym evaluate loop.toml`` on a textbook PI loop: margins as python-control's."""
    spec = _toml(tmp_path, PI_TOML)
    out = tmp_path / "e.json"
    assert main(["evaluate", spec, "--gains", "kp=1.0,ki=0.4", "--json", str(out)]) == 0
    rec = json.loads(out.read_text())
    L = control.tf([1.0, 0.4], [1.0, 0.0]) * control.tf([1.0], [1.0, 3.0, 3.0, 1.0])
    gm, pm, _, _, wgc, _ = control.stability_margins(L)
    f = rec["frequency"]
    assert f["phase_margin_deg"] == pytest.approx(pm, rel=1e-3)
    assert f["crossover_rad_s"] == pytest.approx(wgc, rel=1e-3)
    assert f["gain_margin_db"] == pytest.approx(20 * np.log10(gm), rel=1e-3)
    S = control.feedback(1, L)
    w = np.logspace(-3, 2, 200_000)
    ms = np.max(np.abs(S(1j * w)))
    assert rec["metrics"]["ms"] == pytest.approx(ms, rel=1e-3)
    assert rec["metrics"]["iae"] > 0 and rec["feasible"] == (ms <= 1.6)


def test_tune_toml_writes_gains_by_name_and_meets_the_constraint(tmp_path):
    out = tmp_path / "t"
    args = ["tune", str(EXAMPLE), "--optimizer", "psode", "--budget", "600", "--seed", "0"]
    assert main([*args, "--out", str(out), "--no-progress", "--heldout", "0"]) == 0
    best = json.loads((out / "best.json").read_text())
    assert set(best["best_gains"]) == {"kp", "ki", "kd"}
    assert best["feasible"] and best["evaluate"]["metrics"]["ms"] <= 1.4 * 1.001
    assert best["evaluate"]["cost"] == pytest.approx(best["best_cost"])


def test_python_one_call_problem_every_optimizer_improves():
    G = control.tf([1.0], [1.0, 1.0])
    prob = loop_problem(G, structure="pi", delay=1.0, period=0.05, horizon=30.0, ms_max=1.4)
    f = make_fitness(prob, 0)
    x0 = prob.space.sample(np.random.default_rng(0), 20)
    cost0, viol0 = f(x0)
    builtin = ("pso", "de", "psode", "ga", "bas", "ibas")
    assert set(builtin) <= set(available_optimizers())
    for name in builtin:
        res = minimize(f, prob.space, name, budget=200, seed=1)
        assert res.feasible, name
        feas0 = cost0[(viol0 <= 0).all(axis=1)]
        assert res.best_f <= feas0.min(), name


def test_loop_env_with_a_user_problem_passes_the_checkers():
    from gymnasium.utils.env_checker import check_env

    prob = loop_problem(control.tf([2.0], [10.0, 1.0]), structure="pi", period=0.1, horizon=20.0)
    env = gym.make("LoopPID-v0", problem=prob)
    check_env(env.unwrapped, skip_render_check=True)
    venv = gym.make_vec(
        "LoopPID-v0", num_envs=4, vectorization_mode="vector_entry_point", problem=prob
    )
    venv.reset(seed=0)
    a = np.linspace(-1, 1, 8, dtype=np.float32).reshape(4, 2)
    _, rew, term, _, _ = venv.step(a)
    single = [gym.make("LoopPID-v0", problem=prob) for _ in range(4)]
    for k, e in enumerate(single):
        e.reset(seed=k)
        assert e.step(a[k])[1] == rew[k]
    assert term.all()


def test_toml_among_campaign_problems_and_report(tmp_path):
    from pidgym.tuning import CampaignSpec, run_campaign
    from pidgym.tuning.report import write_report

    spec = _toml(tmp_path, PI_TOML)
    cs = CampaignSpec.from_dict(
        {"problems": [spec, "loop"], "optimizers": ["de", "pso"], "seeds": 2, "budget": 60,
         "heldout": 0, "config": {"de": {"pop_size": 10}, "pso": {"pop_size": 10}}}
    )  # fmt: skip
    recs = run_campaign(cs, tmp_path / "c", executor="inprocess", progress=False)
    assert len(recs) == 8 and all(r["status"] == "ok" for r in recs)
    report = write_report(tmp_path / "c").read_text()
    assert f"## {spec}" in report and "## loop" in report and "response.png" in report


def test_bad_toml_is_a_one_line_error_naming_the_key(tmp_path, capsys):
    spec = _toml(tmp_path, PI_TOML.replace("structure", "strukture"))
    assert main(["evaluate", spec, "--gains", "kp=1,ki=1"]) == 2
    err = capsys.readouterr().err
    assert "strukture" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.rl
def test_rl_trains_on_a_user_loop(tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "rl"
    code = main(
        ["train-rl", "LoopPID-v0", "--algo", "ppo", "--timesteps", "64", "--n-envs", "16",
         "--n-eval", "2", "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert code == 0 and (out / "heldout.json").exists()
    assert make_problem("loop").space.names == ("kp", "ki")
