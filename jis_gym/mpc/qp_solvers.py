"""The dense QP backends behind :class:`~jis_gym.mpc.qp.QPSolver`: daqp, OSQP, proxsuite.

Each solves a :class:`~jis_gym.mpc.qp.QPProblem` and keeps its warm-start state between
calls; the interface, the status and timing conventions and
:func:`~jis_gym.mpc.qp.make_solver`, which builds a backend by name, are in
:mod:`jis_gym.mpc.qp`. daqp and OSQP share the least-distance transform
(:func:`_cholesky_lower`, :func:`_clip_big`).

Backends
--------
* :class:`DaqpSolver`  - dual active-set (daqp).  Default ``form="ldp"``: the
  Cholesky factor ``H = R^T R`` and ``M = A R^{-1}`` are computed with LAPACK /
  BLAS (numpy/scipy) and daqp is handed the least-distance problem
  ``min 1/2 |v|^2  s.t.  bl + M R^{-T} g <= M v <= bu + M R^{-T} g``
  (identity Hessian).  ``form="qp"`` hands H to daqp, whose own (unblocked C)
  Cholesky / ``A R^{-1}`` costs ~10 ms at this size.  The active set is warm
  started by re-using daqp's internal working set (``Model.update`` without a
  ``sense`` argument).  daqp's automatic equality reduction
  (``eq_reduction=0``) roughly doubles the time at this size, so it is turned
  off (``eq_reduction=-1``).
* :class:`OsqpSolver` - ADMM (osqp 1.x); eps_abs = eps_rel = 1e-5, polishing.
  Default ``form="ldp"``: the same least-distance problem as daqp's (P = the constant
  identity, ``update(Ax=..., l=..., u=...)`` tick to tick; the KKT matrix is sparse).
  ``form="qp"``: dense CSC patterns of H and A, ``update(Px=..., Ax=...)``.
* :class:`ProxsuiteSolver` - proximal augmented Lagrangian (proxsuite dense).

Benchmark (``benchmarks/bench_qp.py --ticks 300``; synthetic slowly varying QPs
with the real structure, ~12 active inequalities; solvers interleaved tick by
tick; Intel Xeon Processor (virtual), 2 cores, OpenBLAS, machine shared with
other jobs (load average ~3); time = whole ``solve()`` call incl. data
preparation; max|dx| vs. a proxsuite eps=1e-11 reference):

    solver     median ms  p95 ms  max ms  mean iter  max|dx|  failures
    daqp         3.40      3.99    4.99      1.9     4.0e-10      0
    proxsuite    4.29      5.29    9.79      6.3     3.7e-06      0
    osqp        50.6      70.5   136.2     101.1     8.9e-04      0   (form="qp")

(osqp ``form="ldp"`` on these QPs, load ~4.5: 47 / 85 ms, max|dx| 2.9e-10; with 282
dense rows its m x m Schur complement dominates. On the controller's QPs, whose contact
rows are eliminated first (:meth:`CondensedQP.build_reduced`: 140-182 variables, 22-60
rows), it takes ~3 ms against ~12 ms for ``form="qp"``.)

On a quieter machine (load ~1): daqp 2.35 / 3.56 ms (median / p95), proxsuite
3.09 / 4.20 ms, osqp 52 / 79 ms.  Cold (``--cold``): daqp 2.9 ms / 12.8 iter,
proxsuite 8.9 ms.  daqp (``form="ldp"``, warm started, 1 BLAS thread) is the
fastest and exact up to rounding (active-set method), so it is the default
(:data:`~jis_gym.mpc.qp.DEFAULT_SOLVER`).  Measured on the same data: daqp ``form="qp"`` ~10-11
ms (daqp's own unblocked Cholesky / ``A R^{-1}``); daqp LDP with
``eq_reduction=0`` (auto) ~5 ms cold vs ~2.7 ms with it off; a multi-threaded
OpenBLAS gave 100-300 ms outliers under load (see :func:`blas_threads`).
osqp's accuracy relies on polishing (max|dx| 8.9e-4 is a tick where polishing
failed; eps 1e-5 without polishing gives ~3e-3).
"""

