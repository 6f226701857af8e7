"""Loop spec parsing/validation and the batched evaluate_loop entry point."""

from __future__ import annotations

import tomllib

import control
import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.optimizers import SearchSpace
from pidgym.systems.loop.evaluate import PENALTY, evaluate_loop, space, violation_names
from pidgym.systems.loop.spec import load_loop_spec, loop_from_tf, parse_loop_spec

EXAMPLE = """
[plant]
num = [1.0]
den = [1.0, 4.0, 6.0, 4.0, 1.0]   # descending powers of s
delay = 0.0

[controller]
structure = "pid"
form = "parallel"
filter = "derivative"
tf = 0.1
period = 0.01
b = 1.0
c = 0.0
u_min = -10.0
u_max = 10.0

[bounds]
kp = [0.001, 20.0]

[test]
kind = "both"
horizon = 60.0
noise = 0.0

[objective]
kind = "iae"

[constraints]
ms_max = 1.4
gm_min_db = 6.0
pm_min_deg = 45.0
overshoot_max = 20.0
sampled = false
"""


def test_example_file_parses(tmp_path):
    f = tmp_path / "loop.toml"
    f.write_text(EXAMPLE)
    spec = load_loop_spec(f)
    assert spec.gain_names == ("kp", "ki", "kd")
    assert spec.bounds["kp"] == (0.001, 20.0) and spec.bounds["ki"] == (1e-4, 1e4)
    assert spec.controller.tf == 0.1 and spec.controller.u_max == 10.0
    assert spec.constraints == {"ms_max": 1.4, "gm_min_db": 6.0, "pm_min_deg": 45.0,
                                "overshoot_max": 20.0}  # fmt: skip
    sp = space(spec)
    assert isinstance(sp, SearchSpace) and sp.names == ("kp", "ki", "kd") and all(sp.log)
    np.testing.assert_allclose(spec.plant.frequency_response([1.0]),
                               control.tf([1], [1, 4, 6, 4, 1])(1j))  # fmt: skip


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (("[test]", "[test]\nhorizn = 3.0"), "test.horizn"),
        (('kind = "iae"', 'kind = "iaee"'), "objective.kind"),
        (("ms_max = 1.4", "ms_max = 1.4\nfoo_max = 2"), "constraints.foo_max"),
        (("tf = 0.1\n", ""), "controller.tf"),
        (("period = 0.01", 'period = "fast"'), "controller.period"),
        (("kp = [0.001, 20.0]", "kp = [20.0, 0.001]"), "bounds.kp"),
        (("kp = [0.001, 20.0]", "ti = [1.0, 2.0]"), "bounds.ti"),
        (('kind = "both"', 'kind = "load-step"'), "overshoot_max"),
        (("delay = 0.0", "delay = -1.0"), "delay"),
        (("u_min = -10.0", "u_min = 20.0"), "u_min"),
        (('structure = "pid"', 'structure = "pd"'), "structure"),
    ],
)
def test_bad_specs_name_the_key(edit, match):
    text = EXAMPLE.replace(*edit)
    with pytest.raises(ConfigError, match=match):
        parse_loop_spec(tomllib.loads(text))


def test_loop_from_tf_equals_the_toml_spec():
    G = control.tf([1], [1, 4, 6, 4, 1])
    a = loop_from_tf(G, structure="pid", tf=0.1, period=0.01, horizon=60.0, test="both",
                     u_min=-10.0, u_max=10.0, bounds={"kp": (0.001, 20.0)}, ms_max=1.4,
                     gm_min_db=6.0, pm_min_deg=45.0, overshoot_max=20.0)  # fmt: skip
    b = parse_loop_spec(tomllib.loads(EXAMPLE))
    X = np.array([[0.8, 0.4, 0.6], [3.0, 2.0, 0.1]])
    ra, rb = evaluate_loop(a, X), evaluate_loop(b, X)
    np.testing.assert_allclose(ra["cost"], rb["cost"], rtol=1e-12)
    np.testing.assert_allclose(ra["violations"], rb["violations"], rtol=1e-12)
    assert a.bounds == b.bounds and a.log == b.log
    with pytest.raises(ConfigError, match="unknown constraint"):
        loop_from_tf(G, ms_mx=1.4)


