"""Whole-body kinematic tracking: task references in, generalized accelerations out.

At each tick one small QP over ``ν̇`` (26 variables) is solved on the Pinocchio model::

    minimise   Σ_t w_t ‖J_t ν̇ + J̇_t ν − a*_t‖² + w_q ‖S_r q̈ − a*_q‖² + ε ‖ν̇‖²
    subject to J_s ν̇ + J̇_s ν = −K_c J_s ν                 (every foot in contact, 6 rows)
               q_min ≤ q + h q̇ + ½ h² q̈ ≤ q_max             (joint limits at the next tick)

with the task accelerations ``a*_t = a_ref + K_d (v_ref − v) + K_p (p_ref − p)`` for the CoM
(3-D; the height reference is the constant ``z_c``), the swing foot (position and
orientation, 6-D) and the torso orientation (3-D, upright with the reference yaw), and the
regulation ``a*_q = K_p,q (q⁰ − q) − K_d,q q̇`` of the selected joints (the upper body:
chest and arms) to the initial posture. Orientation errors are world-frame rotation vectors
``log(R_ref Rᵀ)``. Support feet are hard equalities that damp their velocity (``K_c``);
the swing foot and the CoM are soft tasks, the feet weighted highest, then the CoM.

Default gains at 100 Hz (the control period, see :class:`TrackingGains`):
``K_p = 200``, ``K_d = 2√K_p ≈ 28`` (critically damped) for CoM, feet and torso;
``K_p = 50``, ``K_d = 2√50`` for the joint regulation; ``K_c = 20``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from jis_gym.mpc.qp import QPProblem, QPResult, make_solver
from jis_gym.robot import description as desc
from jis_gym.robot.model import Kinematics, RobotModel

__all__ = [
    "FootTarget",
    "TrackingGains",
    "TrackingReference",
    "TrackingWeights",
    "WholeBodyTracker",
    "UPPER_BODY_JOINTS",
]

#: Joints regulated to the initial posture (chest and arms).
UPPER_BODY_JOINTS: tuple[str, ...] = desc.ACTUATED_JOINTS[:8]


def _critical(kp: float) -> float:
    return 2.0 * math.sqrt(kp)


@dataclass(frozen=True, kw_only=True)
class TrackingGains:
    """PD gains of the task accelerations [1/s², 1/s]."""

    com_kp: float = 200.0
    com_kd: float = field(default=_critical(200.0))
    foot_kp: float = 200.0
    foot_kd: float = field(default=_critical(200.0))
    torso_kp: float = 200.0
    torso_kd: float = field(default=_critical(200.0))
    joint_kp: float = 50.0
    joint_kd: float = field(default=_critical(50.0))
    contact_kd: float = 20.0


@dataclass(frozen=True, kw_only=True)
class TrackingWeights:
    """Task weights of the tracking QP (the feet first, then the CoM)."""

    com: tuple[float, float, float] = (100.0, 100.0, 30.0)
    swing_foot: float = 300.0
    torso: float = 10.0
    joints: float = 1.0
    regularisation: float = 1e-4


@dataclass(frozen=True)
class FootTarget:
    """Reference of one sole frame: position / velocity / acceleration ``(3,)``, yaw, rate."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float
    yaw_rate: float
    contact: bool


