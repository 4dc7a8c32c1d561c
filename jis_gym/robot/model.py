"""Pinocchio side of the robot: the kinematic and centroidal quantities JIS-MPC needs.

All vectors follow Pinocchio's free-flyer convention: ``q = (p_b, quat_xyzw, q_j)`` of size
27 and ``ν = (v_b, ω_b, q̇_j)`` of size 26 with the base twist expressed in the base frame
(paper Section III-A). Jacobians are expressed in the world-aligned frame at the frame
origin, so that ``J ν`` is the world-frame linear and angular velocity of the frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jis_gym.robot import description as desc

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_VELOCITY = pin.KinematicLevel.VELOCITY
# The Pinocchio functions of the per-tick passes, looked up once.
_forward_kinematics = pin.forwardKinematics
_frame_placements = pin.updateFramePlacements
_center_of_mass = pin.centerOfMass
_dccrba = pin.computeCentroidalMapTimeVariation
_frame_acceleration = pin.getFrameClassicalAcceleration
_frame_jacobian = pin.getFrameJacobian
_integrate = pin.integrate


@dataclass(frozen=True)
class FrameKinematics:
    """Pose, Jacobian and drift of one frame.

    Attributes:
        position: ``(3,)`` origin in world [m].
        rotation: ``(3, 3)`` orientation in world.
        jacobian: ``(6, nv)`` maps ν to (linear, angular) world velocity (eq. 3).
        drift: ``(6,)`` ``J̇ ν``: classical (linear, angular) acceleration at ``ν̇ = 0``.
    """

    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


@dataclass(frozen=True)
class Kinematics:
    """Everything the controller reads from the model at one state ``(q, ν)``.

    Attributes:
        com: ``(3,)`` CoM position ``p_c`` [m].
        com_velocity: ``(3,)`` ``ṗ_c`` [m/s].
        com_jacobian: ``(3, nv)`` ``J_c`` with ``ṗ_c = J_c ν``.
        com_drift: ``(3,)`` ``J̇_c ν`` [m/s²].
        centroidal_matrix: ``(6, nv)`` ``A = (A_c; A_l)`` of eq. (4), about the CoM.
        centroidal_drift: ``(6,)`` ``Ȧ ν`` of eq. (5).
        momentum: ``(6,)`` ``h_c = (m ṗ_c, l)``.
        frames: kinematics of ``l_sole``, ``r_sole`` and ``torso`` by name.
    """

    com: np.ndarray
    com_velocity: np.ndarray
    com_jacobian: np.ndarray
    com_drift: np.ndarray
    centroidal_matrix: np.ndarray
    centroidal_drift: np.ndarray
    momentum: np.ndarray
    frames: dict[str, FrameKinematics]


class RobotModel:
    """Typed wrapper around the Pinocchio model of our HRP-4 description."""

    #: Frames whose kinematics :meth:`kinematics` returns.
    TASK_FRAMES: tuple[str, ...] = (desc.LEFT_SOLE, desc.RIGHT_SOLE, desc.TORSO_FRAME)

    def __init__(self) -> None:
        self.model: pin.Model = pin.buildModelFromUrdf(
            str(desc.urdf_path()), pin.JointModelFreeFlyer()
        )
        self.data: pin.Data = self.model.createData()
        names = tuple(self.model.names)[2:]
        if names != desc.ACTUATED_JOINTS:
            raise RuntimeError(f"description joint order {names} differs from ACTUATED_JOINTS")
        self.mass: float = float(sum(inertia.mass for inertia in self.model.inertias))
        self._inv_mass = 1.0 / self.mass
        self._frame_ids = {name: self.model.getFrameId(name) for name in self.TASK_FRAMES}
        self._sole_ids = tuple(self._frame_ids[name] for name in desc.SOLE_FRAMES)
        self._torso_id = self._frame_ids[desc.TORSO_FRAME]
        self.gravity = 9.81
        self._zero_v = np.zeros(self.model.nv)
        # Centroidal rows and drifts of the auxiliary samples (auxiliary_horizon).
        self._centroidal = np.empty((0, 6, self.model.nv))
        self._centroidal_drift = np.empty((0, 6))

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def joint_lower(self) -> np.ndarray:
        """``(20,)`` lower position limits ``q_j^min`` [rad] (eq. 16)."""
        return self.model.lowerPositionLimit[7:].copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """``(20,)`` upper position limits ``q_j^max`` [rad] (eq. 16)."""
        return self.model.upperPositionLimit[7:].copy()

    @property
    def effort_limit(self) -> np.ndarray:
        """``(20,)`` joint torque limits [N m]."""
        return self.model.effortLimit[6:].copy()

    def neutral(self) -> np.ndarray:
        """Configuration with the base at the origin and all joints at zero."""
        return pin.neutral(self.model)

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``q ⊕ dq`` on the configuration manifold (base twist in the base frame)."""
        return _integrate(self.model, q, dq)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Tangent vector ``dq`` with ``q0 ⊕ dq = q1``."""
        return pin.difference(self.model, q0, q1)

    def com(self, q: np.ndarray) -> np.ndarray:
        """CoM position ``p_c(q)`` [m]."""
        return pin.centerOfMass(self.model, self.data, q, False).copy()

    def com_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CoM position [m] and velocity [m/s] at ``(q, ν)``, without the Jacobians."""
        pin.centerOfMass(self.model, self.data, q, v, False)
        return self.data.com[0].copy(), self.data.vcom[0].copy()

    def frame_positions(self, q: np.ndarray, frames) -> np.ndarray:
        """World positions ``(len(frames), 3)`` of ``frames`` at ``q`` (one kinematics pass,
        then the placements of these frames only)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        out = np.empty((len(frames), 3))
        for k, frame in enumerate(frames):
            out[k] = pin.updateFramePlacement(model, data, self._frame_id(frame)).translation
        return out

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """World placement of ``frame`` at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self._frame_id(frame)].copy()

    def kinematics(self, q: np.ndarray, v: np.ndarray, hk=None) -> Kinematics:
        """Evaluate all quantities of Section III at ``(q, ν)`` (one Pinocchio pass).

        ``hk``: a ``jis_gym.mpc.condensed.HorizonKinematics`` whose sample 0 is written too
        (the values :meth:`horizon_sample` writes, and ``com_height[0]``).
        """
        model, data = self.model, self.data
        # The CoM rows follow from the linear rows of A: m ṗ_c = A_c ν, so J_c = A_c / m and
        # J̇_c ν = (Ȧ ν)_c / m.
        centroidal_dot = self._centroidal_pass(q, v)
        com = data.com[0].copy()
        centroidal_matrix = data.Ag.copy()
        centroidal_drift = centroidal_dot @ v
        momentum = centroidal_matrix @ v
        inv_mass = self._inv_mass
        com_jacobian = centroidal_matrix[:3] * inv_mass
        com_velocity = momentum[:3] * inv_mass
        com_drift = centroidal_drift[:3] * inv_mass
        frames = {}
        oMf = data.oMf
        for name, fid in self._frame_ids.items():
            placement = oMf[fid]
            acc = _frame_acceleration(model, data, fid, _LWA)
            frames[name] = FrameKinematics(
                position=placement.translation.copy(),
                rotation=placement.rotation.copy(),
                jacobian=_frame_jacobian(model, data, fid, _LWA),
                # (.vector views the Motion's storage: copied while the Motion is alive)
                drift=acc.vector.copy(),
            )
        if hk is not None:
            hk.com_drift[0] = com_drift
            hk.com_jacobian[0] = com_jacobian
            hk.momentum_jacobian[0] = centroidal_matrix[3:]
            hk.momentum_drift[0] = centroidal_drift[3:]
            for s, name in enumerate(desc.SOLE_FRAMES):
                fk = frames[name]
                hk.foot_jacobian[0, s] = fk.jacobian
                hk.foot_drift[0, s] = fk.drift
            fk = frames[desc.TORSO_FRAME]
            hk.torso_jacobian[0] = fk.jacobian[3:]
            hk.torso_drift[0] = fk.drift[3:]
            if hk.com_height is not None:
                hk.com_height[0] = com[2]
        return Kinematics(
            com=com,
            com_velocity=com_velocity,
            com_jacobian=com_jacobian,
            com_drift=com_drift,
            centroidal_matrix=centroidal_matrix,
            centroidal_drift=centroidal_drift,
            momentum=momentum,
            frames=frames,
        )

    def horizon_sample(self, q: np.ndarray, v: np.ndarray, hk, i: int) -> None:
        """Write the terms the condensed QP needs at ``(q, ν)`` into sample ``i`` of ``hk``.

        ``hk`` is a ``jis_gym.mpc.condensed.HorizonKinematics``: CoM Jacobian and drift,
        angular-momentum rows of ``A`` and ``Ȧ ν``, sole Jacobians and drifts (left,
        right), torso angular Jacobian and drift. The same Pinocchio calls as
        :meth:`kinematics` (identical values), without building its dataclasses.
        """
        centroidal_dot = self._centroidal_pass(q, v)
        Ag, drift = self.data.Ag, centroidal_dot @ v
        np.multiply(Ag[:3], self._inv_mass, out=hk.com_jacobian[i])
        np.multiply(drift[:3], self._inv_mass, out=hk.com_drift[i])
        hk.momentum_jacobian[i] = Ag[3:]
        hk.momentum_drift[i] = drift[3:]
        self._write_task_frames(hk, i)

    def auxiliary_horizon(self, q: np.ndarray, v_bars: np.ndarray, steps: np.ndarray, hk) -> None:
        """Samples ``i = 1..C−1`` of ``hk`` along the auxiliary trajectory (Section V):
        ``q̄^i = q̄^{i−1} ⊕ steps[i−1]`` from ``q̄^0 = q``, at the velocities ``v_bars[i]``
        (the values :meth:`horizon_sample` writes at each).

        The controller evaluates this every tick: the centroidal rows ``A`` and drifts
        ``Ȧ ν̄`` of all samples are gathered first and split into the CoM and momentum
        terms of ``hk`` once.
        """
        model, data = self.model, self.data
        C = v_bars.shape[0]
        if self._centroidal.shape[0] != C:
            self._centroidal = np.empty((C, 6, self.nv))
            self._centroidal_drift = np.empty((C, 6))
        centroidal, centroidal_drift = self._centroidal, self._centroidal_drift
        q_bar = q
        for i in range(1, C):
            q_bar = _integrate(model, q_bar, steps[i - 1])
            v = v_bars[i]
            np.dot(self._centroidal_pass(q_bar, v), v, out=centroidal_drift[i])
            centroidal[i] = data.Ag
            self._write_task_frames(hk, i)
        np.multiply(centroidal[1:, :3], self._inv_mass, out=hk.com_jacobian[1:])
        np.multiply(centroidal_drift[1:, :3], self._inv_mass, out=hk.com_drift[1:])
        hk.momentum_jacobian[1:] = centroidal[1:, 3:]
        hk.momentum_drift[1:] = centroidal_drift[1:, 3:]

    def _centroidal_pass(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The Pinocchio pass of :meth:`kinematics` at ``(q, ν)``; returns ``Ȧ`` (``data.Ag``
        holds ``A``, and the frames' placements, Jacobians and drifts are ready).

        Velocity-level kinematics with zero acceleration: data.a then holds the ``J̇ν``
        terms (the frames' drifts). dccrba gives ``A(q)`` and ``Ȧ(q, ν)`` about the CoM with
        world-aligned axes (eq. 4-5), from the CoM and its velocity (centerOfMass at the
        velocity level, first), and the joint Jacobians the frame Jacobians read (as
        computeJointJacobians would).
        """
        model, data = self.model, self.data
        _forward_kinematics(model, data, q, v, self._zero_v)
        _frame_placements(model, data)
        _center_of_mass(model, data, _VELOCITY, False)  # dccrba reads the CoM velocity
        return _dccrba(model, data, q, v)

    def _write_task_frames(self, hk, i: int) -> None:
        """Sample ``i`` of ``hk``'s sole and torso terms and CoM height, from the last pass."""
        model, data = self.model, self.data
        if hk.com_height is not None:
            hk.com_height[i] = data.com[0][2]
        left, right = self._sole_ids
        foot_drift, foot_jacobian = hk.foot_drift[i], hk.foot_jacobian[i]
        # (a Motion's .vector views its storage: each is copied while the Motion is alive)
        acc = _frame_acceleration(model, data, left, _LWA)
        foot_drift[0] = acc.vector
        foot_jacobian[0] = _frame_jacobian(model, data, left, _LWA)
        acc = _frame_acceleration(model, data, right, _LWA)
        foot_drift[1] = acc.vector
        foot_jacobian[1] = _frame_jacobian(model, data, right, _LWA)
        torso = self._torso_id
        acc = _frame_acceleration(model, data, torso, _LWA)
        hk.torso_drift[i] = acc.angular
        hk.torso_jacobian[i] = _frame_jacobian(model, data, torso, _LWA)[3:]

    def impulse_response(
        self, q: np.ndarray, impulse: np.ndarray, at_frame: str, contacts: tuple[str, ...] = ()
    ) -> np.ndarray:
        """Velocity jump ``Δν`` [(nv,)] from a linear impulse [N s] at a frame's origin.

        The rigid-body answer to a short push while the ``contacts`` frames stay put (plastic
        contact, no slip, no lift-off): ``M Δν = J_pᵀ P + J_cᵀ λ`` and ``J_c Δν = 0``,
        solved as one KKT system. It is how a push enters the MPC's own prediction model,
        which has no external forces (``evaluation/push_on_model.py``).
        """
        impulse = np.asarray(impulse, dtype=float)
        if impulse.shape != (3,) or not np.all(np.isfinite(impulse)):
            raise ValueError(f"impulse must be a finite (3,) vector [N s], got {impulse!r}")
        model, data = self.model, self.data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J_p = pin.getFrameJacobian(model, data, self._frame_id(at_frame), _LWA)[:3]
        J_c = np.array(
            [pin.getFrameJacobian(model, data, self._frame_id(f), _LWA) for f in contacts]
        ).reshape(-1, self.nv)
        n, c = self.nv, J_c.shape[0]
        kkt = np.block([[M, J_c.T], [J_c, np.zeros((c, c))]])
        rhs = np.concatenate([J_p.T @ impulse, np.zeros(c)])
        return np.linalg.solve(kkt, rhs)[:n]

    def _frame_id(self, frame: str) -> int:
        # Pinocchio's name lookup scans the frames (~20 us): the task frames are cached.
        fid = self._frame_ids.get(frame)
        if fid is not None:
            return fid
        if not self.model.existFrame(frame):
            raise ValueError(f"frame {frame!r} is not in the HRP-4 model")
        return self.model.getFrameId(frame)
