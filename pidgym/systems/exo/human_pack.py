"""The human-motion interface and the packing of motions into kernel arrays.

:class:`HumanMotion` is the base class of every motion (:mod:`pidgym.systems.exo.human_motions`):
its :meth:`~HumanMotion._pack` gives the kernel form, :meth:`~HumanMotion.evaluate` runs
:func:`pidgym.systems.exo.human_kernel.human_motion_kernel` on it. :func:`pack_motions` packs
one motion per batch row into a :class:`MotionPack` (the per-row parameters ``tp (batch,
TP_SIZE)`` and the shared segment and knot tables).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym.errors import ShapeError, TrajectoryError
from pidgym.systems.exo.human_kernel import (
    KIND_STEP,
    SEG_COLS,
    SMP_COLS,
    TP_SIZE,
    TP_TABLE,
    human_motion_kernel,
)


@dataclass(frozen=True, eq=False)
class HumanMotion(ABC):
    """Base class: a human joint motion starting from :attr:`start` (rad)."""

    start: np.ndarray

    kind: float = field(default=KIND_STEP, init=False, repr=False)

    @property
    def step_target(self) -> np.ndarray | None:
        """Final posture of a step-like motion (rad), ``None`` when the motion is not a step."""
        return None

    @property
    def label(self) -> str:
        """A short name for tables and plots."""
        return type(self).__name__

    @abstractmethod
    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        """Kernel form of the motion: ``(tp, segments, samples, h)``.

        ``tp`` is the ``(TP_SIZE,)`` parameter row; ``segments`` the ``(k, SEG_COLS)`` table of a
        piecewise motion or None; ``samples`` the sampled trajectory or None; ``h`` its sample
        period (s, 0 when unused).
        """

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q_H, qd_H, qdd_H`` at times ``t (n_t,)`` s, each ``(n_t, 2)``."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise TrajectoryError("t must be a finite 1-D array of times in s")
        pack = pack_motions([self])
        out = np.empty((tt.shape[0], 6))
        for k, tk in enumerate(tt):
            out[k] = human_motion_kernel(float(tk), *pack.arrays())[0]
        return out[:, 0:2], out[:, 2:4], out[:, 4:6]


@dataclass(frozen=True)
class MotionPack:
    """Packed motions for :func:`human_motion_kernel` (see its docstring for the shapes)."""

    tp: np.ndarray
    seg: np.ndarray
    seg_n: np.ndarray
    smp: np.ndarray
    smp_h: np.ndarray
    smp_n: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(tp, seg, seg_n, smp, smp_h, smp_n)`` in kernel order."""
        return self.tp, self.seg, self.seg_n, self.smp, self.smp_h, self.smp_n


def pack_motions(motions: Sequence[HumanMotion]) -> MotionPack:
    """Pack one motion per batch row; identical motion objects share one table entry."""
    if len(motions) == 0:
        raise ShapeError("need at least one motion")
    tps = np.empty((len(motions), TP_SIZE))
    seg_tabs: list[np.ndarray] = []
    smp_tabs: list[tuple[np.ndarray, float]] = []
    seen: dict[int, float] = {}
    for r, m in enumerate(motions):
        if not isinstance(m, HumanMotion):
            raise TypeError(f"motion {r} is a {type(m).__name__}, not a HumanMotion")
        tp, seg, smp, h = m._pack()
        key = id(m)
        if seg is not None:
            if key not in seen:
                seen[key] = float(len(seg_tabs))
                seg_tabs.append(seg)
            tp[TP_TABLE] = seen[key]
        elif smp is not None:
            if key not in seen:
                seen[key] = float(len(smp_tabs))
                smp_tabs.append((smp, h))
            tp[TP_TABLE] = seen[key]
        tps[r] = tp
    s_max = max([s.shape[0] for s in seg_tabs], default=1)
    seg_arr = np.zeros((max(len(seg_tabs), 1), s_max, SEG_COLS))
    seg_n = np.zeros(max(len(seg_tabs), 1), dtype=np.int64)
    for k, s in enumerate(seg_tabs):
        seg_arr[k, : s.shape[0]] = s
        seg_n[k] = s.shape[0]
    k_max = max([s.shape[0] for s, _ in smp_tabs], default=1)
    smp_arr = np.zeros((max(len(smp_tabs), 1), k_max, SMP_COLS))
    smp_h = np.ones(max(len(smp_tabs), 1))
    smp_n = np.ones(max(len(smp_tabs), 1), dtype=np.int64)
    for k, (s, h) in enumerate(smp_tabs):
        smp_arr[k, : s.shape[0]] = s
        smp_h[k] = h
        smp_n[k] = s.shape[0]
    return MotionPack(tps, seg_arr, seg_n, smp_arr, smp_h, smp_n)
