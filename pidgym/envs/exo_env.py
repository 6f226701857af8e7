"""``ExoPID-v0``: tune the interaction-torque PID of the 2-DOF upper-limb exoskeleton.

Description
-----------
One episode is one closed-loop run (2 s) of the shoulder/elbow exoskeleton of Liu et al.
(IAENG IJAM 54(12), 2024) as reconstructed in ``shared/papers/exoskeleton_ibas.md``: the human
moves (step or sinusoid test), the wrist spring couples human and robot, and a PID per joint
turns the measured interaction torque into the motor current so that the robot follows the
human. The agent chooses the gains once; the environment simulates the whole episode.

Action Space
------------
``Box(-1, 1, (6,), float32)`` = ``(kp1, ki1, kd1, kp2, ki2, kd2)`` (joint 1 = shoulder),
mapped log-uniformly ``a -> lo·(hi/lo)^((a+1)/2)``; with ``shared_gains=True`` a ``(3,)`` box
``(kp, ki, kd)`` used by both joints. Out-of-range actions are clipped.

=====  =====  ===================  =======
index  gain   range                scaling
=====  =====  ===================  =======
0, 3   Kp     [0.01, 100] A/(N·m)  log
1, 4   Ki     [0.01, 10] A/(N·m·s) log
2, 5   Kd     [0.01, 5] A·s/(N·m)  log
=====  =====  ===================  =======

Observation Space
-----------------
``Box((10,), float32)`` describing the scenario: is_step, is_sinusoid, start posture (2, rad),
amplitude (2, rad), transition duration (s), sinusoid frequency (Hz), wrist payload (kg),
interface stiffness (kN/m). Constant unless ``randomize=True``.

Rewards
-------
``reward = -cost``: eq. (33), the mean squared joint tracking error over every sample and both
joints (rad²); a diverged run costs between 10 and 20 (see :mod:`pidgym.envs.exo_scenarios`).

Starting State
--------------
Robot at rest at the human's start posture, integrators at the gravity equilibrium.

Episode End
-----------
Every episode terminates after its single step.

Arguments
---------
``gym.make("ExoPID-v0", preset="default", test="step", shared_gains=False, randomize=False)``
with ``preset`` in ``{"paper", "default"}`` and ``test`` in ``{"step", "sinusoid", "mixed"}``.
``info`` holds ``cost``, ``diverged``, per-joint ``rmse_rad``, ``mae_rad``, ``max_error_rad``,
``overshoot_pct``, ``rise_time_s``, ``settling_time_s``, ``peak_current_a``, and ``mse_rad2``,
``t_diverged_s``, the gains; an undefined metric is NaN with a ``<key>_reason``.

The vector version
``gym.make_vec("ExoPID-v0", num_envs=N, vectorization_mode="vector_entry_point")``
simulates all N episodes in one batched call (autoreset mode SAME_STEP, sub-env i seeded
seed + i).

Version History
---------------
* v0: initial release.
"""

from __future__ import annotations

from typing import Any

from pidgym.envs.base import GainTuningEnv, GainTuningVectorEnv
from pidgym.envs.exo_scenarios import ExoTask


class ExoPIDEnv(GainTuningEnv):
    """Single ``ExoPID-v0`` environment (see the module docstring)."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"ExoPID-v0 has no render modes, got render_mode={render_mode!r}")
        super().__init__(ExoTask(**kwargs))


class ExoPIDVectorEnv(GainTuningVectorEnv):
    """Native vectorised ``ExoPID-v0``: ``num_envs`` episodes per batched simulation."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any) -> None:
        kwargs.pop("max_episode_steps", None)  # gymnasium passes the spec's; episodes are 1 step
        if render_mode is not None:
            raise ValueError(f"ExoPID-v0 has no render modes, got render_mode={render_mode!r}")
        super().__init__(ExoTask(**kwargs), num_envs)
