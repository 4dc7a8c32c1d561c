"""The env's action (jis_gym.envs.action): residual on a base planner, feasibility filter.

The bit-for-bit checks run short gaits (a 6-step push-recovery walk, ~7 s simulated): a
zero action with the filter off reproduces the base exactly, the nominal plan and the
analytic adaptation alike, and with the filter on a zero action changes the plan only on
ticks where ``f`` would leave ``F``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jis_gym  # noqa: F401 - registers the ids
from jis_gym.envs.action import (
    ActionConfig,
    AppliedResidual,
    FootstepResidual,
    feasibility_authority,
    filtered_residual,
)
from jis_gym.gait.config import gait_preset
from jis_gym.gait.footsteps import plan_from_velocity
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.mpc.adaptation import plan_region
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.prediction import FeasibilityMaps
from jis_gym.sim.simulator import Push

#: The campaign's push-recovery gait, shortened; the push the adaptation answers.
GAIT = {"gait": "push-recovery", "gait_overrides": {"num_steps": 6}, "max_episode_steps": 1000}
PUSH = [Push(angle_deg=90.0, magnitude_n=60.0, start_s=3.0, duration_s=0.1)]


def _rollout(action_value: float = 0.0, **kwargs):
    env = gym.make("jis_gym/HRP4Walk-v1", **GAIT, **kwargs)
    env.reset(seed=0)
    action = None if kwargs.get("mode") == "mpc" else np.full(env.action_space.shape, action_value)
    com = []
    while True:
        *_, terminated, truncated, info = env.step(action)
        com.append(info["com"])
        if terminated or truncated:
            break
    base = env.unwrapped
    env.close()
    return np.array(com), info, base


@pytest.mark.slow
def test_zero_action_without_filter_is_the_nominal_plan_bit_for_bit() -> None:
    plain, info_a, _ = _rollout(mode="mpc")
    residual, info_b, env = _rollout(action={"base": "nominal", "feasibility_filter": False})
    np.testing.assert_array_equal(residual, plain)
    assert info_a["truncation_reason"] == info_b["truncation_reason"] == "plan_end"
    assert env.plan.footsteps == env.nominal_plan.footsteps


@pytest.mark.slow
def test_zero_action_without_filter_is_the_adaptation_bit_for_bit() -> None:
    plain, _, mpc_env = _rollout(mode="mpc", controller={"step_adaptation": {}}, pushes=PUSH)
    residual, _, env = _rollout(action={"base": "adaptation", "feasibility_filter": False},
                                pushes=PUSH)  # fmt: skip
    assert len(mpc_env.mpc.adaptations) >= 1  # the push makes the adaptation act
    assert env.residual.adaptations == mpc_env.mpc.adaptations
    np.testing.assert_array_equal(residual, plain)


@pytest.mark.slow
def test_a_residual_tending_to_zero_tends_to_the_adaptation() -> None:
    # A residual of 1e-5 m and 1e-5 s stays within a millimetre of the base's walk. Two ways
    # it did not: the adaptation's move of the footprint in flight was re-blended as a
    # redirection of the residual's (2.9 cm apart), and a touch-down advanced by a
    # fraction of a tick moved the contact schedule by a whole tick (6 mm, unpushed).
    zero, _, base = _rollout(action={"base": "adaptation", "feasibility_filter": False},
                             pushes=PUSH)  # fmt: skip
    tiny, _, env = _rollout(1e-4, action={"base": "adaptation", "feasibility_filter": False},
                            pushes=PUSH)  # fmt: skip
    assert len(base.residual.adaptations) >= 1
    assert [a.time_s for a in env.residual.adaptations] == [
        a.time_s for a in base.residual.adaptations
    ]
    assert np.abs(env.residual.applied.vector()).max() <= 2e-5
    assert len(tiny) == len(zero)
    np.testing.assert_allclose(tiny, zero, rtol=0, atol=1e-3)


@pytest.mark.slow
def test_filter_changes_a_zero_action_only_where_f_would_leave_F(monkeypatch) -> None:
    """Every tick on which the filter replaces the (zero) request, ``f`` is outside ``F``
    (shrunk by the margin) of the base plan; the other ticks leave the base as it is."""
    seen = []
    original = FootstepResidual.__call__

    def spy(self, plan, t, f):
        out = original(self, plan, t, f)
        seen.append((t, self.requested, self.applied, self.base, np.array(f)))
        return out

    monkeypatch.setattr(FootstepResidual, "__call__", spy)
    push = [Push(angle_deg=90.0, magnitude_n=90.0, start_s=3.0, duration_s=0.1)]
    _, _, env = _rollout(action={"base": "nominal"}, pushes=push)
    cfg, res = env.action_config, env.residual
    changed = [(t, b, f) for t, req, app, b, f in seen if app != req]
    assert changed, "the 90-N push must make the filter act"
    assert len(changed) == res.filtered_ticks
    for t, base, f in changed[:5]:
        lower, upper = plan_region(base, t, res.preview, res.maps)
        centre, reach = 0.5 * (lower + upper), (1 - cfg.filter_margin) * 0.5 * (upper - lower)
        assert np.any(np.abs(f - centre) > reach)
    for _t, req, app, _, _ in seen:
        if app == req:
            assert app.is_zero


def _plan_and_maps():
    cfg = MPCConfig()
    plan = plan_from_velocity(gait_preset("standard"), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0))
    preview = ZmpPreview(eta=cfg.eta, delta_t_s=cfg.delta_t, control_steps=cfg.control_steps,
                         preview_steps=cfg.preview_steps)  # fmt: skip
    maps = FeasibilityMaps.build(cfg.control_steps, cfg.delta_t, cfg.eta)
    return plan, preview, maps


def test_filtered_residual_brings_f_into_F_and_keeps_feasible_requests() -> None:
    plan, preview, maps = _plan_and_maps()
    cfg = ActionConfig(base="nominal")
    j = 3
    t = float(plan.t_start[j] + 0.25)
    lower, upper = plan_region(plan, t, preview, maps)
    centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    request = AppliedResidual(j, (0.0, 0.0), 0.0)
    # f inside: the request comes back unchanged.
    out, inside = filtered_residual(plan, request, t, centre, preview, maps, cfg)
    assert inside and out == request
    # f beyond the lateral edge: a shift (and/or an advance) brings it inside.
    f = centre + np.array([0.0, 1.1]) * half
    out, inside = filtered_residual(plan, request, t, f, preview, maps, cfg)
    assert inside and not out.is_zero
    from jis_gym.envs.action import _apply

    lo, hi = plan_region(_apply(plan, out, t), t, preview, maps)
    c2, reach = 0.5 * (lo + hi), (1 - cfg.filter_margin) * 0.5 * (hi - lo)
    assert np.all(np.abs(f - c2) <= reach + 1e-9)


def test_rate_limit_and_freeze() -> None:
    plan, preview, maps = _plan_and_maps()
    cfg = ActionConfig(base="nominal", feasibility_filter=False, max_shift_rate_mps=0.2,
                       max_retiming_rate=0.5)  # fmt: skip
    res = FootstepResidual(plan, cfg, preview, maps, control_dt=0.01)
    res.request(np.array([1.0, -1.0, 1.0]))
    j = 2
    t = float(plan.t_start[j]) + 0.01
    f = np.zeros(2)
    previous = AppliedResidual()
    executed = plan
    t0 = t
    while t < float(executed.t_land[j]) - 1e-9:
        executed = res(executed, t, f)
        step = res.applied.vector() - previous.vector()
        assert np.all(np.abs(step[:2]) <= 0.2 * 0.01 + 1e-12)
        # The advance follows 0.5 s/s in whole ticks: at most a tick per tick, and within
        # half a tick of the rate-limited path.
        advance = res.applied.advance_s
        assert abs(step[2]) <= 0.01 + 1e-12 and abs(advance / 0.01 - round(advance / 0.01)) < 1e-9
        assert advance <= 0.5 * (t - t0 + 0.01) + 0.005 + 1e-12
        if float(executed.t_land[j]) - t < cfg.freeze_s - 1e-9 and previous.footstep == j:
            assert res.applied == previous  # frozen
        previous = res.applied
        t += 0.01
    assert res.applied.advance_s > 0.0 and res.applied.shift_m[0] > 0.0


def test_swing_rate_law_slows_the_residual_towards_the_touch_down() -> None:
    """rate_law="swing": the rates scale by min(1, (τ / rate_full_s)²), τ the time left."""
    plan, preview, maps = _plan_and_maps()
    cfg = ActionConfig(base="nominal", feasibility_filter=False, max_shift_rate_mps=0.3,
                       max_retiming_rate=0.3, max_retiming_s=0.0, rate_law="swing",
                       rate_full_s=0.5)  # fmt: skip
    res = FootstepResidual(plan, cfg, preview, maps, control_dt=0.01)
    res.request(np.array([1.0, 0.0, 0.0]))
    j = 2
    t = float(plan.t_start[j]) + 0.01
    previous, executed, steps = AppliedResidual(), plan, []
    while float(executed.t_land[j]) - t > cfg.freeze_s + 1e-9:
        executed = res(executed, t, np.zeros(2))
        tau = float(executed.t_land[j]) - t
        step = float(np.hypot(*(res.applied.vector() - previous.vector())[:2]))
        limit = 0.3 * 0.01 * min(1.0, (tau / 0.5) ** 2)
        assert step <= limit + 1e-12
        steps.append((tau, step, limit))
        previous = res.applied
        t += 0.01
    early = [s for tau, s, limit in steps if tau > 0.5 and s > 0]
    late = [s for tau, s, limit in steps if tau < 0.3 and s > 0]
    assert early and late and max(late) < 0.4 * min(early)  # (0.3 / 0.5)² = 0.36


def test_feasibility_authority_is_a_ramp_in_the_normalised_offset() -> None:
    assert feasibility_authority(np.array([0.3, -0.6]), 0.7, 1.0) == 0.0
    assert feasibility_authority(np.array([0.1, -0.85]), 0.7, 1.0) == pytest.approx(0.5)
    assert feasibility_authority(np.array([2.0, 0.0]), 0.7, 1.0) == 1.0


def test_feasibility_authority_gates_the_action_and_holds_its_peak() -> None:
    """authority="feasibility": a full action does nothing while f keeps to F's centre; once
    f has gone past F's edge it acts, and goes on acting for authority_hold_s after f is back."""
    plan, preview, maps = _plan_and_maps()
    cfg = ActionConfig(base="nominal", feasibility_filter=False, authority="feasibility",
                       authority_hold_s=0.15, max_retiming_s=0.0)  # fmt: skip
    res = FootstepResidual(plan, cfg, preview, maps, control_dt=0.01)
    res.request(np.array([1.0, 0.0, 0.0]))
    j = 2
    t = float(plan.t_start[j]) + 0.01

    def f_at(offset: float, t: float) -> np.ndarray:
        lower, upper = plan_region(plan, t, preview, maps)
        return 0.5 * (lower + upper) + offset * 0.5 * (upper - lower)

    executed = plan
    for _ in range(5):  # f at the centre: no authority, no residual
        executed = res(executed, t, f_at(0.0, t))
        t += 0.01
    assert res.authority == 0.0 and res.applied.is_zero
    executed = res(executed, t, f_at(1.25, t))  # f outside: half the authority
    t += 0.01
    assert res.authority == pytest.approx(0.5)
    executed = res(executed, t, f_at(1.6, t))  # further out: full authority
    t += 0.01
    assert res.authority == 1.0 and res.applied.shift_m[0] > 0.0
    held, shifts = [], []
    for _ in range(25):  # back at the centre: held for 0.15 s, then released
        executed = res(executed, t, f_at(0.0, t))
        held.append(res.authority)
        shifts.append(res.applied.shift_m[0])
        t += 0.01
    assert held[:14] == [1.0] * 14 and held[-1] == 0.0
    peak = int(np.argmax(shifts))
    assert 10 <= peak <= 16 and shifts[-1] < shifts[peak]  # rose while held, then back to 0


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"base": "oracle"}, "action.base.*nominal.*adaptation"),
        ({"max_shift_m": 0.5}, r"action.max_shift_m.*\(0, 0.3\] m"),
        ({"max_retiming_s": -0.1}, r"action.max_retiming_s.*\[0, 0.3\] s"),
        ({"freeze_s": 0.0}, r"action.freeze_s.*\(0, 1\] s"),
        ({"filter_margin": 1.0}, r"action.filter_margin.*\[0, 0.9\]"),
        ({"max_shift_rate_mps": float("nan")}, "action.max_shift_rate_mps"),
        ({"adjusted_steps": 3}, "action.adjusted_steps.*1 or 2"),
        ({"filter_advances": ()}, "action.filter_advances"),
        ({"rate_law": "linear"}, "action.rate_law.*constant.*swing"),
        ({"rate_full_s": 0.0}, r"action.rate_full_s.*\(0, 2\] s"),
        ({"authority": "always"}, "action.authority.*full.*feasibility"),
        ({"authority_offsets": (1.0, 0.5)}, r"action.authority_offsets.*0 <= low < high"),
        ({"authority_offsets": 0.5}, r"action.authority_offsets"),
        ({"authority_hold_s": -1.0}, r"action.authority_hold_s.*\[0, 10\] s"),
    ],
)
def test_action_config_names_the_field_and_the_range(changes, match) -> None:
    with pytest.raises(ValueError, match=match):
        ActionConfig(**changes)


