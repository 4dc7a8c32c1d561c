"""Gait references: footstep plans, swing-foot trajectories, moving ZMP box, anticipative tail."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jis_gym.gait import (
    GAIT_PRESETS,
    GaitConfig,
    ZmpPreview,
    anticipative_tail,
    anticipative_tails,
    foot_reference,
    gait_preset,
    plan_from_velocity,
    tail_weights,
    torso_yaw_reference,
    zmp_bounds,
    zmp_reference,
)
from jis_gym.gait.footsteps import FootstepPlan, wrap_angle
from jis_gym.gait.swing import feet_pose_reference, feet_reference

#: Our HRP-4's initial soles, (x, y, yaw).
LEFT_SOLE = (0.0, 0.10, 0.0)
RIGHT_SOLE = (0.0, -0.10, 0.0)
ETA = np.sqrt(9.81 / 0.77)


def make_plan(**changes: object) -> FootstepPlan:
    return plan_from_velocity(GaitConfig(**changes), LEFT_SOLE, RIGHT_SOLE)


@pytest.fixture(scope="module")
def plan() -> FootstepPlan:
    return make_plan()


@pytest.fixture(scope="module")
def turning_plan() -> FootstepPlan:
    return make_plan(yaw_rate_rps=0.2, lateral_velocity_mps=0.05, num_steps=12)


def dense_times(plan: FootstepPlan, dt: float = 1e-3) -> np.ndarray:
    return np.arange(plan.start_time - 0.5, plan.end_time + 0.5, dt)


def in_frame_of(plan: FootstepPlan, j: int, k: int) -> np.ndarray:
    """Position of footprint k in the sole frame of footprint j (x, y)."""
    yaw = plan.yaws[j]
    c, s = np.cos(yaw), np.sin(yaw)
    d = plan.positions[k, :2] - plan.positions[j, :2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


# --------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("velocity_mps", 1.5),
        ("lateral_velocity_mps", -0.9),
        ("yaw_rate_rps", 2.0),
        ("single_support_s", 0.0),
        ("double_support_s", -0.1),
        ("num_steps", 0),
        ("foot_separation_m", 0.0),
        ("swing_height_m", 0.0),
        ("com_height_m", 3.0),
        ("zmp_box_m", (0.1, -0.1)),
        ("initial_double_support_s", 0.0),
        ("final_double_support_s", float("nan")),
        ("first_support", "middle"),
    ],
)
def test_bad_config_value_raises_naming_field(field: str, value: object) -> None:
    """An out-of-range field raises ValueError whose message names the field."""
    with pytest.raises(ValueError, match=field.replace("[", r"\[")):
        GaitConfig(**{field: value})


def test_config_is_frozen() -> None:
    """GaitConfig cannot be mutated."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        GaitConfig().velocity_mps = 1.0  # type: ignore[misc]


def test_presets_match_paper_gaits() -> None:
    """The presets carry the speeds, timings and CoM heights of Section VII."""
    assert gait_preset("standard") == GaitConfig()
    assert gait_preset("standard").step_duration_s == pytest.approx(1.0)
    long = gait_preset("long-step")
    assert (long.velocity_mps, long.com_height_m) == (0.5, 0.76)
    short = gait_preset("short-step")
    assert (short.single_support_s, short.double_support_s) == (0.4, 0.2)
    assert gait_preset("push-recovery").velocity_mps == 0.2
    assert set(GAIT_PRESETS) == {"standard", "long-step", "short-step", "push-recovery"}


def test_unknown_preset_lists_valid_names() -> None:
    """An unknown preset name raises ValueError listing the valid names."""
    with pytest.raises(ValueError, match="standard.*long-step.*short-step.*push-recovery"):
        gait_preset("moonwalk")


# --------------------------------------------------------------------------------------
# Footstep plan
# --------------------------------------------------------------------------------------
def test_average_speed_matches_command(plan: FootstepPlan) -> None:
    """Over the walking part the footprints advance at the commanded speed (1 %)."""
    first, last = 2, plan.num_swings - 1  # landings of the first and of the last full step
    distance = plan.positions[last, 0] - plan.positions[first, 0]
    duration = plan.t_land[last] - plan.t_land[first]
    assert distance / duration == pytest.approx(plan.config.velocity_mps, rel=1e-2)


