"""The row-block Delta kernel (issue 17): polynomial sin/cos, in-kernel noise and metrics,
time series only on request, memory flat in the batch size.

Independent facts: the C library's ``sin``/``cos`` (``math``), numpy's own
``default_rng(seed).uniform`` stream, the previous one-row-at-a-time kernel
(``scripts/delta_row_kernels.py``, pre-drawn noise) and the numpy metrics.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pidgym.sim.sincos import sincos as _sincos
from pidgym.systems.delta import simulate as sd
from pidgym.systems.delta.episode import gains_from_vectors, numpy_tracking_metrics
from pidgym.systems.delta.noise import pcg64_states, pcg64_uniform
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.robot import DeltaParams, stack_params
from pidgym.systems.delta.scenarios import make_scenario

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), "scripts"))
import delta_row_kernels as previous  # noqa: E402

PATH = Waypoints(
    times=[0.0, 0.1, 0.2], points=[[0.0, 0.0, -0.508], [0.04, 0.0, -0.58], [0.0, 0.03, -0.55]]
)
X = np.array(
    [
        [1853.4, 1.73, 0.0413],
        [900.0, 0.5, 0.02],
        [9000.0, 0.02, 0.9],  # diverges
        [3000.0, 5.0, 0.06],
        [50.0, 100.0, 1e-4],
        [1500.0, 2.0, 0.03],
        [700.0, 3.0, 0.02],
        [2500.0, 0.8, 0.05],
        [1200.0, 1.1, 0.01],
        [400.0, 20.0, 0.08],
    ]
)


def test_polynomial_sincos_is_within_two_ulp_of_the_c_library():
    xs = np.concatenate(
        [np.linspace(-7.0, 7.0, 20001), np.random.default_rng(3).uniform(-100, 100, 5000)]
    )
    worst = 0.0
    for x in xs:
        s, c = _sincos(float(x))
        es = abs(s - math.sin(x)) / math.ulp(abs(math.sin(x)))
        ec = abs(c - math.cos(x)) / math.ulp(abs(math.cos(x)))
        worst = max(worst, es, ec)
        assert abs(s - math.sin(x)) <= 2.3e-16 and abs(c - math.cos(x)) <= 2.3e-16, x
    assert worst <= 2.0
    for bad in (math.nan, math.inf, -math.inf):
        assert all(math.isnan(v) for v in _sincos(bad))
    assert _sincos(0.0) == (0.0, 1.0)


def test_in_kernel_noise_is_numpys_default_rng_stream():
    seeds = [0, 7, 2**40 + 3]
    st = pcg64_states(seeds, [True, True, True])
    for i, s in enumerate(seeds):
        a = 1e-3 * (i + 1)
        want = np.random.default_rng(s).uniform(-a, a, size=(40, 3)).ravel()
        got = np.array([pcg64_uniform(st, i, a) for _ in range(want.size)])
        np.testing.assert_array_equal(got, want)
    assert not pcg64_states([5], [False]).any()


@pytest.mark.parametrize(
    "over",
    [
        dict(plant=DeltaParams.table_v(torque_limit=12.0)),
        dict(
            delay_steps=1,
            substeps=2,
            disturbance_phase="shifted",
            disturbance_amplitude=(0.5, 0.3, 0.2),
            noise_deg=0.05,
        ),  # fmt: skip
    ],
)
def test_block_kernel_equals_the_previous_row_kernel(over):
    """Logs, divergence steps and metrics equal the one-row kernel's with pre-drawn noise
    (bit for bit: same arithmetic, numbers vectorised across rows), serial and threaded."""
    sc = make_scenario("robust", waypoints=PATH, disturbance_window=(0.05, 0.15), **over)
    g = gains_from_vectors(X)
    seeds = np.arange(20, 20 + len(X))
    old = previous.simulate_delta_scalar(g, sc, seeds)
    pv = stack_params(sc.plant, len(X))
    ref_metrics = old.tracking_metrics(pv)
    for parallel in (False, True):
        new = sd.simulate_delta(g, sc, seeds, parallel=parallel)
        np.testing.assert_array_equal(new.div_step, old.div_step)
        np.testing.assert_array_equal(new.theta, old.theta)
        np.testing.assert_array_equal(new.tau, old.tau)
        ok = new.div_step < 0
        for k, v in ref_metrics.items():
            np.testing.assert_array_equal(new.metrics[k][ok], v[ok], err_msg=k)
    assert np.all(old.div_step[[0, 1, 3, 5]] == -1)
    if "noise_deg" in over:  # the aggressive row diverges (without saturation)
        assert old.div_step[2] >= 0
    lean = sd.simulate_delta(g, sc, seeds, series=False)
    assert lean.theta is None and lean.tau is None
    np.testing.assert_array_equal(lean.div_step, old.div_step)
    num = numpy_tracking_metrics(old, [sc] * len(X))
    ok = old.div_step < 0
    for k, v in lean.metrics.items():
        np.testing.assert_allclose(v[ok], num[k][ok], rtol=1e-12, atol=0, err_msg=k)


def test_run_without_series_says_how_to_get_them():
    sc = make_scenario("nominal", waypoints=PATH)
    run = sd.simulate_delta(gains_from_vectors(X[:2]), sc, [0, 1], series=False)
    with pytest.raises(Exception, match="series=True"):
        run.tracking_metrics(stack_params(sc.plant, 2))


_RSS_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys
    import numpy as np
    from pidgym.systems.delta.problem import DeltaProblem
    prob = DeltaProblem(scenario="robust")
    rng = np.random.default_rng(0)
    x0 = np.array([1853.4, 1073.7, 0.0413])
    ctx = prob.default_context()
    X = x0 * np.exp(rng.uniform(-0.3, 0.3, (2, 3)))
    prob.evaluate(X, [ctx] * 2, np.arange(2))  # warm: kernels loaded, reference cached
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    N = int(sys.argv[1])
    X = x0 * np.exp(rng.uniform(-0.3, 0.3, (N, 3)))
    b = prob.evaluate(X, [ctx] * N, np.arange(N))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    json.dump({"growth_mib": (peak - base) / 1024.0, "n_div": int(b.diverged.sum())},
              sys.stdout)
    """
)


