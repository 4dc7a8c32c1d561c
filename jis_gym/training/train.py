"""``jis-train``: train a footstep-residual policy with Stable-Baselines3, resumably.

    jis-train --algo ppo --seed 0 --out runs/ppo-s0               # PPO, the shipped config
    jis-train --algo sac --seed 0 --out runs/sac-s0 --timesteps 50000
    jis-train --algo ppo --seed 0 --out runs/ppo-s0                # again: resumes
    jis-train --algo ppo --seeds 0 1 2 --out runs/ppo --backend ray --address auto
    jis-train --algo bc --seed 0 --out runs/bc-s0                  # search + cloning

A thin layer over SB3, kept to what SB3 does not do itself:

* **Hyperparameters** from a YAML file in rl-zoo3's format (``training/ppo.yml``,
  ``training/sac.yml``, shipped as :mod:`jis_gym.hyperparams`), read with PyYAML: the env
  id is the top-level key; ``n_envs``, ``n_timesteps``, ``normalize`` (obs + reward
  ``VecNormalize``) and ``policy`` as in rl-zoo3, the rest goes to the algorithm. The same
  file drives ``python -m rl_zoo3.train --algo ppo --env jis_gym/HRP4PushRecovery-v3
  --gym-packages jis_gym --conf-file training/ppo.yml`` (Optuna tuning, enjoy,
  record-video).
* **Checkpoints** every ``--save-freq`` steps: model (with its optimiser), ``VecNormalize``
  statistics and, for off-policy algorithms, the replay buffer (SB3's
  ``CheckpointCallback``). **Resume**: an ``--out`` folder that holds checkpoints continues
  from the newest, with the timestep count, optimiser and normalisation state, until
  ``n_timesteps`` in all; after ``kill -9`` at most ``--save-freq`` steps are lost.
* **Evaluation** on fixed episodes (``--eval-freq``, :func:`eval_episodes`: fixed pushes,
  and on a gait mixture each gait unpushed; SB3's ``EvalCallback``, which keeps the best
  model with its VecNormalize statistics), a TensorBoard log (``<out>/tb``), a progress
  bar, seeds.
* **Env arguments** beyond the registered ones (``--env-kwargs key:value``, rl-zoo3's
  syntax, values in YAML), kept in ``<out>/env_kwargs.json`` for the resume and the export
  and written into the policy, which acts through them.
* **Export**: at the end, the final and the best model are written as pickle-free policies
  (:mod:`jis_gym.training.policy`) that ``jis-eval --controller jis-policy --policy PATH``
  and :class:`~jis_gym.training.policy.Policy` load; ``--export-checkpoint STEPS`` exports
  any checkpoint of a run the same way.
* **Behaviour cloning** (``--algo bc``, ``training/bc.yml``): demonstrations found by
  search on the task's episodes, resumable per episode, and a policy fitted to them
  (:mod:`jis_gym.training.demonstrations`, :mod:`jis_gym.training.cloning`).
* **Several seeds** (``--seeds``) run as separate processes, or as Ray tasks with
  ``--backend ray`` (one run per task, each with its own ``n_envs`` CPUs).
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "TrainConfig",
    "eval_episodes",
    "eval_pushes",
    "latest_checkpoint",
    "load_hyperparams",
    "main",
    "restore_evaluations",
    "train",
]

#: Algorithms with a shipped hyperparameter file ("bc": behaviour cloning of searched
#: demonstrations, :mod:`jis_gym.training.cloning`).
ALGOS = ("ppo", "sac", "bc")
CHECKPOINT_PREFIX = "rl_model"
#: The best model's VecNormalize statistics, in ``<out>/best``.
BEST_VECNORMALIZE = "vecnormalize.pkl"
_CHECKPOINT = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")
#: Keys of an rl-zoo3 entry that are not the algorithm's keyword arguments.
_ZOO_KEYS = ("n_envs", "n_timesteps", "normalize", "policy", "env_wrapper", "frame_stack")


def load_hyperparams(path: str | Path, env_id: str | None = None) -> tuple[str, dict[str, Any]]:
    """``(env_id, entry)`` of an rl-zoo3 hyperparameter file (PyYAML ``safe_load``).

    Raises:
        ValueError: not a mapping of env ids to mappings, or ``env_id`` not in it.
    """
    import yaml

    data = yaml.safe_load(Path(path).read_text())
    entries = isinstance(data, dict) and data and all(isinstance(v, dict) for v in data.values())
    if not entries:
        raise ValueError(f"{path}: expected rl-zoo3's format, {{env_id: {{name: value}}}}")
    if env_id is None:
        env_id = next(iter(data))
    if env_id not in data:
        raise ValueError(f"{path}: no entry for env {env_id!r}; entries: {list(data)}")
    return env_id, dict(data[env_id])


def default_hyperparams(algo: str) -> Path:
    """The shipped hyperparameter file of ``algo``."""
    if algo not in ALGOS:
        raise ValueError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
    return Path(str(resources.files("jis_gym.hyperparams").joinpath(f"{algo}.yml")))


def eval_pushes() -> list[list[dict[str, float]]]:
    """The fixed pushes of the evaluation callback: 70 N for 0.1 s from 12 directions (15°,
    45°, …, 345°), at two instants of the gait cycle, 2.3 s and 3.8 s, so that the best
    model is not the best at one phase only. Neither the directions nor the instants are
    the campaign's (0°, 30°, …; 3 s), nor the off-grid check's (2.5 s, 3.5 s)."""
    return [[{"angle_deg": float(a), "magnitude_n": 70.0, "start_s": t, "duration_s": 0.1}]
            for t in (2.3, 3.8) for a in range(15, 360, 30)]  # fmt: skip


def eval_episodes(env_id: str) -> list[dict[str, Any]]:
    """The evaluation callback's episodes, as keyword arguments of ``gym.make(env_id)``.

    The fixed pushes (:func:`eval_pushes`); on a task that walks a mixture of gaits (the
    registry's ``gait`` is a sequence) the pushes hit the push-recovery gait, and every
    other gait of the mixture walks once unpushed, so that the best model is also the one
    that does not trip the robot when nothing happens.
    """
    import gymnasium as gym

    import jis_gym  # noqa: F401  (registers the envs)
    from jis_gym.sim.simulator import Push

    gait = gym.spec(env_id).kwargs.get("gait")
    mixture = gait is not None and not isinstance(gait, str)
    # Fixed episodes: the gaits' own plans, even if the run draws plan lengths (plan_steps).
    pushed = [{"pushes": [Push(**p) for p in ps], "plan_steps": None} for ps in eval_pushes()]
    if not mixture:
        return pushed
    return [e | {"gait": "push-recovery"} for e in pushed] + [
        {"gait": g, "pushes": None, "plan_steps": None} for g in gait if g != "push-recovery"
    ]


def latest_checkpoint(folder: Path, *, with_vecnormalize: bool = False) -> tuple[Path, int] | None:
    """The newest ``rl_model_<N>_steps.zip`` in ``folder`` and its ``N``.

    With ``with_vecnormalize``, only a checkpoint whose ``VecNormalize`` statistics were
    written too: SB3's ``CheckpointCallback`` writes the model, then the replay buffer, then
    the statistics, so a process killed in between leaves a model without them.
    """
    found = checkpoints(folder, with_vecnormalize=with_vecnormalize)
    if not found:
        return None
    steps = max(found)
    return found[steps], steps


def checkpoints(folder: Path, *, with_vecnormalize: bool = False) -> dict[int, Path]:
    """Every ``rl_model_<N>_steps.zip`` in ``folder``, by ``N``; with ``with_vecnormalize``,
    only those whose ``VecNormalize`` statistics were written too (:func:`latest_checkpoint`).
    """
    if not folder.is_dir():
        return {}
    found = {int(m.group(1)): p for p in folder.iterdir() if (m := _CHECKPOINT.match(p.name))}
    if with_vecnormalize:
        found = {n: p for n, p in found.items()
                 if _checkpoint_file(folder, "vecnormalize", n).is_file()}  # fmt: skip
    return found


def _checkpoint_file(folder: Path, kind: str, steps: int) -> Path:
    """The ``kind`` (``"vecnormalize"``, ``"replay_buffer"``) file that SB3's
    ``CheckpointCallback`` writes beside the model of ``steps``."""
    return folder / f"{CHECKPOINT_PREFIX}_{kind}_{steps}_steps.pkl"


class TrainConfig:
    """What one training run needs: the algorithm, the hyperparameter entry, the output."""

    def __init__(
        self,
        algo: str,
        hyperparams: Path,
        out: Path,
        seed: int,
        *,
        timesteps: int | None = None,
        save_freq: int = 5000,
        eval_freq: int = 10000,
        eval_episodes: int | None = None,
        progress: bool = True,
        env_id: str | None = None,
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if algo not in ALGOS:
            raise ValueError(f"--algo must be one of {list(ALGOS)}, got {algo!r}")
        checks = (("--save-freq", save_freq, 1), ("--eval-freq", eval_freq, 0),
                  ("--seed", seed, 0))  # fmt: skip
        if eval_episodes is not None:
            checks += (("--eval-episodes", eval_episodes, 1),)
        for name, value, low in checks:
            if not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        self.algo, self.out, self.seed = algo, Path(out), seed
        self.hyperparams_path = Path(hyperparams)
        self.env_id, entry = load_hyperparams(hyperparams, env_id)
        self.entry = entry
        self.n_envs = int(entry.get("n_envs", 1))
        if algo == "bc" and timesteps is not None:
            raise ValueError("--timesteps does not apply to --algo bc, which searches the "
                             "file's n_episodes episodes")  # fmt: skip
        budget = entry.get("n_episodes", 1000) if algo == "bc" else entry.get("n_timesteps", 1e5)
        self.timesteps = int(timesteps if timesteps is not None else budget)
        if self.n_envs < 1 or self.timesteps < 1:
            raise ValueError(f"n_envs and n_timesteps must be >= 1, got {self.n_envs}, "
                             f"{self.timesteps}")  # fmt: skip
        self.save_freq, self.eval_freq, self.eval_episodes = save_freq, eval_freq, eval_episodes
        self.progress = progress
        self.env_kwargs = run_env_kwargs(self.out, env_kwargs)
        if self.env_kwargs:  # a wrong name or value fails here, with the env's own message
            try:
                _gym_make(self.env_id, **self.env_kwargs).close()
            except TypeError as exc:
                raise ValueError(f"--env-kwargs: {exc}") from exc


#: The run folder's record of the env arguments it was started with (``--env-kwargs``).
ENV_KWARGS_FILE = "env_kwargs.json"


def run_env_kwargs(out: Path, given: dict[str, Any] | None) -> dict[str, Any]:
    """The ``--env-kwargs`` of the run in ``out``: those it was started with, if it was
    (``<out>/env_kwargs.json``), else ``given``.

    Raises:
        ValueError: ``given`` differs from those the run was started with, which a resume
            or an export would silently mix.
    """
    path = Path(out) / ENV_KWARGS_FILE
    given = json.loads(json.dumps(given or {}))  # as they are stored
    if not path.is_file():
        return given
    started = json.loads(path.read_text())
    if given and given != started:
        raise ValueError(f"--env-kwargs {given} differ from those the run in {out} was started "
                         f"with, {started}: give the same or none")  # fmt: skip
    return started


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """rl-zoo3's ``--env-kwargs key:value ...``, each value read as YAML (PyYAML
    ``safe_load``: ``settle_s:0.5``, ``reward_weights:{action_rate: 1.0}``)."""
    import yaml

    kwargs: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition(":")
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-kwargs: expected key:value, got {item!r}")
        try:
            kwargs[key] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"--env-kwargs: {key}: not a YAML value, {value!r}") from exc
    return kwargs


def _gym_make(env_id: str, **kwargs: Any):
    """``gym.make`` after registering jis-gym's envs (in a fresh worker process too)."""
    import gymnasium as gym

    import jis_gym  # noqa: F401  (registers the envs)

    return gym.make(env_id, **kwargs)


