"""Human joint motions ``q_H(t)`` for the exoskeleton: step, smooth step, sinusoid, minimum-jerk
point-to-point chains and user-sampled trajectories, with analytic ``qd_H`` and ``qdd_H``.

Every motion is a small frozen object (angles in rad, times in s, index 0 = shoulder,
1 = elbow) with

* :meth:`HumanMotion.evaluate` ``(t (n_t,)) -> (q, qd, qdd)``, each ``(n_t, 2)``, and
* :attr:`HumanMotion.start` — the posture before ``t = 0`` (where the robot starts at rest).

For the compiled simulation a list of motions is packed by :func:`pack_motions` into a
per-row float64 array ``tp (batch, TP_SIZE)`` plus two shared tables (minimum-jerk segments,
sampled knots); :func:`human_motion_kernel` evaluates them inside the integration loop, so no
time series has to be precomputed. The public :meth:`evaluate` calls the same kernel.

This module is the public face; the code lives in

* :mod:`pidgym.systems.exo.human_motions` — the motion classes and their conventions,
* :mod:`pidgym.systems.exo.human_pack` — :class:`HumanMotion`, :class:`MotionPack`,
  :func:`pack_motions`,
* :mod:`pidgym.systems.exo.human_kernel` — the packed layout (``KIND_*``, ``TP_*``) and
  :func:`human_motion_kernel`.
"""

from __future__ import annotations

from pidgym.systems.exo.human_kernel import (
    KIND_SAMPLED,
    KIND_SEGMENTS,
    KIND_SINUSOID,
    KIND_STEP,
    SEG_COLS,
    SMP_COLS,
    TP_AMP,
    TP_FREQ,
    TP_KIND,
    TP_PHASE,
    TP_SIZE,
    TP_START,
    TP_TABLE,
    human_motion_kernel,
)
from pidgym.systems.exo.human_motions import (
    MinimumJerkMotion,
    SampledMotion,
    SinusoidMotion,
    SmoothStepMotion,
    StepMotion,
)
from pidgym.systems.exo.human_pack import HumanMotion, MotionPack, pack_motions

__all__ = [
    "KIND_SAMPLED",
    "KIND_SEGMENTS",
    "KIND_SINUSOID",
    "KIND_STEP",
    "SEG_COLS",
    "SMP_COLS",
    "TP_AMP",
    "TP_FREQ",
    "TP_KIND",
    "TP_PHASE",
    "TP_SIZE",
    "TP_START",
    "TP_TABLE",
    "HumanMotion",
    "MinimumJerkMotion",
    "MotionPack",
    "SampledMotion",
    "SinusoidMotion",
    "SmoothStepMotion",
    "StepMotion",
    "human_motion_kernel",
    "pack_motions",
]
