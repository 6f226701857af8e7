"""Delta-robot scenarios: the data that defines one closed-loop tracking episode.

A scenario is plain frozen data (no behaviour): which plant parameters the simulated robot
has, which model parameters the computed-torque controller believes in, the measurement
noise, the torque disturbances, the trajectory and the numerical settings. The paper's three
cases are named presets:

``nominal``
    Plant and controller model both Table I; no noise, no disturbance (paper Table IV).
``robust``
    Plant with the Table V masses, controller model with Table I; uniform measurement noise
    of +-0.1 deg per joint and per control sample; torque disturbances 0.5 sin(10 t),
    0.5 sin(15 t), 0.5 sin(20 t) N·m on joints 1-3 for 4 <= t <= 8 s (paper Table VI).
``payload``
    Table I plant with a payload ``m4`` (default 0.3 kg, the paper's experiment of
    Table VII); the controller's model keeps Table I (m4 = 0.1 kg).

Decisions where the paper is silent (docs/delta.md), each a field:

* control period ``ts = 1 ms`` with the torque held between samples (zero-order hold);
* disturbance in absolute time (``sin(w t)``, a step at onset); ``disturbance_phase="shifted"``
  uses ``sin(w (t - t_on))`` instead;
* noise enters the measured angle that feeds both the PID and the CTC model terms; the
  velocity in ``C(θ, θ̇)θ̇`` is the true plant velocity (a simulation shortcut, docs/delta.md);
* RK4 sub-steps inside the control period (``substeps``): the default is the one chosen by
  the step-size study (docs/performance.md), within 1 % RMS of a 0.05 ms reference;
* a run *diverges* when any joint's tracking error exceeds ``divergence_threshold_rad`` or
  the state stops being finite; it is stopped at once and given a finite penalty cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from pidgym.errors import ConfigError
from pidgym.registry import Registry
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.robot import DeltaParams

DISTURBANCE_OMEGA = (10.0, 15.0, 20.0)
"""Disturbance frequencies of joints 1-3 in rad/s (paper §4.2)."""


@dataclass(frozen=True)
class DeltaScenario:
    """One Delta tracking episode (see the module docstring for the presets).

    Attributes
    ----------
    name : str
        Preset name or a user label.
    plant : DeltaParams
        Parameters of the simulated robot.
    model : DeltaParams
        Parameters the computed-torque controller uses (eq. 18's estimates).
    noise_deg : float
        Half-width of the uniform measurement noise on every joint angle, degrees.
    disturbance_amplitude : tuple of 3 floats
        Amplitude of the sinusoidal torque disturbance per joint, N·m.
    disturbance_omega : tuple of 3 floats
        Disturbance angular frequency per joint, rad/s.
    disturbance_window : (float, float)
        Disturbance active for ``t_on <= t <= t_off``, seconds.
    disturbance_phase : {"absolute", "shifted"}
        ``sin(w t)`` (default) or ``sin(w (t - t_on))``.
    waypoints : Waypoints or None
        Cartesian waypoints; ``None`` means the paper's Table III.
    feedforward : bool
        Include the desired acceleration θ̈d in the CTC input (eq. 21). On by default.
    ts : float
        Control period, s.
    substeps : int
        RK4 sub-steps per control period.
    delay_steps : int
        Computation delay of the torque, in control periods (0 or 1).
    divergence_threshold_rad : float
        Joint tracking error beyond which a run counts as diverged, rad.
    pid_method : str
        Discretisation of the PID at ``ts`` (see :func:`pidgym.controllers.pid.discretize`).
        Default ``"tustin"``: at 1 ms it keeps the lead network's crossover (76.60 rad/s,
        sampled-loop PM 52.8°, i.e. only the hold's half-sample delay), whereas ``"zoh"``
        moves the crossover to 83.4 rad/s; the tracking RMS differ by < 7 %.
    """

    name: str
    plant: DeltaParams
    model: DeltaParams
    noise_deg: float = 0.0
    disturbance_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance_omega: tuple[float, float, float] = DISTURBANCE_OMEGA
    disturbance_window: tuple[float, float] = (4.0, 8.0)
    disturbance_phase: Literal["absolute", "shifted"] = "absolute"
    waypoints: Waypoints | None = field(default=None, compare=False)
    feedforward: bool = True
    ts: float = 1e-3
    substeps: int = 1
    delay_steps: int = 0
    divergence_threshold_rad: float = 0.5
    pid_method: str = "tustin"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.noise_deg) and self.noise_deg >= 0):
            raise ConfigError(f"noise_deg must be finite and >= 0, got {self.noise_deg}")
        amp = np.asarray(self.disturbance_amplitude, dtype=float)
        om = np.asarray(self.disturbance_omega, dtype=float)
        if (
            amp.shape != (3,)
            or om.shape != (3,)
            or not np.all(np.isfinite(amp))
            or not np.all(np.isfinite(om))
        ):
            raise ConfigError(
                "disturbance_amplitude and disturbance_omega need 3 finite values each"
            )
        t_on, t_off = (float(v) for v in self.disturbance_window)
        if not t_on <= t_off:
            raise ConfigError(
                f"disturbance_window must have t_on <= t_off, got {self.disturbance_window}"
            )
        if self.disturbance_phase not in ("absolute", "shifted"):
            raise ConfigError(
                f"disturbance_phase must be 'absolute' or 'shifted', got {self.disturbance_phase!r}"
            )
        if not (np.isfinite(self.ts) and self.ts > 0):
            raise ConfigError(f"ts must be a positive period in seconds, got {self.ts}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ConfigError(f"substeps must be a positive integer, got {self.substeps}")
        if self.delay_steps not in (0, 1):
            raise ConfigError(f"delay_steps must be 0 or 1, got {self.delay_steps}")
        if not self.divergence_threshold_rad > 0:
            raise ConfigError("divergence_threshold_rad must be positive")

    @property
    def path(self) -> Waypoints:
        """The waypoints actually used (Table III when ``waypoints`` is None)."""
        return self.waypoints if self.waypoints is not None else Waypoints.table_iii()

    def with_payload(self, m4: float) -> DeltaScenario:
        """The same scenario with the plant's payload set to ``m4`` kg (model unchanged)."""
        return replace(self, plant=self.plant.with_payload(m4), name=f"{self.name}+payload{m4:g}")

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "name": self.name,
            "plant_masses_kg": {k: getattr(self.plant, k) for k in ("m1", "m1j", "m2", "m3", "m4")},
            "model_masses_kg": {k: getattr(self.model, k) for k in ("m1", "m1j", "m2", "m3", "m4")},
            "torque_limit_nm": self.plant.torque_limit,
            "noise_deg": self.noise_deg,
            "disturbance_amplitude_nm": list(self.disturbance_amplitude),
            "disturbance_omega_rad_s": list(self.disturbance_omega),
            "disturbance_window_s": list(self.disturbance_window),
            "disturbance_phase": self.disturbance_phase,
            "waypoints": "table_iii" if self.waypoints is None else "custom",
            "feedforward": self.feedforward,
            "ts_s": self.ts,
            "substeps": self.substeps,
            "delay_steps": self.delay_steps,
            "pid_method": self.pid_method,
        }


