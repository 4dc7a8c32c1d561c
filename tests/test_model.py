"""The Pinocchio model against the MuJoCo world, both built from robots/hrp4/hrp4.urdf.

Every quantity the controller reads from Pinocchio (CoM, task-frame placements and
Jacobians, CoM Jacobian, centroidal momentum, and the ``J̇ν`` drift terms) is checked on
random states, against MuJoCo or against central finite differences.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from jis_gym.robot import description as desc
from jis_gym.robot import state
from jis_gym.robot.model import RobotModel

TOL = 1e-6

#: Reference figures of the 20 actuated joints (lower [rad], upper [rad], effort [N m]),
#: from the HRP-4 description published with the paper (DIAG-Robotics-Lab/joint_level_ismpc).
REFERENCE_LIMITS: dict[str, tuple[float, float, float]] = {
    "CHEST_P": (-0.209439506666667, 0.523598766666667, 114.95),
    "CHEST_Y": (-0.610865227777778, 0.610865227777778, 107.1),
    "L_SHOULDER_P": (-2.56563395666667, 1.04719753333333, 214.2),
    "L_SHOULDER_R": (-0.174532922222222, 1.55334300777778, 60.6),
    "L_ELBOW_P": (-2.14675494333333, 0.0349065844444444, 46.99),
    "R_SHOULDER_P": (-2.56563395666667, 1.04719753333333, 214.2),
    "R_SHOULDER_R": (-1.55334300777778, 0.174532922222222, 60.6),
    "R_ELBOW_P": (-2.14675494333333, 0.0349065844444444, 46.99),
    "L_HIP_Y": (-0.78539815, 0.78539815, 41.65),
    "L_HIP_R": (-0.436332305555556, 0.436332305555556, 224.91),
    "L_HIP_P": (-1.34390350111111, 0.418879013333333, 114.95),
    "L_KNEE_P": (0.0122173045555556, 2.17642554011111, 242.76),
    "L_ANKLE_P": (-0.989601669, 0.267035371, 163.41),
    "L_ANKLE_R": (-0.593411935555556, 0.593411935555556, 42.07),
    "R_HIP_Y": (-0.78539815, 0.78539815, 41.65),
    "R_HIP_R": (-0.436332305555556, 0.436332305555556, 224.91),
    "R_HIP_P": (-1.34390350111111, 0.418879013333333, 114.95),
    "R_KNEE_P": (0.0122173045555556, 2.17642554011111, 242.76),
    "R_ANKLE_P": (-0.989601669, 0.267035371, 163.41),
    "R_ANKLE_R": (-0.593411935555556, 0.593411935555556, 42.07),
}


def _mujoco_forward(
    mj_model: mujoco.MjModel, mj_data: mujoco.MjData, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Load a Pinocchio state into MuJoCo and run the forward pass; returns (qpos, T)."""
    qpos, qvel = state.pinocchio_to_mujoco(q, v)
    mj_data.qpos[:] = qpos
    mj_data.qvel[:] = qvel
    mujoco.mj_forward(mj_model, mj_data)
    mujoco.mj_subtreeVel(mj_model, mj_data)
    return qpos, state.velocity_map_mujoco_from_pinocchio(qpos)


# --- the description -------------------------------------------------------------------


def test_total_mass(robot: RobotModel, mj_model: mujoco.MjModel) -> None:
    assert robot.mass == pytest.approx(38.05, abs=0.01)
    assert robot.mass == pytest.approx(38.0549, abs=1e-4)
    assert float(np.sum(mj_model.body_mass)) == pytest.approx(robot.mass, abs=1e-9)


