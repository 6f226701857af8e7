"""Linear ADRC with Gao's bandwidth parameterisation for one CTC-linearised joint.

Gao (2003), "Scaling and bandwidth-parameterization based controller tuning", Proc. American
Control Conference, pp. 4989-4996. The joint after computed torque is ``ÿ = b u + f`` (``b = 1``
for an exact model; ``f`` lumps model error, disturbance and whatever the CTC misses). An
order-3 extended state observer (ESO) estimates ``z = [y, ẏ, f]``::

    ż = A z + B0 u_cmd + Lo (y - z1),   A = [[0,1,0],[0,0,1],[0,0,0]],  B0 = [0, b0, 0]ᵀ
    Lo = [3 ω_o, 3 ω_o², ω_o³]ᵀ            (observer poles all at -ω_o)

and the control law, with ``kp = ω_c²``, ``kd = 2 ω_c`` (controller poles at -ω_c)::

    u = (kp (r - z1) + kd (γ ṙ - z2) - z3) / b0

``γ = 0`` is Gao's set-point form (default); ``reference_rate=True`` sets ``γ = 1`` (the
trajectory-tracking form: without it a moving reference lags by ``kd ṙ / kp = 2 ṙ/ω_c``).
Parameters ``b0`` (-), ``omega_c``, ``omega_o`` (rad/s). ``u_cmd`` is the whole linearised
command the computed torque receives (``u`` plus the θ̈d feed-forward), so ``z3`` estimates
only what CTC does not cancel. With ``b0 = b`` the continuous closed loop has the poles
``(s + ω_c)²(s + ω_o)³`` (separation principle; :func:`closed_loop_matrix`).

Discretisation (``method="zoh"``): the ESO is discretised exactly for ``u_cmd`` and ``y`` held
over the sample, ``z[k+1] = Φ z[k] + Γ_u u_cmd[k] + Γ_y y[k]`` with ``Φ = exp((A - Lo c) ts)``
(so ``eig Φ = exp(-ω_o ts)``, triple) and ``u[k]`` computed from ``z[k]`` (the predictive
estimate, no direct feed-through of ``y[k]``). ``method="tustin"`` uses the bilinear
``Φ, Γ`` of the ESO instead, with the same predictive output. No state is an integrator:
saturation is left to the observer; the Delta simulator feeds it, while a torque saturates,
the command the clipped torque realises (:mod:`pidgym.systems.delta.block`). The ESO starts
at ``z = [y0, 0, 0]`` (the first measurement).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.controllers.structure_base import (
    INPUTS,
    N_IN,
    ControllerStructure,
    DiscreteController,
    Parameter,
    c2d_batch,
    check_ts,
    ss_response,
)
from pidgym.errors import ConfigError

__all__ = ["ADRC", "closed_loop_matrix", "eso_matrices"]

_A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])


def eso_matrices(b0: np.ndarray, omega_o: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A - Lo c (n, 3, 3), B0 (n, 3), Lo (n, 3))`` of the ESO for ``b0``, ``omega_o (n,)``."""
    n = b0.shape[0]
    lo = np.stack([3.0 * omega_o, 3.0 * omega_o**2, omega_o**3], axis=1)
    ae = np.broadcast_to(_A, (n, 3, 3)).copy()
    ae[:, :, 0] -= lo
    b = np.zeros((n, 3))
    b[:, 1] = b0
    return ae, b, lo


def closed_loop_matrix(P: Any, b: float = 1.0) -> np.ndarray:
    """Continuous closed-loop matrix ``(n, 5, 5)`` of plant ``ÿ = b u`` + ESO + control law.

    States ``[y, ẏ, z1, z2, z3]``, reference 0; its eigenvalues are the closed-loop poles.
    """
    st = ADRC()
    b0, wc, wo = st.unpack(P)
    n = b0.shape[0]
    ae, b_eso, lo = eso_matrices(b0, wo)
    k = np.stack([wc**2, 2.0 * wc, np.ones(n)], axis=1) / b0[:, None]  # u = -k z
    m = np.zeros((n, 5, 5))
    m[:, 0, 1] = 1.0
    m[:, 1, 2:] = -b * k
    m[:, 2:, 0] = lo
    m[:, 2:, 2:] = ae - b_eso[:, :, None] * k[:, None, :]
    return m


