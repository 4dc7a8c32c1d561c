"""Closed-loop JIS-MPC: on its own prediction model, and in MuJoCo from rest."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.gait.config import gait_preset
from jis_gym.gait.footsteps import plan_from_velocity
from jis_gym.gait.zmp import zmp_bounds
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.controller import JisMpc
from jis_gym.robot import description as desc
from jis_gym.robot.model import RobotModel
from jis_gym.setups import loop_setup
from jis_gym.sim.simulator import Push, Simulator


def _push(angle_deg: float, magnitude_n: float = 60.0) -> Push:
    """The paper's push (Section VII-C): 0.1 s at t = 3 s."""
    return Push(angle_deg=angle_deg, magnitude_n=magnitude_n, start_s=3.0, duration_s=0.1)


def _sole_xy_yaw(meas, side: int) -> tuple[float, float, float]:
    rotation = meas.sole_rotations[side]
    x, y = meas.sole_positions[side, :2]
    return float(x), float(y), float(np.arctan2(rotation[1, 0], rotation[0, 0]))


@pytest.fixture(scope="module")
def start():
    """The servo setup's world at rest and the 4-step standard plan from its soles."""
    sim = Simulator(loop_setup("servo").world)
    meas = sim.reset()
    gait = gait_preset("standard", num_steps=4)
    plan = plan_from_velocity(gait, _sole_xy_yaw(meas, 0), _sole_xy_yaw(meas, 1))
    return sim, meas, plan


@pytest.mark.slow
def test_walks_on_its_own_prediction_model(start) -> None:
    """Integrating the MPC's own accelerations, it walks 4 steps: QPs solved, ZMP in the box."""
    _, meas, plan = start
    model = RobotModel()
    ctrl = JisMpc(model, plan, MPCConfig(), meas.q)
    q, v, h = meas.q.copy(), meas.v.copy(), ctrl.control_dt
    ticks = int(4.0 / h)
    zmp_ok = 0
    for k in range(ticks):
        out = ctrl.step(q, v, k * h)
        assert out.qp_ok, f"QP failed at t = {k * h:.2f} s: {out.qp_status}"
        lo = np.array([b[0] for b in zmp_bounds(plan, np.array([k * h]))[0::2]])
        hi = np.array([b[0] for b in zmp_bounds(plan, np.array([k * h]))[1::2]])
        zmp = out.predicted_zmp[0]
        zmp_ok += bool(np.all(zmp >= lo - 1e-6) and np.all(zmp <= hi + 1e-6))
        q, v = ctrl.model_state
    kin = model.kinematics(q, v)
    assert zmp_ok == ticks
    assert kin.com[0] > 0.6  # the CoM has travelled with the plan (2 strides at 0.3 m/s)
    assert abs(kin.com[2] - 0.77) < 0.05
    assert ctrl.qp_failures == 0


def _long_step_on_the_model(start, until_s: float, **config) -> tuple[JisMpc, float | None, float]:
    """The long-step gait (1-m swings) on the MPC's own prediction model, from the measured
    start, in the paper setup's contact set (``MPCConfig()``'s; ``config`` changes it).
    Returns the controller, the time of the first QP failure (None) and the smallest knee
    angle reached before it."""
    sim, meas, _ = start
    gait = gait_preset("long-step", num_steps=6)
    plan = plan_from_velocity(gait, _sole_xy_yaw(meas, 0), _sole_xy_yaw(meas, 1))
    model = RobotModel()
    cfg = loop_setup("paper").mpc_config(com_height=gait.com_height_m, **config)
    ctrl = JisMpc(model, plan, cfg, meas.q)
    knees = [7 + desc.ACTUATED_JOINTS.index(n) for n in ("L_KNEE_P", "R_KNEE_P")]
    q, v, h = meas.q.copy(), meas.v.copy(), ctrl.control_dt
    knee_min = np.inf
    for k in range(int(round(until_s / h))):
        out = ctrl.step(q, v, k * h)
        if not out.qp_ok:
            return ctrl, k * h, knee_min
        q, v = ctrl.model_state
        knee_min = min(knee_min, float(q[knees].min()))
    return ctrl, None, knee_min


