"""The exoskeleton's SIMD row-block kernel (issue 17): trig accuracy, block independence,
series on demand, compiled == reference, and that the row loop really is packed SIMD code."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from pidgym.jit import is_compiled
from pidgym.sim.sincos import sincos_array
from pidgym.systems.exo.block_layout import BLK, block_size
from pidgym.systems.exo.human import (
    MinimumJerkMotion,
    SinusoidMotion,
    SmoothStepMotion,
    StepMotion,
)
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig
from pidgym.systems.exo.scenarios import DEFAULT, DIVERGENCE_PENALTY, PAPER, episode_cost
from pidgym.systems.exo.simulate import simulate_exo

Q0 = (0.3, 0.8)


def test_sincos_accuracy_against_libm():
    rng = np.random.default_rng(0)
    near = np.arange(-2000, 2001) * (np.pi / 2)  # quadrant boundaries, where reduction is hardest
    for lim, tol in ((np.pi / 4, 2.3e-16), (10.0, 2.3e-16), (1e5, None)):
        x = np.concatenate([rng.uniform(-lim, lim, 200_000), near[np.abs(near) <= lim]])
        sc = sincos_array(x)
        err = np.maximum(np.abs(sc[0] - np.sin(x)), np.abs(sc[1] - np.cos(x)))
        bound = tol if tol is not None else 2.0**-52 * np.maximum(1.0, np.abs(x))
        assert np.all(err <= bound), (lim, float(err.max()))
    bad = sincos_array(np.array([np.nan, np.inf, -np.inf]))
    assert np.isnan(bad).all()
    np.testing.assert_array_equal(sincos_array(np.array([0.0])), [[0.0], [1.0]])


def _mixed_batch(n: int):
    """``n`` rows cycling through presets, controllers (incl. a digital one) and motions."""
    rng = np.random.default_rng(3)
    g = PAPER_ZN_GAINS * rng.uniform(0.05, 1.5, (n, 6))
    g[n // 2] = [0.01, 0.01, 0.01, 0.01, 0.01, 0.1]  # diverges under `paper`
    params = [(DEFAULT.params, PAPER.params)[i % 2] for i in range(n)]
    ctl = [
        (
            DEFAULT.controller,
            ExoPIDConfig(derivative="filtered", anti_windup="clamp"),
            PAPER.controller,
            ExoPIDConfig(anti_windup="backcalc", control_period=2e-4),
        )[i % 4]
        for i in range(n)
    ]
    motions = [
        (
            SmoothStepMotion(Q0, 0.4, 0.03),
            StepMotion(Q0, 0.5),
            SinusoidMotion(Q0, 0.5, 0.5),
            MinimumJerkMotion([[0.3, 0.8], [0.5, 1.0], [0.2, 0.9]], [0.02, 0.02], 0.005),
        )[(i // 2) % 4]
        for i in range(n)
    ]
    params[n // 2], ctl[n // 2], motions[n // 2] = (
        PAPER.params,
        PAPER.controller,
        StepMotion(Q0, 0.5),
    )
    return g, params, ctl, motions


def test_rows_do_not_depend_on_their_block():
    g, params, ctl, motions = _mixed_batch(37)  # three blocks of up to 16, a partial one
    kw = dict(t_end=0.06, record_dt=1e-3)
    batch = simulate_exo(g, params, ctl, motions, **kw)
    assert batch.diverged.any() and not batch.diverged.all()
    for i in (0, 5, 18, 36):
        one = simulate_exo(g[i : i + 1], params[i], ctl[i], motions[i], **kw)
        for f in ("q_m", "q_h", "current", "sum_sq", "sum_abs", "max_abs", "peak_current"):
            assert np.array_equal(getattr(one, f)[0], getattr(batch, f)[i], equal_nan=True), f
        assert one.t_diverged[0] == batch.t_diverged[i] or np.isnan(one.t_diverged[0])


@pytest.mark.parametrize("series", ["none", "q_m"])
def test_series_on_demand_equals_recorded(series):
    g, params, ctl, motions = _mixed_batch(9)
    kw = dict(t_end=0.05, record_dt=5e-4)
    full = simulate_exo(g, params, ctl, motions, **kw)
    lean = simulate_exo(g, params, ctl, motions, series=series, **kw)
    for f in ("sum_sq", "sum_abs", "max_abs", "peak_current", "n_samples", "diverged"):
        assert np.array_equal(getattr(full, f), getattr(lean, f)), f
    assert (lean._series["q_m"] is None) == (series == "none")
    assert lean._series["q_h"] is None  # not recorded in the run
    for f in ("q_m", "q_h", "current"):  # re-simulated on first access
        assert np.array_equal(getattr(full, f), getattr(lean, f), equal_nan=True), f
    with pytest.raises(Exception, match="series"):
        simulate_exo(g, params, ctl, motions, series="some", **kw)


def test_block_size_choice():
    assert block_size(1, 2) == 4 and block_size(50, 2) == BLK and block_size(10, 2) == 8
    assert all(4 <= block_size(n, t) <= BLK for n in (1, 7, 1000) for t in (1, 2, 64))


_SCRIPT = """
import json, numpy as np, sys
sys.path.insert(0, {tests!r})
from test_exo_block import _mixed_batch
from pidgym.systems.exo.scenarios import episode_cost
from pidgym.systems.exo.simulate import simulate_exo
from pidgym.systems.exo.segment import ExoSegments
g, params, ctl, motions = _mixed_batch(6)
r = simulate_exo(g, params, ctl, motions, t_end=0.04, dt=1e-4, record_dt=1e-3, err_lim=0.3)
kw = dict(t_end=0.04, dt=1e-4, record_dt=1e-3, err_lim=0.3)
seg = ExoSegments(params, ctl, motions, [0, 150, 401], **kw)
seg.advance(g); seg.advance(g * 1.1)
s = seg.result()
out = dict(q=np.nan_to_num(r.q_m, nan=-99.0).tolist(),
           cur=np.nan_to_num(r.current, nan=-99.0).tolist(),
           acc=np.hstack([r.sum_sq, r.sum_abs, r.max_abs, r.peak_current]).tolist(),
           stop=np.nan_to_num(r.t_diverged, nan=-1.0).tolist(), cost=episode_cost(r).tolist(),
           seg=np.hstack([s.sum_sq, s.max_abs, s.peak_current]).tolist(), seg_x=seg.x.tolist())
