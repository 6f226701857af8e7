"""What user loops and the Åström–Hägglund batch add to pidgym's registries (read through the
``pidgym.systems`` entry point; see :func:`pidgym.registry.catalogue_entries`). Nothing is
imported until a problem is built, except the batch's family table for the ``ah-*`` names."""

from __future__ import annotations

from typing import Any


def PROBLEMS() -> list[dict[str, Any]]:  # noqa: N802 - the catalogue attribute's name
    """The user-loop problem, one ``ah-<family>`` problem per family of the batch
    (:mod:`pidgym.systems.loop.ah_batch`, docs/benchmark_batch.md) and the FOPTD rule problem."""
    from pidgym.systems.loop import ah_batch

    out: list[dict[str, Any]] = [
        {
            "name": "loop",
            "target": "pidgym.systems.loop.problem:LoopProblem",
            "description": "a user loop (option spec = a loop TOML file); default 1/(s+1)^4, PI, "
            "Ms <= 1.4",
        }
    ]
    for fam in ah_batch.families():
        f = ah_batch.family(fam)
        out.append(
            {
                "name": "ah-" + fam.replace("_", "-"),
                "target": "pidgym.systems.loop.ah:AHProblem",
                "description": f"Åström-Hägglund batch {f.formula}: load IAE, Ms <= 1.4 "
                "(ms_max=2.0), PI (structure=pid)",
                "defaults": {"family": fam},
            }
        )
    out.append(
        {
            "name": "foptd-rule",
            "target": "pidgym.systems.loop.foptd_rule:FOPTDRuleProblem",
            "description": "learned PI rule: normalised gains for random FOPTD plants, load IAE, "
            "Ms <= 1.4",
        }
    )
    return out


SPEC_PROBLEM = "loop"
"""The problem a loop spec file (``*.toml``) builds, with ``spec`` set to the file."""

ENVS = {"LoopPID-v0": "loop"}
"""One-step gain-tuning env id -> problem."""
