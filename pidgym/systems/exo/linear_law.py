"""The exoskeleton's generic discrete controller law: one sample of a per-joint state-space law.

A controller structure of :mod:`pidgym.controllers` (``fopid``, ``pid2dof``, ``adrc``, a
plug-in) runs on the exoskeleton as its :class:`~pidgym.controllers.structure_base.
DiscreteController`, one realisation per row and joint, sampled every control period ``ts``
with the current command held in between (zero-order hold), the sample timing of the digital
PID (:func:`pidgym.systems.exo.pid.pid_sample_row`). Per joint, with ``T`` the interaction
torque (N·m) and ``σ`` the controller's sign (``+1`` assistive)::

    e = σ T,   v = [e, r, ṙ, y] = [e, 0, 0, -e]       (the torque set-point is 0)
    u    = Cd x + Dd v                                 (A)
    i_u  = b + u,   i_cmd = clip(i_u, lo, hi)          (b: the gravity bias current, A)
    x'   = Ad x + Bd v + Bu (i_cmd - b)                (observers see the command realised)

Anti-windup (the PID's codes, :data:`~pidgym.systems.exo.pid.AW_CLAMP` ...), applied to the
states flagged ``integrator``: ``"clamp"`` holds them while the command is saturated and
``e`` pushes further out (``i_u > hi`` and ``e > 0``, or ``i_u < lo`` and ``e < 0``);
``"backcalc"`` adds ``ts (i_cmd - i_u) / (T_t n_I Cd_i)`` to each of the ``n_I`` flagged
states with ``Cd_i != 0``, so their contribution to the command tracks the saturated
command with time constant ``T_t`` (the PID's ``z += ts (i_cmd - i_u)/T_t`` for ``z = Cd_i x_i``).

Packed layout (:func:`pack_law`), ``nx`` states per joint:

``law (B, 2, nx, nx + LAW_EXTRA)``
    per row and joint, row ``m`` of the state: ``Ad[m, :]`` (columns ``0 .. nx``), then
    ``Bd[m, :]`` (:data:`~pidgym.controllers.structure_base.INPUTS` order, 4 columns),
    ``Bu[m]``, ``Cd[m]``, ``integrator[m]`` (offsets ``nx + LAW_BD``, ``nx + LAW_BU`` ...).
``out (B, 2, OUT_SIZE)``
    ``Dd`` (4 columns), then the bias current ``b`` (A).
``xc (B, 2, nx)``
    The controller states, read and written.

``nx = 0`` (shape ``(B, 2, 0, LAW_EXTRA)``) means "no law": the rows run the exoskeleton's
own PID.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidgym.controllers.structure_base import INPUTS, DiscreteController
from pidgym.errors import ShapeError
from pidgym.jit import kernel

__all__ = [
    "ExoLaw",
    "LAW_BD",
    "LAW_BU",
    "LAW_CD",
    "LAW_EXTRA",
    "LAW_INT",
    "OUT_BIAS",
    "OUT_SIZE",
    "empty_law",
    "law_sample",
    "pack_law",
]

LAW_BD = 0
LAW_BU = 4
LAW_CD = 5
LAW_INT = 6
LAW_EXTRA = 7
OUT_BIAS = 4
OUT_SIZE = 5

_AW_CLAMP = 1.0  # the codes of pidgym.systems.exo.pid (AW_CLAMP, AW_BACKCALC)
_AW_BACKCALC = 2.0


def pack_law(
    ad: np.ndarray,
    bd: np.ndarray,
    bu: np.ndarray,
    cd: np.ndarray,
    dd: np.ndarray,
    integrator: np.ndarray,
    bias: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``(law, out)`` of the module docstring from per-joint matrices.

    Parameters
    ----------
    ad : (B, 2, nx, nx); bd : (B, 2, nx, 4); bu, cd, integrator : (B, 2, nx); dd : (B, 2, 4)
        The discrete realisation of each row's two joints.
    bias : (B, 2)
        Bias current per joint, A.
    """
    B, _, nx = bu.shape
    law = np.zeros((B, 2, nx, nx + LAW_EXTRA))
    law[:, :, :, :nx] = ad
    law[:, :, :, nx + LAW_BD : nx + LAW_BD + 4] = bd
    law[:, :, :, nx + LAW_BU] = bu
    law[:, :, :, nx + LAW_CD] = cd
    law[:, :, :, nx + LAW_INT] = integrator
    out = np.zeros((B, 2, OUT_SIZE))
    out[:, :, :4] = dd
    out[:, :, OUT_BIAS] = bias
    return np.ascontiguousarray(law), np.ascontiguousarray(out)


