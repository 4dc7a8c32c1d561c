"""Observation of ``HRP4Walk``: the robot's state in the support-foot frame, the MPC's
feasibility region, the plan ahead and the residual in force.

"Support frame": origin at the measured support sole (the foot that landed last; the first
support foot in the initial double support), x/y axes rotated by its yaw.

======================== ==== =====================================================
name                     size meaning
======================== ==== =====================================================
com_position             3    CoM [m], support frame (z above the sole)
com_velocity             3    CoM velocity [m/s], support frame
dcm                      2    DCM ``p_c + ṗ_c / η`` [m], support frame
region_lower             2    feasibility region lower bound minus the support sole
                              position [m] (world axes)
region_upper             2    upper bound, same convention
f_offset                 2    ``(f − f̃) / half width`` (inside the region iff in [-1, 1])
next_footsteps           6    next two planned footprints (x, y, yaw) in the support
                              frame (the last footprint repeated near the plan end)
gait_phase               1    fraction of the current step elapsed [0, 1)
double_support           1    1 in a planned double support, else 0
support_foot             1    +1 left, -1 right
contact                  2    measured sole contact (left, right), 0/1
base_roll_pitch          2    base roll and pitch [rad]
base_angular_velocity    3    base angular velocity, base frame [rad/s]
angular_momentum         3    centroidal angular momentum [kg m²/s]
velocity_command         3    (v_x, v_y, ω_z) of the gait [m/s, m/s, rad/s]
time_to_touchdown        1    time to the next planned touch-down [s], capped at 2
residual                 3    the applied residual in action units: shift (support
                              frame) / max_shift_m, advance / max_retiming_s
previous_action          n    the last (clipped) action, 0 after reset
======================== ==== =====================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from gymnasium import spaces

from jis_gym.envs.action import LATERAL_ACTION_INDICES
from jis_gym.gait.footsteps import FootstepPlan, wrap_angle
from jis_gym.mpc.controller import FeasibilityRegion
from jis_gym.robot.model import RobotModel
from jis_gym.sim.simulator import Measurement

__all__ = ["OBSERVATION_LAYOUT", "Observer", "mirror_map", "rot2", "support_of", "yaw_of"]

#: Observation layout before ``previous_action``: (name, size, low, high).
OBSERVATION_LAYOUT: tuple[tuple[str, int, float, float], ...] = (
    ("com_position", 3, -2.0, 2.0),
    ("com_velocity", 3, -5.0, 5.0),
    ("dcm", 2, -3.0, 3.0),
    ("region_lower", 2, -3.0, 3.0),
    ("region_upper", 2, -3.0, 3.0),
    ("f_offset", 2, -10.0, 10.0),
    ("next_footsteps", 6, -2.0, 2.0),
    ("gait_phase", 1, 0.0, 1.0),
    ("double_support", 1, 0.0, 1.0),
    ("support_foot", 1, -1.0, 1.0),
    ("contact", 2, 0.0, 1.0),
    ("base_roll_pitch", 2, -math.pi, math.pi),
    ("base_angular_velocity", 3, -20.0, 20.0),
    ("angular_momentum", 3, -50.0, 50.0),
    ("velocity_command", 3, -1.0, 1.0),
    ("time_to_touchdown", 1, 0.0, 2.0),
    ("residual", 3, -1.0, 1.0),
)


def mirror_map(slices: dict[str, slice]) -> tuple[np.ndarray, np.ndarray]:
    """The observation of the robot mirrored in its sagittal plane, as ``obs[..., perm] *
    sign``: what it observes, with left and right exchanged.

    Lateral components (``y``, roll, yaw, the ``x`` and ``z`` angular velocity and momentum,
    the lateral and turning commands, the residual's and the last action's ``y`` shifts)
    change sign, ``support_foot`` too; the two soles' contacts swap; the region's lateral
    bounds swap and change sign (``lower_y' = −upper_y``). Exact for the region's world
    axes when the support sole's yaw is zero (the straight gaits). Used to augment
    demonstrations (:mod:`jis_gym.training.cloning`), as symmetric locomotion learning does.
    """
    n = max(sl.stop for sl in slices.values())
    perm, sign = np.arange(n), np.ones(n)

    def at(name: str, k: int) -> int:
        return slices[name].start + k

    for name, ks in (("com_position", (1,)), ("com_velocity", (1,)), ("dcm", (1,)),
                     ("f_offset", (1,)), ("next_footsteps", (1, 2, 4, 5)),
                     ("support_foot", (0,)), ("base_roll_pitch", (0,)),
                     ("base_angular_velocity", (0, 2)), ("angular_momentum", (0, 2)),
                     ("velocity_command", (1, 2)), ("residual", (1,))):  # fmt: skip
        for k in ks:
            sign[at(name, k)] = -1.0
    lo, hi = at("region_lower", 1), at("region_upper", 1)
    perm[lo], perm[hi], sign[lo], sign[hi] = hi, lo, -1.0, -1.0
    c0, c1 = at("contact", 0), at("contact", 1)
    perm[c0], perm[c1] = c1, c0
    previous = slices["previous_action"]
    for k in LATERAL_ACTION_INDICES:  # as mirror_action
        if previous.start + k < previous.stop:
            sign[previous.start + k] = -1.0
    return perm, sign


def yaw_of(rotation: np.ndarray) -> float:
    """Yaw of a rotation matrix [rad]."""
    return math.atan2(rotation[1, 0], rotation[0, 0])


def rot2(yaw: float) -> np.ndarray:
    """The planar rotation by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def support_of(plan: FootstepPlan, t: float) -> tuple[int, int]:
    """(footprint index, foot column) of the support foot at ``t``."""
    landed = np.flatnonzero(plan.t_land <= t)
    j = int(landed[-1]) if landed.size else 1
    return j, (0 if plan[j].foot == "left" else 1)


class Observer:
    """Builds the observation vector (module docstring) and its space.

    Args:
        robot: the Pinocchio model (for the centroidal angular momentum).
        action_size: length of the action (the ``previous_action`` entry).
        eta: ``η = √(g / h)`` of the MPC [1/s] (the DCM).
    """

    def __init__(self, robot: RobotModel, action_size: int, eta: float) -> None:
        self.robot = robot
        self._data = robot.model.createData()
        self.eta = eta
        layout = [*OBSERVATION_LAYOUT, ("previous_action", action_size, -1.0, 1.0)]
        self.slices: dict[str, slice] = {}
        lows, highs, start = [], [], 0
        for name, size, lo, hi in layout:
            self.slices[name] = slice(start, start + size)
            lows += [lo] * size
            highs += [hi] * size
            start += size
        self.low = np.array(lows, dtype=np.float32)
        self.high = np.array(highs, dtype=np.float32)
        self.space = spaces.Box(self.low, self.high, dtype=np.float32)
        self._obs = np.zeros(start)

    def __call__(
        self,
        m: Measurement,
        region: FeasibilityRegion | None,
        plan: FootstepPlan,
        command: Sequence[float],
        previous_action: np.ndarray,
        residual: np.ndarray,
    ) -> np.ndarray:
        """The observation, clipped to the space (always finite).

        Args:
            m: the latest measurement; region: the MPC's last region (None before the
                first tick); plan: the plan being executed; command: ``(v_x, v_y, ω_z)``;
            previous_action: the last action; residual: ``(dx, dy, Δ)`` in action units,
                shift in the support frame.
        """
        s, obs = self.slices, self._obs
        obs[:] = 0.0
        t = m.time_s
        _, col = support_of(plan, t)
        origin = m.sole_positions[col]
        yaw = yaw_of(m.sole_rotations[col])
        rot = rot2(yaw)
        com = m.com - origin
        obs[s["com_position"]] = [*(rot.T @ com[:2]), com[2]]
        obs[s["com_velocity"]] = [*(rot.T @ m.com_velocity[:2]), m.com_velocity[2]]
        obs[s["dcm"]] = rot.T @ (com[:2] + m.com_velocity[:2] / self.eta)
        if region is not None:
            obs[s["region_lower"]] = region.lower - origin[:2]
            obs[s["region_upper"]] = region.upper - origin[:2]
            obs[s["f_offset"]] = region.normalised_offset()
        else:  # before the first tick: f at the region centre, region of zero size
            obs[s["region_lower"]] = com[:2]
            obs[s["region_upper"]] = com[:2]
        pending = list(plan.upcoming_indices(t, 2))
        while len(pending) < 2:
            pending.append(len(plan) - 1)
        nxt = []
        for k in pending:
            p = plan.positions[k, :2] - origin[:2]
            nxt += [*(rot.T @ p), float(wrap_angle(plan.yaws[k] - yaw))]
        obs[s["next_footsteps"]] = nxt
        obs[s["gait_phase"]] = plan.gait_phase(t)
        obs[s["double_support"]] = float(plan.is_double_support(t))
        obs[s["support_foot"]] = 1.0 if col == 0 else -1.0
        obs[s["contact"]] = m.contact.astype(float)
        w, x, y, z = m.qpos[3:7]
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        obs[s["base_roll_pitch"]] = [roll, pitch]
        obs[s["base_angular_velocity"]] = m.v[3:6]
        obs[s["angular_momentum"]] = self._angular_momentum(m)
        obs[s["velocity_command"]] = command
        upcoming = plan.upcoming_indices(t, 1)
        obs[s["time_to_touchdown"]] = float(plan.t_land[upcoming[0]]) - t if upcoming else 0.0
        obs[s["residual"]] = residual
        obs[s["previous_action"]] = previous_action
        out = np.nan_to_num(obs, nan=0.0, posinf=1e6, neginf=-1e6)
        return np.clip(out.astype(np.float32), self.low, self.high)

    def _angular_momentum(self, m: Measurement) -> np.ndarray:
        if not (np.all(np.isfinite(m.q)) and np.all(np.isfinite(m.v))):
            return np.zeros(3)
        h = pin.computeCentroidalMomentum(self.robot.model, self._data, m.q, m.v)
        return np.array(h.angular)