@pytest.mark.slow
def test_long_step_on_the_model_needs_the_contact_sampled_as_written(start) -> None:
    """The long-step gait with the paper's weights on the prediction model: with (17) sampled
    at t_{k+j} (as written, and as the reference implementation does) the first 1-m swing is
    planned with moderate accelerations and every QP is solved; holding the rear sole over the
    whole interval of its lift-off (contact_sampling="interval") makes it catch up with the
    linear swing reference within one sample, and the QP fails at the 2-s lift-off. Without
    the joint limits (16) the stance knee is driven through its singularity (q = 0) and the
    QP fails, the paper's ablation."""
    ctrl, failed_at, _ = _long_step_on_the_model(start, 3.0, contact_sampling="sample")
    assert failed_at is None
    assert np.abs(ctrl.solution[:, 6:]).max() < 60.0  # rad/s², over the whole horizon
    _, failed_at, _ = _long_step_on_the_model(start, 2.5, contact_sampling="interval")
    assert failed_at is not None and 2.0 <= failed_at < 2.3
    _, failed_at, knee_min = _long_step_on_the_model(
        start, 2.5, contact_sampling="sample", joint_limits=False
    )
    assert failed_at is not None and failed_at < 2.3
    assert knee_min < 0.0  # past straight, below the knee's lower limit 0.012 rad


def test_holds_the_initial_double_support_in_mujoco(start) -> None:
    """In MuJoCo, with the servo setup's loop (position servos, the MPC from its own state),
    the first second (ZMP moving to the first support foot) is tracked."""
    sim, meas, plan = start
    sim.reset()
    ctrl = JisMpc(RobotModel(), plan, loop_setup("servo").mpc, meas.q)
    y_com = []
    for _ in range(100):
        out = ctrl.step(meas.q, meas.v, meas.time_s)
        assert out.qp_ok, out.qp_status
        assert out.region.contains_f
        meas = sim.step(out.q_ref, out.qdot_ref)
        # The left sole unloads as the ZMP reaches the right foot near the end.
        assert meas.contact[1] and not meas.other_contact
        assert meas.contact[0] or meas.time_s > 0.7
        y_com.append(meas.com[1])
    # The CoM has moved towards the first support foot (the right one, y < 0).
    assert y_com[-1] < -0.04


@pytest.mark.slow
def test_walks_four_steps_in_mujoco() -> None:
    """Closed loop in MuJoCo through the position servos (setup="servo", the MPC from its
    own state): the standard gait's 4-step plan is walked to its end."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    result = run_scenario(
        ScenarioConfig(gait="standard", gait_config={"num_steps": 4}, setup="servo")
    )
    m = result.metrics
    assert m["success"], m
    assert m["fell_at_s"] is None
    assert m["steps_completed"] == 4
    assert m["qp_failures"] == 0
    # The plan's last footprints are 2.5 step lengths (0.75 m) ahead of the first ones: two
    # full steps and the half stop step.
    assert m["distance_m"] == pytest.approx(0.75, abs=0.075)


@pytest.mark.slow
def test_paper_loop_walks_on_the_measured_state_in_mujoco() -> None:
    """The paper's loop (setup="paper"): joints realise the MPC's accelerations exactly and
    every prediction starts from the measured state; the 4-step standard gait is walked to
    its end without a QP failure."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    config = ScenarioConfig(gait="standard", gait_config={"num_steps": 4}, setup="paper")
    assert config.mpc.feedback == "measured" and config.world.actuation == "acceleration"
    result = run_scenario(config)
    m = result.metrics
    assert m["success"], m
    assert m["qp_failures"] == 0
    assert m["zmp_inside_fraction"] > 0.99
    assert m["distance_m"] == pytest.approx(0.75, abs=0.075)  # 2.5 step lengths