@dataclass(frozen=True, eq=False)
class ExoLaw:
    """The discrete realisations that drive the two joints of ``n`` rows.

    Attributes
    ----------
    joints : (DiscreteController, DiscreteController)
        Shoulder and elbow, ``n`` rows each, the same period and state count.
    """

    joints: tuple[DiscreteController, DiscreteController]

    def __post_init__(self) -> None:
        a, b = self.joints
        if a.n != b.n or a.nx != b.nx or a.ts != b.ts:
            raise ShapeError(
                f"the two joints' controllers must have the same rows, states and period, got "
                f"({a.n}, {a.nx}, {a.ts}) and ({b.n}, {b.nx}, {b.ts})"
            )

    @property
    def n(self) -> int:
        """Rows."""
        return self.joints[0].n

    @property
    def ts(self) -> float:
        """Control period, s."""
        return float(self.joints[0].ts)

    def packed(self, bias: np.ndarray, e0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(law, out, xc0)`` for the kernel: the bias currents ``bias (n, 2)`` (A) and the
        initial states ``x[0] = init @ v[0]`` from the first sampled error ``e0 (n, 2)`` (N·m),
        ``v[0] = [e0, 0, 0, -e0]``."""
        dcs = self.joints

        def stack(name: str) -> np.ndarray:
            return np.stack([np.asarray(getattr(d, name), dtype=float) for d in dcs], axis=1)

        law, out = pack_law(
            stack("ad"), stack("bd"), stack("bu"), stack("cd"), stack("dd"),
            stack("integrator"), np.asarray(bias, dtype=float),
        )  # fmt: skip
        init = np.stack([d.init_matrix for d in dcs], axis=1)  # (n, 2, nx, 4)
        v0 = np.zeros(e0.shape + (len(INPUTS),))
        v0[..., INPUTS.index("e")] = e0
        v0[..., INPUTS.index("y")] = -e0
        xc0 = np.ascontiguousarray(np.einsum("njmi,nji->njm", init, v0))
        return law, out, xc0


def empty_law(n_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(law, out, xc)`` with ``nx = 0``: the rows run the exoskeleton's own PID."""
    return (
        np.zeros((n_rows, 2, 0, LAW_EXTRA)),
        np.zeros((n_rows, 2, OUT_SIZE)),
        np.zeros((n_rows, 2, 0)),
    )


@kernel
def law_sample(
    b: int,
    j: int,
    t_meas: float,
    sg: float,
    lo: float,
    hi: float,
    aw: float,
    tt: float,
    ts: float,
    law: np.ndarray,
    out: np.ndarray,
    xc: np.ndarray,
    xn: np.ndarray,
) -> float:
    """One sample of joint ``j`` of row ``b`` (module docstring): updates ``xc[b, j]`` in
    place and returns the held current command ``i_cmd`` (A).

    ``t_meas`` the interaction torque (N·m), ``sg`` the sign, ``lo, hi`` the command bounds
    (A), ``aw``/``tt`` the anti-windup code and tracking time (s), ``ts`` the period (s);
    ``xn`` a scratch array of at least ``nx`` floats (the next state before it is stored).
    """
    nx = xc.shape[2]
    e = sg * t_meas
    y = -e
    u = out[b, j, 0] * e + out[b, j, 3] * y
    for m in range(nx):
        u += law[b, j, m, nx + LAW_CD] * xc[b, j, m]
    iu = out[b, j, OUT_BIAS] + u
    ic = iu
    if ic > hi:
        ic = hi
    elif ic < lo:
        ic = lo
    ucmd = ic - out[b, j, OUT_BIAS]
    hold = aw == _AW_CLAMP and ((iu > hi and e > 0.0) or (iu < lo and e < 0.0))
    n_int = 0
    for m in range(nx):
        if law[b, j, m, nx + LAW_INT] > 0.5 and law[b, j, m, nx + LAW_CD] != 0.0:
            n_int += 1
    for m in range(nx):
        acc = law[b, j, m, nx + LAW_BD] * e + law[b, j, m, nx + LAW_BD + 3] * y
        acc += law[b, j, m, nx + LAW_BU] * ucmd
        for q in range(nx):
            acc += law[b, j, m, q] * xc[b, j, q]
        if law[b, j, m, nx + LAW_INT] > 0.5:
            if hold:
                acc = xc[b, j, m]
            elif aw == _AW_BACKCALC and law[b, j, m, nx + LAW_CD] != 0.0:
                acc += ts * (ic - iu) / (tt * n_int * law[b, j, m, nx + LAW_CD])
        xn[m] = acc
    for m in range(nx):
        xc[b, j, m] = xn[m]
    return ic
