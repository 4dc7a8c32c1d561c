"""The Gymnasium environment jis_gym/HRP4Walk-v1: API, checkers, determinism, bad input.

Episodes are kept short (at most 3 s from rest, in the initial double support where the
robot stands) so that the tests do not depend on the closed-loop walk. Unless a test names
``setup``, the loop is the default one, ``setup="paper"``.
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import jis_gym  # noqa: F401 - registers the ids
from jis_gym.envs import HRP4WalkEnv, PushDistribution, StepTimings
from jis_gym.gait import gait_preset, plan_from_velocity
from jis_gym.gait.footsteps import FootstepPlan
from jis_gym.mpc.adaptation import StepAdaptationConfig

ENV_ID = "jis_gym/HRP4Walk-v1"
#: Both registered ids: residual footsteps, and plain MPC (mode="mpc").
ENV_IDS = (ENV_ID, "jis_gym/HRP4WalkMPC-v1")
#: Fast settings for API tests: one tick per env step, tiny episodes.
FAST = {"decision_period": 0.01}
REWARD_KEYS = (
    "reward_feasibility", "reward_outside", "reward_alive", "reward_tracking", "reward_action",
    "reward_action_rate",
)  # fmt: skip
INFO_KEYS = (
    "time_s", "f", "region_lower", "region_upper", "region_centre", "f_offset", "f_inside",
    "qp_status", "qp_ok", "zmp", "push_force", "push_active",
    "footstep_index", "residual_requested", "residual_applied", "filter_ticks",
    "residual_authority", "step_adaptations",
    "termination_reason", "truncation_reason", "com", "com_velocity", "contact",
    *REWARD_KEYS,
)  # fmt: skip
#: Wall-clock entries that info no longer holds (they are in env.last_timings).
TIMING_KEYS = ("mpc_time_s", "qp_solve_time_s")


def make(max_episode_steps: int = 6, **kwargs) -> gym.Env:
    return gym.make(ENV_ID, max_episode_steps=max_episode_steps, **{**FAST, **kwargs})


# ----------------------------------------------------------------------------- registry
def test_make_without_prior_import_and_registry() -> None:
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('jis_gym:jis_gym/HRP4Walk-v1')\n"
        "assert env.spec.max_episode_steps == 300, env.spec.max_episode_steps\n"
        "assert gym.spec('jis_gym/HRP4WalkMPC-v1').kwargs == {'mode': 'mpc'}\n"
        "env.close()\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


def _headless() -> dict[str, str]:
    """The environment of a subprocess without a display (as on a server or in CI)."""
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def _run_python(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter: a process that MuJoCo ends fails the test only."""
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env
    )


