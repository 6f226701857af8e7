"""The compiled linear-law step (pidgym.sim.linear_law) against independent references.

* a plain-numpy step of the ``DiscreteController`` convention (matrix products), for every
  registered structure and with the hold mask, to 1e-12;
* the row-block form equals the array form bit for bit (same arithmetic, other layout);
* the two-state PID realisation reproduces the dedicated PID kernels bit for bit;
* the law's steady response to a sinusoid equals ``DiscreteController.response`` (the
  frequency response of the realisation, an independent formula).
"""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.controllers.fopid import pid_discrete_controller
from pidgym.controllers.pid import PIDGains, discretize, pid_step_k
from pidgym.controllers.structures import get_structure
from pidgym.errors import ShapeError
from pidgym.sim.linear_law import (
    LANES,
    law_init_block,
    law_init_k,
    law_layout,
    law_load_block,
    law_output_block,
    law_output_k,
    law_update_block,
    law_update_k,
    pack_channels,
    pack_linear_law,
)

TS = 1e-3
CASES = {
    "pid": np.array([[1853.4, 1073.7, 0.0413], [900.0, 200.0, 0.02]]),
    "pid2dof": np.array([[1853.4, 1073.7, 0.0413, 0.6, 0.3], [900.0, 200.0, 0.02, 1.0, 0.0]]),
    "fopid": np.array([[1800.0, 20000.0, 0.8, 40.0, 1.1], [900.0, 5000.0, 1.2, 20.0, 0.9]]),
    "adrc": np.array([[60.0, 300.0, 1.0], [40.0, 200.0, 0.8]]),
}


def _numpy_run(dc, v, u_cmd, freeze):
    """Reference: the DiscreteController convention with matrix products; v (n, T, 4)."""
    n, T, _ = v.shape
    x = np.einsum("niq,nq->ni", dc.init_matrix, v[:, 0])
    out = np.empty((n, T))
    for k in range(T):
        out[:, k] = np.einsum("ni,ni->n", dc.cd, x) + np.einsum("nq,nq->n", dc.dd, v[:, k])
        xn = (
            np.einsum("nim,nm->ni", dc.ad, x)
            + np.einsum("niq,nq->ni", dc.bd, v[:, k])
            + dc.bu * u_cmd[:, k, None]
        )
        held = (freeze[:, k, None] != 0) & (dc.integrator != 0)
        x = np.where(held, x, xn)
    return out


