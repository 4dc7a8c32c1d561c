"""Where the long-step gait leaves its prediction model: MuJoCo against the MPC's own model.

The `paper` loop (acceleration-actuated joints, MPC from the measured state) falls in the
long-step gait's 5th single support, while the same controller integrated on its own
prediction model walks the whole plan (README, Deviations 7). This script separates the two
possible causes of the divergence, physics that does not do what the model predicts, or an
MPC plan that changes with the measured state:

1. it walks the plan in MuJoCo and records the pelvis (base) roll;
2. for each branch time ``t_b`` it walks in MuJoCo up to ``t_b``, then continues the *same*
   controller on its prediction model from the measured state (the MPC's accelerations
   integrated, no physics) for ``--window`` seconds.

If the model continued from ``t_b`` rolls as MuJoCo does, the roll is the MPC's own plan from
that state; if it stays level, the physics departed from the model after ``t_b``.

    python evaluation/long_step_branch.py [--branch 2.5 2.75 3.0] [--window 0.6]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pinocchio as pin

from jis_gym.evaluation.scenario import (
    FALL_COM_HEIGHT_M,
    FALL_TILT_DEG,
    ScenarioConfig,
    plan_for,
    start_closed_loop,
)
from jis_gym.setups import DEFAULT_SETUP, SETUP_NAMES
from jis_gym.sim.simulator import Simulator


def base_roll_deg(q: np.ndarray) -> float:
    """Roll of the floating base [deg] (Pinocchio configuration, quaternion x, y, z, w)."""
    R = pin.Quaternion(q[6], *q[3:6]).toRotationMatrix()
    return math.degrees(math.atan2(R[2, 1], R[2, 2]))


def walk(config: ScenarioConfig, t_mujoco: float, t_model: float = 0.0):
    """Walk ``config`` in MuJoCo for ``t_mujoco`` s, then on the MPC's model for ``t_model`` s.

    Returns ``(times, rolls, l_x, fell_at)``: the base roll [deg] and the centroidal angular
    momentum about x [N m s] after every 10-ms tick, and the
    time of the first fall in MuJoCo (CoM below 0.5 m or base roll past 45°) or failed QP on
    the model, None if neither.
    """
    sim, measurement, _, controller = start_closed_loop(config)
    mpc, h = controller.mpc, sim.dt
    times, rolls, l_x = [], [], []

    def record(t, q, v):
        times.append(t)
        rolls.append(base_roll_deg(q))
        l_x.append(float(mpc.model.kinematics(q, v).momentum[3]))

    for _ in range(int(round(t_mujoco / sim.dt))):
        out = controller.step(measurement)
        measurement = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
        record(measurement.time_s, measurement.q, measurement.v)
        if measurement.com[2] < FALL_COM_HEIGHT_M or abs(rolls[-1]) > FALL_TILT_DEG:
            return np.array(times), np.array(rolls), np.array(l_x), measurement.time_s
    q, v, t = measurement.q.copy(), measurement.v.copy(), measurement.time_s
    for _ in range(int(round(t_model / h))):
        if not mpc.step(q, v, t).qp_ok:
            return np.array(times), np.array(rolls), np.array(l_x), t
        (q, v), t = mpc.model_state, t + h
        record(t, q, v)
    return np.array(times), np.array(rolls), np.array(l_x), None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setup", choices=SETUP_NAMES, default=DEFAULT_SETUP)
    parser.add_argument("--steps", type=int, default=6, help="footsteps of the long-step plan")
    parser.add_argument("--branch", type=float, nargs="+", default=[2.5, 2.75, 3.0],
                        help="times [s] at which to continue on the prediction model")  # fmt: skip
    parser.add_argument("--window", type=float, default=0.6, help="model continuation [s]")
    args = parser.parse_args()
    if not 0.05 <= args.window <= 5.0:
        parser.error(f"--window must be in [0.05, 5] s, got {args.window}")
    try:
        config = ScenarioConfig(gait="long-step", gait_config={"num_steps": args.steps},
                                setup=args.setup)  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    end = plan_for(config, Simulator(config.world).measure()).end_time
    for t_b in args.branch:
        if not 0.0 < t_b < end:
            parser.error(f"--branch times must be in (0, {end:g}) s, got {t_b}")

    times, rolls, l_x, fell = walk(config, t_mujoco=end)
    print(f"MuJoCo, {config.label}: fell at {fell} s")
    step = config.gait_config.step_duration_s
    for k in range(int(times[-1] // step) + 1):
        window = (times >= k * step) & (times < (k + 1) * step)
        if window.any():
            print(f"  step {k} [{k * step:.1f}, {(k + 1) * step:.1f}) s: max |roll| "
                  f"{np.abs(rolls[window]).max():5.1f} deg")  # fmt: skip
    _, model_rolls, _, model_fail = walk(config, t_mujoco=0.0, t_model=end)
    print(f"prediction model alone: max |base roll| {np.abs(model_rolls).max():.1f} deg, "
          f"QP failure at {model_fail}")  # fmt: skip
    print("branch [s] | max |roll| [deg], MuJoCo / model | max |l_x| [N m s], MuJoCo / model")
    for t_b in args.branch:
        t, r, lx, failed = walk(config, t_mujoco=t_b, t_model=args.window)
        after = (t > t_b) & (t <= t_b + args.window)
        mujoco = (times > t_b) & (times <= t_b + args.window)
        note = f"  (model QP failed at {failed:.2f} s)" if failed is not None else ""
        print(
            f"{t_b:10.2f} | {np.abs(rolls[mujoco]).max():14.1f} / {np.abs(r[after]).max():5.1f} | "
            f"{np.abs(l_x[mujoco]).max():16.2f} / {np.abs(lx[after]).max():5.2f}{note}"
        )


if __name__ == "__main__":
    main()
