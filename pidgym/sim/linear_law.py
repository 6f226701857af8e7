"""Compiled step of a batch of per-row discrete linear controllers (any structure).

Every controller structure of :mod:`pidgym.controllers` is realised at the control period as
one discrete linear state-space law per row
(:class:`pidgym.controllers.structure_base.DiscreteController`); this module is the one
compiled implementation of its step that the loop engines run. Per row and per channel
(a joint, a loop), with ``nx`` states and the input vector ``v`` of ``ni`` entries
(:data:`pidgym.controllers.structure_base.INPUTS`, ``v = [e, r, ṙ, y]``)::

    x[0]   = X0 v[0]                                   (first sample)
    u[k]   = C x[k] + D v[k]
    x[k+1] = A x[k] + B v[k] + Bu u_cmd[k]             (states with hold = 1 keep x[k]
                                                        while the channel is frozen)

``u_cmd`` is the command the plant's actuator stage receives (``u`` plus any feed-forward,
or what a saturated actuator realises); only observers use it (``Bu = 0`` otherwise). The
freeze flag is the caller's anti-windup decision (conditional integration).

**Packed coefficients.** :func:`pack_linear_law` turns a ``DiscreteController`` into a
:class:`LinearLaw`: one contiguous float64 array ``coef (n, n_ch, width)`` with the entries
of row ``b``, channel ``j`` at the offsets of :class:`LawLayout` (``A`` row-major, then
``B``, ``Bu``, ``C``, ``D``, the hold mask and ``X0``). A row-block kernel copies the
``width`` numbers of its rows into its work array once per episode (:func:`law_load_block`)
and then runs the three block steps below on it.

**Row-block form.** The block steps work on a flat work array ``W`` in which value ``m`` of
block row ``r`` is ``W[m * blk + r]`` (the layout of the Delta's and the exoskeleton's SIMD
kernels): each step is a few loops whose innermost loop runs over the block's rows, so LLVM
compiles them to packed code. The caller gives the offsets (in units of ``blk``) of the
coefficients, the states, the inputs, the output and the scratch rows.

**Arithmetic.** Sums run state by state, then input by input, in that order (output
``C x`` then ``D v``; update ``A x`` then ``B v`` then ``Bu u_cmd``), so the two-state
realisation of the filtered PID (:func:`pidgym.controllers.fopid.pid_discrete_controller`,
zeros where the PID has none) reproduces the dedicated PID kernels
(:mod:`pidgym.controllers.pid_kernels`) bit for bit: products with an exact zero add an exact
zero, products with an exact one are exact.

The array form (:func:`law_init_k`, :func:`law_output_k`, :func:`law_update_k`) steps a
whole batch ``(n, n_ch)`` with the states in an array ``x (n, n_ch, nx)``, for loops that
do not use row blocks; it performs the same arithmetic.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from pidgym.controllers.structure_base import INPUTS, DiscreteController
from pidgym.errors import ShapeError
from pidgym.jit import kernel

__all__ = [
    "N_INPUTS",
    "LawLayout",
    "LinearLaw",
    "law_init_block",
    "law_init_k",
    "law_layout",
    "law_load_block",
    "law_output_block",
    "law_output_k",
    "law_update_block",
    "law_update_k",
    "pack_channels",
    "pack_linear_law",
]

N_INPUTS = len(INPUTS)
"""Entries of the controllers' input vector ``v`` (4: ``e, r, ṙ, y``)."""


class LawLayout(NamedTuple):
    """Offsets of the entries of one packed law (one row, one channel) in ``coef[b, j]``.

    Attributes
    ----------
    nx, ni : int
        States and inputs per channel.
    a : int
        ``A[i, m]`` at ``a + i * nx + m``.
    b : int
        ``B[i, q]`` at ``b + i * ni + q``.
    bu : int
        ``Bu[i]`` at ``bu + i``.
    c : int
        ``C[i]`` at ``c + i``.
    d : int
        ``D[q]`` at ``d + q``.
    hold : int
        Hold mask ``[i]`` (1.0: the state is held while frozen) at ``hold + i``.
    x0 : int
        ``X0[i, q]`` (initial state from the first inputs) at ``x0 + i * ni + q``.
    width : int
        Numbers per law.
    """

    nx: int
    ni: int
    a: int
    b: int
    bu: int
    c: int
    d: int
    hold: int
    x0: int
    width: int


def law_layout(nx: int, ni: int = N_INPUTS) -> LawLayout:
    """The :class:`LawLayout` of a law with ``nx`` states and ``ni`` inputs."""
    a = 0
    b = a + nx * nx
    bu = b + nx * ni
    c = bu + nx
    d = c + nx
    hold = d + ni
    x0 = hold + nx
    return LawLayout(nx, ni, a, b, bu, c, d, hold, x0, x0 + nx * ni)


