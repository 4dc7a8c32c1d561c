"""Command-line entry points: ``jis-demo`` and ``jis-eval``."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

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


#: Short names of the most used settings (``jis-eval gait --help`` lists every one).
CONFIG_ALIASES: dict[str, str] = {
    "gait.num_steps": "--steps",
    "gait.velocity_mps": "--speed",
    "gait.lateral_velocity_mps": "--lateral-speed",
    "gait.yaw_rate_rps": "--yaw-rate",
    "mpc.tracking": "--track",
    "mpc.joint_limits": "--joint-limits",
    "world.friction": "--friction",
    "world.contact": "--contact",
    "world.physics_dt_s": "--physics-dt",
}


def _add_setup_argument(parser: argparse.ArgumentParser) -> None:
    """``--setup``: how the loop is closed (:data:`jis_gym.setups.LOOP_SETUPS`)."""
    from jis_gym.setups import DEFAULT_SETUP, SETUP_NAMES

    parser.add_argument(
        "--setup", choices=SETUP_NAMES, default=DEFAULT_SETUP,
        help="how the loop is closed: 'paper' (default), the paper's acceleration-actuated "
        "joints with the MPC from the measured state, or 'servo', the position-controlled "
        "variant (position servos, MPC from its own state)",
    )  # fmt: skip


def add_settings_arguments(
    parser: argparse.ArgumentParser,
    *,
    gait: bool = True,
    adapt_steps: bool = True,
    aliases: dict[str, str] | None = None,
) -> None:
    """``--setup``, every field of GaitConfig (``--gait.*``, with ``gait``), MPCConfig
    (``--mpc.*``) and WorldConfig (``--world.*``), as changes of the gait's and the setup's
    own, and ``--adapt-steps`` (with ``adapt_steps``); ``aliases`` default to
    :data:`CONFIG_ALIASES`. :func:`scenario_settings` reads them back. The scripts in
    ``evaluation/`` and ``benchmarks/`` use it too."""
    from jis_gym.config import add_config_arguments
    from jis_gym.gait.config import GaitConfig
    from jis_gym.mpc.config import MPCConfig
    from jis_gym.sim.world import WorldConfig

    _add_setup_argument(parser)
    if adapt_steps:
        parser.add_argument(
            "--adapt-steps", action="store_true",
            help="JIS-MPC with the feasibility-driven step adaptation (MPCConfig."
            "step_adaptation at its defaults; not in the paper's experiments; jis only)",
        )  # fmt: skip
    classes = ((("gait", GaitConfig),) if gait else ()) + (
        ("mpc", MPCConfig), ("world", WorldConfig),
    )  # fmt: skip
    for prefix, cls in classes:
        add_config_arguments(
            parser, cls, prefix, aliases=CONFIG_ALIASES if aliases is None else aliases,
            title=f"{cls.__name__} changes ({prefix}.*; default: the gait's / setup's)",
        )  # fmt: skip


def scenario_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The ScenarioConfig fields (``setup``, ``mpc``, ``world``, ``gait_config``) that the
    options of :func:`add_settings_arguments` give, and ``fall_tilt_deg`` where the command
    has :func:`_add_fall_argument`'s option."""
    from jis_gym.config import config_changes

    mpc = config_changes(args, "mpc")
    if getattr(args, "adapt_steps", False):
        mpc.setdefault("step_adaptation", {})
    fields = {"setup": args.setup, "mpc": mpc, "world": config_changes(args, "world")}
    if getattr(args, "fall_tilt_deg", None) is not None:
        fields["fall_tilt_deg"] = args.fall_tilt_deg
    gait = config_changes(args, "gait")
    return fields | ({"gait_config": gait} if gait else {})


def _add_push_arguments(parser: argparse.ArgumentParser, *, push_time: bool) -> None:
    """The push on the torso (:class:`~jis_gym.sim.simulator.Push`); a campaign gives the
    force and the direction as grids."""
    if push_time:
        parser.add_argument("--push-force", type=_nonnegative_float, default=0.0,
                            help="push on the torso [N] (0 = none)")  # fmt: skip
        parser.add_argument(
            "--push-angle", type=_finite_float, default=0.0,
            help="direction the push comes from [deg], 0 front, 90 left",
        )  # fmt: skip
    parser.add_argument("--push-time", type=_nonnegative_float, default=3.0,
                        help="push start [s] (default 3)")  # fmt: skip
    parser.add_argument("--push-duration", type=_positive_float, default=0.1,
                        help="push duration [s] (default 0.1)")  # fmt: skip


