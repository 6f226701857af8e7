"""The compiled Monje block (issue 17, item 3) against two independent references.

* the vectorised numpy block (``monje_evaluate(..., engine="numpy")``, log-magnitude and
  two-arctangent closed forms, numpy grid scans) on random populations of the search box,
  free and eq.-23 filters, both J measures and references, PD controllers and candidates
  without a crossover on the grid: every figure to 1e-10 relative, same counts and flags;
* the same kernel source run interpreted (``PIDGYM_PURE_NUMPY=1``, in a subprocess): 1e-10.

The figures themselves are checked against python-control in tests/test_frequency.py (which
runs the kernel, the default engine).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from dataclasses import fields

import numpy as np
import pytest

from pidgym.controllers.pid import tf_eq23
from pidgym.errors import ConfigError
from pidgym.systems.delta.monje import MonjeResult, MonjeSpec, loop_response, monje_evaluate


def _population(seed: int, n: int, free_tf: bool) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    kp = 10 ** rng.uniform(0, 4, n)
    ti = 10 ** rng.uniform(-2, math.log10(2e3), n)
    td = 10 ** rng.uniform(-4, 0, n)
    tf = 10 ** rng.uniform(-5, -1, n) if free_tf else tf_eq23(ti, td)
    return kp, ti, td, tf


_PEAK_AT = {"peak_s_rad_s": 0, "peak_t_rad_s": 1}
_ANGLE_OR_DB = {f.name for f in fields(MonjeResult) if f.name.endswith(("_db", "_deg"))}


def _assert_close(a: MonjeResult, b: MonjeResult, gains, rtol: float = 1e-10) -> None:
    """Every field: same non-finite entries; finite ones within ``rtol (|b| + floor)``.

    The floor (1e-6 of the field's scale; at least 1e-3 deg or dB) only matters for figures
    that cross zero (a phase margin of ~0 deg), where a purely relative test is meaningless.
    The peak frequencies are compared by what they are, maximisers: |S| (|T|) in dB at the
    kernel's peak frequency equals the numpy block's peak value to 1e-10 relative (where the
    peak is flat the maximiser itself is ill-conditioned; see the zoom search).
    """
    for f in fields(MonjeResult):
        x = np.asarray(getattr(a, f.name), dtype=float)
        y = np.asarray(getattr(b, f.name), dtype=float)
        fin = np.isfinite(y)
        np.testing.assert_array_equal(np.isfinite(x), fin, err_msg=f.name)
        np.testing.assert_array_equal(x[~fin], y[~fin], err_msg=f.name)
        if f.name in _PEAK_AT:
            L = loop_response(*gains, x)  # (n, n): candidate i at frequency x_j
            L = np.diagonal(L)
            db = -20 * np.log10(np.abs(1 + L))
            if _PEAK_AT[f.name] == 1:
                db = db + 20 * np.log10(np.abs(L))
            x = db
            y = np.asarray(b.peak_s_db if _PEAK_AT[f.name] == 0 else b.peak_t_db)
        if not fin.any():
            continue
        floor = 1e-6 * float(np.max(np.abs(y[fin])))
        if f.name in _ANGLE_OR_DB or f.name in _PEAK_AT:
            floor = max(floor, 1e-3)
        err = np.abs(x[fin] - y[fin])
        tol = rtol * (np.abs(y[fin]) + floor)
        assert np.all(err <= tol), f"{f.name}: max |diff| {err.max():.3e} above {rtol:g} rel"


@pytest.mark.parametrize("free_tf", [False, True])
def test_kernel_equals_numpy_block_on_random_populations(free_tf):
    kp, ti, td, tf = _population(17 + free_tf, 300, free_tf)
    a = monje_evaluate(kp, ti, td, tf)
    b = monje_evaluate(kp, ti, td, tf, engine="numpy")
    _assert_close(a, b, (kp, ti, td, tf))
    assert a.n_crossings.max() >= 1 and a.stable.any() and not a.stable.all()
    assert a.feasible.sum() == b.feasible.sum()


@pytest.mark.parametrize(
    "spec",
    [
        MonjeSpec(measure="log"),
        MonjeSpec(flat_reference="spec"),
        MonjeSpec(n_grid=500, n_flat=51, omega_t=200.0, omega_s=20.0),
    ],
)
def test_kernel_equals_numpy_block_for_other_specs(spec):
    kp, ti, td, tf = _population(5, 120, False)
    _assert_close(
        monje_evaluate(kp, ti, td, tf, spec=spec),
        monje_evaluate(kp, ti, td, tf, spec=spec, engine="numpy"),
        (kp, ti, td, tf),
    )


def test_kernel_equals_numpy_block_pd_and_no_crossover():
    # PD (Ti = inf: no phase crossover), |L| < 1 on the whole grid, |L| > 1 on the whole grid
    kp = np.array([100.0, 1e-12, 1e25, 2000.0])
    ti = np.array([np.inf, 1.0, 1.0, 0.05])
    td = np.array([0.01, 0.01, 0.01, 0.002])
    tf = np.array([0.001, 0.001, 0.001, 0.0002])
    a = monje_evaluate(kp, ti, td, tf)
    _assert_close(a, monje_evaluate(kp, ti, td, tf, engine="numpy"), (kp, ti, td, tf))
    assert a.crossover_found.tolist() == [True, False, False, True]
    assert a.crossover_rad_s[1] == 1e-3 and a.crossover_rad_s[2] == 1e5
    assert a.phase_crossover_rad_s[0] == 0.0 and a.gain_margin_db[0] == np.inf


def test_phase_crossover_is_the_analytic_root():
    """φ = -π where (Td - Tf) ω² = 1/Ti (Im L = 0 with Re L < 0)."""
    kp, ti, td, tf = _population(3, 50, True)
    a = monje_evaluate(kp, ti, td, tf)
    gap = td - tf
    has = (gap > 0) & (np.sqrt(1.0 / (ti * np.where(gap > 0, gap, 1.0))) < 1e5)
    has &= np.sqrt(1.0 / (ti * np.where(gap > 0, gap, 1.0))) > 1e-3
    assert has.any()
    w180 = np.sqrt(1.0 / (ti[has] * gap[has]))
    np.testing.assert_allclose(a.phase_crossover_rad_s[has], w180, rtol=1e-14)
    assert np.all(a.phase_crossover_rad_s[~has] == 0.0)


def test_engine_is_checked():
    with pytest.raises(ConfigError, match="engine"):
        monje_evaluate(1.0, 1.0, 0.1, engine="fortran")


_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from dataclasses import fields
    from pidgym import jit
    from pidgym.systems.delta.monje import MonjeResult, MonjeSpec, loop_response, monje_evaluate
    rng = np.random.default_rng(99)
    n = 12
    kp = 10 ** rng.uniform(0, 4, n)
    ti = 10 ** rng.uniform(-2, 3.3, n)
    td = 10 ** rng.uniform(-4, 0, n)
    tf = 10 ** rng.uniform(-5, -1, n)
    ti[0] = np.inf
    out = {"compiled": jit.is_compiled()}
    for name, spec in (("lin", MonjeSpec()), ("log", MonjeSpec(measure="log"))):
        r = monje_evaluate(kp, ti, td, tf, spec=spec)
        for f in fields(MonjeResult):
            out[name + "." + f.name] = np.asarray(getattr(r, f.name), float).tolist()
    json.dump(out, sys.stdout)
    """
)


def _run(pure: bool) -> dict:
    env = dict(os.environ, PIDGYM_PURE_NUMPY="1" if pure else "0")
    res = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr[-4000:]
    return json.loads(res.stdout)


def test_compiled_kernel_equals_pure_numpy_reference():
    pure, comp = _run(True), _run(False)
    assert pure.pop("compiled") is False and comp.pop("compiled") is True
    for key, b in pure.items():
        x = np.array(comp[key], dtype=float)
        y = np.array(b, dtype=float)
        fin = np.isfinite(y)
        np.testing.assert_array_equal(np.isfinite(x), fin, err_msg=key)
        np.testing.assert_array_equal(x[~fin], y[~fin], err_msg=key)
        np.testing.assert_allclose(x[fin], y[fin], rtol=1e-10, atol=1e-12, err_msg=key)