from __future__ import annotations

import copy
import time
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from jis_gym.mpc.qp import QPProblem, QPSolver, QPStatus, blas_threads

__all__ = ["SOLVERS", "DaqpSolver", "OsqpSolver", "ProxsuiteSolver"]

_BIG = 1e30  # finite stand-in for infinite bounds (daqp / osqp use 1e30 internally)


def _cholesky_lower(H: np.ndarray) -> tuple[np.ndarray, int]:
    """``(L, info)`` with ``H = L L^T`` (LAPACK dpotrf; ``info != 0``: not positive definite).

    dpotrf reads the Fortran view ``H^T`` (no transposing copy; H is symmetric). The lower
    variant: OpenBLAS's is ~30 % faster than the upper one at n = 170 (90 vs 127 us,
    1 thread). L's strict upper triangle is left as it is (clean=0): only triangular
    routines read L.
    """
    return sla.lapack.dpotrf(H.T, lower=1, clean=0, overwrite_a=0)


def _clip_big(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``clip(x, -_BIG, _BIG)`` into ``out`` with the bare ufuncs (np.clip's wrapper costs
    5-20 us per call at these sizes)."""
    np.maximum(x, -_BIG, out=out)
    return np.minimum(out, _BIG, out=out)


# --------------------------------------------------------------------------------------
# daqp
# --------------------------------------------------------------------------------------

_DAQP_STATUS = {
    2: QPStatus.SOLVED,  # soft optimal (no soft constraints are used here)
    1: QPStatus.SOLVED,
    -1: QPStatus.INFEASIBLE,
    -2: QPStatus.NUMERICAL_ERROR,  # cycling
    -3: QPStatus.UNBOUNDED,
    -4: QPStatus.MAX_ITER,
    -5: QPStatus.NUMERICAL_ERROR,  # non-convex
    -6: QPStatus.INFEASIBLE,  # overdetermined (contradictory) equality set
    -7: QPStatus.TIME_LIMIT,
}


class DaqpSolver(QPSolver):
    """daqp dual active-set solver (see module docstring for the LDP transform).

    Settings: ``form`` ("ldp" | "qp"), ``warm_start`` (bool), ``blas_threads``
    (OpenBLAS threads used for the Cholesky / triangular solves, default 1, None
    = leave unchanged; see :func:`blas_threads`), ``spare_rows`` (see below), and any
    daqp setting (``primal_tol``, ``dual_tol``, ``iter_limit``, ``eq_reduction``,
    ``time_limit``, ...).  Defaults: ``eq_reduction=-1``, ``iter_limit=2000``.

    Spare rows: daqp's dimensions are fixed at its setup, and a cold setup (~100 us at
    the controller's size, and a cold active set) would follow every change of the
    number of inequality rows, which the controller's joint-limit rows (16) change most
    ticks. The model is therefore set up with ``spare_rows`` more inequality rows than
    the problem has, zero rows with infinite bounds that never become active; a later
    problem with the same ``n`` and equality rows and at most that many inequality rows
    fills them in and keeps the working set. The triangular solve of the LDP transform
    skips them.
    """

    name = "daqp"

    def __init__(
        self,
        form: Literal["ldp", "qp"] = "ldp",
        warm_start: bool = True,
        blas_threads: int | None = 1,
        spare_rows: int = 16,
        **settings,
    ):
        super().__init__()
        import daqp  # fail early if missing

        self._daqp = daqp

        if form not in ("ldp", "qp"):
            raise ValueError(f"DaqpSolver: form must be 'ldp' or 'qp', got {form!r}")
        if blas_threads is not None and int(blas_threads) < 1:
            raise ValueError(f"DaqpSolver: blas_threads must be >= 1 or None, got {blas_threads}")
        self.form = form
        self.warm_start = bool(warm_start)
        self.blas_threads = None if blas_threads is None else int(blas_threads)
        if int(spare_rows) < 0:
            raise ValueError(f"DaqpSolver: spare_rows must be >= 0, got {spare_rows}")
        self.spare_rows = int(spare_rows)
        self.settings: dict[str, Any] = {"eq_reduction": -1, "iter_limit": 2000}
        self.settings.update(settings)
        self._model = None
        self._eye: np.ndarray | None = None
        self._A = self._bu = self._bl = self._sense = None
        self._factored: tuple[np.ndarray | None, np.ndarray | None] = (None, None)

    def _reset(self) -> None:
        self._model = None

    def __deepcopy__(self, memo: dict) -> DaqpSolver:
        """A copy whose first solve sets daqp up cold (daqp's model, a C object, cannot be
        copied; its working set is only a warm start, so the copy solves the same QPs)."""
        clone = object.__new__(type(self))
        memo[id(self)] = clone
        for key, value in self.__dict__.items():
            if key == "_daqp":
                clone._daqp = value  # the module
            elif key == "_model":
                clone._model = None
            else:
                setattr(clone, key, copy.deepcopy(value, memo))
        clone._structure = None  # a setup (work arrays) at the first solve
        return clone

    def _keeps_state(self, structure: tuple[int, int, int]) -> bool:
        """The same ``n`` and equality rows, and inequality rows that fit the model's."""
        last = self._structure
        return (
            last is not None and structure[:2] == last[:2]
            and self._A is not None and structure[1] + structure[2] <= self._A.shape[0]
        )  # fmt: skip

    def _alloc(self, p: QPProblem) -> None:
        """Work arrays for the rows of ``p`` and :attr:`spare_rows` zero rows."""
        n, me, mi = p.structure
        m = me + mi + self.spare_rows
        self._A = np.zeros((m, n))
        self._bu = np.full(m, _BIG)
        self._bl = np.full(m, -_BIG)
        self._sense = np.zeros(m, dtype=np.int32)
        self._sense[:me] = 5  # equality
        if self._eye is None or self._eye.shape[0] != n:
            self._eye = np.eye(n)

    def _solve(self, p: QPProblem):
        with blas_threads(self.blas_threads):
            return self._solve_impl(p)

    def _factor(self, H: np.ndarray) -> np.ndarray | None:
        """The Cholesky factor ``L`` of ``H`` (None if it is not positive definite).

        A read-only ``H`` that is the very array of the previous call is not factorised
        again: the controller's re-solves (an omitted joint-limit row violated) keep the
        Hessian, and its builder hands it over read-only.
        """
        if H is self._factored[0] and not H.flags.writeable:
            return self._factored[1]
        L, info = _cholesky_lower(H)
        if info != 0:
            self._factored = (None, None)
            return None
        self._factored = (None if H.flags.writeable else H, L)
        return L

    def _solve_impl(self, p: QPProblem):
        ts = time.perf_counter()
        n, me, mi = p.structure
        m = me + mi
        if self._structure is None:  # a setup: work arrays for this problem's rows
            self._alloc(p)
        A, bu, bl = self._A, self._bu, self._bl
        A[:me] = p.A_eq
        A[me:m] = p.A_in
        bu[:me] = p.b_eq
        bl[:me] = p.b_eq
        bu[me:m] = p.u  # (infinite bounds: clipped to ±_BIG below)
        bl[me:m] = p.l
        # The spare rows: zero, unbounded (those of a larger previous problem cleared).
        A[m:] = 0.0
        bu[m:] = _BIG
        bl[m:] = -_BIG
        rows, bu_rows, bl_rows = A[:m], bu[:m], bl[:m]

        if self.form == "ldp":
            L = self._factor(p.H)  # H = L L^T, R = L^T
            if L is None:
                return QPStatus.NUMERICAL_ERROR, None, 0, 0.0, "Cholesky of H failed"
            # M^T = R^{-T} A^T = L^{-1} A^T (in place on the Fortran view of the problem's
            # rows)  ->  M = A R^{-1}; the spare rows stay zero.
            Mt = sla.blas.dtrsm(1.0, L, rows.T, side=0, lower=1, trans_a=0, overwrite_b=1)
            if not np.may_share_memory(Mt, rows):  # (not in place after all: copied back)
                rows[:] = Mt.T
            v = sla.blas.dtrsv(L, p.g, lower=1, trans=0)  # R^{-T} g
            Mv = rows @ v
            bu_rows += Mv
            bl_rows += Mv
            Hq, fq, Aq = self._eye, np.zeros(n), A
        else:
            Hq, fq, Aq = p.H, p.g, A
        _clip_big(bu_rows, bu_rows)
        _clip_big(bl_rows, bl_rows)

        if self._model is None or self._structure is None or not self.warm_start:
            model = self._daqp.Model()
            model.settings = self.settings
            flag, _ = model.setup(Hq, fq, Aq, bu, bl, self._sense)
            if flag < 0:
                self._model = None
                return (
                    _DAQP_STATUS.get(flag, QPStatus.NUMERICAL_ERROR),
                    None,
                    0,
                    0.0,
                    (f"daqp setup exitflag {flag}"),
                )
            self._model = model
        else:
            # No `sense`: daqp re-uses the working set of the previous solve (warm start).
            if self.form == "ldp":
                flag = self._model.update(A=Aq, bupper=bu, blower=bl)
            else:
                flag = self._model.update(H=Hq, f=fq, A=Aq, bupper=bu, blower=bl)
            if flag is not None and flag < 0:
                return QPStatus.NUMERICAL_ERROR, None, 0, 0.0, f"daqp update exitflag {flag}"
        setup_t = time.perf_counter() - ts

        xs, _fval, exitflag, info = self._model.solve()
        status = _DAQP_STATUS.get(int(exitflag), QPStatus.NUMERICAL_ERROR)
        if not status.is_success:
            return status, None, info.get("iterations", 0), setup_t, f"daqp exitflag {exitflag}"
        xs = np.asarray(xs, dtype=np.float64)
        if self.form == "ldp":
            x = sla.blas.dtrsv(L, xs - v, lower=1, trans=1)  # x = R^{-1}(u - v)
        else:
            x = xs.copy()
        return status, x, info.get("iterations", 0), setup_t, ""


# --------------------------------------------------------------------------------------
# OSQP
# --------------------------------------------------------------------------------------

_OSQP_STATUS = {
    1: QPStatus.SOLVED,
    2: QPStatus.SOLVED_INACCURATE,
    3: QPStatus.INFEASIBLE,
    4: QPStatus.INFEASIBLE,
    5: QPStatus.UNBOUNDED,
    6: QPStatus.UNBOUNDED,
    7: QPStatus.MAX_ITER,
    8: QPStatus.TIME_LIMIT,
    9: QPStatus.NUMERICAL_ERROR,
    10: QPStatus.NUMERICAL_ERROR,
    11: QPStatus.NUMERICAL_ERROR,
}


class OsqpSolver(QPSolver):
    """OSQP 1.x, in least-distance form (default) or on the dense QP.

    ``form="ldp"`` (default): as :class:`DaqpSolver`, ``H = R^T R`` (LAPACK) and OSQP
    solves ``min 1/2 |v|^2  s.t.  l + M v_g <= M v <= u + M v_g`` with ``M = A R^{-1}``,
    ``v_g = R^{-T} g`` and ``x = R^{-1}(v - v_g)`` - the same QP.  P is the constant
    identity, so the KKT matrix OSQP factorises each tick is sparse (its Schur complement
    is ``m x m``, m the number of rows), and ADMM on an identity Hessian converges in a few
    tens of iterations.  ``form="qp"``: dense CSC patterns of H (upper triangle) and
    ``A = [A_eq; A_in]``, ``update(Px, Ax)`` tick to tick (a dense ``n + m`` KKT to
    refactorise each tick).

    Defaults: eps_abs = eps_rel = 1e-5, polishing on, warm_starting on,
    max_iter 10000.  Any osqp setting can be passed (osqp 1.x names, e.g.
    ``polishing``, ``warm_starting``).  Tick to tick ``update(...)`` is used; on a
    structure change a new setup is made and warm started with the previous primal
    solution (and the inequality part of y).  ``blas_threads``: as in
    :class:`DaqpSolver` (the LDP transform only).
    """

    name = "osqp"

    def __init__(
        self, form: Literal["ldp", "qp"] = "ldp", blas_threads: int | None = 1, **settings
    ):
        super().__init__()
        import osqp  # noqa: F401

        if form not in ("ldp", "qp"):
            raise ValueError(f"OsqpSolver: form must be 'ldp' or 'qp', got {form!r}")
        self.form = form
        self.blas_threads = None if blas_threads is None else int(blas_threads)
        self.settings: dict[str, Any] = {
            "eps_abs": 1e-5,
            "eps_rel": 1e-5,
            "polishing": True,
            "warm_starting": True,
            "max_iter": 10000,
            "verbose": False,
        }
        for old, new in (("polish", "polishing"), ("warm_start", "warm_starting")):
            if old in settings:  # osqp < 1.0 names
                settings[new] = settings.pop(old)
        self.settings.update(settings)
        self._model = None
        self._pat: tuple[int, int] | None = None
        self._triu = None
        self._x_prev: np.ndarray | None = None
        self._y_in_prev: np.ndarray | None = None

    def _reset(self) -> None:
        self._model = None  # keep _x_prev: harmless cold-start hint for the next setup

    def _patterns(self, n: int, m: int):
        if self._pat != (n, m):
            # P upper triangle, column-major: column j holds rows 0..j
            cols, rows = np.tril_indices(n)  # (i, j<=i) row-major == (row j, col i) col-major
            self._triu = (rows, cols)
            self._P_indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))]).astype(np.int64)
            self._P_indices = rows.astype(np.int64)
            self._A_indptr = (np.arange(n + 1) * m).astype(np.int64)
            self._A_indices = np.tile(np.arange(m), n).astype(np.int64)
            self._pat = (n, m)

    def _solve(self, p: QPProblem):
        with blas_threads(self.blas_threads if self.form == "ldp" else None):
            return self._solve_impl(p)

    def _solve_impl(self, p: QPProblem):
        import osqp

        ts = time.perf_counter()
        n, me, mi = p.structure
        m = me + mi
        self._patterns(n, m)
        A = np.vstack([p.A_eq, p.A_in])
        lo = np.concatenate([p.b_eq, np.maximum(p.l, -_BIG)])
        up = np.concatenate([p.b_eq, np.minimum(p.u, _BIG)])
        if self.form == "ldp":
            # H = R^T R, R = L^T; M^T = L^{-1} A^T (in place on the Fortran view A.T).
            L, info = _cholesky_lower(p.H)
            if info != 0:
                return QPStatus.NUMERICAL_ERROR, None, 0, 0.0, f"Cholesky of H failed ({info})"
            A = sla.blas.dtrsm(1.0, L, A.T, side=0, lower=1, trans_a=0, overwrite_b=1).T
            vg = sla.blas.dtrsv(L, p.g, lower=1, trans=0)  # R^{-T} g
            Mv = A @ vg
            lo += Mv
            up += Mv
            _clip_big(lo, lo)
            _clip_big(up, up)
            q = np.zeros(n)
        else:
            q = p.g
        Ax = A.ravel(order="F")
        if self._model is None or self._structure is None:
            if self.form == "ldp":
                P = sp.identity(n, format="csc")
            else:
                Px = p.H[self._triu]
                P = sp.csc_matrix((Px, self._P_indices, self._P_indptr), shape=(n, n))
            Am = sp.csc_matrix((Ax, self._A_indices, self._A_indptr), shape=(m, n))
            model = osqp.OSQP()
            model.setup(P, q.copy(), Am, lo, up, **self.settings)
            if self._x_prev is not None and self._x_prev.shape[0] == n:
                y0 = np.zeros(m)
                if self._y_in_prev is not None and self._y_in_prev.shape[0] == mi:
                    y0[me:] = self._y_in_prev
                x0 = self._x_prev if self.form == "qp" else np.tril(L).T @ self._x_prev + vg
                model.warm_start(x=x0, y=y0)
            self._model = model
        elif self.form == "ldp":
            self._model.update(l=lo, u=up, Ax=Ax)
        else:
            self._model.update(q=p.g, l=lo, u=up, Px=p.H[self._triu], Ax=Ax)
        setup_t = time.perf_counter() - ts
        res = self._model.solve(raise_error=False)
        status = _OSQP_STATUS.get(int(res.info.status_val), QPStatus.NUMERICAL_ERROR)
        if not status.is_success:
            return status, None, res.info.iter, setup_t, f"osqp status {res.info.status}"
        x = np.array(res.x, dtype=np.float64)
        if self.form == "ldp":
            x = sla.blas.dtrsv(L, x - vg, lower=1, trans=1)  # x = R^{-1}(v - v_g)
        self._x_prev = x.copy()
        self._y_in_prev = np.array(res.y[me:], dtype=np.float64)
        return status, x, res.info.iter, setup_t, ""