def _make_env(env_id: str, seed: int, n_envs: int, env_kwargs: dict[str, Any] | None = None):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    vec_cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
    return make_vec_env(functools.partial(_gym_make, env_id), n_envs=n_envs, seed=seed,
                        vec_env_cls=vec_cls, env_kwargs=env_kwargs or {})  # fmt: skip


def train(cfg: TrainConfig) -> dict[str, Any]:
    """Train (or resume) one run; returns its record (also ``<out>/training.json``)."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import (
        CheckpointCallback,
        EvalCallback,
        ProgressBarCallback,
    )
    from stable_baselines3.common.vec_env import VecNormalize

    from jis_gym.training.policy import export_policy

    if cfg.algo == "bc":
        from jis_gym.training.cloning import train_cloning

        return train_cloning(cfg)
    torch.set_num_threads(1)
    algo_cls = {"ppo": PPO, "sac": SAC}[cfg.algo]
    out, ckpt_dir = cfg.out, cfg.out / "checkpoints"
    out.mkdir(parents=True, exist_ok=True)
    entry = dict(cfg.entry)
    normalize = entry.pop("normalize", False)
    policy = entry.pop("policy", "MlpPolicy")
    for key in _ZOO_KEYS:
        entry.pop(key, None)
    (out / ENV_KWARGS_FILE).write_text(json.dumps(cfg.env_kwargs, indent=1))
    env = _make_env(cfg.env_id, cfg.seed, cfg.n_envs, cfg.env_kwargs)
    resumed = latest_checkpoint(ckpt_dir, with_vecnormalize=bool(normalize))
    if resumed is not None:
        path, steps = resumed
        if normalize:  # our own file (see Loading, README)
            env = VecNormalize.load(str(_checkpoint_file(ckpt_dir, "vecnormalize", steps)), env)
        model = algo_cls.load(path, env=env, device="cpu", tensorboard_log=str(out / "tb"))
        rb_path = _checkpoint_file(ckpt_dir, "replay_buffer", steps)
        if hasattr(model, "load_replay_buffer") and rb_path.is_file():
            model.load_replay_buffer(rb_path)
        print(f"jis-train: resuming {out} from {path.name} ({model.num_timesteps} steps)")
    else:
        if normalize:
            env = VecNormalize(env, gamma=float(entry.get("gamma", 0.99)))
        model = algo_cls(policy, env, seed=cfg.seed, device="cpu", verbose=0,
                         tensorboard_log=str(out / "tb"), **entry)  # fmt: skip
    callbacks = [CheckpointCallback(
        save_freq=max(cfg.save_freq // cfg.n_envs, 1), save_path=str(ckpt_dir),
        name_prefix=CHECKPOINT_PREFIX, save_replay_buffer=hasattr(model, "replay_buffer"),
        save_vecnormalize=bool(normalize),
    )]  # fmt: skip
    if cfg.eval_freq > 0:
        episodes = eval_episodes(cfg.env_id)[: cfg.eval_episodes]  # None: all
        from stable_baselines3.common.vec_env import DummyVecEnv

        eval_env = DummyVecEnv([_eval_env(cfg.env_id, cfg.env_kwargs | kwargs)
                                for kwargs in episodes])  # fmt: skip
        if normalize:
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
        best_stats = out / "best" / BEST_VECNORMALIZE
        on_best = _save_vecnormalize_callback(best_stats) if normalize else None
        evaluation = EvalCallback(
            eval_env, n_eval_episodes=len(episodes), eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
            log_path=str(out / "eval"), best_model_save_path=str(out / "best"),
            deterministic=True, verbose=0, callback_on_new_best=on_best,
        )  # fmt: skip
        if resumed is not None:
            restore_evaluations(evaluation, out / "eval" / "evaluations.npz", resumed[1])
        callbacks.append(evaluation)
    if cfg.progress:
        callbacks.append(ProgressBarCallback())
    remaining = cfg.timesteps - model.num_timesteps
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callbacks,
                    reset_num_timesteps=resumed is None, tb_log_name=cfg.algo)  # fmt: skip
    wall = time.perf_counter() - t0
    model.save(out / "final_model")
    vec_norm = env if isinstance(env, VecNormalize) else None
    if vec_norm is not None:
        vec_norm.save(str(out / "final_vecnormalize.pkl"))
    record = _record(cfg, model, wall, resumed)
    export_policy(model, vec_norm, metadata=record).save(out / "policy_final")
    best = out / "best" / "best_model.zip"
    if best.is_file():
        best_model = algo_cls.load(best, device="cpu")
        # The best model with the normalisation it was evaluated with (a run of an older
        # jis-train, which did not keep them, falls back to the final statistics).
        best_vn, best_vn_path = vec_norm, out / "best" / BEST_VECNORMALIZE
        if vec_norm is not None and best_vn_path.is_file():
            best_vn = VecNormalize.load(str(best_vn_path), vec_norm.venv)  # our own file
        export_policy(best_model, best_vn, metadata=record | {"model": "best"}).save(
            out / "policy_best"
        )
    env.close()
    append_wall(out, record)
    return record


def export_checkpoint(cfg: TrainConfig, steps: int) -> Path:
    """Export the run's checkpoint of ``steps`` as a pickle-free policy, ``<out>/policy_<steps>``.

    The checkpoint's model with the ``VecNormalize`` statistics written beside it, so that a
    checkpoint other than the final or the best one (say, the one a campaign picked) can be
    evaluated and shipped. The run folder is the user's own (see Loading, README).

    Raises:
        ValueError: no complete checkpoint of ``steps`` in ``<out>/checkpoints``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from jis_gym.training.policy import export_policy

    ckpt_dir = cfg.out / "checkpoints"
    normalize = bool(cfg.entry.get("normalize", False))
    complete = checkpoints(ckpt_dir, with_vecnormalize=normalize)
    if steps not in complete:
        raise ValueError(f"--export-checkpoint: no complete checkpoint of {steps} steps in "
                         f"{ckpt_dir}; the run has {sorted(complete) or 'none'}")  # fmt: skip
    path, stats = complete[steps], _checkpoint_file(ckpt_dir, "vecnormalize", steps)
    model = {"ppo": PPO, "sac": SAC}[cfg.algo].load(path, device="cpu")
    vec_norm = None
    if normalize:
        env = _make_env(cfg.env_id, cfg.seed, 1, cfg.env_kwargs)
        vec_norm = VecNormalize.load(str(stats), env)
        env.close()
    record = _record(cfg, model, 0.0, None)
    record["exported_by"] = record.pop("command")
    run_record = cfg.out / "training.json"  # written when the run's last call ended
    record["command"] = (json.loads(run_record.read_text())["command"]
                         if run_record.is_file() else None)  # fmt: skip
    record |= {
        "model": path.name, "wall_time_s_this_call": None,
        "checkpoint_written": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                            time.gmtime(path.stat().st_mtime)),
    }  # fmt: skip
    return export_policy(model, vec_norm, metadata=record).save(cfg.out / f"policy_{steps}")


