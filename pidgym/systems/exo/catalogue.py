"""What the exoskeleton adds to pidgym's registries (read through the ``pidgym.systems``
entry point; see :func:`pidgym.registry.catalogue_entries`). Data only: nothing is imported
until a problem, env or command of the exoskeleton is used."""

from __future__ import annotations

_PROBLEM = "pidgym.systems.exo.problem:ExoProblem"

PROBLEMS = (
    {
        "name": "exo",
        "target": _PROBLEM,
        "description": "exoskeleton eq. 33 on the step test, 6 gains, default preset; ExoPID-v0",
    },
    {
        "name": "exo-fitness",
        "target": _PROBLEM,
        "description": "exoskeleton eq. 33 on the step test, 6 gains, default preset",
    },
    {
        "name": "exo-fitness-both",
        "target": _PROBLEM,
        "description": "exoskeleton eq. 33, mean of the step and sinusoid tests, default preset",
        "defaults": {"test": "both"},
    },
    {
        "name": "exo-fitness-paper",
        "target": _PROBLEM,
        "description": "exoskeleton eq. 33 on the step test, the reconstruction's paper preset",
        "defaults": {"preset": "paper"},
    },
)
"""The exoskeleton's registered problems (:data:`pidgym.problems.registry.DECLARATION_KEYS`)."""

ENVS = {"ExoPID-v0": "exo"}
"""One-step gain-tuning env id -> problem."""

SCHEDULE_ENVS = {"ExoSchedule-v0": "exo"}
"""Multi-step gain-scheduling env id -> problem (docs/scheduling.md)."""

SEGMENTERS = {"exo": "pidgym.systems.exo.schedule:ExoSegmenter"}
"""Problem family -> the segmenter that makes it schedulable segment by segment."""

COMMANDS = {"exo": "pidgym.systems.exo.cli"}
"""``pidgym evaluate exo`` / ``pidgym reproduce exo``: the module of the hooks."""
