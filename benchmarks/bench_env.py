"""Throughput of jis_gym/HRP4Walk-v1 against the closed-loop controller alone.

Reports env steps per second and simulated seconds per wall-clock second (real-time
factor) in both modes, in one process and with 2 AsyncVectorEnv workers, and the bare
closed loop (Simulator + JisMpc, no env) over the same simulated span, in the same loop
setup (default ``paper``, the env's default; ``--setup servo`` for the servo loop). The
single-process runs also give the MPC's share of the env steps' wall time, from the
wall-clock timings the env keeps outside ``info`` (``env.unwrapped.last_timings``).
Episodes start from rest; the run is short (the robot stands in its initial double
support), so the numbers measure cost, not walking.

    python benchmarks/bench_env.py [--seconds 1.0] [--repeats 2] [--setup paper]
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
from machine import describe

import jis_gym  # noqa: F401 - registers the envs, headless MUJOCO_GL
from jis_gym.setups import LOOP_SETUPS, loop_setup

ENV_ID = "jis_gym/HRP4Walk-v1"
#: The env's decision period [s] (its default).
DECISION_PERIOD_S = 0.1


def bench_controller(setup: str, seconds: float) -> float:
    """Simulated seconds per wall second of the bare closed loop in ``setup``."""
    from jis_gym.gait import gait_preset, plan_from_velocity
    from jis_gym.mpc.controller import JisMpc
    from jis_gym.robot.model import RobotModel
    from jis_gym.sim.simulator import Simulator

    loop = loop_setup(setup)
    sim = Simulator(loop.world)
    m = sim.reset()
    soles = [
        (m.sole_positions[i, 0], m.sole_positions[i, 1],
         math.atan2(m.sole_rotations[i][1, 0], m.sole_rotations[i][0, 0]))
        for i in range(2)
    ]  # fmt: skip
    gait = gait_preset("standard")
    plan = plan_from_velocity(gait, *soles, sole_height_m=float(m.sole_positions[:, 2].mean()))
    config = loop.mpc_config(com_height=gait.com_height_m)
    mpc = JisMpc(RobotModel(), plan, config, m.q, control_dt=sim.dt)
    ticks = round(seconds / sim.dt)
    t0 = time.perf_counter()
    for _ in range(ticks):
        out = mpc.step(m.q, m.v, m.time_s)
        m = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
    return ticks * sim.dt / (time.perf_counter() - t0)


def bench_env(mode: str, setup: str, seconds: float) -> tuple[float, float, float]:
    """(steps/s, real-time factor, MPC share of the steps' wall time) in one process."""
    env = gym.make(ENV_ID, mode=mode, setup=setup)
    env.reset(seed=0)
    steps = round(seconds / DECISION_PERIOD_S)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    mpc_s = step_s = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(action)
        timings = env.unwrapped.last_timings  # wall-clock, not in info
        mpc_s += timings.mpc_time_s
        step_s += timings.wall_time_s
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return steps / wall, steps * DECISION_PERIOD_S / wall, mpc_s / step_s


def _make(mode: str, setup: str):
    def thunk():
        return gym.make(ENV_ID, mode=mode, setup=setup)

    return thunk


def bench_vector(mode: str, setup: str, seconds: float, workers: int = 2) -> tuple[float, float]:
    envs = gym.vector.AsyncVectorEnv([_make(mode, setup)] * workers)
    envs.reset(seed=0)
    steps = round(seconds / DECISION_PERIOD_S)
    action = np.zeros(envs.action_space.shape, dtype=np.float32)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(action)
    wall = time.perf_counter() - t0
    envs.close()
    return workers * steps / wall, workers * steps * DECISION_PERIOD_S / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=2, help="runs per case (best kept)")
    parser.add_argument(
        "--setup", default="paper", choices=list(LOOP_SETUPS),
        help="loop setup of the env and the bare loop (default: paper, the env's)",
    )  # fmt: skip
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(
        f"span: {args.seconds} s simulated per run (from rest), best of {args.repeats}, "
        f"setup {args.setup}"
    )
    # Interleaved (controller, residual, mpc) rounds so that load from other processes
    # hits every case alike; the best round of each is kept.
    best: dict[str, tuple[float, ...]] = {}
    for _ in range(args.repeats):
        rtf = bench_controller(args.setup, args.seconds)
        best["controller"] = max(best.get("controller", (0.0, 0.0)), (rtf / 0.1, rtf))
        for mode in ("residual", "mpc"):
            run = bench_env(mode, args.setup, args.seconds)
            best[mode] = max(best.get(mode, (0.0, 0.0, 0.0)), run)
    controller = best["controller"][1]
    print(f"controller alone (Simulator + JisMpc)        RTF {controller:6.3f} sim s / wall s")
    for mode in ("residual", "mpc"):
        sps, rtf, mpc_share = best[mode]
        print(
            f"env mode={mode:<8} 1 process, dt_env 0.1 s    {sps:6.2f} steps/s  RTF {rtf:6.3f}"
            f"  ({100 * (controller / rtf - 1):+5.1f} % wall time vs controller,"
            f" MPC {100 * mpc_share:4.1f} % of step time)"
        )
    for mode in ("residual", "mpc"):
        sps, rtf = max(bench_vector(mode, args.setup, args.seconds) for _ in range(args.repeats))
        print(f"env mode={mode:<8} 2 workers (Async)         {sps:6.2f} steps/s  RTF {rtf:6.3f}")


if __name__ == "__main__":
    main()
