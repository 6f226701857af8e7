"""Loop-at-a-time frequency figures of the exoskeleton's 2 × 2 torque loop (docs/goals.md).

Plant: the small-signal model of :mod:`pidgym.systems.exo.linear_model` (commanded currents → ``T``,
``dT/dt``). Controller: the continuous PID of :mod:`pidgym.systems.exo.pid` per joint
``j`` with ``σ`` its sign (``+1`` assistive), acting on ``e = σ T_j``::

    exact derivative:     i_j = σ (c_T(s) T_j + Kd dT_j/dt),   c_T = Kp + Ki/s
    filtered derivative:  i_j = σ c_T(s) T_j,   c_T = Kp + Ki/s + Kd s / (1 + s/ω_f)

(the anti-windup acts only when saturated: no small-signal effect). With the plant responses
``G_T(s)``, ``G_D(s)`` (2 × 2, from ``i_cmd`` to ``T`` and ``dT/dt``) the return ratio at the
controller outputs in negative-feedback form is ``F = −σ (diag(c_T) G_T + diag(c_D) G_D)``
(``c_D = Kd`` exact, 0 filtered). Breaking joint ``i``'s controller output with the other
joint ``j`` closed gives the **loop-at-a-time** loop (Skogestad & Postlethwaite 2005, §9.2)::

    L_i = F_ii − F_ij F_ji / (1 + F_jj),   S_i = 1/(1 + L_i),   T_i = L_i/(1 + L_i)

Figures of each ``L_i`` (same definitions as :mod:`pidgym.analysis.loop_analysis`):
phase crossovers (every sign change of Im L on the grid, 32 bisection steps on log ω, kept
where Re L < 0) give every gain margin
``−1/Re L``; gain crossovers (``|L| = 1``) give ``PM = (∠L mod 360°) − 180°``, reported at the
crossing with the smallest ``|PM|`` (python-control's choice) with its ``ω_c``; delay margin
``min PM_k/ω_k`` (0 if a PM ≤ 0); ``Ms = max|S|``, ``Mt = max|T|``, disk margin
``1/max|S − 1/2|`` (Seiler, Packard & Gahinet 2020): the :data:`N_PEAKS` largest local
maxima on the grid, each refined by 20 golden-section steps on ``log ω`` between its grid
neighbours (the two arm modes can give close, sharp peaks). Default grid: 1400 log-spaced
points over 1e-2–1e5 rad/s (it contains the arm modes ≈ 10–40 rad/s, the armature pole
``R_A/L_A`` ≈ 1900 rad/s and the crossovers of the gain box).

Stability: eigenvalues of the closed-loop matrix with both loops closed (plant, integrators,
derivative filters); stable iff every real part < 0. An integrator with ``Ki = 0`` is an
undriven constant (the gravity bias) and is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.systems.exo.linear_model import ExoLinearModel
from pidgym.systems.exo.pid import ExoPIDConfig, check_gains

GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)
DEFAULT_OMEGA = np.logspace(-2.0, 5.0, 1400)
"""Default frequency grid, rad/s."""
N_PEAKS = 4
"""Grid local maxima refined per figure and row (lightly damped arm modes give close peaks)."""


@dataclass(frozen=True, eq=False)
class ExoLoopFigures:
    """Per-candidate, per-model, per-joint figures, each ``(n, k, 2)`` (stable: ``(n, k)``).

    Angles deg, frequencies rad/s, gain margins dB (``gm_lower_db`` ≤ 0 or ``-inf``), delay s.
    """

    stable: np.ndarray
    max_real_pole: np.ndarray
    pm: np.ndarray
    wc: np.ndarray
    delay: np.ndarray
    gm_upper_db: np.ndarray
    gm_lower_db: np.ndarray
    ms: np.ndarray
    mt: np.ndarray
    disk: np.ndarray


def _check_config(config: ExoPIDConfig) -> None:
    if float(config.control_period) > 0.0:
        raise ConfigError(
            "exoskeleton frequency goals use the continuous PID; set control_period=0 "
            f"(got {config.control_period} s)"
        )


def controller_parts(gains: np.ndarray, config: ExoPIDConfig, w: np.ndarray) -> tuple:
    """``(c_T, c_D)`` of every joint, ``(..., 2)`` complex, at ``w`` rad/s (module docstring).

    ``gains (n, 6)``; ``w`` broadcastable against ``(n, 1)`` — ``(m,)`` or ``(n, m)`` —
    giving ``(n, m, 2)``. Units: A/(N·m) and A·s/(N·m).
    """
    s = 1j * np.asarray(w, dtype=float)
    if s.ndim == 1:
        s = np.broadcast_to(s, (gains.shape[0], s.size))
    s = s[..., None]
    kp, ki, kd = gains[:, None, 0::3], gains[:, None, 1::3], gains[:, None, 2::3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ct = kp + ki / s
    if config.derivative == "filtered":
        ct = ct + kd * s / (1.0 + s / config.omega_f)
        cd = np.zeros_like(ct)
    else:
        cd = np.broadcast_to(kd + 0j, ct.shape)
    return ct, cd


def plant_response(lin: ExoLinearModel, models: np.ndarray, w: np.ndarray) -> tuple:
    """``(G_T, G_D)`` ``(r, 2, 2)`` of model rows ``models (r,)`` at per-row ``w (r,)`` rad/s."""
    A, B, C = lin.A[models], lin.B[models], lin.C[models]
    M = 1j * w[:, None, None] * np.eye(lin.nx) - A
    X = np.linalg.solve(M, B)
    G = C @ X + lin.D[models]
    return G[:, :2], G[:, 2:]


class _Evaluator:
    """``L_i`` for flat rows (candidate, model, joint) at per-row frequencies; ``parts(cand,
    w)`` gives the controller's ``(c_T, c_D)`` ``(r, 2)`` of candidates ``cand (r,)`` at
    ``w (r,)``."""

    def __init__(self, parts, lin, sign):
        self.parts, self.lin, self.sign = parts, lin, sign

    def __call__(self, cand, model, joint, w):
        gt, gd = plant_response(self.lin, model, w)
        ct, cd = self.parts(cand, w)
        F = -self.sign * (ct[:, :, None] * gt + cd[:, :, None] * gd)
        r = np.arange(w.size)
        i, j = joint, 1 - joint
        return F[r, i, i] - F[r, i, j] * F[r, j, i] / (1.0 + F[r, j, j])


def _pid_parts(gains: np.ndarray, config: ExoPIDConfig):
    def parts(cand, w):
        ct, cd = controller_parts(gains[cand], config, w[:, None])
        return ct[:, 0], cd[:, 0]

    return parts


def _structure_parts(X: np.ndarray, structure: Any):
    def parts(cand, w):
        ct = np.empty((cand.size, 2), dtype=complex)
        for c in np.unique(cand):
            rows = np.nonzero(cand == c)[0]
            ct[rows] = structure.frequency_response(X[c : c + 1], w[rows])[0]
        return ct, np.zeros_like(ct)

    return parts


def _bisect(fun, a, b, n_iter=32):
    fa = fun(np.exp(a))
    for _ in range(n_iter):
        mid = 0.5 * (a + b)
        fm = fun(np.exp(mid))
        same = np.signbit(fm) == np.signbit(fa)
        a, fa, b = np.where(same, mid, a), np.where(same, fm, fa), np.where(same, b, mid)
    return np.exp(0.5 * (a + b))


def _golden_max(fun, a, b, n_iter=20):
    """Golden-section maximum of ``fun(exp(u))`` per entry, ``u`` in ``[a, b]``."""
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = fun(np.exp(c)), fun(np.exp(d))
    for _ in range(n_iter):
        left = fc > fd
        a, b = np.where(left, a, c), np.where(left, d, b)
        c, d = np.where(left, b - GOLDEN * (b - a), d), np.where(left, c, a + GOLDEN * (b - a))
        f_new = fun(np.exp(np.where(left, c, d)))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
    return np.maximum(fc, fd)


def controller_matrices(gains: np.ndarray, config: ExoPIDConfig) -> tuple:
    """State-space ``(Ac, Bc, Cc, Dc)`` of both joints' PIDs, batched ``(n, ·, ·)``.

    Inputs ``y = T1, T2, dT1/dt, dT2/dt`` (N·m, N·m/s), outputs the currents (A) in the
    positive-feedback form ``i = Cc xc + Dc y``; states ``z1, z2`` (A) then, for the filtered
    derivative, ``f1, f2`` (N·m). A ``Ki = 0`` integrator gets ``z' = −z`` (an undriven
    constant in the loop; the decoupled mode −1 keeps it out of the stability test).
    """
    g = check_gains(gains)
    n = g.shape[0]
    sg = 1.0 if config.sign == "assistive" else -1.0
    filt = config.derivative == "filtered"
    nc = 4 if filt else 2
    kp, ki, kd = g[:, 0::3], g[:, 1::3], g[:, 2::3]
    Ac = np.zeros((n, nc, nc))
    Bc = np.zeros((n, nc, 4))
    Cc = np.zeros((n, 2, nc))
    Dc = np.zeros((n, 2, 4))
    for j in range(2):
        Ac[:, j, j] = np.where(ki[:, j] == 0.0, -1.0, 0.0)
        Bc[:, j, j] = sg * ki[:, j]
        Cc[:, j, j] = 1.0
        if filt:
            wf = config.omega_f
            Ac[:, 2 + j, 2 + j] = -wf
            Bc[:, 2 + j, j] = sg * wf
            Cc[:, j, 2 + j] = -kd[:, j] * wf
            Dc[:, j, j] = sg * (kp[:, j] + kd[:, j] * wf)
        else:
            Dc[:, j, j] = sg * kp[:, j]
            Dc[:, j, 2 + j] = sg * kd[:, j]
    return Ac, Bc, Cc, Dc


def closed_loop_matrix(gains: np.ndarray, lin: ExoLinearModel, config: ExoPIDConfig) -> np.ndarray:
    """Closed-loop state matrix ``(n, k, N, N)`` with both joint loops closed: the plant's
    states, then the controller's (:func:`controller_matrices`)."""
    Ac, Bc, Cc, Dc = controller_matrices(gains, config)
    n, nc, k, nx = Ac.shape[0], Ac.shape[1], len(lin), lin.nx
    A, B, C = lin.A[None], lin.B[None], lin.C[None]
    Acl = np.zeros((n, k, nx + nc, nx + nc))
    Acl[:, :, :nx, :nx] = A + B @ Dc[:, None] @ C
    Acl[:, :, :nx, nx:] = B @ Cc[:, None]
    Acl[:, :, nx:, :nx] = Bc[:, None] @ C
    Acl[:, :, nx:, nx:] = Ac[:, None]
    return Acl


