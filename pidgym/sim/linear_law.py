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
block lane ``r`` is ``W[m * LANES + r]`` (the layout of a row-block SIMD kernel, :data:`LANES`
rows per block). The caller gives the offsets (in rows of ``W``) of the coefficients, of the
law's states (``nx`` consecutive rows), of its inputs (its ``ni`` inputs, then the command
``u_cmd``, in consecutive rows), of the output and of the scratch rows; so the inputs can sit
at rows fixed at compile time whatever ``nx``, and the caller's row loops that write them
keep constant offsets. The output and the update evaluate only
the products whose coefficient is non-zero in some row or channel of the batch
(:class:`LawTerms`, found once when packing: a FOPID's 20-state Oustaloup realisation has 140
of its 500 update products), the ``LANES`` sums held in registers.

**Arithmetic.** Sums run state by state, then input by input, in that order (output
``C x`` then ``D v``; update ``A x`` then ``B v`` then ``Bu u_cmd``), so the two-state
realisation of the filtered PID (:func:`pidgym.controllers.fopid.pid_discrete_controller`,
zeros where the PID has none) reproduces the dedicated PID kernels
(:mod:`pidgym.controllers.pid_kernels`) bit for bit: a product with an exact zero adds an
exact zero (so leaving it out changes nothing for finite states), a product with an exact one
is exact.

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
from pidgym.jit import inline_kernel, kernel