def _add_fall_argument(parser: argparse.ArgumentParser) -> None:
    """``--fall-tilt-deg``: :attr:`ScenarioConfig.fall_tilt_deg
    <jis_gym.evaluation.scenario.ScenarioConfig>` (default: its own, 45°)."""
    parser.add_argument(
        "--fall-tilt-deg", type=_positive_float, default=None, metavar="DEG",
        help="the torso tilt past which a walk has fallen [deg], in (0, 180] (default 45; "
        "180: only the CoM height and the contacts decide)",
    )  # fmt: skip


def _add_policy_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy", default=None, metavar="PATH",
        help="the jis-policy controller's policy, <name>.json + <name>.npz as jis-train "
        "writes them (default: the policy shipped in the package)",
    )  # fmt: skip


def _eval_parser() -> argparse.ArgumentParser:
    from jis_gym.evaluation.backends import add_backend_arguments
    from jis_gym.evaluation.campaign import PAPER_PUSH_DIRECTIONS_DEG, PAPER_PUSH_FORCES_N
    from jis_gym.evaluation.controllers import controller_names
    from jis_gym.gait.config import GAIT_NAMES

    names = controller_names()
    parser = argparse.ArgumentParser(
        prog="jis-eval", description="Closed-loop evaluation of the walking controllers."
    )
    sub = parser.add_subparsers(dest="command")
    gait = sub.add_parser(
        "gait", help="walk a gait and print its metrics",
        description="Walk a gait in closed loop (MuJoCo, 100 Hz) until the plan ends + 1 s "
        "or a fall; exit code 0 on success, 1 on a fall, 2 on bad input. The paper's gaits "
        "by name, or 'velocity': the standard gait at the commanded --speed, "
        "--lateral-speed and --yaw-rate, its steps 1 s up to 0.3 m/s and shorter above "
        "(0.3-m steps; gait.StepTimingRule).",
    )  # fmt: skip
    gait.add_argument("gait", choices=GAIT_NAMES)
    gait.add_argument("--controller", default="jis", choices=names)
    _add_policy_argument(gait)
    _add_push_arguments(gait, push_time=True)
    gait.add_argument(
        "--max-duration", type=_positive_float, default=None, help="cap on the simulated time [s]"
    )
    gait.add_argument("--video", default=None, help="write an MP4 of the run")
    gait.add_argument("--json", default=None, help="write metrics, footsteps and the log (JSON)")
    gait.add_argument("--plot", default=None, help="footsteps/CoM/ZMP plot (PNG)")
    gait.add_argument("--progress", action="store_true", help="progress bar over the ticks")
    _add_fall_argument(gait)
    add_settings_arguments(gait)

    camp = sub.add_parser(
        "push-campaign", help="push-recovery grid (paper Section VII-C, Fig. 4)",
        description="Pushes on the torso from every direction and force, one independent run "
        "each, in parallel; resumable (finished runs in OUT/results.jsonl are not redone).",
    )  # fmt: skip
    camp.add_argument(
        "--controller",
        nargs="+",
        default=["jis"],
        help=f"controllers to compare (registered: {', '.join(names)})",
    )
    camp.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    add_backend_arguments(camp)
    _add_policy_argument(camp)
    camp.add_argument("--out", default="push-campaign", help="output folder")
    camp.add_argument(
        "--directions",
        type=_finite_float,
        nargs="+",
        default=list(PAPER_PUSH_DIRECTIONS_DEG),
        help="push directions [deg] (default: 0..330 every 30)",
    )
    camp.add_argument(
        "--forces",
        type=_nonnegative_float,
        nargs="+",
        default=list(PAPER_PUSH_FORCES_N),
        help="push forces [N] (default: 30..180 every 10)",
    )
    _add_push_arguments(camp, push_time=False)
    camp.add_argument("--speed", type=_finite_float, default=0.2, help="[m/s] (default 0.2)")
    camp.add_argument(
        "--steps", type=int, default=8, help="footsteps per run (default 8: plan ends at 10 s)"
    )
    camp.add_argument("--retry-errors", action="store_true", help="rerun runs that raised")
    camp.add_argument("--no-progress", action="store_true")
    _add_fall_argument(camp)
    add_settings_arguments(camp, gait=False)

    summ = sub.add_parser("summarize", help="rewrite a push campaign's summary and plot")
    summ.add_argument("out", help="campaign folder (holding results.jsonl)")

    table = sub.add_parser(
        "gait-table", help="the paper's gaits and JIS-MPC's ablations as one table",
        description="Standard, long-step and short-step gaits for each controller, plus the "
        "joint-limit (long-step without joint limits) and tracking (short-step with ZMP-centre "
        "tracking) ablations for JIS-MPC; resumable (OUT/results.jsonl). Writes "
        "OUT/gait_table.md and one plot per run in OUT/plots/.",
    )  # fmt: skip
    table.add_argument("--controller", nargs="+", default=["jis", "ismpc"],
                       help=f"controllers (registered: {', '.join(names)})")  # fmt: skip
    table.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    add_backend_arguments(table)
    _add_policy_argument(table)
    table.add_argument("--out", default="gait-table", help="output folder")
    table.add_argument("--steps", type=int, default=None,
                       help="footsteps per run (default: each gait's preset)")  # fmt: skip
    table.add_argument("--retry-errors", action="store_true", help="rerun runs that raised")
    _add_setup_argument(table)
    table.add_argument("--no-progress", action="store_true")

    rep = sub.add_parser(
        "report", help="push campaign + gait table + compute benchmark + videos -> report.md",
        description="Run (or resume) every experiment into subfolders of OUT and write "
        "OUT/report.md comparing the results with the paper's claims.",
    )  # fmt: skip
    rep.add_argument("--out", default="report", help="output folder")
    rep.add_argument("--quick", action="store_true",
                     help="push grid every 90 deg, forces 30..180 every 30 N")  # fmt: skip
    rep.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    add_backend_arguments(rep)
    _add_policy_argument(rep)
    rep.add_argument("--controller", nargs="+", default=["jis", "ismpc"],
                     help=f"controllers (registered: {', '.join(names)})")  # fmt: skip
    rep.add_argument(
        "--steps",
        type=int,
        default=None,
        help="footsteps per gait-table run (default: each gait's preset)",
    )
    rep.add_argument("--push-steps", type=int, default=8,
                     help="footsteps per push run (default 8: plan ends at 10 s)")  # fmt: skip
    rep.add_argument("--directions", type=_finite_float, nargs="+", default=None,
                     help="override the push directions [deg]")  # fmt: skip
    rep.add_argument("--forces", type=_nonnegative_float, nargs="+", default=None,
                     help="override the push forces [N]")  # fmt: skip
    rep.add_argument("--no-videos", action="store_true", help="do not render the MP4s")
    rep.add_argument("--retry-errors", action="store_true", help="rerun runs that raised")
    rep.add_argument("--no-progress", action="store_true")
    _add_setup_argument(rep)
    return parser


