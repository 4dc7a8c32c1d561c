"""Gymnasium environments of jis-gym (registered by ``import jis_gym``)."""

from jis_gym.envs.action import ActionConfig, FootstepResidual
from jis_gym.envs.hrp4_walk import (
    DEFAULT_MAX_EPISODE_STEPS,
    GAIT_OPTIONS,
    MODES,
    HRP4WalkEnv,
    PushDistribution,
    RewardWeights,
    StepTimings,
)

__all__ = [
    "ActionConfig",
    "FootstepResidual",
    "DEFAULT_MAX_EPISODE_STEPS",
    "GAIT_OPTIONS",
    "MODES",
    "HRP4WalkEnv",
    "PushDistribution",
    "RewardWeights",
    "StepTimings",
]
