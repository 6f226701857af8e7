"""The Åström–Hägglund test batch as problems: ``ah-<family>`` (docs/benchmark_batch.md).

Each registered problem ``ah-<family>`` is a :class:`~pidgym.systems.loop.problem.LoopProblem` on
one member of a plant family of :mod:`pidgym.systems.loop.ah_batch`: minimise the IAE of the
response to a unit load step at the plant input under ``Ms <= ms_max`` and closed-loop stability
(Deb's feasibility rules), for a PI or a PID with a fixed derivative filter.

Time scales (all from the member's ultimate period ``Tu``, the period of the phase crossover
of ``G(jω) e^{-jωL}``, computed exactly; when the phase never reaches -180° — e.g.
``1/(s+1)`` — the sum of the plant's time constants plus the delay replaces ``Tu``):

* control period ``h = Tu / 100`` (100 samples per ultimate period; the Ms-limited loops have
  their crossover well below ``2π/Tu``, so ``h`` is small against the closed-loop dynamics);
* horizon ``H = 60 Tu``, raised to ``10 τ_max`` when the plant has a slow mode with time
  constant ``τ_max > 6 Tu`` whose decay feedback does not speed up, and capped at
  :data:`MAX_STEPS` samples (``h`` is then enlarged to ``H / MAX_STEPS``);
* PID derivative filter ``Tf = Tu / 50`` (``2 h``), fixed (parallel form
  ``kp + ki/s + kd s/(1 + Tf s)``).

Gain search box (log scale): ``kp in [1e-3, 2] Ku``, ``ki in [1e-4, 10] Ku/Tu``,
``kd in [1e-4, 1] Ku Tu`` with the ultimate gain ``Ku``; without an ultimate point
``[1e-3, 1e3]/|k|`` with the static gain ``k`` and the time scale above.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.options import Option, OptionSet
from pidgym.problems.base import CONSTRAINT_OPTIONS, Problem
from pidgym.systems.loop import ah_batch
from pidgym.systems.loop.problem import LoopProblem
from pidgym.systems.loop.spec import LoopSpec, loop_from_tf

MAX_STEPS = 40000
"""Largest number of samples per test (caps the horizon/period ratio)."""
SAMPLES_PER_TU = 100
HORIZON_TU = 60.0
TF_PER_TU = 1.0 / 50.0

AH_OPTIONS = OptionSet(
    [
        Option(
            "family",
            str,
            None,
            "plant family of pidgym.systems.loop.ah_batch (set by the name)",
            choices=ah_batch.families(),
        ),  # fmt: skip
        Option(
            "member",
            str,
            None,
            "member by parameter value, e.g. 'T=0.5', '0.5' (one-parameter family) or "
            "'T=1;L1=0.1'; default: the middle published value",
            none_ok=True,
        ),
        Option(
            "structure", str, "pi", "controller: pi or pid (Tf = Tu/50)", choices=("pi", "pid")
        ),  # fmt: skip
        Option(
            "ms_max",
            float,
            1.4,
            "sensitivity-peak limit Ms (1.4 or 2.0 in the batch)",
            low=1.0,
            low_exclusive=True,
        ),  # fmt: skip
        Option(
            "scenario",
            str,
            None,
            "campaign shorthand for structure and ms_max: pi-ms1.4, pi-ms2, pid-ms1.4, pid-ms2",
            choices=None,
            none_ok=True,
        ),
        CONSTRAINT_OPTIONS[0].__class__(**{**vars(CONSTRAINT_OPTIONS[0]), "default": "deb"}),
        CONSTRAINT_OPTIONS[1],
    ]
)


def parse_member(fam: ah_batch.Family, text: str | None) -> ah_batch.Member:
    """The member of ``fam`` named by ``text`` (see the ``member`` option)."""
    if text is None:
        return fam.members()[len(fam.values) // 2]
    names = list(fam.values[0])
    parts = [p.strip() for p in str(text).split(";") if p.strip()]
    params: dict[str, float] = {}
    try:
        for p in parts:
            if "=" in p:
                k, v = (s.strip() for s in p.split("=", 1))
            elif len(names) == 1 and len(parts) == 1:
                k, v = names[0], p
            else:
                raise ValueError(p)
            params[k] = float(v)
    except ValueError:
        raise ConfigError(
            f"option member={text!r} of family {fam.name!r}: expected e.g. "
            f"{';'.join(f'{k}={v:g}' for k, v in fam.values[0].items()) or 'no parameters'}"
        ) from None
    if set(params) != set(names):
        raise ConfigError(
            f"option member={text!r}: family {fam.name!r} takes parameters {names or 'none'}"
        )
    return fam.member(**params)


SCENARIOS = ("pi-ms1.4", "pi-ms2", "pid-ms1.4", "pid-ms2")
"""The four designs of the batch: PI and PID under Ms <= 1.4 and Ms <= 2.0."""


def parse_scenario(text: str) -> tuple[str, float]:
    """``(structure, ms_max)`` of a scenario name ``"<pi|pid>-ms<limit>"``."""
    structure, _, ms = str(text).partition("-ms")
    try:
        limit = float(ms)
    except ValueError:
        limit = float("nan")
    if structure not in ("pi", "pid") or not limit > 1.0:
        raise ConfigError(
            f"option scenario={text!r}: expected '<pi|pid>-ms<limit>', e.g. {', '.join(SCENARIOS)}"
        )
    return structure, limit


def member_text(m: ah_batch.Member) -> str | None:
    """The ``member`` option naming ``m`` (``"T=1;L1=0.1"``; None for a one-plant family)."""
    return ";".join(f"{k}={v:g}" for k, v in m.params.items()) or None


def time_constants(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``1/|p|`` (s) of the nonzero poles of ``num/den``."""
    p = np.roots(den)
    p = p[np.abs(p) > 1e-12]
    return 1.0 / np.abs(p)