print(json.dumps(out))
"""


def _run(pure: bool) -> dict:
    env = dict(os.environ, PIDGYM_PURE_NUMPY="1" if pure else "0")
    script = _SCRIPT.format(tests=os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_compiled_equals_pure_reference():
    """Issue 17: compiled == reference to 1e-10 relative for the rows that do not diverge;
    diverging rows: the same divergence time and penalty (here even bit for bit)."""
    a, b = _run(False), _run(True)
    assert a["stop"] == b["stop"] and any(t > 0 for t in a["stop"])
    np.testing.assert_array_equal(a["cost"], b["cost"])
    for key in ("q", "cur", "acc", "seg", "seg_x"):
        np.testing.assert_allclose(np.array(a[key]), np.array(b[key]), rtol=1e-10, atol=1e-14)


def test_cost_of_a_diverging_row_is_the_penalty():
    g, params, ctl, motions = _mixed_batch(6)
    r = simulate_exo(g, params, ctl, motions, t_end=0.04, err_lim=0.3)
    i = int(np.nonzero(r.diverged)[0][0])
    frac = r.t_diverged[i] / r.t_end
    assert episode_cost(r)[i] == pytest.approx(DIVERGENCE_PENALTY * (2.0 - frac))
    assert r.n_samples[i] == round(r.t_diverged[i] / r.dt) + 1


@pytest.mark.slow
@pytest.mark.skipif(not is_compiled(), reason="needs the compiled kernels")
def test_row_loop_is_packed_simd():
    """The RK4 stage loop over a block's rows compiles to packed double-precision vector code
    (``<4 x double>`` or wider in the optimised LLVM IR): no branch or call blocks LLVM's loop
    vectoriser. Skipped where the CPU has no AVX2."""
    with open("/proc/cpuinfo") as fh:
        if "avx2" not in fh.read():
            pytest.skip("no AVX2")
    import numba

    from pidgym.systems.exo import block_layout as lay
    from pidgym.systems.exo import block_rhs as er

    @numba.njit(error_model="numpy")
    def stage(n, W):
        for _ in range(n):
            er._rhs_block(lay.BLK, W, lay.OXT, lay.OHA, lay.OK2)

    W = np.ones(lay.NW * lay.BLK)
    stage(1, W)
    ir = "\n".join(stage.inspect_llvm().values())
    widths = [int(w) for w in re.findall(r"<(\d+) x double>", ir)]
    assert widths and max(widths) >= 4
