"""IS-MPC baseline: LIP prediction, stability constraint, convergence, controller, MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from jis_gym.gait.config import gait_preset
from jis_gym.gait.footsteps import plan_from_velocity
from jis_gym.ismpc import IsMpc, IsMpcConfig, LipMpc, LipQP, lip_transition, prediction_matrices
from jis_gym.ismpc.controller import smoothed_foot_reference
from jis_gym.ismpc.lip_mpc import build_axis_qp, simulate_lip
from jis_gym.mpc.controller import ControlOutput
from jis_gym.mpc.qp import make_solver
from jis_gym.robot.model import RobotModel
from jis_gym.sim.simulator import SimulationDiverged, Simulator

ETA = float(np.sqrt(9.81 / 0.77))


def _sole_xy_yaw(meas, side: int) -> tuple[float, float, float]:
    rotation = meas.sole_rotations[side]
    x, y = meas.sole_positions[side, :2]
    return float(x), float(y), float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def test_lip_prediction_matches_numerical_integration() -> None:
    rng = np.random.default_rng(3)
    x0 = np.array([0.02, 0.15, -0.03])
    inputs = rng.normal(0.0, 0.3, 10)
    delta = 0.1

    def rhs(t, x):
        u = inputs[min(int(t / delta + 1e-12), len(inputs) - 1)]
        return [x[1], ETA**2 * (x[0] - x[2]), u]

    times = delta * np.arange(1, 11)
    sol = solve_ivp(rhs, (0.0, 1.0), x0, t_eval=times, rtol=1e-11, atol=1e-12, max_step=0.01)
    exact = simulate_lip(ETA, x0, inputs, delta)[1:]
    np.testing.assert_allclose(exact, sol.y.T, atol=1e-7)
    S_x, S_u = prediction_matrices(ETA, delta, 10)
    stacked = np.einsum("jab,b->ja", S_x, x0) + np.einsum("jac,c->ja", S_u, inputs)
    np.testing.assert_allclose(stacked, exact, atol=1e-12)
    A, B = lip_transition(ETA, 0.0)
    np.testing.assert_allclose(A, np.eye(3))
    np.testing.assert_allclose(B, 0.0, atol=1e-15)


def test_stability_constraint_holds_in_the_solution() -> None:
    qp = LipQP.build(ETA)
    x0 = np.array([0.01, 0.05, 0.0])
    ref = np.linspace(0.0, 0.1, 10)
    target = 0.08
    problem = build_axis_qp(qp, x0, ref, ref - 0.05, ref + 0.05, target)
    res = make_solver("daqp").solve(problem)
    assert res.found
    states = simulate_lip(ETA, x0, res.x, qp.delta_t)
    dcm = states[-1, 0] + states[-1, 1] / ETA
    assert dcm == pytest.approx(target, abs=1e-8)
    assert np.all(states[1:, 2] >= ref - 0.05 - 1e-8)
    assert np.all(states[1:, 2] <= ref + 0.05 + 1e-8)


def test_constant_zmp_reference_converges() -> None:
    """With a constant reference (tail = reference), the CoM converges to it."""
    mpc = LipMpc(ETA, control_dt=0.01)
    mpc.reset(np.zeros(2))
    ref = np.array([0.03, -0.02])
    A, B = lip_transition(ETA, 0.01)
    com, vel = np.zeros(2), np.zeros(2)
    C = 10
    for k in range(400):
        res = mpc.step(
            0.01 * k, com, vel, np.repeat(ref[:, None], C, 1),
            np.repeat(ref[:, None] - 0.05, C, 1), np.repeat(ref[:, None] + 0.05, C, 1), ref,
        )  # fmt: skip
        assert res.ok
        com, vel = res.com, res.com_velocity
    np.testing.assert_allclose(com, ref, atol=2e-3)
    np.testing.assert_allclose(vel, 0.0, atol=1e-2)
    np.testing.assert_allclose(mpc.zmp, ref, atol=2e-3)


def test_smoothed_swing_starts_and_ends_at_rest() -> None:
    plan = plan_from_velocity(gait_preset("standard", num_steps=3), (0, 0.1, 0), (0, -0.1, 0))
    foot = plan.footsteps[2].foot
    t0, t1 = plan.footsteps[2].t_start, plan.footsteps[2].t_land
    for t in (t0 + 1e-6, t1 - 1e-6):
        ref = smoothed_foot_reference(plan, foot, t)
        assert np.abs(ref.velocity).max() < 1e-3
    mid = smoothed_foot_reference(plan, foot, 0.5 * (t0 + t1))
    assert mid.position[0, 2] == pytest.approx(plan.config.swing_height_m, abs=1e-9)
    # Velocity is the derivative of the position.
    eps = 1e-6
    tm = t0 + 0.3 * (t1 - t0)
    dp = (smoothed_foot_reference(plan, foot, tm + eps).position
          - smoothed_foot_reference(plan, foot, tm - eps).position) / (2 * eps)  # fmt: skip
    np.testing.assert_allclose(dp, smoothed_foot_reference(plan, foot, tm).velocity, atol=1e-5)


@pytest.fixture(scope="module")
def start():
    sim = Simulator()
    meas = sim.reset()
    plan = plan_from_velocity(
        gait_preset("standard", num_steps=6), _sole_xy_yaw(meas, 0), _sole_xy_yaw(meas, 1)
    )
    return sim, meas, plan, RobotModel()


def test_first_tick_at_rest_solves(start) -> None:
    _, meas, plan, model = start
    ctrl = IsMpc(model, plan, None, meas.q)
    out = ctrl.step(meas.q, meas.v, 0.0)
    assert isinstance(out, ControlOutput)
    assert out.qp_ok, out.qp_status
    assert out.region.contains_f
    assert out.q_ref.shape == (20,) and out.qdot_ref.shape == (20,)
    assert np.abs(out.q_ref - meas.q[7:]).max() < 1e-3
    assert out.predicted_com.shape == (11, 3) and out.predicted_zmp.shape == (10, 2)
    assert ctrl.qp_failures == 0
    ctrl.plan = plan
    with pytest.raises(ValueError):
        ctrl.plan = "not a plan"
    ctrl.reset(meas.q)
    assert ctrl.ticks == 0


def test_holds_the_initial_double_support_in_mujoco(start) -> None:
    """The first second: the weight shifts to the first support foot (the right one)."""
    sim, _, plan, model = start
    meas = sim.reset()
    ctrl = IsMpc(model, plan, IsMpcConfig(), meas.q)
    for _ in range(100):
        out = ctrl.step(meas.q, meas.v, meas.time_s)
        assert out.qp_ok, out.qp_status
        meas = sim.step(out.q_ref, out.qdot_ref)
        assert meas.contact[1] and not meas.other_contact
        assert meas.com[2] > 0.7
    assert meas.com[1] < -0.04
    assert meas.normal_force[1] > 2.0 * meas.normal_force[0]
    assert ctrl.qp_failures == 0


def _walk(sim, plan, model, duration_s: float, config: IsMpcConfig | None = None):
    """Closed loop until ``duration_s`` or a fall.

    Returns:
        ``(steps, fell, meas, ctrl)``: footsteps completed (landed with the robot still up one
        double support later), the fall time or None, the last measurement, the controller.
    """
    meas = sim.reset()
    ctrl = IsMpc(model, plan, config or IsMpcConfig(), meas.q)
    fell = None
    for _ in range(round(duration_s / sim.dt)):
        out = ctrl.step(meas.q, meas.v, meas.time_s)
        try:
            meas = sim.step(out.q_ref, out.qdot_ref)
        except SimulationDiverged:
            fell = meas.time_s
            break
        if meas.com[2] < 0.6 or meas.other_contact:
            fell = meas.time_s
            break
    t_end = meas.time_s if fell is None else fell
    landed = [s.t_land for s in plan.footsteps[2:]]
    steps = sum(t + plan.config.double_support_s <= t_end for t in landed)
    return steps, fell, meas, ctrl


def test_lip_state_blends_measured_and_own_com(start) -> None:
    """K = 0: the tracker's own CoM; K = 1 without filter: the filtered measurement."""
    _, meas, plan, model = start
    kin = model.kinematics(meas.q, meas.v)
    com, vel = kin.com + np.array([0.02, -0.01, 0.0]), kin.com_velocity + 0.1
    for gain, tau, expected in ((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), (0.5, 0.0, 0.5)):
        config = IsMpcConfig(com_feedback_gain=gain, com_feedback_time_constant_s=tau)
        ctrl = IsMpc(model, plan, config, meas.q)
        c, v = ctrl._lip_com_state(com, vel, kin)
        np.testing.assert_allclose(c, kin.com + expected * (com - kin.com), atol=1e-12)
        np.testing.assert_allclose(v, kin.com_velocity + expected * 0.1, atol=1e-12)
    # With the filter, a constant deviation enters as 1 − (1 − h/τ)^n.
    ctrl = IsMpc(model, plan, IsMpcConfig(com_feedback_time_constant_s=0.5), meas.q)
    for _ in range(50):
        c, _ = ctrl._lip_com_state(com, vel, kin)
    np.testing.assert_allclose(c[0] - kin.com[0], 0.02 * (1.0 - 0.98**50), rtol=1e-9)
    with pytest.raises(ValueError):
        IsMpcConfig(com_feedback_gain=-0.1)
    with pytest.raises(ValueError):
        IsMpcConfig(com_feedback_time_constant_s=-1.0)


@pytest.mark.slow
def test_walks_the_standard_gait_in_mujoco(start) -> None:
    """The default IS-MPC walks the (6-step) standard gait to its end in MuJoCo."""
    sim, _, plan, model = start
    steps, fell, meas, ctrl = _walk(sim, plan, model, plan.end_time + 0.5)
    assert fell is None, f"fell at {fell} s after {steps} steps"
    assert steps == plan.num_swings
    assert ctrl.qp_failures == 0
    # Forward progress: the CoM ends between the last two footprints (the plan's 0.3 m
    # steps), within 5 cm of their midpoint.
    last = np.mean([f.position[:2] for f in plan.footsteps[-2:]], axis=0)
    assert np.linalg.norm(meas.com[:2] - last) < 0.05
    assert meas.com[0] > 0.3 * (plan.num_swings - 2)
