"""The exoskeleton's segment-wise episodes for the scheduling env (``ExoSchedule-v0``).

Segments: fixed periods of ``segment_s`` seconds (default 0.25 s: 8 segments of the 2 s
episode). Without ``sequence`` an episode is the one-step env's (same context draws, same
test motion). With ``sequence=True`` each episode draws a sequence of ``n_moves``
minimum-jerk movements (one per slot of ``t_end / n_moves`` s, each with its own amplitude,
duration and wrist load; :func:`draw_sequence`); the load changes at the slot boundaries,
which must be segment boundaries.

Observation (``Box(-1, 1, (14,))``, each raw feature ``x`` shown as ``tanh(x / scale)``
(except the first and the last, shown as they are)):

=====  =================================================  =========
index  feature                                            scale
=====  =================================================  =========
0      segment index ``k / K``                            1
1-2    current movement's amplitude per joint (rad)       0.5 rad
3      current movement's duration (s)                    0.5 s
4-5    tracking errors ``q_M − q_H`` (rad)                 0.05 rad
6-7    error rates ``q̇_M − q̇_H`` (rad/s)                   0.5 rad/s
8-9    PID integrators (A)                                1 A
10-11  flowing motor currents at the last record (A)     5 A
12     wrist load of the current slot (kg; 0 unless known) 1 kg
13     diverged flag (dynamic features then 0)            1
=====  =================================================  =========
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.envs.segmenter import SegmentedEpisodes, Segmenter, boundary_observation
from pidgym.errors import ConfigError
from pidgym.options import Option, OptionSet
from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.exo.human_motions import MinimumJerkMotion
from pidgym.systems.exo.robot import with_payload
from pidgym.systems.exo.scenarios import episode_batch, episode_cost
from pidgym.systems.exo.segment import ExoSegments
from pidgym.systems.exo.simulate_contexts import params_for

OBS_DIM = 14
_SCALE = np.array([1, 0.5, 0.5, 0.5, 0.05, 0.05, 0.5, 0.5, 1, 1, 5, 5, 1, 1])

EXO_SCHEDULE_OPTIONS = OptionSet(
    [
        Option("segment_s", float, 0.25, "segment period, s", low=1e-4),
        Option("sequence", bool, False, "draw a sequence of movements with loads per episode"),
        Option("n_moves", int, 4, "movements per sequence", low=1),
        Option("load_max_kg", float, 2.0, "largest wrist load of a movement, kg", low=0.0),
        Option("load_known", bool, True, "show the current load in the observation"),
    ]
)


@dataclass(frozen=True, eq=False)
class MovementSequence:
    """A drawn sequence: the human motion, the load per slot (kg) and the slot length (s)."""

    motion: MinimumJerkMotion
    loads: np.ndarray
    amplitudes: np.ndarray
    durations: np.ndarray
    slot_s: float
    known: bool


def draw_sequence(
    rng: np.random.Generator,
    q0: Sequence[float],
    n_moves: int,
    t_end: float,
    load_max_kg: float,
    known: bool = True,
) -> MovementSequence:
    """``n_moves`` rest-to-rest movements from ``q0`` (rad), one per slot of ``t_end/n_moves`` s:
    each starts 0.05 s into its slot, lasts ``U(0.15, 0.8)`` of the remaining slot, moves each
    joint by ``±U(0.1, 0.6)`` rad (kept in ``[-0.5, 2.0]`` rad), with a wrist load
    ``U(0, load_max_kg)`` kg held during the slot."""
    slot = float(t_end) / int(n_moves)
    lead = min(0.05, 0.25 * slot)
    pos = [np.asarray(q0, dtype=float)]
    durs, pauses = [], []
    prev_end = 0.0
    for s in range(int(n_moves)):
        step = rng.uniform(0.1, 0.6, size=2) * rng.choice([-1.0, 1.0], size=2)
        nxt = np.clip(pos[-1] + step, -0.5, 2.0)
        dur = float(rng.uniform(0.15, 0.8) * (slot - lead))
        start = s * slot + lead
        pauses.append(start - prev_end)
        durs.append(dur)
        prev_end = start + dur
        pos.append(nxt)
    loads = rng.uniform(0.0, float(load_max_kg), size=int(n_moves))
    wp = np.array(pos)
    motion = MinimumJerkMotion(wp, np.array(durs), np.array(pauses), 0.0)
    return MovementSequence(motion, loads, np.diff(wp, axis=0), np.array(durs), slot, known)


class ExoSegmenter(Segmenter):
    """Segment-wise exoskeleton episodes (module docstring)."""

    OPTIONS = EXO_SCHEDULE_OPTIONS

    def __init__(self, problem, **options: Any) -> None:
        if getattr(problem, "structure", None) is not None:
            raise ConfigError(
                f"ExoSchedule-v0 runs the exoskeleton's PID; controller={problem.structure.name!r} "
                "works in ExoPID-v0 and pidgym evaluate exo (use controller='pid' here)"
            )
        super().__init__(problem, **options)
        pre = problem.preset
        self.n_samples = int(round(pre.t_end / pre.dt)) + 1
        per = int(round(self.options["segment_s"] / pre.dt))
        if per < 1 or abs(per * pre.dt - self.options["segment_s"]) > 1e-9:
            raise ConfigError(f"segment_s must be a multiple of dt = {pre.dt} s")
        b = list(range(0, self.n_samples - 1, per))
        self.bounds = np.array(b + [self.n_samples], dtype=np.int64)
        if self.options["sequence"]:
            slot = int(round(pre.t_end / self.options["n_moves"] / pre.dt))
            if slot % per:
                raise ConfigError(
                    "with sequence=True each movement slot (t_end / n_moves) must be a whole "
                    "number of segments; change segment_s or n_moves"
                )
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(OBS_DIM,), dtype=np.float32)
        # load-keyed gain table: thirds of the load range
        lm = float(self.options["load_max_kg"])
        self.table_edges = (lm / 3.0, 2.0 * lm / 3.0)

    def draw_task(self, rng: np.random.Generator, context: Any) -> MovementSequence | None:
        """A random movement sequence (``sequence=True``), else ``None``."""
        o = self.options
        if not o["sequence"]:
            return None
        t_end = self.problem.preset.t_end
        return draw_sequence(
            rng, context.q0, o["n_moves"], t_end, o["load_max_kg"], o["load_known"]
        )

    def start(self, contexts, noise_seeds, tasks) -> ExoEpisodes:
        """Start ``B`` episodes."""
        return ExoEpisodes(self, list(contexts), list(tasks))


class ExoEpisodes(SegmentedEpisodes):
    """``B`` exoskeleton episodes advanced one segment per call (:class:`ExoSegments`)."""

    def __init__(self, seg: ExoSegmenter, contexts, tasks) -> None:
        pre = seg.problem.preset
        self.problem = seg.problem
        self.contexts = contexts
        self.tasks = tasks
        B = len(contexts)
        self.n_rows = B
        self.base = [params_for(pre, c) for c in contexts]
        self.motions = [
            c.motion() if t is None else t.motion for c, t in zip(contexts, tasks, strict=True)
        ]
        self.sim = ExoSegments(
            self.base, [pre.controller] * B, self.motions, seg.bounds,
            t_end=pre.t_end, dt=pre.dt, record_dt=pre.record_dt,
            err_lim=pre.err_lim, vel_lim=pre.vel_lim,
        )  # fmt: skip
        self.n_segments = self.sim.n_segments
        self.segment = 0
        self.dt = pre.dt

    def _slot(self, i: int, sample: int) -> int:
        t = self.tasks[i]
        return min(int(sample * self.dt / t.slot_s + 1e-9), len(t.loads) - 1)

    def _params(self, sample: int):
        if all(t is None for t in self.tasks):
            return None
        out = []
        for i, (p, t) in enumerate(zip(self.base, self.tasks, strict=True)):
            out.append(p if t is None else with_payload(p, float(t.loads[self._slot(i, sample)])))
        return out

    def advance(self, X: np.ndarray) -> None:
        """Simulate the next segment with gain rows ``X (B, dim)``."""
        self.sim.advance(X, self._params(self.sim.sample))
        self.segment = self.sim.segment

    def cost_so_far(self) -> np.ndarray:
        """Eq. 33 over the samples so far (divergence penalty as for the whole episode)."""
        if self.segment == 0:
            return np.zeros(self.n_rows)
        return episode_cost(self.sim.result())

    def observe(self) -> np.ndarray:
        """Observations ``(B, 14)`` (module docstring)."""
        sim = self.sim
        n = min(sim.sample, sim.n_steps)
        t = n * self.dt
        raw = np.zeros((self.n_rows, OBS_DIM))
        raw[:, 0] = self.segment / self.n_segments
        for i, (c, task) in enumerate(zip(self.contexts, self.tasks, strict=True)):
            if task is None:
                raw[i, 1:3] = c.amplitude
                raw[i, 3] = c.duration
            else:
                s = self._slot(i, n)
                raw[i, 1:3] = task.amplitudes[s]
                raw[i, 3] = task.durations[s]
                raw[i, 12] = task.loads[s] if task.known else 0.0
            qh, qdh, _ = self.motions[i].evaluate([t])
            raw[i, 4:6] = sim.x[i, 0:2] - qh[0]
            raw[i, 6:8] = sim.x[i, 2:4] - qdh[0]
        raw[:, 8:10] = sim.x[:, 4:6]
        if sim.sample > 0:
            r = (min(sim.sample, sim.n_steps + 1) - 1) // sim.rec_every
            raw[:, 10:12] = sim.rec[:, r, 4:6]
        return boundary_observation(raw, sim.stop >= 0, _SCALE)

    def boundary_times(self) -> np.ndarray:
        """Segment boundaries ``(K + 1,)`` s."""
        return np.asarray(self.sim.boundaries, dtype=float) * self.dt

    def scheduling_variable(self) -> np.ndarray:
        """Wrist load of the next segment's movement slot ``(B,)`` kg where it is known,
        else 0."""
        n = min(self.sim.sample, self.sim.n_steps)
        out = np.zeros(self.n_rows)
        for i, task in enumerate(self.tasks):
            if task is not None and task.known:
                out[i] = task.loads[self._slot(i, n)]
        return out

    def final_info(self, i: int) -> dict[str, Any]:
        """The one-step env's metrics of row ``i`` plus ``episode_cost``."""
        batch: EpisodeBatch = episode_batch(self.sim.result(), self.contexts)
        info = batch.info(i)
        info["episode_cost"] = float(batch.cost[i])
        if self.tasks[i] is not None:
            info["loads_kg"] = self.tasks[i].loads.tolist()
        return info
