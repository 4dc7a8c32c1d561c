"""jis-train and the pickle-free policy files (jis_gym.training)."""

from __future__ import annotations

import dataclasses
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import jis_gym  # noqa: F401 - registers the ids
from jis_gym.training.policy import Policy, export_policy
from jis_gym.training.train import latest_checkpoint, load_hyperparams, main

ENV_ID = "jis_gym/HRP4Walk-v1"


def _vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = DummyVecEnv([lambda: gym.make(ENV_ID, decision_period=0.01, max_episode_steps=4)])
    return VecNormalize(venv)


@pytest.mark.parametrize("algo", ["ppo", "sac", "sac-gsde"])
def test_exported_policy_acts_as_the_sb3_model(algo: str, tmp_path: Path) -> None:
    from stable_baselines3 import PPO, SAC

    venv = _vec_env()
    rng = np.random.default_rng(0)
    n = venv.observation_space.shape[0]
    venv.obs_rms.mean = rng.normal(0.0, 0.3, n)
    venv.obs_rms.var = rng.uniform(0.5, 2.0, n)
    kwargs = {"policy_kwargs": {"net_arch": [16, 16]}}
    if algo == "sac-gsde":  # the actor's mean goes through Hardtanh(-2, 2) before the tanh
        algo, kwargs = "sac", kwargs | {"use_sde": True}
    model = (PPO if algo == "ppo" else SAC)("MlpPolicy", venv, seed=0, device="cpu", **kwargs)
    for p in model.policy.parameters():  # not the near-zero initial output layer
        p.data.normal_(0.0, 0.3)
    policy = export_policy(model, venv, metadata={"env_id": ENV_ID})
    obs = rng.normal(0.0, 1.0, (7, n)).astype(np.float32)
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(policy(obs), expected, atol=1e-5)
    if kwargs.get("use_sde"):
        assert policy.mean_clip == 2.0
        unclipped = dataclasses.replace(policy, mean_clip=None)
        assert np.any(np.abs(unclipped(obs) - expected) > 1e-3)  # the clip acted here
        np.testing.assert_array_equal(Policy.load(policy.save(tmp_path / "p"))(obs), policy(obs))
    venv.close()


def test_policy_files_load_without_pickle(tmp_path: Path, monkeypatch) -> None:
    from stable_baselines3 import PPO

    venv = _vec_env()
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    prefix = export_policy(model, venv, metadata={"env_id": ENV_ID}).save(tmp_path / "p")
    obs = np.ones(venv.observation_space.shape[0], dtype=np.float32)
    want = Policy.load(prefix)(obs)

    def refuse(*args, **kwargs):
        raise AssertionError("policy loading must not unpickle")

    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "Unpickler", refuse)
    np.testing.assert_array_equal(Policy.load(tmp_path / "p.json")(obs), want)
    # An object array (which needs pickle) is refused, not loaded.
    monkeypatch.undo()
    np.savez(tmp_path / "bad.npz", weight_0=np.array([object()], dtype=object))
    (tmp_path / "bad.json").write_text((tmp_path / "p.json").read_text())
    with pytest.raises(ValueError, match="allow_pickle"):
        Policy.load(tmp_path / "bad")
    (tmp_path / "old.json").write_text(json.dumps({"format": "something-else/0"}))
    np.savez(tmp_path / "old.npz", x=np.zeros(1))
    with pytest.raises(ValueError, match="format"):
        Policy.load(tmp_path / "old")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        Policy.load(tmp_path / "missing")
    venv.close()


def test_hyperparameter_files_and_bad_input(tmp_path: Path, capsys) -> None:
    from jis_gym.training.train import default_hyperparams

    for algo in ("ppo", "sac"):
        env_id, entry = load_hyperparams(default_hyperparams(algo))
        assert env_id == "jis_gym/HRP4PushRecovery-v3" and entry["normalize"] is True
        assert gym.spec(env_id).max_episode_steps == 180  # the 16.7-s plan and 1 s standing
        for older in ("jis_gym/HRP4PushRecovery-v2", "jis_gym/HRP4PushRecovery-v1"):
            assert load_hyperparams(default_hyperparams(algo), older)[1]["policy"] == "MlpPolicy"
    assert load_hyperparams(default_hyperparams("sac"), "jis_gym/HRP4PushRecovery-v1")[1][
        "n_timesteps"
    ] == 100000  # fmt: skip
    bad = tmp_path / "bad.yml"
    bad.write_text("- just\n- a list\n")
    assert main(["--out", str(tmp_path / "r"), "--conf-file", str(bad)]) == 2
    assert "rl-zoo3's format" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "r"), "--save-freq", "0"]) == 2
    assert "--save-freq must be an integer >= 1" in capsys.readouterr().err
    assert latest_checkpoint(tmp_path) is None


