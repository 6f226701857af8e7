"""Registration of the pidgym Gymnasium environments (called on ``import pidgym``)."""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = ("DeltaPID-v0", "ExoPID-v0")

_ENTRY_POINTS = {
    "DeltaPID-v0": (
        "pidgym.envs.delta_env:DeltaPIDEnv",
        "pidgym.envs.delta_env:DeltaPIDVectorEnv",
    ),
    "ExoPID-v0": (
        "pidgym.envs.exo_env:ExoPIDEnv",
        "pidgym.envs.exo_env:ExoPIDVectorEnv",
    ),
}


def register_envs() -> None:
    """Register every pidgym environment once (idempotent)."""
    for env_id, (entry, vector_entry) in _ENTRY_POINTS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=entry,
            vector_entry_point=vector_entry,
            # no max_episode_steps: every episode terminates after its one step by itself,
            # and a TimeLimit would also flag that step as truncated
        )