def test_gymnasium_check_env_at_the_defaults_headless() -> None:
    """Gymnasium's check_env with its render check, no keyword arguments, both ids, on a
    machine without a display: it makes one env per mode in the instance's
    metadata["render_modes"], so "human" must not be listed there (the viewer would end the
    process) and "rgb_array" must render offscreen."""
    code = (
        "import warnings\n"
        "import gymnasium as gym\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "import jis_gym\n"
        "warnings.simplefilter('error')\n"
        f"for env_id in {ENV_IDS!r}:\n"
        "    env = gym.make(env_id).unwrapped\n"
        "    assert env.metadata['render_modes'] == ['rgb_array'], env.metadata\n"
        "    check_env(env, skip_render_check=False)\n"
        "    env.close()\n"
        "    print('checked', env_id)\n"
    )
    out = _run_python(code, _headless())
    assert "could not initialize GLFW" not in out.stderr, out.stderr
    assert out.returncode == 0, out.stderr
    for env_id in ENV_IDS:
        assert f"checked {env_id}" in out.stdout


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_at_the_defaults(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    env.close()


@pytest.mark.parametrize(
    ("display", "reason"),
    [
        (None, "neither DISPLAY nor WAYLAND_DISPLAY is set"),
        (":12345", "GLFW could not be initialised"),  # a display no X server serves
    ],
)
def test_human_render_mode_without_a_display_raises(display: str | None, reason: str) -> None:
    """render_mode="human" where MuJoCo's viewer cannot open raises a ValueError at
    construction, naming render_mode and the modes valid here; the process goes on (without
    the check, the viewer ends it: "ERROR: could not initialize GLFW", exit code 1)."""
    env = _headless()
    if display is not None:
        env["DISPLAY"] = display
    code = (
        "import gymnasium as gym\n"
        "import jis_gym\n"
        "from jis_gym.envs import HRP4WalkEnv\n"
        "assert 'human' in HRP4WalkEnv.metadata['render_modes']  # implemented\n"
        "try:\n"
        f"    gym.make({ENV_ID!r}, render_mode='human')\n"
        "except ValueError as exc:\n"
        "    print('ValueError:', exc)\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
        f"env = gym.make({ENV_ID!r}).unwrapped\n"
        "print('render_modes:', env.metadata['render_modes'])\n"
    )
    out = _run_python(code, env)
    assert "could not initialize GLFW" not in out.stderr, out.stderr
    assert out.returncode == 0, out.stderr + out.stdout
    message = out.stdout.split("ValueError:", 1)[1].splitlines()[0]
    assert "render_mode='human'" in message and "'rgb_array'" in message
    assert reason in message
    if display is None:
        assert "render_modes: ['rgb_array']" in out.stdout


# ----------------------------------------------------------------------------- timings
def test_info_is_deterministic_for_the_same_seed_and_actions() -> None:
    """Same seed, same actions: bitwise-equal infos (no wall-clock entries in them), as
    Gymnasium's check_env compares them (data_equivalence, here exact)."""
    from gymnasium.utils.env_checker import data_equivalence

    env = make(pushes="random")
    actions = np.random.default_rng(1).uniform(-1, 1, (3, 3))
    runs = []
    for _ in range(2):
        reset_info = env.reset(seed=4)[1]
        runs.append((reset_info, [env.step(a)[4] for a in actions]))
    env.close()
    (reset_a, steps_a), (reset_b, steps_b) = runs
    np.testing.assert_equal(reset_a, reset_b)  # NaN f and region before the first tick
    assert data_equivalence(steps_a, steps_b, exact=True)
    for info in [reset_a, *steps_a]:
        assert not set(TIMING_KEYS) & set(info)


def test_wall_clock_timings_in_last_timings() -> None:
    """The wall-clock cost of the last reset / step is in env.unwrapped.last_timings."""
    env = make(decision_period=0.05)
    assert env.get_wrapper_attr("last_timings") == StepTimings()  # before any reset
    env.reset(seed=0)
    after_reset = env.unwrapped.last_timings
    assert after_reset.ticks == 0 and after_reset.mpc_time_s == 0.0
    assert after_reset.wall_time_s > 0.0
    *_, info = env.step(np.zeros(3))
    timings = env.get_wrapper_attr("last_timings")
    assert timings is env.unwrapped.last_timings and timings is not after_reset
    assert timings.ticks == info["ticks"] == 5
    assert 0.0 < timings.qp_solve_time_s <= timings.mpc_time_s <= timings.wall_time_s
    env.close()


# ----------------------------------------------------------------------------- spaces, info
def test_spaces_observation_slices_info_and_reward_sum() -> None:
    env = make(max_episode_steps=20, decision_period=0.05)
    base = env.unwrapped
    assert env.action_space == gym.spaces.Box(-1, 1, (3,), np.float32)
    obs_space = env.observation_space
    assert obs_space.dtype == np.float32 and np.all(np.isfinite(obs_space.low))
    slices = base.observation_slices
    assert sum(s.stop - s.start for s in slices.values()) == obs_space.shape[0]
    for name in ("com_position", "com_velocity", "dcm", "region_lower", "region_upper",
                 "f_offset", "next_footsteps", "gait_phase", "support_foot",
                 "base_roll_pitch", "base_angular_velocity", "angular_momentum",
                 "velocity_command", "time_to_touchdown", "residual",
                 "previous_action"):  # fmt: skip
        assert name in slices
    assert base.dt == 0.05 and base.control_dt == 0.01  # one step(), one tick
    obs, info = env.reset(seed=0)
    assert obs_space.contains(obs)
    assert "pushes" in info
    np.testing.assert_allclose(obs[slices["velocity_command"]], [0.3, 0.0, 0.0], atol=1e-7)
    assert obs[slices["support_foot"]][0] == -1.0  # right foot supports the first swing
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3))
        assert obs_space.contains(obs) and obs.dtype == np.float32
        assert isinstance(reward, float) and math.isfinite(reward)
        for key in INFO_KEYS:
            assert key in info, key
        for key in TIMING_KEYS:
            assert key not in info, key
        total = 0.0
        for key in REWARD_KEYS:
            total += info[key]
        assert total == reward
        assert info["reward_alive"] > 0 and info["reward_feasibility"] <= 0
        assert info["ticks"] == 5
        assert not terminated
    np.testing.assert_allclose(info["time_s"], 0.5, atol=1e-9)
    env.close()