def restore_evaluations(callback, path: Path, up_to_steps: int) -> None:
    """Give a resumed run's ``EvalCallback`` the evaluations before its checkpoint.

    SB3's callback starts empty: without this, a resumed run would overwrite
    ``evaluations.npz`` with its own evaluations only, and its first one would replace the
    best model whatever it scored. The evaluations after the checkpoint (those of the killed
    process, which the resumed run repeats) are dropped.
    """
    if not path.is_file():
        return
    with np.load(path, allow_pickle=False) as log:
        keep = log["timesteps"] <= up_to_steps
        callback.evaluations_timesteps = [int(t) for t in log["timesteps"][keep]]
        callback.evaluations_results = [list(r) for r in log["results"][keep]]
        callback.evaluations_length = [list(n) for n in log["ep_lengths"][keep]]
    if callback.evaluations_results:
        callback.best_mean_reward = max(float(np.mean(r)) for r in callback.evaluations_results)


def _save_vecnormalize_callback(path: Path):
    """An ``EvalCallback(callback_on_new_best=...)`` that saves the training env's
    ``VecNormalize`` statistics next to each new best model (as rl-zoo3 does), so that the
    best model is exported with the normalisation it was evaluated with."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveVecNormalize(BaseCallback):
        def _on_step(self) -> bool:
            vec_normalize = self.model.get_vec_normalize_env()
            if vec_normalize is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                vec_normalize.save(str(path))
            return True

    return SaveVecNormalize()


def _eval_env(env_id: str, kwargs: dict[str, Any]):
    def make():
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        import jis_gym  # noqa: F401

        return Monitor(gym.make(env_id, **kwargs))

    return make


def resolved_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The registered and given arguments of ``env_id``, with the env's resolved action
    settings, so that a later change of ActionConfig's defaults does not change what a
    policy acts through (jis-policy reads them back)."""
    import dataclasses

    import gymnasium as gym

    env = gym.make(env_id, **env_kwargs)
    kwargs = dict(gym.spec(env_id).kwargs) | env_kwargs | {
        "action": dataclasses.asdict(env.unwrapped.action_config),
        "decision_period": env.unwrapped.decision_period,
    }
    env.close()
    return kwargs