class LinearLaw(NamedTuple):
    """Packed discrete linear controllers of ``n`` rows and ``n_ch`` channels.

    Attributes
    ----------
    coef : (n, n_ch, width) float64, C-contiguous
        The entries of each law at the offsets of :attr:`layout`.
    layout : LawLayout
        Where each matrix entry sits in ``coef[b, j]``.
    ts : float
        Control period (s) the laws were discretised at.
    """

    coef: np.ndarray
    layout: LawLayout
    ts: float

    @property
    def n(self) -> int:
        """Rows."""
        return int(self.coef.shape[0])

    @property
    def channels(self) -> int:
        """Channels per row."""
        return int(self.coef.shape[1])


def _pack_rows(dc: DiscreteController, nx: int) -> np.ndarray:
    """The ``(n, width)`` packed laws of ``dc`` padded with zero states up to ``nx``."""
    if dc.nx < nx:
        dc = dc.padded(nx)
    lay = law_layout(nx)
    n = dc.n
    out = np.zeros((n, lay.width))
    out[:, lay.a : lay.b] = np.asarray(dc.ad, dtype=np.float64).reshape(n, nx * nx)
    out[:, lay.b : lay.bu] = np.asarray(dc.bd, dtype=np.float64).reshape(n, nx * lay.ni)
    out[:, lay.bu : lay.c] = dc.bu
    out[:, lay.c : lay.d] = dc.cd
    out[:, lay.d : lay.hold] = dc.dd
    out[:, lay.hold : lay.x0] = dc.integrator
    out[:, lay.x0 :] = dc.init_matrix.reshape(n, nx * lay.ni)
    return out


def pack_linear_law(dc: DiscreteController, channels: int = 1, nx: int | None = None) -> LinearLaw:
    """Pack ``dc`` (``n`` rows) as the same law on each of ``channels`` channels per row.

    Parameters
    ----------
    dc : DiscreteController
        One realisation per row (``ad (n, nx, nx)`` ...).
    channels : int
        Channels per row that run the row's law (e.g. the three joints of the Delta).
    nx : int, optional
        Pad the laws with zero states up to ``nx`` (default: ``dc.nx``; at least one state,
        so a static law ``u = D v`` has one zero state).

    Returns
    -------
    LinearLaw
        ``coef (n, channels, width)``.
    """
    nx = max(1, dc.nx if nx is None else int(nx))
    if channels < 1:
        raise ShapeError(f"channels must be >= 1, got {channels}")
    rows = _pack_rows(dc, nx)
    coef = np.ascontiguousarray(np.broadcast_to(rows[:, None, :], (dc.n, channels, rows.shape[1])))
    return LinearLaw(coef=coef, layout=law_layout(nx), ts=float(dc.ts))


def pack_channels(dcs: Sequence[DiscreteController]) -> LinearLaw:
    """Pack one ``DiscreteController`` per channel (same rows ``n``, same ``ts``), each padded
    with zero states to the largest ``nx`` (e.g. a different law on each joint)."""
    if not dcs:
        raise ShapeError("pack_channels needs at least one controller")
    n = dcs[0].n
    for d in dcs:
        if d.n != n or d.ts != dcs[0].ts:
            raise ShapeError(
                f"every channel needs the same rows and period; got n = {d.n}, ts = {d.ts} "
                f"and n = {n}, ts = {dcs[0].ts}"
            )
    nx = max(1, *(d.nx for d in dcs))
    coef = np.ascontiguousarray(np.stack([_pack_rows(d, nx) for d in dcs], axis=1))
    return LinearLaw(coef=coef, layout=law_layout(nx), ts=float(dcs[0].ts))


# ---------------------------------------------------------------------------------------
# row-block form: W[m * blk + r]
# ---------------------------------------------------------------------------------------


@kernel
def law_load_block(W, blk, coef, b0, nr, j, oc):
    """Copy the packed law of channel ``j`` of rows ``b0 .. b0 + nr - 1`` (``coef (n, n_ch,
    width)``) into the rows ``oc .. oc + width - 1`` of the block work array ``W``."""
    width = coef.shape[2]
    for c in range(width):
        for r in range(nr):
            W[(oc + c) * blk + r] = coef[b0 + r, j, c]


@kernel
def law_init_block(W, blk, nr, nx, ni, oc, ox, ov):
    """First sample: states ``x = X0 v`` at rows ``ox .. ox + nx - 1`` from the inputs at
    ``ov .. ov + ni - 1`` (law at ``oc``, :func:`law_layout` offsets)."""
    o0 = oc + nx * nx + nx * ni + nx + nx + ni + nx  # LawLayout.x0
    for i in range(nx):
        for r in range(nr):
            W[(ox + i) * blk + r] = W[(o0 + i * ni) * blk + r] * W[ov * blk + r]
        for q in range(1, ni):
            for r in range(nr):
                W[(ox + i) * blk + r] += W[(o0 + i * ni + q) * blk + r] * W[(ov + q) * blk + r]