def test_reward_weights_scale_terms() -> None:
    env = make(reward_weights={"alive": 0.0, "feasibility": 2.0})
    env.reset(seed=0)
    _, reward, *_, info = env.step(np.zeros(3))
    assert info["reward_alive"] == 0.0
    env.close()
    with pytest.raises(ValueError, match="valid fields"):
        make(reward_weights={"bogus": 1.0})
    with pytest.raises(ValueError, match="alive"):
        make(reward_weights={"alive": -1.0})


# ----------------------------------------------------------------------------- determinism
def _rollout(seed: int, actions: np.ndarray, pushes) -> tuple[list[bytes], list[float], dict]:
    # A 4 s initial double support: the robot stands (and is pushed) for all 300 ticks.
    env = gym.make(ENV_ID, pushes=pushes, gait_overrides={"initial_double_support_s": 4.0})
    obs, info = env.reset(seed=seed)
    observations, rewards = [obs.tobytes()], []
    for a in actions:
        obs, reward, terminated, truncated, step_info = env.step(a)
        observations.append(obs.tobytes())
        rewards.append(reward)
        if terminated or truncated:
            break
    env.close()
    return observations, rewards, info


def test_determinism_same_seed_bitwise_over_300_ticks() -> None:
    """Two rollouts with the same seed and actions, default loop: equal bits."""
    pushes = PushDistribution(magnitude_n=(10.0, 30.0), window_s=(0.2, 2.5), count=2)
    actions = np.random.default_rng(7).uniform(-0.3, 0.3, (30, 3)).astype(np.float32)
    obs_a, rew_a, info_a = _rollout(3, actions, pushes)
    obs_b, rew_b, info_b = _rollout(3, actions, pushes)
    assert info_a["pushes"] == info_b["pushes"] and len(info_a["pushes"]) == 2
    assert len(obs_a) == len(obs_b) == 31 and len(rew_a) == 30  # 300 ticks
    assert obs_a == obs_b
    assert np.array_equal(np.array(rew_a), np.array(rew_b))


def test_different_seed_different_pushes() -> None:
    env = make(pushes="random")
    _, info1 = env.reset(seed=1)
    _, info2 = env.reset(seed=2)
    _, info1b = env.reset(seed=1)
    assert info1["pushes"] != info2["pushes"]
    assert info1["pushes"] == info1b["pushes"]
    env.close()


def test_fixed_and_no_pushes() -> None:
    from jis_gym.sim.simulator import Push

    env = make(pushes=[Push(angle_deg=0.0, magnitude_n=20.0, start_s=0.0, duration_s=0.02)])
    _, info = env.reset(seed=0)
    assert len(info["pushes"]) == 1
    _, _, _, _, info = env.step(np.zeros(3))
    assert info["push_active"] and info["push_force"][0] == pytest.approx(-20.0)
    env.close()
    env = make(pushes="none")
    _, info = env.reset(seed=0)
    assert info["pushes"] == []
    env.close()


