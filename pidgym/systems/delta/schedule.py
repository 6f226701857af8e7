"""The Delta robot's segment-wise episodes for the scheduling env (``DeltaSchedule-v0``).

Segments: one per waypoint move (``segment="move"``, the default: 17 on Table III's path), or
fixed periods (``segment=<seconds>``). With ``pick_place=True`` each episode draws a
pick-and-place payload sequence (:func:`pidgym.systems.delta.scenarios.draw_pick_place`)
after the problem's scenario and noise seed; the plant's payload changes at the segment
boundaries of the pick and the place (needs ``segment="move"``).

Observation (``Box(-1, 1, (17,))``, each raw feature ``x`` shown as ``tanh(x / scale)``
(except the first and the last, shown as they are),
:func:`pidgym.envs.segmenter.squash`), at the boundary before segment ``k`` of ``K``:

=====  ==============================================  ===========
index  feature                                         scale
=====  ==============================================  ===========
0      segment index ``k / K``                         1
1      next move's Cartesian distance (m)              0.1 m
2      next move's duration (s)                        1 s
3-5    measured joint errors ``θd − θm`` (deg)          1 deg
6-8    joint error rates ``θ̇d − θ̇`` (deg/s)             10 deg/s
9-11   PID integrator states (rad·s)                   0.05 rad·s
12-14  torques applied at the last sample (N·m)        torque limit
15     carried payload (kg; 0 unless known)            0.5 kg
16     diverged flag (dynamic features then 0)         1
=====  ==============================================  ===========
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.envs.segmenter import SegmentedEpisodes, Segmenter, boundary_observation
from pidgym.errors import ConfigError
from pidgym.options import Option, OptionSet
from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.delta.episode import delta_episode_cost, episode_metrics, gains_from_vectors
from pidgym.systems.delta.robot import stack_params
from pidgym.systems.delta.scenarios import PickPlace, draw_pick_place
from pidgym.systems.delta.segment import DeltaSegments, move_boundaries, period_boundaries

OBS_DIM = 17
_SCALE = np.array([1, 0.1, 1, 1, 1, 1, 10, 10, 10, 0.05, 0.05, 0.05, 1, 1, 1, 0.5, 1.0])

DELTA_SCHEDULE_OPTIONS = OptionSet(
    [
        Option(
            "segment",
            str,
            "move",
            "segments: one per waypoint move, or a period (s)",
            choices=("move",),
            accept=(float, int),
        ),  # fmt: skip
        Option("pick_place", bool, False, "draw a pick-and-place payload sequence per episode"),
        Option("payload_known", bool, True, "show the carried payload in the observation"),
        Option("pick_mass_max", float, 0.6, "largest picked mass, kg", low=0.0),
        Option("max_picks", int, 4, "most picks per episode", low=1),
    ]
)


class DeltaSegmenter(Segmenter):
    """Segment-wise Delta episodes (module docstring)."""

    OPTIONS = DELTA_SCHEDULE_OPTIONS

    def __init__(self, problem, **options: Any) -> None:
        super().__init__(problem, **options)
        if getattr(problem, "structure", None) is not None:
            raise ConfigError("the scheduling env runs the PID only; use controller='pid'")
        seg = self.options["segment"]
        if seg != "move" and not float(seg) > 0:
            raise ConfigError(f"segment must be 'move' or a period > 0 s, got {seg!r}")
        if self.options["pick_place"] and seg != "move":
            raise ConfigError("pick_place needs segment='move' (payload changes at waypoints)")
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(OBS_DIM,), dtype=np.float32)
        # payload-keyed gain table: no payload, light (<= half the largest pick), heavy
        self.table_edges = (0.0, 0.5 * float(self.options["pick_mass_max"]))

    def boundaries(self, scenario) -> np.ndarray:
        """Segment boundaries (samples) of a scenario's path."""
        seg = self.options["segment"]
        if seg == "move":
            return move_boundaries(scenario)
        n = int(move_boundaries(scenario)[-1])
        return period_boundaries(n, max(1, int(round(float(seg) / scenario.ts))))

    def draw_task(self, rng: np.random.Generator, context: Any) -> PickPlace | None:
        """A random pick-and-place sequence (``pick_place=True``), else ``None``."""
        if not self.options["pick_place"]:
            return None
        o = self.options
        n_moves = len(context.path.times) - 1
        return draw_pick_place(
            rng, n_moves, (0.1 * o["pick_mass_max"], o["pick_mass_max"]), o["max_picks"],
            o["payload_known"],
        )  # fmt: skip

    def start(
        self, contexts: Sequence[Any], noise_seeds: np.ndarray, tasks: Sequence[Any]
    ) -> DeltaEpisodes:
        """Start ``B`` episodes."""
        return DeltaEpisodes(self, list(contexts), np.asarray(noise_seeds), list(tasks))


