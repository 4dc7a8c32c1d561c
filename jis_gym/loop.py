"""The closed loop: one controller tick, one simulator tick, and the end of a walk.

Both the Gymnasium environment (:class:`jis_gym.envs.HRP4WalkEnv`) and the evaluation
(:func:`jis_gym.evaluation.scenario.run_scenario`) close the loop through
:class:`ClosedLoop`, with the same controllers (:mod:`jis_gym.evaluation.controllers`)
and the same fall checks (:func:`fall_reason`), so a policy walks the same trajectory in
both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from jis_gym.sim.simulator import SimulationDiverged

if TYPE_CHECKING:
    from jis_gym.evaluation.controllers import Controller, ControllerOutput
    from jis_gym.sim.simulator import Measurement, Simulator

__all__ = ["FALL_COM_HEIGHT_M", "FALL_TILT_DEG", "ClosedLoop", "Tick", "fall_reason"]

#: A walk has fallen when the CoM is below this height [m] ...
FALL_COM_HEIGHT_M = 0.5
#: ... or the torso is tilted more than this from the vertical [deg] ...
FALL_TILT_DEG = 45.0
# ... or a robot geom other than the soles touches the floor (Measurement.other_contact).


def fall_reason(
    m: Measurement, torso_tilt_rad: float, max_tilt_deg: float = FALL_TILT_DEG
) -> str | None:
    """Why the robot counts as fallen at ``m`` (``None``: it has not); ``max_tilt_deg``
    replaces :data:`FALL_TILT_DEG` (180: no tilt criterion)."""
    if m.com[2] < FALL_COM_HEIGHT_M:
        return f"CoM height {m.com[2]:.3f} m < {FALL_COM_HEIGHT_M} m"
    if torso_tilt_rad > math.radians(max_tilt_deg):
        return f"torso tilt {math.degrees(torso_tilt_rad):.1f} deg > {max_tilt_deg:g} deg"
    if m.other_contact:
        return "a robot geom other than the soles touches the floor"
    return None


@dataclass(frozen=True)
class Tick:
    """One tick of the loop.

    Attributes:
        measurement: after the simulator tick (the one before it if the tick ended the walk
            with ``"diverged"``).
        output: what the controller commanded.
        end: ``None``, ``"fall"`` or ``"diverged"`` (the simulation or the state went
            non-finite, or the controller's command did).
        detail: what ended it, in words.
        torso_tilt_rad: the torso's tilt from the vertical after the tick [rad].
    """

    measurement: Measurement
    output: ControllerOutput
    end: str | None = None
    detail: str = ""
    torso_tilt_rad: float = 0.0


class ClosedLoop:
    """A controller and a simulator ticked together from a measurement.

    Args:
        sim: the simulator, reset (its pushes set).
        controller: reset on ``measurement`` and the plan.
        measurement: the state the first tick starts from.
        fall_tilt_deg: the torso tilt past which the walk has fallen [deg] (:func:`fall_reason`).
    """

    def __init__(
        self, sim: Simulator, controller: Controller, measurement: Measurement,
        fall_tilt_deg: float = FALL_TILT_DEG,
    ) -> None:  # fmt: skip
        from jis_gym.robot import description as desc

        self.sim, self.controller, self.measurement = sim, controller, measurement
        self.fall_tilt_deg = fall_tilt_deg
        self._torso = sim.model.body(desc.TORSO_FRAME).id

    def torso_tilt(self) -> float:
        """The torso's tilt from the vertical now [rad]."""
        return math.acos(max(-1.0, min(1.0, float(self.sim.data.xmat[self._torso][8]))))

    def tick(self) -> Tick:
        """One controller tick from the latest measurement, then one simulator tick."""
        m = self.measurement
        out = self.controller.step(m)
        try:
            m = self.sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
        except SimulationDiverged as exc:
            return Tick(self.measurement, out, "diverged", str(exc))
        except ValueError as exc:  # a non-finite command
            return Tick(self.measurement, out, "diverged", f"controller output: {exc}")
        self.measurement = m
        if not (np.all(np.isfinite(m.qpos)) and np.all(np.isfinite(m.qvel))
                and np.all(np.isfinite(m.com))):  # fmt: skip
            return Tick(m, out, "diverged", "non-finite state")
        tilt = self.torso_tilt()
        reason = fall_reason(m, tilt, self.fall_tilt_deg)
        return Tick(m, out, None if reason is None else "fall", reason or "", tilt)
