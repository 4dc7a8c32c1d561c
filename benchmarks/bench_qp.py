"""Benchmark the dense QP backends (``jis_gym.mpc.qp_solvers``) on JIS-MPC-shaped problems.

Synthetic, slowly varying sequence with the structure of the condensed JIS-MPC QP:

* n = 260 variables (10 prediction steps x 26 inputs);
* H = S^T W S + 1e-4 I, S (600 x 260) block lower triangular (10 x 10 blocks of
  60 x 26, decaying with the block distance), W diagonal with weights spread over
  1e-3 .. 1e2;
* 62 equality rows (full rank, block lower triangular), switching to 122 rows every
  30 ticks: the contact rows (17) of one sole and of both soles at every sample, plus the
  stability constraint. Over the first 4 s of the standard gait (on the MPC's own model)
  the full QP has 62-71 of them in the paper setup ((17) on the support sole alone in
  double support, the touch-down rows) and 86-122 in the servo setup ((17) on both soles
  in double support);
* 220 two-sided inequality rows (200 "joint-limit" rows: block lower triangular,
  20 "ZMP" rows), with ~10-13 active at the solution;
* every tick all data are perturbed by ~1 % (mean-reverting random walk); a strictly
  feasible point is kept so every QP is feasible.

Usage::

    python benchmarks/bench_qp.py --ticks 300 --solvers daqp proxsuite osqp
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from machine import describe

from jis_gym.mpc.qp import SOLVER_NAMES, QPProblem, blas_threads, make_solver  # noqa: E402

N_STEPS = 10
NV = 26
N = N_STEPS * NV
N_TASK = 600
N_EQ = (62, 122)
N_JOINT_ROWS = 200
N_ZMP_ROWS = 20
N_IN = N_JOINT_ROWS + N_ZMP_ROWS
SWITCH_EVERY = 30


def _block_lower(rng, rows_per, cols_per, nb, decay):
    M = np.zeros((rows_per * nb, cols_per * nb))
    for i in range(nb):
        for j in range(i + 1):
            M[i * rows_per : (i + 1) * rows_per, j * cols_per : (j + 1) * cols_per] = (
                rng.standard_normal((rows_per, cols_per)) * decay ** (i - j)
            )
    return M


class QPSequence:
    """Generator of the synthetic slowly varying QP sequence."""

    def __init__(self, seed: int = 0, drift: float = 0.01):
        rng = np.random.default_rng(seed)
        self.rng = rng
        self.drift = drift
        self.S0 = _block_lower(rng, N_TASK // N_STEPS, NV, N_STEPS, 0.5)
        self.w = np.exp(rng.uniform(np.log(1e-3), np.log(1e2), N_TASK))
        self.r0 = rng.standard_normal(N_TASK)
        self.Aeq0 = _block_lower(rng, 13, NV, N_STEPS, 0.5)[: max(N_EQ)].copy()
        self.Ain0 = np.vstack(
            [
                _block_lower(rng, N_JOINT_ROWS // N_STEPS, NV, N_STEPS, 0.9),
                _block_lower(rng, N_ZMP_ROWS // N_STEPS, NV, N_STEPS, 0.5),
            ]
        )
        self.xf = 0.1 * rng.standard_normal(N)  # strictly feasible point
        # Margins: wide for most rows, a dozen rows cut the equality-constrained optimum.
        H = self.S0.T @ (self.w[:, None] * self.S0) + 1e-4 * np.eye(N)
        g = -self.S0.T @ (self.w * self.r0)
        d = np.zeros(N_IN)
        for meq in N_EQ:
            A = self.Aeq0[:meq]
            K = np.block([[H, A.T], [A, np.zeros((meq, meq))]])
            xo = np.linalg.solve(K, np.concatenate([-g, A @ self.xf]))[:N]
            d = np.maximum(d, np.abs(self.Ain0 @ (xo - self.xf)))
        self.ml = 2.0 * d + 0.2 + 0.3 * np.abs(rng.standard_normal(N_IN))
        self.mu = 2.0 * d + 0.2 + 0.3 * np.abs(rng.standard_normal(N_IN))
        tight = rng.choice(N_IN, 12, replace=False)
        self.ml[tight] = 0.3 * d[tight] + 1e-3
        self.mu[tight] = 0.3 * d[tight] + 1e-3
        self.S, self.r = self.S0.copy(), self.r0.copy()
        self.Aeq, self.Ain = self.Aeq0.copy(), self.Ain0.copy()

    def problem(self, tick: int) -> QPProblem:
        """Advance the random walk by one tick and return the QP of that tick."""
        rng, eps = self.rng, self.drift
        for name in ("S", "Aeq", "Ain"):
            M, M0 = getattr(self, name), getattr(self, name + "0")
            M += eps * rng.standard_normal(M.shape) * np.abs(M0) - 0.05 * (M - M0)
        self.r += eps * rng.standard_normal(N_TASK) - 0.05 * (self.r - self.r0)
        self.xf += 0.1 * eps * rng.standard_normal(N)
        meq = N_EQ[(tick // SWITCH_EVERY) % 2]
        H = self.S.T @ (self.w[:, None] * self.S)
        H = 0.5 * (H + H.T) + 1e-4 * np.eye(N)
        g = -self.S.T @ (self.w * self.r)
        A_eq = self.Aeq[:meq].copy()
        A_in = self.Ain.copy()
        c = A_in @ self.xf
        return QPProblem(H, g, A_eq, A_eq @ self.xf, A_in, c - self.ml, c + self.mu)


def machine_info() -> str:
    return describe()


def reference_solutions(problems):
    ref = make_solver("proxsuite", eps_abs=1e-11, eps_rel=0.0)
    xs = []
    for p in problems:
        ref.reset()
        r = ref.solve(p)
        xs.append(r.x if r.found else None)
    return xs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--ticks", type=int, default=300, help="number of QPs in the sequence")
    ap.add_argument("--solvers", nargs="+", default=list(SOLVER_NAMES), choices=SOLVER_NAMES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--drift", type=float, default=0.01, help="relative perturbation per tick")
    ap.add_argument("--cold", action="store_true", help="reset() before every solve")
    ap.add_argument(
        "--daqp-form", choices=("ldp", "qp"), default="ldp", help="DaqpSolver(form=...)"
    )
    ap.add_argument(
        "--osqp-form", choices=("ldp", "qp"), default="ldp", help="OsqpSolver(form=...)"
    )
    args = ap.parse_args(argv)

    print(f"machine: {machine_info()}")
    print(f"numpy {np.__version__}")
    t0 = time.perf_counter()
    with blas_threads(1):  # data generation only; not timed
        seq = QPSequence(args.seed, args.drift)
        problems = [seq.problem(t) for t in range(args.ticks)]
        refs = reference_solutions(problems)
    n_act = []
    for p, x in zip(problems, refs, strict=True):
        if x is not None:
            z = p.A_in @ x
            n_act.append(int(np.sum((z - p.l < 1e-7) | (p.u - z < 1e-7))))
    print(
        f"{args.ticks} QPs (n={N}, n_eq in {N_EQ}, n_in={N_IN}, switch every {SWITCH_EVERY}); "
        f"active inequalities at the solution: mean {np.mean(n_act):.1f}, "
        f"max {max(n_act)}; reference = proxsuite eps 1e-11 "
        f"({time.perf_counter() - t0:.1f} s to build)"
    )
    hdr = (
        f"{'solver':<10} {'median ms':>10} {'p95 ms':>9} {'max ms':>9} {'mean iter':>10} "
        f"{'max|dx|':>9} {'max res':>9} {'failures':>9}"
    )
    print(hdr)
    print("-" * len(hdr))
    # Solvers are interleaved tick by tick so that background load hits all alike.
    solvers = {}
    for name in args.solvers:
        kw = {"daqp": {"form": args.daqp_form}, "osqp": {"form": args.osqp_form}}.get(name, {})
        solvers[name] = make_solver(name, **kw)
    stats = {name: {"t": [], "it": [], "dev": [], "res": [], "fail": 0} for name in solvers}
    for p, xr in zip(problems, refs, strict=True):
        for name, solver in solvers.items():
            st = stats[name]
            if args.cold:
                solver.reset()
            r = solver.solve(p)
            st["t"].append(r.solve_time_s)
            st["it"].append(r.iterations)
            if not r.found:
                st["fail"] += 1
                continue
            st["res"].append(r.primal_residual)
            if xr is not None:
                st["dev"].append(float(np.abs(r.x - xr).max()))
    for name, st in stats.items():
        t = np.array(st["t"]) * 1e3
        print(
            f"{name:<10} {np.median(t):>10.3f} {np.percentile(t, 95):>9.3f} {t.max():>9.3f} "
            f"{np.mean(st['it']):>10.1f} {max(st['dev'], default=np.nan):>9.1e} "
            f"{max(st['res'], default=np.nan):>9.1e} {st['fail']:>9d}"
        )
    print(f"machine after run: {machine_info()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
