"""Gymnasium environments of jis-gym (registered by ``import jis_gym``)."""

from jis_gym.envs.hrp4_walk_v0 import (
    DEFAULT_MAX_EPISODE_STEPS,
    GAIT_OPTIONS,
    MODES,
    HRP4WalkEnv,
    PushDistribution,
    RewardWeights,
    StepTimings,
)

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "GAIT_OPTIONS",
    "MODES",
    "HRP4WalkEnv",
    "PushDistribution",
    "RewardWeights",
    "StepTimings",
]
