"""How close each unpushed gait brings ``f`` to the edge of ``F`` with a zero residual.

For each gait, one episode of ``jis_gym/HRP4Walk-v1`` (the task's base planner, the
adaptation) with a zero action and a 1-s stand at the end; prints the largest, the 99th
percentile and the median over the decisions of ``‖n‖_∞``, ``n = info["f_offset"]`` the
normalised offset of ``f`` in ``F`` (1 on its edge). docs/deviations.md §15.

    python evaluation/unpushed_offsets.py [--gaits standard long-step ...]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import jis_gym  # noqa: F401  (registers the envs)


def offsets(gait: str, seed: int = 0) -> tuple[bool, np.ndarray]:
    """(walked, ``‖n‖_∞`` after each decision) of the unpushed ``gait``."""
    env = gym.make("jis_gym/HRP4Walk-v1", gait=gait, settle_s=1.0, max_episode_steps=1000)
    env.reset(seed=seed)
    values, terminated, truncated = [], False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        values.append(float(np.abs(info["f_offset"]).max()))
    env.close()
    return not terminated, np.array(values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaits", nargs="+",
                        default=["standard", "long-step", "short-step", "push-recovery"])
    args = parser.parse_args(argv)
    for gait in args.gaits:
        walked, n = offsets(gait)
        print(f"{gait:14s} {'walked' if walked else 'fell':6s} |n|_inf max {n.max():.2f}, "
              f"p99 {np.percentile(n, 99):.2f}, median {np.median(n):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