# ----------------------------------------------------------------------------- plans
def _direct_plan(env: gym.Env) -> FootstepPlan:
    m = env.unwrapped.sim.measure()
    soles = [
        (m.sole_positions[i, 0], m.sole_positions[i, 1],
         math.atan2(m.sole_rotations[i][1, 0], m.sole_rotations[i][0, 0]))
        for i in range(2)
    ]  # fmt: skip
    return plan_from_velocity(
        gait_preset("standard"), soles[0], soles[1],
        sole_height_m=float(m.sole_positions[:, 2].mean()),
    )  # fmt: skip


def test_mpc_mode_executes_nominal_plan() -> None:
    env = make(mode="mpc", max_episode_steps=50)
    env.reset(seed=0)
    direct = _direct_plan(env)  # the robot is at rest right after reset
    base = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(5):
        *_, info = env.step(rng.uniform(-1, 1, 3))  # ignored
        assert not np.any(info["residual_applied"])
    _, *_, info = env.step(None)
    assert base.plan is base.nominal_plan and base.mpc.plan is base.nominal_plan
    np.testing.assert_array_equal(base.plan.positions, direct.positions)
    np.testing.assert_array_equal(base.plan.yaws, direct.yaws)
    np.testing.assert_array_equal(base.plan.t_land, direct.t_land)
    env.close()


