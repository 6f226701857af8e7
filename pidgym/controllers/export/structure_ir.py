"""Any controller structure as a :class:`~pidgym.controllers.export.model.DiscreteController`.

The matrices are those of the structure's own
:meth:`~pidgym.controllers.structure_base.ControllerStructure.discretize` (the realisation
the simulation runs, e.g. :func:`pidgym.systems.delta.block.run_blocks_k`), copied, not
recomputed:
per joint ``u = Cd x + Dd v``, ``x+ = Ad x + Bd v + Bu u_cmd`` with ``v = [e, r, ṙ, y]``.
Inputs whose columns are zero in ``Bd``, ``Dd`` and the initial-state rule are dropped
(``e`` is kept while an integrator is held by the anti-windup, whose direction is the
error's sign); ``Bu`` becomes the command feedback ``w = u_cmd`` and the structure's
``init`` the first-sample rule ``x_init``. Anti-windup: conditional integration of the
structure's ``integrator`` states on the joint torque reported after each step
(``signal="external"``), as in the simulation. See ``docs/export.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pidgym.controllers.export.antiwindup import AntiWindup
from pidgym.controllers.export.model import DiscreteController
from pidgym.controllers.structure_base import INPUTS, ControllerStructure
from pidgym.controllers.structure_base import DiscreteController as Realisation
from pidgym.errors import ConfigError, ShapeError

__all__ = ["INPUT_NAMES", "realisation_controller", "structure_controller"]

INPUT_NAMES: dict[str, str] = {
    "e": "e: joint error r - y (rad)",
    "r": "r: joint reference theta_d (rad)",
    "r_dot": "r_dot: joint reference rate d(theta_d)/dt (rad/s)",
    "y": "y: measured joint angle theta_m (rad)",
}
"""Description (with unit) of each structure input of :data:`~pidgym.controllers.
structure_base.INPUTS`."""

_FEEDBACK_NAME = (
    "u_cmd: linearised command theta_dd_d + u given to the computed torque (rad/s^2); "
    "while a torque saturates, the command the clipped torques realise, "
    "M^-1 (sat(tau) - C theta_dot - N) (rad/s^2)"
)


def _fmt(x: float) -> str:
    return repr(float(x))


def _structure_notes(st: ControllerStructure, p: Mapping[str, float], ts: float) -> list[str]:
    """Human-readable description of the realisation (formula, approximation, method)."""
    name = st.name
    method = getattr(st, "method", "?")
    if name == "fopid":
        wb, wh = st.oustaloup_band(ts)  # type: ignore[attr-defined]
        n = st.order  # type: ignore[attr-defined]
        return [
            "FOPID C(s) = (Kp + Ki s^-lam + Kd s^mu)/(Tf s + 1) (Podlubny PI^lam D^mu with "
            f"the output filter of eq. 22), lam = {_fmt(p['lam'])}, mu = {_fmt(p['mu'])}.",
            "Integer parts split off exactly (s^-lam = s^-1 s^(1-lam), s^mu = s s^(mu-1)); "
            f"the fractional remainders by Oustaloup's recursive filter of order N = {n} "
            f"({2 * n + 1} pole-zero pairs per branch) on the band [{_fmt(wb)}, {_fmt(wh)}] "
            "rad/s; states [e_f, I, z_lam, z_mu] (an integer order drops its filter, "
            "lam = mu = 1 is the PID's own realisation).",
            f"Discretised with {method!r} at ts = {_fmt(ts)} s. Anti-windup: conditional "
            "integration of I on the joint torque; report the unsaturated tau after each step.",
        ]
    if name == "pid2dof":
        return [
            "2-DOF PID u = [Kp (b r - y) + Ki/s (r - y) + Kd s (c r - y)]/(Tf s + 1) "
            f"(Astrom & Hagglund 2006), b = {_fmt(p['b'])}, c = {_fmt(p['c'])}; states "
            "[r_f, y_f, I].",
            f"Discretised with 'tustin' at ts = {_fmt(ts)} s. Anti-windup: conditional "
            "integration of I on the joint torque; report the unsaturated tau after each step.",
        ]
    if name == "adrc":
        rate = getattr(st, "reference_rate", False)
        law = "kd (r_dot - z2)" if rate else "-kd z2"
        return [
            "Linear ADRC (Gao 2003): order-3 extended state observer z = [y, y_dot, f] with "
            "poles at -omega_o and the law u = (kp (r - z1) + " + law + " - z3)/b0, "
            "kp = omega_c^2, kd = 2 omega_c.",
            f"ESO discretised with {method!r} at ts = {_fmt(ts)} s; it starts at z = [y0, 0, 0] "
            "(first measurement) and needs the command feedback w = u_cmd after every step "
            "(the command the clipped torques realise while a torque saturates).",
        ]
    return [
        f"Controller structure {name!r} discretised by its own discretize() at "
        f"ts = {_fmt(ts)} s ({method!r})."
    ]


def structure_controller(
    structure: ControllerStructure | str,
    params: Mapping[str, float] | Any,
    ts: float = 1e-3,
    *,
    n_channels: int = 3,
    torque_limit: float | None = None,
    name: str = "pidgym_ctrl",
    prune_inputs: bool = True,
) -> DiscreteController:
    """The discrete realisation of one parameter row of ``structure`` for export.

    Parameters
    ----------
    structure : ControllerStructure or str
        E.g. ``pidgym.controllers.structures.get_structure("fopid")``, or a registered name
        (built with default options).
    params : mapping or array_like, shape (k,)
        The parameter row, by name (``structure.names``) or in column order.
    ts : float
        Control period (s).
    n_channels : int
        Joints (the same controller on each).
    torque_limit : float, optional
        Symmetric joint torque limit (N·m) monitored by the anti-windup (``None``: the rule
        with infinite limits, which never triggers).
    name : str
        Prefix of the generated symbols.
    prune_inputs : bool
        Drop the inputs the controller does not use (default); ``False`` keeps all four
        ``[e, r, r_dot, y]``.

    Raises
    ------
    ConfigError
        A parameter missing or an unknown one, a bad torque limit.
    """
    if isinstance(structure, str):
        from pidgym.controllers.structures import get_structure

        structure = get_structure(structure)
    if not isinstance(structure, ControllerStructure):
        raise ConfigError(f"structure must be a ControllerStructure, got {structure!r}")
    names = structure.names
    if isinstance(params, Mapping):
        missing = [n for n in names if n not in params]
        extra = [k for k in params if k not in names]
        if missing or extra:
            raise ConfigError(f"params for {structure.name!r} must be exactly {names}; missing "
                              f"{missing}, unknown {extra}")  # fmt: skip
        row = np.array([float(params[n]) for n in names])
    else:
        row = np.asarray(params, dtype=np.float64)
        if row.shape != (len(names),):
            raise ShapeError(f"params for {structure.name!r} must have shape ({len(names)},) "
                             f"with columns {names}, got {row.shape}")  # fmt: skip
    lim = math.inf if torque_limit is None else float(torque_limit)
    if not lim > 0:
        raise ConfigError(f"torque_limit must be > 0 N·m or None, got {torque_limit!r}")
    dc = structure.discretize(row[None, :], ts)
    p = dict(zip(names, (float(v) for v in row), strict=True))
    options = {k: v for k, v in vars(structure).items() if not k.startswith("_")}
    return realisation_controller(
        dc,
        n_channels=n_channels,
        limit=lim,
        name=name,
        prune_inputs=prune_inputs,
        input_names=INPUT_NAMES,
        output_name="u: outer-loop part of the CTC input, eq. 21 (rad/s^2)",
        feedback_name=_FEEDBACK_NAME,
        notes=tuple(_structure_notes(structure, p, float(dc.ts))),
        source={
            "structure": structure.name,
            "structure_options": options,
            "params": p,
            "torque_limit_nm": None if torque_limit is None else float(torque_limit),
        },
    )


def realisation_controller(
    dc: Realisation,
    *,
    n_channels: int,
    limit: float,
    name: str,
    prune_inputs: bool,
    input_names: Mapping[str, str],
    output_name: str,
    feedback_name: str,
    notes: tuple[str, ...],
    source: Mapping[str, Any],
) -> DiscreteController:
    """Row 0 of a structure realisation (:class:`pidgym.controllers.structure_base.
    DiscreteController`) as an exportable controller on ``n_channels`` channels, its matrices
    copied (module docstring for the pruned inputs, ``Bu``, ``init`` and the anti-windup on
    the external signal limited to ``±limit``). ``input_names`` describes each of
    :data:`~pidgym.controllers.structure_base.INPUTS`; ``source`` gains ``"inputs"``."""
    ad, bd, bu, cd, dd = (np.asarray(a, dtype=np.float64)[0] for a in (dc.ad, dc.bd, dc.bu,
                                                                        dc.cd, dc.dd))  # fmt: skip
    init = dc.init_matrix[0]
    integ = tuple(int(i) for i in np.nonzero(np.asarray(dc.integrator)[0])[0])
    used = np.any(bd != 0.0, axis=0) | (dd != 0.0) | np.any(init != 0.0, axis=0)
    if integ:
        used[INPUTS.index("e")] = True
    keep = [i for i in range(len(INPUTS)) if used[i] or not prune_inputs]
    if not keep:
        keep = [INPUTS.index("e")]
    direction = np.array([1.0 if INPUTS[i] == "e" else 0.0 for i in keep])
    aw = (
        AntiWindup("conditional", integ, "external", -limit, limit, direction, 0.0)
        if integ
        else AntiWindup()
    )
    nch = int(n_channels)
    return DiscreteController(
        ad=np.broadcast_to(ad, (nch, *ad.shape)),
        bd=np.broadcast_to(bd[:, keep], (nch, ad.shape[0], len(keep))),
        cd=cd,
        dd=dd[keep],
        ts=float(dc.ts),
        method=str(dc.method),
        anti_windup=aw,
        bu=bu,
        x_init=init[:, keep],
        feedback_name=feedback_name,
        name=name,
        input_names=tuple(input_names[INPUTS[i]] for i in keep),
        state_names=(),
        output_name=output_name,
        notes=notes,
        source={**source, "inputs": [INPUTS[i] for i in keep]},
    )