def test_joint_order(robot: RobotModel, mj_model: mujoco.MjModel) -> None:
    assert len(desc.ACTUATED_JOINTS) == 20
    assert tuple(robot.model.names)[2:] == desc.ACTUATED_JOINTS
    mj_joints = tuple(mj_model.joint(i).name for i in range(mj_model.njnt))
    assert mj_joints == ("root", *desc.ACTUATED_JOINTS)
    mj_actuators = tuple(mj_model.actuator(i).name for i in range(mj_model.nu))
    assert mj_actuators == desc.ACTUATED_JOINTS
    # Each actuated joint's qpos/dof address follows the free joint in order.
    for i, name in enumerate(desc.ACTUATED_JOINTS):
        jid = mj_model.joint(name).id
        assert mj_model.jnt_qposadr[jid] == 7 + i
        assert mj_model.jnt_dofadr[jid] == 6 + i
        assert robot.model.joints[robot.model.getJointId(name)].idx_q == 7 + i
        assert robot.model.joints[robot.model.getJointId(name)].idx_v == 6 + i
        assert mj_model.actuator_trnid[i, 0] == jid
    assert (robot.nq, robot.nv) == (desc.NQ, desc.NV) == (mj_model.nq, mj_model.nv)


def test_joint_and_effort_limits(robot: RobotModel, mj_model: mujoco.MjModel) -> None:
    assert tuple(REFERENCE_LIMITS) == desc.ACTUATED_JOINTS
    lower, upper, effort = (np.array(col) for col in zip(*REFERENCE_LIMITS.values(), strict=True))
    np.testing.assert_allclose(robot.joint_lower, lower, rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.joint_upper, upper, rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.effort_limit, effort, rtol=0, atol=1e-12)
    for i, name in enumerate(desc.ACTUATED_JOINTS):
        jid = mj_model.joint(name).id
        assert mj_model.jnt_limited[jid]
        np.testing.assert_allclose(mj_model.jnt_range[jid], [lower[i], upper[i]], atol=1e-12)
        assert mj_model.actuator_forcelimited[i]
        np.testing.assert_allclose(mj_model.actuator_forcerange[i], [-effort[i], effort[i]])


def test_half_sitting_within_limits(robot: RobotModel) -> None:
    q = np.zeros(desc.N_JOINTS)
    for name, angle in desc.HALF_SITTING.items():
        q[desc.joint_index(name)] = angle
    assert np.all(robot.joint_lower <= q) and np.all(q <= robot.joint_upper)


def test_sole_frames_below_ankles(robot: RobotModel, random_states) -> None:
    assert desc.SOLE_BELOW_ANKLE_M == 0.093
    for q, _ in random_states[:10]:
        for sole, ankle in (("l_sole", "L_ANKLE_R"), ("r_sole", "R_ANKLE_R")):
            sole_pose = robot.frame_placement(q, sole)
            ankle_pose = robot.data.oMi[robot.model.getJointId(ankle)]
            offset = ankle_pose.rotation.T @ (sole_pose.translation - ankle_pose.translation)
            np.testing.assert_allclose(offset, [0.0, 0.0, -0.093], atol=1e-12)
            np.testing.assert_allclose(sole_pose.rotation, ankle_pose.rotation, atol=1e-12)
    q = robot.neutral()
    for sole, ankle in (("l_sole", "L_ANKLE_P"), ("r_sole", "R_ANKLE_P")):
        sole_z = robot.frame_placement(q, sole).translation[2]
        assert robot.data.oMi[robot.model.getJointId(ankle)].translation[2] - sole_z == (
            pytest.approx(0.093, abs=1e-12)
        )


def test_sole_boxes(mj_model: mujoco.MjModel) -> None:
    outward = {"l_sole": 0.01, "r_sole": -0.01}  # as the reference sole boxes
    for geom_name, body_name in zip(desc.SOLE_GEOMS, desc.SOLE_FRAMES, strict=True):
        g = mj_model.geom(geom_name)
        assert g.type[0] == mujoco.mjtGeom.mjGEOM_BOX
        np.testing.assert_allclose(2 * g.size[:2], [0.18, 0.10], atol=1e-12)
        assert mj_model.body(g.bodyid[0]).name == body_name
        np.testing.assert_allclose(g.pos[:2], [0.0, outward[body_name]], atol=1e-12)
        assert g.pos[2] - g.size[2] == pytest.approx(0.0, abs=1e-12)  # bottom face on the frame


# --- state conversion ------------------------------------------------------------------