def test_residual_shift_moves_the_next_footprint_at_the_rate_limit() -> None:
    """In double support the action shifts the next footprint (and every later one) in the
    stance frame, moving at most max_shift_rate_mps per second towards the request; the
    next footprint moves with a_x2, a_y2 (adjusted_steps=2); timing waits for the swing."""
    action = {"base": "nominal", "feasibility_filter": False, "adjusted_steps": 2,
              "max_shift_rate_mps": 1.0}  # fmt: skip
    env = make(action=action, max_episode_steps=50)
    env.reset(seed=0)
    base = env.unwrapped
    nominal = base.nominal_plan
    a = np.array([1.0, 0.5, 1.0, -0.5, 0.0])
    *_, info = env.step(a)  # one tick: 0.01 m at most
    assert info["footstep_index"] == 2
    # (the stance sole's measured yaw, ~1e-4 rad, turns the shift by ~1e-5 m)
    np.testing.assert_allclose(info["residual_requested"][:2], [0.01, 0.01], atol=1e-5)
    for _ in range(20):
        *_, info = env.step(a)
    np.testing.assert_allclose(info["residual_applied"], [0.1, 0.05, 0.0, -0.05, 0.0], atol=2e-5)
    shifted = nominal.positions[:, :2] + info["residual_applied"][:2]
    np.testing.assert_allclose(base.plan.positions[2, :2], shifted[2], atol=1e-12)
    next_shift = info["residual_applied"][:2] + info["residual_applied"][3:]
    np.testing.assert_allclose(base.plan.positions[3, :2], nominal.positions[3, :2] + next_shift,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(base.plan.t_land, nominal.t_land)  # no swing yet
    assert base.mpc.plan is base.plan
    # Out-of-range actions are clipped to [-1, 1].
    for _ in range(5):
        *_, info = env.step(np.array([5.0, 0.5, 0.0, -0.5, 0.0]))
    assert info["residual_applied"][0] == pytest.approx(0.1, abs=2e-5)
    env.close()


def test_decision_once_per_footstep() -> None:
    env = gym.make(ENV_ID, mode="mpc", decision_period="footstep")
    env.reset(seed=0)
    *_, terminated, truncated, info = env.step(None)
    # First decision: until the first swing foot (footstep 2) touches down at 1.0 + 0.7 s.
    assert info["time_s"] == pytest.approx(1.7) or terminated
    assert info["ticks"] == 170 or terminated
    env.close()


@pytest.mark.parametrize("settle_s", [0.0, 0.03])
def test_truncated_at_plan_end(monkeypatch: pytest.MonkeyPatch, settle_s: float) -> None:
    """The episode truncates at the plan's end, or settle_s later, standing."""
    monkeypatch.setattr(FootstepPlan, "end_time", property(lambda self: 0.05))
    env = make(mode="mpc", max_episode_steps=100, settle_s=settle_s)
    env.reset(seed=0)
    for k in range(20):  # noqa: B007 - k is checked after the loop
        _, _, terminated, truncated, info = env.step(None)
        if terminated or truncated:
            break
    assert truncated and not terminated and k == 4 + round(settle_s / 0.01)
    assert info["truncation_reason"] == "plan_end"
    assert info["time_s"] == pytest.approx(0.05 + settle_s)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(None)
    env.close()


def test_plan_steps_are_drawn_per_episode() -> None:
    """plan_steps=(low, high): each reset draws the plan's steps, from the seed."""
    env = make(plan_steps=(2, 5))
    drawn = [env.reset(seed=s)[1]["plan_steps"] for s in range(12)]
    assert set(drawn) <= {2, 3, 4, 5} and len(set(drawn)) > 1
    assert drawn == [env.reset(seed=s)[1]["plan_steps"] for s in range(12)]
    assert env.unwrapped.plan.num_swings == drawn[-1]
    assert make().reset(seed=0)[1]["plan_steps"] == 15  # the gait's own
    env.close()


@pytest.mark.parametrize("plan_steps", [(0, 3), (4, 2), (1.5, 3), (3,), "3-5", (True, 3)])
def test_plan_steps_rejects_bad_values(plan_steps: object) -> None:
    with pytest.raises(ValueError, match=r"plan_steps must be None or integers \(low, high\)"):
        make(plan_steps=plan_steps)


@pytest.mark.parametrize("settle_s", [-0.1, 11.0, float("nan"), "1"])
def test_settle_s_rejects_bad_values(settle_s: object) -> None:
    with pytest.raises(ValueError, match=r"settle_s must be in \[0, 10\] s"):
        make(settle_s=settle_s)


def test_push_recovery_v3_settles_one_second() -> None:
    spec = gym.spec("jis_gym/HRP4PushRecovery-v3")
    v2 = gym.spec("jis_gym/HRP4PushRecovery-v2")
    assert spec.kwargs["settle_s"] == 1.0
    assert {k: v for k, v in spec.kwargs.items() if k != "settle_s"} == v2.kwargs
    assert spec.max_episode_steps * 0.1 >= 16.7 + 1.0  # the longest plan and its settle


def test_time_limit_truncates() -> None:
    env = make(max_episode_steps=3)
    env.reset(seed=0)
    results = [env.step(np.zeros(3)) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True]
    env.close()


# ----------------------------------------------------------------------------- termination
def test_termination_reasons(monkeypatch: pytest.MonkeyPatch) -> None:
    from jis_gym.sim.simulator import SimulationDiverged, Simulator

    env = make(max_episode_steps=50)
    env.reset(seed=0)
    original = Simulator.step

    def diverge(self, q_ref, qdot_ref=None, joint_acceleration=None):
        raise SimulationDiverged("boom")

    monkeypatch.setattr(Simulator, "step", diverge)
    _, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert (
        terminated
        and info["termination_reason"] == "diverged"
        and "boom" in info["termination_detail"]
    )
    assert math.isfinite(reward)
    monkeypatch.setattr(Simulator, "step", original)

    # QP failures: every solve reports failure; 5 in a row end the episode.
    from jis_gym.mpc.qp import QPResult, QPStatus

    env.reset(seed=0)
    solver = env.unwrapped.mpc.solver
    real_solve = solver.solve
    def failing(problem):
        r = real_solve(problem)
        return QPResult(QPStatus.INFEASIBLE, False, r.x, solver=r.solver)

    solver.solve = failing
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(3))
        steps += 1
        if terminated or truncated:
            break
    assert info["termination_reason"] == "qp_failure" and steps == 5
    env.close()


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([np.nan, 0.0, 0.0]), "NaN"),
        (np.array([np.inf, 0.0, 0.0]), "inf"),
        (np.zeros(2), "shape"),
        (np.zeros((1, 3)), "shape"),
        ("abc", "numeric"),
    ],
)
@pytest.mark.parametrize("mode", ["residual", "mpc"])
def test_bad_actions_raise(mode: str, action, match: str) -> None:
    env = make(mode=mode)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mode": "plain"}, r"\['residual', 'mpc'\]"),
        ({"gait": "fast"}, "standard.*long-step.*short-step.*push-recovery.*velocity"),
        ({"decision_period": "sometimes"}, "footstep"),
        ({"decision_period": 0.015}, "multiple"),
        ({"decision_period": -1.0}, "multiple"),
        ({"render_mode": "ascii"}, "rgb_array"),
        ({"pushes": "lots"}, "random"),
        ({"pushes": {"force": 3}}, "valid fields"),
        ({"pushes": {"magnitude_n": (5.0, 1.0)}}, "magnitude_n"),
        ({"controller": {"horizon": 3}}, "valid fields.*control_steps"),
        ({"controller": {"solver": "cplex"}}, "daqp"),
        ({"gait_overrides": {"speed": 1}}, "valid fields.*velocity_mps"),
        ({"velocity_command": (0.1, 0.0)}, "velocity_command"),
        ({"action": {"max_shift_m": 0.0}}, r"action.max_shift_m.*\(0, 0.3\]"),
        ({"action": {"adjusted_steps": 3}}, "action.adjusted_steps.*1 or 2"),
        ({"action": {"base": "oracle"}}, "action.base.*nominal.*adaptation"),
        ({"action": {"reach": 1}}, "valid fields"),
        ({"controller": "ismpc"}, "mode='residual' needs controller 'jis'"),
        ({"max_qp_failures": 0}, "max_qp_failures"),
        ({"setup": "dart"}, "setup.*('servo', 'paper'|'paper', 'servo')"),
        ({"controller": {"step_adaptation": StepAdaptationConfig()}}, "action.base"),
        ({"mode": "mpc", "controller": {"step_adaptation": {"lag": 1}}}, "valid fields"),
    ],
)
def test_bad_kwargs_raise_with_valid_values(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        HRP4WalkEnv(**kwargs)


def test_gait_options_and_controller_passthrough() -> None:
    from jis_gym.mpc.config import MPCConfig

    env = HRP4WalkEnv(gait="velocity", velocity_command=(0.2, 0.05, 0.1))
    assert env.gait_config.lateral_velocity_mps == 0.05 and env.gait_config.yaw_rate_rps == 0.1
    env = HRP4WalkEnv(gait="long-step", controller={"solver": "osqp"})
    assert env.mpc_config.solver == "osqp" and env.mpc_config.com_height == 0.76
    cfg = MPCConfig(control_steps=8)
    env = HRP4WalkEnv(gait="short-step", controller=cfg)
    assert env.mpc_config is cfg and env.gait_config.single_support_s == 0.4
    env = HRP4WalkEnv(gait="push-recovery", decision_period="footstep")
    assert env.gait_config.velocity_mps == 0.2 and env.metadata["render_fps"] == 1


# ----------------------------------------------------------------------------- lifecycle
def test_close_twice_and_pickle() -> None:
    env = HRP4WalkEnv(**FAST, pushes="random")
    obs, _ = env.reset(seed=5)
    clone = pickle.loads(pickle.dumps(env))
    obs2, _ = clone.reset(seed=5)
    assert np.array_equal(obs, obs2)
    o1 = env.step(np.full(3, 0.2))
    o2 = clone.step(np.full(3, 0.2))
    assert np.array_equal(o1[0], o2[0]) and o1[1] == o2[1]
    env.close()
    env.close()
    clone.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(3))


