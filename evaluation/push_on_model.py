"""The largest push JIS-MPC absorbs on its own prediction model, with the footstep plan fixed.

The paper's push (Section VII-C: 0.1 s on the torso at t = 3 s, 0.2 m/s, 1-s steps) enters
the MPC's prediction model as the rigid-body impulse ``F Δt`` on the torso with the stance
sole held; the MPC then runs on that model (no physics) to the plan's end + 1 s, and the first
failed QP counts as a fall (:func:`jis_gym.evaluation.scenario.push_on_model`). The push
starts from two states at t = 3 s:

* ``model``: the gait walked on the prediction model from the start;
* ``mujoco``: the state MuJoCo measured at t = 3 s (the ``paper`` loop walked so far).

Against the MuJoCo campaign this separates what the formulation can do (rigid contacts, the
MPC's own ZMP box, all of its angular momentum) from what the gait's state at the push and
the physics leave of it. Maximum sustained force = the largest tested force below which
every tested force succeeded, as in the campaign (0 if even the smallest failed).

    python evaluation/push_on_model.py [--angles 0 90 ...] [--forces 30 40 ...] [--friction MU]
"""

from __future__ import annotations

import argparse

from jis_gym.evaluation.scenario import PUSH_START_STATES, ScenarioConfig, push_on_model
from jis_gym.sim.simulator import Push


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--angles", type=float, nargs="+", default=[0.0, 90.0, 180.0, 270.0],
                        help="directions the push comes from [deg] (0 front, 90 left)")  # fmt: skip
    parser.add_argument("--forces", type=float, nargs="+",
                        default=[30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0],
                        help="forces to try, ascending [N] (0.1-s push)")  # fmt: skip
    parser.add_argument("--sources", choices=PUSH_START_STATES, nargs="+",
                        default=list(PUSH_START_STATES))  # fmt: skip
    parser.add_argument("--steps", type=int, default=8, help="footsteps of the push gait")
    parser.add_argument("--friction", type=float, default=None,
                        help="sole-floor friction in [0.1, 3]; default: the setup's")  # fmt: skip
    args = parser.parse_args()
    forces = sorted(args.forces)
    if forces[0] <= 0 or forces[-1] > 1000:
        parser.error(f"--forces must be in (0, 1000] N, got {args.forces}")

    world = {} if args.friction is None else {"friction": args.friction}

    def config(force: float, angle: float) -> ScenarioConfig:
        return ScenarioConfig(
            gait="push-recovery", gait_config={"num_steps": args.steps}, setup="paper",
            push=Push(angle_deg=angle, magnitude_n=force, start_s=3.0, duration_s=0.1),
            world=world,
        )  # fmt: skip

    try:  # bad settings (steps, a push outside the plan) fail on the first run
        config(forces[0], args.angles[0])
        print(
            f"push-recovery, {args.steps} steps, paper setup, friction {args.friction or 'default'}"
            ", JIS-MPC: largest push [N] with no failed QP on the prediction model"
        )
        print("direction [deg] | " + " | ".join(f"from the {s} state" for s in args.sources))
        for angle in args.angles:
            cells = []
            for source in args.sources:
                sustained, failed = 0.0, None
                for force in forces:
                    if push_on_model(config(force, angle), source) is not None:
                        failed = force
                        break
                    sustained = force
                cells.append(f"{sustained:.0f}" + (f" (fails at {failed:.0f})" if failed else "+"))
            print(f"{angle:15.0f} | " + " | ".join(f"{c:>22}" for c in cells), flush=True)
    except ValueError as error:
        parser.error(str(error))


if __name__ == "__main__":
    main()