class ADRC(ControllerStructure):
    """Linear ADRC (see the module docstring).

    Parameters
    ----------
    reference_rate : bool
        Use ``kd (ṙ - z2)`` instead of ``-kd z2`` (trajectory tracking), default False.
    method : {"zoh", "tustin"}
        Discretisation of the ESO, default ``"zoh"``.
    """

    name = "adrc"

    def __init__(self, reference_rate: bool = False, method: str = "zoh") -> None:
        if method not in ("zoh", "tustin"):
            raise ConfigError(f"method must be 'zoh' or 'tustin' for adrc, got {method!r}")
        self.reference_rate = bool(reference_rate)
        self.method = method

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        pos = dict(domain=(0.0, float("inf")), open_domain=True)
        return (
            Parameter(
                "b0", "-", 0.1, 10.0, True, "input-gain estimate (1 for an exact CTC)",
                (0.1, 10.0), 1.0, 2.0, **pos,
            ),
            Parameter(
                "omega_c", "rad/s", 5.0, 500.0, True, "controller bandwidth",
                (0.1, 10.0), 0.0, 1.0, **pos,
            ),
            Parameter(
                "omega_o", "rad/s", 10.0, 5000.0, True, "observer bandwidth",
                (0.3, 100.0), 0.0, 1.0, **pos,
            ),
        )  # fmt: skip

    def unpack(self, P: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Checked ``(b0, omega_c, omega_o)`` columns ``(n,)``."""
        P = self.check(P)
        self.positive(P, "b0", "omega_c", "omega_o")
        return tuple(self.column(P, c) for c in ("b0", "omega_c", "omega_o"))  # type: ignore[return-value]

    def _feedback(self, P: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b0, wc, wo = self.unpack(P)
        n = b0.shape[0]
        ae, b_eso, lo = eso_matrices(b0, wo)
        k = np.stack([wc**2, 2.0 * wc, np.ones(n)], axis=1) / b0[:, None]
        acl = ae - b_eso[:, :, None] * k[:, None, :]
        return acl, lo, k, np.zeros(n)

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        """Feedback part ``C(jω) = K (jωI - A_c)^-1 Lo`` ``(n, m)`` with ``u = -C y`` (r = 0),
        ``A_c = A - Lo c - B0 K``, ``K = [kp, kd, 1]/b0``: the loop on the joint is
        ``L = b C/s²``."""
        acl, lo, k, d = self._feedback(P)
        w = np.asarray(omega, dtype=np.float64)
        return ss_response(acl, lo, k, d, 1j * w)

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        """Discrete ESO (ZOH by default) and control law per row (module docstring)."""
        ts = check_ts(ts)
        b0, wc, wo = self.unpack(P)
        n = b0.shape[0]
        ae, b_eso, lo = eso_matrices(b0, wo)
        bin_ = np.stack([b_eso, lo], axis=2)  # inputs [u_cmd, y]
        ad, bd2, _, _ = c2d_batch(
            ae, bin_, np.zeros((n, 1, 3)), np.zeros((n, 1, 2)), ts, self.method
        )
        bd = np.zeros((n, 3, N_IN))
        bd[:, :, INPUTS.index("y")] = bd2[:, :, 1]
        bu = bd2[:, :, 0].copy()
        cd = -np.stack([wc**2, 2.0 * wc, np.ones(n)], axis=1) / b0[:, None]
        dd = np.zeros((n, N_IN))
        dd[:, INPUTS.index("r")] = wc**2 / b0
        if self.reference_rate:
            dd[:, INPUTS.index("r_dot")] = 2.0 * wc / b0
        init = np.zeros((n, 3, N_IN))
        init[:, 0, INPUTS.index("y")] = 1.0  # the ESO starts at the first measurement
        return DiscreteController(ad, bd, bu, cd, dd, np.zeros((n, 3)), ts, self.method, init)