def nominal() -> DeltaScenario:
    """Paper Table IV: exact model, no noise, no disturbance."""
    p = DeltaParams.table_i()
    return DeltaScenario(name="nominal", plant=p, model=p)


def robust() -> DeltaScenario:
    """Paper Table VI: Table V plant, Table I model, ±0.1° noise, sinusoidal torque disturbances."""
    return DeltaScenario(
        name="robust",
        plant=DeltaParams.table_v(),
        model=DeltaParams.table_i(),
        noise_deg=0.1,
        disturbance_amplitude=(0.5, 0.5, 0.5),
    )


def payload(m4: float = 0.3) -> DeltaScenario:
    """Table I robot carrying ``m4`` kg (the controller's model keeps Table I's 0.1 kg)."""
    p = DeltaParams.table_i()
    return DeltaScenario(name="payload", plant=p.with_payload(m4), model=p)


SCENARIOS: Registry[Callable[[], DeltaScenario]] = Registry("Delta scenario")
"""Named scenario presets (factories); register more with ``SCENARIOS.add(name, factory)``."""
SCENARIOS.add("nominal", nominal)
SCENARIOS.add("robust", robust)
SCENARIOS.add("payload", payload)


def make_scenario(name: str, **overrides: Any) -> DeltaScenario:
    """Build a named preset, then apply field overrides (``payload=KG`` sets the plant's m4).

    Raises
    ------
    ConfigError
        For an unknown preset or field (the message lists the valid ones).
    """
    scenario = SCENARIOS.get(name)()
    m4 = overrides.pop("payload", None)
    valid = set(DeltaScenario.__dataclass_fields__) - {"name"}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ConfigError(f"unknown scenario field(s) {unknown}; valid fields: {sorted(valid)}")
    if overrides:
        scenario = replace(scenario, **overrides)
    if m4 is not None:
        scenario = replace(scenario, plant=scenario.plant.with_payload(float(m4)))
    return scenario


