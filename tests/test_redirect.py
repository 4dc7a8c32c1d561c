"""Swings redirected in flight keep a continuous reference (jis_gym.gait.swing.redirect_swing)."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.gait import foot_reference
from jis_gym.gait.config import gait_preset
from jis_gym.gait.footsteps import plan_from_velocity
from jis_gym.gait.swing import feet_pose_reference, redirect_swing


@pytest.fixture(scope="module")
def plan():
    return plan_from_velocity(gait_preset("standard"), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0))


def _mid_swing(plan, fraction=0.5):
    j = 3
    t = plan.t_start[j] + fraction * (plan.t_land[j] - plan.t_start[j])
    return j, float(t), plan[j].foot


@pytest.mark.parametrize("advance", [0.0, 0.1, -0.1])
def test_redirect_keeps_position_and_velocity_and_lands_on_target(plan, advance):
    j, t, foot = _mid_swing(plan)
    moved = plan.adjusted({k: (0.05, -0.03) for k in range(j, len(plan))}, t=t)
    if advance:
        moved = moved.retimed(advance, t=t)
    jumped = foot_reference(moved, foot, np.array([t])).position[0]
    before = foot_reference(plan, foot, np.array([t]))
    assert np.linalg.norm(jumped - before.position[0]) > 1e-3  # without redirect: a jump
    smooth = redirect_swing(plan, moved, t)
    eps = 1e-6
    after = foot_reference(smooth, foot, np.array([t, t + eps]))
    np.testing.assert_allclose(after.position[0], before.position[0], atol=1e-12)
    np.testing.assert_allclose(after.velocity[0], before.velocity[0], atol=1e-9)
    np.testing.assert_allclose(after.yaw[0], before.yaw[0], atol=1e-12)
    # The derivatives are those of the position (finite differences).
    np.testing.assert_allclose(
        (after.position[1] - after.position[0]) / eps, after.velocity[0], atol=1e-4
    )
    # Lands on the new footprint at the new time, with the path's own end velocity.
    t_land = float(smooth.t_land[j])
    end = foot_reference(smooth, foot, np.array([t_land - 1e-9]))
    np.testing.assert_allclose(end.position[0], smooth.positions[j], atol=1e-6)
    bare = foot_reference(moved, foot, np.array([t_land - 1e-9]))
    np.testing.assert_allclose(end.velocity[0], bare.velocity[0], atol=1e-5)


def test_pose_reference_matches_full_reference(plan):
    j, t, foot = _mid_swing(plan, 0.3)
    smooth = redirect_swing(plan, plan.adjusted({j: (0.04, 0.02)}, t=t), t)
    times = np.linspace(t, float(smooth.t_land[j]) + 0.2, 17)
    position, yaw = feet_pose_reference(smooth, times)
    side = 0 if foot == "left" else 1
    full = foot_reference(smooth, foot, times)
    np.testing.assert_allclose(position[side], full.position, atol=1e-12)
    np.testing.assert_allclose(yaw[side], full.yaw, atol=1e-12)


def test_redirect_twice_stays_continuous(plan):
    j, t, foot = _mid_swing(plan, 0.3)
    first = redirect_swing(plan, plan.adjusted({j: (0.04, 0.0)}, t=t), t)
    t2 = t + 0.1
    second = redirect_swing(first, first.adjusted({j: (-0.06, 0.02)}, t=t2), t2)
    a = foot_reference(first, foot, np.array([t2]))
    b = foot_reference(second, foot, np.array([t2]))
    np.testing.assert_allclose(b.position, a.position, atol=1e-12)
    np.testing.assert_allclose(b.velocity, a.velocity, atol=1e-9)


def test_no_swing_in_progress_or_same_path_returns_the_plan(plan):
    t_ds = float(plan.t_start[2]) - 0.05  # initial double support
    moved = plan.adjusted({2: (0.02, 0.0)}, t=t_ds)
    assert redirect_swing(plan, moved, t_ds) is moved
    j, t, _ = _mid_swing(plan)
    assert redirect_swing(plan, plan, t) is plan


def test_residual_apply_equals_adjusted_then_retimed(plan):
    """The env's one-pass residual (jis_gym.envs.action._apply) is the plan's own
    adjusted + retimed, bit for bit."""
    from jis_gym.envs.action import AppliedResidual, _apply

    j, t, _ = _mid_swing(plan, 0.4)
    for advance in (0.0, 0.08, -0.1):
        r = AppliedResidual(j, (0.03, -0.02), advance, (0.01, 0.02))
        offsets = {k: (0.03 + (0.01 if k > j else 0.0), -0.02 + (0.02 if k > j else 0.0))
                   for k in range(j, len(plan))}  # fmt: skip
        expected = plan.adjusted(offsets, t=t)
        if advance:
            expected = expected.retimed(advance, t=t)
        got = _apply(plan, r, t)
        assert got.footsteps == expected.footsteps