@pytest.mark.parametrize("fraction", [0.5, 1.0, 0.0])
def test_stop_steps(fraction) -> None:
    """The last advancing step is ``stop_step_fraction`` of a step long (half, as the
    reference implementation's halved speed command), and the closing swing lands beside
    the other foot."""
    config = dataclasses.replace(gait_preset("long-step"), stop_step_fraction=fraction)
    plan = plan_from_velocity(config, (0.0, 0.1, 0.0), (0.0, -0.1, 0.0))
    x = plan.positions[:, 0]
    step = config.velocity_mps * config.step_duration_s
    np.testing.assert_allclose(np.diff(x[2:-2]), step, atol=1e-9)  # the full steps
    assert x[-2] - x[-3] == pytest.approx(fraction * step, abs=1e-9)
    assert x[-1] == pytest.approx(x[-2], abs=1e-9)
    assert plan.positions[-1, 1] == pytest.approx(-plan.positions[-2, 1], abs=1e-9)
    with pytest.raises(ValueError, match="stop_step_fraction"):
        dataclasses.replace(config, stop_step_fraction=1.5)


def test_footsteps_alternate_feet_left_first(plan: FootstepPlan) -> None:
    """Footprints alternate feet, and the left foot swings first by default."""
    feet = [step.foot for step in plan.footsteps]
    assert feet[0] == "left" and feet[1] == "right"
    assert all(a != b for a, b in zip(feet, feet[1:], strict=False))
    assert len(plan) == plan.config.num_steps + 2


def test_feet_never_cross_in_local_frame(turning_plan: FootstepPlan) -> None:
    """Seen from each footprint, the next one lies on the correct side (turning, sideways)."""
    for j in range(1, len(turning_plan) - 1):
        lateral = in_frame_of(turning_plan, j, j + 1)[1]
        expected_sign = 1.0 if turning_plan[j + 1].foot == "left" else -1.0
        assert expected_sign * lateral > 0.5 * turning_plan.config.foot_separation_m


def test_step_length_is_v_times_T_except_half_steps(plan: FootstepPlan) -> None:
    """Footprints are v·T apart, the last advancing one f·v·T (the stop step); the first
    swing moves its foot by half a stride, the two stop swings by (1 + f) and f steps."""
    length = plan.config.velocity_mps * plan.config.step_duration_s
    f = plan.config.stop_step_fraction
    x = plan.positions[:, 0]
    advances = np.diff(x[1:])  # between consecutive footprints, from the first support
    np.testing.assert_allclose(advances[:-2], length, atol=1e-12)
    assert advances[-2] == pytest.approx(f * length, abs=1e-12)
    assert advances[-1] == pytest.approx(0.0, abs=1e-12)  # closing swing: side by side
    strides = x[2:] - x[:-2]  # swing-foot displacement of each swing
    assert strides[0] == pytest.approx(length, abs=1e-12)
    np.testing.assert_allclose(strides[1:-2], 2.0 * length, atol=1e-12)
    np.testing.assert_allclose(strides[-2:], [(1 + f) * length, f * length], atol=1e-12)


def test_feet_side_by_side_at_start_and_end(plan: FootstepPlan) -> None:
    """The plan starts and ends with the feet side by side at the foot separation."""
    for a, b in ((0, 1), (-2, -1)):
        delta = plan.positions[a, :2] - plan.positions[b, :2]
        assert delta[0] == pytest.approx(0.0, abs=1e-12)
        assert abs(delta[1]) == pytest.approx(plan.config.foot_separation_m)


def test_timing_of_phases(plan: FootstepPlan) -> None:
    """Dummy step, then single + double support per step, then the final double support."""
    cfg = plan.config
    lift_offs = plan.t_start[2:]
    expected = cfg.initial_double_support_s + cfg.step_duration_s * np.arange(cfg.num_steps)
    np.testing.assert_allclose(lift_offs, expected)
    np.testing.assert_allclose(plan.t_land[2:] - lift_offs, cfg.single_support_s)
    assert plan.end_time == pytest.approx(plan.t_land[-1] + cfg.final_double_support_s)