def test_evaluate_loop_costs_violations_and_metrics():
    G = control.tf([1], [1, 4, 6, 4, 1])
    spec = loop_from_tf(G, structure="pi", period=0.01, horizon=60.0, ms_max=1.4, pm_min_deg=45)
    X = np.array([[0.43, 0.19], [0.8, 0.5], [5.0, 5.0]])  # feasible, Ms too high, unstable
    r = evaluate_loop(spec, X)
    assert r["violation_names"] == violation_names(spec) == ("stability", "ms_max", "pm_min_deg")
    V, m = r["violations"], r["metrics"]
    assert V.shape == (3, 3) and np.all(V >= 0) and np.all(np.isfinite(r["cost"]))
    assert np.all(V[0] == 0) and m["ms"][0] <= 1.4
    assert V[1, 0] == 0 and V[1, 1] == pytest.approx(m["ms"][1] - 1.4) and V[1, 1] > 0
    assert V[2, 0] > 0 and not m["stable"][2] and "unstable" in r["reasons"][2]
    # load IAE of a PI loop without overshoot is close to 1/ki (integral of the error = 1/ki)
    assert m["iae"][0] == pytest.approx(1 / 0.19, rel=0.05)
    for k in ("iae", "ise", "itae", "ms", "mt", "gain_margin_db", "phase_margin_deg",
              "crossover_rad_s", "noise_gain", "settling_time_s", "peak_u", "rms_u"):  # fmt: skip
        assert m[k].shape == (3,)
    rec = evaluate_loop(spec, X[:1], record=True)["series"]["load"]
    assert rec["y"].shape == (1, 6001) and rec["t"][-1] == pytest.approx(60.0)
    assert np.trapezoid(np.abs(rec["y"][0]), rec["t"]) == pytest.approx(m["iae"][0], rel=1e-12)
    fast = evaluate_loop(spec, X, full=False)
    np.testing.assert_allclose(fast["cost"], r["cost"])
    np.testing.assert_allclose(fast["violations"], r["violations"])
    assert np.isnan(fast["metrics"]["mt"]).all()


def test_diverged_rows_get_the_finite_penalty():
    spec = loop_from_tf(control.tf([1], [1, 4, 6, 4, 1]), structure="pi", period=0.05,
                        horizon=400.0)  # fmt: skip
    r = evaluate_loop(spec, np.array([[20.0, 10.0]]))
    assert r["metrics"]["diverged"][0] and r["cost"][0] == PENALTY
    assert r["violations"][0, 0] > 0 and "diverged" in r["reasons"][0]


def test_per_row_plants_and_noise_seeds():
    from pidgym.analysis.lti import as_lti_plant

    G = control.tf([1], [1, 4, 6, 4, 1])
    spec = loop_from_tf(G, structure="pi", period=0.02, horizon=40.0, noise=0.01, ms_max=2.0)
    p1, p2 = as_lti_plant(G), as_lti_plant(G * 1.5, delay=0.3)
    X = np.array([[0.43, 0.19]] * 4)
    r = evaluate_loop(spec, X, noise_seeds=[0, 0, 1, 1], plants=[p1, p2, p1, p2])
    ms = r["metrics"]["ms"]
    assert ms[0] == ms[2] and ms[1] == ms[3] and ms[1] > ms[0]
    assert r["metrics"]["tv_u"][0] != r["metrics"]["tv_u"][2]
    with pytest.raises(ConfigError, match="noise_seeds"):
        evaluate_loop(spec, X)