def _fmt(value, spec: str = ".3f", unit: str = "") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:{spec}}{unit}"
    return f"{value}{unit}"


def _eval_gait(args: argparse.Namespace) -> int:
    from jis_gym.evaluation.plots import plot_scenario
    from jis_gym.evaluation.scenario import ScenarioConfig, run_scenario
    from jis_gym.sim.simulator import Push

    try:
        push = None
        if args.push_force > 0:
            push = Push(angle_deg=args.push_angle, magnitude_n=args.push_force,
                        start_s=args.push_time, duration_s=args.push_duration)  # fmt: skip
        config = ScenarioConfig(
            gait=args.gait, controller=args.controller, push=push,
            max_duration_s=args.max_duration, **scenario_settings(args),
            policy=args.policy if args.controller == "jis-policy" else None,
        )  # fmt: skip
    except ValueError as exc:
        print(f"jis-eval: {exc}", file=sys.stderr)
        return 2
    result = run_scenario(config, video_path=args.video, progress=args.progress)
    m = result.metrics
    push = (
        f"{args.push_force:g} N from {args.push_angle:g} deg at t = {args.push_time:g} s, "
        f"{args.push_duration:g} s"
        if args.push_force > 0
        else "none"
    )
    status = (
        "SUCCESS" if m["success"] else f"FELL at t = {m['fell_at_s']:.2f} s ({m['fall_reason']})"
    )
    mpc, world, gait = config.mpc, config.world, config.gait_config
    limits = "on" if mpc.joint_limits else "off"
    print(f"jis-eval gait {args.gait}: controller {config.controller}, setup {config.setup}, "
          f"tracking {mpc.tracking}, joint limits {limits}")  # fmt: skip
    changes = ", ".join(f"{k} = {v}" for k, v in config.changes().items()) or "none"
    print(f"  settings changed   {changes}")
    print(f"  command            v = {gait.velocity_mps:g} m/s, lateral "
          f"{gait.lateral_velocity_mps:g} m/s, yaw rate {gait.yaw_rate_rps:g} rad/s, "
          f"{gait.num_steps} steps")  # fmt: skip
    print(f"  floor              {world.contact} contact, friction {world.friction:g}, "
          f"contact time constant {world.contact_solref[0] * 1e3:g} ms, physics step "
          f"{world.physics_dt_s * 1e3:g} ms")  # fmt: skip
    if m["success"] and not m.get("completed_plan", True):
        status += (
            f" (no fall within the capped {m['duration_s']:.2f} s;"
            f" plan ends at {m['plan_end_s']:.2f} s)"
        )
    print(f"  result             {status}")
    print(f"  push               {push}")
    print(f"  simulated          {m['duration_s']:.2f} s ({m['ticks']} ticks)")
    print(f"  steps completed    {m['steps_completed']} / {m['steps_planned']}")
    print(f"  distance, speed    {m['distance_m']:.3f} m, {m['mean_speed_mps']:.3f} m/s (CoM)")
    print(f"  ZMP in support     {_fmt(m['zmp_inside_fraction'], '.1%')} of ticks with contact")
    print(f"  joint-limit viol.  {m['max_joint_limit_violation_rad']:.4f} rad (max)")
    print(f"  QP failures        {m['qp_failures']}")
    if "step_adaptations" in m:
        print(f"  step adaptations   {m['step_adaptations']}")
    print(f"  MPC time           median {_fmt(m['mpc_ms_median'], '.1f')} ms, "
          f"p95 {_fmt(m['mpc_ms_p95'], '.1f')} ms; "
          f"tick median {_fmt(m['tick_ms_median'], '.1f')} ms; "
          f"real-time factor {_fmt(m['real_time_factor'], '.2f')}")  # fmt: skip
    print(f"  heading            {m['heading_final_deg']:.1f} deg at the end, the plan's "
          f"{m['heading_plan_deg']:.1f} deg (error {m['heading_error_deg']:+.1f} deg)")  # fmt: skip
    print(f"  torso pitch        max {m['torso_pitch_max_deg']:.1f} deg")
    print(f"  arm swing          amplitude {_fmt(m['arm_swing_amplitude_deg'], '.1f')} deg, "
          f"{m['arm_swing_phase']} with the same-side hip (corr "
          f"{_fmt(m['arm_hip_correlation'], '+.2f')})")  # fmt: skip
    if args.video:
        print(f"  video              {args.video}")
    if args.json:
        print(f"  json               {result.save_json(args.json)}")
    if args.plot:
        print(f"  plot               {plot_scenario(result, args.plot)}")
    return 0 if m["success"] else 1


