"""Train PPO (Stable-Baselines3) on jis_gym/HRP4Walk-v0.

    python training/train_ppo.py [--config training/ppo.yaml] [--total-timesteps N]
                                 [--n-envs N] [--n-steps N]

The YAML file holds the env id and keyword arguments, the number of SubprocVecEnv
workers and PPO's hyper-parameters; command-line options override a few of them (a smoke
run: ``--total-timesteps 32 --n-steps 16 --n-envs 1``). The model is saved to
``<output>/model.zip``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import jis_gym  # noqa: F401 - registers the envs

HERE = Path(__file__).resolve().parent


def _scalar(text: str) -> Any:
    text = text.strip()
    if text in ("null", "~", ""):
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip("'\"")


def load_config(path: Path) -> dict[str, Any]:
    """Read the config: PyYAML when installed, else the flat/nested subset ppo.yaml uses."""
    try:
        import yaml
    except ImportError:
        yaml = None
    text = Path(path).read_text()
    if yaml is not None:
        return yaml.safe_load(text)
    root: dict[str, Any] = {}
    stack: list[tuple[int, dict[str, Any]]] = [(-1, root)]
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        key, _, value = line.strip().partition(":")
        while stack[-1][0] >= indent:
            stack.pop()
        parent = stack[-1][1]
        if value.strip():
            parent[key] = _scalar(value)
        else:
            parent[key] = {}
            stack.append((indent, parent[key]))
    return root


def main(argv: list[str] | None = None) -> Path:
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=HERE / "ppo.yaml")
    parser.add_argument("--total-timesteps", type=int)
    parser.add_argument("--n-envs", type=int)
    parser.add_argument("--n-steps", type=int)
    parser.add_argument("--max-episode-steps", type=int)
    parser.add_argument("--output", type=Path)
    args = parser.parse_args(argv)
    cfg = load_config(args.config)
    n_envs = args.n_envs or cfg.get("n_envs", 1)
    ppo_kwargs = dict(cfg.get("ppo", {}))
    policy = ppo_kwargs.pop("policy", "MlpPolicy")
    if args.n_steps:
        ppo_kwargs["n_steps"] = args.n_steps
        ppo_kwargs["batch_size"] = min(ppo_kwargs.get("batch_size", 64), args.n_steps * n_envs)
    total = args.total_timesteps or cfg["total_timesteps"]
    output = args.output or Path(cfg.get("output", "runs/ppo"))
    env_kwargs = {
        **cfg.get("env_kwargs", {}),
        "max_episode_steps": args.max_episode_steps or cfg.get("max_episode_steps"),
    }
    venv = make_vec_env(
        lambda: gym.make(cfg["env_id"], **env_kwargs), n_envs=n_envs, seed=cfg.get("seed", 0),
        vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv,
    )  # fmt: skip
    model = PPO(policy, venv, seed=cfg.get("seed", 0), device="cpu", verbose=1, **ppo_kwargs)
    model.learn(total_timesteps=total)
    output.mkdir(parents=True, exist_ok=True)
    model.save(output / "model.zip")
    venv.close()
    print(f"saved {output / 'model.zip'}")
    return output / "model.zip"


if __name__ == "__main__":
    main()
