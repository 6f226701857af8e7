"""Registration of the pidgym Gymnasium environments (called on ``import pidgym``).

Every env id is the generic :class:`~pidgym.envs.gain_env.GainTuningEnv` (and its native
vector twin) over one registered problem, declared by the plant's catalogue
(:func:`pidgym.registry.catalogue_entries`); the env's keyword arguments are that problem's typed
options. Action/observation spaces, rewards and options of each env: docs/envs.md.
"""

from __future__ import annotations

import gymnasium as gym

from pidgym.registry import catalogue_mapping

ENV_PROBLEMS: dict[str, str] = catalogue_mapping("ENVS")
"""Env id -> registered problem name, as the plant catalogues declare them (``ENVS``)."""

SCHEDULE_ENV_PROBLEMS: dict[str, str] = catalogue_mapping("SCHEDULE_ENVS")
"""Multi-step gain-scheduling env id -> registered problem name (``SCHEDULE_ENVS``;
docs/scheduling.md)."""

SEGMENTER_CLASSES: dict[str, str] = catalogue_mapping("SEGMENTERS")
"""Problem family -> its segmenter, ``"module:Class"`` (``SEGMENTERS``): what makes a problem
schedulable segment by segment."""

ENV_IDS = tuple(sorted(ENV_PROBLEMS))
SCHEDULE_ENV_IDS = tuple(sorted(SCHEDULE_ENV_PROBLEMS))

ENTRY_POINT = "pidgym.envs.gain_env:GainTuningEnv"
VECTOR_ENTRY_POINT = "pidgym.envs.gain_env:GainTuningVectorEnv"


def register_env(env_id: str, problem: str) -> None:
    """Register ``env_id`` as the gain-tuning env of the problem ``problem`` (idempotent)."""
    if env_id in gym.registry:
        return
    gym.register(
        id=env_id,
        entry_point=ENTRY_POINT,
        vector_entry_point=VECTOR_ENTRY_POINT,
        kwargs={"problem": problem},
        # no max_episode_steps: every episode terminates after its one step by itself,
        # and a TimeLimit would also flag that step as truncated
    )


def register_schedule_env(env_id: str, problem: str) -> None:
    """Register ``env_id`` as the multi-step scheduling env of ``problem`` (idempotent); the
    problem's family needs a segmenter (:func:`register_segmenter`)."""
    if env_id in gym.registry:
        return
    gym.register(
        id=env_id,
        entry_point="pidgym.envs.schedule_env:ScheduleEnv",
        vector_entry_point="pidgym.envs.schedule_env:ScheduleVectorEnv",
        kwargs={"problem": problem},
        # no max_episode_steps: the last segment terminates the episode
    )


def register_segmenter(family: str, target: str) -> None:
    """Make problems of ``family`` schedulable: ``target`` is ``"module:SegmenterClass"``."""
    SEGMENTER_CLASSES[family] = target


def register_envs() -> None:
    """Register every pidgym environment once (idempotent)."""
    for env_id, problem in ENV_PROBLEMS.items():
        register_env(env_id, problem)
    for env_id, problem in SCHEDULE_ENV_PROBLEMS.items():
        register_schedule_env(env_id, problem)
