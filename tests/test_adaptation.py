"""Feasibility-driven step adaptation (jis_gym.mpc.adaptation) and plan re-timing."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.gait.config import gait_preset
from jis_gym.gait.footsteps import plan_from_velocity
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.mpc.adaptation import StepAdaptationConfig, adapt_plan, plan_region
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.prediction import FeasibilityMaps


@pytest.fixture(scope="module")
def setting():
    """The push gait (right foot swings first) with the MPC's horizons and maps."""
    gait = gait_preset("push-recovery", num_steps=8)
    plan = plan_from_velocity(gait, (0.0, 0.1, 0.0), (0.0, -0.1, 0.0))
    cfg = MPCConfig()
    maps = FeasibilityMaps.build(cfg.control_steps, cfg.delta_t, cfg.eta)
    preview = ZmpPreview(eta=cfg.eta, delta_t_s=cfg.delta_t, control_steps=cfg.control_steps,
                         preview_steps=cfg.preview_steps)  # fmt: skip
    return plan, preview, maps


def _mid_swing(plan, swing: int = 2) -> tuple[float, int]:
    j = swing + 2
    step = plan.footsteps[j]
    return 0.5 * (step.t_start + step.t_land) - 0.15, j


def test_retimed_moves_the_touch_down_and_every_later_event(setting) -> None:
    plan, _, _ = setting
    t, j = _mid_swing(plan)
    new = plan.retimed(0.2, t=t)
    for i, (a, b) in enumerate(zip(plan.footsteps, new.footsteps, strict=True)):
        for name in ("t_start", "t_land", "t_end_support"):
            before, after = getattr(a, name), getattr(b, name)
            expected = before - 0.2 if before > t else before
            assert after == pytest.approx(expected), (i, name)
        assert a.position == b.position
    assert new.end_time == pytest.approx(plan.end_time - 0.2)
    # 0.1 s before the old touch-down the foot is down now, in double support.
    t_old = plan.footsteps[j].t_land - 0.1
    assert not plan.is_double_support(np.array([t_old]))[0]
    assert new.is_double_support(np.array([t_old]))[0]


def test_retimed_rejects_double_support_and_a_touch_down_in_the_past(setting) -> None:
    plan, _, _ = setting
    t, j = _mid_swing(plan)
    with pytest.raises(ValueError, match="advance_s"):
        plan.retimed(plan.footsteps[j].t_land - t, t=t)
    in_double_support = plan.footsteps[j].t_land + 0.05
    with pytest.raises(ValueError, match="no swing in progress"):
        plan.retimed(0.1, t=in_double_support)


