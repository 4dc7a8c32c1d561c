"""Closed-loop setups: how the controller's commands reach the simulated HRP-4, and which
state the MPC predicts from.

Two setups, chosen by name wherever a loop is closed (``ScenarioConfig.setup``,
``jis-eval ... --setup``, the environment's ``setup=``):

``"servo"`` (default)
    The real HRP-4's actuation: position servos (kp 1e4, kv 300) tracking the integrated
    MPC accelerations, 1-ms physics. The MPC predicts from its own integrated state
    (``MPCConfig.feedback="internal"``), because closing the paper's loop through the
    servos' lag falls in the second step (README, Deviations 1). CoM disturbances are left to
    the servos.

``"paper"``
    The paper's simulation, as its reference implementation runs it in DART: joints that
    realise the commanded accelerations exactly (``WorldConfig.actuation="acceleration"``),
    the MPC started every tick from the full measured state (``feedback="measured"``, CoM
    through the Kalman filter), and, in double support, the contact constraint (17) on the
    support foot only (``double_support_contact="support"``), and the contact condition (2) in
    position form where a support phase begins (``touchdown_constraint=True``: the new
    support sole on its footprint, flat, at its first contact sample). Physics at 5 ms: DART
    steps at 10 ms there; with 1-2 ms steps MuJoCo resolves the touch-down impacts of the
    rigid, acceleration-locked legs into a rocking between the feet that the MPC, which has
    no contact-force model, cannot follow (README, Deviations 1). Without the touch-down rows
    the short-step gait's swing sole, which reaches the floor 0.13-0.20 s after its planned
    touch-down, starts its single support still 1-2 mm up and rolled by 0.9°, and (17) then
    holds it on its edge for the whole single support (README, Deviations 1). The contact
    constraint (17) is sampled as written (``contact_sampling="sample"``), and a held sole
    that the measured ZMP has rolled or pitched onto an edge by more than 0.007 rad is landed
    again (``relanding_tilt_rad``): (17) alone keeps it on that edge, where the ZMP cannot
    leave it. Together they made the long-step gait walk 5 of its 6 steps (5.65 s) instead of
    falling in the first (2.70 s), with plans that stopped from full speed (with the half
    stop step, ``GaitConfig.stop_step_fraction``, the 6-step plan walks); with ``"sample"``
    alone the standard gait falls at 3.3 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from jis_gym.mpc.config import MPCConfig
from jis_gym.sim.world import WorldConfig

__all__ = ["LOOP_SETUPS", "LoopSetup", "loop_setup"]


@dataclass(frozen=True, kw_only=True)
class LoopSetup:
    """One way of closing the loop.

    Attributes:
        world: the simulated world (actuation, physics step).
        feedback: ``MPCConfig.feedback``, the state each prediction starts from.
        double_support_contact: ``MPCConfig.double_support_contact``.
        touchdown_constraint: ``MPCConfig.touchdown_constraint``.
        contact_sampling: ``MPCConfig.contact_sampling``.
        relanding_tilt_rad: ``MPCConfig.relanding_tilt_rad``.
        zmp_height: ``MPCConfig.zmp_height``.
        summary: one line for logs and reports.
    """

    world: WorldConfig
    feedback: str
    double_support_contact: str
    summary: str
    touchdown_constraint: bool = False
    contact_sampling: str = "interval"
    relanding_tilt_rad: float = 0.0
    zmp_height: str = "constant"

    def mpc_config(self, **fields: Any) -> MPCConfig:
        """An :class:`MPCConfig` with this setup's loop settings; ``fields`` override them."""
        loop = {
            "feedback": self.feedback, "double_support_contact": self.double_support_contact,
            "touchdown_constraint": self.touchdown_constraint,
            "contact_sampling": self.contact_sampling,
            "relanding_tilt_rad": self.relanding_tilt_rad, "zmp_height": self.zmp_height,
        }  # fmt: skip
        return MPCConfig(**(loop | fields))


LOOP_SETUPS: dict[str, LoopSetup] = {
    "servo": LoopSetup(
        world=WorldConfig(),
        feedback="internal",
        double_support_contact="both",
        summary="position servos, 1-ms physics, MPC from its own state",
    ),
    "paper": LoopSetup(
        world=WorldConfig(actuation="acceleration", physics_dt_s=0.005),
        feedback="measured",
        double_support_contact="support",
        touchdown_constraint=True,
        contact_sampling="sample",
        relanding_tilt_rad=0.007,
        summary="acceleration-actuated joints (as the paper's DART), 5-ms physics, "
        "MPC from the measured state",
    ),
}


def loop_setup(name: str) -> LoopSetup:
    """The setup called ``name`` (``ValueError`` lists the valid names)."""
    try:
        return LOOP_SETUPS[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(k) for k in LOOP_SETUPS)
        raise ValueError(f"setup: unknown loop setup {name!r}; valid names: {valid}") from None
