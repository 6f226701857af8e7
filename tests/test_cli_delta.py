"""`pidgym evaluate delta` / `reproduce delta` through the real command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pidgym.cli import main

SHORT_CSV = "t,x,y,z\n0,0,0,-0.508\n0.5,0.1,0,-0.6\n1.0,0,0.1,-0.55\n"


@pytest.fixture
def short_csv(tmp_path: Path) -> Path:
    p = tmp_path / "path.csv"
    p.write_text(SHORT_CSV)
    return p


def test_evaluate_writes_the_documented_json(tmp_path, short_csv, capsys):
    out = tmp_path / "r.json"
    code = main(
        [
            "evaluate",
            "delta",
            "--gains",
            "kp=1853.4,ti=1073.7,td=0.0413,tf=0.0041",
            "--scenario",
            "robust",
            "--waypoints",
            str(short_csv),
            "--seed",
            "3",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    assert "RMS joint error" in capsys.readouterr().out
    rec = json.loads(out.read_text())
    for key in (
        "gains",
        "scenario",
        "seed",
        "cost",
        "diverged",
        "frequency",
        "metrics",
        "provenance",
    ):
        assert key in rec
    f = rec["frequency"]
    assert f["phase_margin_deg"] == pytest.approx(55.02, abs=0.05)
    assert f["crossover_rad_s"] == pytest.approx(76.59, abs=0.05)
    assert f["max_t_db"] == pytest.approx(-17.07, abs=0.05)
    assert f["max_s_db"] == pytest.approx(-25.62, abs=0.05)
    assert set(f["violations"]) == {
        "stability",
        "pm",
        "wcg_below",
        "wcg_above",
        "t_noise",
        "s_disturbance",
    }
    for key in (
        "rms_joint_deg",
        "max_joint_deg",
        "rms_cartesian_mm",
        "max_cartesian_mm",
        "peak_torque_nm",
    ):
        assert len(rec["metrics"][key]) == 3
    assert rec["seed"] == 3 and rec["diverged"] is False
    assert rec["provenance"]["pidgym_version"]


def test_parallel_form_and_payload(tmp_path, short_csv):
    out = tmp_path / "r.json"
    code = main(
        [
            "evaluate",
            "delta",
            "--form",
            "parallel",
            "--gains",
            "kp=583.42,ki=3012.1,kd=40.5073,tf=0.0069",
            "--scenario",
            "nominal",
            "--payload",
            "0.5",
            "--no-feedforward",
            "--waypoints",
            str(short_csv),
            "--json",
            str(out),
        ]
    )
    assert code == 0
    rec = json.loads(out.read_text())
    assert rec["gains"]["ki"] == pytest.approx(3012.1)
    assert rec["scenario"]["plant_masses_kg"]["m4"] == 0.5
    assert rec["scenario"]["model_masses_kg"]["m4"] == 0.1
    assert rec["scenario"]["feedforward"] is False
    assert rec["frequency"]["violations"]["wcg_below"] > 0


def test_diverging_gains_give_null_metrics_with_reasons(tmp_path, short_csv):
    out = tmp_path / "r.json"
    code = main(
        [
            "evaluate",
            "delta",
            "--gains",
            "kp=1e4,ti=0.01,td=1e-4",
            "--scenario",
            "robust",
            "--waypoints",
            str(short_csv),
            "--json",
            str(out),
        ]
    )
    assert code == 0
    text = out.read_text()
    assert "NaN" not in text
    rec = json.loads(text)
    assert rec["diverged"] is True
    assert rec["metrics"]["rms_joint_deg"] is None
    assert "diverged" in rec["metrics"]["rms_joint_deg_reason"]
    assert 1000 <= rec["cost"] <= 2000


@pytest.mark.parametrize(
    ("gains", "message"),
    [
        ("kp=nan,ti=1,td=0.1", "kp"),
        ("kp=100,ti=-1,td=0.1", "ti"),
        ("kp=100,ti=1", "missing"),
        ("kp=100,ti=1,td=0.1,foo=2", "unknown"),
        ("kp=abc,ti=1,td=0.1", "non-numeric"),
    ],
)
def test_bad_gains_are_clear_errors(gains, message, capsys):
    code = main(["evaluate", "delta", "--gains", gains])
    assert code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("csv", "message"),
    [
        ("t,x,y,z\n0,0,0,-0.508\n1,0,0,-2.0\n", "workspace"),
        ("time,x,y,z\n0,0,0,-0.5\n1,0,0,-0.6\n", "header"),
        ("t,x,y,z\n0,0,0,-0.5\n0,0,0,-0.6\n", "strictly increase"),
        ("t,x,y,z\n0,0,0,-0.5\n", "2"),
    ],
)
def test_bad_waypoints_are_clear_errors(tmp_path, csv, message, capsys):
    p = tmp_path / "w.csv"
    p.write_text(csv)
    code = main(
        ["evaluate", "delta", "--gains", "kp=1853.4,ti=1073.7,td=0.0413", "--waypoints", str(p)]
    )
    assert code == 2
    assert message in capsys.readouterr().err


def test_python_dash_m_works():
    out = subprocess.run(
        [sys.executable, "-m", "pidgym", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("pidgym ")


@pytest.mark.slow
def test_reproduce_delta_prints_tables_and_writes_figures(tmp_path, capsys):
    code = main(["reproduce", "delta", "--out", str(tmp_path)])
    assert code == 0
    text = capsys.readouterr().out
    assert "paper Table VI" in text and "paper Table IV" in text
    for fig in (
        "fig6_bode.png",
        "fig7_T.png",
        "fig8_S.png",
        "fig9_cartesian_reference.png",
        "fig10_joint_reference.png",
        "fig13_cartesian_error_robust.png",
        "fig14_joint_error_robust.png",
    ):
        assert (tmp_path / fig).stat().st_size > 10_000
    rec = json.loads((tmp_path / "delta_reproduction.json").read_text())
    robust = [r for r in rec["records"] if r["case"] == "robust"]
    assert len(robust) == 2
