"""Throughput of jis_gym/HRP4Walk-v0 against the closed-loop controller alone.

Reports env steps per second and simulated seconds per wall-clock second (real-time
factor) in both modes, in one process and with 2 AsyncVectorEnv workers, and the bare
closed loop (Simulator + JisMpc, no env) over the same simulated span. Episodes start
from rest; the run is short (the robot stands in its initial double support), so the
numbers measure cost, not walking.

    python benchmarks/bench_env.py [--seconds 1.0] [--repeats 2]
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
from machine import describe

import jis_gym  # noqa: F401 - registers the envs, headless MUJOCO_GL

ENV_ID = "jis_gym/HRP4Walk-v0"


def bench_controller(seconds: float) -> float:
    """Simulated seconds per wall second of the bare closed loop."""
    from jis_gym.gait import gait_preset, plan_from_velocity
    from jis_gym.mpc.config import MPCConfig
    from jis_gym.mpc.controller import JisMpc
    from jis_gym.robot.model import RobotModel
    from jis_gym.sim.simulator import Simulator

    sim = Simulator()
    m = sim.reset()
    soles = [
        (m.sole_positions[i, 0], m.sole_positions[i, 1],
         math.atan2(m.sole_rotations[i][1, 0], m.sole_rotations[i][0, 0]))
        for i in range(2)
    ]  # fmt: skip
    gait = gait_preset("standard")
    plan = plan_from_velocity(gait, *soles, sole_height_m=float(m.sole_positions[:, 2].mean()))
    mpc = JisMpc(RobotModel(), plan, MPCConfig(com_height=gait.com_height_m), m.q)
    ticks = round(seconds / sim.dt)
    t0 = time.perf_counter()
    for _ in range(ticks):
        out = mpc.step(m.q, m.v, m.time_s)
        m = sim.step(out.q_ref, out.qdot_ref)
    return ticks * sim.dt / (time.perf_counter() - t0)


def bench_env(mode: str, seconds: float) -> tuple[float, float]:
    env = gym.make(ENV_ID, mode=mode)
    env.reset(seed=0)
    steps = round(seconds / 0.1)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    t0 = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return steps / wall, steps * 0.1 / wall


def _make(mode: str):
    def thunk():

        return gym.make(ENV_ID, mode=mode)

    return thunk


def bench_vector(mode: str, seconds: float, workers: int = 2) -> tuple[float, float]:
    envs = gym.vector.AsyncVectorEnv([_make(mode)] * workers)
    envs.reset(seed=0)
    steps = round(seconds / 0.1)
    action = np.zeros(envs.action_space.shape, dtype=np.float32)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(action)
    wall = time.perf_counter() - t0
    envs.close()
    return workers * steps / wall, workers * steps * 0.1 / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=2, help="runs per case (best kept)")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"span: {args.seconds} s simulated per run (from rest), best of {args.repeats}")
    # Interleaved (controller, residual, mpc) rounds so that load from other processes
    # hits every case alike; the best round of each is kept.
    best: dict[str, tuple[float, float]] = {}
    for _ in range(args.repeats):
        rtf = bench_controller(args.seconds)
        best["controller"] = max(best.get("controller", (0.0, 0.0)), (rtf / 0.1, rtf))
        for mode in ("residual", "mpc"):
            best[mode] = max(best.get(mode, (0.0, 0.0)), bench_env(mode, args.seconds))
    controller = best["controller"][1]
    print(f"controller alone (Simulator + JisMpc)        RTF {controller:6.3f} sim s / wall s")
    for mode in ("residual", "mpc"):
        sps, rtf = best[mode]
        print(
            f"env mode={mode:<8} 1 process, dt_env 0.1 s    {sps:6.2f} steps/s  RTF {rtf:6.3f}"
            f"  ({100 * (controller / rtf - 1):+5.1f} % wall time vs controller)"
        )
    for mode in ("residual", "mpc"):
        sps, rtf = max(bench_vector(mode, args.seconds) for _ in range(args.repeats))
        print(f"env mode={mode:<8} 2 workers (Async)         {sps:6.2f} steps/s  RTF {rtf:6.3f}")


if __name__ == "__main__":
    main()
