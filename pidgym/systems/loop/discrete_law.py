"""The compiled step of a batch of discrete controller realisations on user loops.

Every loop controller — the loop PI/PID (:func:`pidgym.controllers.loop_pid.
loop_pid_discrete_controller`) or any structure's :meth:`~pidgym.controllers.structure_base.
ControllerStructure.discretize` — is a :class:`~pidgym.controllers.structure_base.
DiscreteController`, one row per controller. Per row, with ``nc`` states ``x_c`` and the
input vector ``v = [e, r, ṙ, y_meas]`` (``e = r − y_meas``)::

    x_c[0]   = init v_0
    u_k      = Cd x_c + Dd v_k,            u_a = clip(u_k, u_min, u_max)
    x_c[k+1] = Ad x_c + Bd v_k + Bu u_a

Anti-windup by conditional integration: the states flagged ``integrator`` keep their value at
sample ``k`` when ``u_k > u_max`` and ``e_k > 0`` or ``u_k < u_min`` and ``e_k < 0``; an
observer (``Bu ≠ 0``) is fed the applied ``u_a``. A row that is not alive outputs 0 and keeps
its states.

Layout: the coefficients of a block of rows are copied once per run into rows-innermost arrays
(:func:`law_block`), so every sum is a loop over the block's rows that the compiler can
vectorise; :func:`law_step` and :func:`law_first` are inlined into the loops that call them.
Sums run state by state, then input by input (output ``Cd x`` then ``Dd v``;
update ``Bd v`` then ``Bu u_a`` then ``Ad x``); a coefficient that is zero in every row of the
block is skipped, which changes nothing (an exact zero product). Used by the LTI loop
(:mod:`pidgym.systems.loop.simulate`) and the nonlinear loop
(:mod:`pidgym.systems.loop.ode_simulate`).
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel

__all__ = ["law_block", "law_first", "law_step"]


@kernel
def law_block(
    ad: np.ndarray,
    bd: np.ndarray,
    bu: np.ndarray,
    cd: np.ndarray,
    dd: np.ndarray,
    integ: np.ndarray,
    init: np.ndarray,
    i0: int,
    nb: int,
) -> tuple:
    """Rows ``i0..i0+nb-1`` of the realisation's arrays rows-innermost, and the masks of the
    coefficients that are non-zero in some row of the block.

    Returns ``(ka (nc, nc, nb), kb (nc, 4, nb), kbu (nc, nb), kc (nc, nb), kd (4, nb),
    kint (nc, nb), kinit (nc, 4, nb), nz_a (nc, nc), nz_b (nc, 4), nz_bu (nc,), nz_c (nc,),
    nz_d (4,), nz_int (nc,))``.
    """
    nc = ad.shape[1]
    ka = np.empty((nc, nc, nb))
    kb = np.empty((nc, 4, nb))
    kbu = np.empty((nc, nb))
    kc = np.empty((nc, nb))
    kd = np.empty((4, nb))
    kint = np.empty((nc, nb))
    kinit = np.empty((nc, 4, nb))
    for q in range(nb):
        r = i0 + q
        for a in range(nc):
            kbu[a, q] = bu[r, a]
            kc[a, q] = cd[r, a]
            kint[a, q] = integ[r, a]
            for j in range(nc):
                ka[a, j, q] = ad[r, a, j]
            for j in range(4):
                kb[a, j, q] = bd[r, a, j]
                kinit[a, j, q] = init[r, a, j]
        for j in range(4):
            kd[j, q] = dd[r, j]
    nz_a = np.zeros((nc, nc), np.bool_)
    nz_b = np.zeros((nc, 4), np.bool_)
    nz_bu = np.zeros(nc, np.bool_)
    nz_c = np.zeros(nc, np.bool_)
    nz_d = np.zeros(4, np.bool_)
    nz_int = np.zeros(nc, np.bool_)
    for q in range(nb):
        for a in range(nc):
            nz_bu[a] |= kbu[a, q] != 0.0
            nz_c[a] |= kc[a, q] != 0.0
            nz_int[a] |= kint[a, q] != 0.0
            for j in range(nc):
                nz_a[a, j] |= ka[a, j, q] != 0.0
            for j in range(4):
                nz_b[a, j] |= kb[a, j, q] != 0.0
        for j in range(4):
            nz_d[j] |= kd[j, q] != 0.0
    return ka, kb, kbu, kc, kd, kint, kinit, nz_a, nz_b, nz_bu, nz_c, nz_d, nz_int


@inline_kernel
def law_first(
    kinit: np.ndarray, xc: np.ndarray, ev: np.ndarray, r: float, rd: float, ym: np.ndarray
) -> None:
    """``x_c = init v`` at the first sample, into ``xc (nc, nb)``."""
    nc, _, nb = kinit.shape
    for a in range(nc):
        for q in range(nb):
            xc[a, q] = (
                kinit[a, 0, q] * ev[q] + kinit[a, 1, q] * r + kinit[a, 2, q] * rd
                + kinit[a, 3, q] * ym[q]
            )  # fmt: skip


@inline_kernel
def law_step(
    ka: np.ndarray,
    kb: np.ndarray,
    kbu: np.ndarray,
    kc: np.ndarray,
    kd: np.ndarray,
    kint: np.ndarray,
    nz_a: np.ndarray,
    nz_b: np.ndarray,
    nz_bu: np.ndarray,
    nz_c: np.ndarray,
    nz_d: np.ndarray,
    nz_int: np.ndarray,
    xc: np.ndarray,
    xcn: np.ndarray,
    ev: np.ndarray,
    r: float,
    rd: float,
    ym: np.ndarray,
    alive: np.ndarray,
    u_min: float,
    u_max: float,
    uk: np.ndarray,
    ua: np.ndarray,
) -> None:
    """One sample of the law (module docstring) for a block: ``uk (nb,)`` the unlimited and
    ``ua (nb,)`` the applied output, ``xcn (nc, nb)`` the next states from ``xc``."""
    nc = xc.shape[0]
    nb = xc.shape[1]
    for q in range(nb):
        uk[q] = 0.0
    for a in range(nc):
        if nz_c[a]:
            for q in range(nb):
                uk[q] += kc[a, q] * xc[a, q]
    if nz_d[0]:
        for q in range(nb):
            uk[q] += kd[0, q] * ev[q]
    if nz_d[1]:
        for q in range(nb):
            uk[q] += kd[1, q] * r
    if nz_d[2]:
        for q in range(nb):
            uk[q] += kd[2, q] * rd
    if nz_d[3]:
        for q in range(nb):
            uk[q] += kd[3, q] * ym[q]
    for q in range(nb):
        if not alive[q]:
            uk[q] = 0.0
        ua[q] = min(max(uk[q], u_min), u_max)
    for a in range(nc):
        for q in range(nb):
            xcn[a, q] = 0.0
        if nz_b[a, 0]:
            for q in range(nb):
                xcn[a, q] += kb[a, 0, q] * ev[q]
        if nz_b[a, 1]:
            for q in range(nb):
                xcn[a, q] += kb[a, 1, q] * r
        if nz_b[a, 2]:
            for q in range(nb):
                xcn[a, q] += kb[a, 2, q] * rd
        if nz_b[a, 3]:
            for q in range(nb):
                xcn[a, q] += kb[a, 3, q] * ym[q]
        if nz_bu[a]:
            for q in range(nb):
                xcn[a, q] += kbu[a, q] * ua[q]
        for j in range(nc):
            if nz_a[a, j]:
                for q in range(nb):
                    xcn[a, q] += ka[a, j, q] * xc[j, q]
        if nz_int[a]:
            for q in range(nb):
                u = uk[q]
                hold = (u > u_max and ev[q] > 0.0) or (u < u_min and ev[q] < 0.0)
                if hold and kint[a, q] != 0.0:
                    xcn[a, q] = xc[a, q]
        for q in range(nb):
            if not alive[q]:
                xcn[a, q] = xc[a, q]