# ----------------------------------------------------------------------- pick and place
@dataclass(frozen=True)
class PickPlace:
    """A pick-and-place payload sequence along a path's moves (gain-scheduling episodes).

    Move ``s`` goes from waypoint ``s`` to ``s + 1``. A pick ``(w_pick, w_place, kg)`` attaches
    ``kg`` to the platform at waypoint ``w_pick`` and releases it at ``w_place > w_pick``, so
    the plant's payload ``m4`` is raised by ``kg`` during moves ``w_pick <= s < w_place``; the
    controller's model keeps its own ``m4``. Picks do not overlap.

    Attributes
    ----------
    picks : tuple of (int, int, float)
        ``(pick waypoint, place waypoint, mass kg)`` in order.
    known : bool
        Whether the scheduling env shows the carried mass to the agent.
    """

    picks: tuple[tuple[int, int, float], ...] = ()
    known: bool = True

    def __post_init__(self) -> None:
        last = -1
        for p in self.picks:
            if len(p) != 3:
                raise ConfigError(f"a pick is (pick waypoint, place waypoint, kg), got {p!r}")
            w0, w1, kg = int(p[0]), int(p[1]), float(p[2])
            if not (last <= w0 < w1) or not (np.isfinite(kg) and kg >= 0):
                raise ConfigError(
                    f"picks must be ordered, non-overlapping (pick < place) with mass >= 0 kg; "
                    f"got {self.picks!r}"
                )
            last = w1

    def carried(self, n_moves: int) -> np.ndarray:
        """Carried mass per move ``(n_moves,)``, kg."""
        out = np.zeros(int(n_moves))
        for w0, w1, kg in self.picks:
            if w1 > n_moves:
                raise ConfigError(f"place waypoint {w1} beyond the path's {n_moves} moves")
            out[int(w0) : int(w1)] += float(kg)
        return out


def draw_pick_place(
    rng: np.random.Generator,
    n_moves: int,
    mass_kg: tuple[float, float] = (0.1, 0.6),
    max_picks: int = 4,
    known: bool = True,
) -> PickPlace:
    """A random :class:`PickPlace` over ``n_moves`` moves: 1..``max_picks`` picks at distinct
    random waypoints (pick before place), masses uniform in ``mass_kg`` (kg)."""
    n_wp = int(n_moves) + 1
    k = int(rng.integers(1, max(1, min(int(max_picks), n_wp // 2)) + 1))
    w = np.sort(rng.choice(n_wp, size=2 * k, replace=False))
    kg = rng.uniform(mass_kg[0], mass_kg[1], size=k)
    picks = tuple((int(w[2 * i]), int(w[2 * i + 1]), float(kg[i])) for i in range(k))
    return PickPlace(picks=picks, known=known)