def run_record(cfg: TrainConfig, timesteps: int) -> dict[str, Any]:
    """What a policy records of the run that made it: the env and its resolved arguments,
    the algorithm, seed, budget reached, hyperparameters and the command."""
    import gymnasium as gym

    return {
        "env_id": cfg.env_id, "env_kwargs": resolved_env_kwargs(cfg.env_id, cfg.env_kwargs),
        "max_episode_steps": gym.spec(cfg.env_id).max_episode_steps, "algo": cfg.algo,
        "seed": cfg.seed, "timesteps": int(timesteps), "hyperparams": cfg.entry,
        "hyperparams_file": cfg.hyperparams_path.name,
        "command": "jis-train " + " ".join(sys.argv[1:]),
    }  # fmt: skip


def _record(cfg: TrainConfig, model, wall_s: float, resumed) -> dict[str, Any]:
    return run_record(cfg, model.num_timesteps) | {
        "resumed_from_steps": None if resumed is None else resumed[1],
        "wall_time_s_this_call": round(wall_s, 1),
    }


def append_wall(out: Path, record: dict[str, Any]) -> None:
    """Keep the run's record with the wall time summed over resumed calls."""
    path = out / "training.json"
    previous = json.loads(path.read_text()) if path.is_file() else {}
    calls = previous.get("calls", []) + [record["wall_time_s_this_call"]]
    path.write_text(json.dumps(record | {"calls": calls, "wall_time_s": round(sum(calls), 1)},
                               indent=1, default=str))  # fmt: skip