@pytest.mark.slow
def test_training_resumes_after_kill_9(tmp_path: Path) -> None:
    """A run killed with SIGKILL continues from its newest checkpoint: the timestep count,
    the optimiser (in the model file) and the VecNormalize statistics go on."""
    conf = tmp_path / "tiny.yml"
    conf.write_text(
        "jis_gym/HRP4Walk-v1:\n  n_envs: 1\n  n_timesteps: 192\n  policy: MlpPolicy\n"
        "  normalize: true\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
        "  policy_kwargs:\n    net_arch: [8]\n"
    )
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "jis_gym.training.train", "--out", str(out), "--conf-file",
           str(conf), "--save-freq", "32", "--eval-freq", "0", "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    def newest():  # a complete checkpoint: the model and its VecNormalize statistics
        return latest_checkpoint(out / "checkpoints", with_vecnormalize=True)

    while newest() is None or newest()[1] < 64:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "no checkpoint within 240 s"
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _, killed_at = newest()
    assert killed_at < 192
    vn = out / "checkpoints" / f"rl_model_vecnormalize_{killed_at}_steps.pkl"
    assert vn.is_file()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"resuming {out} from rl_model_{killed_at}_steps.zip" in done.stdout
    record = json.loads((out / "training.json").read_text())
    assert record["resumed_from_steps"] == killed_at
    assert record["timesteps"] >= 192
    assert Policy.load(out / "policy_final").obs_mean is not None


@pytest.mark.slow
def test_best_model_is_exported_with_its_own_normalisation(tmp_path: Path) -> None:
    """The evaluation callback keeps the VecNormalize statistics of each new best model,
    and policy_best is exported with them, not with the final ones."""
    import pickle as pkl

    from jis_gym.training.train import BEST_VECNORMALIZE, TrainConfig, train

    conf = tmp_path / "tiny.yml"
    conf.write_text(
        "jis_gym/HRP4Walk-v1:\n  n_envs: 1\n  policy: MlpPolicy\n  normalize: true\n"
        "  n_steps: 16\n  batch_size: 16\n  n_epochs: 1\n  policy_kwargs:\n    net_arch: [8]\n"
    )
    out = tmp_path / "run"
    train(TrainConfig("ppo", conf, out, 0, timesteps=48, save_freq=1000, eval_freq=16,
                      eval_episodes=1, progress=False))  # fmt: skip
    stats = out / "best" / BEST_VECNORMALIZE
    assert stats.is_file()
    with stats.open("rb") as f:  # our own file, written by the run above
        best_mean = pkl.load(f).obs_rms.mean
    best, final = Policy.load(out / "policy_best"), Policy.load(out / "policy_final")
    assert np.array_equal(best.obs_mean, best_mean)
    evaluations = np.load(out / "eval" / "evaluations.npz")
    best_at = int(np.argmax(evaluations["results"].mean(axis=1)))  # the first best
    if best_at < len(evaluations["timesteps"]) - 1:  # statistics went on after it
        assert not np.array_equal(best.obs_mean, final.obs_mean)