def test_the_spec_file_in_docs_parses():
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parent.parent / "docs" / "loops.md"
    block = re.findall(r"```toml\n(.*?)```", doc.read_text(encoding="utf-8"), flags=re.S)[0]
    spec = parse_loop_spec(tomllib.loads(block))
    assert spec.gain_names == ("kp", "ki", "kd") and spec.constraints == {"ms_max": 1.4}


def test_a_nonlinear_model_spec_is_evaluated_around_its_operating_point():
    from pidgym.systems.loop.ode_examples import two_tank
    from pidgym.systems.loop.ode_plant import linearize

    text = """
    [plant]
    model = "pidgym.systems.loop.ode_examples:two_tank"
    [controller]
    structure = "pi"
    period = 0.5
    [test]
    kind = "setpoint-step"
    horizon = 150.0
    setpoint_amplitude = 0.01
    [constraints]
    ms_max = 1.6
    """
    spec = parse_loop_spec(tomllib.loads(text.replace("\n    ", "\n")))
    assert spec.plant is None and spec.model.name == "two-tank"
    X = np.array([[60.0, 2.0], [200.0, 20.0]])
    r = evaluate_loop(spec, X, ode_backend="numpy")
    lin = loop_from_tf(linearize(two_tank()), structure="pi", period=0.5, horizon=150.0,
                       test="setpoint-step", amplitudes=(1.0, 0.01), ms_max=1.6)  # fmt: skip
    rl = evaluate_loop(lin, X)
    np.testing.assert_allclose(r["metrics"]["ms"], rl["metrics"]["ms"], rtol=1e-12)
    # 1 cm on a 17.5 cm level: close to the linearised loop, not equal (Torricelli)
    np.testing.assert_allclose(r["cost"], rl["cost"], rtol=0.1)
    assert not np.allclose(r["cost"], rl["cost"], rtol=1e-4)
    assert r["violations"].shape == (2, 2)
    with pytest.raises(ConfigError, match="cannot be imported"):
        parse_loop_spec(tomllib.loads(text.replace("\n    ", "\n").replace("two_tank", "nope")))


def test_a_discrete_plant_at_the_control_period_equals_its_continuous_original():
    G = control.tf([1], [1, 4, 6, 4, 1])
    h = 0.05
    kw = dict(structure="pid", tf=0.2, period=h, horizon=30.0, test="both", sampled=True,
              ms_max=1.5, gm_min_db=6.0)  # fmt: skip
    a = loop_from_tf(control.c2d(G, h, "zoh"), delay=0.2, **kw)
    b = loop_from_tf(G, delay=0.2, **kw)
    X = np.array([[0.8, 0.4, 0.6], [1.5, 0.6, 1.0]])
    ra, rb = evaluate_loop(a, X), evaluate_loop(b, X)
    for k in ("iae", "ise", "ms", "mt", "gain_margin_db", "phase_margin_deg", "spectral_radius"):
        np.testing.assert_allclose(ra["metrics"][k], rb["metrics"][k], rtol=1e-7)
    np.testing.assert_allclose(ra["violations"], rb["violations"], rtol=1e-7, atol=1e-12)


def test_loop_fitness_draws_noise_seeds_from_the_generator():
    from pidgym.systems.loop.evaluate import loop_fitness

    spec = loop_from_tf(control.tf([1], [1, 4, 6, 4, 1]), structure="pi", period=0.05,
                        horizon=20.0, noise=0.01, ms_max=1.4)  # fmt: skip
    with pytest.raises(ConfigError, match="rng"):
        loop_fitness(spec)
    X = np.array([[0.43, 0.19]] * 3)
    f1, v1 = loop_fitness(spec, np.random.default_rng(5))(X)
    f2, v2 = loop_fitness(spec, np.random.default_rng(5))(X)
    np.testing.assert_array_equal(f1, f2)
    assert len(set(f1.tolist())) == 3  # a different noise draw per row
    assert v1.shape == (3, 2) and np.all(v1 == 0)