def test_contact_flags_one_foot_in_single_two_in_double(plan: FootstepPlan) -> None:
    """Exactly one foot touches in single support, both in double support."""
    t = dense_times(plan)
    in_contact = plan.contact_flags(t).sum(axis=1)
    double = plan.is_double_support(t)
    assert np.all(in_contact[double] == 2)
    assert np.all(in_contact[~double] == 1)
    assert np.any(~double)


def test_events_read_on_the_control_clock(plan: FootstepPlan) -> None:
    """A clock summed from 10-ms ticks (the simulator's: 1.0999999999999985 s after 110
    ticks) reads every lift-off and touch-down it lands on as reached, and so do the
    prediction samples t + j δ built on it."""
    clock = np.cumsum(np.full(2000, 0.01))  # what the simulator's time reads
    events = np.concatenate([plan.t_start[2:], plan.t_land[2:]])
    on_event = np.abs(clock[:, None] - events[None, :]).min(axis=1) < 1e-9
    rounded = np.round(clock[on_event], 2)
    assert on_event.sum() > 10 and np.any(clock[on_event] < rounded)  # some read early
    np.testing.assert_array_equal(plan.phase_index(clock[on_event]), plan.phase_index(rounded))
    samples = clock[:, None] + 0.1 * np.arange(1, 11)[None, :]
    exact = np.round(samples, 2)
    np.testing.assert_array_equal(
        plan.contact_flags(samples.ravel()), plan.contact_flags(exact.ravel())
    )
    np.testing.assert_array_equal(
        plan.support_flags(samples.ravel()), plan.support_flags(exact.ravel())
    )
    for foot in ("left", "right"):
        np.testing.assert_array_equal(
            plan.footprint_index(foot, samples.ravel()), plan.footprint_index(foot, exact.ravel())
        )
    # The swing reference is continuous through the events either way.
    ref_a, ref_b = feet_reference(plan, samples.ravel()), feet_reference(plan, exact.ravel())
    for a, b in zip(ref_a, ref_b, strict=True):
        np.testing.assert_allclose(a.position, b.position, atol=1e-6)


def test_support_foot_carries_the_preceding_single_support(plan: FootstepPlan) -> None:
    """support_flags: the stance foot in single support; in double support the stance foot
    of the single support before (after, for the initial one); both once standing."""
    t = dense_times(plan)
    support, contact = plan.support_flags(t), plan.contact_flags(t)
    double = plan.is_double_support(t)
    standing = t >= plan.end_time
    assert np.all(support[~double] == contact[~double])
    assert np.all(support[double & ~standing].sum(axis=1) == 1)
    assert np.all(support[standing].all(axis=1))
    assert np.all(~support | contact)  # a support foot is always in contact
    # Initial double support: the first single support's stance foot.
    first_ss = t[~double][0]
    np.testing.assert_array_equal(support[0], plan.contact_flags(np.array([first_ss]))[0])
    # Every later double support keeps the stance foot of the single support before it.
    for i in np.flatnonzero(double[1:] & ~double[:-1]) + 1:
        if not standing[i]:
            np.testing.assert_array_equal(support[i], contact[i - 1])


def test_swing_foot_is_the_one_not_in_contact(plan: FootstepPlan) -> None:
    """In single support the foot off the ground is the one moving to the swing target."""
    t = dense_times(plan)
    target = plan.swing_target_index(t)
    swinging = target >= 0
    feet = np.array([0 if step.foot == "left" else 1 for step in plan.footsteps])
    flags = plan.contact_flags(t)
    assert np.all(~flags[swinging, feet[target[swinging]]])
    assert np.all(swinging == ~plan.is_double_support(t))


def test_queries_hold_initial_and_final_state(plan: FootstepPlan) -> None:
    """Before the start and after the end both feet are down and the phase stays 0."""
    t = np.array([plan.start_time - 5.0, plan.end_time, plan.end_time + 100.0])
    assert np.all(plan.contact_flags(t))
    np.testing.assert_array_equal(plan.gait_phase(t), 0.0)
    np.testing.assert_array_equal(plan.step_index(t), [-1, plan.num_swings, plan.num_swings])


