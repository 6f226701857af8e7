"""compare-rl: lockstep optimiser runs, checkpoints, the comparison files and the report section."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from pidgym.cli import main  # noqa: E402
from pidgym.errors import ConfigError  # noqa: E402
from pidgym.optimizers import minimize  # noqa: E402
from pidgym.problems import context_fitness  # noqa: E402
from pidgym.rl.compare import (  # noqa: E402
    CompareConfig,
    OptimizerRun,
    checkpoints,
    optimizer_config,
    run_lockstep,
    summarize,
)
from pidgym.rl.report import write_rl_report_section  # noqa: E402
from pidgym.systems.delta.problem import DeltaProblem  # noqa: E402

pytestmark = pytest.mark.rl


def test_checkpoints_are_multiples_of_64_within_the_budget():
    c = checkpoints(2500)
    assert c[0] == 64 and c[-1] == 2496 and all(x % 64 == 0 for x in c)
    assert c == sorted(set(c))
    assert checkpoints(64) == [64]


def test_lockstep_runs_equal_separate_minimize_calls(short_path):
    task = DeltaProblem(waypoints=short_path, frequency=False)
    ctx = task.default_context()
    runs = [OptimizerRun("psode", 1, ctx, 3, 70), OptimizerRun("ibas", 2, ctx, 3, 20)]
    run_lockstep(task, runs)
    for r in runs:
        ref = minimize(
            context_fitness(task, ctx, 3),
            task.space,
            r.name,
            budget=r.budget,
            seed=r.seed,
            config=optimizer_config(r.name, r.budget),
            progress=False,
        )
        assert r.n_evals == ref.n_evals == r.budget
        np.testing.assert_array_equal(r.best_of_first(r.budget), ref.best_x)
        assert r.opt.result.best_f == ref.best_f


def test_bad_comparison_configs_raise():
    with pytest.raises(ConfigError, match="setting"):
        CompareConfig(env_id="DeltaPID-v0", setting="sometimes").validate()
    with pytest.raises(ConfigError, match="optimizer"):
        CompareConfig(env_id="DeltaPID-v0", optimizers=("nelder",)).validate()
    with pytest.raises(ConfigError, match="RL algorithm"):
        CompareConfig(env_id="DeltaPID-v0", algos=("dqn",)).validate()
    with pytest.raises(ConfigError, match="budget"):
        CompareConfig(env_id="DeltaPID-v0", budget=10).validate()


@pytest.fixture(scope="module")
def tiny_comparison(tmp_path_factory, short_path):
    out = tmp_path_factory.mktemp("cmp")
    wp = out / "wp.csv"
    wp.write_text(
        "t,x,y,z\n"
        + "\n".join(
            ",".join(repr(float(v)) for v in (t, *p))
            for t, p in zip(short_path.times, short_path.points, strict=True)
        )
        + "\n"
    )
    code = main(
        [
            "compare-rl",
            "DeltaPID-v0",
            "--waypoints",
            str(wp),
            "--algos",
            "ppo",
            "--optimizers",
            "psode",
            "--seeds",
            "2",
            "--budget",
            "64",
            "--n-eval",
            "2",
            "--per-context-budget",
            "32",
            "--n-envs",
            "16",
            "--setting",
            "both",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    return out


def test_comparison_writes_every_file_and_counts_budgets(tiny_comparison):
    out = tiny_comparison
    for setting in ("fixed", "randomized"):
        stem = f"rl_compare_deltapid_{setting}"
        for suffix in (".json", "_curves.csv", "_curves.png", "_table.md"):
            assert (out / f"{stem}{suffix}").exists()
        res = json.loads((out / f"{stem}.json").read_text())
        methods = res["methods"]
        assert methods["ppo"]["episodes"] == [64, 64]
        for data in methods.values():
            assert len(data["runs"]) == 2
            for r in data["runs"]:
                assert max(r["episodes"]) <= 64
                assert all(len(c) == 2 for c in r["cost"])
        if setting == "randomized":
            pc = methods["psode (per context)"]
            assert pc["runs"][0]["episodes"] == [2 * 32]  # two contexts x 32 evaluations
            assert "psode (one set)" in methods
        else:
            assert "ppo (best seen)" in methods and "psode" in methods
        summ = summarize(res)
        assert summ == json.loads(json.dumps(res["summary"]))
        assert summ["reference"]["method"].startswith("psode")


def test_report_section_lists_both_settings_and_links_figures(tiny_comparison):
    md = write_rl_report_section(tiny_comparison)
    assert md.startswith("## RL baseline vs optimisers")
    assert "### DeltaPID-v0, fixed scenario" in md and "### DeltaPID-v0, randomized scenario" in md
    assert md.index("fixed scenario") < md.index("randomized scenario")
    assert "(rl_compare_deltapid_fixed_curves.png)" in md
    (tiny_comparison / "rl_compare_deltapid_fixed_curves.png").unlink()
    write_rl_report_section(tiny_comparison)
    assert (tiny_comparison / "rl_compare_deltapid_fixed_curves.png").exists()


def test_report_section_is_empty_without_comparisons(tmp_path):
    (tmp_path / "rl_compare_broken_fixed.json").write_text("{not json")
    assert write_rl_report_section(tmp_path) == ""