def _eval_campaign(args: argparse.Namespace, argv: list[str] | None) -> int:
    from jis_gym.evaluation.backends import backend_settings
    from jis_gym.evaluation.campaign import (
        format_push_summary,
        push_campaign_configs,
        run_campaign,
        summarize_push_campaign,
        write_push_summary,
    )

    if not _check_controllers(args.controller):
        return 2
    try:
        settings = scenario_settings(args)
        backend = backend_settings(args)
        configs = push_campaign_configs(
            args.controller, directions_deg=args.directions, forces_n=args.forces,
            push_time_s=args.push_time, push_duration_s=args.push_duration,
            speed_mps=args.speed, num_steps=args.steps, policy=args.policy, **settings,
        )  # fmt: skip
    except ValueError as exc:
        print(f"jis-eval: {exc}", file=sys.stderr)
        return 2
    info = {
        "campaign": "push-recovery", "controllers": args.controller,
        "directions_deg": args.directions, "forces_n": args.forces,
        "push_time_s": args.push_time, "push_duration_s": args.push_duration,
        "speed_mps": args.speed, "num_steps": args.steps, **settings,
    }  # fmt: skip
    cmd = ["jis-eval", *(sys.argv[1:] if argv is None else argv)]
    res = run_campaign(
        configs, args.out, workers=args.workers, progress=not args.no_progress,
        retry_errors=args.retry_errors, command_line=cmd, campaign_info=info, **backend,
    )  # fmt: skip
    keys = {c.key() for c in configs}
    rows = [r for r in res.rows if r["key"] in keys]
    paths = write_push_summary(args.out, rows)
    print(f"jis-eval push-campaign: {len(keys)} runs ({res.skipped} already done, "
          f"{res.computed} computed, {res.errors} errors) -> {res.results_path}")  # fmt: skip
    print(format_push_summary(summarize_push_campaign(rows)))
    for name, p in paths.items():
        print(f"  {name:<14} {p}")
    return 0


