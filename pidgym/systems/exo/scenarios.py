"""Exoskeleton scenarios as data: the ``paper`` and ``default`` presets, contexts and the episode
cost that :class:`pidgym.systems.exo.problem.ExoProblem` evaluates for every consumer.

Presets (frozen; every difference is listed in ``docs/exoskeleton.md``):

``paper``
    The reconstruction's §6.1/§6.2 model exactly: no actuator limits, no back-EMF, current
    commanded directly, ``J`` at ``q_H``, exact derivative of the measured torque, no
    anti-windup, integrator started at the gravity equilibrium, instantaneous 0.5 rad step of
    both joints from ``q0 = (0.3, 0.8)`` rad, sinusoid ``q0 + 0.5 sin(2 pi 0.5 t)``, 2 s, RK4
    at ``dt = 1e-4`` s, recorded every step.
``default``
    A physical, meaningful tuning problem: the EC 45 flat's limits on (10 A current limit on
    the commanded current, 24 V supply, back-EMF, armature lag ``L_A/R_A``), ``J`` at the
    robot's own posture (what the controller can compute from its encoders, and the exact map
    of the wrist force onto the robot's joints), a force-derivative filter ``w_f = 200`` rad/s
    (a force-sensor signal cannot be differentiated unfiltered), back-calculation
    anti-windup, and a step a human can make: the same 0.5 rad change as a minimum-jerk
    transition in 0.3 s (peak 3.1 rad/s). Interface stiffness stays 2000 N/m (Schiebl et al.
    2025 medians 2.1-4.5 N/mm). RK4 at ``dt = 1e-4`` s, recorded every 1 ms (the error
    metrics and eq. 33 still use every integration sample).

Episode cost (both presets): eq. (33), the mean over every integration sample and both joints
of ``(q_M - q_H)^2`` (rad²). A diverged run (non-finite state, ``|q_M - q_H| > pi`` or
``|qd_M| > 1000`` rad/s) is stopped and costs ``DIVERGENCE_PENALTY * (2 - t_div / t_end)``,
i.e. between 10 and 20 rad²: finite, above the largest cost a non-diverged run can have
(``pi^2`` < 10), and smaller the later the run diverged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from pidgym.errors import ConfigError
from pidgym.metrics.step import step_metrics
from pidgym.problems.batch import EpisodeBatch
from pidgym.registry import Registry
from pidgym.systems.exo.human_motions import SinusoidMotion, SmoothStepMotion, StepMotion
from pidgym.systems.exo.human_pack import HumanMotion
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig
from pidgym.systems.exo.robot import ExoParams
from pidgym.systems.exo.simulate import ExoSimResult, simulate_exo

TestName = Literal["step", "sinusoid"]
TESTS: tuple[str, ...] = ("step", "sinusoid")

DIVERGENCE_PENALTY = 10.0
"""rad²; a diverged run costs ``DIVERGENCE_PENALTY * (2 - t_div / t_end)``."""

GAIN_LOWER = np.array([0.01, 0.01, 0.01])
"""Lower gain bounds (Kp, Ki, Kd) per joint: the seed's "LB = [0.01 0.01 0.…" (§3)."""
GAIN_UPPER = np.array([100.0, 10.0, 5.0])
"""Upper gain bounds per joint (docs/notes/exo.md §6.2: ~3-8x the Z-N gains)."""

METRIC_KEYS = (
    "rmse_rad",
    "mae_rad",
    "max_error_rad",
    "overshoot_pct",
    "rise_time_s",
    "settling_time_s",
    "peak_current_a",
)
"""Per-joint metrics (2-element) in every info dict and the CLI's JSON."""


@dataclass(frozen=True, eq=False)
class ExoPreset:
    """A frozen exoskeleton scenario family: plant, controller structure, tests, integration."""

    name: str
    params: ExoParams
    controller: ExoPIDConfig
    q0: tuple[float, float] = (0.3, 0.8)
    step_amplitude: tuple[float, float] = (0.5, 0.5)
    step_duration: float = 0.0  # 0 = instantaneous step, > 0 = minimum-jerk transition (s)
    sin_amplitude: tuple[float, float] = (0.5, 0.5)
    sin_frequency: float = 0.5
    t_end: float = 2.0
    dt: float = 1e-4
    record_dt: float = 1e-4
    err_lim: float = math.pi
    vel_lim: float = 1000.0
    description: str = ""

    def with_changes(self, **changes: Any) -> ExoPreset:
        """A copy with some fields changed."""
        return replace(self, **changes)