def test_state_round_trip(robot: RobotModel, random_states) -> None:
    for q, v in random_states:
        qpos, qvel = state.pinocchio_to_mujoco(q, v)
        q2, v2 = state.mujoco_to_pinocchio(qpos, qvel)
        np.testing.assert_allclose(q2, q, atol=1e-14)
        np.testing.assert_allclose(v2, v, atol=1e-12)
        qpos2, qvel2 = state.pinocchio_to_mujoco(q2, v2)
        np.testing.assert_allclose(qpos2, qpos, atol=1e-14)
        np.testing.assert_allclose(qvel2, qvel, atol=1e-12)
        np.testing.assert_allclose(qvel, state.velocity_map_mujoco_from_pinocchio(qpos) @ v)
        assert qpos[3] == q[6] and np.array_equal(qpos[4:7], q[3:6])


def test_quaternion_matrix_matches_mujoco(random_states) -> None:
    for q, _ in random_states[:10]:
        quat_wxyz = np.array([q[6], *q[3:6]])
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, quat_wxyz)
        np.testing.assert_allclose(state.quat_wxyz_to_matrix(quat_wxyz), expected.reshape(3, 3),
                                   atol=1e-14)  # fmt: skip


def test_base_velocity_convention(robot: RobotModel, mj_model, mj_data, random_states) -> None:
    """MuJoCo's converted qvel moves the root body exactly as Pinocchio's ν does."""
    root = mj_model.body(desc.ROOT_LINK).id
    for q, v in random_states[:10]:
        _mujoco_forward(mj_model, mj_data, q, v)
        vel = np.zeros(6)  # (angular, linear) in world axes, at the body's CoM
        mujoco.mj_objectVelocity(mj_model, mj_data, mujoco.mjtObj.mjOBJ_BODY, root, vel, 0)
        rotation = state.quat_wxyz_to_matrix(mj_data.qpos[3:7])
        omega = rotation @ v[3:6]
        lever = mj_data.xipos[root] - mj_data.xpos[root]
        np.testing.assert_allclose(vel[:3], omega, atol=1e-12)
        np.testing.assert_allclose(vel[3:], rotation @ v[:3] + np.cross(omega, lever), atol=1e-12)


# --- MuJoCo vs Pinocchio ---------------------------------------------------------------


def test_kinematics_agree_with_mujoco(robot: RobotModel, mj_model, mj_data, random_states) -> None:
    root = mj_model.body(desc.ROOT_LINK).id
    mass = float(np.sum(mj_model.body_mass))
    jacp, jacr = np.zeros((3, mj_model.nv)), np.zeros((3, mj_model.nv))
    jac_com = np.zeros((3, mj_model.nv))
    assert len(random_states) >= 50
    for q, v in random_states:
        kin = robot.kinematics(q, v)
        _, T = _mujoco_forward(mj_model, mj_data, q, v)

        np.testing.assert_allclose(kin.com, mj_data.subtree_com[root], atol=TOL)
        np.testing.assert_allclose(robot.com(q), kin.com, atol=1e-12)
        for name in (desc.LEFT_SOLE, desc.RIGHT_SOLE, desc.TORSO_FRAME):
            body = mj_model.body(name).id
            frame = kin.frames[name]
            np.testing.assert_allclose(frame.position, mj_data.xpos[body], atol=TOL)
            np.testing.assert_allclose(frame.rotation, mj_data.xmat[body].reshape(3, 3), atol=TOL)
            placement = robot.frame_placement(q, name)
            np.testing.assert_allclose(placement.translation, frame.position, atol=1e-12)
            mujoco.mj_jacBody(mj_model, mj_data, jacp, jacr, body)
            np.testing.assert_allclose(frame.jacobian, np.vstack([jacp, jacr]) @ T, atol=TOL)

        mujoco.mj_jacSubtreeCom(mj_model, mj_data, jac_com, root)
        np.testing.assert_allclose(kin.com_jacobian, jac_com @ T, atol=TOL)
        np.testing.assert_allclose(kin.com_velocity, kin.com_jacobian @ v, atol=1e-12)

        np.testing.assert_allclose(kin.momentum[:3], mass * mj_data.subtree_linvel[root], atol=TOL)
        np.testing.assert_allclose(kin.momentum[3:], mj_data.subtree_angmom[root], atol=TOL)
        np.testing.assert_allclose(kin.momentum, kin.centroidal_matrix @ v, atol=1e-12)
        np.testing.assert_allclose(kin.centroidal_matrix[:3], mass * kin.com_jacobian, atol=1e-9)


