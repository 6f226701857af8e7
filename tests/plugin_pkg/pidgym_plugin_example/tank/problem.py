"""Level control of a gravity-drained tank under any registered controller structure.

Plant (Torricelli): ``A dh/dt = q - a sqrt(2 g h)`` with the level ``h`` (m), the inflow
``q`` (m³/s, limited to ``[0, q_max]``), the tank's section ``A`` (m²) and the outlet's ``a``
(m²); integrated by RK4 with ``substeps`` steps per control period ``ts``. Test: from rest at
``h0`` the setpoint steps to ``h0 + step`` at t = 0; the controller (the structure's discrete
realisation, :meth:`~pidgym.controllers.structure_base.ControllerStructure.discretize`) adds to
the inflow that holds ``h0``; integrator states are held while the inflow saturates. Cost: the
IAE of the level error (m·s); a run whose level leaves ``[0, h_max]`` counts as diverged and
costs ``divergence_penalty · (2 − t_div / horizon)``. Pure numpy, batched over the population.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from pidgym.controllers.structure_base import INPUTS
from pidgym.controllers.structures import get_structure
from pidgym.options import Option, OptionSet
from pidgym.problems import EpisodeBatch, Problem

G = 9.81  # m/s²


class TankProblem(Problem):
    """Level control of a gravity-drained tank (module docstring)."""

    OPTIONS = OptionSet(
        [
            Option("controller", str, "example-leadpi", "a registered controller structure"),
            Option("section", float, 1.0, "tank section A, m²", low=0.0, low_exclusive=True),
            Option("outlet", float, 0.01, "outlet section a, m²", low=0.0, low_exclusive=True),
            Option("h0", float, 1.0, "operating level, m", low=0.0, low_exclusive=True),
            Option("step", float, 0.2, "setpoint step, m", low=0.0, low_exclusive=True),
            Option("q_max", float, 0.1, "largest inflow, m³/s", low=0.0, low_exclusive=True),
            Option("ts", float, 0.5, "control period, s", low=0.0, low_exclusive=True),
            Option("substeps", int, 5, "RK4 steps per control period", low=1, high=100),
            Option("horizon", float, 200.0, "test length, s", low=0.0, low_exclusive=True),
        ]
    )
    family = "example-tank"
    heldout_key = 102
    divergence_penalty = 1e3
    cost_label = "level IAE (m·s)"
    cost_unit = "m·s"
    H_MAX = 10.0

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        self.structure = get_structure(self.options["controller"])
        self.space = self.structure.search_space()
        self.observation_space = gym.spaces.Box(0.0, 10.0, shape=(1,), dtype=np.float32)

    def default_context(self) -> float:
        return float(self.options["h0"])

    def draw_context(self, rng, options=None) -> float:
        return float(self.options["h0"])

    def observe(self, context: float) -> np.ndarray:
        return np.array([context], dtype=np.float32)

    def _inflow_at_rest(self, h: np.ndarray) -> np.ndarray:
        return self.options["outlet"] * np.sqrt(2.0 * G * np.maximum(h, 0.0))

    def _rk4(self, h: np.ndarray, q: np.ndarray) -> np.ndarray:
        o = self.options
        dt = o["ts"] / o["substeps"]

        def f(hh: np.ndarray) -> np.ndarray:
            return (q - self._inflow_at_rest(hh)) / o["section"]

        for _ in range(o["substeps"]):
            k1 = f(h)
            k2 = f(h + 0.5 * dt * k1)
            k3 = f(h + 0.5 * dt * k2)
            k4 = f(h + dt * k3)
            h = h + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return h

    def evaluate(self, X, contexts, noise_seeds) -> EpisodeBatch:
        X = self.check_gains(X)
        o = self.options
        dc = self.structure.discretize(X, o["ts"])
        n, n_steps = len(X), int(round(o["horizon"] / o["ts"]))
        h = np.asarray(contexts, dtype=float).copy()
        q0 = self._inflow_at_rest(h)
        r = h + o["step"]
        x = np.einsum("nij,nj->ni", dc.init_matrix, self._inputs(r, h))
        hold = dc.integrator > 0.5
        iae = np.zeros(n)
        t_div = np.full(n, np.nan)
        for k in range(n_steps):
            v = self._inputs(r, h)
            u = np.einsum("ni,ni->n", dc.cd, x) + np.einsum("ni,ni->n", dc.dd, v)
            q = np.clip(q0 + u, 0.0, o["q_max"])
            saturated = (q0 + u != q)[:, None]
            x_new = (
                np.einsum("nij,nj->ni", dc.ad, x)
                + np.einsum("nij,nj->ni", dc.bd, v)
                + dc.bu * (q - q0)[:, None]
            )
            x = np.where(hold & saturated, x, x_new)
            h = self._rk4(h, q)
            bad = ~np.isfinite(h) | (h < 0.0) | (h > self.H_MAX)
            newly = bad & np.isnan(t_div)
            t_div[newly] = (k + 1) * o["ts"]
            h = np.where(bad, r, h)
            iae += np.where(np.isnan(t_div), o["ts"] * np.abs(r - h), 0.0)
        diverged = np.isfinite(t_div)
        frac = np.where(diverged, np.nan_to_num(t_div) / o["horizon"], 0.0)
        cost = np.where(diverged, self.divergence_penalty * (2.0 - frac), iae)
        metrics = {"iae": np.where(diverged, np.nan, iae), "t_diverged_s": t_div}
        reasons = [
            {"iae": "diverged"} if d else {"t_diverged_s": "did not diverge"} for d in diverged
        ]
        return EpisodeBatch(cost=cost, diverged=diverged, metrics=metrics, reasons=reasons)

    @staticmethod
    def _inputs(r: np.ndarray, h: np.ndarray) -> np.ndarray:
        v = np.zeros((len(h), len(INPUTS)))
        v[:, INPUTS.index("e")] = r - h
        v[:, INPUTS.index("r")] = r
        v[:, INPUTS.index("y")] = h
        return v

    def record(self, X, batch, i, seed) -> dict[str, Any]:
        return {
            "controller": self.options["controller"],
            "gains": self.gains_dict(np.atleast_2d(X)[i]),
            **batch.info(i),
            "seed": seed,
        }
