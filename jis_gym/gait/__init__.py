"""Gait references of JIS-MPC: footstep plans, swing-foot, torso and ZMP references.

All time queries are pure numpy functions vectorised over arrays of times [s]:

* :mod:`jis_gym.gait.config`: :class:`GaitConfig` and the paper's gait presets;
* :mod:`jis_gym.gait.footsteps`: :class:`FootstepPlan` and :func:`plan_from_velocity`;
* :mod:`jis_gym.gait.swing`: swing-foot and torso-yaw references (Section VII);
* :mod:`jis_gym.gait.zmp`: moving ZMP box (Section IV-A) and anticipative tail (eq. 14-15).
"""

from jis_gym.gait.config import GAIT_PRESETS, Foot, GaitConfig, gait_preset, other_foot
from jis_gym.gait.footsteps import (
    FOOT_ORDER,
    Footstep,
    FootstepPlan,
    PhaseTable,
    plan_from_velocity,
    wrap_angle,
)
from jis_gym.gait.swing import FootTrajectory, feet_reference, foot_reference, torso_yaw_reference
from jis_gym.gait.zmp import (
    ZmpBounds,
    ZmpPreview,
    ZmpPreviewSample,
    anticipative_tail,
    anticipative_tails,
    tail_weights,
    zmp_bounds,
    zmp_reference,
)

__all__ = [
    "FOOT_ORDER",
    "GAIT_PRESETS",
    "Foot",
    "FootTrajectory",
    "Footstep",
    "FootstepPlan",
    "GaitConfig",
    "PhaseTable",
    "ZmpBounds",
    "ZmpPreview",
    "ZmpPreviewSample",
    "anticipative_tail",
    "anticipative_tails",
    "feet_reference",
    "foot_reference",
    "gait_preset",
    "other_foot",
    "plan_from_velocity",
    "tail_weights",
    "torso_yaw_reference",
    "wrap_angle",
    "zmp_bounds",
    "zmp_reference",
]
