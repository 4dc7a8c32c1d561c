"""How robust a gait's outcome is: the same run nudged by a push too small to matter.

Each gait of the paper's table is run once unperturbed and once per nudge direction, with a
2-N push on the torso for 0.1 s at t = 1.5 s (an impulse of 0.2 N s: 5 mm/s of CoM
velocity, 1-2 % of the walking speed), everything else as the setup and the floor options
have it. A result that holds under every nudge is a property of the controller on this
model; one that flips is at the edge of what the loop can do. The closed loop is sensitive
well below this: solutions of the rigid-contact step that differ by 3.5e-6 m/s changed the
time a gait fell at (README, Deviations 9).

    python evaluation/robustness.py --out DIR [--gaits standard long-step short-step]
        [--setup {paper,servo}] [--friction MU] [--contact rigid] [--physics-dt S]
        [--mpc.FIELD VALUE ...] [--world.FIELD VALUE ...]
        [--directions 0 45 ... 315] [--force 2] [--time 1.5] [--workers 2]
        [--backend {process,ray}] [--address ADDRESS]

``--mpc.*`` and ``--world.*`` change the setup's MPC and world field by field, as in
``jis-eval gait`` (``--friction``, ``--contact`` and ``--physics-dt`` are its short names
of ``--world.friction``, ``--world.contact`` and ``--world.physics-dt-s``).

Resumable: the runs are a campaign in ``DIR`` (``jis_gym.evaluation.campaign``; rerunning
skips those done). Prints a table: runs that walk the plan to the end out of all, and the
fall times.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

from jis_gym.cli import add_settings_arguments, scenario_settings
from jis_gym.evaluation.backends import add_backend_arguments, backend_settings
from jis_gym.evaluation.campaign import row_push, run_campaign
from jis_gym.evaluation.scenario import ScenarioConfig
from jis_gym.sim.simulator import Push

NUDGE_DIRECTIONS_DEG = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)


def robustness_configs(
    gaits, *, directions_deg=NUDGE_DIRECTIONS_DEG, force_n: float = 2.0, time_s: float = 1.5,
    **settings,
) -> list[ScenarioConfig]:  # fmt: skip
    """Per gait: the unperturbed run, then one nudge per direction (validated).

    ``settings`` are further :class:`ScenarioConfig` fields shared by every run (``setup``,
    ``mpc`` and ``world`` changes, ...)."""
    configs = []
    for gait in gaits:
        configs.append(ScenarioConfig(gait=gait, **settings))
        for angle in directions_deg:
            push = Push(angle_deg=float(angle), magnitude_n=float(force_n), start_s=float(time_s))
            configs.append(ScenarioConfig(gait=gait, push=push, **settings))
    return configs


def summarise(rows: list[dict], gaits: list[str], keys: set[str]) -> str:
    """The table: per gait, the unperturbed outcome, walks k / n under nudges, fall times."""
    by_gait: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        if row["key"] in keys:
            by_gait[row["config"]["gait"]].append(row)
    lines = ["| gait | unperturbed | nudged: walk to the end | nudged: falls at [s] |",
             "| --- | --- | --- | --- |"]  # fmt: skip
    for gait in gaits:
        runs = by_gait.get(gait, [])
        plain = [r for r in runs if row_push(r) is None]
        nudged = sorted((r for r in runs if row_push(r) is not None), key=lambda r: row_push(r)[1])

        def outcome(r: dict) -> str:  # noqa: E306
            if r.get("status") != "ok":
                return "error"
            m = r["metrics"]
            return "walks" if m["success"] else f"falls at {m['fell_at_s']:.2f} s"

        walks = sum(1 for r in nudged if r.get("status") == "ok" and r["metrics"]["success"])
        falls = [f"{r['metrics']['fell_at_s']:.2f}" for r in nudged
                 if r.get("status") == "ok" and not r["metrics"]["success"]]  # fmt: skip
        lines.append(
            f"| {gait} | {outcome(plain[0]) if plain else '–'} | {walks} / {len(nudged)} | "
            f"{', '.join(falls) or '–'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="campaign folder (resumable)")
    parser.add_argument("--gaits", nargs="+", default=["standard", "long-step", "short-step"])
    parser.add_argument("--directions", type=float, nargs="+", default=list(NUDGE_DIRECTIONS_DEG))
    parser.add_argument("--force", type=float, default=2.0, help="nudge force [N] (> 0)")
    parser.add_argument("--time", type=float, default=1.5, help="nudge start [s]")
    parser.add_argument("--workers", type=int, default=2)
    add_backend_arguments(parser)
    add_settings_arguments(parser, gait=False, adapt_steps=False)
    args = parser.parse_args(argv)
    if args.force <= 0:
        parser.error(f"--force must be > 0 N, got {args.force}")
    if not 1 <= args.workers <= 64:
        parser.error(f"--workers must be in [1, 64], got {args.workers}")
    try:
        configs = robustness_configs(
            args.gaits, directions_deg=args.directions, force_n=args.force, time_s=args.time,
            **scenario_settings(args),
        )  # fmt: skip
        backend = backend_settings(args)
    except ValueError as error:
        parser.error(str(error))
    result = run_campaign(configs, args.out, workers=args.workers, **backend)
    print(summarise(result.rows, args.gaits, {c.key() for c in configs}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
