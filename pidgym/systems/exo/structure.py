"""A controller structure of :mod:`pidgym.controllers` on both exoskeleton joints.

The exoskeleton's own controller is the PID of :mod:`pidgym.systems.exo.pid` (``controller
="pid"``, continuous or digital). Any other registered structure (``fopid``, ``pid2dof``,
``adrc``, a plug-in) drives each joint with its own parameters, acting on the joint's torque
error ``e = σ T`` (N·m, set-point 0) and giving the motor current (A); it runs as its discrete
realisation (:meth:`~pidgym.controllers.structure_base.ControllerStructure.discretize`) in the
exoskeleton's kernel (:mod:`pidgym.systems.exo.linear_law`), sampled every ``ts`` with the
command held (``ts`` = the preset's ``control_period``, or the RK4 step ``dt`` when the preset's
PID is continuous).

Parameter names per joint: the structure's names with the joint number appended (``kp1, ki1,
lam1, kd1, mu1, kp2, …`` for FOPID; shoulder = 1); with ``shared=True`` one set of the
structure's names drives both joints.

Parameter box, scaled to the exoskeleton (every rule in docs/exoskeleton.md, "Controller
structures"):

* a parameter named ``kp``, ``ki`` or ``kd``: the exoskeleton PID's box per joint
  (:data:`~pidgym.systems.exo.scenarios.GAIN_LOWER` .. ``GAIN_UPPER``, A/(N·m) …);
* ADRC's ``b0``: ``[b_j/10, 10 b_j]`` around the joint's rigid input gain ``b_j`` of
  ``ÿ = b i + f`` with ``y = -σ T`` (:func:`input_gain`, N·m/(A·s²));
  ``omega_c``: ``[ω_ref/10, 10 ω_ref]`` and ``omega_o``: ``[ω_ref/3, min(30 ω_ref, 1/ts)]``,
  ``ω_ref`` the reference crossover (:func:`reference_crossover`);
* every other parameter (FOPID's orders, 2-DOF weights, a searched ``tf``, a plug-in's own):
  the structure's box.

Structure defaults placed on the plant: FOPID's and the 2-DOF PID's output filter
``Tf = 1/ω_f`` (the preset's force-derivative filter bandwidth, s) and FOPID's Oustaloup band
centred on ``ω_ref``. On the exoskeleton the torque set-point is 0, so 2-DOF set-point
weights ``b``, ``c`` act on a zero reference and do not change the loop.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pidgym.controllers.structure_base import ControllerStructure
from pidgym.controllers.structures import available_structures, get_structure
from pidgym.errors import ConfigError
from pidgym.optimizers.space import SearchSpace
from pidgym.systems.exo.linear_law import ExoLaw
from pidgym.systems.exo.linear_model import linearize_exo
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig
from pidgym.systems.exo.robot import ExoParams
from pidgym.systems.exo.scenarios import GAIN_LOWER, GAIN_UPPER

__all__ = ["ExoStructure", "exo_structure", "input_gain", "reference_crossover"]

_PID_BOX = {
    name: (float(GAIN_LOWER[i]), float(GAIN_UPPER[i])) for i, name in enumerate(("kp", "ki", "kd"))
}
"""The exoskeleton PID box per joint by gain name, A/(N·m), A/(N·m·s), A·s/(N·m)."""


def input_gain(params: ExoParams, q0: Any, sign: float = 1.0) -> np.ndarray:
    """Rigid input gain ``b_j`` ``(2,)`` (N·m/(A·s²)) of each joint: ``ÿ_j = b_j i_j + …``
    for ``y = -σ T`` at rest at posture ``q0`` (rad), from the small-signal model
    (:func:`~pidgym.systems.exo.linear_model.linearize_exo`): ``-σ diag(∂T/∂q · ∂q̈/∂i)``,
    ``i`` the flowing current (the armature lag, ≈ 1900 rad/s, left out)."""
    lin = linearize_exo(params, np.asarray(q0, dtype=float))
    A, B, C = lin.A[0], lin.B[0], lin.C[0]
    dqdd_di = A[2:4, 4:6] if lin.nx == 6 else B[2:4]
    return -float(sign) * np.diag(C[0:2, 0:2] @ dqdd_di)


def reference_crossover(b: np.ndarray) -> float:
    """Reference crossover ``ω_ref`` (rad/s): the geometric mean over the joints of
    ``sqrt(b_j Kp_j)``, the crossover of the paper's Ziegler–Nichols proportional gains
    ``Kp = (30.5, 25.6)`` A/(N·m) on the rigid joints ``ÿ = b_j i``."""
    kp = PAPER_ZN_GAINS[0::3]
    return float(np.exp(np.mean(np.log(np.sqrt(np.asarray(b) * kp)))))


class ExoStructure:
    """A controller structure driving both joints (module docstring).

    Parameters
    ----------
    structure : ControllerStructure
        The per-joint structure (configured).
    config : ExoPIDConfig
        Sign, anti-windup and ``control_period = ts`` (> 0) the law runs with.
    b : (2,) array
        The joints' rigid input gains (:func:`input_gain`).
    omega_ref : float
        Reference crossover, rad/s.
    shared : bool
        One parameter set for both joints.
    """

    def __init__(
        self,
        structure: ControllerStructure,
        config: ExoPIDConfig,
        b: np.ndarray,
        omega_ref: float,
        shared: bool = False,
    ) -> None:
        if not config.control_period > 0.0:
            raise ConfigError("an exoskeleton controller structure needs control_period > 0 s")
        self.structure = structure
        self.config = config
        self.ts = float(config.control_period)
        self.b = np.asarray(b, dtype=float)
        self.omega_ref = float(omega_ref)
        self.shared = bool(shared)
        self.name = structure.name

    @property
    def joints(self) -> int:
        """Parameter sets searched: 1 (shared) or 2."""
        return 1 if self.shared else 2

    @property
    def names(self) -> tuple[str, ...]:
        """Search-space names: ``kp1, …, kp2, …`` (or the structure's names when shared)."""
        base = self.structure.names
        if self.shared:
            return base
        return tuple(f"{n}{j}" for j in (1, 2) for n in base)

    def joint_box(self, j: int) -> tuple[np.ndarray, np.ndarray, tuple[bool, ...]]:
        """``(lower, upper, log)`` of joint ``j`` (0 = shoulder) over the structure's
        parameters (module docstring)."""
        lo, hi, log = [], [], []
        wr = self.omega_ref
        for p in self.structure.parameters:
            a, c, lg = p.lower, p.upper, p.log
            if p.name in _PID_BOX:
                (a, c), lg = _PID_BOX[p.name], True
            elif self.name == "adrc" and p.name == "b0":
                a, c, lg = abs(self.b[j]) / 10.0, abs(self.b[j]) * 10.0, True
            elif self.name == "adrc" and p.name == "omega_c":
                a, c, lg = wr / 10.0, wr * 10.0, True
            elif self.name == "adrc" and p.name == "omega_o":
                a, c, lg = wr / 3.0, min(30.0 * wr, 1.0 / self.ts), True
            lo.append(a)
            hi.append(c)
            log.append(lg)
        return np.array(lo), np.array(hi), tuple(log)

    def search_space(self) -> SearchSpace:
        """The box over :attr:`names` in physical units."""
        parts = [self.joint_box(j) for j in range(self.joints)]
        lo = np.concatenate([p[0] for p in parts])
        hi = np.concatenate([p[1] for p in parts])
        log = [flag for p in parts for flag in p[2]]
        if np.any(lo >= hi):
            raise ConfigError(
                f"the {self.name!r} box on the exoskeleton is empty (lower >= upper); "
                f"check control_period (ts = {self.ts} s)"
            )
        return SearchSpace(lo, hi, names=self.names, log=log)

    def joint_params(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """The structure's parameter rows ``(n, k)`` of the shoulder and the elbow (checked)."""
        arr = np.atleast_2d(np.asarray(X, dtype=float))
        k = self.structure.dim
        if arr.ndim != 2 or arr.shape[1] != k * self.joints:
            raise ConfigError(
                f"{self.name} on the exoskeleton takes {k * self.joints} parameters "
                f"{list(self.names)}, got shape {np.shape(X)}"
            )
        if self.shared:
            p = self.structure.check(arr)
            return p, p
        return self.structure.check(arr[:, :k]), self.structure.check(arr[:, k:])

    def discretize(self, X: Any) -> ExoLaw:
        """The discrete law of every row and joint at :attr:`ts`."""
        p1, p2 = self.joint_params(X)
        d1 = self.structure.discretize(p1, self.ts)
        d2 = self.structure.discretize(p2, self.ts)
        nx = max(d1.nx, d2.nx, 1)  # a static law (no state) gets one inert state
        return ExoLaw((d1.padded(nx), d2.padded(nx)))

    def frequency_response(self, X: Any, omega: Any) -> np.ndarray:
        """Exact ``C_j(jω)`` ``(n, m, 2)`` (A/(N·m)) from the torque error ``e = σ T`` of each
        joint to its current, the structure's own continuous response."""
        p1, p2 = self.joint_params(X)
        w = np.asarray(omega, dtype=float)
        return np.stack([self.structure.frequency_response(p, w) for p in (p1, p2)], axis=-1)


def _structure_options(
    name: str, config: ExoPIDConfig, omega_ref: float, options: Mapping[str, Any] | None
) -> dict[str, Any]:
    """The structure's options with the exoskeleton's defaults for ``tf`` and ``omega_c``."""
    opts = dict(options or {})
    if name in ("fopid", "pid2dof"):
        opts.setdefault("tf", 1.0 / float(config.omega_f))
    if name == "fopid":
        opts.setdefault("omega_c", omega_ref)
    return opts


def exo_structure(
    name: str,
    *,
    params: ExoParams,
    q0: Any,
    config: ExoPIDConfig,
    dt: float,
    options: Mapping[str, Any] | None = None,
    control_period: float | None = None,
    shared: bool = False,
) -> ExoStructure | None:
    """The structure ``name`` placed on the exoskeleton, or ``None`` for its own PID (``"pid"``).

    Parameters
    ----------
    name : str
        A registered controller structure.
    params, q0
        The nominal plant and posture (rad) the box is derived from.
    config : ExoPIDConfig
        The preset's controller (sign, anti-windup, derivative filter, control period).
    dt : float
        RK4 step, s: the period when neither ``control_period`` nor the preset sets one.
    options : mapping, optional
        Options of the structure (e.g. ``{"order": 5}`` for FOPID).
    control_period : float, optional
        Sampling period of the law, s (a multiple of ``dt``).
    shared : bool
        One parameter set for both joints.

    Raises
    ------
    UnknownNameError
        For a structure that is not registered (lists the available ones).
    ConfigError
        For options the structure does not take, or options given with ``"pid"``.
    """
    if not isinstance(name, str):
        raise ConfigError(f"controller must be a structure name, got {name!r}")
    if name.lower() == "pid":
        if options:
            raise ConfigError(
                "controller_options apply to the structures "
                f"{[s for s in available_structures() if s != 'pid']}, not to the exoskeleton's "
                "PID (its options are the preset's ExoPIDConfig)"
            )
        return None
    ts = control_period if control_period is not None else config.control_period
    ts = float(ts) if ts and ts > 0.0 else float(dt)
    n_ctrl = int(round(ts / dt))
    if n_ctrl < 1 or abs(n_ctrl * dt - ts) > 1e-9:
        raise ConfigError(f"control_period = {ts} s must be a positive multiple of dt = {dt} s")
    cfg = ExoPIDConfig(
        sign=config.sign,
        derivative=config.derivative,
        omega_f=config.omega_f,
        anti_windup=config.anti_windup,
        tracking_time=config.tracking_time,
        integrator_init=config.integrator_init,
        control_period=ts,
    )
    sg = 1.0 if config.sign == "assistive" else -1.0
    b = input_gain(params, q0, sg)
    w_ref = reference_crossover(np.abs(b))
    st = get_structure(name.lower(), **_structure_options(name.lower(), cfg, w_ref, options))
    return ExoStructure(st, cfg, b, w_ref, shared=shared)