class DeltaEpisodes(SegmentedEpisodes):
    """``B`` Delta episodes advanced one segment per call (:class:`DeltaSegments`)."""

    def __init__(self, seg: DeltaSegmenter, contexts, noise_seeds, tasks) -> None:
        self.problem = seg.problem
        self.contexts = contexts
        B = len(contexts)
        bnd = seg.boundaries(contexts[0])
        self.sim = DeltaSegments(contexts, noise_seeds, bnd, series=False)
        self.n_rows = B
        self.n_segments = self.sim.n_segments
        self.segment = 0
        self.t_end = float(self.sim.reference.t[-1])
        K = self.n_segments
        self.carried = np.zeros((B, K))
        self.known = np.zeros(B, dtype=bool)
        for i, task in enumerate(tasks):
            if task is not None:
                self.carried[i] = task.carried(K)
                self.known[i] = task.known
        self._pv = None
        if np.any(self.carried > 0):
            self._pv = [
                stack_params(
                    [
                        c.plant.with_payload(c.plant.m4 + self.carried[i, s])
                        for i, c in enumerate(contexts)
                    ],
                    B,
                )  # fmt: skip
                for s in range(K)
            ]
        ref = self.sim.reference
        times = ref.t[np.minimum(bnd, len(ref) - 1)]
        self.move_time = np.diff(times)
        ends = ref.X[np.minimum(bnd, len(ref) - 1)]
        self.move_dist = np.linalg.norm(np.diff(ends, axis=0), axis=1)
        self._metrics: tuple | None = None

    def advance(self, X: np.ndarray) -> None:
        """Simulate the next segment with gain rows ``X (B, dim)`` (physical units)."""
        pv = None if self._pv is None else self._pv[self.segment]
        self.sim.advance(gains_from_vectors(X), pv)
        self.segment = self.sim.segment
        self._metrics = None

    def _scored(self) -> tuple:
        if self._metrics is None:
            m, r = episode_metrics(self.sim.run_so_far(), self.contexts)
            cost = delta_episode_cost(m, self.t_end, self.problem.options["cost"])
            self._metrics = (m, r, cost)
        return self._metrics

    def cost_so_far(self) -> np.ndarray:
        """Episode cost of the samples simulated so far ``(B,)`` (0 before the first)."""
        if self.segment == 0:
            return np.zeros(self.n_rows)
        return self._scored()[2]

    def observe(self) -> np.ndarray:
        """Observations ``(B, 17)`` (module docstring)."""
        B, K, k = self.n_rows, self.n_segments, self.segment
        sim = self.sim
        ref = sim.reference
        n = min(sim.sample, len(ref) - 1)
        raw = np.zeros((B, OBS_DIM))
        raw[:, 0] = k / K
        nxt = min(k, K - 1)
        raw[:, 1] = self.move_dist[nxt]
        raw[:, 2] = self.move_time[nxt]
        q, v = sim.joint_state()
        raw[:, 3:6] = np.rad2deg(ref.theta[n] - (q + sim.noise_at(k)))
        raw[:, 6:9] = np.rad2deg(ref.theta_dot[n] - v)
        raw[:, 9:12] = sim.integrator_state()
        if sim.sample > 0:
            lim = np.array([c.plant.torque_limit or 10.0 for c in self.contexts])[:, None]
            raw[:, 12:15] = sim.last_torque() / lim
        raw[:, 15] = np.where(self.known, self.carried[:, nxt], 0.0)
        return boundary_observation(raw, sim.div_step >= 0, _SCALE)

    def boundary_times(self) -> np.ndarray:
        """Segment boundaries ``(K + 1,)`` s (the waypoint times for ``segment="move"``)."""
        return np.asarray(self.sim.boundaries, dtype=float) * float(self.contexts[0].ts)

    def scheduling_variable(self) -> np.ndarray:
        """Carried payload of the next move ``(B,)`` kg where it is known, else 0."""
        nxt = min(self.segment, self.n_segments - 1)
        return np.where(self.known, self.carried[:, nxt], 0.0)

    def final_info(self, i: int) -> dict[str, Any]:
        """The one-step env's tracking metrics of row ``i`` (``None`` with a reason when
        undefined), ``cost``/``episode_cost`` and the carried mass per segment."""
        m, r, cost = self._scored()
        diverged = np.isfinite(m["t_diverged_s"])
        batch = EpisodeBatch(cost=cost, diverged=diverged, metrics=m, reasons=r)
        info = batch.info(i)
        info["episode_cost"] = float(cost[i])
        info["carried_kg"] = self.carried[i].tolist()
        return info