@pytest.mark.slow
def test_paper_loop_with_both_feet_held_in_double_support_falls() -> None:
    """The same loop with (17) on both soles in double support, as the paper's text has it, and
    without the touch-down rows, falls in the fourth single support (README, Deviations 1): a
    sole that lands late or tilted is frozen there, and the planned ZMP moves onto a foot
    that carries no load. (Measured with (17) held over the sampling interval; sampled as
    written, the same loop walks these 4 steps and falls at 7.05 s in the 15-step gait.)"""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    both = {"double_support_contact": "both", "touchdown_constraint": False,
            "contact_sampling": "interval", "relanding_tilt_rad": 0.0}  # fmt: skip
    result = run_scenario(ScenarioConfig(gait="standard", gait_config={"num_steps": 4},
                                         setup="paper", mpc=both))  # fmt: skip
    assert not result.metrics["success"]
    assert result.metrics["fell_at_s"] < 4.5 and result.metrics["steps_completed"] <= 3


@pytest.mark.slow
def test_paper_loop_walks_the_short_step_gait_with_the_touchdown_rows() -> None:
    """The short-step gait (0.4-s swings, 0.2-s double supports) in the paper's loop: with the
    touch-down rows (the contact condition (2) at a support phase's first sample) it walks
    its 6-step plan; without them the sole that lands late starts its single support
    tilted, (17) holds it on its edge, and the robot falls (README, Deviations 1). (Measured
    with (17) held over the sampling interval; sampled as written, the setup's default, these
    6 steps are walked without the touch-down rows too.)"""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    base = {"gait": "short-step", "gait_config": {"num_steps": 6}, "setup": "paper"}
    walk = run_scenario(ScenarioConfig(**base)).metrics
    assert walk["success"], walk
    assert walk["qp_failures"] == 0
    assert walk["torso_pitch_max_deg"] < 30.0
    no_touchdown = {"touchdown_constraint": False, "contact_sampling": "interval",
                    "relanding_tilt_rad": 0.0}  # fmt: skip
    fall = run_scenario(ScenarioConfig(**base, mpc=no_touchdown)).metrics
    assert not fall["success"]


