"""Centroidal feasibility region of Section VI-A (Proposition 1), checked with real QP solvers.

The QP of the paper's analysis keeps only the stability constraint (15) and the ZMP
constraint (12), with the CoM accelerations ``Ẍ_c`` (C,) as variables and no angular
momentum term. Its rows are built here from the paper's formulas, with ``Ψ`` obtained by
integrating the double integrator (7) impulse by impulse, independently of
:mod:`jis_gym.mpc.prediction`; the library only supplies ``f = maps.f(x, ẋ)`` and
``F = maps.region(...)``, whose prediction (feasible iff ``f ∈ F``) the solvers must confirm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_triangular

from jis_gym.mpc.prediction import FeasibilityMaps
from jis_gym.mpc.qp import QPProblem, QPStatus
from jis_gym.mpc.qp_solvers import DaqpSolver, OsqpSolver

C = 10
DT = 0.1
ETA = math.sqrt(9.81 / 0.77)
N_STATES = 240  # random centroidal states (the brief asks for at least 200)
MARGIN = 1e-6  # relative to the region width: states closer to the boundary are not judged
#: OSQP (ADMM) needs tight tolerances to decide feasibility near the boundary: with its
#: defaults (eps 1e-5, eps_prim_inf 1e-4) it reports some states 1 % of the width inside F
#: as infeasible; with these it is right down to ~1e-4 of the width (daqp: ~1e-7).
OSQP_TIGHT = {"eps_abs": 1e-7, "eps_rel": 1e-7, "eps_prim_inf": 1e-9, "max_iter": 100_000}
SOLVERS = {"daqp": lambda: DaqpSolver(), "osqp": lambda: OsqpSolver(**OSQP_TIGHT)}


# ---------------------------------------------------------------- independent construction
def _integrate(acc: np.ndarray, x0: float = 0.0, v0: float = 0.0):
    """Eq. (7) sample by sample: positions and velocities at samples 0..C for ``acc`` (C,)."""
    x, v = [x0], [v0]
    for a in acc:
        x.append(x[-1] + DT * v[-1] + 0.5 * DT**2 * a)
        v.append(v[-1] + DT * a)
    return np.array(x), np.array(v)


def _independent_matrices() -> tuple[np.ndarray, np.ndarray]:
    """``M`` (eq. 11) and ``Φ_u`` (eq. 15) from unit-impulse responses of eq. (7)."""
    M = -np.eye(C) / ETA**2
    Phi_u = np.zeros(C)
    for i in range(C):
        x, v = _integrate(np.eye(C)[i])
        M[:, i] += x[:C]  # CoM at samples 0..C−1 (x_z^i uses x_c^i and ẍ_c^i)
        Phi_u[i] = x[C] + v[C] / ETA  # x_u^{k+C} = x_c^{k+C} + ẋ_c^{k+C} / η
    return M, Phi_u


M_IND, PHI_IND = _independent_matrices()
PHI_MINV_IND = np.linalg.solve(M_IND.T, PHI_IND)  # Φ_u M^{-1}


def _mu(x: float, xd: float) -> np.ndarray:
    return x + DT * np.arange(C) * xd  # μ_i = x + i δ ẋ


def _phi(x: float, xd: float) -> float:
    return x + (1.0 / ETA + C * DT) * xd  # φ = x + (1/η + Cδ) ẋ


def _f_independent(x: float, xd: float) -> float:
    return _phi(x, xd) - PHI_MINV_IND @ _mu(x, xd)


def _analysis_qp(x, xd, zmin, zmax, tail) -> QPProblem:
    """Stability (15) and ZMP (12) only, variables Ẍ_c, regulariser H = I."""
    mu = _mu(x, xd)
    return QPProblem(
        H=np.eye(C), g=np.zeros(C),
        A_eq=PHI_IND[None, :], b_eq=np.array([tail - _phi(x, xd)]),
        A_in=M_IND, l=zmin - mu, u=zmax - mu,
    )  # fmt: skip


# ---------------------------------------------------------------- random data
def _moving_box(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Moving-box-like bounds: footprints joined by linear double-support transitions."""
    width = rng.uniform(0.05, 0.25)
    step = rng.uniform(-0.3, 0.3)
    centre = np.empty(C)
    c, k = rng.uniform(-0.5, 0.5), 0
    while k < C:
        single = rng.integers(2, 8)
        centre[k : k + single] = c
        k += single
        double = rng.integers(1, 4)
        for d in range(1, double + 1):
            if k < C:
                centre[k] = c + step * d / (double + 1)
                k += 1
        c += step
    return centre - width / 2, centre + width / 2