# --- drift terms J̇ν against finite differences ----------------------------------------


def _drift_fd(robot: RobotModel, q: np.ndarray, v: np.ndarray, h: float = 1e-5) -> dict:
    """Central differences of J(q(t)) ν at t = 0, with q(t) = q ⊕ ν t and ν constant."""
    plus = robot.kinematics(robot.integrate(q, v * h), v)
    minus = robot.kinematics(robot.integrate(q, -v * h), v)
    out = {
        "com": (plus.com_jacobian @ v - minus.com_jacobian @ v) / (2 * h),
        "centroidal": (plus.centroidal_matrix @ v - minus.centroidal_matrix @ v) / (2 * h),
    }
    for name in RobotModel.TASK_FRAMES:
        jp, jm = plus.frames[name].jacobian, minus.frames[name].jacobian
        out[name] = (jp @ v - jm @ v) / (2 * h)
    return out


def _assert_rel(actual: np.ndarray, expected: np.ndarray, rel: float = 1e-4) -> None:
    scale = max(1.0, float(np.abs(expected).max()))
    assert np.abs(actual - expected).max() <= rel * scale, (actual, expected)


def test_drift_terms_match_finite_differences(robot: RobotModel, random_states) -> None:
    for q, v in random_states:
        kin = robot.kinematics(q, v)
        fd = _drift_fd(robot, q, v)
        _assert_rel(kin.com_drift, fd["com"])
        _assert_rel(kin.centroidal_drift, fd["centroidal"])
        for name in RobotModel.TASK_FRAMES:
            _assert_rel(kin.frames[name].drift, fd[name])


def test_drift_zero_at_rest(robot: RobotModel, random_states) -> None:
    q, _ = random_states[0]
    kin = robot.kinematics(q, np.zeros(robot.nv))
    np.testing.assert_allclose(kin.com_drift, 0.0, atol=1e-14)
    np.testing.assert_allclose(kin.centroidal_drift, 0.0, atol=1e-14)
    for frame in kin.frames.values():
        np.testing.assert_allclose(frame.drift, 0.0, atol=1e-14)


def test_integrate_difference_inverse(robot: RobotModel, random_states) -> None:
    for (q0, v), (q1, _) in zip(random_states[:10], random_states[10:20], strict=True):
        np.testing.assert_allclose(robot.difference(q0, robot.integrate(q0, 0.1 * v)), 0.1 * v,
                                   atol=1e-10)  # fmt: skip
        dq = robot.difference(q0, q1)
        np.testing.assert_allclose(robot.difference(robot.integrate(q0, dq), q1), 0.0,
                                   atol=1e-10)  # fmt: skip


def test_unknown_frame_raises(robot: RobotModel) -> None:
    with pytest.raises(ValueError, match="frame 'nose'"):
        robot.frame_placement(robot.neutral(), "nose")


def test_com_state_matches_kinematics(robot: RobotModel, random_states) -> None:
    """The CoM-only evaluation gives the CoM position and velocity of the full pass."""
    for q, v in random_states:
        com, com_velocity = robot.com_state(q, v)
        kin = robot.kinematics(q, v)
        np.testing.assert_allclose(com, kin.com, atol=1e-12)
        np.testing.assert_allclose(com_velocity, kin.com_velocity, atol=1e-12)