def _train_one(args_dict: dict[str, Any]) -> dict[str, Any]:
    return train(TrainConfig(**args_dict))


def main(argv: list[str] | None = None) -> int:
    from jis_gym.evaluation.backends import add_backend_arguments, backend_settings

    parser = argparse.ArgumentParser(
        prog="jis-train", description=__doc__.split("\n\n")[0].split(": ", 1)[-1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--algo", choices=ALGOS, default="ppo",
                        help="ppo, sac (SB3) or bc (behaviour cloning of searched "
                             "demonstrations, training/bc.yml)")  # fmt: skip
    parser.add_argument(
        "--conf-file",
        type=Path,
        default=None,
        help="rl-zoo3 hyperparameter YAML (default: the shipped one of --algo)",
    )
    parser.add_argument("--env", default=None, help="env id in the file (default: its first)")
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="arguments of the env beyond its registered ones, as in rl-zoo3 (values in "
        "YAML: reward_weights:'{action_rate: 1.0}'); a key given replaces the registered "
        "value whole, as in gym.make (pushes:'{count: 3}' leaves the other push fields at "
        "PushDistribution's defaults, not the task's); kept in <out>/env_kwargs.json, so a "
        "resume or an export uses the run's own",
    )
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        help="run folder; holding checkpoints, it resumes from the newest",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        help="several runs, <out>/seed-<s> each (parallel; see --backend)",
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="total env steps (default: the file's n_timesteps)",
    )
    parser.add_argument("--save-freq", type=int, default=5000, help="checkpoint every N steps")
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=10000,
        help="evaluate on the fixed episodes every N steps (0: never)",
    )
    parser.add_argument("--eval-episodes", type=int, default=None,
                        help="evaluation episodes, the first N of eval_episodes(env) (default:"
                             " all 27 on v2 and v3)")  # fmt: skip
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--export-checkpoint",
        type=int,
        default=None,
        metavar="STEPS",
        help="instead of training, export the checkpoint of STEPS in --out as the "
        "pickle-free <out>/policy_STEPS (.json + .npz)",
    )
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    try:
        backend = backend_settings(args)
        conf = args.conf_file or default_hyperparams(args.algo)
        common = dict(algo=args.algo, hyperparams=conf, timesteps=args.timesteps,
                      save_freq=args.save_freq, eval_freq=args.eval_freq,
                      eval_episodes=args.eval_episodes, env_id=args.env,
                      env_kwargs=parse_env_kwargs(args.env_kwargs))  # fmt: skip
        if args.seeds is None:
            runs = [dict(common, out=args.out, seed=args.seed, progress=not args.no_progress)]
        else:
            runs = [dict(common, out=args.out / f"seed-{s}", seed=s, progress=False)
                    for s in args.seeds]  # fmt: skip
        for r in runs:
            TrainConfig(**r)  # validate everything before starting anything
    except (ValueError, FileNotFoundError) as exc:
        print(f"jis-train: {exc}", file=sys.stderr)
        return 2
    if args.export_checkpoint is not None:
        if len(runs) != 1:
            print("jis-train: --export-checkpoint takes one run (--seed, not --seeds)",
                  file=sys.stderr)  # fmt: skip
            return 2
        try:
            path = export_checkpoint(TrainConfig(**runs[0]), args.export_checkpoint)
        except ValueError as exc:
            print(f"jis-train: {exc}", file=sys.stderr)
            return 2
        print(f"jis-train: exported {path}")
        return 0
    if len(runs) == 1:
        record = _train_one(runs[0])
        print(f"jis-train: {record['timesteps']} {record.get('unit', 'steps')}; policy in "
              f"{args.out}/policy_final.json")  # fmt: skip
        return 0
    if backend.get("backend") == "ray":
        import ray

        ray.init(address=backend.get("address"), ignore_reinit_error=True, log_to_driver=False)
        n_envs = TrainConfig(**runs[0]).n_envs
        task = ray.remote(num_cpus=n_envs, max_retries=1)(_train_one)
        records = ray.get([task.remote(r) for r in runs])
    else:
        import concurrent.futures as cf
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # each run starts its own SubprocVecEnv workers
        with cf.ProcessPoolExecutor(max_workers=len(runs), mp_context=ctx) as pool:
            records = list(pool.map(_train_one, runs))
    for rec in records:
        print(f"jis-train: seed {rec['seed']}: {rec['timesteps']} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
