"""Turning: the vertical angular momentum of a turn as the reference of ``l``, and
omnidirectional walking at the defaults."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from jis_gym.mpc.controller import rigid_turn_velocity


def test_rigid_turn_velocity_turns_every_frame_about_the_com_vertical(robot) -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = pin.randomConfiguration(robot.model)
        q[:3] = rng.normal(size=3)
        com = robot.kinematics(q, np.zeros(robot.model.nv)).com
        kin = robot.kinematics(q, rigid_turn_velocity(q, com))
        assert np.allclose(kin.com_velocity, 0.0, atol=1e-12)
        for frame in kin.frames.values():
            twist = frame.jacobian @ rigid_turn_velocity(q, com)
            assert np.allclose(twist[3:], [0.0, 0.0, 1.0], atol=1e-12)
            # A point turning about the vertical through the CoM: v = e_z × (p − c).
            assert np.allclose(twist[:3], np.cross([0, 0, 1.0], frame.position - com))
        assert kin.momentum[5] > 0.0  # l_z = I_zz ω with I_zz > 0


def test_turning_momentum_is_zero_on_a_straight_plan_and_follows_a_turn() -> None:
    from jis_gym.evaluation.scenario import ScenarioConfig, start_closed_loop

    for yaw_rate in (0.0, 0.3):
        config = ScenarioConfig(gait="velocity", gait_config={"yaw_rate_rps": yaw_rate})
        _, m, plan, controller = start_closed_loop(config)
        mpc = controller.mpc
        kin0 = mpc.model.kinematics(m.q, m.v)
        steps = np.full(mpc.C, yaw_rate * mpc.config.delta_t)
        reference = mpc._turning_momentum(kin0, m.q, steps)
        if yaw_rate == 0.0:
            assert reference is None
            # The first swings' alignment of the measured sole yaws to the plan's heading
            # (steps of about 1e-5 rad) is not a turn either.
            assert mpc._turning_momentum(kin0, m.q, np.full(mpc.C, 1e-5)) is None
            continue
        i_zz = kin0.centroidal_matrix[5] @ rigid_turn_velocity(m.q, kin0.com)
        assert 0.5 < i_zz < 5.0  # kg m², HRP-4 standing
        assert np.allclose(reference[:, 2], i_zz * yaw_rate)
        assert np.all(reference[:, :2] == 0.0)


#: A few points of evaluation/omnidirectional.py's grid (docs/deviations.md, 14).
OMNI_POINTS = [(0.1, 0.05, 0.0), (0.0, 0.0, 0.3), (0.2, 0.1, -0.3), (0.4, -0.1, 0.3)]


@pytest.mark.slow
@pytest.mark.parametrize(("vx", "vy", "wz"), OMNI_POINTS)
def test_velocity_commands_walk_15_steps_at_the_defaults(vx, vy, wz) -> None:
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario

    config = ScenarioConfig(gait="velocity", gait_config={
        "velocity_mps": vx, "lateral_velocity_mps": vy, "yaw_rate_rps": wz})  # fmt: skip
    m = run_scenario(config).metrics
    assert m["success"] and m["steps_completed"] == 15, m["fall_reason"]
    assert abs(m["heading_error_deg"]) < 5.0


def test_step_timing_rule_keeps_the_step_length_above_the_nominal_speed() -> None:
    """The IS-MPC planner's heuristic with α = 0: T = T̄ v̄ / |v| above v̄, clamped."""
    from jis_gym.gait.config import StepTimingRule, velocity_gait

    rule = StepTimingRule()
    assert rule.step_duration(0.0) == rule.step_duration(0.3) == 1.0
    assert rule.step_duration(-0.4) == pytest.approx(0.75)
    assert rule.step_duration(0.9) == pytest.approx(0.6)  # T_min, the short step's
    assert rule.phases(0.4) == (0.52, 0.23)
    slow = velocity_gait(0.2, 0.1, 0.3)  # at or below 0.3 m/s: the standard gait's timing
    assert (slow.single_support_s, slow.double_support_s) == (0.7, 0.3)
    fast = velocity_gait(0.4, 0.1, -0.3)  # |v| = 0.412 m/s
    assert (fast.single_support_s, fast.double_support_s) == (0.51, 0.22)
    assert velocity_gait(0.4, timing=None).single_support_s == 0.7
    assert velocity_gait(0.4, single_support_s=0.6).single_support_s == 0.6
    alpha = StepTimingRule(alpha_mps=0.2)  # softer: 1 - 0.1 / 0.6
    assert alpha.step_duration(0.4) == pytest.approx(0.83)
    with pytest.raises(ValueError, match="timing.min_step_s"):
        StepTimingRule(min_step_s=1.5)
    with pytest.raises(ValueError, match="timing.single_support_fraction"):
        StepTimingRule(single_support_fraction=1.0)