PAPER = ExoPreset(
    name="paper",
    params=ExoParams(),
    controller=ExoPIDConfig(),
    description="docs/notes/exo.md §6.1/§6.2 exactly (no limits, instantaneous step, J at q_H)",
)

DEFAULT = ExoPreset(
    name="default",
    params=ExoParams(
        current_limit=10.0,
        voltage_limit=24.0,
        back_emf=True,
        armature_lag=True,
        jacobian_at="robot",
    ),
    controller=ExoPIDConfig(derivative="filtered", omega_f=200.0, anti_windup="backcalc"),
    step_duration=0.3,
    record_dt=1e-3,
    description=(
        "EC 45 flat limits (10 A, 24 V, back-EMF, armature lag), J at q_M, filtered force "
        "derivative (200 rad/s), back-calculation anti-windup, 0.3 s minimum-jerk 'step'"
    ),
)

PRESETS: Registry[ExoPreset] = Registry("exoskeleton preset")
"""Named presets (``paper``, ``default``); register more with ``PRESETS.add(name, preset)``."""
PRESETS.add("paper", PAPER)
PRESETS.add("default", DEFAULT)


def get_preset(name: str | ExoPreset) -> ExoPreset:
    """Look a preset up by name (``"paper"`` or ``"default"``)."""
    if isinstance(name, ExoPreset):
        return name
    return PRESETS.get(name)


# ============================================================ randomisation
@dataclass(frozen=True)
class ExoRandomization:
    """Uniform ranges of the per-episode scenario draw (``randomize=True``).

    Defaults: start posture within a comfortable workspace away from the elbow singularity,
    step/sinusoid amplitude 0.2-0.6 rad (sign drawn per joint), minimum-jerk duration
    0.2-0.5 s, sinusoid 0.25-1 Hz, wrist payload 0-2 kg (a bottle to a small dumbbell), and
    interface stiffness 1500-4500 N/m (Schiebl et al. 2025's medians span 2.1-4.5 N/mm).
    """

    q0_low: tuple[float, float] = (0.1, 0.5)
    q0_high: tuple[float, float] = (0.5, 1.2)
    amplitude: tuple[float, float] = (0.2, 0.6)
    duration: tuple[float, float] = (0.2, 0.5)
    frequency: tuple[float, float] = (0.25, 1.0)
    payload_kg: tuple[float, float] = (0.0, 2.0)
    kf: tuple[float, float] = (1500.0, 4500.0)


@dataclass(frozen=True)
class ExoContext:
    """One episode's scenario (small and frozen; rad, s, kg, N/m)."""

    test: str = "step"
    q0: tuple[float, float] = (0.3, 0.8)
    amplitude: tuple[float, float] = (0.5, 0.5)
    duration: float = 0.0  # step transition time (0 = instantaneous)
    frequency: float = 0.5  # sinusoid, Hz
    payload_kg: float = 0.0
    kf: float = 2000.0

    def __post_init__(self) -> None:
        if self.test not in TESTS:
            raise ConfigError(f"unknown test {self.test!r}; valid: {list(TESTS)}")

    def motion(self) -> HumanMotion:
        """The human motion of this context."""
        if self.test == "sinusoid":
            return SinusoidMotion(self.q0, self.amplitude, self.frequency)
        if self.duration > 0.0:
            return SmoothStepMotion(self.q0, self.amplitude, self.duration)
        return StepMotion(self.q0, self.amplitude)


OBS_NAMES = (
    "is_step",
    "is_sinusoid",
    "q0_shoulder_rad",
    "q0_elbow_rad",
    "amplitude_shoulder_rad",
    "amplitude_elbow_rad",
    "duration_s",
    "frequency_hz",
    "payload_kg",
    "kf_kn_per_m",
)
_OBS_LOW = np.array([0, 0, -np.pi, -np.pi, -np.pi, -np.pi, 0, 0, 0, 0], dtype=np.float32)
_OBS_HIGH = np.array([1, 1, np.pi, np.pi, np.pi, np.pi, 10, 100, 100, 100], dtype=np.float32)


def episode_cost(res: ExoSimResult) -> np.ndarray:
    """Eq. (33) per row, or the divergence penalty (see the module docstring), ``(n,)``."""
    frac = np.where(res.diverged, np.nan_to_num(res.t_diverged) / res.t_end, 0.0)
    return np.where(res.diverged, DIVERGENCE_PENALTY * (2.0 - frac), res.mse)


