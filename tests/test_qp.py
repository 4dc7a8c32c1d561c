"""Tests of the dense QP interface (jis_gym.mpc.qp) and its backends (jis_gym.mpc.qp_solvers)."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.mpc.qp import (
    DEFAULT_SOLVER,
    SOLVER_NAMES,
    QPProblem,
    QPResult,
    QPStatus,
    make_solver,
)
from jis_gym.mpc.qp_solvers import DaqpSolver, OsqpSolver

N = 260
N_IN = 220


class _Seq:
    """Small generator of JIS-MPC-sized feasible QPs (n=260, 62/122 eq, 220 ineq)."""

    def __init__(self, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.rng = rng
        S = rng.standard_normal((400, N)) * np.exp(rng.uniform(-3, 2, 400))[:, None]
        self.S0 = S
        self.r0 = rng.standard_normal(400)
        self.Aeq0 = rng.standard_normal((122, N))
        self.Ain0 = rng.standard_normal((N_IN, N))
        self.xf = 0.1 * rng.standard_normal(N)
        # unconstrained-in-inequalities optimum for 62 rows, to place a few active rows
        H, g = self._hg(self.S0, self.r0)
        A = self.Aeq0[:62]
        K = np.block([[H, A.T], [A, np.zeros((62, 62))]])
        xo = np.linalg.solve(K, np.concatenate([-g, A @ self.xf]))[:N]
        d = np.abs(self.Ain0 @ (xo - self.xf))
        self.ml = 3.0 * d + 0.5
        self.mu = 3.0 * d + 0.5
        tight = rng.choice(N_IN, 10, replace=False)
        self.ml[tight] = 0.3 * d[tight] + 1e-3
        self.mu[tight] = 0.3 * d[tight] + 1e-3
        self.S, self.r = S.copy(), self.r0.copy()

    @staticmethod
    def _hg(S, r):
        H = S.T @ S
        H = 0.5 * (H + H.T) + 1e-4 * np.eye(N)
        return H, -S.T @ r

    def problem(self, n_eq: int = 62, drift: float = 0.0) -> QPProblem:
        if drift:
            self.S += drift * self.rng.standard_normal(self.S.shape) * np.abs(self.S0)
            self.r += drift * self.rng.standard_normal(self.r.shape)
        H, g = self._hg(self.S, self.r)
        A_eq = self.Aeq0[:n_eq]
        c = self.Ain0 @ self.xf
        return QPProblem(H, g, A_eq, A_eq @ self.xf, self.Ain0, c - self.ml, c + self.mu)


@pytest.fixture(scope="module")
def seq_problems():
    s = _Seq(1)
    return [s.problem(62), s.problem(122)]


def _kkt_reference(p: QPProblem, x: np.ndarray) -> np.ndarray:
    """Re-solve the equality-constrained QP on the active set of x (exact reference)."""
    z = p.A_in @ x
    tol = 1e-6 * (1 + np.abs(z))
    lo = np.abs(z - p.l) < tol
    up = np.abs(z - p.u) < tol
    act = lo | up
    A = np.vstack([p.A_eq, p.A_in[act]])
    b = np.concatenate([p.b_eq, np.where(lo, p.l, p.u)[act]])
    m = A.shape[0]
    K = np.block([[p.H, A.T], [A, np.zeros((m, m))]])
    return np.linalg.solve(K, np.concatenate([-p.g, b]))[: p.n]


@pytest.mark.parametrize("idx", [0, 1])
def test_backends_agree(seq_problems, idx):
    p = seq_problems[idx]
    results = {name: make_solver(name).solve(p) for name in SOLVER_NAMES}
    for name, r in results.items():
        assert isinstance(r, QPResult)
        assert r.status is QPStatus.SOLVED, (name, r.status, r.message)
        assert r.found and r.x is not None and r.x.shape == (N,)
        assert r.solver == name
        assert r.primal_residual < 1e-6, name
        assert r.solve_time_s >= r.setup_time_s >= 0.0
    ref = _kkt_reference(p, results["daqp"].x)
    n_act = np.sum(np.isclose(p.A_in @ ref, p.l) | np.isclose(p.A_in @ ref, p.u))
    assert n_act >= 1  # the test problem really exercises the inequalities
    scale = max(1.0, float(np.linalg.norm(ref)))
    for name, r in results.items():
        assert np.linalg.norm(r.x - ref) / scale < 1e-5, name
        assert abs(r.objective - p.objective(ref)) <= 1e-5 * max(1.0, abs(p.objective(ref)))


def _contradictory_eq(p: QPProblem) -> QPProblem:
    A_eq = np.vstack([p.A_eq, p.A_eq[:1]])
    b_eq = np.concatenate([p.b_eq, p.b_eq[:1] + 1.0])
    return QPProblem(p.H, p.g, A_eq, b_eq, p.A_in, p.l, p.u)


def _unreachable_lower(p: QPProblem) -> QPProblem:
    # one inequality row equal to an equality row, with l above the forced value
    A_in = np.vstack([p.A_in, p.A_eq[:1]])
    lo = np.concatenate([p.l, p.b_eq[:1] + 1.0])
    u = np.concatenate([p.u, [np.inf]])
    return QPProblem(p.H, p.g, p.A_eq, p.b_eq, A_in, lo, u)


@pytest.mark.parametrize("name", SOLVER_NAMES)
@pytest.mark.parametrize("make_bad", [_contradictory_eq, _unreachable_lower])
def test_infeasible_returns_status(seq_problems, name, make_bad):
    p = seq_problems[0]
    s = make_solver(name, **({"max_iter": 2000} if name != "daqp" else {}))
    assert s.solve(p).found
    r = s.solve(make_bad(p))  # structure change + infeasible
    assert not r.found
    assert r.x is None
    assert r.status in (QPStatus.INFEASIBLE, QPStatus.MAX_ITER, QPStatus.NUMERICAL_ERROR)
    assert not r.status.is_success
    # the solver recovers on the next feasible problem
    r2 = s.solve(p)
    assert r2.found and r2.status is QPStatus.SOLVED


@pytest.mark.parametrize("name", ["daqp", "proxsuite", "osqp"])
def test_warm_start_reduces_iterations(name):
    """Warm-started solves give the cold solution and never take more iterations; daqp's
    active-set warm start (the default solver) takes strictly fewer. Iteration counts,
    not wall time: a timing comparison would be flaky on a loaded machine."""
    s = _Seq(2)
    n_ticks = 4 if name == "osqp" else 8
    probs = [s.problem(62, drift=0.005) for _ in range(n_ticks)]
    warm = make_solver(name)
    cold = make_solver(name)
    it_warm, it_cold = [], []
    for p in probs:
        rw = warm.solve(p)
        cold.reset()
        rc = cold.solve(p)
        assert rw.found and rc.found
        np.testing.assert_allclose(rw.x, rc.x, atol=1e-4 * max(1.0, np.abs(rc.x).max()))
        it_warm.append(rw.iterations)
        it_cold.append(rc.iterations)
    # skip the first tick (both cold)
    assert np.mean(it_warm[1:]) <= np.mean(it_cold[1:]), (it_warm, it_cold)
    if name == "daqp":
        assert np.mean(it_warm[1:]) < 0.5 * np.mean(it_cold[1:]), (it_warm, it_cold)


@pytest.mark.parametrize("name", SOLVER_NAMES)
def test_equality_row_count_change(name):
    s = _Seq(3)
    solver = make_solver(name)
    for n_eq in (62, 122, 122, 62):
        p = s.problem(n_eq, drift=0.005)
        r = solver.solve(p)
        assert r.found, (n_eq, r.status, r.message)
        assert np.abs(p.A_eq @ r.x - p.b_eq).max() < 1e-6
        fresh = make_solver("daqp").solve(p)
        np.testing.assert_allclose(r.x, fresh.x, atol=1e-5 * max(1.0, np.abs(fresh.x).max()))


def test_daqp_forms_agree(seq_problems):
    p = seq_problems[1]
    a = DaqpSolver(form="ldp").solve(p)
    b = DaqpSolver(form="qp").solve(p)
    assert a.found and b.found
    np.testing.assert_allclose(a.x, b.x, atol=1e-7 * max(1.0, np.abs(b.x).max()))


@pytest.mark.parametrize("idx", [0, 1])
def test_osqp_forms_agree(seq_problems, idx):
    """OSQP on the least-distance form and on the dense QP: the same QP (to OSQP's accuracy;
    the LDP form also matches daqp to 1e-7 after polishing)."""
    p = seq_problems[idx]
    a = OsqpSolver(form="ldp").solve(p)
    b = OsqpSolver(form="qp").solve(p)
    ref = DaqpSolver().solve(p)
    assert a.found and b.found and ref.found
    scale = max(1.0, np.abs(ref.x).max())
    np.testing.assert_allclose(a.x, ref.x, atol=1e-7 * scale)
    np.testing.assert_allclose(b.x, ref.x, atol=1e-2 * scale)
    with pytest.raises(ValueError, match="form"):
        OsqpSolver(form="sparse")


def test_no_constraints_and_infinite_bounds():
    rng = np.random.default_rng(0)
    n = 8
    M = rng.standard_normal((n, n))
    H = M @ M.T + np.eye(n)
    g = rng.standard_normal(n)
    x_star = np.linalg.solve(H, -g)
    A_in = np.eye(n)[:3]
    for name in SOLVER_NAMES:
        r = make_solver(name).solve(QPProblem(H, g))
        assert r.found, name
        np.testing.assert_allclose(r.x, x_star, atol=1e-5)
        r = make_solver(name).solve(
            QPProblem(H, g, A_in=A_in, l=np.full(3, -np.inf), u=np.full(3, np.inf))
        )
        assert r.found, name
        np.testing.assert_allclose(r.x, x_star, atol=1e-5)


def test_non_pd_hessian_is_a_status_not_an_exception():
    n = 5
    H = -np.eye(n)
    r = DaqpSolver().solve(QPProblem(H, np.ones(n), A_in=np.eye(n), l=-np.ones(n), u=np.ones(n)))
    assert not r.found and r.status is QPStatus.NUMERICAL_ERROR


def _valid(n=4, me=1, mi=2):
    return dict(
        H=np.eye(n),
        g=np.zeros(n),
        A_eq=np.ones((me, n)),
        b_eq=np.zeros(me),
        A_in=np.ones((mi, n)),
        l=-np.ones(mi),
        u=np.ones(mi),
    )


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("H", np.array([[1.0, np.nan], [np.nan, 1.0]]), r"QPProblem\.H"),
        ("H", np.ones((4, 3)), r"QPProblem\.H"),
        ("H", np.triu(np.ones((4, 4))), r"QPProblem\.H.*symmetric"),
        ("g", np.zeros(3), r"QPProblem\.g"),
        ("g", np.array([0.0, np.inf, 0.0, 0.0]), r"QPProblem\.g"),
        ("A_eq", np.ones((1, 5)), r"QPProblem\.A_eq"),
        ("b_eq", np.zeros(2), r"QPProblem\.b_eq"),
        ("b_eq", np.array([np.nan]), r"QPProblem\.b_eq"),
        ("A_in", np.ones((2, 3)), r"QPProblem\.A_in"),
        ("A_in", np.full((2, 4), np.nan), r"QPProblem\.A_in"),
        ("l", np.zeros(3), r"QPProblem\.l"),
        ("l", np.array([np.inf, 0.0]), r"QPProblem\.l"),
        ("u", np.array([np.nan, 0.0]), r"QPProblem\.u"),
        ("l", np.array([2.0, 0.0]), r"QPProblem\.l/u"),
    ],
)
def test_bad_input_raises_value_error(field, value, match):
    kw = _valid()
    kw[field] = value
    with pytest.raises(ValueError, match=match):
        QPProblem(**kw)


def test_make_solver():
    assert DEFAULT_SOLVER in SOLVER_NAMES
    for name in SOLVER_NAMES:
        assert make_solver(name).name == name
    with pytest.raises(ValueError, match="daqp.*osqp.*proxsuite"):
        make_solver("gurobi")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        make_solver("daqp").solve("not a problem")  # type: ignore[arg-type]


def test_result_is_frozen(seq_problems):
    r = make_solver("daqp").solve(seq_problems[0])
    with pytest.raises(AttributeError):
        r.found = False  # type: ignore[misc]
