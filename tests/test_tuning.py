"""Tuning problems, single runs (``pidgym tune``): fitness, constraints, files, resume."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pidgym.cli import main
from pidgym.errors import ConfigError, UnknownNameError
from pidgym.options import parse_options
from pidgym.problems import evaluate_record, heldout_noise_seeds, heldout_scores, make_fitness
from pidgym.tuning import RunSpec, available_problems, make_problem, run_tuning
from pidgym.tuning.runner import deterministic_view, seed_sequences, tuning_noise_seed

# a 1-s path of three waypoints: simulations of it take milliseconds
SHORT_PATH = [[0.0, 0.0, 0.0, -0.508], [0.5, 0.05, 0.0, -0.6], [1.0, 0.0, 0.05, -0.6]]
PAPER_X = np.array([1853.4, 1073.7, 0.0413])


def fast_monje(**kw):
    return make_problem("delta-monje", constraints="deb", waypoints=SHORT_PATH, **kw)


def test_registry_lists_all_problems_and_rejects_unknown():
    names = available_problems()
    for n in (
        "delta-monje",
        "delta-tracking",
        "exo-fitness",
        "exo-fitness-both",
        "exo-fitness-paper",
    ):
        assert n in names
    with pytest.raises(UnknownNameError, match="did you mean 'delta-monje'"):
        make_problem("delta-monj")
    with pytest.raises(ConfigError, match="unknown option"):
        make_problem("delta-monje", bogus=1)
    with pytest.raises(ConfigError, match="constraints"):
        make_problem("delta-monje", constraints="maybe")


def test_delta_monje_fitness_matches_the_paper_numbers():
    p = make_problem("delta-monje", constraints="deb")
    J, V = make_fitness(p, 0)(PAPER_X[None, :])
    # notes §4.4: J = 3.408e-3 rad²·rad/s with Tf = Td/10 (eq. 23), all specs met
    assert J.shape == (1,) and V.shape == (1, 6)
    assert J[0] == pytest.approx(3.408e-3, rel=5e-3)
    assert np.all(V == 0)


def test_delta_monje_resample_mode_uses_the_cheap_constraint():
    p = make_problem("delta-monje")  # constraints="resample"
    assert p.constraint is not None and p.optimizer_defaults == {"max_resample": 50}
    X = p.space.sample(np.random.default_rng(1), 30)
    f = make_fitness(p, 0)(X)
    assert isinstance(f, np.ndarray) and f.shape == (30,)
    v = p.constraint(X)
    assert v.shape == (30, 6) and np.all(v >= 0)
    assert (v > 0).any(axis=1).mean() > 0.5  # most of the log box is infeasible
    # ms_max_db adds a peak-sensitivity column
    p2 = make_problem("delta-monje", ms_max_db=6.0)
    assert p2.constraint(X).shape == (30, 7)


def test_monje_cache_does_not_change_values():
    p = fast_monje()
    X = p.space.sample(np.random.default_rng(2), 12)
    a = p.monje_rows(X)
    b = p.monje_rows(X[::-1])
    fresh = fast_monje().monje_rows(X[::-1])
    np.testing.assert_array_equal(b[0], fresh[0])
    np.testing.assert_array_equal(b[1], fresh[1])
    np.testing.assert_array_equal(a[0][::-1], b[0])


def test_delta_tracking_batched_equals_single_and_skips_infeasible_rows():
    p = make_problem("delta-tracking", waypoints=SHORT_PATH, constraints="deb")
    fit = make_fitness(p, 123)
    X = np.vstack([PAPER_X, [1000.0, 2000.0, 0.055], [5.0, 0.02, 0.0002]])
    f, v = fit(X)
    assert np.all(v[:2] == 0) and (v[2] > 0).any()
    assert f[2] == 2000.0  # infeasible: not simulated, constant cost, ranked by violation
    for i in range(2):
        fi, _ = fit(X[i : i + 1])
        assert fi[0] == f[i]
    # a different noise seed changes the cost (the fitness really is noisy)
    f2, _ = make_fitness(p, 124)(X[:1])
    assert f2[0] != f[0]


def test_heldout_seeds_are_fixed_unseen_and_prefix_stable():
    a = heldout_noise_seeds(20, exclude=7)
    b = heldout_noise_seeds(25, exclude=7)
    assert len(set(a.tolist())) == 20 and 7 not in a
    np.testing.assert_array_equal(a, b[:20])
    excl = int(a[3])
    c = heldout_noise_seeds(20, exclude=excl)
    assert excl not in c


def test_seed_mapping_is_documented_spawn():
    opt, noise = seed_sequences(5)
    assert opt.entropy == 5 and opt.spawn_key == (0,)
    assert noise.spawn_key == (1,)
    assert tuning_noise_seed(5) == tuning_noise_seed(5) != tuning_noise_seed(6)


def test_parse_options_types():
    d = parse_options(["pop_size=30,chi=0.7", "topology=ring", "v_max=none", "sync=false"])
    assert d == {"pop_size": 30, "chi": 0.7, "topology": "ring", "v_max": None, "sync": False}
    with pytest.raises(ConfigError, match="twice"):
        parse_options("a=1,a=2")
    with pytest.raises(ConfigError, match="key=value"):
        parse_options("a")


def _spec(**kw) -> RunSpec:
    base = dict(
        problem="delta-monje",
        optimizer="de",
        seed=3,
        budget=120,
        config={"pop_size": 10},
        problem_options={"constraints": "deb", "waypoints": SHORT_PATH},
        heldout=3,
    )
    base.update(kw)
    return RunSpec(**base)


def test_run_tuning_writes_the_result_folder(tmp_path):
    rec = run_tuning(_spec(), tmp_path / "r")
    for name in ("best.json", "history.csv", "config.json", "checkpoint.npz"):
        assert (tmp_path / "r" / name).exists()
    best = json.loads((tmp_path / "r" / "best.json").read_text())
    assert best["n_evals"] == 120 and best["feasible"] is True
    assert set(best["best_gains"]) == {"kp", "ti", "td"}
    assert "provenance" in best and best["provenance"]["pidgym_version"]
    ev = best["evaluate"]  # the record `pidgym evaluate delta` writes
    for k in ("gains", "scenario", "seed", "cost", "diverged", "frequency", "metrics"):
        assert k in ev
    assert len(ev["metrics"]["rms_joint_deg"]) == 3
    assert best["heldout"]["n"] == 3 and len(best["heldout"]["scores"]) == 3
    rows = list(csv.DictReader(open(tmp_path / "r" / "history.csv")))
    assert len(rows) == rec["n_iters"] and int(rows[-1]["evaluations"]) == 120
    assert float(rows[-1]["best_cost"]) == rec["best_cost"]
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert cfg["optimizer"]["config"]["pop_size"] == 10 and cfg["seeds"]["run_seed"] == 3
    # finished: a second run without --resume/--force refuses, with --resume returns the record
    with pytest.raises(ConfigError, match="finished"):
        run_tuning(_spec(), tmp_path / "r")
    again = run_tuning(_spec(), tmp_path / "r", resume=True)
    assert deterministic_view(again) == deterministic_view(rec)
    with pytest.raises(ConfigError, match="different configuration"):
        run_tuning(_spec(budget=130), tmp_path / "r", resume=True)


def test_same_seed_same_result_other_seed_other_result(tmp_path):
    a = run_tuning(_spec(), tmp_path / "a")
    b = run_tuning(_spec(), tmp_path / "b")
    c = run_tuning(_spec(seed=4), tmp_path / "c")
    assert deterministic_view(a) == deterministic_view(b)
    assert a["best_x"] != c["best_x"]


def test_tune_cli_and_errors(tmp_path, capsys):
    args = [
        "tune",
        "delta-monje",
        "--optimizer",
        "pso",
        "--budget",
        "60",
        "--seed",
        "1",
        "--config",
        "pop_size=10",
        "--problem-option",
        "constraints=deb",
        "--heldout",
        "1",
        "--out",
        str(tmp_path / "t"),
        "--no-progress",
    ]
    assert main(args + ["--problem-option", f"waypoints={_csv_path(tmp_path)}"]) == 0
    out = capsys.readouterr().out
    assert "delta-monje/pso/s1" in out and "held-out" in out
    assert (
        main(
            [
                "tune",
                "delta-monje",
                "--optimizer",
                "pso",
                "--config",
                "popsize=10",
                "--out",
                str(tmp_path / "u"),
            ]
        )
        == 2
    )
    assert "did you mean 'pop_size'" in capsys.readouterr().err
    assert main(["tune", "no-such", "--optimizer", "pso", "--out", str(tmp_path / "v")]) == 2


def _csv_path(tmp_path: Path) -> Path:
    p = tmp_path / "short.csv"
    p.write_text("t,x,y,z\n" + "\n".join(",".join(map(str, r)) for r in SHORT_PATH) + "\n")
    return p


def test_tune_resume_after_sigkill_equals_uninterrupted(tmp_path):
    """Kill ``pidgym tune`` mid-run, resume it, compare with an uninterrupted run."""
    wp = _csv_path(tmp_path)
    common = [
        "delta-monje",
        "--optimizer",
        "pso",
        "--budget",
        "4000",
        "--seed",
        "2",
        "--problem-option",
        f"constraints=deb,waypoints={wp}",
        "--heldout",
        "2",
        "--checkpoint-every",
        "1",
        "--no-progress",
    ]
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pidgym", "tune", *common, "--out", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    ckpt = out / "checkpoint.npz"
    t0 = time.time()
    while not ckpt.exists() and proc.poll() is None and time.time() - t0 < 60:
        time.sleep(0.02)
    time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "best.json").exists(), "the run finished before it could be killed"
    assert main(["tune", *common, "--out", str(out), "--resume"]) == 0
    assert main(["tune", *common, "--out", str(tmp_path / "straight")]) == 0
    a = json.loads((out / "best.json").read_text())
    b = json.loads((tmp_path / "straight" / "best.json").read_text())
    assert a["timing"]["resumed"] is True
    assert deterministic_view(a) == deterministic_view(b)
    assert (out / "history.csv").read_text() == (tmp_path / "straight" / "history.csv").read_text()


# ------------------------------------------------------------------ exoskeleton problems
try:
    import pidgym.systems.exo.scenarios as exo
except ImportError:  # the Delta tests above still run
    exo = None


@pytest.mark.skipif(exo is None, reason="exoskeleton module not available")
def test_exo_problems_fitness_and_variants():
    p = make_problem("exo-fitness")
    assert p.space.dim == 6 and p.options["preset"] == "default"
    X = np.vstack([exo.paper_zn_gains(), p.space.sample(np.random.default_rng(0), 2)])
    f = make_fitness(p, 0)(X)
    assert f.shape == (3,) and np.all(np.isfinite(f))
    both = make_problem("exo-fitness-both")
    sin = make_problem("exo-fitness", test="sinusoid")
    fb = make_fitness(both, 0)(X[:1])
    fs = make_fitness(sin, 0)(X[:1])
    assert fb[0] == pytest.approx((f[0] + fs[0]) / 2, rel=1e-12)
    paper = make_problem("exo-fitness-paper")
    assert paper.options["preset"] == "paper"
    ho = heldout_scores(p, X[0], 3, 0)
    assert ho["n"] == 3 and ho["kind"] == "randomised scenarios"
    rec = evaluate_record(p, X[0], 0)
    assert rec["preset"] == "default" and rec["test"] == "step"
    assert len(rec["metrics"]["rmse_rad"]) == 2
