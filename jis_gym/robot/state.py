"""The one place where MuJoCo's and Pinocchio's state conventions meet.

MuJoCo free joint: ``qpos = (p_b, quat_wxyz, q_j)``, ``qvel = (v_b^world, ω_b^body, q̇_j)``.
Pinocchio free flyer: ``q = (p_b, quat_xyzw, q_j)``, ``ν = (v_b^body, ω_b^body, q̇_j)``.
Both load the same description file, so the joint order is the same (checked by tests).
"""

from __future__ import annotations

import numpy as np


def quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mujoco_to_pinocchio(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convert a MuJoCo state to Pinocchio's ``(q, ν)``."""
    q = np.empty_like(qpos)
    q[:3] = qpos[:3]
    q[3:6] = qpos[4:7]
    q[6] = qpos[3]
    q[7:] = qpos[7:]
    rotation = quat_wxyz_to_matrix(qpos[3:7])
    v = qvel.copy()
    v[:3] = rotation.T @ qvel[:3]
    return q, v


def pinocchio_to_mujoco(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convert Pinocchio's ``(q, ν)`` to a MuJoCo state ``(qpos, qvel)``."""
    qpos = np.empty_like(q)
    qpos[:3] = q[:3]
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    qpos[7:] = q[7:]
    rotation = quat_wxyz_to_matrix(qpos[3:7])
    qvel = v.copy()
    qvel[:3] = rotation @ v[:3]
    return qpos, qvel


def velocity_map_mujoco_from_pinocchio(qpos: np.ndarray) -> np.ndarray:
    """``(nv, nv)`` matrix ``T`` with ``qvel = T ν`` at configuration ``qpos``.

    A Jacobian w.r.t. MuJoCo's ``qvel`` times ``T`` is the Jacobian w.r.t. Pinocchio's ``ν``.
    """
    nv = qpos.shape[0] - 1
    T = np.eye(nv)
    T[:3, :3] = quat_wxyz_to_matrix(qpos[3:7])
    return T
