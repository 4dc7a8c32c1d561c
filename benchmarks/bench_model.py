"""Timings of the simulation and model building blocks.

Run: ``python benchmarks/bench_model.py [--repeats N] [--setup {paper,servo}]``. Prints
median and p95 [µs] of one MuJoCo physics step, one 10-ms control tick of
:class:`Simulator` (the setup's physics steps, a forward pass and the measurement) and one
:meth:`RobotModel.kinematics` evaluation, with the machine they ran on. The world is the
setup's (:data:`jis_gym.setups.LOOP_SETUPS`; default ``paper``: acceleration-actuated
joints, held still by zero joint accelerations, 5-ms physics, so 2 steps a tick;
``servo``: position servos holding the half-sitting posture, 1-ms physics, 10 steps a tick).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin
from machine import describe

from jis_gym.robot import description as desc
from jis_gym.robot.model import RobotModel
from jis_gym.setups import DEFAULT_SETUP, SETUP_NAMES, loop_setup
from jis_gym.sim.simulator import Simulator


def timeit(fn: Callable[[], object], repeats: int, warmup: int = 50) -> np.ndarray:
    """Per-call wall times [µs]."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        out[i] = (time.perf_counter_ns() - t0) / 1e3
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument(
        "--setup",
        choices=SETUP_NAMES,
        default=DEFAULT_SETUP,
        help=f"the simulated world of this setup (default {DEFAULT_SETUP!r})",
    )
    args = parser.parse_args(argv)

    versions = (f"MuJoCo {mujoco.__version__}", f"Pinocchio {pin.__version__}")
    print(f"machine: {describe(*versions, f'NumPy {np.__version__}')}")
    world = loop_setup(args.setup).world
    print(
        f"setup {args.setup!r}: {world.actuation} actuation, {world.contact} contact, "
        f"physics step {world.physics_dt_s * 1e3:g} ms ({world.substeps} per control tick)"
    )
    sim = Simulator(world)
    q_ref = sim.half_sitting()
    # Acceleration-actuated joints are held still by zero accelerations, servos by q_ref.
    hold = np.zeros(desc.N_JOINTS) if world.actuation == "acceleration" else None
    robot = RobotModel()
    m = sim.measure()

    results = {
        f"MuJoCo physics step (mj_step, {1e3 * sim.model.opt.timestep:g} ms)": timeit(
            lambda: mujoco.mj_step(sim.model, sim.data), args.repeats
        ),
    }
    sim.reset()
    tick_name = f"Simulator control tick ({1e3 * sim.dt:g} ms)"
    results[tick_name] = timeit(lambda: sim.step(q_ref, joint_acceleration=hold), args.repeats)
    rng = np.random.default_rng(0)
    v = rng.normal(0.0, 0.5, robot.nv)
    results["RobotModel.kinematics"] = timeit(lambda: robot.kinematics(m.q, v), args.repeats)

    width = max(map(len, results))
    print(f"{'':{width}}  {'median':>9}  {'p95':>9}   (µs, {args.repeats} calls each)")
    for name, t in results.items():
        print(f"{name:{width}}  {np.median(t):9.1f}  {np.percentile(t, 95):9.1f}")
    tick = np.median(results[tick_name]) * 1e-6
    print(f"real-time factor of the simulation alone (no controller): {sim.dt / tick:.0f}x")


if __name__ == "__main__":
    main()