def test_a_checkpoint_exports_as_the_policy_it_was(tmp_path: Path, capsys) -> None:
    """--export-checkpoint writes the checkpoint's model with the statistics saved beside
    it: the exported policy acts as that model on the normalised observation."""
    conf = tmp_path / "tiny.yml"
    conf.write_text(
        "jis_gym/HRP4Walk-v1:\n  n_envs: 1\n  policy: MlpPolicy\n  normalize: true\n"
        "  n_steps: 16\n  batch_size: 16\n  n_epochs: 1\n  policy_kwargs:\n    net_arch: [8]\n"
    )
    out = tmp_path / "run"
    args = ["--out", str(out), "--conf-file", str(conf), "--no-progress"]
    env_kwargs = ["--env-kwargs", "reward_weights:{action_rate: 0.5}", "settle_s:0.2"]
    assert main([*args, *env_kwargs, "--timesteps", "16", "--save-freq", "16",
                 "--eval-freq", "0"]) == 0  # fmt: skip
    assert main([*args, "--export-checkpoint", "16"]) == 0  # the run's own env kwargs
    assert f"exported {out / 'policy_16'}" in capsys.readouterr().out
    policy = Policy.load(out / "policy_16")
    with (out / "checkpoints" / "rl_model_vecnormalize_16_steps.pkl").open("rb") as f:
        stats = pickle.load(f)  # our own file, written by the run above
    assert np.array_equal(policy.obs_mean, stats.obs_rms.mean)
    from stable_baselines3 import PPO

    model = PPO.load(out / "checkpoints" / "rl_model_16_steps.zip", device="cpu")
    obs = np.random.default_rng(0).normal(size=policy.observation_size)
    normalised = stats.normalize_obs(obs[None]).astype(np.float32)
    expected, _ = model.predict(normalised, deterministic=True)
    np.testing.assert_allclose(policy(obs), np.clip(expected[0], -1, 1), atol=1e-5)
    assert policy.metadata["command"].startswith("jis-train")  # the run's, from training.json
    assert policy.metadata["model"] == "rl_model_16_steps.zip"
    assert policy.metadata["env_kwargs"]["reward_weights"] == {"action_rate": 0.5}
    assert policy.metadata["env_kwargs"]["settle_s"] == 0.2
    assert main([*args, "--export-checkpoint", "24"]) == 2
    assert "no complete checkpoint of 24 steps" in capsys.readouterr().err
    assert main([*args, "--env-kwargs", "settle_s:0.3", "--export-checkpoint", "16"]) == 2
    assert "differ from those the run" in capsys.readouterr().err


def test_env_kwargs_are_parsed_as_yaml_and_checked(tmp_path: Path, capsys) -> None:
    from jis_gym.training.train import parse_env_kwargs

    assert parse_env_kwargs(["settle_s:1", "gait:[standard, long-step]",
                             "reward_weights:{alive: 5.0}"]) == {  # fmt: skip
        "settle_s": 1, "gait": ["standard", "long-step"], "reward_weights": {"alive": 5.0}
    }
    for bad in ("settle_s", "1x:2", "a:[1,"):
        with pytest.raises(ValueError, match="--env-kwargs"):
            parse_env_kwargs([bad])
    out = ["--out", str(tmp_path / "r")]
    assert main([*out, "--env-kwargs", "no_such_argument:1"]) == 2
    assert "no_such_argument" in capsys.readouterr().err
    assert main([*out, "--env-kwargs", "settle_s:-1"]) == 2
    assert "settle_s must be in [0, 10] s" in capsys.readouterr().err


def test_resumed_evaluations_keep_the_history_and_the_best(tmp_path: Path) -> None:
    """A resumed run's evaluation callback starts from the log of the evaluations up to its
    checkpoint, and from their best mean, not from nothing."""
    from types import SimpleNamespace

    from jis_gym.training.train import restore_evaluations

    log = tmp_path / "evaluations.npz"
    np.savez(log, timesteps=np.array([100, 200, 300]),
             results=np.array([[1.0, 3.0], [5.0, 7.0], [9.0, 9.0]]),
             ep_lengths=np.array([[10, 30], [50, 70], [90, 90]]))  # fmt: skip
    callback = SimpleNamespace(evaluations_timesteps=[], evaluations_results=[],
                               evaluations_length=[], best_mean_reward=-np.inf)  # fmt: skip
    restore_evaluations(callback, log, up_to_steps=250)  # the 300 one is repeated, dropped
    assert callback.evaluations_timesteps == [100, 200]
    assert callback.evaluations_results == [[1.0, 3.0], [5.0, 7.0]]
    assert callback.evaluations_length == [[10, 30], [50, 70]]
    assert callback.best_mean_reward == 6.0
    fresh = SimpleNamespace(evaluations_timesteps=[], best_mean_reward=-np.inf)
    restore_evaluations(fresh, tmp_path / "missing.npz", up_to_steps=250)
    assert fresh.evaluations_timesteps == [] and fresh.best_mean_reward == -np.inf


def test_a_checkpoint_cut_short_by_a_kill_is_not_resumed(tmp_path: Path) -> None:
    """A model written without its VecNormalize statistics (the process was killed while
    saving) is skipped for the newest complete checkpoint."""
    for name in ("rl_model_64_steps.zip", "rl_model_vecnormalize_64_steps.pkl",
                 "rl_model_96_steps.zip", "rl_model_replay_buffer_96_steps.pkl"):  # fmt: skip
        (tmp_path / name).write_bytes(b"")
    assert latest_checkpoint(tmp_path) == (tmp_path / "rl_model_96_steps.zip", 96)
    assert latest_checkpoint(tmp_path, with_vecnormalize=True) == (
        tmp_path / "rl_model_64_steps.zip", 64)
