"""``pidgym campaign``: specs, campaign == tune, executors, atomic records, SIGKILL resume."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pidgym.cli import main
from pidgym.errors import ConfigError
from pidgym.options import Option
from pidgym.problems import register_problem
from pidgym.systems.delta.problem import DeltaProblem
from pidgym.tuning import RunSpec, run_tuning
from pidgym.tuning.campaign import CampaignSpec, run_campaign
from pidgym.tuning.campaign_spec import shipped_specs
from pidgym.tuning.executors import ray_available
from pidgym.tuning.records import RunStore
from pidgym.tuning.runner import deterministic_view

SHORT_PATH = [[0.0, 0.0, 0.0, -0.508], [0.5, 0.05, 0.0, -0.6], [1.0, 0.0, 0.05, -0.6]]

TINY = {
    "name": "tiny",
    "problems": ["delta-monje"],
    "optimizers": ["de", "pso"],
    "seeds": 2,
    "budget": 60,
    "heldout": 2,
    "config": {"de": {"pop_size": 10}, "pso": {"pop_size": 10}},
    "problem_options": {"delta-monje": {"constraints": "deb", "waypoints": SHORT_PATH}},
}

TINY_TOML = """
name = "tiny"
problems = ["delta-monje"]
optimizers = ["de", "pso"]
seeds = 2
budget = 60
heldout = 2
[config.de]
pop_size = 10
[config.pso]
pop_size = 10
[problem_options.delta-monje]
constraints = "deb"
waypoints = [[0.0, 0.0, 0.0, -0.508], [0.5, 0.05, 0.0, -0.6], [1.0, 0.0, 0.05, -0.6]]
"""


def views(records):
    return {r["run_id"]: deterministic_view(r) for r in records}


# ------------------------------------------------------------------------------ specs
def test_spec_parsing_and_errors(tmp_path):
    spec = CampaignSpec.from_dict(TINY)
    assert spec.seeds == (0, 1) and len(spec.runs()) == 4
    assert [r.run_id for r in spec.runs()][:2] == ["delta-monje/de/s0", "delta-monje/de/s1"]
    assert spec.with_seeds(5).seeds == (0, 1, 2, 3, 4)
    assert CampaignSpec.from_dict({**TINY, "seeds": [3, 9]}).seeds == (3, 9)
    minimal = CampaignSpec.from_dict(
        {"problems": ["delta-monje"], "optimizers": ["de"], "seeds": 1, "budget": 10}
    )
    assert minimal.heldout == 20 and minimal.max_iterations is None
    bad = [
        ({**TINY, "bugdet": 5}, "unknown key"),
        ({k: v for k, v in TINY.items() if k != "budget"}, "missing"),
        ({**TINY, "optimizers": ["dee"]}, "unknown optimizer"),
        ({**TINY, "problems": ["nope"]}, "unknown tuning problem"),
        ({**TINY, "seeds": 0}, "seeds"),
        ({**TINY, "seeds": [1, 1]}, "duplicates"),
        ({**TINY, "budget": 0}, "budget"),
        ({**TINY, "config": {"ga": {"pop_size": 4}}}, "not in optimizers"),
        ({**TINY, "config": {"de": {"popsize": 4}}}, "did you mean"),
        ({**TINY, "claim": {"winner": "ga"}}, "winner"),
    ]
    for d, msg in bad:
        with pytest.raises((ConfigError, KeyError), match=msg):
            CampaignSpec.from_dict(d)
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_TOML)
    assert CampaignSpec.load(p).to_dict() == CampaignSpec.from_dict(TINY).to_dict()
    # scenarios multiply the runs and become the problem option `scenario`
    sc = CampaignSpec.from_dict(
        {
            **TINY,
            "problems": ["delta-tracking"],
            "problem_options": {},
            "scenarios": ["nominal", "robust"],
        }
    )
    runs = sc.runs()
    assert len(runs) == 8 and runs[0].run_id == "delta-tracking@nominal/de/s0"
    assert runs[0].problem_options == {"scenario": "nominal"}
    assert str(runs[-1].relpath()) == "delta-tracking__robust/pso/seed0001"
    with pytest.raises(ConfigError, match="unknown Delta scenario|scenario"):
        CampaignSpec.from_dict({**TINY, "scenarios": ["moon"]})


def test_shipped_specs_are_valid():
    names = shipped_specs()
    assert {"delta-paper", "exo-paper", "all-optimizers"} <= set(names)
    d = CampaignSpec.load("delta-paper")
    assert d.optimizers == ("psode", "pso", "de") and d.max_iterations == 50
    assert all(d.config[o]["pop_size"] == 50 for o in d.optimizers)
    assert d.claim["winner"] == "psode"
    try:
        import pidgym.systems.exo.scenarios  # noqa: F401
    except ImportError:
        return
    e = CampaignSpec.load("exo-paper")
    assert e.optimizers == ("ga", "pso", "bas", "ibas") and e.max_iterations == 100
    CampaignSpec.load("all-optimizers")


# ------------------------------------------------------------------------------ campaign == tune
def test_campaign_run_equals_tune_and_resume_redoes_nothing(tmp_path, capsys):
    spec = CampaignSpec.from_dict(TINY)
    recs = run_campaign(spec, tmp_path / "c", executor="inprocess", progress=False)
    assert [r["status"] for r in recs] == ["ok"] * 4
    # the same run through `pidgym tune` (CLI) is bit-identical
    (tmp_path / "short.csv").write_text(
        "t,x,y,z\n" + "\n".join(",".join(map(str, r)) for r in SHORT_PATH)
    )
    one = RunSpec(**{**recs[3]["spec"]})
    tuned = run_tuning(one, tmp_path / "tune")
    assert deterministic_view(tuned) == deterministic_view(recs[3])
    assert (
        main(
            [
                "tune",
                "delta-monje",
                "--optimizer",
                "pso",
                "--seed",
                "1",
                "--budget",
                "60",
                "--heldout",
                "2",
                "--config",
                "pop_size=10",
                "--problem-option",
                "constraints=deb",
                "--problem-option",
                f"waypoints={tmp_path / 'short.csv'}",
                "--out",
                str(tmp_path / "cli"),
                "--no-progress",
            ]
        )
        == 0
    )
    cli = json.loads((tmp_path / "cli" / "best.json").read_text())
    for key in ("best_x", "best_cost", "history", "n_evals", "n_iters"):
        assert cli[key] == recs[3][key]
    assert cli["heldout"]["scores"] == recs[3]["heldout"]["scores"]
    # re-running resumes and redoes nothing
    mtime = (tmp_path / "c" / "runs.jsonl").stat().st_mtime_ns
    again = run_campaign(spec, tmp_path / "c", executor="inprocess", progress=False)
    assert views(again) == views(recs)
    assert (tmp_path / "c" / "runs.jsonl").stat().st_mtime_ns == mtime
    # more seeds: only the new runs are computed; other settings: refused
    more = run_campaign(spec.with_seeds(3), tmp_path / "c", executor="inprocess", progress=False)
    assert len(more) == 6 and len(RunStore(tmp_path / "c").records()) == 6
    with pytest.raises(ConfigError, match="different campaign"):
        run_campaign(
            CampaignSpec.from_dict({**TINY, "budget": 70}), tmp_path / "c", executor="inprocess"
        )
    # summary.csv mirrors runs.jsonl
    rows = list(csv.DictReader(open(tmp_path / "c" / "summary.csv")))
    assert sorted(r["run_id"] for r in rows) == sorted(r["run_id"] for r in more)
    assert all(int(r["n_evals"]) == 60 for r in rows)


def test_results_do_not_depend_on_executor_or_worker_count(tmp_path):
    """One worker in-process (runs in order) vs a 2-process pool (runs finish in any order)."""
    spec = CampaignSpec.from_dict({**TINY, "seeds": 3})
    a = run_campaign(spec, tmp_path / "in", executor="inprocess", progress=False)
    c = run_campaign(spec, tmp_path / "p2", executor="process", workers=2, progress=False)
    assert views(a) == views(c)
    assert len(views(a)) == 6
    # the records are appended in completion order, the returned list is in spec order
    assert [r["run_id"] for r in c] == [r.run_id for r in spec.runs()]


# ------------------------------------------------------------------------------ failures
class _Flaky(DeltaProblem):
    """delta-monje whose tuning evaluation raises for one seed's noise seed (to test error
    records)."""

    OPTIONS = DeltaProblem.OPTIONS.extend([Option("fail_noise_seed", int, -1, "test only")])

    def __init__(self, **kw):
        super().__init__(**kw)
        self.fail = self.options["fail_noise_seed"]

    def evaluate_objective(self, X, contexts, noise_seeds):
        if int(noise_seeds[0]) == self.fail:
            raise RuntimeError("simulated failure")
        return super().evaluate_objective(X, contexts, noise_seeds)


register_problem(
    "test-flaky",
    _Flaky,
    description="test only",
    defaults={"objective": "flat_phase_j", "constraints": "resample"},
)


def test_failing_run_is_recorded_and_campaign_goes_on(tmp_path):
    from pidgym.tuning.runner import tuning_noise_seed

    opts = {"constraints": "deb", "waypoints": SHORT_PATH, "fail_noise_seed": tuning_noise_seed(1)}
    spec = CampaignSpec.from_dict(
        {**TINY, "problems": ["test-flaky"], "problem_options": {"test-flaky": opts}}
    )
    recs = run_campaign(spec, tmp_path / "f", executor="inprocess", progress=False)
    status = {r["run_id"]: r["status"] for r in recs}
    assert status == {
        "test-flaky/de/s0": "ok",
        "test-flaky/de/s1": "error",
        "test-flaky/pso/s0": "ok",
        "test-flaky/pso/s1": "error",
    }
    err = next(r for r in recs if r["status"] == "error")
    assert "simulated failure" in err["error"] and "Traceback" in err["traceback"]
    # a plain re-run keeps the error records; --retry-errors replaces them (no duplicates)
    run_campaign(spec, tmp_path / "f", executor="inprocess", progress=False)
    assert len(RunStore(tmp_path / "f").records()) == 4
    run_campaign(spec, tmp_path / "f", executor="inprocess", progress=False, retry_errors=True)
    ids = [r["run_id"] for r in RunStore(tmp_path / "f").records()]
    assert len(ids) == 4 == len(set(ids))


def test_truncated_record_line_is_repaired_and_redone(tmp_path):
    spec = CampaignSpec.from_dict(TINY)
    full = run_campaign(spec, tmp_path / "t", executor="inprocess", progress=False)
    path = tmp_path / "t" / "runs.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])  # a crash mid-write
    assert len(RunStore(tmp_path / "t").records()) == 3
    again = run_campaign(spec, tmp_path / "t", executor="inprocess", progress=False)
    assert views(again) == views(full)
    assert path.read_text().endswith("\n") and len(path.read_text().splitlines()) == 4
    for line in path.read_text().splitlines():
        json.loads(line)


# ------------------------------------------------------------------------------ SIGKILL
def test_sigkill_of_a_running_campaign_then_resume_equals_uninterrupted(tmp_path):
    spec_path = tmp_path / "kill.toml"
    spec_path.write_text(
        TINY_TOML.replace("seeds = 2", "seeds = 3").replace(
            "budget = 60", "budget = 600\ncheckpoint_every = 1"
        )
    )
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "pidgym",
        "campaign",
        str(spec_path),
        "--out",
        str(out),
        "--executor",
        "process",
        "--workers",
        "2",
        "--no-progress",
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    runs = out / "runs.jsonl"

    def mid_run() -> bool:  # a finished record and a run with a checkpoint but no result
        if not runs.exists() or not runs.read_text().strip():
            return False
        return any(
            not (c.parent / "best.json").exists() for c in (out / "runs").rglob("checkpoint.npz")
        )

    t0 = time.time()
    while proc.poll() is None and time.time() - t0 < 120 and not mid_run():
        time.sleep(0.01)
    assert proc.poll() is None, f"campaign ended before the kill: {proc.stderr.read()!r}"
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers
    proc.wait()
    n_before = len(RunStore(out).records())
    assert 1 <= n_before < 6
    assert (
        main(
            [
                "campaign",
                str(spec_path),
                "--out",
                str(out),
                "--executor",
                "inprocess",
                "--no-progress",
            ]
        )
        == 0
    )
    resumed = RunStore(out).records()
    ids = [r["run_id"] for r in resumed]
    assert len(ids) == 6 == len(set(ids))  # nothing lost, nothing duplicated
    straight = run_campaign(
        CampaignSpec.load(spec_path), tmp_path / "straight", executor="inprocess", progress=False
    )
    assert views(resumed) == views(straight)
    assert any(r["timing"]["resumed"] for r in resumed), "no run was interrupted mid-way"


# ------------------------------------------------------------------------------ Ray
@pytest.mark.skipif(not ray_available(), reason='Ray is not installed (pip install "pidgym[ray]")')
def test_ray_executor_on_a_local_instance(tmp_path):
    import ray

    spec = CampaignSpec.from_dict(TINY)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        r = run_campaign(spec, tmp_path / "ray", executor="ray", progress=False)
    finally:
        ray.shutdown()
    a = run_campaign(spec, tmp_path / "in", executor="inprocess", progress=False)
    assert views(r) == views(a)


def test_cli_campaign_list_and_bad_executor_args(tmp_path, capsys):
    assert main(["campaign", "--list"]) == 0
    assert "delta-paper" in capsys.readouterr().out
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_TOML)
    assert (
        main(
            [
                "campaign",
                str(p),
                "--out",
                str(tmp_path / "x"),
                "--executor",
                "inprocess",
                "--address",
                "auto",
            ]
        )
        == 2
    )
    assert main(["campaign", "no-such-spec", "--out", str(tmp_path / "y")]) == 2
    _ = np  # numpy imported for helpers


def test_run_paper_tuning_returns_best_and_median_runs(tmp_path, monkeypatch):
    from pidgym.tuning import campaign as camp

    loaded = []

    def fake_load(name):  # the shipped spec's name, a tiny stand-in campaign
        loaded.append(name)
        return CampaignSpec.from_dict(TINY)

    monkeypatch.setattr(camp.CampaignSpec, "load", staticmethod(fake_load))
    res = camp.run_shipped_campaign("delta-paper", tmp_path / "p", seeds=3, executor="inprocess")
    assert loaded == ["delta-paper"]
    assert len(res["records"]) == 6 and set(res["best"]) == set(res["median"]) == {"de", "pso"}
    for o, b in res["best"].items():
        keys = sorted(
            (not r["feasible"], r["best_cost"]) for r in res["records"] if r["optimizer"] == o
        )
        assert (not b["feasible"], b["best_cost"]) == keys[0]  # feasible first, then cost
        m = res["median"][o]
        assert (not m["feasible"], m["best_cost"]) == keys[1]
    assert res["report"].exists()
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="moon"):
        camp.run_shipped_campaign("moon", tmp_path / "q")
