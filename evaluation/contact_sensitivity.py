"""How the paper's loop depends on MuJoCo's floor contact: a success map over friction and
contact stiffness.

The `paper` setup (acceleration-actuated joints, MPC from the measured state; README,
Deviations 1) is run for each gait over a grid of sole-floor friction coefficients and
contact time constants (``WorldConfig.friction`` and the time constant of
``WorldConfig.contact_solref``, the setup's damping ratio kept: ``ScenarioConfig(world=...)``,
``jis-eval gait --friction MU --world.contact-solref TC 1``), everything else as the setup
has it. The paper's
DART simulation has rigid contacts and does not state its friction (DART's default is 1.0).
In MuJoCo's pyramidal friction cones the friction coefficient also softens the normal
contact (a standing robot sinks 0.09 mm at friction 0.6, 0.32 mm at 1.0, 0.47 mm at 1.2),
so this map shows how far our results carry over.

    python evaluation/contact_sensitivity.py [--gaits long-step standard short-step]
        [--friction 0.6 0.8 1.0] [--time-constant 0.010 0.012] [--steps N] [--workers 2]
        [--json PATH]

Prints one line per finished run (progress) and a table per gait: "ok" for a run that
walks its plan to the end, else the time of the fall [s].
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
from pathlib import Path

from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario
from jis_gym.setups import loop_setup


def config_for(gait: str, steps: int | None, friction: float, time_constant: float):
    """The run of ``gait`` in the `paper` setup with the given floor contact (the contact
    time constant changed, the setup's damping ratio kept)."""
    damping = loop_setup("paper").world.contact_solref[1]
    return ScenarioConfig(
        gait=gait, setup="paper", gait_config={} if steps is None else {"num_steps": steps},
        world={"friction": friction, "contact_solref": (time_constant, damping)},
    )  # fmt: skip


def run_one(job: tuple[str, int | None, float, float]) -> dict:
    """One run of :func:`config_for` ``(*job)``, summarised."""
    gait, _, friction, time_constant = job
    result = run_scenario(config_for(*job))
    m = result.metrics
    return {
        "gait": gait, "friction": friction, "time_constant_s": time_constant,
        "success": bool(result.success), "fell_at_s": m["fell_at_s"],
        "steps_completed": m["steps_completed"], "qp_failures": m.get("qp_failures"),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gaits", nargs="+", default=["long-step", "standard", "short-step"])
    parser.add_argument("--friction", type=float, nargs="+", default=[0.6, 0.7, 0.8, 0.9, 1.0, 1.1])
    parser.add_argument("--time-constant", type=float, nargs="+", default=[0.010, 0.011, 0.012],
                        help="contact time constants [s], at least 2 physics steps")  # fmt: skip
    parser.add_argument("--steps", type=int, default=None, help="footsteps (default: preset's)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="write the runs there")
    args = parser.parse_args()
    if not 1 <= args.workers <= 64:
        parser.error(f"--workers must be in [1, 64], got {args.workers}")
    jobs = [(g, args.steps, mu, tc) for g in args.gaits
            for tc, mu in itertools.product(args.time_constant, args.friction)]  # fmt: skip
    try:  # every grid point validated before any run
        for job in jobs:
            config_for(*job)
    except ValueError as error:
        parser.error(str(error))
    runs = []
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for i, run in enumerate(pool.imap_unordered(run_one, jobs), 1):
            runs.append(run)
            outcome = "walks" if run["success"] else f"falls at {run['fell_at_s']:.2f} s"
            print(f"[{i}/{len(jobs)}] {run['gait']}, friction {run['friction']:g}, time constant "
                  f"{run['time_constant_s'] * 1e3:g} ms: {outcome}", flush=True)  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(runs, indent=1))

    for gait in args.gaits:
        print(f"\n{gait}: friction →  " + "  ".join(f"{mu:>5g}" for mu in args.friction))
        for tc in args.time_constant:
            cells = []
            for mu in args.friction:
                run = next(r for r in runs if r["gait"] == gait and r["friction"] == mu
                           and r["time_constant_s"] == tc)  # fmt: skip
                cells.append("   ok" if run["success"] else f"{run['fell_at_s']:5.1f}")
            print(f"  time constant {tc * 1e3:4.1f} ms:  " + "  ".join(cells))


if __name__ == "__main__":
    main()