@dataclass(frozen=True)
class TrackingReference:
    """Everything the tracker tracks at one tick.

    Attributes:
        com_position, com_velocity, com_acceleration: ``(3,)`` CoM reference.
        feet: ``(left, right)`` :class:`FootTarget`.
        torso_yaw, torso_yaw_rate: torso orientation reference (upright).
    """

    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    feet: tuple[FootTarget, FootTarget]
    torso_yaw: float
    torso_yaw_rate: float


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class WholeBodyTracker:
    """The tracking QP (module docstring) with a warm-started daqp solver.

    Args:
        model: Pinocchio model.
        q0: ``(27,)`` configuration whose joint angles are the regulation reference.
        control_dt: ``h`` [s], the horizon of the joint-limit inequality.
        joint_limit_margin: the limits are shrunk by this much [rad].
    """

    def __init__(
        self, model: RobotModel, q0: np.ndarray, control_dt: float = 0.01,
        gains: TrackingGains | None = None, weights: TrackingWeights | None = None,
        joint_limit_margin: float = 0.01, solver: str = "daqp",
    ) -> None:  # fmt: skip
        self.model = model
        self.gains = gains or TrackingGains()
        self.weights = weights or TrackingWeights()
        self.control_dt = control_dt
        self.q_joint_reference = np.asarray(q0[7:], dtype=float).copy()
        self.lower = model.joint_lower + joint_limit_margin
        self.upper = model.joint_upper - joint_limit_margin
        nv = model.nv
        self._reg_idx = np.array([6 + desc.ACTUATED_JOINTS.index(n) for n in UPPER_BODY_JOINTS])
        self._A_in = np.zeros((nv - 6, nv))
        self._A_in[:, 6:] = np.eye(nv - 6)
        self.solver = make_solver(solver)

    def reset(self) -> None:
        self.solver.reset()

    def task_rows(
        self, kin: Kinematics, q: np.ndarray, v: np.ndarray, ref: TrackingReference
    ) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], np.ndarray, np.ndarray]:
        """Soft tasks ``(J, target − drift, weight)``, and the contact equality ``(A, b)``."""
        g, w = self.gains, self.weights
        tasks = []
        # CoM.
        vc = kin.com_velocity
        a_com = (
            ref.com_acceleration + g.com_kd * (ref.com_velocity - vc)
            + g.com_kp * (ref.com_position - kin.com)
        )  # fmt: skip
        tasks.append((kin.com_jacobian, a_com - kin.com_drift, np.asarray(w.com, dtype=float)))
        # Feet.
        eq_A, eq_b = [], []
        for name, foot in zip(desc.SOLE_FRAMES, ref.feet, strict=True):
            fk = kin.frames[name]
            twist = fk.jacobian @ v
            if foot.contact:
                eq_A.append(fk.jacobian)
                eq_b.append(-g.contact_kd * twist - fk.drift)
                continue
            rot_err = pin.log3(_rot_z(foot.yaw) @ fk.rotation.T)
            omega_ref = np.array([0.0, 0.0, foot.yaw_rate])
            a_lin = (
                foot.acceleration + g.foot_kd * (foot.velocity - twist[:3])
                + g.foot_kp * (foot.position - fk.position)
            )  # fmt: skip
            a_ang = g.foot_kd * (omega_ref - twist[3:]) + g.foot_kp * rot_err
            tasks.append(
                (fk.jacobian, np.concatenate([a_lin, a_ang]) - fk.drift,
                 np.full(6, w.swing_foot))
            )  # fmt: skip
        # Torso orientation.
        tk = kin.frames[desc.TORSO_FRAME]
        rot_err = pin.log3(_rot_z(ref.torso_yaw) @ tk.rotation.T)
        omega = tk.jacobian[3:] @ v
        a_t = g.torso_kd * (np.array([0.0, 0.0, ref.torso_yaw_rate]) - omega) + g.torso_kp * rot_err
        tasks.append((tk.jacobian[3:], a_t - tk.drift[3:], np.full(3, w.torso)))
        # Upper-body joint regulation.
        idx = self._reg_idx
        S = np.zeros((idx.size, self.model.nv))
        S[np.arange(idx.size), idx] = 1.0
        a_q = g.joint_kp * (self.q_joint_reference[idx - 6] - q[idx + 1]) - g.joint_kd * v[idx]
        tasks.append((S, a_q, np.full(idx.size, w.joints)))
        A_eq = np.vstack(eq_A) if eq_A else None
        b_eq = np.concatenate(eq_b) if eq_b else None
        return tasks, A_eq, b_eq

    def solve(
        self, kin: Kinematics, q: np.ndarray, v: np.ndarray, ref: TrackingReference
    ) -> tuple[np.ndarray | None, QPResult]:
        """``ν̇`` (26,) tracking ``ref`` from the state ``(q, ν)`` (kinematics ``kin``)."""
        nv = self.model.nv
        tasks, A_eq, b_eq = self.task_rows(kin, q, v, ref)
        H = self.weights.regularisation * np.eye(nv)
        gvec = np.zeros(nv)
        for J, r, wt in tasks:
            WJ = J * wt[:, None]
            H += J.T @ WJ
            gvec -= WJ.T @ r
        h = self.control_dt
        qj, vj = q[7:], v[6:]
        scale = 2.0 / (h * h)
        lo = scale * (self.lower - qj - h * vj)
        hi = scale * (self.upper - qj - h * vj)
        lo = np.minimum(lo, hi)  # defensive: keeps l <= u
        problem = QPProblem(
            H=H, g=gvec, A_eq=A_eq, b_eq=b_eq, A_in=self._A_in, l=lo, u=hi,
            check_symmetry=False,
        )  # fmt: skip
        result = self.solver.solve(problem)
        return (result.x.copy() if result.found else None), result