def test_horizon_sample_matches_kinematics(robot: RobotModel, random_states) -> None:
    """The controller's per-sample shortcut writes what the full kinematics pass gives."""
    from jis_gym.mpc.condensed import HorizonKinematics

    hk = HorizonKinematics.allocate(2, robot.model.nv)
    for q, v in random_states[:20]:
        robot.horizon_sample(q, v, hk, 1)
        kin = robot.kinematics(q, v)
        expected = {
            "com_jacobian": kin.com_jacobian, "com_drift": kin.com_drift,
            "momentum_jacobian": kin.centroidal_matrix[3:],
            "momentum_drift": kin.centroidal_drift[3:],
            "foot_jacobian": [kin.frames[n].jacobian for n in desc.SOLE_FRAMES],
            "foot_drift": [kin.frames[n].drift for n in desc.SOLE_FRAMES],
            "torso_jacobian": kin.frames[desc.TORSO_FRAME].jacobian[3:],
            "torso_drift": kin.frames[desc.TORSO_FRAME].drift[3:],
        }  # fmt: skip
        for name, value in expected.items():
            np.testing.assert_allclose(getattr(hk, name)[1], value, atol=1e-12, err_msg=name)
        positions = robot.frame_positions(q, desc.SOLE_FRAMES)
        for position, name in zip(positions, desc.SOLE_FRAMES, strict=True):
            np.testing.assert_allclose(position, kin.frames[name].position, atol=1e-12)


def test_horizon_sample_does_not_read_stale_data(robot: RobotModel, random_states) -> None:
    """Each sample is a function of its own ``(q, ν)`` only: evaluated after other states
    (the controller walks the horizon on one Pinocchio data) it gives what a fresh model
    gives. (Pinocchio's dccrba reads the CoM velocity from the data: it must be current.)"""
    from jis_gym.mpc.condensed import HorizonKinematics

    fresh = RobotModel()
    names = (
        "com_jacobian", "com_drift", "momentum_jacobian", "momentum_drift", "foot_jacobian",
        "foot_drift", "torso_jacobian", "torso_drift", "com_height",
    )  # fmt: skip
    for (q, v), (q_other, v_other) in zip(random_states[:10], random_states[10:20], strict=True):
        robot.com_state(q_other, v_other)
        robot.kinematics(q_other, 2.0 * v_other)
        used, new = HorizonKinematics.allocate(2, robot.nv), HorizonKinematics.allocate(2, robot.nv)
        robot.horizon_sample(q, v, used, 1)
        fresh.data = fresh.model.createData()
        fresh.horizon_sample(q, v, new, 1)
        for name in names:
            np.testing.assert_array_equal(getattr(used, name)[1], getattr(new, name)[1], name)


def test_impulse_response_free_and_held(robot: RobotModel, random_states) -> None:
    """A push on the torso: free, it changes the momentum by exactly the impulse (linear,
    and its moment about the CoM); with a sole held, that sole does not move and the
    kinetic energy gained is less than free (a constraint only removes motion)."""
    P = np.array([-3.0, 6.0, 0.5])
    for q, v in random_states[:4]:
        free = robot.impulse_response(q, P, desc.TORSO_FRAME)
        k0, k1 = robot.kinematics(q, v), robot.kinematics(q, v + free)
        torso = robot.frame_placement(q, desc.TORSO_FRAME).translation
        np.testing.assert_allclose(k1.momentum[:3] - k0.momentum[:3], P, atol=1e-9)
        np.testing.assert_allclose(
            k1.momentum[3:] - k0.momentum[3:], np.cross(torso - k0.com, P), atol=1e-9
        )
        held = robot.impulse_response(q, P, desc.TORSO_FRAME, contacts=(desc.LEFT_SOLE,))
        J_sole = k0.frames[desc.LEFT_SOLE].jacobian
        np.testing.assert_allclose(J_sole @ held, 0.0, atol=1e-9)
        J_torso = k0.frames[desc.TORSO_FRAME].jacobian[:3]
        # the work of the impulse, P·Δv_p / 2, is the kinetic energy it adds from rest
        assert 0.0 < P @ (J_torso @ held) < P @ (J_torso @ free)


def test_impulse_response_bad_input(robot: RobotModel) -> None:
    with pytest.raises(ValueError, match="impulse must be a finite"):
        robot.impulse_response(robot.neutral(), np.array([1.0, np.nan, 0.0]), desc.TORSO_FRAME)
    with pytest.raises(ValueError, match="frame 'nose'"):
        robot.impulse_response(robot.neutral(), np.zeros(3), "nose")
