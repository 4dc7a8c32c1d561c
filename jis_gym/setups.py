"""Closed-loop setups: how the controller's commands reach the simulated HRP-4, and which
state the MPC predicts from.

A setup is a named pair of a simulated world (:class:`~jis_gym.sim.world.WorldConfig`) and
the JIS-MPC settings that close the loop through it (:class:`~jis_gym.mpc.config.MPCConfig`).
Everything that closes a loop reads it: :class:`~jis_gym.evaluation.scenario.ScenarioConfig`
(``setup=``), ``jis-eval ... --setup`` and the environment's ``setup=``.

``"paper"`` (:data:`DEFAULT_SETUP`)
    The paper's simulation, as its reference implementation runs it in DART: joints that
    realise the commanded accelerations exactly (``WorldConfig.actuation="acceleration"``),
    physics at 5 ms, and :class:`MPCConfig`'s own defaults: the MPC started every tick from
    the measured state (CoM through the Kalman filter), (17) on the support foot only in
    double support, (17) sampled as written, the touch-down rows and the re-landing of a
    tilted sole. In this setup every row of the paper's gait table reproduces
    (docs/deviations.md explains each setting and what it was measured against).

``"servo"``
    The position-controlled variant: the real HRP-4's position servos (kp 1e4, kv 300)
    tracking the integrated MPC accelerations, 1-ms physics, and the MPC predicting from its
    own integrated state (``feedback="internal"``), since closing the paper's loop through
    the servos' lag falls in the second step; CoM disturbances are left to the servos. It
    walks the standard gait, not the long-step and short-step gaits (docs/deviations.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, get_args

from jis_gym.mpc.config import MPCConfig
from jis_gym.sim.world import WorldConfig

__all__ = ["DEFAULT_SETUP", "LOOP_SETUPS", "SETUP_NAMES", "LoopSetup", "SetupName", "loop_setup"]

#: The name of a setup.
SetupName = Literal["paper", "servo"]
SETUP_NAMES: tuple[SetupName, ...] = get_args(SetupName)
#: The setup every entry point uses unless told otherwise: the one the paper's table
#: reproduces in.
DEFAULT_SETUP: SetupName = "paper"


@dataclass(frozen=True, kw_only=True)
class LoopSetup:
    """One way of closing the loop.

    Attributes:
        world: the simulated world (actuation, physics step, floor).
        mpc: the JIS-MPC settings of the loop (feedback, contact handling).
        summary: one line for logs and reports.
    """

    world: WorldConfig
    mpc: MPCConfig
    summary: str

    def mpc_config(self, **fields: Any) -> MPCConfig:
        """This setup's :class:`MPCConfig` with ``fields`` changed (validated again)."""
        return dataclasses.replace(self.mpc, **fields) if fields else self.mpc


LOOP_SETUPS: dict[SetupName, LoopSetup] = {
    "paper": LoopSetup(
        world=WorldConfig(actuation="acceleration", physics_dt_s=0.005),
        mpc=MPCConfig(),
        summary="acceleration-actuated joints (as the paper's DART), 5-ms physics, "
        "MPC from the measured state",
    ),
    "servo": LoopSetup(
        world=WorldConfig(),
        mpc=MPCConfig(
            feedback="internal", double_support_contact="both", touchdown_constraint=False,
            contact_sampling="interval", relanding_tilt_rad=0.0,
        ),  # fmt: skip
        summary="position servos, 1-ms physics, MPC from its own state",
    ),
}


def loop_setup(name: str) -> LoopSetup:
    """The setup called ``name`` (``ValueError`` lists the valid names)."""
    try:
        return LOOP_SETUPS[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(k) for k in LOOP_SETUPS)
        raise ValueError(f"setup: unknown loop setup {name!r}; valid names: {valid}") from None
