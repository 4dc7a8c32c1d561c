"""Rigid sole contacts (``WorldConfig(contact="rigid")``): the contact step's QP, a robot at
rest, a landing, a push inside the friction cone, exact joint accelerations, bad input."""

from __future__ import annotations

import daqp
import mujoco
import numpy as np
import pytest

from jis_gym.robot import description as desc
from jis_gym.sim.rigid_contact import solve_base_velocity
from jis_gym.sim.simulator import Push, Simulator
from jis_gym.sim.world import WorldConfig

RIGID = WorldConfig(actuation="acceleration", contact="rigid", physics_dt_s=0.005)


def _lowest_corner(sim: Simulator) -> float:
    return float(sim._rigid.corner_positions(sim.data)[:, 2].min())


@pytest.fixture
def sim() -> Simulator:
    return Simulator(RIGID)


def test_dual_solution_is_the_primal_qp_minimiser() -> None:
    """``solve_base_velocity`` solves ``min ½ (x − v*)ᵀ M (x − v*)  s.t.  G x ≥ l`` through its
    regularised dual: the same minimiser as daqp on the primal, feasible, with nonnegative
    impulses that vanish on inactive rows, on random feasible problems with more rows than
    unknowns."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        B = rng.normal(size=(6, 6))
        M = B @ B.T + 6 * np.eye(6)
        v_star = rng.normal(size=6)
        G = rng.normal(size=(24, 6))
        lower = G @ rng.normal(size=6) - rng.exponential(size=24)  # feasible
        x, beta, flag = solve_base_velocity(M, v_star, G, lower)
        xp, _, flag_p, _ = daqp.solve(M, -M @ v_star, G, np.full(24, 1e30), lower)
        assert flag >= 1 and flag_p >= 1
        np.testing.assert_allclose(x, xp, atol=1e-6)
        slack = G @ x - lower
        assert slack.min() > -1e-6
        assert beta.min() >= 0.0
        assert np.all(beta[slack > 1e-6] < 1e-9)  # complementarity
        np.testing.assert_allclose(M @ (x - v_star), G.T @ beta, atol=1e-6)  # stationarity


def test_standing_robot_rests_on_its_soles(sim: Simulator) -> None:
    """Zero joint accelerations: nothing moves, the soles carry the weight, half each, and
    the ZMP lies under the CoM."""
    m0 = sim.measure()
    assert abs(_lowest_corner(sim)) < 1e-12
    for _ in range(50):
        m = sim.step(m0.q[7:], joint_acceleration=np.zeros(desc.N_JOINTS))
    assert np.max(np.abs(m.qvel)) < 1e-9
    np.testing.assert_allclose(m.qpos, m0.qpos, atol=1e-9)
    weight = sim.model.body_subtreemass[sim._root] * 9.81
    assert m.normal_force.sum() == pytest.approx(weight, rel=1e-6)
    assert np.all(np.abs(m.normal_force / weight - 0.5) < 0.05)
    np.testing.assert_allclose(m.zmp, m.com[:2], atol=1e-6)
    assert m.contact.all() and not m.other_contact


def test_a_dropped_robot_lands_without_bounce_or_penetration(sim: Simulator) -> None:
    """From 2 cm up the robot falls freely, lands inelastically and stays on the floor."""
    sim.data.qpos[2] += 0.02
    mujoco.mj_forward(sim.model, sim.data)
    q_j = sim.joint_positions()
    landed_at, lowest = None, np.inf
    for _ in range(30):
        m = sim.step(q_j, joint_acceleration=np.zeros(desc.N_JOINTS))
        lowest = min(lowest, _lowest_corner(sim))
        if landed_at is None and m.contact.any():
            landed_at = m.time_s
    assert landed_at == pytest.approx(np.sqrt(2 * 0.02 / 9.81), abs=0.011)
    assert lowest > -1e-9
    assert np.max(np.abs(m.qvel)) < 1e-6  # inelastic: at rest after the impact
    assert abs(_lowest_corner(sim)) < 1e-9


def test_push_inside_the_friction_cone_and_the_support_moves_nothing(sim: Simulator) -> None:
    """A 10-N push from the front neither tips nor slides the acceleration-locked robot; the
    measured ZMP moves back by the push's moment over the weight."""
    q_j = sim.joint_positions()
    sim.set_pushes([Push(angle_deg=0.0, magnitude_n=10.0, start_s=0.0, duration_s=1.0)])
    for _ in range(10):
        m = sim.step(q_j, joint_acceleration=np.zeros(desc.N_JOINTS))
    assert np.max(np.abs(m.qvel)) < 1e-9
    weight = sim.model.body_subtreemass[sim._root] * 9.81
    torso_height = sim.data.xipos[sim._torso][2]
    assert m.zmp[0] - m.com[0] == pytest.approx(-10.0 * torso_height / weight, abs=1e-6)


def test_joints_follow_their_accelerations_and_the_soles_stay_put(sim: Simulator) -> None:
    """Swinging the arms and chest: every joint velocity changes by exactly u Δt per step,
    and the loaded soles neither slip nor lift."""
    m0 = sim.measure()
    k = np.arange(desc.N_JOINTS)
    qdot_expected = np.zeros(desc.N_JOINTS)
    for i in range(40):
        u = 0.8 * np.sin(0.3 * i + k) * (k < 8)
        qdot_expected = qdot_expected + sim.config.control_dt_s * u
        m = sim.step(m0.q[7:], joint_acceleration=u)
    np.testing.assert_allclose(m.v[6:], qdot_expected, atol=1e-9)
    np.testing.assert_allclose(m.sole_positions, m0.sole_positions, atol=1e-6)
    assert m.contact.all()


def test_rigid_contact_bad_input() -> None:
    with pytest.raises(ValueError, match="contact must be one of"):
        WorldConfig(actuation="acceleration", contact="hard")
    with pytest.raises(ValueError, match="needs actuation='acceleration'"):
        WorldConfig(contact="rigid")
    with pytest.raises(ValueError, match=r"physics_dt_s must be in \[0.0001, 0.005\]"):
        WorldConfig(actuation="acceleration", physics_dt_s=0.01)
    WorldConfig(actuation="acceleration", contact="rigid", physics_dt_s=0.01)  # DART's step
    sim = Simulator(RIGID)
    with pytest.raises(ValueError, match="joint_acceleration is required"):
        sim.step(sim.joint_positions())