def test_gait_phase_in_unit_interval_and_increasing_within_step(plan: FootstepPlan) -> None:
    """The gait phase lies in [0, 1) and grows monotonically inside each step."""
    t = dense_times(plan)
    phase = plan.gait_phase(t)
    assert np.all((phase >= 0.0) & (phase < 1.0))
    walking = (t >= plan.start_time) & (t < plan.end_time)
    step, phase = plan.step_index(t[walking]), phase[walking]
    same_step = step[1:] == step[:-1]
    assert np.all(np.diff(phase)[same_step] > 0.0)


def test_queries_accept_scalars(plan: FootstepPlan) -> None:
    """A scalar time gives scalar-shaped answers."""
    assert plan.contact_flags(1.2).shape == (2,)
    assert zmp_reference(plan, 1.2).shape == (2,)
    assert foot_reference(plan, "left", 1.2).position.shape == (3,)


def test_upcoming_indices_are_not_landed(plan: FootstepPlan) -> None:
    """upcoming_indices lists the next footprints whose touch-down is still ahead."""
    t = plan.t_start[3] + 0.1  # swinging towards footprint 3
    assert plan.upcoming_indices(t, 3) == (3, 4, 5)
    assert plan.upcoming_indices(plan.end_time, 3) == ()


def test_offsets_return_new_plan_and_move_pending_footstep(plan: FootstepPlan) -> None:
    """with_offsets shifts a pending footprint in a new plan and leaves the original intact."""
    t = plan.t_start[3] + 0.1
    moved = plan.with_offsets(4, 0.02, -0.01, t=t)
    np.testing.assert_allclose(moved.positions[4] - plan.positions[4], [0.02, -0.01, 0.0])
    np.testing.assert_array_equal(np.delete(moved.positions, 4, 0), np.delete(plan.positions, 4, 0))
    assert moved.end_time == plan.end_time
    # The moving box follows the new footprint during its single support.
    t_single = 0.5 * (plan.t_start[5] + plan.t_land[5])
    np.testing.assert_allclose(zmp_reference(moved, t_single), moved.positions[4, :2])


def test_modifying_landed_footstep_raises(plan: FootstepPlan) -> None:
    """Moving a footprint that has already touched down (or an initial one) is refused."""
    t = plan.t_land[3] + 0.05
    with pytest.raises(ValueError, match="landed"):
        plan.with_offsets(3, 0.01, 0.0, t=t)
    with pytest.raises(ValueError, match="landed"):
        plan.adjusted({1: (0.0, 0.01)}, t=0.0)


def test_turning_plan_heading_follows_yaw_rate(turning_plan: FootstepPlan) -> None:
    """With a yaw rate, footprint yaws grow by ω·T per step, and by f ω T at the stop step."""
    cfg = turning_plan.config
    turn = cfg.yaw_rate_rps * cfg.step_duration_s
    np.testing.assert_allclose(np.diff(turning_plan.yaws[2:-2]), turn, atol=1e-12)
    assert turning_plan.yaws[-2] - turning_plan.yaws[-3] == pytest.approx(
        cfg.stop_step_fraction * turn, abs=1e-12
    )


# --------------------------------------------------------------------------------------
# Swing-foot reference
# --------------------------------------------------------------------------------------
def swing_interval(plan: FootstepPlan, j: int, n: int = 201) -> np.ndarray:
    return np.linspace(plan.t_start[j], plan.t_land[j], n)


@pytest.mark.parametrize("foot", ["left", "right"])
def test_swing_trajectory_is_continuous(turning_plan: FootstepPlan, foot: str) -> None:
    """Position and yaw of each foot change by at most a small amount per millisecond."""
    ref = foot_reference(turning_plan, foot, dense_times(turning_plan))
    assert np.max(np.abs(np.diff(ref.position, axis=0))) < 2e-3
    assert np.max(np.abs(np.diff(ref.yaw))) < 1e-3


def test_swing_starts_and_ends_on_footprints(plan: FootstepPlan) -> None:
    """Each swing leaves footprint j - 2 and lands exactly on footprint j."""
    for j in range(2, len(plan)):
        foot = plan[j].foot
        start = foot_reference(plan, foot, plan.t_start[j]).position
        end = foot_reference(plan, foot, plan.t_land[j]).position
        np.testing.assert_allclose(start, plan.positions[j - 2], atol=1e-12)
        np.testing.assert_allclose(end, plan.positions[j], atol=1e-12)