def test_step_before_reset_raises() -> None:
    env = HRP4WalkEnv(**FAST)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_render_without_mode_warns() -> None:
    env = make()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None
    env.close()


def test_rgb_array_frames() -> None:
    env = make(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.zeros(3))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (120, 160, 3) and frame.max() > 0
    env.close()
    env.close()


# ----------------------------------------------------------------------------- vector, PPO
def _env_fn():
    # Subprocess workers import jis_gym through the module path of this function.
    return gym.make("jis_gym/HRP4Walk-v1", decision_period=0.01, max_episode_steps=4)


def test_async_vector_env() -> None:
    envs = gym.vector.AsyncVectorEnv([_env_fn, _env_fn])
    obs, info = envs.reset(seed=[0, 1])
    assert obs.shape == (2, 40 + 3)  # 40 entries, then the previous action
    for _ in range(5):  # crosses the time limit: autoreset
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert np.all(np.isfinite(obs)) and reward.shape == (2,)
    timings = envs.get_attr("last_timings")  # wall-clock timings reach through the workers
    assert len(timings) == 2 and all(isinstance(t, StepTimings) for t in timings)
    envs.close()


def test_sb3_subproc_vec_env() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([_env_fn, _env_fn])
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (2, 40 + 3)  # 40 entries, then the previous action
    for _ in range(5):
        obs, reward, done, infos = venv.step(np.zeros((2, 3), dtype=np.float32))
        assert np.all(np.isfinite(obs)) and len(infos) == 2
    venv.close()