@pytest.mark.slow
def test_policy_controller_runs_the_env_loop(tmp_path) -> None:
    """The evaluation's jis-policy controller and HRP4Walk driven by the same policy walk
    the same trajectory (one observation, one residual and filter, one closed loop)."""
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario
    from jis_gym.training.policy import Policy

    rng = np.random.default_rng(0)
    env = gym.make("jis_gym/HRP4Walk-v1", gait="push-recovery",
                   gait_overrides={"num_steps": 3}, max_episode_steps=10000)  # fmt: skip
    n_obs, n_act = env.observation_space.shape[0], env.action_space.shape[0]
    policy = Policy(
        weights=(rng.normal(0, 0.2, (16, n_obs)), rng.normal(0, 0.5, (n_act, 16))),
        biases=(np.zeros(16), np.full(n_act, 0.1)), activations=("tanh",),
        metadata={"env_id": "jis_gym/HRP4Walk-v1", "env_kwargs": {}},
    )  # fmt: skip
    prefix = policy.save(tmp_path / "policy")
    obs, _ = env.reset(seed=0)
    com = []
    while True:
        obs, _, terminated, truncated, info = env.step(np.clip(policy(obs), -1.0, 1.0))
        com.append(info["com"])
        if terminated or truncated:
            break
    env.close()
    assert info["truncation_reason"] == "plan_end"
    config = ScenarioConfig(gait="push-recovery", controller="jis-policy", policy=str(prefix),
                            gait_config={"num_steps": 3, "velocity_mps": 0.2})  # fmt: skip
    result = run_scenario(config)
    logged = np.asarray(result.log.com)[9::10][: len(com)]
    np.testing.assert_array_equal(logged, np.array(com))
