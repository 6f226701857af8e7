"""What the Delta robot adds to pidgym's registries (read through the ``pidgym.systems``
entry point; see :func:`pidgym.registry.catalogue_entries`). Data only: nothing is imported
until a problem, env or command of the Delta is used."""

from __future__ import annotations

_PROBLEM = "pidgym.systems.delta.problem:DeltaProblem"

PROBLEMS = (
    {
        "name": "delta",
        "target": _PROBLEM,
        "description": "Delta robot: min simulated tracking cost (robust scenario); DeltaPID-v0",
    },
    {
        "name": "delta-tracking",
        "target": _PROBLEM,
        "description": "Delta: min simulated tracking cost (robust scenario), frequency specs "
        "optional",
    },
    {
        "name": "delta-monje",
        "target": _PROBLEM,
        "description": "Delta paper eq. 29: min flat-phase J over (Kp, Ti, Td), Tf eq. 23, "
        "Monje specs",
        "defaults": {"objective": "flat_phase_j", "constraints": "resample"},
    },
    {
        "name": "delta-fopid",
        "target": _PROBLEM,
        "description": "Delta: tracking cost with a FOPID (kp, ki, lam, kd, mu; Tf 0.0041 s)",
        "defaults": {"controller": "fopid"},
    },
    {
        "name": "delta-adrc",
        "target": _PROBLEM,
        "description": "Delta: tracking cost with linear ADRC (b0, omega_c, omega_o) on the CTC "
        "loop",
        "defaults": {"controller": "adrc"},
    },
    {
        "name": "delta-monje-fopid",
        "target": _PROBLEM,
        "description": "Monje's problem for the FOPID (five parameters, Monje et al. 2008)",
        "defaults": {"objective": "flat_phase_j", "constraints": "resample", "controller": "fopid"},
    },
)
"""The Delta's registered problems (:data:`pidgym.problems.registry.DECLARATION_KEYS`)."""

ENVS = {"DeltaPID-v0": "delta"}
"""One-step gain-tuning env id -> problem."""

SCHEDULE_ENVS = {"DeltaSchedule-v0": "delta"}
"""Multi-step gain-scheduling env id -> problem (docs/scheduling.md)."""

SEGMENTERS = {"delta": "pidgym.systems.delta.schedule:DeltaSegmenter"}
"""Problem family -> the segmenter that makes it schedulable segment by segment."""

COMMANDS = {"delta": "pidgym.systems.delta.cli"}
"""``pidgym evaluate delta`` / ``pidgym reproduce delta``: the module of the hooks."""