def test_ppo_smoke() -> None:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = _env_fn()
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=32)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action)
    env.close()


@pytest.mark.slow
def test_plain_mpc_walks_the_standard_gait_to_the_end() -> None:
    """mode="mpc", no pushes, the default loop (setup="paper"): the 15-step standard gait
    ends with the plan, not a fall."""
    env = gym.make("jis_gym/HRP4Walk-v1", mode="mpc", gait="standard")
    env.reset(seed=0)
    terminated = truncated = False
    info: dict = {}
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    env.close()
    assert not terminated, info["termination_reason"]
    assert info["truncation_reason"] == "plan_end"
    assert info["com"][0] > 4.0  # 14 step lengths of 0.3 m


def test_ismpc_is_selectable_as_the_low_level_controller() -> None:
    """controller="ismpc" runs the IS-MPC baseline inside the same environment."""
    env = gym.make("jis_gym/HRP4Walk-v1", mode="mpc", controller="ismpc")
    env.reset(seed=0)
    assert type(env.unwrapped.mpc).__name__ == "IsMpc"
    _, reward, terminated, _, info = env.step(env.action_space.sample())
    env.close()
    assert np.isfinite(reward) and not terminated and info["qp_ok"]


def test_paper_setup_closes_the_loop_on_the_measured_state() -> None:
    """setup="paper": acceleration-actuated joints, MPC from the measured state; an
    explicit MPCConfig keeps its own loop settings."""
    from jis_gym.mpc.config import MPCConfig

    env = gym.make("jis_gym/HRP4Walk-v1", mode="mpc", setup="paper")
    base = env.unwrapped
    assert base.sim.config.actuation == "acceleration"
    assert base.mpc_config.feedback == "measured"
    assert base.mpc_config.double_support_contact == "support"
    assert base.mpc_config.touchdown_constraint
    env.reset(seed=0)
    for _ in range(10):  # 1 s: the ZMP moves onto the first support foot
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and not (terminated or truncated) and info["qp_ok"]
    assert info["com"][1] < -0.03
    env.close()
    cfg = MPCConfig()
    assert HRP4WalkEnv(setup="paper", controller=cfg).mpc_config is cfg


