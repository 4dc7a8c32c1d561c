"""Omnidirectional walking at the defaults: a grid of velocity commands, 15 steps each.

Every combination of forward speed, lateral speed and yaw rate on the grid walks the
``"velocity"`` gait (the standard gait's sizes at that command, with the step duration of
:class:`jis_gym.gait.config.StepTimingRule`) in the default setup;
the table gives, per command, whether it walked its 15 steps, the distance and the final
heading against the plan's. Resumable (``OUT/results.jsonl``), in parallel::

    python evaluation/omnidirectional.py --out out/omnidirectional [--workers 2]
        [--backend {process,ray}] [--address ADDRESS]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

from jis_gym.evaluation.backends import add_backend_arguments, backend_settings
from jis_gym.evaluation.campaign import run_campaign
from jis_gym.evaluation.scenario import ScenarioConfig
from jis_gym.setups import DEFAULT_SETUP, SETUP_NAMES

#: The grid's corners and centre lines: forward −0.1 to 0.4 m/s, lateral ±0.1 m/s, yaw rate
#: ±0.3 rad/s.
FORWARD_MPS = (-0.1, 0.0, 0.2, 0.4)
LATERAL_MPS = (-0.1, 0.0, 0.1)
YAW_RATE_RPS = (-0.3, 0.0, 0.3)


def grid_configs(
    forward=FORWARD_MPS, lateral=LATERAL_MPS, yaw_rate=YAW_RATE_RPS, *, steps: int = 15,
    setup: str = DEFAULT_SETUP,
) -> list[ScenarioConfig]:  # fmt: skip
    """One run per command ``(v_x, v_y, ω_z)`` of the grid."""
    return [
        ScenarioConfig(
            gait="velocity", setup=setup,
            gait_config={"velocity_mps": vx, "lateral_velocity_mps": vy, "yaw_rate_rps": wz,
                         "num_steps": steps},
        )  # fmt: skip
        for vx, vy, wz in itertools.product(forward, lateral, yaw_rate)
    ]


def format_table(rows: list[dict]) -> str:
    """Markdown table: one row per command, sorted by it."""
    lines = [
        "| v_x [m/s] | v_y [m/s] | ω_z [rad/s] | step [s] | result | steps | distance [m] "
        "| heading, plan [°] | heading error [°] | QP failures |",
        "| ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: |",
    ]

    def command(r):
        g = r["config"]["gait_config"]
        return g["velocity_mps"], g["lateral_velocity_mps"], g["yaw_rate_rps"]

    for r in sorted(rows, key=command):
        vx, vy, wz = command(r)
        g = r["config"]["gait_config"]
        step = g["single_support_s"] + g["double_support_s"]
        m = r.get("metrics") or {}
        if r.get("status") != "ok":
            lines.append(f"| {vx:g} | {vy:g} | {wz:g} | {step:.2f} | error | – | – | – | – | – |")
            continue
        result = "walks" if m["success"] else f"falls at {m['fell_at_s']:.2f} s"
        lines.append(
            f"| {vx:g} | {vy:g} | {wz:g} | {step:.2f} | {result} | {m['steps_completed']}/"
            f"{m['steps_planned']} | {m['distance_m']:.2f} | {m['heading_plan_deg']:.1f} | "
            f"{m['heading_error_deg']:+.1f} | {m.get('qp_failures', '–')} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/omnidirectional", help="output folder")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    add_backend_arguments(parser)
    parser.add_argument("--steps", type=int, default=15, help="footsteps per run (default 15)")
    parser.add_argument("--setup", choices=SETUP_NAMES, default=DEFAULT_SETUP)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        backend = backend_settings(args)
    except ValueError as error:
        parser.error(str(error))
    configs = grid_configs(steps=args.steps, setup=args.setup)
    result = run_campaign(
        configs, args.out, workers=args.workers, progress=not args.no_progress, **backend,
        command_line=["python", "evaluation/omnidirectional.py", *(argv or sys.argv[1:])],
        campaign_info={"campaign": "omnidirectional", "setup": args.setup, "steps": args.steps},
    )  # fmt: skip
    keys = {c.key() for c in configs}
    table = format_table([r for r in result.rows if r["key"] in keys])
    path = Path(args.out) / "omnidirectional.md"
    path.write_text(table + "\n")
    print(table)
    print(f"table: {path}")
    walked = sum(1 for r in result.rows if r["key"] in keys and r.get("metrics", {}).get("success"))
    return 0 if walked == len(keys) else 1


if __name__ == "__main__":
    sys.exit(main())