@pytest.mark.slow
def test_paper_loop_walks_long_steps_with_tilted_soles_landed_again() -> None:
    """The long-step gait (1-m swings) in the paper's loop: with (17) sampled as written and
    a held sole that the measured ZMP has rolled onto an edge landed again
    (MPCConfig.relanding_tilt_rad, the setup's default), it is still walking at 4 s (third
    swing); with the edge left to (17) it falls in the second swing (README, Deviations 1)."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    base = {"gait": "long-step", "gait_config": {"num_steps": 6}, "setup": "paper",
            "max_duration_s": 4.0}  # fmt: skip
    walk = run_scenario(ScenarioConfig(**base)).metrics
    assert walk["success"], walk
    assert walk["qp_failures"] == 0
    fall = run_scenario(ScenarioConfig(**base, mpc={"relanding_tilt_rad": 0.0})).metrics
    assert not fall["success"] and fall["fell_at_s"] < 3.0


@pytest.mark.slow
def test_paper_loop_walks_the_long_step_and_fails_without_joint_limits() -> None:
    """The paper's experiment 2 in its loop: the 15-step long-step plan (0.5 m/s, z_c =
    0.76 m) is walked to its end without a QP failure on the default floor, and without
    joint limits it fails in the first 1-m swing; on a floor of friction 0.8 (a stiffer
    normal contact in MuJoCo's pyramidal cones, README Deviations 1) the 6-step plan walks
    too. Until the prediction started from the filtered CoM (README Deviations 1) it fell
    in the 10th single support on the default floor."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    walk = run_scenario(ScenarioConfig(gait="long-step", setup="paper")).metrics
    assert walk["success"] and walk["completed_plan"], walk
    assert walk["qp_failures"] == 0 and walk["steps_completed"] == 15
    assert walk["max_joint_limit_violation_rad"] == 0.0
    base = {"gait": "long-step", "gait_config": {"num_steps": 6}, "setup": "paper"}
    ablation = run_scenario(ScenarioConfig(**base, mpc={"joint_limits": False})).metrics
    assert not ablation["success"] and ablation["fell_at_s"] < 3.0
    floor = run_scenario(ScenarioConfig(**base, world={"friction": 0.8})).metrics
    assert floor["success"] and floor["qp_failures"] == 0 and floor["steps_completed"] == 6


def test_a_sample_on_a_lift_off_still_holds_the_sole() -> None:
    """Contact phases are closed for (17): on a tick whose samples fall on the gait's events
    (the clock summed from 10-ms ticks), the sample at a lift-off instant holds the lifting
    sole at rest and the next one frees it. In the ``paper`` setup ((17) sampled as written,
    on the support foot in double support) the sole that landed at 1.7 s is held from the
    start of its single support at 2.0 s, that sample included."""
    from jis_gym.evaluation.scenario import ScenarioConfig, start_closed_loop
    from jis_gym.gait.footsteps import FOOT_ORDER

    _, m, plan, ctl = start_closed_loop(ScenarioConfig(gait="standard", setup="paper"))
    mpc = ctl.mpc
    captured = {}
    task_state = mpc._task_state

    def spy(*args, **kwargs):
        captured["ts"] = task_state(*args, **kwargs)
        return captured["ts"]

    mpc._task_state = spy
    t = float(np.cumsum(np.full(150, 0.01))[-1])  # 1.5 s as the simulator's clock reads it
    mpc.step(m.q, m.v, t)
    contact = captured["ts"].contact  # rows: samples t + j δ, j = 1..C
    lifting = FOOT_ORDER.index(plan.footsteps[3].foot)  # the support from 1 s, lifts at 2 s
    assert plan.t_start[3] == pytest.approx(t + 0.5)
    assert contact[:5, lifting].all() and not contact[5:, lifting].any()
    landing = FOOT_ORDER.index(plan.footsteps[2].foot)  # swings 1.0-1.7 s, stance from 2 s
    assert plan.t_land[2] == pytest.approx(t + 0.2)
    assert not contact[:4, landing].any() and contact[4:, landing].all()


def test_heading_correction_turns_about_the_soles_in_contact() -> None:
    """turn_towards_heading: the yaw error shrinks by the given fraction, roll and pitch are
    kept, and the soles in contact do not move (the turn pivots about them)."""
    import pinocchio as pin

    from jis_gym.mpc.controller import turn_towards_heading
    from jis_gym.robot import description as desc

    model = RobotModel()
    plan = plan_from_velocity(gait_preset("standard", num_steps=3), (0, 0.1, 0), (0, -0.1, 0))
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(model.model)
    q[:3] = rng.normal(size=3)
    R = pin.Quaternion(q[6], *q[3:6]).toRotationMatrix()
    q_meas = q.copy()
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, 0.4) @ R)
    q_meas[3:7] = [quat.x, quat.y, quat.z, quat.w]
    for t in (0.5, 1.3):  # double support, then single support on the right sole
        q_new = turn_towards_heading(model, plan, q, q_meas, t, 0.25)
        R_new = pin.Quaternion(q_new[6], *q_new[3:6]).toRotationMatrix()
        np.testing.assert_allclose(pin.log3(R_new @ R.T), [0.0, 0.0, 0.1], atol=1e-12)
        flags = plan.contact_flags([t])[0]
        names = [n for n, c in zip(desc.SOLE_FRAMES, flags, strict=True) if c]

        before, after = (
            np.mean([model.frame_placement(qq, n).translation for n in names], axis=0)
            for qq in (q, q_new)
        )
        np.testing.assert_allclose(after, before, atol=1e-12)
        np.testing.assert_array_equal(q_new[7:], q[7:])


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 180.0, 270.0])
def test_paper_loop_recovers_from_60_n_pushes(angle) -> None:
    """The paper's experiment 4: 60 N for 0.1 s at t = 3 s, 0.2 m/s, from the front, behind
    and the right. With the measured state fed back (setup="paper") the MPC reacts and the
    8-step plan is walked to its end (the servo setup, whose MPC does not see the CoM
    disturbance, falls from behind at 7.2 s). From the left see the next test."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    config = ScenarioConfig(gait="push-recovery", gait_config={"num_steps": 8}, setup="paper",
                            push=_push(angle))  # fmt: skip
    m = run_scenario(config).metrics
    assert m["success"], m
    assert m["steps_completed"] == 8


@pytest.mark.slow
def test_60_n_from_the_left_holds_on_the_model_not_from_the_measured_state() -> None:
    """60 N from the left, as the right foot lifts off: on its own prediction model (rigid
    contacts) the MPC with the fixed plan absorbs it from the state of the gait walked there
    (the LIP bound of its box from that state is 72 N); from the state MuJoCo measures at
    the push, whose lateral DCM is shorter (2.1 cm before fdbdc80; late touch-down, README
    Deviations 9), it does not, and the MuJoCo loop falls."""
    from jis_gym.evaluation.scenario import ScenarioConfig, push_on_model, run_scenario

    config = ScenarioConfig(gait="push-recovery", gait_config={"num_steps": 8}, setup="paper",
                            push=_push(90.0))  # fmt: skip
    assert push_on_model(config, "model") is None
    failed = push_on_model(config, "mujoco")
    assert failed is not None and failed < 3.5
    m = run_scenario(config).metrics
    assert not m["success"] and m["fell_at_s"] < 4.0, m


@pytest.mark.slow
def test_on_rigid_contacts_the_paper_loop_walks_and_still_falls_from_the_left() -> None:
    """With rigid sole contacts at DART's 10-ms step, as in the paper's simulation, the
    paper loop walks the standard gait and absorbs 60 N from behind, but 60 N from the left
    still falls before 4 s, as on MuJoCo's soft contacts: that failure is not the floor's
    compliance (README Deviations 9)."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    rigid = {"setup": "paper", "world": {"contact": "rigid", "physics_dt_s": 0.01}}
    walk = run_scenario(
        ScenarioConfig(gait="standard", gait_config={"num_steps": 6}, **rigid)
    ).metrics
    assert walk["success"] and walk["qp_failures"] == 0, walk
    for angle, survives in ((180.0, True), (90.0, False)):
        push = ScenarioConfig(gait="push-recovery", gait_config={"num_steps": 8},
                              push=_push(angle), **rigid)  # fmt: skip
        m = run_scenario(push).metrics
        assert m["success"] is survives, (angle, m)
    assert m["fell_at_s"] < 4.0, m


def test_contact_sampling_is_validated() -> None:
    with pytest.raises(ValueError, match="contact_sampling"):
        MPCConfig(contact_sampling="both-ends")


def test_mpc_defaults_are_the_paper_loop() -> None:
    """``MPCConfig()`` closes the paper's loop; the servo setup changes exactly its loop
    settings (feedback and contact handling)."""
    from jis_gym.config import changed_fields

    paper = MPCConfig()
    assert paper == loop_setup("paper").mpc
    assert paper.feedback == "measured" and paper.double_support_contact == "support"
    assert paper.touchdown_constraint and paper.contact_sampling == "sample"
    assert paper.relanding_tilt_rad == pytest.approx(0.007) and paper.zmp_height == "constant"
    assert changed_fields(loop_setup("servo").mpc, paper) == {
        "feedback": "internal", "touchdown_constraint": False, "double_support_contact": "both",
        "contact_sampling": "interval", "relanding_tilt_rad": 0.0,
    }  # fmt: skip
    for removed in ("lag_compensation_s", "servo_lead_s"):
        with pytest.raises(TypeError):
            MPCConfig(**{removed: 0.0})
    with pytest.raises(ValueError, match="feedback"):
        MPCConfig(feedback="hybrid")