def test_default_setup_is_paper_and_servo_is_selectable() -> None:
    """The loop is closed as in the paper unless setup="servo" is given; either way the
    world and the MPC's loop settings are the setup's (jis_gym.setups)."""
    from jis_gym.setups import loop_setup

    cases = (({}, "paper", "acceleration"), ({"setup": "servo"}, "servo", "position"))
    for kwargs, name, actuation in cases:
        env = HRP4WalkEnv(**kwargs)
        setup = loop_setup(name)
        assert env.setup_name == name and env.setup == setup
        assert env.sim.config == setup.world and env.sim.config.actuation == actuation
        assert env.mpc_config == setup.mpc_config(com_height=env.gait_config.com_height_m)
        env.close()


def test_unknown_controller_name_lists_the_valid_ones() -> None:
    """An unknown controller name raises with the list of valid names."""
    with pytest.raises(ValueError, match="jis, jis-adapt, ismpc"):
        gym.make("jis_gym/HRP4Walk-v1", controller="lqr")


@pytest.mark.slow
def test_plain_mpc_mode_with_step_adaptation_absorbs_60_n_from_the_left() -> None:
    """mode="mpc" with the feasibility-driven step adaptation (the model-based baseline for
    the learned residuals): 60 N from the left at t = 3 s, which the fixed plan does not
    absorb, ends the 8-step push gait standing; the plan the environment reports (and
    observes) is the one the MPC adapted."""
    from jis_gym.sim.simulator import Push

    env = HRP4WalkEnv(
        mode="mpc", gait="push-recovery", gait_overrides={"num_steps": 8}, setup="paper",
        decision_period="footstep", controller={"step_adaptation": {}},
        pushes=[Push(angle_deg=90.0, magnitude_n=60.0, start_s=3.0, duration_s=0.1)],
    )  # fmt: skip
    env.reset(seed=0)
    nominal = env.plan
    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(None)
    assert truncated and not terminated, info["termination_reason"]
    assert env.plan is env.mpc.plan and len(env.mpc.adaptations) >= 1
    assert env.plan.t_land[4] < nominal.t_land[4] - 0.05
    env.close()


def test_gait_mixture_draws_a_gait_per_episode_with_its_mpc_settings() -> None:
    """A sequence of gaits: every reset draws one (seeded), with that gait's CoM height."""
    from jis_gym.training.train import eval_episodes

    env = gym.make("jis_gym/HRP4PushRecovery-v2").unwrapped
    drawn = {}
    for seed in range(12):
        _, info = env.reset(seed=seed)
        k = info["gait_index"]
        g, mpc = env.gait_config, env.mpc
        drawn[k] = (g.velocity_mps, env.mpc_config.com_height, mpc.config.com_height)
        _, again = env.reset(seed=seed)
        assert again["gait_index"] == k and again["pushes"] == info["pushes"]
    assert set(drawn) == {0, 1, 2, 3}
    assert drawn[2] == (0.5, 0.76, 0.76)  # long-step: the paper's lowered CoM
    assert drawn[0][0] == 0.2 and drawn[0][1:] == (0.77, 0.77)
    env.close()
    with pytest.raises(ValueError, match="velocity_command: only with a single gait"):
        HRP4WalkEnv(gait=("standard", "long-step"), velocity_command=(0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match="non-empty sequence"):
        HRP4WalkEnv(gait=())
    episodes = eval_episodes("jis_gym/HRP4PushRecovery-v2")
    assert len(episodes) == 27 and {e["gait"] for e in episodes[24:]} == {
        "standard", "long-step", "short-step"}
    assert {e["gait"] for e in episodes[:24]} == {"push-recovery"}
    starts = {e["pushes"][0].start_s for e in episodes[:24]}
    assert starts == {2.3, 3.8}  # two instants of the cycle, neither the campaign's 3 s
    assert len(eval_episodes("jis_gym/HRP4PushRecovery-v1")) == 24
    assert all(e["plan_steps"] is None for e in episodes)  # fixed plans, whatever the run
