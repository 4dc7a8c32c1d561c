"""The arithmetic a JIS-MPC tick cannot avoid, timed where it runs, against the simulator tick.

Run: ``python benchmarks/bench_tick_floor.py [--ticks N] [--setup {servo,paper}]``.
Walks the standard gait in MuJoCo (as ``bench_mpc.py`` does) with the calls that do the
tick's arithmetic wrapped in ``time.perf_counter``, per tick:

- ``pinocchio``: the kinematics passes along the horizon (forward kinematics, frame
  placements, CoM, ``computeCentroidalMapTimeVariation``, frame Jacobians and drifts,
  ``integrate``);
- ``gram``: the four ``dsyrk`` Gram products of the reduced Hessian, and ``masked
  hessian``, their masked sum (compiled);
- ``null spaces``: the contact rows' null spaces (compiled Householder QR);
- ``cholesky``, ``dtrsm``, ``dtrsv``: the LDP transform of the solve (LAPACK/BLAS);
- ``daqp``: daqp's setup, update and solve.

Their sum is the *floor*: what the same trajectory costs with no Python around it. It is
printed as a multiple of the median simulator tick, beside the MPC iteration's, and the
difference (the MPC iteration less the floor) is the glue: numpy calls on small arrays,
dataclasses, the Python of the tick. Issue 17's target, an MPC iteration of at most 2.5
simulator ticks, leaves ``2.5 − floor`` ticks for all the glue. The wrappers add about
0.3 µs per call (~110 calls a tick), which the MPC iteration includes and the floor does
not; one ``integrate`` (~0.6 µs, the model's next state) runs after the iteration's clock
stops and is in the floor. The machine is printed with the figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla
from machine import describe

import jis_gym  # noqa: F401 - headless MUJOCO_GL before mujoco loads
from jis_gym.evaluation.scenario import ScenarioConfig, plan_for
from jis_gym.mpc import condensed, null_space, qp_solvers
from jis_gym.mpc.controller import JisMpc
from jis_gym.robot import model as robot_model
from jis_gym.robot.model import RobotModel
from jis_gym.sim.simulator import Simulator

#: Module attributes wrapped, by the group they are counted in.
TIMED = (
    *((robot_model, name, "pinocchio") for name in (
        "_forward_kinematics", "_frame_placements", "_center_of_mass", "_dccrba",
        "_frame_acceleration", "_frame_jacobian", "_integrate",
    )),
    (condensed, "_dsyrk", "gram"),
    (condensed, "_masked_hessian", "masked hessian"),
    (null_space, "_contact_null_spaces", "null spaces"),
    (qp_solvers, "_cholesky_lower", "cholesky"),
    (sla.blas, "dtrsm", "dtrsm"),
    (sla.blas, "dtrsv", "dtrsv"),
)  # fmt: skip


class TickClock:
    """Seconds spent in each group of wrapped calls since the last :meth:`lap`."""

    def __init__(self) -> None:
        self.spent: defaultdict[str, float] = defaultdict(float)

    def wrap(self, function: Callable, group: str) -> Callable:
        spent = self.spent

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[group] += time.perf_counter() - t0

        return timed

    def lap(self) -> dict[str, float]:
        out = dict(self.spent)
        self.spent.clear()
        return out


class _TimedDaqpModel:
    """A daqp model whose setup, update and solve are timed (daqp's Model is a C type)."""

    def __init__(self, model, clock: TickClock) -> None:
        object.__setattr__(self, "_model", model)
        for name in ("setup", "update", "solve"):
            object.__setattr__(self, name, clock.wrap(getattr(model, name), "daqp"))

    def __getattr__(self, name):
        return getattr(self._model, name)

    def __setattr__(self, name, value) -> None:
        setattr(self._model, name, value)


class _TimedDaqp:
    """The daqp module, its models timed."""

    def __init__(self, module, clock: TickClock) -> None:
        self._module, self._clock = module, clock

    def Model(self):  # noqa: N802 - daqp's name
        return _TimedDaqpModel(self._module.Model(), self._clock)


def _stats(values_s) -> str:
    a = 1e3 * np.asarray(values_s)
    return f"median {np.median(a):6.3f} ms   p95 {np.percentile(a, 95):6.3f} ms"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ticks", type=int, default=500, help="control ticks (default 500)")
    parser.add_argument("--setup", default="servo", choices=("servo", "paper"))
    parser.add_argument("--warmup", type=int, default=5, help="ticks left out of the stats")
    args = parser.parse_args(argv)
    if args.ticks <= args.warmup:
        parser.error(f"--ticks must exceed --warmup ({args.warmup}), got {args.ticks}")

    scenario = ScenarioConfig(gait="standard", setup=args.setup)
    sim = Simulator(scenario.world)
    m = sim.measure()
    mpc = JisMpc(RobotModel(), plan_for(scenario, m), scenario.mpc, m.q, sim.dt)
    if not isinstance(mpc.solver, qp_solvers.DaqpSolver):
        parser.error("the floor is defined for the default solver, daqp")

    clock = TickClock()
    originals = [(module, name, getattr(module, name)) for module, name, _ in TIMED]
    for module, name, group in TIMED:
        setattr(module, name, clock.wrap(getattr(module, name), group))
    mpc.solver._daqp = _TimedDaqp(mpc.solver._daqp, clock)
    laps, mpc_t, sim_t = [], [], []
    try:
        for k in range(args.ticks):
            clock.lap()
            out = mpc.step(m.q, m.v, m.time_s)
            lap = clock.lap()
            t0 = time.perf_counter()
            m = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
            t1 = time.perf_counter()
            if k >= args.warmup:
                laps.append(lap)
                mpc_t.append(out.mpc_time_s)
                sim_t.append(t1 - t0)
    finally:
        for module, name, function in originals:
            setattr(module, name, function)

    sim_ms = 1e3 * np.median(sim_t)
    floor = np.array([sum(lap.values()) for lap in laps])
    glue = np.asarray(mpc_t) - floor
    print(f"bench_tick_floor: JIS-MPC closed loop, standard gait, setup {args.setup!r}, "
          f"{len(laps)} ticks timed (after {args.warmup} warm-up)")  # fmt: skip
    print(f"machine: {describe()}")
    for group in dict.fromkeys(group for _, _, group in TIMED) | {"daqp": None}:
        print(f"  {group:16s} {_stats([lap.get(group, 0.0) for lap in laps])}")
    print(f"  floor (sum)      {_stats(floor)}   {1e3 * np.median(floor) / sim_ms:5.2f} x sim")
    print(f"  glue (MPC less floor) {_stats(glue)}")
    print(f"  MPC iteration    {_stats(mpc_t)}   {1e3 * np.median(mpc_t) / sim_ms:5.2f} x sim")
    print(f"  simulator tick   {_stats(sim_t)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
