"""The largest push JIS-MPC absorbs on its own prediction model, with the footstep plan fixed.

The paper's push (Section VII-C: 0.1 s on the torso at t = 3 s, 0.2 m/s, 1-s steps) enters
the MPC's prediction model as the rigid-body impulse ``F Δt`` on the torso with the stance
sole held (:meth:`RobotModel.impulse_response`); the MPC then runs on that model (its
accelerations integrated, no physics, :attr:`JisMpc.model_state`) to the plan's end + 1 s, and
the first failed QP counts as a fall. The push starts from two states at t = 3 s:

* ``model``: the gait walked on the prediction model from the start;
* ``mujoco``: the state MuJoCo measured at t = 3 s (the ``paper`` loop walked so far).

Against the MuJoCo campaign this separates what the formulation can do (rigid contacts, the
MPC's own ZMP box, all of its angular momentum) from what the gait's state at the push and
the physics leave of it. Maximum sustained force = the largest tested force below which
every tested force succeeded, as in the campaign (0 if even the smallest failed).

    python evaluation/push_on_model.py [--angles 0 90 180 270] [--forces 30 40 ... 120]
"""

from __future__ import annotations

import argparse

import numpy as np

from jis_gym.evaluation.scenario import ScenarioConfig, plan_for, start_closed_loop
from jis_gym.robot import description as desc
from jis_gym.sim.simulator import Simulator

SOURCES = ("model", "mujoco")


def push_survived(config: ScenarioConfig, source: str) -> bool:
    """Walk ``config``'s unpushed gait to its push time, push on the model, run to the end.

    Returns True when no QP fails up to the plan's end + ``config.settle_after_s``.
    """
    sim, measurement, plan, controller = start_closed_loop(config)
    mpc, h, t_push = controller.mpc, sim.dt, config.push_time_s
    q, v, t = measurement.q.copy(), measurement.v.copy(), measurement.time_s
    while t < t_push - 1e-9:
        if source == "mujoco":
            out = controller.step(measurement)
            measurement = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
            q, v, t = measurement.q.copy(), measurement.v.copy(), measurement.time_s
        else:
            if not mpc.step(q, v, t).qp_ok:
                raise RuntimeError(f"the unpushed gait fails on the model at {t:.2f} s")
            (q, v), t = mpc.model_state, t + h
    push = config.push()  # the simulator's push, as a constant force over its duration
    impulse = push.force(push.start_s) * push.duration_s
    in_contact = plan.contact_flags(np.array([t]))[0]
    held = tuple(f for f, c in zip(desc.SOLE_FRAMES, in_contact, strict=True) if c)
    v = v + mpc.model.impulse_response(q, impulse, desc.TORSO_FRAME, held)
    while t < plan.end_time + config.settle_after_s:
        if not mpc.step(q, v, t).qp_ok:
            return False
        (q, v), t = mpc.model_state, t + h
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--angles", type=float, nargs="+", default=[0.0, 90.0, 180.0, 270.0],
                        help="directions the push comes from [deg] (0 front, 90 left)")  # fmt: skip
    parser.add_argument("--forces", type=float, nargs="+",
                        default=[30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0],
                        help="forces to try, ascending [N] (0.1-s push)")  # fmt: skip
    parser.add_argument("--sources", choices=SOURCES, nargs="+", default=list(SOURCES))
    parser.add_argument("--steps", type=int, default=8, help="footsteps of the push gait")
    args = parser.parse_args()
    forces = sorted(args.forces)
    if forces[0] <= 0 or forces[-1] > 1000:
        parser.error(f"--forces must be in (0, 1000] N, got {args.forces}")
    try:
        base = ScenarioConfig(gait="push-recovery", num_steps=args.steps, setup="paper")
    except ValueError as error:
        parser.error(str(error))
    end = plan_for(base, Simulator(base.world_config()).measure()).end_time
    if not 0.0 < base.push_time_s < end:
        parser.error(f"the push time {base.push_time_s} s is not within the plan (0, {end:g}) s")

    print(f"{base.label}: largest push [N] with no failed QP on the prediction model")
    print("direction [deg] | " + " | ".join(f"from the {s} state" for s in args.sources))
    for angle in args.angles:
        cells = []
        for source in args.sources:
            sustained, failed = 0.0, None
            for force in forces:
                config = ScenarioConfig(
                    gait="push-recovery", num_steps=args.steps, setup="paper",
                    push_force_n=force, push_angle_deg=angle,
                )  # fmt: skip
                if not push_survived(config, source):
                    failed = force
                    break
                sustained = force
            cells.append(f"{sustained:.0f}" + (f" (fails at {failed:.0f})" if failed else "+"))
        print(f"{angle:15.0f} | " + " | ".join(f"{c:>22}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