def time_scale(m: ah_batch.Member) -> tuple[float, float | None]:
    """``(Tu or its stand-in (s), Ku or None)`` of a member (module docstring)."""
    from pidgym.controllers.loop_experiments import ultimate_point

    try:
        u = ultimate_point(m.num, m.den, m.delay)
        return float(u.tu), float(u.ku)
    except ConfigError:
        return float(m.delay + time_constants(m.num, m.den).sum()), None


def static_gain(m: ah_batch.Member) -> float:
    """``G(0)``, or the velocity gain ``lim s G(s)`` of an integrating member."""
    den = np.trim_zeros(m.den, "f")
    if den[-1] == 0.0:
        return float(m.num[-1] / den[-2])
    return float(m.num[-1] / den[-1])


def member_spec(m: ah_batch.Member, structure: str = "pi", ms_max: float = 1.4) -> LoopSpec:
    """The loop of member ``m`` (module docstring: period, horizon, filter, bounds)."""
    tu, ku = time_scale(m)
    h = tu / SAMPLES_PER_TU
    horizon = HORIZON_TU * tu
    tc = time_constants(m.num, m.den)
    tmax = float(tc.max()) if tc.size else 0.0
    if tmax > horizon / 10.0:
        horizon = 10.0 * tmax
    h = max(h, horizon / MAX_STEPS)
    if ku is not None:
        bounds = {"kp": (1e-3 * ku, 2.0 * ku), "ki": (1e-4 * ku / tu, 10.0 * ku / tu),
                  "kd": (1e-4 * ku * tu, ku * tu)}  # fmt: skip
    else:
        k = abs(static_gain(m))
        bounds = {"kp": (1e-3 / k, 1e3 / k), "ki": (1e-3 / (k * tu), 1e3 / (k * tu)),
                  "kd": (1e-3 * tu / k, 1e3 * tu / k)}  # fmt: skip
    if structure == "pi":
        bounds.pop("kd")
    import control

    return loop_from_tf(
        control.tf(m.num, m.den),
        structure=structure,
        delay=m.delay,
        period=h,
        horizon=horizon,
        tf=TF_PER_TU * tu if structure == "pid" else None,
        bounds=bounds,
        ms_max=ms_max,
    )


class AHProblem(LoopProblem):
    """One member of an Åström–Hägglund plant family (module docstring)."""

    OPTIONS = AH_OPTIONS
    RANDOMIZED_OPTIONS: Mapping[str, Any] = {}
    family = "ah_batch"

    def __init__(self, **options: Any) -> None:
        Problem.__init__(self, **options)
        opts = self.options
        if opts["family"] is None:
            raise ConfigError("problem ah: option family is required, e.g. family='amigo_p1'")
        fam = ah_batch.family(opts["family"])
        self.member = parse_member(fam, opts["member"])
        if opts["scenario"] is not None:
            opts["structure"], opts["ms_max"] = parse_scenario(opts["scenario"])
        self.spec = member_spec(self.member, opts["structure"], opts["ms_max"])
        self._use_spec()
        self.options["member"] = member_text(self.member)
        self.cost_label = f"load-step IAE, Ms <= {opts['ms_max']:g}"

    @property
    def plant_tf(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(num, den, delay)`` of the member (what the tuning rules take)."""
        return self.member.num, self.member.den, self.member.delay

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        m = self.member
        c = self.spec.controller
        d["member"] = {"label": m.label, "params": m.params, "num": m.num.tolist(),
                       "den": m.den.tolist(), "delay": m.delay}  # fmt: skip
        d["loop"] = {"period_s": c.period, "horizon_s": self.spec.horizon, "tf_s": c.tf}
        return d


def problem_names() -> dict[str, str]:
    """``ah-<family>`` -> family name, for every family (registry names use hyphens)."""
    return {"ah-" + f.replace("_", "-"): f for f in ah_batch.families()}