@pytest.mark.slow
def test_peak_memory_is_flat_in_the_batch_size():
    """Issue 17 target: peak RSS growth over the warm baseline <= 100 MiB at N = 1000
    (the three (N, T, 3) logs and the noise alone were ~0.86 MiB per row before)."""
    res = subprocess.run(
        [sys.executable, "-c", _RSS_SCRIPT, "1000"], capture_output=True, text=True,
        timeout=600, env=dict(os.environ, PIDGYM_PURE_NUMPY="0"),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    import json

    out = json.loads(res.stdout)
    assert out["growth_mib"] <= 100.0, out


@pytest.mark.slow
@pytest.mark.parametrize("which", ["_accel_stage", "control_block"])
def test_row_loops_are_packed_simd(which):
    """The forward-dynamics loop of the RK4 stages (``_accel_stage``) and the control-step
    loops over a block's rows compile to packed double-precision vector code (``<4 x double>``
    or wider in the optimised LLVM IR): the flat work array leaves LLVM's loop vectoriser no
    branch or call in the way. Skipped where the CPU has no AVX2."""
    with open("/proc/cpuinfo") as fh:
        if "avx2" not in fh.read():
            pytest.skip("no AVX2")
    import numba

    from pidgym.controllers.structures import get_structure
    from pidgym.sim import linear_law
    from pidgym.systems.delta import block_control as delta_block_control
    from pidgym.systems.delta import block_layout as lay
    from pidgym.systems.delta import block_rk4 as delta_block_rk4
    from pidgym.systems.delta.block import DeltaBlockOutputs, DeltaBlockSettings

    mod = delta_block_rk4 if which == "_accel_stage" else delta_block_control
    fn = numba.njit(error_model="numpy")(getattr(mod, which).py_func)
    nx, width = 3, linear_law.law_layout(3).width
    W = np.ones(lay.law_rows(nx, width)[-1] * lay.BLK)
    if which == "_accel_stage":
        fn(W, lay.BLK)
    else:
        sc = make_scenario("nominal", waypoints=PATH)
        _, inp, num = sd.block_inputs([sc], 1, 0)
        cfg = DeltaBlockSettings(want_log=False, observer=True, **num)
        e = np.zeros((0, 0, 3))
        out = DeltaBlockOutputs(np.zeros((1, 8, 3)), np.zeros(1, np.int64), e, e)
        terms = linear_law.pack_linear_law(
            get_structure("adrc").discretize([[1.0, 60.0, 240.0]], 1e-3), channels=3, nx=nx
        ).terms
        fn(1, lay.BLK, W, np.zeros((8, lay.BLK), np.uint64), False, nx, width, terms, True, inp,
           cfg, 0, out)  # fmt: skip
    ir = "\n".join(fn.inspect_llvm().values())
    widths = [int(w) for w in re.findall(r"<(\d+) x double>", ir)]
    assert widths and max(widths) >= 4
