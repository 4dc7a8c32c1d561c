"""Demonstrations by search and their behaviour cloning (jis_gym.training.demonstrations,
jis_gym.training.cloning)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import jis_gym  # noqa: F401 - registers the ids
from jis_gym.sim.simulator import Push
from jis_gym.training import Policy
from jis_gym.training.cloning import CloningConfig, build_dataset, fit_policy
from jis_gym.training.demonstrations import (
    CANDIDATES,
    Demonstration,
    SearchConfig,
    _snapshot,
    search_episode,
)
from jis_gym.training.policy import policy_digest

#: jis-adapt's first failure from 60° on the paper's grid (the campaign's 8-step gait).
PUSHED = dict(gait="push-recovery", settle_s=1.0, gait_overrides={"num_steps": 8},
              pushes=[Push(angle_deg=60.0, magnitude_n=50.0, start_s=3.0, duration_s=0.1)],
              max_episode_steps=1000)  # fmt: skip


def test_candidates_are_the_nonzero_corners_smallest_first():
    assert len(CANDIDATES) == 26 and len(set(CANDIDATES)) == 26
    assert (0.0, 0.0, 0.0) not in CANDIDATES
    nonzero = [sum(x != 0 for x in a) for a in CANDIDATES]
    assert nonzero == sorted(nonzero)


def test_snapshot_continues_the_episode_bit_for_bit():
    env = gym.make("jis_gym/HRP4Walk-v1", gait="push-recovery", pushes=PUSHED["pushes"],
                   gait_overrides={"num_steps": 4}).unwrapped  # fmt: skip
    env.reset(seed=0)
    for _ in range(28):
        env.step(np.zeros(3))
    clone = _snapshot(env)
    action = np.array([0.4, -0.8, 0.5])
    a = [env.step(action)[0] for _ in range(12)]
    b = [clone.step(action)[0] for _ in range(12)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    # The copy is independent: stepping it did not move the original.
    assert env.sim.data.time == pytest.approx(clone.sim.data.time)
    assert env.sim.data is not clone.sim.data
    assert copy.deepcopy(env.controller.mpc.solver)._model is None


def test_search_finds_the_first_saving_action_and_holds_it_over_the_window():
    # (-1, 0, 0) does not save this push and (0, -1, 0) does (a 1-s hold).
    config = SearchConfig(env_id="jis_gym/HRP4Walk-v1", env_kwargs=PUSHED,
                          candidates=((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)))  # fmt: skip
    demo = search_episode(0, config)
    assert demo.outcome == "saved" and demo.tried == 2
    np.testing.assert_array_equal(demo.action, [0.0, -1.0, 0.0])
    t0, t1 = demo.hold_window_s
    assert 3.05 <= t0 < 3.15 and t1 == pytest.approx(t0 + 1.0)
    held = np.any(demo.actions != 0.0, axis=1)
    assert np.all(demo.times_s[held] >= t0 - 1e-9) and np.all(demo.times_s[held] < t1)
    assert held.sum() == 10 and np.all(demo.actions[held] == demo.action)
    assert demo.times_s[-1] > 9.0  # walked its plan and the 1-s stop
    assert demo.observations.shape == (len(demo.times_s), 43)


def test_search_config_names_the_field_and_range():
    with pytest.raises(ValueError, match="hold_s must be in"):
        SearchConfig(hold_s=0.0)
    with pytest.raises(ValueError, match="react_s must be in"):
        SearchConfig(react_s=-0.1)
    with pytest.raises(ValueError, match="candidates"):
        SearchConfig(candidates=((2.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="cloning epochs"):
        CloningConfig(epochs=0)
    with pytest.raises(ValueError, match="validation_fraction"):
        CloningConfig(validation_fraction=1.0)


def _synthetic(seed: int, outcome: str, rng) -> Demonstration:
    """30 decisions; a 'push' at decision 10 sets obs[0] to ±1 for 5 decisions, and the
    saving action is (sign, 0, 0) over them; previous_action (obs[-3:]) copies the label."""
    n = 30
    obs = rng.normal(0.0, 0.1, size=(n, 8))
    sign = 1.0 if seed % 2 else -1.0
    actions = np.zeros((n, 3))
    obs[10:15, 0] = sign
    if outcome == "saved":
        actions[10:15, 0] = sign
    obs[1:, -3:] = actions[:-1]
    times = 0.1 * np.arange(n)
    return Demonstration(seed=seed, outcome=outcome, observations=obs, actions=actions,
                         times_s=times, action=np.array([sign, 0.0, 0.0]),
                         hold_window_s=(1.0, 1.5), tried=1, pushes=[{}])  # fmt: skip


def test_dataset_keeps_what_teaches_and_balances_the_hold_windows():
    rng = np.random.default_rng(0)
    demos = [_synthetic(s, outcome, rng) for s, outcome in
             ((1, "saved"), (2, "walked"), (3, "unsaved"))]  # fmt: skip
    data = build_dataset(demos, react_weight=0.5)
    assert len(data.actions) == 30 + 30 + 10  # the unsaved one up to its hold
    assert data.react.sum() == 5
    total = data.weights.sum()
    assert data.weights[data.react].sum() / data.weights[~data.react].sum() == pytest.approx(0.5)
    assert total == pytest.approx(len(data.actions))


def test_hold_windows_saved_by_the_zero_action_can_be_weighed_apart():
    rng = np.random.default_rng(0)
    demos = [_synthetic(s, outcome, rng) for s, outcome in
             ((1, "saved"), (2, "walked"), (3, "saved"))]  # fmt: skip
    demos[2] = dataclasses.replace(demos[2], action=np.zeros(3),
                                   actions=np.zeros_like(demos[2].actions))  # fmt: skip
    pooled = build_dataset(demos, react_weight=0.5)
    np.testing.assert_array_equal(pooled.react_zero, pooled.react & (pooled.episode == 3))
    assert pooled.weights[pooled.react].sum() / pooled.weights[~pooled.react].sum() == (
        pytest.approx(0.5))
    split = build_dataset(demos, react_weight=0.1, zero_react_weight=0.4)
    other = split.weights[~split.react].sum()
    corner = split.react & ~split.react_zero
    assert corner.sum() == 5 and split.react_zero.sum() == 5
    assert split.weights[corner].sum() / other == pytest.approx(0.1)
    assert split.weights[split.react_zero].sum() / other == pytest.approx(0.4)
    with pytest.raises(ValueError, match="zero_react_weight"):
        CloningConfig(zero_react_weight=0.0)


def test_cloned_policy_acts_on_the_state_not_on_its_last_action():
    rng = np.random.default_rng(0)
    demos = [_synthetic(s, "saved" if s % 3 else "walked", rng) for s in range(40)]
    slices = {"state": slice(0, 5), "previous_action": slice(5, 8)}
    config = CloningConfig(hidden=(32, 32), epochs=150, batch_size=64, validation_fraction=0.2,
                           masked=("previous_action",), mirror=False)
    policy, record = fit_policy(demos, config, slices, metadata={"env_id": "test"}, log=None)
    assert isinstance(policy, Policy) and policy.metadata["algo"] == "bc"
    assert record["validation_hold_sign_agreement"] > 0.9
    assert record["validation_zero_mean_abs"] < 0.2
    probe = np.zeros(8)
    probe[0] = 1.0
    assert policy(probe)[0] > 0.5
    probe[0] = -1.0
    assert policy(probe)[0] < -0.5
    # The masked input does not move the action: copying the last action is not learnt.
    quiet = np.zeros(8)
    loud = quiet.copy()
    loud[5:] = (1.0, -1.0, 1.0)
    np.testing.assert_allclose(policy(quiet), policy(loud), atol=1e-5)
    assert math.isfinite(record["best_validation_loss"])


def test_jis_train_bc_searches_fits_and_resumes(tmp_path, capsys):
    from jis_gym.training.train import main

    conf = tmp_path / "bc.yml"
    conf.write_text(
        "jis_gym/HRP4Walk-v1:\n  n_episodes: 1\n  n_envs: 1\n  refine_episodes: 1\n"
        "  refine_rounds: 2\n"
        "  search:\n    candidates: [[-1, 0, 0], [0, -1, 0]]\n"
        "  cloning:\n    hidden: [16]\n    epochs: 3\n    validation_fraction: 0.0\n"
    )
    out = tmp_path / "run"
    pushes = ("pushes:{magnitude_n: [50, 50], angles_deg: [60], window_s: [3, 3], "
              "duration_s: [0.1, 0.1]}")  # fmt: skip
    args = ["--algo", "bc", "--conf-file", str(conf), "--out", str(out), "--no-progress",
            "--env-kwargs", "gait:push-recovery", "gait_overrides:{num_steps: 8}",
            "settle_s:1.0", pushes]  # fmt: skip
    assert main(args) == 0
    record = json.loads((out / "training.json").read_text())
    assert record["demonstrations"] == {"walked": 0, "saved": 1, "unsaved": 0}
    assert sum(record["demonstrations_round1"].values()) == 1  # seed 1, by policy_round0
    search1 = json.loads((out / "demonstrations-round1" / "search.json").read_text())
    assert search1["candidates"][0] == [0.0, 0.0, 0.0]
    assert search1["policy_digest"] == policy_digest(out / "policy_round0")
    # Round 2 (DAgger): seed 2, searched where round 1's fit falls.
    assert sum(record["demonstrations_round2"].values()) == 1
    search2 = json.loads((out / "demonstrations-round2" / "search.json").read_text())
    assert search2["policy_digest"] == policy_digest(out / "policy_round1")
    assert (out / "demonstrations-round2" / "seed-000002.npz").is_file()
    assert record["round1_fit"]["epochs"] == record["fit"]["epochs"]
    policy = Policy.load(out / "policy_final")
    assert policy.metadata["algo"] == "bc" and policy.metadata["env_id"] == "jis_gym/HRP4Walk-v1"
    assert policy.metadata["env_kwargs"]["action"]["base"] == "adaptation"
    assert policy(np.zeros(policy.observation_size)).shape == (3,)
    # Again: nothing is searched again (round 0's fit is loaded), the final fit is repeated.
    searched = [out / "demonstrations" / "seed-000000.npz",
                out / "demonstrations-round1" / "seed-000001.npz",
                out / "policy_round1.npz", out / "demonstrations-round2" / "seed-000002.npz"]
    before = [p.stat().st_mtime_ns for p in searched]
    assert main(args) == 0
    assert [p.stat().st_mtime_ns for p in searched] == before
    assert json.loads((out / "training.json").read_text())["calls"].__len__() == 2
    capsys.readouterr()
    assert main([*args, "--timesteps", "10"]) == 2
    assert "--timesteps does not apply to --algo bc" in capsys.readouterr().err


def test_mirror_image_of_the_standard_gait_is_its_next_step():
    """One step later, the unpushed standard gait observes the mirror image of what it
    observes now (HRP-4 and the gait are symmetric); without the mirror it does not."""
    from jis_gym.envs.action import mirror_action
    from jis_gym.envs.observation import mirror_map

    env = gym.make("jis_gym/HRP4Walk-v1", gait="standard", max_episode_steps=1000).unwrapped
    obs, _ = env.reset(seed=0)
    perm, sign = mirror_map(env.observation_slices)
    observations = [obs]
    for _ in range(80):
        observations.append(env.step(np.zeros(3))[0])
    o = np.array(observations, dtype=np.float64)
    gait = env.gait_config
    step = int(round((gait.single_support_s + gait.double_support_s) / env.dt))
    now, later = o[50 : 50 + step], o[50 + step : 50 + 2 * step]
    span = np.ptp(o[50:], axis=0) + 0.05
    assert np.max(np.abs(now[:, perm] * sign - later) / span) < 0.25
    assert np.max(np.abs(now - later) / span) > 0.9  # (the support foot, the contacts, ...)
    np.testing.assert_array_equal(perm[perm], np.arange(len(perm)))  # an involution
    np.testing.assert_array_equal((now[:, perm] * sign)[:, perm] * sign, now)
    np.testing.assert_array_equal(mirror_action(np.array([0.1, 0.2, 0.3])), [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(mirror_action(np.arange(5.0))[[1, 4]], [-1.0, -4.0])


def test_search_of_a_policys_failure_labels_its_prefix_zero_and_tries_zero_first():
    """A policy holding (1, 1, 0) falls on a 30-N push from 60° that the zero residual
    walks; searched from its own state, the zero action (listed first) saves it, and the
    demonstration says so: zero before the hold and over it, with the hold marked."""
    kwargs = PUSHED | {"pushes": [Push(angle_deg=60.0, magnitude_n=30.0, start_s=3.0,
                                       duration_s=0.1)]}  # fmt: skip
    config = SearchConfig(env_id="jis_gym/HRP4Walk-v1", env_kwargs=kwargs,
                          candidates=((0.0, 0.0, 0.0), (0.0, -1.0, 0.0)))  # fmt: skip

    def harmful(observation):
        assert observation.shape == (43,)
        return np.array([1.0, 1.0, 0.0])

    demo = search_episode(0, config, policy=harmful)
    assert demo.outcome == "saved" and demo.tried == 1
    assert not demo.actions.any()  # labels: zero throughout
    t0, t1 = demo.hold_window_s
    assert 3.05 <= t0 < 3.15 and demo.times_s[-1] > 9.0
    # The prefix is the policy's own run: its residual shows in the observation.
    env = gym.make("jis_gym/HRP4Walk-v1", **kwargs).unwrapped
    obs, _ = env.reset(seed=0)
    residual = env.observation_slices["residual"]
    zero_run = [obs] + [env.step(np.zeros(3))[0] for _ in range(20)]
    assert np.abs(demo.observations[20, residual] - zero_run[20][residual]).max() > 0.1
    # The hold window of a saved episode is marked, the zero action's too.
    data = build_dataset([demo], react_weight=0.5)
    in_window = (demo.times_s >= t0 - 1e-9) & (demo.times_s < t1 - 1e-9)
    np.testing.assert_array_equal(data.react, in_window)
    assert data.react.sum() == 10
    # Where the policy walks, only its decisions before the hold are kept, labelled zero.
    walked = search_episode(0, config, policy=lambda o: np.array([0.0, 1.0, 0.0]))
    assert walked.outcome == "walked" and not walked.actions.any()
    assert np.all(walked.times_s < walked.hold_window_s[0]) and len(walked.times_s) > 20


def test_select_last_keeps_the_last_epoch_and_select_is_validated():
    rng = np.random.default_rng(1)
    demos = [_synthetic(s, "saved" if s % 3 else "walked", rng) for s in range(12)]
    slices = {"state": slice(0, 5), "previous_action": slice(5, 8)}
    config = CloningConfig(hidden=(8,), epochs=7, batch_size=64, masked=("previous_action",),
                           mirror=False, select="last")  # fmt: skip
    _, record = fit_policy(demos, config, slices, log=None)
    assert record["epochs"] == 7 and record["best_epoch"] == 6
    with pytest.raises(ValueError, match="cloning select must be"):
        CloningConfig(select="best")


def test_an_ensemble_acts_with_its_members_mean_action_and_keeps_member_zero(tmp_path):
    rng = np.random.default_rng(2)
    demos = [_synthetic(s, "saved" if s % 3 else "walked", rng) for s in range(12)]
    slices = {"state": slice(0, 5), "previous_action": slice(5, 8)}
    single = CloningConfig(hidden=(8, 8), epochs=5, batch_size=64, masked=("previous_action",),
                           mirror=False)  # fmt: skip
    one, _ = fit_policy(demos, single, slices, log=None)
    three, record = fit_policy(demos, dataclasses.replace(single, members=3), slices, log=None)
    assert three.members == 3 and one.members == 1
    assert [w.shape for w in three.weights] == [(3, 8, 8), (3, 8, 8), (3, 3, 8)]
    assert len(record["member_fits"]) == 3
    # Member 0 is the single fit, weight for weight; the others differ from it.
    for w1, w3 in zip(one.weights, three.weights, strict=True):
        np.testing.assert_array_equal(w3[0], w1)
        assert not np.array_equal(w3[1], w1)
    members = [
        Policy(weights=tuple(w[m] for w in three.weights), biases=tuple(b[m] for b in three.biases),
               activations=three.activations, squash=three.squash, obs_mean=three.obs_mean,
               obs_var=three.obs_var)
        for m in range(3)
    ]  # fmt: skip
    obs = rng.normal(size=(4, 8))
    want = np.mean([p(obs) for p in members], axis=0)
    np.testing.assert_allclose(three(obs), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(three(obs[1]), want[1], rtol=0, atol=1e-12)
    loaded = Policy.load(three.save(tmp_path / "ensemble"))
    assert loaded.members == 3
    assert json.loads((tmp_path / "ensemble.json").read_text())["members"] == 3
    np.testing.assert_array_equal(loaded(obs), three(obs))
    with pytest.raises(ValueError, match="members must be an integer >= 1"):
        CloningConfig(members=0)
    with pytest.raises(ValueError, match="as many members in every layer"):
        Policy(weights=(three.weights[0], one.weights[1], one.weights[2]), biases=three.biases,
               activations=three.activations)  # fmt: skip


def _blend_and_variant(seed: int, **option):
    """A small two-member fit of synthetic demonstrations, and the same fit with the
    cloning ``option``; (blend, variant, rng)."""
    rng = np.random.default_rng(seed)
    demos = [_synthetic(s, "saved" if s % 3 else "walked", rng) for s in range(12)]
    slices = {"state": slice(0, 5), "previous_action": slice(5, 8)}
    config = CloningConfig(hidden=(8, 8), epochs=5, batch_size=64, masked=("previous_action",),
                           mirror=False, members=2)  # fmt: skip
    blend, _ = fit_policy(demos, config, slices, log=None)
    variant, _ = fit_policy(demos, dataclasses.replace(config, **option), slices, log=None)
    return blend, variant, rng


def test_nearest_label_acts_with_the_nearest_demonstrated_value(tmp_path):
    blend, nearest, rng = _blend_and_variant(3, nearest_label=True)
    assert blend.action_levels is None and nearest.action_levels == (-1.0, 0.0, 1.0)
    obs = rng.normal(0.0, 1.0, size=(64, 8))
    mean = blend(obs)
    assert not np.isin(mean, (-1.0, 0.0, 1.0)).all()
    # The same fit, each component rounded to the nearest label: exactly zero below 0.5.
    np.testing.assert_array_equal(nearest(obs), np.round(mean) + 0.0)
    assert (nearest(obs)[np.abs(mean) < 0.5] == 0.0).all()
    loaded = Policy.load(nearest.save(tmp_path / "nearest"))
    assert loaded.action_levels == (-1.0, 0.0, 1.0)
    np.testing.assert_array_equal(loaded(obs), nearest(obs))
    assert Policy.load(blend.save(tmp_path / "blend")).action_levels is None
    with pytest.raises(ValueError, match="action_levels must be strictly ascending"):
        dataclasses.replace(nearest, action_levels=(1.0, 0.0))
    with pytest.raises(ValueError, match="action_levels must be strictly ascending"):
        dataclasses.replace(nearest, action_levels=(-2.0, 0.0))
    with pytest.raises(ValueError, match="cloning nearest_label must be true or false"):
        CloningConfig(nearest_label="yes")


def test_action_deadzone_zeroes_the_small_components_and_keeps_the_others(tmp_path):
    blend, dead, rng = _blend_and_variant(4, action_deadzone=0.3)
    assert blend.action_deadzone is None and dead.action_deadzone == 0.3
    obs = rng.normal(0.0, 1.0, size=(64, 8))
    mean, acted = blend(obs), dead(obs)
    small = np.abs(mean) < 0.3
    assert small.any() and (~small).any()
    assert (acted[small] == 0.0).all()
    np.testing.assert_array_equal(acted[~small], mean[~small])
    loaded = Policy.load(dead.save(tmp_path / "dead"))
    assert loaded.action_deadzone == 0.3
    np.testing.assert_array_equal(loaded(obs), acted)
    assert Policy.load(blend.save(tmp_path / "blend")).action_deadzone is None
    for bad in (1.0, -0.1, True):
        with pytest.raises(ValueError, match="action_deadzone must be in"):
            CloningConfig(action_deadzone=bad)
        with pytest.raises(ValueError, match="action_deadzone must be in"):
            dataclasses.replace(blend, action_deadzone=bad)


def test_action_deadzone_over_the_whole_action_keeps_a_committed_action_whole(tmp_path):
    blend, dead, rng = _blend_and_variant(4, action_deadzone=0.3, deadzone_mode="action")
    assert dead.deadzone_mode == "action" and blend.deadzone_mode == "component"
    obs = rng.normal(0.0, 1.0, size=(64, 8))
    mean, acted = blend(obs), dead(obs)
    idle = (np.abs(mean) < 0.3).all(axis=1)  # no axis commits: the whole action is zero
    mixed = ~idle & (np.abs(mean) < 0.3).any(axis=1)  # one commits: kept, small parts too
    assert idle.any() and mixed.any()
    assert (acted[idle] == 0.0).all()
    np.testing.assert_array_equal(acted[~idle], mean[~idle])
    np.testing.assert_array_equal(dead(obs[0]), acted[0])  # one observation as in a batch
    loaded = Policy.load(dead.save(tmp_path / "dead"))
    assert loaded.deadzone_mode == "action"
    np.testing.assert_array_equal(loaded(obs), acted)
    with pytest.raises(ValueError, match="deadzone_mode must be one of"):
        CloningConfig(deadzone_mode="norm")
    with pytest.raises(ValueError, match="deadzone_mode must be one of"):
        dataclasses.replace(blend, deadzone_mode=None)