def _random_box(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random-walk centres and random widths, X_min < X_max everywhere."""
    centre = rng.uniform(-0.5, 0.5) + np.cumsum(rng.normal(0.0, 0.05, C))
    width = rng.uniform(0.005, 0.3, C)
    return centre - width / 2, centre + width / 2


def _cases(seed: int, n: int, offsets=None):
    """(x, ẋ, X_min, X_max, x̃_u, s): the tail is set so that f sits at normalised offset s."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        zmin, zmax = (_moving_box if k % 2 else _random_box)(rng)
        x, xd = rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0)
        s = rng.uniform(-2.5, 2.5) if offsets is None else offsets[k % len(offsets)]
        # F = [t − Φ_u M^{-1} X_min, t − Φ_u M^{-1} X_max]: centre t − ½ Φ_u M^{-1}(X_min + X_max).
        half = -0.5 * PHI_MINV_IND @ (zmax - zmin)
        tail = _f_independent(x, xd) - s * half + 0.5 * PHI_MINV_IND @ (zmin + zmax)
        out.append((x, xd, zmin, zmax, tail, s))
    return out


@pytest.fixture(scope="module")
def maps() -> FeasibilityMaps:
    return FeasibilityMaps.build(C, DT, ETA)


# ---------------------------------------------------------------- matrices
def test_matrices_match_independent_construction(maps):
    np.testing.assert_allclose(maps.M, M_IND, rtol=0, atol=1e-14)
    np.testing.assert_allclose(maps.Phi_u, PHI_IND, rtol=0, atol=1e-14)
    np.testing.assert_allclose(maps.Phi_u_Minv, PHI_MINV_IND, rtol=1e-12, atol=0)


def test_f_matches_its_definition(maps):
    rng = np.random.default_rng(1)
    for x, xd in rng.uniform(-1.0, 1.0, (50, 2)):
        assert maps.f(x, xd) == pytest.approx(_f_independent(x, xd), rel=1e-12, abs=1e-12)
    # Broadcasting over (axis, sample) arrays, as the controller uses it.
    x, xd = rng.normal(size=(2, C)), rng.normal(size=(2, C))
    want = np.vectorize(_f_independent)(x, xd)
    np.testing.assert_allclose(maps.f(x, xd), want, rtol=1e-12, atol=1e-12)


def test_minus_M_is_a_nonsingular_M_matrix(maps):
    M = maps.M
    assert np.all(np.triu(M, 1) == 0.0), "M is lower triangular"
    assert np.all(np.diag(M) < 0.0), "strictly negative diagonal"
    strictly_lower = M[np.tril_indices(C, -1)]
    assert np.all(strictly_lower > 0.0), "positive off-diagonal terms"
    minus_inv = -solve_triangular(M, np.eye(C), lower=True)
    assert np.all(minus_inv >= 0.0), "−M⁻¹ ≥ 0 elementwise"
    assert np.all(minus_inv[np.tril_indices(C)] > 0.0)
    np.testing.assert_allclose(M @ -minus_inv, np.eye(C), atol=1e-12)


def test_phi_u_positive_and_phi_u_minv_nonpositive(maps):
    assert np.all(maps.Phi_u > 0.0)
    assert np.all(maps.Phi_u_Minv < 0.0)


def test_region_bounds_ordered(maps):
    rng = np.random.default_rng(2)
    for k in range(200):
        zmin, zmax = (_moving_box if k % 2 else _random_box)(rng)
        if k % 5 == 0:  # equal bounds on some samples, strictly ordered on one at least
            eq = rng.random(C) < 0.5
            eq[rng.integers(C)] = False
            zmax = np.where(eq, zmin, zmax)
        tail = rng.uniform(-1.0, 1.0)
        lo, hi = maps.region(tail, zmin, zmax)
        assert lo < hi
        assert lo == pytest.approx(tail - PHI_MINV_IND @ zmin, rel=1e-12, abs=1e-12)
        assert hi == pytest.approx(tail - PHI_MINV_IND @ zmax, rel=1e-12, abs=1e-12)


