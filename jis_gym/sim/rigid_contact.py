"""Rigid sole-floor contact for acceleration-actuated joints (DART-like time stepping).

With the joint accelerations prescribed, only the floating base is free. A physics step of
length ``h`` is a velocity-level time-stepping scheme with rigid, inelastic contacts at the
corners of the sole boxes (Stewart-Trinkle, in Anitescu's convex form with a friction
pyramid), as DART's LCP contacts in the paper's simulation:

    min_{v_b⁺}  ½ (v_b⁺ − v_b*)ᵀ M_bb (v_b⁺ − v_b*)
    s.t.        (n + μ d_k)ᵀ J_i v⁺ ≥ −φ̂_i / h     corners on the floor, k = 1..4,
                nᵀ J_i v⁺ ≥ −φ_i / h                corners above it,

``v_j⁺ = v_j + h q̈_j`` (the command), ``v_b* = v_b + M_bb⁻¹ (h (f_b − c_b) − M_bj h q̈_j)``
the base velocity without contact, ``φ_i`` the corner's height above the floor and
``φ̂_i = φ_i`` (``PENETRATION_RECOVERY φ_i`` below the floor: a penetration is removed over
a few steps). The multipliers are the impulses along the pyramid's edges. A corner above the
floor gets only the normal row: Anitescu's cone couples the normal and tangential
velocities, which would otherwise brake a sole skimming the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import mujoco
import numpy as np

__all__ = ["ContactStep", "RigidContactStep", "corner_offsets", "solve_base_velocity"]

#: A corner this close to the floor, or below it, is in contact [m].
CONTACT_TOLERANCE_M = 1e-4
#: Corners higher than this cannot reach the floor within a step and are left out [m].
REACH_M = 0.05
#: Share of a penetration removed per step (Baumgarte-like error reduction).
PENETRATION_RECOVERY = 0.2
#: Relative regularisation of the dual (see :func:`solve_base_velocity`).
DUAL_REGULARISATION = 1e-8

#: Friction pyramid edge directions in the floor plane.
_PYRAMID = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def corner_offsets(half_size: np.ndarray) -> np.ndarray:
    """``(4, 3)`` bottom-face corners of a box of half sizes ``half_size``, in its frame."""
    sx, sy, sz = half_size
    return np.array([[sx, sy, -sz], [sx, -sy, -sz], [-sx, sy, -sz], [-sx, -sy, -sz]])


def solve_base_velocity(
    M_bb: np.ndarray, v_star: np.ndarray, G: np.ndarray, lower: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    """The step's QP, ``min ½ (x − v*)ᵀ M_bb (x − v*)  s.t.  G x ≥ lower``, in its dual.

    ``min_{β ≥ 0} ½ βᵀ (G M_bb⁻¹ Gᵀ + ε I) β + βᵀ (G v* − lower)``, ``x = v* + M_bb⁻¹ Gᵀ β``.
    With more contact rows than base coordinates the impulses of the rigid problem are not
    unique (a flat sole on a flat floor is statically indeterminate, and so are two soles in
    double support); the small ``ε`` (``DUAL_REGULARISATION`` of the mean diagonal) picks
    the least-norm impulses, the distribution of uniformly stiff soles, and moves ``x`` by
    less than 1e-5 m/s (``tests/test_rigid_contact.py`` compares it with the primal solution).

    Returns:
        ``(x, β, exitflag)``: the base velocity after the step, the nonnegative impulse of
        each row [N s] and daqp's exit flag (1 or 2: solved).
    """
    n = G.shape[0]
    if n == 0:
        return v_star.copy(), np.zeros(0), 1
    MinvGt = np.linalg.solve(M_bb, G.T)
    A = G @ MinvGt
    A.flat[:: n + 1] += DUAL_REGULARISATION * np.trace(A) / n
    beta, _, flag, _ = daqp.solve(
        A, G @ v_star - lower, np.zeros((0, n)), np.full(n, 1e30), np.zeros(n)
    )
    beta = np.maximum(np.asarray(beta), 0.0)
    return v_star + MinvGt @ beta, beta, int(flag)


@dataclass(frozen=True)
class ContactStep:
    """What one rigid-contact step applied.

    Attributes:
        corner_forces: ``(n_corners, 3)`` world-frame mean force on each sole corner [N].
        torques: ``(nv − 6,)`` generalized force the prescribed motion took on the
            non-base coordinates [N m] (not bounded: the joints are acceleration-locked).
        exitflag: daqp's exit flag (< 1: the contact QP failed and its last iterate was
            used).
    """

    corner_forces: np.ndarray
    torques: np.ndarray
    exitflag: int


class RigidContactStep:
    """One physics step with prescribed joint accelerations and rigid contacts at the
    corners of the sole boxes (see the module docstring).

    MuJoCo supplies the kinematics, the mass matrix and the bias forces, and detects the
    other geoms touching the floor; the sole geoms do not collide in MuJoCo in this mode.

    Args:
        model: the world.
        sole_geoms: ids of the sole boxes (4 corners each, in this order).
        friction: Coulomb coefficient ``μ``.
    """

    def __init__(self, model: mujoco.MjModel, sole_geoms: list[int], friction: float) -> None:
        self.model = model
        self.sole_geoms = list(sole_geoms)
        self._offsets = np.array([corner_offsets(model.geom_size[g]) for g in self.sole_geoms])
        self._bodies = np.repeat([int(model.geom_bodyid[g]) for g in self.sole_geoms], 4)
        self.n_corners = 4 * len(self.sole_geoms)
        nv = model.nv
        self._M = np.zeros((nv, nv))
        self._jac = np.zeros((self.n_corners, 3, nv))
        self._points = np.zeros((self.n_corners, 3))
        self._edges = np.ones((4, 3))
        self._edges[:, :2] = float(friction) * _PYRAMID
        self._normal = np.array([[0.0, 0.0, 1.0]])

    def corner_positions(self, data: mujoco.MjData) -> np.ndarray:
        """``(n_corners, 3)`` world positions of the sole corners (kinematics current)."""
        for s, g in enumerate(self.sole_geoms):
            R = data.geom_xmat[g].reshape(3, 3)
            self._points[4 * s : 4 * s + 4] = data.geom_xpos[g] + self._offsets[s] @ R.T
        return self._points

    def step(
        self, data: mujoco.MjData, joint_acceleration: np.ndarray, joint_dofs: np.ndarray,
        external: np.ndarray, h: float,
    ) -> ContactStep:  # fmt: skip
        """Advance ``data`` by ``h``.

        Args:
            data: the state, with its derived quantities current (:func:`mujoco.mj_forward`).
            joint_acceleration: ``(len(joint_dofs),)`` the commanded ``q̈_j``.
            joint_dofs: their dof indices.
            external: ``(nv,)`` generalized external force (the push) [N, N m].
            h: the step [s].
        """
        model = self.model
        M = self._M
        mujoco.mj_fullM(model, data, M)
        v = data.qvel.copy()
        v_plus = v.copy()
        v_plus[joint_dofs] += h * joint_acceleration
        M_bb = M[:6, :6]
        rhs = h * (external[:6] - data.qfrc_bias[:6]) - M[:6, 6:] @ (v_plus[6:] - v[6:])
        v_star = v[:6] + np.linalg.solve(M_bb, rhs)

        points = self.corner_positions(data)
        heights = points[:, 2]
        near = np.flatnonzero(heights <= REACH_M)
        rows, targets, owners, directions = [], [], [], []
        for i in near:
            mujoco.mj_jac(model, data, self._jac[i], None, points[i], self._bodies[i])
            phi = heights[i]
            if phi <= CONTACT_TOLERANCE_M:
                dirs = self._edges
                target = -phi / h if phi >= 0.0 else -PENETRATION_RECOVERY * phi / h
            else:
                dirs = self._normal
                target = -phi / h
            rows.append(dirs @ self._jac[i])
            targets.append(np.full(len(dirs), target))
            owners.append(np.full(len(dirs), i))
            directions.append(dirs)
        if rows:
            R = np.concatenate(rows)  # (m, nv): directions applied to the corner Jacobians
            lower = np.concatenate(targets) - R[:, 6:] @ v_plus[6:]
            base, impulses, flag = solve_base_velocity(M_bb, v_star, R[:, :6].copy(), lower)
            owner, dirs = np.concatenate(owners), np.concatenate(directions)
            forces = np.zeros((self.n_corners, 3))
            np.add.at(forces, owner, impulses[:, None] * dirs / h)
            generalized = R.T @ impulses / h
        else:
            base, flag = v_star, 1
            forces = np.zeros((self.n_corners, 3))
            generalized = np.zeros(model.nv)
        v_plus[:6] = base
        dv = v_plus - v
        torques = (M[6:] @ dv) / h + data.qfrc_bias[6:] - external[6:] - generalized[6:]

        data.qvel[:] = v_plus
        data.qacc[:] = dv / h
        mujoco.mj_integratePos(model, data.qpos, data.qvel, h)
        data.time += h
        return ContactStep(corner_forces=forces, torques=torques, exitflag=flag)