def _signals(n, T, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(scale=0.01, size=(n, T, 4))
    u_cmd = rng.normal(scale=50.0, size=(n, T))
    freeze = (rng.random((n, T)) < 0.3).astype(float)
    return v, u_cmd, freeze


def _array_run(law, v, u_cmd, freeze):
    n, T, _ = v.shape
    nx = law.layout.nx
    x = np.zeros((n, 1, nx))
    law_init_k(law.coef, nx, x, np.ascontiguousarray(v[:, None, 0]))
    out = np.empty((n, T))
    for k in range(T):
        vk = np.ascontiguousarray(v[:, None, k])
        out[:, k] = law_output_k(law.coef, nx, x, vk)[:, 0]
        law_update_k(
            law.coef,
            nx,
            x,
            vk,
            np.ascontiguousarray(u_cmd[:, k, None]),
            np.ascontiguousarray(freeze[:, k, None]),
        )
    return out


def _block_run(law, v, u_cmd, freeze):
    """The block form on a work array: law at 0, then its sources (x, v, u_cmd), u, freeze
    and the scratch rows."""
    n, T, _ = v.shape
    lay = law.layout
    nx, ni = lay.nx, lay.ni
    oc, os_ = 0, lay.width
    ov, ow = os_ + nx, os_ + nx + ni
    ou, ofz, ot = ow + 1, ow + 2, ow + 3
    out = np.empty((n, T))
    for b0 in range(0, n, LANES):
        nr = min(LANES, n - b0)
        W = np.zeros((ot + nx) * LANES)
        law_load_block(W, law.coef, b0, nr, 0, oc)
        for k in range(T):
            for r in range(nr):
                for q in range(ni):
                    W[(ov + q) * LANES + r] = v[b0 + r, k, q]
                W[ow * LANES + r] = u_cmd[b0 + r, k]
                W[ofz * LANES + r] = freeze[b0 + r, k]
            if k == 0:
                law_init_block(W, nx, ni, oc, os_, ov)
            law_output_block(W, nx, oc, os_, ov, ou, law.terms)
            out[b0 : b0 + nr, k] = W[ou * LANES : ou * LANES + nr]
            law_update_block(W, nx, ni, oc, os_, ov, ofz, ot, law.terms)
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_law_matches_numpy_reference_and_block_equals_array(name):
    st = get_structure(name)
    dc = st.discretize(CASES[name], TS)
    law = pack_linear_law(dc)
    v, u_cmd, freeze = _signals(dc.n, 60, 3)
    ref = _numpy_run(dc, v, u_cmd, freeze)
    arr = _array_run(law, v, u_cmd, freeze)
    np.testing.assert_allclose(arr, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # 11 rows: one full block of 8 and a partial block of 3
    dc11 = st.discretize(np.repeat(CASES[name], [6, 5], axis=0), TS)
    law11 = pack_linear_law(dc11)
    v, u_cmd, freeze = _signals(11, 40, 5)
    np.testing.assert_array_equal(
        _block_run(law11, v, u_cmd, freeze), _array_run(law11, v, u_cmd, freeze)
    )


def test_pid_realisation_reproduces_the_pid_kernels_bit_for_bit():
    kp, ki, kd = np.array([[1853.4, 900.0, 400.0], [1073.7, 200.0, 50.0], [0.0413, 0.02, 0.01]])
    g = PIDGains.standard(kp[:, None], ki[:, None], kd[:, None])
    for method in ("tustin", "zoh", "forward_euler"):
        coef = discretize(g, TS, method).as_array(3, 1)
        law = pack_linear_law(pid_discrete_controller(coef[:, 0], TS, method))
        v, u_cmd, freeze = _signals(3, 80, 7)
        state = np.zeros((3, 1, 2))
        want = np.empty((3, 80))
        for k in range(80):
            e = np.ascontiguousarray(v[:, k, :1])
            want[:, k] = pid_step_k(coef, state, e, np.ascontiguousarray(freeze[:, k, None]))[:, 0]
        np.testing.assert_array_equal(_block_run(law, v, u_cmd, freeze), want)
        np.testing.assert_array_equal(_array_run(law, v, u_cmd, freeze), want)


@pytest.mark.parametrize("name", ["pid", "fopid", "adrc"])
def test_steady_sinusoid_response_equals_the_realisations_frequency_response(name):
    """Drive the error input with cos(ω k ts), u_cmd = u (no feed-forward): after the
    transient the output is Re(H e^{jω k ts}) (plus a constant an integrator keeps) with
    H = DiscreteController.response."""
    st = get_structure(name)
    dc = st.discretize(CASES[name][:1], TS)
    law = pack_linear_law(dc)
    w = 40.0
    T = 30000  # FOPID: the slowest Oustaloup pole (~0.9 rad/s) has decayed by e^-25
    k = np.arange(T)
    nx = law.layout.nx
    x = np.zeros((1, 1, nx))
    out = np.empty(T)
    for i in range(T):
        v = np.zeros((1, 1, 4))
        v[0, 0, 0] = np.cos(w * k[i] * TS)
        u = law_output_k(law.coef, nx, x, v)
        out[i] = u[0, 0]
        law_update_k(law.coef, nx, x, v, u, np.zeros((1, 1)))
    h = dc.response([w])[0, 0]
    # fit a cos + b sin + c over the tail (c: the constant an integrator keeps from the start)
    t = w * k[T - 2000 :] * TS
    basis = np.column_stack([np.cos(t), np.sin(t), np.ones_like(t)])
    (a, b, _c), *_ = np.linalg.lstsq(basis, out[T - 2000 :], rcond=None)
    np.testing.assert_allclose(a - 1j * b, h, rtol=1e-6)


def test_layout_and_packing():
    lay = law_layout(3)
    assert (lay.a, lay.b, lay.bu, lay.c, lay.d, lay.hold, lay.x0) == (0, 9, 21, 24, 27, 31, 34)
    assert lay.width == 46
    dc = get_structure("adrc").discretize(CASES["adrc"], TS)
    law = pack_linear_law(dc, channels=3, nx=5)
    assert law.coef.shape == (2, 3, law_layout(5).width) and law.coef.flags.c_contiguous
    np.testing.assert_array_equal(law.coef[:, 0], law.coef[:, 2])
    a = law.coef[1, 1, :25].reshape(5, 5)
    np.testing.assert_array_equal(a[:3, :3], dc.ad[1])
    assert not a[3:].any() and not a[:, 3:].any()
    # the block steps evaluate the products that are non-zero in some row, in summation order
    fo = pack_linear_law(get_structure("fopid").discretize(CASES["fopid"], TS))
    nz = np.any(fo.coef[:, 0] != 0, axis=0)
    lay = fo.layout
    assert fo.terms.update.shape[0] == nz[lay.a : lay.c].sum() < lay.nx * (lay.nx + lay.ni + 1)
    assert fo.terms.output.shape[0] == nz[lay.c : lay.hold].sum()
    np.testing.assert_array_equal(np.diff(fo.terms.starts) >= 0, True)
    first = fo.terms.update[fo.terms.starts[1] : fo.terms.starts[2]]
    assert np.all(first[:, 0] == 1) and np.all(np.diff(first[:, 1]) > 0)
    pid = get_structure("pid").discretize(CASES["pid"], TS)
    mixed = pack_channels([pid, dc])
    assert mixed.layout.nx == 3 and mixed.coef.shape[:2] == (2, 2)
    with pytest.raises(ShapeError, match="same rows"):
        pack_channels([pid, get_structure("adrc").discretize(CASES["adrc"][:1], TS)])
