"""(1+1)-evolution strategy with the 1/5 success rule, as a pidgym optimiser plug-in.

Rechenberg (1973); step-size rule in the form sigma *= exp(1/3) on success and
sigma *= exp(-1/12) on failure (stationary at a 1/5 success rate). Works in unit
coordinates; one candidate per ask.
"""

from dataclasses import dataclass

import numpy as np

from pidgym.optimizers import Optimizer, OptimizerConfig
from pidgym.optimizers.feasibility import better


@dataclass(frozen=True)
class ESConfig(OptimizerConfig):
    sigma0: float = 0.3  # initial step, box widths


class OnePlusOneES(Optimizer):
    config_cls = ESConfig
    state_keys = ("x", "fx", "vx", "sigma")

    def _init_state(self):
        self.x, self.fx, self.vx = np.full(self.dim, 0.5), np.inf, np.inf
        self.sigma = float(self.config.sigma0)

    def _ask(self):
        y = self.x + self.sigma * self.rng.standard_normal(self.dim)
        return np.clip(y, 0.0, 1.0)[None, :]

    def _tell(self, U, f, v):
        if better(f[0], v[0], self.fx, self.vx):
            self.x, self.fx, self.vx = U[0].copy(), float(f[0]), float(v[0])
            self.sigma *= np.exp(1 / 3)
        else:
            self.sigma *= np.exp(-1 / 12)
        return True

    def _stop(self):
        return ["tol_x"] if self.sigma < self.config.tol_x else []