__all__ = [
    "N_INPUTS",
    "LANES",
    "LawLayout",
    "LawTerms",
    "LinearLaw",
    "law_init_block",
    "law_init_k",
    "law_layout",
    "law_terms",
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

LANES = 8
"""Rows of a block in the row-block form: value ``m`` of lane ``r`` is ``W[m * LANES + r]``.
The output and update steps keep the ``LANES`` sums in registers (no store inside the loop
over the products) and run every lane (lanes without a row hold zeros)."""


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


class LawTerms(NamedTuple):
    """The products the block steps evaluate: the entries that are non-zero in some row or
    channel of a batch, in the order of the sums (module docstring).

    Attributes
    ----------
    update : (n_u, 3) int64
        ``(i, c, s)``: ``x⁺[i] += coef[c] · source[s]``, grouped by ``i``, with ``c`` the
        offset in the packed law and ``s`` the source: state ``s < nx``, input ``s − nx``
        for ``nx <= s < nx + ni``, the command ``u_cmd`` for ``s = nx + ni``.
    starts : (nx + 1,) int64
        The terms of state ``i`` are ``update[starts[i]:starts[i + 1]]``.
    output : (n_o, 2) int64
        ``(c, s)``: ``u += coef[c] · source[s]``.
    """

    update: np.ndarray
    starts: np.ndarray
    output: np.ndarray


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
    terms : LawTerms
        The batch's non-zero products (what the block steps evaluate).
    """

    coef: np.ndarray
    layout: LawLayout
    ts: float
    terms: LawTerms

    @property
    def n(self) -> int:
        """Rows."""
        return int(self.coef.shape[0])

    @property
    def channels(self) -> int:
        """Channels per row."""
        return int(self.coef.shape[1])


def law_terms(coef: np.ndarray, lay: LawLayout) -> LawTerms:
    """The :class:`LawTerms` of packed laws ``coef (n, n_ch, width)``: every entry of ``A``,
    ``B``, ``Bu``, ``C``, ``D`` that is non-zero in some row or channel, in summation order."""
    nz = np.any(coef.reshape(-1, lay.width) != 0.0, axis=0)
    nx, ni = lay.nx, lay.ni
    update: list[tuple[int, int, int]] = []
    starts = [0]
    for i in range(nx):
        cands = [(lay.a + i * nx + m, m) for m in range(nx)]
        cands += [(lay.b + i * ni + q, nx + q) for q in range(ni)]
        cands += [(lay.bu + i, nx + ni)]
        update += [(i, c, src) for c, src in cands if nz[c]]
        starts.append(len(update))
    cands = [(lay.c + m, m) for m in range(nx)] + [(lay.d + q, nx + q) for q in range(ni)]
    output = [(c, src) for c, src in cands if nz[c]]
    return LawTerms(
        update=np.array(update, dtype=np.int64).reshape(-1, 3),
        starts=np.array(starts, dtype=np.int64),
        output=np.array(output, dtype=np.int64).reshape(-1, 2),
    )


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
        Channels per row that run the row's law (e.g. the joints of a robot).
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
    lay = law_layout(nx)
    return LinearLaw(coef=coef, layout=lay, ts=float(dc.ts), terms=law_terms(coef, lay))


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
    lay = law_layout(nx)
    return LinearLaw(coef=coef, layout=lay, ts=float(dcs[0].ts), terms=law_terms(coef, lay))


# ---------------------------------------------------------------------------------------
# row-block form: W[m * LANES + r]
# ---------------------------------------------------------------------------------------


@kernel
def law_load_block(W, coef, b0, nr, j, oc):
    """Copy the packed law of channel ``j`` of rows ``b0 .. b0 + nr - 1`` (``coef (n, n_ch,
    width)``) into lanes ``0 .. nr - 1`` of the rows ``oc .. oc + width - 1`` of ``W``."""
    width = coef.shape[2]
    for c in range(width):
        for r in range(nr):
            W[(oc + c) * LANES + r] = coef[b0 + r, j, c]


@inline_kernel
def law_init_block(W, nx, ni, oc, ox, ov):
    """First sample: states ``x = X0 v`` at rows ``ox .. ox + nx - 1`` from the inputs at
    ``ov .. ov + ni - 1`` (law at ``oc``, :func:`law_layout` offsets), every lane."""
    o0 = oc + nx * nx + nx * ni + nx + nx + ni + nx  # LawLayout.x0
    for i in range(nx):
        for r in range(LANES):
            W[(ox + i) * LANES + r] = W[(o0 + i * ni) * LANES + r] * W[ov * LANES + r]
        for q in range(1, ni):
            for r in range(LANES):
                W[(ox + i) * LANES + r] += (
                    W[(o0 + i * ni + q) * LANES + r] * W[(ov + q) * LANES + r]
                )


@inline_kernel
def _source_row(ox, ov, nx, s):
    """Row of term source ``s``: state ``s`` at ``ox + s`` for ``s < nx``, else input (or the
    command, the entry after the inputs) ``s - nx`` at ``ov + s - nx``."""
    return ox + s if s < nx else ov + (s - nx)


@inline_kernel
def _sum_products(W, oc, ox, ov, nx, cols, t0, t1):
    """The ``LANES`` sums of the products ``t0 .. t1 - 1`` of a :class:`LawTerms` table
    (``cols[t, -2]`` the coefficient offset, ``cols[t, -1]`` the source, at
    :func:`_source_row`), in order."""
    if t1 <= t0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    a = max((oc + cols[t0, -2]) * LANES, 0)
    x = max(_source_row(ox, ov, nx, cols[t0, -1]) * LANES, 0)
    s0 = W[a] * W[x]
    s1 = W[a + 1] * W[x + 1]
    s2 = W[a + 2] * W[x + 2]
    s3 = W[a + 3] * W[x + 3]
    s4 = W[a + 4] * W[x + 4]
    s5 = W[a + 5] * W[x + 5]
    s6 = W[a + 6] * W[x + 6]
    s7 = W[a + 7] * W[x + 7]
    for t in range(t0 + 1, t1):
        a = max((oc + cols[t, -2]) * LANES, 0)
        x = max(_source_row(ox, ov, nx, cols[t, -1]) * LANES, 0)
        s0 += W[a] * W[x]
        s1 += W[a + 1] * W[x + 1]
        s2 += W[a + 2] * W[x + 2]
        s3 += W[a + 3] * W[x + 3]
        s4 += W[a + 4] * W[x + 4]
        s5 += W[a + 5] * W[x + 5]
        s6 += W[a + 6] * W[x + 6]
        s7 += W[a + 7] * W[x + 7]
    return s0, s1, s2, s3, s4, s5, s6, s7


@inline_kernel
def _store_lanes(W, o, s0, s1, s2, s3, s4, s5, s6, s7):
    W[o] = s0
    W[o + 1] = s1
    W[o + 2] = s2
    W[o + 3] = s3
    W[o + 4] = s4
    W[o + 5] = s5
    W[o + 6] = s6
    W[o + 7] = s7


@inline_kernel
def law_output_block(W, nx, oc, ox, ov, ou, terms):
    """``u = C x + D v`` of the ``LANES`` block rows into row ``ou``: law at ``oc``, its
    ``nx`` states at rows ``ox, ox + 1, ...``, its ``ni`` inputs then the command at rows
    ``ov, ov + 1, ...``; ``terms`` a :class:`LawTerms` (the non-zero products, states first,
    then inputs)."""
    s0, s1, s2, s3, s4, s5, s6, s7 = _sum_products(W, oc, ox, ov, nx, terms.output, 0,
                                                   terms.output.shape[0])  # fmt: skip
    _store_lanes(W, max(ou * LANES, 0), s0, s1, s2, s3, s4, s5, s6, s7)


@inline_kernel
def law_update_block(W, nx, ni, oc, ox, ov, ofz, ot, terms):
    """``x ← A x + B v + Bu u_cmd`` of the ``LANES`` block rows: law at ``oc``, its states at
    rows ``ox, ox + 1, ...``, its inputs then the command at rows ``ov, ov + 1, ...``;
    ``terms`` a :class:`LawTerms` (the non-zero products in summation order). States whose
    hold mask is set keep their value where the freeze flag at row ``ofz`` is non-zero. Rows
    ``ot .. ot + nx - 1`` are scratch."""
    o_h = oc + nx * nx + nx * ni + nx + nx + ni  # LawLayout.hold
    for i in range(nx):
        s0, s1, s2, s3, s4, s5, s6, s7 = _sum_products(
            W, oc, ox, ov, nx, terms.update, terms.starts[i], terms.starts[i + 1]
        )
        _store_lanes(W, max((ot + i) * LANES, 0), s0, s1, s2, s3, s4, s5, s6, s7)
    fz = max(ofz * LANES, 0)
    for i in range(nx):
        h = max((o_h + i) * LANES, 0)
        x = max((ox + i) * LANES, 0)
        t = max((ot + i) * LANES, 0)
        for r in range(LANES):
            held = (W[fz + r] != 0.0) & (W[h + r] != 0.0)
            W[x + r] = W[x + r] if held else W[t + r]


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
