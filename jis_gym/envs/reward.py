"""Reward terms of ``HRP4Walk``: feasibility of the MPC, survival, tracking, action size.

With ``n = (f − f̃) / half width`` the normalised offset of ``f`` in the feasibility region
(eq. 18) and ``dt`` the control period, each simulated tick adds ``−w · dt · cost`` of the
feasibility, outside and tracking terms and ``+w · dt`` of the alive bonus; the action
terms are added once per decision. Every per-tick cost is capped at 10 so that the reward
stays finite whatever the state.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "REWARD_TERMS",
    "RewardWeights",
    "action_cost",
    "action_rate_cost",
    "feasibility_cost",
    "outside_cost",
    "tracking_cost",
]

#: The terms, in the order they are summed (``info["reward_<term>"]``).
REWARD_TERMS: tuple[str, ...] = (
    "feasibility", "outside", "alive", "tracking", "action", "action_rate",
)  # fmt: skip

#: Cap of the per-tick normalised feasibility quantities in the reward (keeps it finite).
_REWARD_CAP = 10.0


@dataclass(frozen=True, kw_only=True)
class RewardWeights:
    """Weights of the reward terms (all ``>= 0``; see the env docstring, *Rewards*).

    Attributes:
        feasibility: on ``‖(f − f̃) / half width‖₂`` per simulated second.
        outside: on how far ``f`` is outside the region, ``Σ max(|n_i| − 1, 0)``, per second.
        alive: bonus per simulated second survived.
        tracking: on ``‖ṗ_c,xy − v_ref‖²`` [(m/s)²] per second.
        action: on the mean squared action, per decision.
        action_rate: on the mean squared action change, per decision.
    """

    feasibility: float = 1.0
    outside: float = 10.0
    alive: float = 10.0
    tracking: float = 1.0
    action: float = 0.1
    action_rate: float = 0.1

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"reward weight {f.name} must be finite and >= 0, got {value!r}")


def feasibility_cost(offset: np.ndarray) -> float:
    """``‖n‖₂`` of the normalised offset ``n = (f − f̃) / half width``, capped."""
    return min(float(np.linalg.norm(offset)), _REWARD_CAP)


def outside_cost(offset: np.ndarray) -> float:
    """How far ``f`` is outside the region in half widths, ``Σ max(|n_i| − 1, 0)``, capped."""
    return min(float(np.maximum(np.abs(offset) - 1.0, 0.0).sum()), _REWARD_CAP)


def tracking_cost(velocity_xy: np.ndarray, reference_xy: np.ndarray) -> float:
    """Squared CoM velocity error [(m/s)²], capped."""
    return min(float(np.sum((velocity_xy - reference_xy) ** 2)), _REWARD_CAP)


def action_cost(action: np.ndarray) -> float:
    """Mean squared action."""
    return float(np.mean(np.square(action))) if action.size else 0.0


def action_rate_cost(action: np.ndarray, previous: np.ndarray) -> float:
    """Mean squared change of the action since the previous decision."""
    return float(np.mean(np.square(action - previous))) if action.size else 0.0
