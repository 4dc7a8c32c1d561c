"""The simulated HRP-4: position servos (or exact joint accelerations) at 100 Hz, pushes, and
per-tick measurements."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from jis_gym.robot import description as desc
from jis_gym.robot.state import mujoco_to_pinocchio
from jis_gym.sim.rigid_contact import RigidContactStep
from jis_gym.sim.world import WorldConfig, build_model


@dataclass(frozen=True, kw_only=True)
class Push:
    """An external force on the torso, constant over ``[start_s, start_s + duration_s)``.

    Attributes:
        angle_deg: direction the push comes *from*, in the ground plane, counter-clockwise
            from the robot's forward axis +x (0° = from the front, 90° = from the left),
            as in the paper's Fig. 4. The force points towards the robot.
        magnitude_n: force magnitude [N], ≥ 0.
        start_s: start time [s], ≥ 0.
        duration_s: duration [s], > 0.
    """

    angle_deg: float
    magnitude_n: float
    start_s: float
    duration_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("angle_deg", "magnitude_n", "start_s", "duration_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"push {name} must be finite, got {getattr(self, name)}")
        if self.magnitude_n < 0:
            raise ValueError(f"push magnitude_n must be >= 0 N, got {self.magnitude_n}")
        if self.start_s < 0:
            raise ValueError(f"push start_s must be >= 0 s, got {self.start_s}")
        if self.duration_s <= 0:
            raise ValueError(f"push duration_s must be > 0 s, got {self.duration_s}")

    def force(self, t: float) -> np.ndarray:
        """World-frame force ``(3,)`` [N] at time ``t``."""
        if not self.start_s <= t < self.start_s + self.duration_s - 1e-9:
            return np.zeros(3)
        a = math.radians(self.angle_deg)
        return -self.magnitude_n * np.array([math.cos(a), math.sin(a), 0.0])


@dataclass(frozen=True)
class Measurement:
    """What the controller may read after a tick.

    Attributes:
        time_s: simulation time [s].
        qpos, qvel: MuJoCo state (27,), (26,).
        q, v: the same state in Pinocchio's convention (see :mod:`jis_gym.robot.state`).
        com: ``(3,)`` CoM position [m]; com_velocity: ``(3,)`` [m/s].
        zmp: ``(2,)`` ZMP from the floor contact forces [m], NaN when nothing touches.
        contact: ``(2,)`` bool, left and right sole touching the floor.
        sole_positions: ``(2, 3)`` left and right sole frame origins [m].
        sole_rotations: ``(2, 3, 3)`` their orientations.
        other_contact: a robot geom other than the soles touches the floor.
        push_force: ``(3,)`` force applied on the torso during the last tick [N].
        normal_force: ``(2,)`` vertical force on the left and right sole [N].
    """

    time_s: float
    qpos: np.ndarray
    qvel: np.ndarray
    q: np.ndarray
    v: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp: np.ndarray
    contact: np.ndarray
    sole_positions: np.ndarray
    sole_rotations: np.ndarray
    other_contact: bool
    push_force: np.ndarray
    normal_force: np.ndarray = field(default_factory=lambda: np.zeros(2))


class SimulationDiverged(RuntimeError):
    """MuJoCo reported an instability or produced a non-finite state."""


class Simulator:
    """HRP-4 in MuJoCo, driven once per tick by joint position/velocity references
    (``actuation="position"``) or by joint accelerations (``actuation="acceleration"``).

    Acceleration actuation realises a commanded ``q̈_j`` exactly, whatever the contacts do,
    as DART's acceleration-actuated joints in the paper's simulation: at every physics step
    the base acceleration ``a_b`` is found for which the generalized force of MuJoCo's
    inverse dynamics (soft contacts included) vanishes on the floating base,
    ``τ_b(a_b, q̈_j) = (Jᵀ f_push)_b``, by Newton steps on the piecewise-linear map
    ``∂τ_b/∂a_b = M_bb + J_bᵀ D J_b`` (active constraint rows); the joint rows of that force
    are the torques applied. Torques beyond the effort limits are clipped (and the
    acceleration then differs from the command; :attr:`saturated_steps` counts it).

    With ``contact="rigid"`` the soles meet the floor through rigid, inelastic contacts at
    their corners instead (:mod:`jis_gym.sim.rigid_contact`, stepped as DART's in the
    paper's simulation): the joints are then exactly acceleration-locked, their torques are
    not bounded (:attr:`saturated_steps` counts the steps beyond the effort limits, and any
    whose contact QP failed), the robot starts on the floor at rest without settling, and
    the sole forces, ZMP and contact flags of :meth:`measure` come from the contact step's
    impulses.

    Args:
        config: physics settings.
    """

    #: Newton steps per physics step for the base acceleration (2 suffice in practice).
    NEWTON_STEPS = 4

    def __init__(self, config: WorldConfig | None = None) -> None:
        self.config = config or WorldConfig()
        self.model = build_model(self.config)
        self.data = mujoco.MjData(self.model)
        self._joint_qpos = np.array(
            [self.model.jnt_qposadr[self.model.joint(n).id] for n in desc.ACTUATED_JOINTS]
        )
        self._joint_dof = np.array(
            [self.model.jnt_dofadr[self.model.joint(n).id] for n in desc.ACTUATED_JOINTS]
        )
        self._torso = self.model.body(desc.TORSO_FRAME).id
        self._root = self.model.body(desc.ROOT_LINK).id
        self._soles = [self.model.body(n).id for n in desc.SOLE_FRAMES]
        self._sole_geoms = [self.model.geom(n).id for n in desc.SOLE_GEOMS]
        self._floor = self.model.geom("floor").id
        self._kv_over_kp = self.config.servo_kv / max(self.config.servo_kp, 1e-12)
        self._pushes: tuple[Push, ...] = ()
        self._no_force = np.zeros(3)  # the push force while none is scheduled (never written)
        self._force6 = np.zeros(6)
        self._servo_gain = self.model.actuator_gainprm.copy()
        self._servo_bias = self.model.actuator_biasprm.copy()
        self._effort = self.model.actuator_forcerange[:, 1].copy()
        self._mass_matrix = np.zeros((self.model.nv, self.model.nv))
        self._push_force = np.zeros(self.model.nv)
        self._qacc = np.zeros(self.model.nv)
        self.saturated_steps = 0
        self._rigid = (
            RigidContactStep(self.model, self._sole_geoms, self.config.friction)
            if self.config.contact == "rigid"
            else None
        )
        self._corner_forces = np.zeros((4 * len(self._sole_geoms), 3))
        self.reset()

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.config.control_dt_s

    def half_sitting(self) -> np.ndarray:
        """``(20,)`` joint angles of the initial half-sitting posture."""
        q = np.zeros(desc.N_JOINTS)
        for name, angle in desc.HALF_SITTING.items():
            q[desc.joint_index(name)] = angle
        return q

    def reset(
        self,
        joint_positions: np.ndarray | None = None,
        base_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
        settle_s: float = 0.5,
    ) -> Measurement:
        """Place the robot at rest with both soles flat on the floor.

        The servos hold ``joint_positions`` for ``settle_s`` seconds before the clock is set
        to zero, so that an episode starts at rest, with the servos' gravity sag (a few
        millimetres of CoM) and the contact penetration already settled.

        Args:
            joint_positions: ``(20,)`` joint angles; the half-sitting posture by default.
            base_xy_yaw: planar placement of the base (x [m], y [m], yaw [rad]).
            settle_s: settling time [s] in [0, 5].
        """
        if not 0.0 <= settle_s <= 5.0:
            raise ValueError(f"settle_s must be in [0, 5] s, got {settle_s}")
        joints = (
            self.half_sitting()
            if joint_positions is None
            else self._check_joints(joint_positions, "joint_positions")
        )
        mujoco.mj_resetData(self.model, self.data)
        x, y, yaw = base_xy_yaw
        self.data.qpos[:3] = [x, y, 1.0]
        self.data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        self.data.qpos[self._joint_qpos] = joints
        mujoco.mj_kinematics(self.model, self.data)
        lowest = min(self.data.xpos[b][2] for b in self._soles)
        self.data.qpos[2] -= lowest
        if self._rigid is not None:  # rigid soles do not sag: start on the floor, at rest
            settle_s = 0.0
            self._corner_forces[:] = 0.0
        self._use_servos(True)
        self.data.ctrl[:] = joints
        self._pushes = ()
        self.data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        for _ in range(round(settle_s / self.config.physics_dt_s)):
            mujoco.mj_step(self.model, self.data)
        self.data.time = 0.0
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._last_push = np.zeros(3)
        if self.config.actuation == "acceleration":
            self._use_servos(False)  # from now on the actuators apply the computed torques
            self._qacc[:] = 0.0
            self.data.ctrl[:] = 0.0
        self.saturated_steps = 0
        return self.measure()

    def _use_servos(self, servos: bool) -> None:
        """Position servos (the model as built) or direct torque motors (force = ctrl)."""
        if servos:
            self.model.actuator_gainprm[:] = self._servo_gain
            self.model.actuator_biasprm[:] = self._servo_bias
        else:
            self.model.actuator_gainprm[:] = 0.0
            self.model.actuator_gainprm[:, 0] = 1.0
            self.model.actuator_biasprm[:] = 0.0

    def set_pushes(self, pushes: tuple[Push, ...] | list[Push]) -> None:
        """Schedule pushes on the torso (replacing earlier ones)."""
        for p in pushes:
            if not isinstance(p, Push):
                raise ValueError(f"pushes must hold Push objects, got {type(p).__name__}")
        self._pushes = tuple(pushes)

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._joint_qpos].copy()

    def step(
        self,
        q_ref: np.ndarray,
        qdot_ref: np.ndarray | None = None,
        joint_acceleration: np.ndarray | None = None,
    ) -> Measurement:
        """Advance one control tick.

        Args:
            q_ref, qdot_ref: ``(20,)`` servo references (position actuation).
            joint_acceleration: ``(20,)`` ``q̈_j`` held over the tick [rad/s²]; required with
                acceleration actuation, where ``q_ref``/``qdot_ref`` are only checked.

        Raises:
            ValueError: non-finite or wrongly shaped references, or no joint acceleration
                with acceleration actuation.
            SimulationDiverged: MuJoCo became unstable.
        """
        q_ref = self._check_joints(q_ref, "q_ref")
        qdot_ref = (
            np.zeros(desc.N_JOINTS)
            if qdot_ref is None
            else self._check_joints(qdot_ref, "qdot_ref")
        )
        accelerate = self.config.actuation == "acceleration"
        if accelerate:
            if joint_acceleration is None:
                raise ValueError("joint_acceleration is required with actuation='acceleration'")
            joint_acceleration = self._check_joints(joint_acceleration, "joint_acceleration")
        else:
            self.data.ctrl[:] = q_ref + self._kv_over_kp * qdot_ref
        warnings_before = int(self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        pushes = self._pushes
        force = self._no_force
        if not pushes:
            self.data.xfrc_applied[self._torso, :3] = force
        for _ in range(self.config.substeps):
            if pushes:
                force = sum((p.force(self.data.time) for p in pushes), np.zeros(3))
                self.data.xfrc_applied[self._torso, :3] = force
            if self._rigid is not None:
                self._rigid_step(joint_acceleration, force)
                continue
            if accelerate:
                self.data.ctrl[:] = self._torques_for(joint_acceleration, force)
            mujoco.mj_step(self.model, self.data)
            if accelerate:
                self._qacc[:] = self.data.qacc
        # mj_step leaves the derived quantities (xpos, subtree CoM, contacts) of the state
        # *before* its last integration; recompute them so that every field of the
        # measurement refers to the same instant. This does not alter the trajectory.
        mujoco.mj_forward(self.model, self.data)
        self._last_push = force
        if (
            int(self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number) > warnings_before
            or not np.all(np.isfinite(self.data.qpos))
            or not np.all(np.isfinite(self.data.qvel))
        ):
            raise SimulationDiverged(f"MuJoCo simulation diverged at t = {self.data.time:.3f} s")
        return self.measure()

    def _push_generalized_force(self, push: np.ndarray) -> np.ndarray:
        """``(nv,)`` generalized force of the world-frame ``push`` on the torso's CoM."""
        external = self._push_force
        external[:] = 0.0
        if np.any(push):
            mujoco.mj_applyFT(
                self.model, self.data, push, np.zeros(3), self.data.xipos[self._torso],
                self._torso, external,
            )  # fmt: skip
        return external

    def _rigid_step(self, joint_acceleration: np.ndarray, push: np.ndarray) -> None:
        """One physics step with rigid sole contacts (:mod:`jis_gym.sim.rigid_contact`)."""
        model, data = self.model, self.data
        external = self._push_generalized_force(push)
        result = self._rigid.step(
            data, joint_acceleration, self._joint_dof, external, self.config.physics_dt_s
        )
        self._corner_forces[:] = result.corner_forces
        tau = result.torques[self._joint_dof - 6]
        if np.any(np.abs(tau) > self._effort) or result.exitflag < 1:
            self.saturated_steps += 1
        mujoco.mj_forward(model, data)

    def _torques_for(self, joint_acceleration: np.ndarray, push: np.ndarray) -> np.ndarray:
        """Joint torques that give ``joint_acceleration`` now (see the class docstring)."""
        model, data, nv = self.model, self.data, self.model.nv
        external = self._push_generalized_force(push)
        data.qacc[:] = self._qacc  # base acceleration of the last step: the first guess
        data.qacc[self._joint_dof] = joint_acceleration
        mujoco.mj_inverse(model, data)
        M_bb = None  # the configuration is fixed over the Newton steps, and so is M
        for _ in range(self.NEWTON_STEPS):
            residual = data.qfrc_inverse[:6] - external[:6]
            if np.max(np.abs(residual)) < 1e-9:
                break
            if M_bb is None:
                mujoco.mj_fullM(model, data, self._mass_matrix)
                M_bb = self._mass_matrix[:6, :6].copy()
            jacobian = M_bb.copy()
            n = data.nefc
            active = data.efc_state[:n] == mujoco.mjtConstraintState.mjCNSTRSTATE_QUADRATIC
            if np.any(active):
                J = data.efc_J[: n * nv].reshape(n, nv)[active, :6]
                jacobian += J.T @ (data.efc_D[:n][active, None] * J)
            data.qacc[:6] -= np.linalg.solve(jacobian, residual)
            mujoco.mj_inverseSkip(model, data, mujoco.mjtStage.mjSTAGE_VEL, 0)
        tau = data.qfrc_inverse[self._joint_dof] - external[self._joint_dof]
        if np.any(np.abs(tau) > self._effort):
            self.saturated_steps += 1
        return np.clip(tau, -self._effort, self._effort)

    def measure(self) -> Measurement:
        """Measurements at the current state (derived quantities from the last forward pass)."""
        model, data = self.model, self.data
        mujoco.mj_subtreeVel(model, data)  # fills subtree_linvel for the CoM velocity
        contact = np.zeros(2, dtype=bool)
        normal = np.zeros(2)
        other = False
        f_total = 0.0
        moment = np.zeros(2)
        wrench = self._force6
        if self._rigid is not None:
            points = self._rigid.corner_positions(data)
            fz = self._corner_forces[:, 2]
            per_sole = fz.reshape(2, 4)
            normal[:] = per_sole.sum(axis=1)
            contact[:] = normal > 1e-6
            f_total = float(fz.sum())
            moment = fz @ points[:, :2]
        for i in range(data.ncon):
            c = data.contact[i]
            pair = (c.geom1, c.geom2)
            if self._floor not in pair:
                continue
            robot_geom = pair[1] if pair[0] == self._floor else pair[0]
            mujoco.mj_contactForce(model, data, i, wrench)
            # Contact-frame force to world: frame rows are the normal and tangents.
            f_world = c.frame.reshape(3, 3).T @ wrench[:3]
            fz = abs(f_world[2])
            if fz <= 1e-6:
                continue
            f_total += fz
            moment += fz * c.pos[:2]
            if robot_geom in self._sole_geoms:
                side = self._sole_geoms.index(robot_geom)
                contact[side] = True
                normal[side] += fz
            else:
                other = True
        zmp = moment / f_total if f_total > 1e-6 else np.full(2, np.nan)
        q, v = mujoco_to_pinocchio(data.qpos, data.qvel)
        return Measurement(
            time_s=float(data.time),
            qpos=data.qpos.copy(),
            qvel=data.qvel.copy(),
            q=q,
            v=v,
            com=data.subtree_com[self._root].copy(),
            com_velocity=data.subtree_linvel[self._root].copy(),
            zmp=zmp,
            contact=contact,
            sole_positions=np.array([data.xpos[b] for b in self._soles]),
            sole_rotations=np.array([data.xmat[b].reshape(3, 3) for b in self._soles]),
            other_contact=other,
            push_force=self._last_push.copy(),
            normal_force=normal,
        )

    @staticmethod
    def _check_joints(values: np.ndarray, field_name: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float)
        if arr.shape != (desc.N_JOINTS,):
            raise ValueError(f"{field_name} must have shape ({desc.N_JOINTS},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{field_name} must be finite, got {arr}")
        return arr