def test_adaptation_brings_f_back_into_the_feasibility_region(setting) -> None:
    """A lateral DCM beyond the region (a push from the left as the right foot swings):
    the adapted plan's region (eq. 18) contains ``f``, and the axis that did not trigger
    keeps its normalised offset; ``f`` at the centre leaves the plan as it is."""
    plan, preview, maps = setting
    t, j = _mid_swing(plan)
    lower, upper = plan_region(plan, t, preview, maps)
    centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    same, none = adapt_plan(plan, t, centre, preview, maps, StepAdaptationConfig())
    assert same is plan and none is None

    f = np.array([centre[0] + 0.3 * half[0], lower[1] - 0.2 * half[1]])
    new, adaptation = adapt_plan(plan, t, f, preview, maps, StepAdaptationConfig())
    assert adaptation is not None and adaptation.inside and adaptation.footstep == j
    lo, hi = plan_region(new, t, preview, maps)
    assert np.all(lo <= f) and np.all(f <= hi)
    offset = (f - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    assert offset[0] == pytest.approx(0.3, abs=1e-6)
    # The least shift that reaches the target: f on its boundary, 1 - target_margin.
    assert abs(offset[1]) == pytest.approx(1.0 - StepAdaptationConfig().target_margin, abs=1e-6)
    # The footprint and the path after it move outward (to the right, -y); none before.
    pairs = zip(new.footsteps, plan.footsteps, strict=True)
    dy = np.array([n.position[1] - o.position[1] for n, o in pairs])
    assert np.all(dy[:j] == 0.0) and np.all(dy[j:] < 0.0)
    assert np.allclose(dy[j:], dy[j])


def test_adaptation_stays_in_the_kinematic_box(setting) -> None:
    """Far outside the region: the shift is clipped (0.2 m, step width <= 0.4 m), the plan
    is still adapted as far as it can be, and the result says f is not inside."""
    plan, preview, maps = setting
    t, j = _mid_swing(plan)
    lower, upper = plan_region(plan, t, preview, maps)
    f = np.array([0.5 * (lower[0] + upper[0]), lower[1] - 20.0 * (upper[1] - lower[1])])
    cfg = StepAdaptationConfig()
    new, adaptation = adapt_plan(plan, t, f, preview, maps, cfg)
    assert adaptation is not None and not adaptation.inside
    assert abs(adaptation.shift_m[1]) <= cfg.max_shift_m[1] + 1e-12
    width = new.footsteps[j - 1].position[1] - new.footsteps[j].position[1]
    assert width <= cfg.max_step_width_m + 1e-9
    assert adaptation.advance_s == pytest.approx(cfg.max_advance_s)


def test_no_adaptation_close_to_the_touch_down(setting) -> None:
    plan, preview, maps = setting
    _, j = _mid_swing(plan)
    t = plan.footsteps[j].t_land - 0.15  # < min_time_to_land_s
    lower, upper = plan_region(plan, t, preview, maps)
    f = np.array([0.5 * (lower[0] + upper[0]), lower[1] - 0.1 * (upper[1] - lower[1])])
    same, none = adapt_plan(plan, t, f, preview, maps, StepAdaptationConfig())
    assert same is plan and none is None


@pytest.mark.parametrize(
    ("field", "value"),
    [("trigger_margin", 1.0), ("target_margin", 0.1), ("max_advance_s", -0.1),
     ("max_shift_m", (0.2,)), ("max_step_width_m", 0.05), ("min_swing_s", 0.0)],
)  # fmt: skip
def test_bad_adaptation_settings_name_the_field(field, value) -> None:
    with pytest.raises(ValueError, match=field):
        StepAdaptationConfig(**{field: value})


def test_step_adaptation_settings_are_validated() -> None:
    from jis_gym.evaluation.scenario import ScenarioConfig

    with pytest.raises(ValueError, match="step_adaptation"):
        MPCConfig(step_adaptation=True)
    with pytest.raises(ValueError, match="mpc.step_adaptation"):
        ScenarioConfig(controller="ismpc", mpc={"step_adaptation": {}})
    with pytest.raises(ValueError, match="mpc.step_adaptation"):
        ScenarioConfig(mpc={"step_adaptation": "yes"})
    with pytest.raises(ValueError, match="mpc.step_adaptation.*trigger_margin"):
        ScenarioConfig(mpc={"step_adaptation": {"trigger_margin": 1.0}})
    plain, adapted = ScenarioConfig(), ScenarioConfig(mpc={"step_adaptation": {}})
    assert plain.mpc.step_adaptation is None
    assert adapted.mpc.step_adaptation == StepAdaptationConfig()
    assert plain.key() != adapted.key() and "mpc.step_adaptation=" in adapted.label
    tuned = ScenarioConfig(mpc={"step_adaptation": {"max_advance_s": 0.1}})
    assert tuned.mpc.step_adaptation == StepAdaptationConfig(max_advance_s=0.1)
    assert tuned.key() != adapted.key()


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 90.0, 180.0, 270.0])
def test_paper_loop_with_step_adaptation_recovers_from_60_n_pushes(angle) -> None:
    """The issue's experiment 4 with the adaptation the paper defers to ([14], [16]): 60 N
    for 0.1 s at t = 3 s from the front, the left, behind and the right; the 8-step plan is
    walked to its end without a failed QP. From the left, where the fixed plan falls
    (tests/test_closed_loop.py), the swing in progress lands earlier and further out."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario
    from jis_gym.sim.simulator import Push

    config = ScenarioConfig(
        gait="push-recovery", gait_config={"num_steps": 8}, setup="paper",
        push=Push(angle_deg=angle, magnitude_n=60.0, start_s=3.0),
        mpc={"step_adaptation": {}},
    )  # fmt: skip
    result = run_scenario(config)
    m = result.metrics
    assert m["success"] and m["steps_completed"] == 8, m
    assert m["qp_failures"] == 0
    if angle == 90.0:
        assert m["step_adaptations"] >= 1
        landing = result.footsteps[4]  # the right foot's footprint swung to at the push
        assert landing["foot"] == "right" and landing["t_land"] < 3.7 - 0.05
        assert landing["position"][1] < -0.1 - 0.02
