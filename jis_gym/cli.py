"""Command-line entry points: ``jis-demo`` and ``jis-eval``."""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np


def _positive_float(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _nonnegative_float(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _demo_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jis-demo", description="Demonstrations of HRP-4 in MuJoCo."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    stand = sub.add_parser(
        "stand",
        help="hold the half-sitting posture with the position servos, optionally pushed",
        description="Hold the half-sitting posture with the joint position servos, "
        "write a PNG snapshot at the end and print a summary.",
    )
    stand.add_argument("--seconds", type=_positive_float, default=5.0,
                       help="simulated time [s] (default 5)")  # fmt: skip
    stand.add_argument("--png", default="stand.png", help="snapshot path (default stand.png)")
    stand.add_argument("--push-force", type=_nonnegative_float, default=0.0,
                       help="push on the torso [N], 0.1 s at t = 1 s (0 = none)")  # fmt: skip
    stand.add_argument("--push-angle", type=_finite_float, default=0.0,
                       help="direction the push comes from [deg], 0 front, 90 left")  # fmt: skip
    return parser


def _stand(args: argparse.Namespace) -> int:
    from jis_gym.sim.render import render_rgb, save_png
    from jis_gym.sim.simulator import Push, SimulationDiverged, Simulator

    wall0 = time.perf_counter()
    sim = Simulator()
    q_ref = sim.half_sitting()
    start = sim.measure()
    push_start = 1.0
    if args.push_force > 0:
        sim.set_pushes(
            [Push(angle_deg=args.push_angle, magnitude_n=args.push_force, start_s=push_start)]
        )
    ticks = max(1, round(args.seconds / sim.dt))
    slip = 0.0
    min_com = start.com[2]
    lost_contact = 0
    other_contact = 0
    fell = False
    m = start
    sim_wall = time.perf_counter()
    done = 0
    try:
        for _ in range(ticks):
            m = sim.step(q_ref)
            done += 1
            step_slip = np.abs(m.sole_positions[:, :2] - start.sole_positions[:, :2]).max()
            slip = max(slip, float(step_slip))
            min_com = min(min_com, float(m.com[2]))
            lost_contact += int(not m.contact.all())
            other_contact += int(m.other_contact)
            if m.com[2] < 0.5:
                fell = True
                break
    except SimulationDiverged as exc:
        print(f"jis-demo: {exc}", file=sys.stderr)
        return 1
    sim_wall = time.perf_counter() - sim_wall
    png = save_png(args.png, render_rgb(sim.model, sim.data))
    drift = float(np.linalg.norm(m.com - start.com))
    push = (
        f"{args.push_force:.0f} N from {args.push_angle:.0f} deg at t = {push_start:.1f} s, 0.1 s"
        if args.push_force > 0
        else "none"
    )
    print("jis-demo stand: HRP-4 holding half-sitting with position servos (MuJoCo)")
    print(f"  simulated        {m.time_s:.2f} s ({done} ticks of {sim.dt * 1e3:.0f} ms)")
    print(f"  push             {push}")
    print(f"  CoM height       {m.com[2]:.4f} m (start {start.com[2]:.4f} m, min {min_com:.4f} m)")
    print(f"  CoM drift        {drift * 1e3:.2f} mm")
    print(f"  sole slip (max)  {slip * 1e3:.3f} mm")
    print(
        f"  contacts         left {'yes' if m.contact[0] else 'no'}, "
        f"right {'yes' if m.contact[1] else 'no'}; ticks without both soles: {lost_contact}; "
        f"ticks with other contact: {other_contact}"
    )
    print(f"  result           {'FELL' if fell else 'standing'}")
    print(
        f"  wall time        {time.perf_counter() - wall0:.2f} s total, {sim_wall:.2f} s simulating"
        f" ({sim_wall / max(m.time_s, 1e-9):.3f} s per simulated s)"
    )
    print(f"  snapshot         {png}")
    return 1 if fell else 0


def demo_main(argv: list[str] | None = None) -> int:
    """``jis-demo``: run a demonstration; returns the process exit code."""
    import jis_gym  # noqa: F401 - sets the headless MUJOCO_GL default before mujoco loads

    args = _demo_parser().parse_args(argv)
    if args.command == "stand":
        return _stand(args)
    raise AssertionError(f"unhandled command {args.command}")  # argparse rejects others


def eval_main(argv: list[str] | None = None) -> int:
    """``jis-eval``: placeholder until the evaluation lands."""
    print("jis-eval: not available yet")
    return 2


if __name__ == "__main__":
    sys.exit(demo_main())