def exo_loop_figures(
    gains: Any,
    lin: ExoLinearModel,
    config: ExoPIDConfig,
    omega: np.ndarray | None = None,
    structure: Any = None,
) -> ExoLoopFigures:
    """Loop-at-a-time figures of ``n`` candidates on ``k`` linear models (module docstring).

    Parameters
    ----------
    gains : array_like, shape (n, 6) or (n, dim)
        ``kp1, ki1, kd1, kp2, ki2, kd2`` (units of :mod:`pidgym.systems.exo.pid`), or the
        parameter rows of ``structure``.
    lin : ExoLinearModel
        ``k`` models (:func:`pidgym.systems.exo.linear_model.linearize_exo`).
    config : ExoPIDConfig
        Continuous controller (``control_period = 0``); with a structure its sign.
    omega : ndarray, shape (m,), optional
        Frequency grid, rad/s (default :data:`DEFAULT_OMEGA`).
    structure : ExoStructure, optional
        A controller structure per joint (:mod:`pidgym.systems.exo.structure`) instead of the
        PID: the loops use its own continuous ``C_j(jω)`` on the torque error (``c_D = 0``)
        and stability is that of the sampled loop it runs (:func:`sampled_closed_loop_matrix`).
    """
    if structure is None:
        _check_config(config)
        g = check_gains(gains)
        parts = _pid_parts(g, config)
    else:
        g = np.atleast_2d(np.asarray(gains, dtype=float))
        structure.joint_params(g)
        parts = _structure_parts(g, structure)
    n, k = g.shape[0], len(lin)
    w = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    m = w.size
    sg = 1.0 if config.sign == "assistive" else -1.0
    # grid responses: plant (k, m, 2, 2), controller (n, m, 2)
    rm = np.repeat(np.arange(k), m)
    gt, gd = plant_response(lin, rm, np.tile(w, k))
    gt, gd = gt.reshape(k, m, 2, 2), gd.reshape(k, m, 2, 2)
    if structure is None:
        ct, cd = controller_parts(g, config, w)
    else:
        ct = structure.frequency_response(g, w)
        cd = np.zeros_like(ct)
    F = -sg * (ct[:, None, :, :, None] * gt[None] + cd[:, None, :, :, None] * gd[None])
    L = np.empty((n, k, 2, m), dtype=complex)
    with np.errstate(all="ignore"):
        for i in range(2):
            j = 1 - i
            L[:, :, i] = F[..., i, i] - F[..., i, j] * F[..., j, i] / (1.0 + F[..., j, j])
    L = L.reshape(-1, m)
    nr = L.shape[0]
    cand = np.repeat(np.arange(n), 2 * k)
    model = np.tile(np.repeat(np.arange(k), 2), n)
    joint = np.tile(np.arange(2), n * k)
    ev = _Evaluator(parts, lin, sg)
    logw = np.log(w)

    def at(rows):
        return lambda ww: ev(cand[rows], model[rows], joint[rows], ww)

    out: dict[str, np.ndarray] = {}
    with np.errstate(all="ignore"):
        # peaks: the N_PEAKS largest grid local maxima of each row, each refined
        for name, fig in (
            ("ms", lambda x: np.abs(1.0 / (1.0 + x))),
            ("mt", lambda x: np.abs(x / (1.0 + x))),
            ("disk", lambda x: np.abs(1.0 / (1.0 + x) - 0.5)),
        ):
            vals = fig(L)
            vals = np.where(np.isfinite(vals), vals, -np.inf)
            best = vals.max(axis=1)
            mid = vals[:, 1:-1]
            local = np.where((mid >= vals[:, :-2]) & (mid >= vals[:, 2:]), mid, -np.inf)
            kk = min(N_PEAKS, local.shape[1])
            top = np.argpartition(-local, kk - 1, axis=1)[:, :kk]  # (nr, kk), inner index
            rr = np.repeat(np.arange(nr), kk)
            q = top.ravel() + 1
            ok = np.isfinite(local[rr, q - 1])
            rr, q = rr[ok], q[ok]
            if rr.size:
                f_rows = at(rr)
                ref = _golden_max(
                    lambda ww, f_rows=f_rows, fig=fig: fig(f_rows(ww)), logw[q - 1], logw[q + 1]
                )
                np.maximum.at(best, rr, np.where(np.isfinite(ref), ref, -np.inf))
            out[name] = 1.0 / best if name == "disk" else best
        # phase crossovers -> gain margins
        # (every sign change of Im L on the grid, refined, kept where Re L < 0 there)
        sgn = np.signbit(L.imag)
        fin = np.isfinite(L.imag)
        ri, ci = np.nonzero((sgn[:, 1:] != sgn[:, :-1]) & fin[:, 1:] & fin[:, :-1])
        wpc = _bisect(lambda ww: at(ri)(ww).imag, logw[ci], logw[ci + 1])
        re = at(ri)(wpc).real
        ri, re = ri[re < 0], re[re < 0]
        gm_db = 20.0 * np.log10(-1.0 / re)
        # gain crossovers -> phase margins
        lmag = np.log(np.abs(L))
        sgn = np.signbit(lmag)
        rg, cg = np.nonzero((sgn[:, 1:] != sgn[:, :-1]) & np.isfinite(lmag[:, 1:]))
        wgc = _bisect(lambda ww: np.log(np.abs(at(rg)(ww))), logw[cg], logw[cg + 1])
        pm_all = np.remainder(np.angle(at(rg)(wgc), deg=True), 360.0) - 180.0
    gm_up = np.full(nr, np.inf)
    gm_lo = np.full(nr, -np.inf)
    pm = np.full(nr, np.nan)
    wc = np.full(nr, np.nan)
    delay = np.full(nr, np.inf)
    for r in range(nr):
        gr = gm_db[ri == r]
        if np.any(gr > 0):
            gm_up[r] = gr[gr > 0].min()
        if np.any(gr <= 0):
            gm_lo[r] = gr[gr <= 0].max()
        sel = rg == r
        if sel.any():
            p, ww = pm_all[sel], wgc[sel]
            t = int(np.argmin(np.abs(p)))
            pm[r], wc[r] = p[t], ww[t]
            delay[r] = 0.0 if np.any(p <= 0) else float(np.min(np.radians(p) / ww))
    if structure is None:
        mr = np.linalg.eigvals(closed_loop_matrix(g, lin, config)).real.max(axis=-1)
    else:  # the sampled loop's largest |z| as the equivalent continuous real part
        z = np.abs(np.linalg.eigvals(sampled_closed_loop_matrix(g, lin, structure)))
        with np.errstate(divide="ignore"):
            mr = np.log(z.max(axis=-1)) / structure.ts

    def shape(v):
        return np.asarray(v).reshape(n, k, 2)

    return ExoLoopFigures(
        stable=mr < 0.0,
        max_real_pole=mr,
        pm=shape(pm),
        wc=shape(wc),
        delay=shape(delay),
        gm_upper_db=shape(gm_up),
        gm_lower_db=shape(gm_lo),
        ms=shape(out["ms"]),
        mt=shape(out["mt"]),
        disk=shape(out["disk"]),
    )