def _eval_summarize(args: argparse.Namespace) -> int:
    from jis_gym.evaluation.campaign import (
        format_push_summary,
        load_results,
        summarize_push_campaign,
        write_push_summary,
    )

    rows = load_results(args.out)
    if not rows:
        print(f"jis-eval: no results in {args.out}", file=sys.stderr)
        return 2
    paths = write_push_summary(args.out, rows)
    print(format_push_summary(summarize_push_campaign(rows)))
    for name, p in paths.items():
        print(f"  {name:<14} {p}")
    return 0


def _check_controllers(names: list[str]) -> bool:
    from jis_gym.evaluation.controllers import controller_names

    unknown = [c for c in names if c not in controller_names()]
    if unknown:
        valid = ", ".join(controller_names())
        print(f"jis-eval: unknown controller(s) {', '.join(unknown)}; valid names: {valid}",
              file=sys.stderr)  # fmt: skip
    return not unknown


def _eval_gait_table(args: argparse.Namespace, argv: list[str] | None) -> int:
    from jis_gym.evaluation.gait_table import format_gait_table, run_gait_table

    if not _check_controllers(args.controller):
        return 2
    cmd = ["jis-eval", *(sys.argv[1:] if argv is None else argv)]
    try:
        rows, configs, path = run_gait_table(
            args.controller, args.out, workers=args.workers, num_steps=args.steps,
            progress=not args.no_progress, retry_errors=args.retry_errors, command_line=cmd,
            setup=args.setup, backend=args.backend, address=args.address, policy=args.policy,
        )  # fmt: skip
    except ValueError as exc:
        print(f"jis-eval: {exc}", file=sys.stderr)
        return 2
    print(f"jis-eval gait-table: {len(configs)} runs -> {args.out}/results.jsonl")
    print(format_gait_table(rows, configs))
    print(f"  table          {path}")
    return 0


def _eval_report(args: argparse.Namespace, argv: list[str] | None) -> int:
    from jis_gym.evaluation.report import run_report

    if not _check_controllers(args.controller):
        return 2
    cmd = ["jis-eval", *(sys.argv[1:] if argv is None else argv)]
    try:
        run_report(
            args.out, controllers=args.controller, quick=args.quick, workers=args.workers,
            gait_steps=args.steps, push_steps=args.push_steps, directions=args.directions,
            forces=args.forces, videos=not args.no_videos, progress=not args.no_progress,
            retry_errors=args.retry_errors, command_line=cmd, setup=args.setup, policy=args.policy,
            backend=args.backend, address=args.address, log=lambda text: print(text, flush=True),
        )  # fmt: skip
    except ValueError as exc:
        print(f"jis-eval: {exc}", file=sys.stderr)
        return 2
    return 0


def eval_main(argv: list[str] | None = None) -> int:
    """``jis-eval``: closed-loop evaluation; returns the process exit code.

    ``gait``: 0 on success, 1 on a fall, 2 on bad input. ``push-campaign``: 0 once every run
    is recorded (falls are results, not errors); ``gait-table`` and ``report`` likewise.
    Without a command: usage, exit code 2.
    """
    import jis_gym  # noqa: F401 - sets the headless MUJOCO_GL default before mujoco loads

    parser = _eval_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == "gait":
        return _eval_gait(args)
    if args.command == "push-campaign":
        return _eval_campaign(args, argv)
    if args.command == "summarize":
        return _eval_summarize(args)
    if args.command == "gait-table":
        return _eval_gait_table(args, argv)
    if args.command == "report":
        return _eval_report(args, argv)
    raise AssertionError(f"unhandled command {args.command}")


if __name__ == "__main__":
    sys.exit(demo_main())
