"""Registration of the built-in problems (their modules are imported when first built)."""

from __future__ import annotations

import importlib
from typing import Any

from pidgym.problems.registry import register_problem


class LazyProblem:
    """A problem class named by ``"module:Class"``, imported on first use."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.__module__, _, self.__qualname__ = path.partition(":")

    def load(self) -> Any:
        module, _, name = self.path.partition(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, **options: Any) -> Any:
        return self.load()(**options)

    def __getattr__(self, attr: str) -> Any:
        if attr in ("OPTIONS", "RANDOMIZED_OPTIONS", "family", "heldout_key", "__doc__"):
            return getattr(self.load(), attr)
        raise AttributeError(attr)


_DELTA = LazyProblem("pidgym.systems.delta.problem:DeltaProblem")
_EXO = LazyProblem("pidgym.systems.exo.problem:ExoProblem")
_LOOP = LazyProblem("pidgym.systems.loop.problem:LoopProblem")

register_problem(
    "delta",
    _DELTA,
    description="Delta robot: min simulated tracking cost (robust scenario); DeltaPID-v0",
)
register_problem(
    "delta-tracking",
    _DELTA,
    description="Delta: min simulated tracking cost (robust scenario), frequency specs optional",
)
register_problem(
    "delta-monje",
    _DELTA,
    description="Delta paper eq. 29: min flat-phase J over (Kp, Ti, Td), Tf eq. 23, Monje specs",
    defaults={"objective": "flat_phase_j", "constraints": "resample"},
)
register_problem(
    "delta-fopid",
    _DELTA,
    description="Delta: tracking cost with a FOPID (kp, ki, lam, kd, mu; Tf 0.0041 s)",
    defaults={"controller": "fopid"},
)
register_problem(
    "delta-adrc",
    _DELTA,
    description="Delta: tracking cost with linear ADRC (b0, omega_c, omega_o) on the CTC loop",
    defaults={"controller": "adrc"},
)
register_problem(
    "delta-monje-fopid",
    _DELTA,
    description="Monje's problem for the FOPID (five parameters, Monje et al. 2008)",
    defaults={"objective": "flat_phase_j", "constraints": "resample", "controller": "fopid"},
)
register_problem(
    "exo",
    _EXO,
    description="exoskeleton eq. 33 on the step test, 6 gains, default preset; ExoPID-v0",
)
register_problem(
    "exo-fitness",
    _EXO,
    description="exoskeleton eq. 33 on the step test, 6 gains, default preset",
)
register_problem(
    "exo-fitness-both",
    _EXO,
    description="exoskeleton eq. 33, mean of the step and sinusoid tests, default preset",
    defaults={"test": "both"},
)
register_problem(
    "exo-fitness-paper",
    _EXO,
    description="exoskeleton eq. 33 on the step test, the reconstruction's paper preset",
    defaults={"preset": "paper"},
)
register_problem(
    "loop",
    _LOOP,
    description="a user loop (option spec = a loop TOML file); default 1/(s+1)^4, PI, Ms <= 1.4",
)


def _register_ah_batch() -> None:
    """``ah-<family>``: every family of :mod:`pidgym.systems.loop.ah_batch` (docs/benchmark_batch.md)."""
    from pidgym.systems.loop import ah_batch

    factory = LazyProblem("pidgym.systems.loop.ah:AHProblem")
    for fam in ah_batch.families():
        f = ah_batch.family(fam)
        register_problem(
            "ah-" + fam.replace("_", "-"),
            factory,
            description=f"Åström-Hägglund batch {f.formula}: load IAE, Ms <= 1.4 (ms_max=2.0), "
            "PI (structure=pid)",
            defaults={"family": fam},
        )


_register_ah_batch()
register_problem(
    "foptd-rule",
    LazyProblem("pidgym.systems.loop.foptd_rule:FOPTDRuleProblem"),
    description="learned PI rule: normalised gains for random FOPTD plants, load IAE, Ms <= 1.4",
)