def sampled_closed_loop_matrix(X: Any, lin: ExoLinearModel, structure: Any) -> np.ndarray:
    """Closed-loop transition matrix ``(n, k, N, N)`` of the sampled loop a structure runs.

    The plant is discretised exactly for the held command (ZOH at ``ts``:
    ``x⁺ = Φ x + Γ i``), each joint's law (:mod:`pidgym.systems.exo.linear_law`) reads
    ``e_j = σ T_j`` at the sample and sets the held command at once; states: the plant's, then
    the shoulder's and the elbow's controller states. Stable iff every ``|eig| < 1``.
    """
    from scipy.linalg import expm

    law = structure.discretize(X)
    ts = structure.ts
    sg = 1.0 if structure.config.sign == "assistive" else -1.0
    k, nx = len(lin), lin.nx
    big = np.zeros((k, nx + 2, nx + 2))
    big[:, :nx, :nx] = lin.A * ts
    big[:, :nx, nx:] = lin.B * ts
    e = expm(big)
    phi, gam = e[:, :nx, :nx], e[:, :nx, nx:]
    d1, d2 = law.joints
    n, nc = d1.n, d1.nx
    N = nx + 2 * nc
    M = np.zeros((n, k, N, N))
    M[:, :, :nx, :nx] = phi
    ie, iy = 0, 3  # INPUTS: e, r, r_dot, y; v = [e, 0, 0, -e]
    for j, d in enumerate((d1, d2)):
        sl = slice(nx + j * nc, nx + (j + 1) * nc)
        ct = sg * lin.C[:, j, :]  # (k, nx): e_j = ct @ x_p
        de = d.dd[:, ie] - d.dd[:, iy]  # (n,)
        be = d.bd[:, :, ie] - d.bd[:, :, iy]  # (n, nc)
        # u_j = Cd x_c + de e_j
        u_xp = de[:, None, None] * ct[None]  # (n, k, nx)
        u_xc = d.cd  # (n, nc)
        gj = gam[None, :, :, j]  # (1, k, nx)
        M[:, :, :nx, :nx] += gj[..., None] * u_xp[:, :, None, :]
        M[:, :, :nx, sl] += gj[..., None] * u_xc[:, None, None, :]
        bu = d.bu[:, None, :, None]  # (n, 1, nc, 1)
        M[:, :, sl, :nx] = be[:, None, :, None] * ct[None, :, None, :] + bu * u_xp[:, :, None, :]
        M[:, :, sl, sl] = d.ad[:, None] + bu * u_xc[:, None, None, :]
    return M


def to_control(gains: Any, lin: ExoLinearModel, config: ExoPIDConfig, model: int = 0) -> tuple:
    """python-control ``(plant, controller)`` state-space systems of one candidate and model.

    Plant: inputs ``i_cmd1, i_cmd2`` (A), outputs ``T1, T2, dT1, dT2``; controller
    (:func:`controller_matrices`, first row of ``gains``): inputs those four outputs,
    outputs the currents, positive-feedback form ``i = K y``.
    """
    import control

    _check_config(config)
    Ac, Bc, Cc, Dc = controller_matrices(gains, config)
    plant = control.ss(lin.A[model], lin.B[model], lin.C[model], lin.D[model])
    return plant, control.ss(Ac[0], Bc[0], Cc[0], Dc[0])


__all__ = [
    "DEFAULT_OMEGA",
    "ExoLoopFigures",
    "closed_loop_matrix",
    "controller_matrices",
    "controller_parts",
    "exo_loop_figures",
    "plant_response",
    "sampled_closed_loop_matrix",
    "to_control",
]