# --------------------------------------------------------------------------------------
# proxsuite
# --------------------------------------------------------------------------------------


class ProxsuiteSolver(QPSolver):
    """proxsuite ProxQP, dense backend.

    Defaults: eps_abs = 1e-7, eps_rel = 0.  The first solve after a setup uses
    the equality-constrained initial guess (or the previous x/z when the
    structure just changed); only *after* a successful first solve is
    WARM_START_WITH_PREVIOUS_RESULT enabled (setting it earlier segfaults
    proxsuite 0.8.0).
    """

    name = "proxsuite"

    def __init__(self, **settings):
        super().__init__()
        import proxsuite  # noqa: F401

        self.settings: dict[str, Any] = {"eps_abs": 1e-7, "eps_rel": 0.0, "max_iter": 10000}
        self.settings.update(settings)
        self._qp = None
        self._x_prev: np.ndarray | None = None
        self._z_prev: np.ndarray | None = None

    def _reset(self) -> None:
        self._qp = None

    def _solve(self, p: QPProblem):
        import proxsuite

        px = proxsuite.proxqp
        ts = time.perf_counter()
        n, me, mi = p.structure
        lo = np.maximum(p.l, -_BIG)
        up = np.minimum(p.u, _BIG)
        first = self._qp is None or self._structure is None
        if first:
            qp = px.dense.QP(n, me, mi)
            for k, v in self.settings.items():
                setattr(qp.settings, k, v)
            qp.settings.initial_guess = px.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.init(p.H, p.g, p.A_eq, p.b_eq, p.A_in, lo, up)
            self._qp = qp
        else:
            qp = self._qp
            qp.update(p.H, p.g, p.A_eq, p.b_eq, p.A_in, lo, up)
        setup_t = time.perf_counter() - ts
        if (
            first
            and self._x_prev is not None
            and self._x_prev.shape[0] == n
            and self._z_prev is not None
            and self._z_prev.shape[0] == mi
        ):
            qp.settings.initial_guess = px.InitialGuess.WARM_START
            qp.solve(self._x_prev, np.zeros(me), self._z_prev)
        else:
            qp.solve()
        info = qp.results.info
        st = info.status
        out = px.QPSolverOutput
        if st == out.PROXQP_SOLVED:
            status = QPStatus.SOLVED
        elif st == out.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE:
            status = QPStatus.INFEASIBLE
        elif st == out.PROXQP_PRIMAL_INFEASIBLE:
            status = QPStatus.INFEASIBLE
        elif st == out.PROXQP_DUAL_INFEASIBLE:
            status = QPStatus.UNBOUNDED
        elif st == out.PROXQP_MAX_ITER_REACHED:
            status = QPStatus.MAX_ITER
        else:
            status = QPStatus.NUMERICAL_ERROR
        if not status.is_success:
            return status, None, info.iter, setup_t, f"proxsuite status {st}"
        x = np.array(qp.results.x, dtype=np.float64)
        self._x_prev = x.copy()
        self._z_prev = np.array(qp.results.z, dtype=np.float64)
        # safe only now that a first solve has completed (proxsuite 0.8.0 pitfall)
        qp.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return status, x, info.iter, setup_t, ""


# --------------------------------------------------------------------------------------
# by name (:func:`jis_gym.mpc.qp.make_solver`)
# --------------------------------------------------------------------------------------

SOLVERS: dict[str, type[QPSolver]] = {
    "daqp": DaqpSolver,
    "osqp": OsqpSolver,
    "proxsuite": ProxsuiteSolver,
}
