"""How much of IS-MPC's front push values comes from its slow CoM loop (issue 18).

IS-MPC starts its LIP from its own model plus the measured deviation low-passed with
``τ = 1 s`` (docs/deviations.md §12). This runs the paper's push grid from the front
(0°, 30°, 60° by default) for IS-MPC with faster loops, and each variant's unpushed
push-recovery (8 steps) and standard gaits as a control:

    python evaluation/ismpc_loop_sweep.py --out DIR [--tau 0.5 0.2] [--workers 2]
        [--directions 0 30 ...] [--gait '{"zmp_box_m": [0.18, 0.1]}']

``--gait`` changes the push gait and the controls' gaits alike (``GaitConfig`` fields, as
JSON), e.g. the moving box that is HRP-4's sole (docs/deviations.md §16).

The variants are registered as controllers ``ismpc-tau<τ>`` for this run only.
"""

from __future__ import annotations

import argparse
import json

from jis_gym.evaluation.campaign import push_campaign_configs, run_campaign, write_push_summary
from jis_gym.evaluation.controllers import IsMpcController, register_controller
from jis_gym.evaluation.scenario import ScenarioConfig
from jis_gym.ismpc.controller import IsMpc, IsMpcConfig


def register_loop_variant(tau_s: float) -> str:
    """Register IS-MPC with the CoM-feedback time constant ``tau_s``; returns its name."""

    class LoopVariant(IsMpcController):
        name = f"ismpc-tau{tau_s:g}"

        def _build(self, plan, q0):
            config = IsMpcConfig.from_mpc_config(self.config, com_feedback_time_constant_s=tau_s)
            return IsMpc(self.model, plan, config, q0, self.control_dt)

    register_controller(LoopVariant.name, LoopVariant, replace=True)
    return LoopVariant.name


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="campaign folder (resumable)")
    parser.add_argument("--tau", type=float, nargs="+", default=[0.5, 0.2],
                        help="CoM-feedback time constants [s], > 0")  # fmt: skip
    parser.add_argument("--directions", type=float, nargs="+", default=[0.0, 30.0, 60.0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--gait", default="{}", help="GaitConfig changes of every run, as JSON")
    args = parser.parse_args(argv)
    if not all(t > 0 for t in args.tau):
        parser.error(f"--tau: every time constant must be > 0 s, got {args.tau}")
    try:
        gait = json.loads(args.gait)
    except json.JSONDecodeError as exc:
        parser.error(f"--gait: not JSON ({exc})")
    if not isinstance(gait, dict):
        parser.error(f"--gait: expected a JSON object of GaitConfig fields, got {args.gait!r}")
    names = [register_loop_variant(t) for t in args.tau]
    try:
        configs = push_campaign_configs(names, directions_deg=args.directions, gait_config=gait)
        configs += [
            ScenarioConfig(gait=gait_name, controller=name, gait_config=changes | gait)
            for name in names
            for gait_name, changes in (
                ("push-recovery", {"velocity_mps": 0.2, "num_steps": 8}),
                ("standard", {}),
            )  # fmt: skip
        ]
    except ValueError as error:
        parser.error(f"--gait: {error}")
    result = run_campaign(configs, args.out, workers=args.workers, progress=True)
    write_push_summary(args.out, result.rows)  # max_force.csv, summary.json, radial plot
    print(f"{len(result.rows)} runs -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
