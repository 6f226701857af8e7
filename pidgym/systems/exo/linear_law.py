"""The exoskeleton's sample of a controller structure's discrete law, on both joints of a row.

A controller structure of :mod:`pidgym.controllers` (``fopid``, ``pid2dof``, ``adrc``, a
plug-in) runs on the exoskeleton as its :class:`~pidgym.controllers.structure_base.
DiscreteController`, one realisation per row and joint packed by
:func:`pidgym.sim.linear_law.pack_channels` (two channels: shoulder, elbow) and stepped by the
engine's array-form law (:func:`~pidgym.sim.linear_law.law_output_k`,
:func:`~pidgym.sim.linear_law.law_update_k`), sampled every control period ``ts`` with the
current command held in between (zero-order hold), the sample timing of the digital PID
(:func:`pidgym.systems.exo.pid.pid_sample_row`). Per joint, with ``T`` the interaction torque
(N·m) and ``σ`` the controller's sign (``+1`` assistive)::

    e = σ T,   v = [e, r, ṙ, y] = [e, 0, 0, -e]       (the torque set-point is 0)
    u    = C x + D v                                   (A)
    i_u  = b + u,   i_cmd = clip(i_u, lo, hi)          (b: the gravity bias current, A)
    x'   = A x + B v + Bu (i_cmd - b)                  (observers see the command realised)

Anti-windup (the PID's codes, :data:`~pidgym.systems.exo.pid.AW_CLAMP` ...), applied to the
states the realisation flags as held (integrators): ``"clamp"`` freezes them while the
command is saturated and ``e`` pushes further out (``i_u > hi`` and ``e > 0``, or
``i_u < lo`` and ``e < 0``); ``"backcalc"`` adds ``ts (i_cmd - i_u) / (T_t n_I C_i)`` to each
of the ``n_I`` flagged states with ``C_i != 0`` after the update, so their contribution to the
command tracks the saturated command with time constant ``T_t`` (the PID's
``z += ts (i_cmd - i_u)/T_t`` for ``z = C_i x_i``).

Kernel arrays (:meth:`ExoLaw.packed`): ``coef (B, 2, width)`` (the engine's packed laws,
:class:`~pidgym.sim.linear_law.LawLayout`), ``bias (B, 2)`` (A) and the states
``xc (B, 2, nx)`` (read and written). ``nx = 0`` (:func:`empty_law`) means "no law": the rows
run the exoskeleton's own PID.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pidgym.controllers.structure_base import INPUTS, DiscreteController
from pidgym.errors import ShapeError
from pidgym.jit import inline_kernel, kernel
from pidgym.sim.linear_law import law_init_k, law_output_k, law_update_k, pack_channels

__all__ = ["ExoLaw", "empty_law", "law_sample_row"]

_AW_CLAMP = 1.0  # the codes of pidgym.systems.exo.pid (AW_CLAMP, AW_BACKCALC)
_AW_BACKCALC = 2.0
_NI = len(INPUTS)
_IE = INPUTS.index("e")
_IY = INPUTS.index("y")


@dataclass(frozen=True, eq=False)
class ExoLaw:
    """The discrete realisations that drive the two joints of ``n`` rows.

    Attributes
    ----------
    joints : (DiscreteController, DiscreteController)
        Shoulder and elbow, ``n`` rows each, the same period.
    """

    joints: tuple[DiscreteController, DiscreteController]

    def __post_init__(self) -> None:
        a, b = self.joints
        if a.n != b.n or a.ts != b.ts:
            raise ShapeError(
                f"the two joints' controllers must have the same rows and period, got "
                f"({a.n}, {a.ts}) and ({b.n}, {b.ts})"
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
        """``(coef, bias, xc0)`` for the kernel: the bias currents ``bias (n, 2)`` (A) and the
        initial states ``x[0] = X0 v[0]`` from the first sampled error ``e0 (n, 2)`` (N·m),
        ``v[0] = [e0, 0, 0, -e0]``."""
        law = pack_channels(list(self.joints))
        nx = law.layout.nx
        v0 = np.zeros((self.n, 2, _NI))
        v0[..., _IE] = e0
        v0[..., _IY] = -np.asarray(e0, dtype=float)
        xc0 = np.zeros((self.n, 2, nx))
        law_init_k(law.coef, nx, xc0, v0)
        return law.coef, np.ascontiguousarray(bias, dtype=float), xc0


def empty_law(n_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(coef, bias, xc)`` with ``nx = 0``: the rows run the exoskeleton's own PID."""
    return np.zeros((n_rows, 2, 0)), np.zeros((n_rows, 2)), np.zeros((n_rows, 2, 0))


@inline_kernel
def _command(e: float, iu: float, lo: float, hi: float, aw: float) -> tuple[float, float, float]:
    """``(i_u, i_cmd, freeze)`` of one joint: the clipped command and the clamp decision."""
    ic = iu
    if ic > hi:
        ic = hi
    elif ic < lo:
        ic = lo
    push = (iu > hi and e > 0.0) or (iu < lo and e < 0.0)
    return iu, ic, 1.0 if aw == _AW_CLAMP and push else 0.0


@kernel
def law_sample_row(
    b: int,
    t1: float,
    t2: float,
    sg: float,
    bnd: np.ndarray,
    aw: float,
    tt: float,
    ts: float,
    coef: np.ndarray,
    bias: np.ndarray,
    xc: np.ndarray,
    v: np.ndarray,
    uc: np.ndarray,
    fz: np.ndarray,
) -> tuple[float, float]:
    """One sample of both joints of row ``b`` (module docstring): updates ``xc[b]`` in place
    and returns the held current commands ``(i_cmd1, i_cmd2)`` (A).

    ``t1, t2`` the interaction torques (N·m), ``sg`` the sign, ``bnd (2, 2)`` the command
    bounds ``lo, hi`` per joint (A), ``aw``/``tt`` the anti-windup code and tracking time
    (s), ``ts`` the period (s); ``v (1, 2, 4)``, ``uc``, ``fz (1, 2)`` scratch arrays.
    """
    nx = xc.shape[2]
    cb = coef[b : b + 1]
    xb = xc[b : b + 1]
    for j in range(2):
        e = sg * (t1 if j == 0 else t2)
        v[0, j, 0] = e
        v[0, j, 1] = 0.0
        v[0, j, 2] = 0.0
        v[0, j, 3] = -e
    u = law_output_k(cb, nx, xb, v)
    iu1, ic1, f1 = _command(v[0, 0, 0], bias[b, 0] + u[0, 0], bnd[0, 0], bnd[0, 1], aw)
    iu2, ic2, f2 = _command(v[0, 1, 0], bias[b, 1] + u[0, 1], bnd[1, 0], bnd[1, 1], aw)
    fz[0, 0] = f1
    fz[0, 1] = f2
    uc[0, 0] = ic1 - bias[b, 0]
    uc[0, 1] = ic2 - bias[b, 1]
    law_update_k(cb, nx, xb, v, uc, fz)
    if aw == _AW_BACKCALC:
        o_c = nx * nx + nx * _NI + nx
        o_h = o_c + nx + _NI
        for j in range(2):
            n_int = 0
            for i in range(nx):
                if coef[b, j, o_h + i] != 0.0 and coef[b, j, o_c + i] != 0.0:
                    n_int += 1
            for i in range(nx):
                ci = coef[b, j, o_c + i]
                if coef[b, j, o_h + i] != 0.0 and ci != 0.0:
                    d = (ic1 - iu1) if j == 0 else (ic2 - iu2)
                    xc[b, j, i] += ts * d / (tt * n_int * ci)
    return ic1, ic2