@kernel
def law_output_block(W, blk, nr, nx, ni, oc, ox, ov, ou):
    """``u = C x + D v`` of every block row into row ``ou`` (states at ``ox``, inputs at
    ``ov``, law at ``oc``); states summed first, then inputs."""
    o_c = oc + nx * nx + nx * ni + nx
    o_d = o_c + nx
    for r in range(nr):
        W[ou * blk + r] = W[o_c * blk + r] * W[ox * blk + r]
    for i in range(1, nx):
        for r in range(nr):
            W[ou * blk + r] += W[(o_c + i) * blk + r] * W[(ox + i) * blk + r]
    for q in range(ni):
        for r in range(nr):
            W[ou * blk + r] += W[(o_d + q) * blk + r] * W[(ov + q) * blk + r]


@kernel
def law_update_block(W, blk, nr, nx, ni, oc, ox, ov, ow, ofz, ot):
    """``x ← A x + B v + Bu u_cmd`` of every block row (states at ``ox``, inputs at ``ov``,
    ``u_cmd`` at row ``ow``, law at ``oc``); states whose hold mask is set keep their value
    where the freeze flag at row ``ofz`` is non-zero. Rows ``ot .. ot + nx - 1`` are scratch."""
    o_b = oc + nx * nx
    o_bu = o_b + nx * ni
    o_h = o_bu + nx + nx + ni
    for i in range(nx):
        t = (ot + i) * blk
        for r in range(nr):
            W[t + r] = W[(oc + i * nx) * blk + r] * W[ox * blk + r]
        for m in range(1, nx):
            for r in range(nr):
                W[t + r] += W[(oc + i * nx + m) * blk + r] * W[(ox + m) * blk + r]
        for q in range(ni):
            for r in range(nr):
                W[t + r] += W[(o_b + i * ni + q) * blk + r] * W[(ov + q) * blk + r]
        for r in range(nr):
            W[t + r] += W[(o_bu + i) * blk + r] * W[ow * blk + r]
    for i in range(nx):
        t = (ot + i) * blk
        for r in range(nr):
            held = (W[ofz * blk + r] != 0.0) & (W[(o_h + i) * blk + r] != 0.0)
            W[(ox + i) * blk + r] = W[(ox + i) * blk + r] if held else W[t + r]


# ---------------------------------------------------------------------------------------
# array form: x (n, n_ch, nx), v (n, n_ch, ni)
# ---------------------------------------------------------------------------------------


@kernel
def law_init_k(coef, nx, x, v):
    """``x[b, j] = X0 v[b, j]`` for every row and channel (``coef (n, n_ch, width)``,
    ``x (n, n_ch, nx)`` written, ``v (n, n_ch, ni)``)."""
    ni = v.shape[2]
    o0 = nx * nx + nx * ni + nx + nx + ni + nx
    for b in range(x.shape[0]):
        for j in range(x.shape[1]):
            for i in range(nx):
                acc = coef[b, j, o0 + i * ni] * v[b, j, 0]
                for q in range(1, ni):
                    acc += coef[b, j, o0 + i * ni + q] * v[b, j, q]
                x[b, j, i] = acc


@kernel
def law_output_k(coef, nx, x, v):
    """``u (n, n_ch) = C x + D v`` for every row and channel (states unchanged)."""
    ni = v.shape[2]
    o_c = nx * nx + nx * ni + nx
    o_d = o_c + nx
    nb = x.shape[0]
    nc = x.shape[1]
    u = np.empty((nb, nc))
    for b in range(nb):
        for j in range(nc):
            acc = coef[b, j, o_c] * x[b, j, 0]
            for i in range(1, nx):
                acc += coef[b, j, o_c + i] * x[b, j, i]
            for q in range(ni):
                acc += coef[b, j, o_d + q] * v[b, j, q]
            u[b, j] = acc
    return u


@kernel
def law_update_k(coef, nx, x, v, u_cmd, freeze):
    """``x ← A x + B v + Bu u_cmd`` in place for every row and channel (``u_cmd``,
    ``freeze (n, n_ch)``; held states keep their value where ``freeze != 0``)."""
    ni = v.shape[2]
    o_b = nx * nx
    o_bu = o_b + nx * ni
    o_h = o_bu + nx + nx + ni
    tmp = np.empty(nx)
    for b in range(x.shape[0]):
        for j in range(x.shape[1]):
            for i in range(nx):
                acc = coef[b, j, i * nx] * x[b, j, 0]
                for m in range(1, nx):
                    acc += coef[b, j, i * nx + m] * x[b, j, m]
                for q in range(ni):
                    acc += coef[b, j, o_b + i * ni + q] * v[b, j, q]
                acc += coef[b, j, o_bu + i] * u_cmd[b, j]
                held = freeze[b, j] != 0.0 and coef[b, j, o_h + i] != 0.0
                tmp[i] = x[b, j, i] if held else acc
            for i in range(nx):
                x[b, j, i] = tmp[i]
