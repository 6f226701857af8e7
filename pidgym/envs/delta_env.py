"""``DeltaPID-v0``: tune the robust PID of the Delta robot's computed-torque loop.

Description
-----------
One episode is one full closed-loop tracking run of the Delta parallel robot (Pak, Kong & Ri,
Robotica 2022) along the 18-waypoint pick-and-place path of Table III (12 s, modified
trapezoidal motion law), under computed-torque control (eq. 18) plus a filtered PID per joint
(eq. 22). The agent chooses the PID gains once; the environment simulates the whole episode.

Action Space
------------
``Box(-1, 1, (3,), float32)`` mapped log-uniformly to the standard-form gains, shared by the
three joints (``Tf`` from eq. 23, ``min(Ti, Td)/10``); with ``tf="free"`` a ``(4,)`` box that
also sets ``Tf``. Mapping: ``a -> lo·(hi/lo)^((a+1)/2)``; out-of-range actions are clipped.

=====  ======  ==============  =======
index  gain    range           scaling
=====  ======  ==============  =======
0      Kp      [1, 1e4] 1/s²   log
1      Ti      [1e-2, 2e3] s   log
2      Td      [1e-4, 1] s     log
3      Tf      [1e-5, 0.1] s   log (only with ``tf="free"``)
=====  ======  ==============  =======

Observation Space
-----------------
``Box(0, high, (10,), float32)``: the scenario the gains will face — plant payload (kg), the
plant/model mass ratios of m1, m1j, m2, m3, measurement-noise half-width (deg), disturbance
amplitude per joint (N·m), feed-forward flag. Constant unless ``randomize=True``.

Rewards
-------
``reward = −cost`` with the episode cost of :mod:`pidgym.envs.delta_task` (default: mean RMS
joint error in degrees; a diverged run costs between 1000 and 2000). Bounded above by 0.

Starting State
--------------
The robot rests at the first waypoint, controller states zero. ``reset`` draws the scenario
(randomised if asked) and the measurement-noise seed from ``self.np_random``.

Episode End
-----------
Every episode terminates after its single step.

Arguments
---------
``gym.make("DeltaPID-v0", scenario="robust", tf="eq23", randomize=False, cost="rms_joint_deg",
frequency=True, **scenario_overrides)`` — scenario is ``"nominal"``, ``"robust"``, ``"payload"``
or a :class:`~pidgym.envs.delta_scenarios.DeltaScenario`; overrides are scenario fields
(``payload=0.3``, ``feedforward=False``, ``substeps=…``). ``info`` holds every metric
(``rms_joint_deg``, ``rms_cartesian_mm``, ``peak_torque_nm``, …), the frequency figures
(``phase_margin_deg``, ``crossover_rad_s``, ``max_t_db``, ``max_s_db``, ``flat_phase_j``,
``violations``), the gains and the noise seed.

The vector version
``gym.make_vec("DeltaPID-v0", num_envs=N, vectorization_mode="vector_entry_point")``
simulates all N episodes in one batched call (autoreset mode SAME_STEP).

Version History
---------------
* v0: initial release.
"""

from __future__ import annotations

from typing import Any

from pidgym.envs.base import GainTuningEnv, GainTuningVectorEnv
from pidgym.envs.delta_task import DeltaTask


class DeltaPIDEnv(GainTuningEnv):
    """Single ``DeltaPID-v0`` environment (see the module docstring)."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"DeltaPID-v0 has no render modes, got render_mode={render_mode!r}")
        super().__init__(DeltaTask(**kwargs))


class DeltaPIDVectorEnv(GainTuningVectorEnv):
    """Native vectorised ``DeltaPID-v0``: ``num_envs`` episodes per batched simulation."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any) -> None:
        kwargs.pop("max_episode_steps", None)  # gymnasium passes the spec's; episodes are 1 step
        if render_mode is not None:
            raise ValueError(f"DeltaPID-v0 has no render modes, got render_mode={render_mode!r}")
        super().__init__(DeltaTask(**kwargs), num_envs)