def test_centre_lies_midway(maps):
    rng = np.random.default_rng(3)
    for k in range(50):
        zmin, zmax = (_moving_box if k % 2 else _random_box)(rng)
        tail = rng.uniform(-1.0, 1.0)
        lo, hi = maps.region(tail, zmin, zmax)
        centre = maps.centre(tail, zmin, zmax)
        assert centre == pytest.approx(0.5 * (lo + hi), rel=1e-12, abs=1e-12)
        assert centre - lo == pytest.approx(hi - centre, rel=1e-9)
        assert centre == pytest.approx(
            tail - 0.5 * PHI_MINV_IND @ (zmin + zmax), rel=1e-12, abs=1e-12
        )
    # Batched shapes as in the controller: tails (2, C), windows (2, C, C).
    tails = rng.normal(size=(2, C))
    zmin = rng.normal(size=(2, C, C))
    zmax = zmin + rng.uniform(0.01, 0.2, (2, C, C))
    got = maps.centre(tails, zmin, zmax)
    assert got.shape == (2, C)
    for a in range(2):
        for j in range(C):
            want = maps.centre(tails[a, j], zmin[a, j], zmax[a, j])
            assert got[a, j] == pytest.approx(want, rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------- Proposition 1
def _classify(maps, x, xd, zmin, zmax, tail):
    """+1 inside F by more than MARGIN·width, −1 outside by more, 0 undecided."""
    f = float(maps.f(x, xd))
    lo, hi = maps.region(tail, zmin, zmax)
    width = hi - lo
    depth = min(f - lo, hi - f) / width
    return (1 if depth > MARGIN else -1 if depth < -MARGIN else 0), depth


@pytest.mark.parametrize("solver_name", SOLVERS)
def test_proposition_1_random_states(maps, solver_name):
    solver = SOLVERS[solver_name]()
    counts = {1: 0, -1: 0, 0: 0}
    for x, xd, zmin, zmax, tail, s in _cases(10, N_STATES):
        label, depth = _classify(maps, x, xd, zmin, zmax, tail)
        # f is placed at normalised offset s by the (independent) sampling: F agrees.
        assert depth == pytest.approx(0.5 * (1.0 - abs(s)), abs=1e-9), (s, depth)
        counts[label] += 1
        if label == 0:
            continue
        problem = _analysis_qp(x, xd, zmin, zmax, tail)
        solver.reset()
        res = solver.solve(problem)
        if label > 0:
            assert res.found, (res.status, s, depth)
            assert res.primal_residual < 1e-6
            assert problem.primal_residual(res.x) < 1e-6
        else:
            assert not res.found, (res.status, s, depth, res.primal_residual)
    assert counts[1] >= 50 and counts[-1] >= 50 and counts[0] == 0, counts


@pytest.mark.parametrize(
    ("solver_name", "depth"), [("daqp", 2 * MARGIN), ("daqp", 1e-4), ("osqp", 1e-3)]
)
def test_proposition_1_close_to_the_boundary(maps, solver_name, depth):
    """States ``depth`` (fraction of the region width) inside / outside either bound."""
    offsets = [1 - 2 * depth, -(1 - 2 * depth), 1 + 2 * depth, -(1 + 2 * depth)]
    solver = SOLVERS[solver_name]()
    for x, xd, zmin, zmax, tail, s in _cases(11, 40, offsets):
        label, got = _classify(maps, x, xd, zmin, zmax, tail)
        assert label == (1 if abs(s) < 1 else -1), (s, got)
        solver.reset()
        res = solver.solve(_analysis_qp(x, xd, zmin, zmax, tail))
        assert res.found == (label > 0), (res.status, s, got)
        if label < 0:
            assert res.status is QPStatus.INFEASIBLE


def test_daqp_reports_infeasible_status(maps):
    solver = DaqpSolver()
    for x, xd, zmin, zmax, tail, _s in _cases(12, 20, [1.5, -1.5, 3.0, -3.0]):
        assert _classify(maps, x, xd, zmin, zmax, tail)[0] == -1
        res = solver.solve(_analysis_qp(x, xd, zmin, zmax, tail))
        assert res.status is QPStatus.INFEASIBLE


def test_sufficiency_construction_23(maps):
    """Inside F, Ẍ* = a Ẍ^min + (1 − a) Ẍ^max (21, 23) satisfies (15) and (12)."""
    n_checked = 0
    for x, xd, zmin, zmax, tail, _s in _cases(13, 100, [0.0, 0.5, -0.5, 0.99, -0.99, 1.0, -1.0]):
        f = float(maps.f(x, xd))
        lo, hi = maps.region(tail, zmin, zmax)
        assert lo - 1e-9 * (hi - lo) <= f <= hi + 1e-9 * (hi - lo)
        a = float(np.clip((hi - f) / (hi - lo), 0.0, 1.0))  # f = a f^min + (1 − a) f^max
        mu = _mu(x, xd)
        acc_min = np.linalg.solve(M_IND, zmin - mu)
        acc_max = np.linalg.solve(M_IND, zmax - mu)
        acc = a * acc_min + (1 - a) * acc_max
        zmp = M_IND @ acc + mu
        tol = 1e-9
        assert np.all(zmp >= zmin - tol) and np.all(zmp <= zmax + tol)
        # ... and the ZMP of the explicit integration agrees with X_z = M Ẍ + μ.
        xs, vs = _integrate(acc, x, xd)
        np.testing.assert_allclose(xs[:C] - acc / ETA**2, zmp, atol=1e-12)
        assert xs[C] + vs[C] / ETA == pytest.approx(tail, abs=1e-9)
        n_checked += 1
    assert n_checked == 100
