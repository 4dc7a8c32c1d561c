"""Timing of JIS-MPC (or the IS-MPC baseline) in the closed loop.

Run: ``python benchmarks/bench_mpc.py [--ticks N] [--gait standard] [--controller {jis,ismpc}]
[--solver osqp] [--full-qp] [--setup {paper,servo}] [--adapt-steps] [--mpc.FIELD VALUE]
[--world.FIELD VALUE]``.
Walks the gait in MuJoCo for N control ticks (default 300, i.e. 3 s) and prints median and
p95 [ms] of one MPC iteration (``ControlOutput.mpc_time_s``: QP preparation + solve), of a
full control tick (controller + simulator), the breakdown of ``ControlOutput.timings``, the
ratio of the median MPC iteration to the median simulator tick (both of this run: on a loaded
machine the ratio is the figure to compare), and the real-time factor (simulated time / wall
time of the ticks), with the machine it ran on. ``--controller ismpc`` times the IS-MPC
baseline (:mod:`jis_gym.ismpc`: LIP MPC and whole-body tracking QP) on the same loop.
``--full-qp`` solves the QP with all its equality rows (``JisMpc.reduce_equalities =
False``), for comparison. If the robot falls before N ticks, the ticks up to the fall are
reported (and said so). ``--setup`` closes the loop as :data:`jis_gym.setups.LOOP_SETUPS`
names it (default ``paper``: acceleration-actuated joints, 5-ms physics, soft contacts;
``servo``: position servos, 1-ms physics, soft contacts, the MPC from its own state with
``double_support_contact="both"``, ``contact_sampling="interval"`` and no touch-down rows);
``--gait.*``, ``--mpc.*`` and ``--world.*`` change the gait's and the setup's settings field
by field, as in ``jis-eval gait`` (``--solver``, ``--zmp-height``, ``--contact`` and
``--physics-dt`` are short names of ``--mpc.solver``, ``--mpc.zmp-height``,
``--world.contact`` and ``--world.physics-dt-s``; rigid contacts need the paper setup).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import time

import numpy as np
from machine import describe

import jis_gym  # noqa: F401 - headless MUJOCO_GL before mujoco loads
from jis_gym.cli import CONFIG_ALIASES, add_settings_arguments, scenario_settings
from jis_gym.evaluation.scenario import ScenarioConfig, plan_for
from jis_gym.gait.config import GAIT_NAMES
from jis_gym.ismpc.controller import IsMpc
from jis_gym.mpc.controller import JisMpc
from jis_gym.robot.model import RobotModel
from jis_gym.setups import LOOP_SETUPS
from jis_gym.sim.simulator import SimulationDiverged, Simulator

#: Short names of settings: ``jis-eval``'s, and the QP backend and ZMP height model.
ALIASES = CONFIG_ALIASES | {"mpc.solver": "--solver", "mpc.zmp_height": "--zmp-height"}

#: The controllers timed: JIS-MPC and the IS-MPC baseline (same interface, ``step(q, v, t)``).
CONTROLLERS = {"jis": JisMpc, "ismpc": IsMpc}


def _setups_help() -> str:
    """What each ``--setup`` sets, read from :data:`LOOP_SETUPS` (the help's epilog)."""
    lines = ["setups (the defaults of the world.* and mpc.* settings):"]
    for name, setup in LOOP_SETUPS.items():
        mpc = setup.mpc
        text = (
            f"{name}: {setup.summary}; {setup.world.contact} contacts; the contact rows (17) "
            f"with double_support_contact={mpc.double_support_contact!r}, "
            f"contact_sampling={mpc.contact_sampling!r}, "
            f"touchdown_constraint={mpc.touchdown_constraint}"
        )  # fmt: skip
        lines += textwrap.wrap(text, width=88, initial_indent="  ", subsequent_indent="    ")
    return "\n".join(lines)


def _stats(values_s: list[float]) -> str:
    a = 1e3 * np.asarray(values_s)
    if a.size == 0:
        return "n/a"
    med, p95 = np.median(a), np.percentile(a, 95)
    return f"median {med:7.2f} ms   p95 {p95:7.2f} ms   max {a.max():7.2f} ms"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], epilog=_setups_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--ticks", type=int, default=300, help="control ticks (default 300)")
    parser.add_argument("--gait", default="standard", choices=GAIT_NAMES)
    parser.add_argument(
        "--controller", default="jis", choices=list(CONTROLLERS),
        help="jis (JIS-MPC, default) or ismpc (the IS-MPC baseline)",
    )  # fmt: skip
    parser.add_argument("--warmup", type=int, default=5, help="ticks left out of the stats")
    parser.add_argument(
        "--full-qp", action="store_true",
        help="solve the full QP (JisMpc.reduce_equalities = False), for comparison",
    )  # fmt: skip
    add_settings_arguments(parser, aliases=ALIASES)
    args = parser.parse_args(argv)
    if args.ticks <= args.warmup:
        parser.error("--ticks must exceed --warmup")
    if args.full_qp and args.controller != "jis":
        parser.error("--full-qp is a JIS-MPC option")

    try:
        scenario = ScenarioConfig(gait=args.gait, **scenario_settings(args))
    except ValueError as error:
        parser.error(str(error))
    sim = Simulator(scenario.world)
    m = sim.measure()
    plan = plan_for(scenario, m)
    config = scenario.mpc
    if args.controller == "ismpc" and config.step_adaptation is not None:
        parser.error("--adapt-steps is a JIS-MPC option")
    mpc = CONTROLLERS[args.controller](RobotModel(), plan, config, m.q, sim.dt)
    if args.controller == "jis":
        mpc.reduce_equalities = not args.full_qp
    name = {"jis": "JIS-MPC", "ismpc": "IS-MPC"}[args.controller]

    mpc_t, tick_t, ctrl_t, sim_t = [], [], [], []
    breakdown: dict[str, list[float]] = {}
    fell = None
    wall = 0.0
    for k in range(args.ticks):
        t0 = time.perf_counter()
        out = mpc.step(m.q, m.v, m.time_s)
        t1 = time.perf_counter()
        try:
            m = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
        except SimulationDiverged:
            fell = (sim.time_s, "simulation diverged")
            break
        t2 = time.perf_counter()
        if k >= args.warmup:
            mpc_t.append(out.mpc_time_s)
            ctrl_t.append(t1 - t0)
            sim_t.append(t2 - t1)
            tick_t.append(t2 - t0)
            wall += t2 - t0
            for part, v in out.timings.items():
                breakdown.setdefault(part, []).append(v)
        if m.com[2] < 0.5 or m.other_contact:
            fell = (m.time_s, "CoM below 0.5 m" if m.com[2] < 0.5 else "non-sole contact")
            break
    n = len(tick_t)
    qp_kind = "LIP QP + tracking QP" if args.controller == "ismpc" else (
        "full QP" if args.full_qp else "reduced QP"
    )  # fmt: skip
    print(f"bench_mpc: {name} closed loop, gait {args.gait!r}, {n} ticks timed "
          f"(after {args.warmup} warm-up), control period {sim.dt * 1e3:.0f} ms, solver "
          f"{config.solver}, {qp_kind}, setup "
          f"{args.setup!r}, ZMP height {config.zmp_height!r}, {sim.config.contact} contact, "
          f"physics step {sim.config.physics_dt_s * 1e3:g} ms"
          f"{', step adaptation' if config.step_adaptation is not None else ''}")  # fmt: skip
    changes = ", ".join(f"{k} = {v}" for k, v in scenario.changes().items()) or "none"
    print(f"settings changed: {changes}")
    print(f"machine: {describe()}")
    if fell is not None:
        print(f"note: the robot fell at t = {fell[0]:.2f} s ({fell[1]}); stats cover the ticks "
              "before the fall")  # fmt: skip
    print(f"  MPC iteration (mpc_time_s)      {_stats(mpc_t)}")
    print(f"  controller step (wall)          {_stats(ctrl_t)}")
    print(f"  simulator step                  {_stats(sim_t)}")
    print(f"  full control tick               {_stats(tick_t)}")
    for part, vals in breakdown.items():
        print(f"    timings[{part!r}]{' ' * max(1, 18 - len(part))}{_stats(vals)}")
    if mpc_t and sim_t:
        ratio = np.median(mpc_t) / np.median(sim_t)
        print(f"  MPC iteration / simulator step  {ratio:7.2f} (medians, this run)")
    qp_fail = mpc.qp_failures
    print(f"  QP failures                     {qp_fail} of {mpc.ticks} ticks")
    if wall > 0:
        print(f"  real-time factor                {n * sim.dt / wall:.2f} "
              "(simulated s per wall s; >= 1 is real time)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
