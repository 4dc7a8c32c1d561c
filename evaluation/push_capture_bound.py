"""Largest lateral push a fixed footstep plan can absorb, by the LIP's DCM (no stepping).

The paper's push (Section VII-C) comes at t = 3 s, as the right foot starts its swing
(Fig. 5). A push from the left then drives the CoM towards the swinging foot, away from the
stance foot. With the footsteps and their timing fixed, the ZMP can at best sit on the stance
box's inner edge ``z`` until touch-down ``T`` later, and the DCM ``ξ = y + ẏ/η`` then runs off
as ``ξ(T) = z + (ξ₀ − z) e^{ηT}``; the landing foot can only stop it if ``ξ(T)`` lies within
its box. A push of ``F`` for ``Δt`` changes ``ẏ`` by ``F Δt / m``, so the largest force
any ZMP-based controller can absorb without moving a footstep is

    F_max = m / Δt · (ẏ₀ + η (y₀ − z) + η (z − b) e^{−ηT}),

``b`` the far edge of the landing box (this ignores the angular-momentum term). This script
measures ``(y₀, ẏ₀)`` on the unpushed gait in MuJoCo and prints ``F_max`` twice: for the MPC's
ZMP box (0.1 m, centred on the sole frame, as the paper sets it) and for the physical sole
(the collision box, 1 cm outward of the sole frame as in the reference description: its inner
edge is 1 cm short of the box's). What JIS-MPC itself absorbs with its angular momentum, on
its own model, is measured by ``evaluation/push_on_model.py``.

    python evaluation/push_capture_bound.py [--setup {paper,servo}] [--friction MU]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario
from jis_gym.gait.config import GRAVITY_MPS2
from jis_gym.robot import description as desc
from jis_gym.robot.model import RobotModel
from jis_gym.setups import DEFAULT_SETUP, SETUP_NAMES
from jis_gym.sim.world import build_model

#: The paper's push (Section VII-C): at t = 3 s, for 0.1 s.
PUSH_TIME_S = 3.0
PUSH_DURATION_S = 0.1


def lateral_capture_bound(
    *, y0: float, vy0: float, stance_inner_edge: float, landing_far_edge: float,
    time_to_landing_s: float, com_height_m: float, mass_kg: float, push_duration_s: float,
) -> float:  # fmt: skip
    """``F_max`` [N] of the module docstring, for a push towards ``landing_far_edge``.

    Coordinates along the push (``y`` towards the landing foot is negative here: the stance
    edge ``z`` is above the landing edge ``b``); returns 0 when even no push is caught.
    """
    eta = math.sqrt(GRAVITY_MPS2 / com_height_m)
    z, b = stance_inner_edge, landing_far_edge
    dv = vy0 + eta * (y0 - z) + eta * (z - b) * math.exp(-eta * time_to_landing_s)
    return max(0.0, mass_kg * dv / push_duration_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setup", choices=SETUP_NAMES, default=DEFAULT_SETUP)
    parser.add_argument("--friction", type=float, default=None,
                        help="sole-floor friction in [0.1, 3]; default: the setup's")  # fmt: skip
    args = parser.parse_args()

    world = {} if args.friction is None else {"friction": args.friction}
    try:  # the unpushed gait, to the push and a little beyond
        config = ScenarioConfig(
            gait="push-recovery", gait_config={"num_steps": 8}, setup=args.setup,
            world=world, max_duration_s=PUSH_TIME_S + 0.3,
        )  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    result = run_scenario(config)
    log, t = result.log, result.log.time
    k = int(np.searchsorted(t, PUSH_TIME_S - 1e-9))
    y0 = float(log.com[k, 1])
    vy0 = float((log.com[k + 1, 1] - log.com[k - 1, 1]) / (t[k + 1] - t[k - 1]))
    gait = config.gait_config
    plan_y = log.sole_positions[k, :, 1]  # left, right sole frames
    half = 0.5 * gait.zmp_box_m[1]
    print(
        f"setup {args.setup}: at t = {t[k]:.2f} s the CoM is at y = {y0:+.4f} m moving at "
        f"{vy0:+.3f} m/s; left (stance) sole y = {plan_y[0]:+.3f}, right y = {plan_y[1]:+.3f}"
    )
    mj_model = build_model(config.world)
    left, right = (mj_model.geom(name) for name in desc.SOLE_GEOMS)
    edges = {  # (stance inner edge, landing far edge): the left sole's -y side, the right's
        f"the MPC's ZMP box ({2 * half:.2f} m)": (plan_y[0] - half, plan_y[1] - half),
        "the physical soles (collision boxes)": (
            plan_y[0] + left.pos[1] - left.size[1], plan_y[1] + right.pos[1] - right.size[1],
        ),
    }  # fmt: skip
    for name, (inner, far) in edges.items():
        bound = lateral_capture_bound(
            y0=y0, vy0=vy0, stance_inner_edge=float(inner), landing_far_edge=float(far),
            time_to_landing_s=gait.single_support_s, com_height_m=gait.com_height_m,
            mass_kg=RobotModel().mass, push_duration_s=PUSH_DURATION_S,
        )  # fmt: skip
        print(
            f"largest push from the left a fixed plan can absorb (LIP), ZMP within {name}: "
            f"{bound:.1f} N (stance edge y = {inner:+.3f}, landing far edge y = {far:+.3f})"
        )


if __name__ == "__main__":
    main()