def test_swing_apex_at_mid_swing(plan: FootstepPlan) -> None:
    """The parabolic height peaks at swing_height_m at mid-swing and is 0 at both ends."""
    j = 4
    ref = foot_reference(plan, plan[j].foot, swing_interval(plan, j))
    z = ref.position[:, 2]
    assert z[len(z) // 2] == pytest.approx(plan.config.swing_height_m, abs=1e-12)
    assert np.argmax(z) == len(z) // 2
    assert z[0] == pytest.approx(plan.positions[j, 2]) and z[-1] == pytest.approx(0.0)


def test_swing_derivatives_match_finite_differences(turning_plan: FootstepPlan) -> None:
    """Analytic velocity, acceleration and yaw rate match central differences in a swing."""
    j, h = 5, 1e-6
    foot = turning_plan[j].foot
    t = swing_interval(turning_plan, j)[5:-5]
    ref = foot_reference(turning_plan, foot, t)
    plus, minus = (
        foot_reference(turning_plan, foot, t + h),
        foot_reference(turning_plan, foot, t - h),
    )
    np.testing.assert_allclose(ref.velocity, (plus.position - minus.position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(
        ref.acceleration, (plus.velocity - minus.velocity) / (2 * h), atol=1e-5
    )
    np.testing.assert_allclose(ref.yaw_rate, (plus.yaw - minus.yaw) / (2 * h), atol=1e-6)
    assert np.any(np.abs(ref.yaw_rate) > 0.0)


def test_foot_in_contact_is_still(plan: FootstepPlan) -> None:
    """A foot in contact sits on its footprint with zero velocity and acceleration."""
    t = dense_times(plan, 1e-2)
    for column, foot in enumerate(("left", "right")):
        contact = plan.contact_flags(t)[:, column]
        ref = foot_reference(plan, foot, t[contact])
        assert np.all(ref.velocity == 0.0) and np.all(ref.acceleration == 0.0)
        footprint = plan.positions[plan.footprint_index(foot, t[contact])]
        np.testing.assert_allclose(ref.position, footprint, atol=1e-12)


def test_torso_yaw_is_starting_orientation_when_straight(plan: FootstepPlan) -> None:
    """Walking straight, the torso yaw reference stays at the starting orientation."""
    yaw, rate = torso_yaw_reference(plan, dense_times(plan, 1e-2))
    np.testing.assert_array_equal(yaw, 0.0)
    np.testing.assert_array_equal(rate, 0.0)


def test_torso_yaw_is_mean_of_feet_when_turning(turning_plan: FootstepPlan) -> None:
    """When turning, the torso yaw is the mean of the two feet yaws."""
    t = dense_times(turning_plan, 1e-2)
    yaw, _ = torso_yaw_reference(turning_plan, t)
    left = foot_reference(turning_plan, "left", t).yaw
    right = foot_reference(turning_plan, "right", t).yaw
    np.testing.assert_allclose(wrap_angle(2 * yaw - left - right), 0.0, atol=1e-12)


# --------------------------------------------------------------------------------------
# Moving box
# --------------------------------------------------------------------------------------
def test_box_contains_support_foot_in_single_support(turning_plan: FootstepPlan) -> None:
    """In single support the box is centred on the support footprint and contains it."""
    t = dense_times(turning_plan, 1e-2)
    single = ~turning_plan.is_double_support(t)
    support = turning_plan.swing_target_index(t[single]) - 1
    centre = turning_plan.positions[support, :2]
    x_min, x_max, y_min, y_max = zmp_bounds(turning_plan, t[single])
    assert np.all((x_min < centre[:, 0]) & (centre[:, 0] < x_max))
    assert np.all((y_min < centre[:, 1]) & (centre[:, 1] < y_max))
    np.testing.assert_allclose(zmp_reference(turning_plan, t[single]), centre, atol=1e-12)


def test_box_has_configured_size(plan: FootstepPlan) -> None:
    """The box keeps the size zmp_box_m at every time."""
    bounds = zmp_bounds(plan, dense_times(plan, 1e-2))
    np.testing.assert_allclose(bounds.x_max - bounds.x_min, plan.config.zmp_box_m[0])
    np.testing.assert_allclose(bounds.y_max - bounds.y_min, plan.config.zmp_box_m[1])


def test_box_is_continuous_in_time(turning_plan: FootstepPlan) -> None:
    """The box centre moves by at most (footprint distance / double support) · dt per tick."""
    dt = 1e-3
    centre = zmp_reference(turning_plan, dense_times(turning_plan, dt))
    max_speed = 0.5 / turning_plan.config.double_support_s
    assert np.max(np.linalg.norm(np.diff(centre, axis=0), axis=1)) < max_speed * dt


def test_box_starts_and_ends_at_the_feet_midpoint(plan: FootstepPlan) -> None:
    """The dummy step slides from the midpoint to the first support foot, and back at the end."""
    start_mid = 0.5 * (plan.positions[0, :2] + plan.positions[1, :2])
    end_mid = 0.5 * (plan.positions[-2, :2] + plan.positions[-1, :2])
    np.testing.assert_allclose(zmp_reference(plan, plan.start_time), start_mid)
    np.testing.assert_allclose(zmp_reference(plan, plan.t_start[2]), plan.positions[1, :2])
    np.testing.assert_allclose(zmp_reference(plan, plan.end_time + 3.0), end_mid)


# --------------------------------------------------------------------------------------
# Anticipative tail
# --------------------------------------------------------------------------------------
def test_tail_of_constant_zmp_is_that_constant() -> None:
    """The tail weights sum to one, so a constant ZMP gives back the constant (1e-12)."""
    z = np.full(11, 0.237)
    assert anticipative_tail(z, ETA, 0.1) == pytest.approx(0.237, abs=1e-12)
    assert tail_weights(10, ETA, 0.1).sum() == pytest.approx(1.0, abs=1e-12)


def test_tail_matches_integral_of_step_zmp() -> None:
    """The tail equals a numerical evaluation of the integral (14) for a step ZMP (1e-9)."""
    c, h, dt, a, b = 10, 20, 0.1, 0.05, 0.35
    i_step = c + 3  # the ZMP steps from a to b at t_{k+13}
    samples = np.where(np.arange(c, h + 1) < i_step, a, b)
    tail = anticipative_tail(samples, ETA, dt)
    # η ∫_{t_{k+C}}^{∞} e^{-η(τ - t_{k+C})} x_z(τ) dτ by Gauss-Legendre on 0.1 s panels,
    # truncated where the kernel is below 1e-20.
    nodes, weights = np.polynomial.legendre.leggauss(12)
    edges = np.arange(0.0, 50.0 / ETA + dt, dt)
    lo, hi = edges[:-1, None], edges[1:, None]
    tau = 0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)  # time since t_{k+C}
    zmp = np.where(tau < (i_step - c) * dt, a, b)
    integral = np.sum(0.5 * (hi - lo) * weights * ETA * np.exp(-ETA * tau) * zmp)
    assert tail == pytest.approx(integral, abs=1e-9)


def test_sliding_tails_equal_individual_tails() -> None:
    """anticipative_tails computes, in one product, the tail of every start index."""
    c, h, count = 10, 20, 11
    rng = np.random.default_rng(0)
    z = rng.normal(size=(2, count + h))
    tails = anticipative_tails(z, ETA, 0.1, control_steps=c, preview_steps=h, count=count)
    expected = np.stack(
        [anticipative_tail(z[:, s + c : s + h + 1], ETA, 0.1) for s in range(count)], axis=-1
    )
    np.testing.assert_allclose(tails, expected, atol=1e-14)


def test_zmp_preview_samples_and_tails(plan: FootstepPlan) -> None:
    """ZmpPreview returns P = C + H + 1 samples and the C + 1 tails of those samples."""
    preview = ZmpPreview.from_config(plan.config)
    t_k = 3.45
    sample = preview(plan, t_k)
    assert sample.times_s.shape == (31,) and sample.centre.shape == (31, 2)
    assert sample.tails.shape == (11, 2)
    np.testing.assert_allclose(sample.centre, zmp_reference(plan, t_k + 0.1 * np.arange(31)))
    np.testing.assert_allclose(sample.bounds.x_min, zmp_bounds(plan, sample.times_s).x_min)
    for s in range(11):
        expected = anticipative_tail(sample.centre[s + 10 : s + 21].T, preview.eta, 0.1)
        np.testing.assert_allclose(sample.tails[s], expected, atol=1e-14)


def test_quintic_swing_follows_the_same_path_and_lands_at_rest() -> None:
    """The quintic time law keeps the paper's path but starts and ends the swing at rest."""
    linear = make_plan(yaw_rate_rps=0.2, num_steps=6)
    quintic = make_plan(yaw_rate_rps=0.2, num_steps=6, swing_time_law="quintic")
    j, h = 4, 1e-6
    foot = quintic[j].foot
    t = swing_interval(quintic, j)
    ref = foot_reference(quintic, foot, t)
    # Same path: every quintic sample lies on the linear-time curve at some instant.
    dense = foot_reference(linear, foot, np.linspace(t[0], t[-1], 20001)).position
    gap = np.min(np.linalg.norm(ref.position[:, None] - dense[None], axis=2), axis=1)
    assert gap.max() < 1e-4
    # At rest at both ends, and derivatives consistent inside.
    edges = foot_reference(quintic, foot, np.array([t[0], t[-1] - 1e-9]))
    np.testing.assert_allclose(edges.velocity, 0.0, atol=1e-6)
    inner = t[5:-5]
    plus = foot_reference(quintic, foot, inner + h)
    minus = foot_reference(quintic, foot, inner - h)
    mid = foot_reference(quintic, foot, inner)
    np.testing.assert_allclose(mid.velocity, (plus.position - minus.position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(
        mid.acceleration, (plus.velocity - minus.velocity) / (2 * h), atol=1e-4
    )
    np.testing.assert_allclose(mid.yaw_rate, (plus.yaw - minus.yaw) / (2 * h), atol=1e-6)


def test_unknown_swing_time_law_is_refused() -> None:
    """A time law other than linear or quintic raises naming the field."""
    with pytest.raises(ValueError, match="swing_time_law"):
        GaitConfig(swing_time_law="cubic")  # type: ignore[arg-type]


@pytest.mark.parametrize("law", ["linear", "quintic"])
def test_feet_pose_reference_matches_feet_reference(turning_plan: FootstepPlan, law: str) -> None:
    """The controller's positions-and-yaws shortcut agrees with the full references."""
    plan = FootstepPlan(
        footsteps=turning_plan.footsteps,
        config=dataclasses.replace(turning_plan.config, swing_time_law=law),
    )
    t = np.linspace(plan.start_time - 0.5, plan.end_time + 0.5, 701)
    position, yaw = feet_pose_reference(plan, t)
    for side, ref in enumerate(feet_reference(plan, t)):
        np.testing.assert_allclose(position[side], ref.position, atol=1e-14)
        np.testing.assert_allclose(yaw[side], ref.yaw, atol=1e-14)


def test_box_offset_moves_the_single_support_box_outward_in_the_sole_frame() -> None:
    """``zmp_box_offset_m``: in single support the box centre lies that far outward of the
    support sole (left: +y of its frame, right: -y), turning with it; 0 is the sole frame."""
    changes = {"yaw_rate_rps": 0.2, "num_steps": 6}
    plan, shifted = make_plan(**changes), make_plan(**changes, zmp_box_offset_m=0.0108)
    phases = plan.phases
    single = np.flatnonzero(~phases.double_support)
    t = phases.start_s[single] + 0.5 * phases.duration_s[single]
    support = [plan.footsteps[phases.swing_target[p] - 1] for p in single]
    side = np.array([1.0 if step.foot == "left" else -1.0 for step in support])
    yaw = np.array([step.yaw for step in support])
    outward = 0.0108 * side[:, None] * np.column_stack((-np.sin(yaw), np.cos(yaw)))
    np.testing.assert_allclose(zmp_reference(shifted, t) - zmp_reference(plan, t), outward,
                               atol=1e-12)  # fmt: skip
    assert np.any(np.abs(yaw) > 0.1)  # the offset turned with the sole
    end = phases.start_s[-1] + 1.0  # standing: the midpoint, where the offsets cancel
    np.testing.assert_allclose(zmp_reference(shifted, [end]), zmp_reference(plan, [end]),
                               atol=1e-12)  # fmt: skip
    with pytest.raises(ValueError, match="zmp_box_offset_m"):
        GaitConfig(zmp_box_offset_m=0.2)