def episode_batch(res: ExoSimResult, contexts: Sequence[ExoContext]) -> EpisodeBatch:
    """Metrics, reasons and costs of a simulation result."""
    n = res.diverged.shape[0]
    is_step = np.array([c.test == "step" for c in contexts])
    metrics: dict[str, np.ndarray] = {
        "rmse_rad": res.rmse,
        "mae_rad": res.mae,
        "max_error_rad": res.max_abs.copy(),
        "overshoot_pct": np.full((n, 2), np.nan),
        "rise_time_s": np.full((n, 2), np.nan),
        "settling_time_s": np.full((n, 2), np.nan),
        "peak_current_a": res.peak_current.copy(),
        "mse_rad2": res.mse.copy(),
        "t_diverged_s": res.t_diverged.copy(),
    }
    reasons: list[dict[str, str]] = [{} for _ in range(n)]
    steps = np.nonzero(is_step & ~res.diverged)[0]
    if steps.size:
        y0 = np.array([contexts[i].q0 for i in steps])
        target = y0 + np.array([contexts[i].amplitude for i in steps])
        sm = step_metrics(res.t, res.q_m[steps], y0, target)
        for k, i in enumerate(steps):
            metrics["overshoot_pct"][i] = sm.overshoot_pct[k]
            metrics["rise_time_s"][i] = sm.rise_time_s[k]
            metrics["settling_time_s"][i] = sm.settling_time_s[k]
            reasons[i].update(sm.reasons[k])
    for i in range(n):
        if res.diverged[i]:
            why = f"diverged at t = {res.t_diverged[i]:.4g} s"
            for key in (*METRIC_KEYS, "mse_rad2"):
                metrics[key][i] = np.nan
                reasons[i][key] = why
        else:
            reasons[i]["t_diverged_s"] = "did not diverge"
            if not is_step[i]:
                for key in ("overshoot_pct", "rise_time_s", "settling_time_s"):
                    reasons[i][key] = f"not a step test ({contexts[i].test})"
    return EpisodeBatch(
        cost=episode_cost(res),
        diverged=res.diverged.copy(),
        metrics=metrics,
        reasons=reasons,
        extra={"sim": res},
    )


def paper_zn_gains(shared: bool = False) -> np.ndarray:
    """The paper's Z-N gains in the task's gain order ((6,), or the shoulder triple if shared)."""
    return PAPER_ZN_GAINS[:3].copy() if shared else PAPER_ZN_GAINS.copy()


def exo_ziegler_nichols(
    preset: ExoPreset | str = "default",
    *,
    amplitude: float = 0.01,
    t_end: float = 2.0,
    k_lo: float = 0.01,
    k_hi: float = 1e4,
    rule: str = "pid",
) -> tuple[np.ndarray, list[Any]]:
    """Run the Ziegler-Nichols closed-loop experiment on the simulated exoskeleton.

    Joint by joint: proportional control of that joint only (the other joint's gains are 0,
    both integrators hold their gravity-equilibrium current), the human makes a small
    instantaneous step of ``amplitude`` rad on that joint, the current and voltage limits are
    removed (Ziegler-Nichols assumes a linear loop; the small signal would otherwise chatter
    on the limits), and :func:`~pidgym.controllers.ziegler_nichols.find_ultimate_gain`
    brackets ``Ku`` over ``[k_lo, k_hi]`` A/(N·m) using the preset's RK4 step.

    Returns
    -------
    gains : (6,)
        ``kp1, ki1, kd1, kp2, ki2, kd2`` from the ``rule``.
    ultimate : list of UltimateGain
        Per joint.

    Raises
    ------
    ConfigError
        When a joint has no ultimate gain (e.g. the ``paper`` preset: without the armature
        lag the P loop is second order and never oscillates).
    """
    from pidgym.controllers.ziegler_nichols import find_ultimate_gain

    pre = get_preset(preset)
    params = pre.params.replace(current_limit=math.inf, voltage_limit=math.inf)
    gains = np.zeros(6)
    results = []
    for j in range(2):
        amp = np.zeros(2)
        amp[j] = amplitude
        motion = StepMotion(pre.q0, amp)

        def simulate(
            ks: np.ndarray, j: int = j, motion: HumanMotion = motion
        ) -> tuple[np.ndarray, np.ndarray]:
            g = np.zeros((len(ks), 6))
            g[:, 3 * j] = ks
            r = simulate_exo(
                g, params, pre.controller, motion, t_end=t_end, dt=pre.dt, err_lim=10.0, vel_lim=1e9
            )
            return r.t, r.q_m[:, :, j]

        try:
            u = find_ultimate_gain(simulate, k_lo, k_hi)
        except ConfigError as exc:
            raise ConfigError(
                f"Ziegler-Nichols on the {pre.name!r} preset, joint {j + 1}: {exc}"
            ) from exc
        gains[3 * j : 3 * j + 3] = u.gains(rule)
        results.append(u)
    return gains, results
