"""Dense QP solver interface for the JIS-MPC controller.

Each 10-ms control tick the MPC solves one dense condensed QP

    minimise   1/2 w^T H w + g^T w
    subject to A_eq w = b_eq,    l <= A_in w <= u

with n = 260 variables, 62-122 equality rows (single/double support) and
~220 two-sided inequality rows (200 joint-limit rows, 20 ZMP rows); the controller
hands the backends the smaller equivalent QP of ``CondensedQP.build_reduced``.  The data
change slowly from tick to tick, so every backend keeps warm-start state
between calls; when the problem *structure* (n, number of equality rows,
number of inequality rows) changes, the backend silently re-runs its setup (daqp
only when n or the equality rows change, or the inequality rows outgrow its spare
rows: the controller's joint-limit rows come and go every few ticks).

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
(:data:`DEFAULT_SOLVER`).  Measured on the same data: daqp ``form="qp"`` ~10-11
ms (daqp's own unblocked Cholesky / ``A R^{-1}``); daqp LDP with
``eq_reduction=0`` (auto) ~5 ms cold vs ~2.7 ms with it off; a multi-threaded
OpenBLAS gave 100-300 ms outliers under load (see :func:`blas_threads`).
osqp's accuracy relies on polishing (max|dx| 8.9e-4 is a tick where polishing
failed; eps 1e-5 without polishing gives ~3e-3).

Status / result conventions
---------------------------
``solve()`` never raises because of a solver failure: it returns a
:class:`QPResult` whose ``status`` says what happened (``found`` is True only
for SOLVED / SOLVED_INACCURATE with a finite ``x``).  Invalid *input* (NaN,
wrong shapes, l > u) raises ``ValueError`` naming the field when the
:class:`QPProblem` is built.  After a failed solve the backend drops its
warm-start state, so the next call starts cold.

``solve_time_s`` is the wall-clock time of the whole ``solve()`` call
(including data preparation and setup); ``setup_time_s`` is the part of it
spent (re)building / updating the solver's data (factorisations, copies).
``primal_residual`` is computed by this module, identically for all backends:
``max(|A_eq x - b_eq|_inf, max(l - A_in x, A_in x - u, 0))``.
"""

from __future__ import annotations

import abc
import ctypes
import enum
import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

__all__ = [
    "DEFAULT_SOLVER",
    "DaqpSolver",
    "OsqpSolver",
    "ProxsuiteSolver",
    "QPProblem",
    "QPResult",
    "QPSolver",
    "QPStatus",
    "SOLVER_NAMES",
    "blas_threads",
    "make_solver",
]

SolverName = Literal["daqp", "osqp", "proxsuite"]
SOLVER_NAMES: tuple[str, ...] = ("daqp", "osqp", "proxsuite")
DEFAULT_SOLVER: SolverName = "daqp"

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
# BLAS threading
# --------------------------------------------------------------------------------------

_BLAS_HANDLES: list[tuple[Any, Any]] | None = None


def _blas_handles() -> list[tuple[Any, Any]]:
    """(get, set) thread-count functions of every OpenBLAS loaded in this process.

    numpy and scipy wheels each bundle their own (symbol-prefixed) OpenBLAS.  Found
    through /proc/self/maps; empty (no-op) where that is unavailable.
    """
    global _BLAS_HANDLES
    if _BLAS_HANDLES is not None:
        return _BLAS_HANDLES
    handles: list[tuple[Any, Any]] = []
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln and ".so" in ln})
    except OSError:
        paths = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix, suffix in (("", ""), ("scipy_", ""), ("scipy_", "64_"), ("", "64_")):
            get = getattr(lib, f"{prefix}openblas_get_num_threads{suffix}", None)
            put = getattr(lib, f"{prefix}openblas_set_num_threads{suffix}", None)
            if get is not None and put is not None:
                get.restype = ctypes.c_int
                put.argtypes = [ctypes.c_int]
                handles.append((get, put))
                break
    _BLAS_HANDLES = handles
    return handles


class blas_threads:  # noqa: N801 - used as a function: ``with blas_threads(1):``
    """Temporarily limit OpenBLAS (numpy's and scipy's) to ``n`` threads (a context manager).

    At n = 260 a multi-threaded OpenBLAS gains little and, on a loaded machine
    (other processes competing for the cores), its spinning worker threads turned
    2-ms solves into 100-300-ms outliers in the benchmark; with one thread the p95
    stays ~3 ms.  ``None`` leaves the thread count alone.  Nested use with the count
    an outer ``blas_threads`` set (the controller's tick, then its builder and solver)
    changes nothing and costs ~0.3 us; a change ~1 us.
    """

    __slots__ = ("_n", "_old", "_outer", "_entered")

    #: The thread count the innermost active blas_threads set (None: none active).
    _active: int | None = None

    def __init__(self, n: int | None) -> None:
        self._n = None if n is None else int(n)
        self._old: list[int] | None = None
        self._outer: int | None = None
        self._entered = False

    def __enter__(self) -> blas_threads:
        n = self._n
        if n is None or n == blas_threads._active:
            return self  # nested use: the count is already n
        handles = _blas_handles()
        old = [get() for get, _ in handles]
        if any(k != n for k in old):
            for _, put in handles:
                put(n)
            self._old = old
        self._outer, blas_threads._active = blas_threads._active, n
        self._entered = True
        return self

    def __exit__(self, *exc) -> None:
        if not self._entered:
            return
        self._entered = False
        blas_threads._active = self._outer
        if self._old is not None:
            for (_, put), k in zip(_blas_handles(), self._old, strict=True):
                put(k)
            self._old = None


# --------------------------------------------------------------------------------------
# Problem / result containers
# --------------------------------------------------------------------------------------


def _as_float_array(name: str, value: Any) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value  # the common case, without numpy's conversion machinery
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"QPProblem.{name}: cannot convert to a float array ({exc})") from None


def _all_finite(arr: np.ndarray) -> bool:
    """No NaN or infinite entry in ``arr``. A finite sum proves it (a NaN or an infinity
    makes the sum NaN or infinite) without the boolean temporary of ``isfinite``; only a
    sum that overflows, or a non-finite one, is checked entry by entry."""
    return math.isfinite(np.add.reduce(arr, axis=None)) or bool(np.isfinite(arr).all())


def _as_matrix(name: str, value: Any, n_cols: int | None) -> np.ndarray:
    arr = _as_float_array(name, value)
    if arr.ndim != 2:
        raise ValueError(f"QPProblem.{name}: expected a 2-D array, got shape {arr.shape}")
    if n_cols is not None and arr.shape[1] != n_cols:
        raise ValueError(
            f"QPProblem.{name}: expected {n_cols} columns (number of variables), "
            f"got shape {arr.shape}"
        )
    if not _all_finite(arr):
        raise ValueError(f"QPProblem.{name}: contains NaN or infinite entries")
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


def _as_vector(name: str, value: Any, size: int, allow_inf: int = 0) -> np.ndarray:
    """allow_inf: 0 -> all finite, -1 -> -inf allowed, +1 -> +inf allowed."""
    arr = _as_float_array(name, value)
    if arr.ndim != 1 or arr.shape[0] != size:
        raise ValueError(f"QPProblem.{name}: expected shape ({size},), got shape {arr.shape}")
    if not _all_finite(arr):  # (all finite: the common case, one check)
        if allow_inf == 0:
            bad = ~np.isfinite(arr)
        elif allow_inf < 0:
            bad = np.isnan(arr) | (arr == np.inf)
        else:
            bad = np.isnan(arr) | (arr == -np.inf)
        if bad.any():
            what = "NaN or infinite" if allow_inf == 0 else "NaN or wrong-signed infinite"
            raise ValueError(
                f"QPProblem.{name}: contains {what} entries (first at index {int(np.argmax(bad))})"
            )
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


@dataclass
class QPProblem:
    """Dense QP ``min 1/2 w'Hw + g'w  s.t.  A_eq w = b_eq,  l <= A_in w <= u``.

    ``A_eq``/``b_eq`` and ``A_in``/``l``/``u`` may be ``None`` (no such rows).
    ``l`` may contain ``-inf`` and ``u`` ``+inf``; everything else must be finite.
    Arrays are converted to C-contiguous float64 (no copy if already so) and
    validated on construction; a ``ValueError`` names the offending field.
    ``H`` must be symmetric (checked to a relative 1e-9); positive definiteness is
    *not* checked here (a backend reports NUMERICAL_ERROR if it matters).
    """

    H: np.ndarray
    g: np.ndarray
    A_eq: np.ndarray | None = None
    b_eq: np.ndarray | None = None
    A_in: np.ndarray | None = None
    l: np.ndarray | None = None  # noqa: E741 - conventional QP name
    u: np.ndarray | None = None
    check_symmetry: bool = field(default=True, repr=False)

    def __post_init__(self) -> None:
        H = _as_matrix("H", self.H, None)
        n = H.shape[0]
        if H.shape != (n, n) or n == 0:
            raise ValueError(f"QPProblem.H: expected a non-empty square matrix, got {H.shape}")
        if self.check_symmetry:
            scale = float(np.abs(H).max())
            asym = float(np.abs(H - H.T).max())
            if asym > 1e-9 * max(scale, 1.0):
                raise ValueError(f"QPProblem.H: not symmetric (max |H - H^T| = {asym:.3g})")
        self.H = H
        self.g = _as_vector("g", self.g, n)

        if self.A_eq is None and self.b_eq is None:
            self.A_eq = np.zeros((0, n))
            self.b_eq = np.zeros(0)
        elif self.A_eq is None or self.b_eq is None:
            raise ValueError("QPProblem.A_eq/b_eq: give both or neither")
        else:
            self.A_eq = _as_matrix("A_eq", self.A_eq, n)
            self.b_eq = _as_vector("b_eq", self.b_eq, self.A_eq.shape[0])

        if self.A_in is None and self.l is None and self.u is None:
            self.A_in = np.zeros((0, n))
            self.l = np.zeros(0)
            self.u = np.zeros(0)
        elif self.A_in is None:
            raise ValueError("QPProblem.A_in: missing while l/u are given")
        else:
            self.A_in = _as_matrix("A_in", self.A_in, n)
            m = self.A_in.shape[0]
            self.l = np.full(m, -np.inf) if self.l is None else _as_vector("l", self.l, m, -1)
            self.u = np.full(m, np.inf) if self.u is None else _as_vector("u", self.u, m, +1)
            bad = self.l > self.u
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(
                    f"QPProblem.l/u: l > u at row {i} ({self.l[i]:.6g} > {self.u[i]:.6g})"
                )

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def n_eq(self) -> int:
        return self.A_eq.shape[0]

    @property
    def n_in(self) -> int:
        return self.A_in.shape[0]

    @property
    def structure(self) -> tuple[int, int, int]:
        """(n, n_eq, n_in): a change forces the backends to re-run their setup."""
        return (self.H.shape[0], self.A_eq.shape[0], self.A_in.shape[0])

    def objective(self, x: np.ndarray) -> float:
        return float(0.5 * x @ (self.H @ x) + self.g @ x)

    def primal_residual(self, x: np.ndarray) -> float:
        """Max constraint violation (infinity norm) at ``x``."""
        r = 0.0
        if self.n_eq:
            r = float(np.abs(self.A_eq @ x - self.b_eq).max())
        if self.n_in:
            z = self.A_in @ x
            r = max(r, 0.0, float((self.l - z).max()), float((z - self.u).max()))
        return r


class QPStatus(enum.Enum):
    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    MAX_ITER = "max_iter"
    TIME_LIMIT = "time_limit"
    NUMERICAL_ERROR = "numerical_error"

    @property
    def is_success(self) -> bool:
        return self in (QPStatus.SOLVED, QPStatus.SOLVED_INACCURATE)


class QPResult:
    """Outcome of :meth:`QPSolver.solve` (read-only; see the module docstring).

    Attributes:
        status, found, x, iterations, solve_time_s, setup_time_s, solver, message.
        objective, primal_residual: of the problem solved at its solution (NaN and inf
            when none was found). Given, or computed on first access from ``problem`` and
            ``x`` (the controller reads neither: ~25 us a solve not spent).
    """

    __slots__ = (
        "status", "found", "x", "iterations", "solve_time_s", "setup_time_s", "solver",
        "message", "_objective", "_primal_residual", "_problem", "_x_problem",
    )  # fmt: skip

    def __init__(
        self, status: QPStatus, found: bool, x: np.ndarray | None,
        objective: float | None = None, iterations: int = 0, solve_time_s: float = 0.0,
        setup_time_s: float = 0.0, primal_residual: float | None = None, solver: str = "",
        message: str = "", *, problem: QPProblem | None = None,
        x_problem: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        set_ = object.__setattr__
        set_(self, "status", status)
        set_(self, "found", found)
        set_(self, "x", x)
        set_(self, "iterations", iterations)
        set_(self, "solve_time_s", solve_time_s)
        set_(self, "setup_time_s", setup_time_s)
        set_(self, "solver", solver)
        set_(self, "message", message)
        set_(self, "_objective", objective)
        set_(self, "_primal_residual", primal_residual)
        set_(self, "_problem", problem)
        # The point the lazy objective and residual are evaluated at (x unless replaced).
        set_(self, "_x_problem", x if x_problem is None else x_problem)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"QPResult is read-only (cannot set {name!r})")

    @property
    def objective(self) -> float:
        if self._objective is None:
            p, x = self._problem, self._x_problem
            value = p.objective(x) if (self.found and p is not None) else math.nan
            object.__setattr__(self, "_objective", value)
        return self._objective

    @property
    def primal_residual(self) -> float:
        if self._primal_residual is None:
            p, x = self._problem, self._x_problem
            value = p.primal_residual(x) if (p is not None and x is not None) else math.inf
            object.__setattr__(self, "_primal_residual", value)
        return self._primal_residual

    def with_x(self, x: np.ndarray) -> QPResult:
        """The same result with ``x`` replaced (objective and residual: still the problem's
        at its own solution; the controller maps a reduced QP's solution back to ``w``)."""
        return QPResult(
            self.status, self.found, x, self._objective, self.iterations, self.solve_time_s,
            self.setup_time_s, self._primal_residual, self.solver, self.message,
            problem=self._problem, x_problem=self._x_problem,
        )  # fmt: skip

    def __repr__(self) -> str:
        return (
            f"QPResult(status={self.status}, found={self.found}, iterations={self.iterations}, "
            f"solve_time_s={self.solve_time_s:.3g}, solver={self.solver!r}, "
            f"message={self.message!r})"
        )


# --------------------------------------------------------------------------------------
# Solver base class
# --------------------------------------------------------------------------------------


class QPSolver(abc.ABC):
    """Stateful QP solver.  ``solve`` keeps warm-start state between calls.

    Subclasses implement ``_solve(problem) -> (status, x, iterations,
    setup_time_s, message)`` and ``_reset()``.  Any exception raised by the
    backend is turned into a NUMERICAL_ERROR result; a failed solve resets the
    warm-start state.
    """

    name: str = "base"

    def __init__(self) -> None:
        self._structure: tuple[int, int, int] | None = None

    # public -------------------------------------------------------------------------
    def solve(self, problem: QPProblem) -> QPResult:
        if not isinstance(problem, QPProblem):
            raise TypeError(f"{type(self).__name__}.solve expects a QPProblem")
        t0 = time.perf_counter()
        if not self._keeps_state(problem.structure):
            self.reset()
        try:
            status, x, iters, setup_t, msg = self._solve(problem)
        except Exception as exc:  # noqa: BLE001 - never raise on solver failure
            status, x, iters, setup_t, msg = (
                QPStatus.NUMERICAL_ERROR,
                None,
                0,
                0.0,
                f"{type(exc).__name__}: {exc}",
            )
        if x is not None and not np.isfinite(x).all():
            status, msg = QPStatus.NUMERICAL_ERROR, (msg + " non-finite solution").strip()
            x = None
        found = status.is_success and x is not None
        if found:
            self._structure = problem.structure
        else:
            self.reset()
        # objective and primal_residual: computed on first access (QPResult).
        return QPResult(
            status, found, x, None if found else math.nan, int(iters),
            time.perf_counter() - t0, float(setup_t), None, self.name, msg, problem=problem,
        )  # fmt: skip

    def reset(self) -> None:
        """Forget all warm-start state; the next ``solve`` starts cold."""
        self._structure = None
        self._reset()

    def _keeps_state(self, structure: tuple[int, int, int]) -> bool:
        """The warm-start state of the last solve can serve a problem of ``structure``
        (by default: the same one)."""
        return structure == self._structure

    # to implement -------------------------------------------------------------------
    @abc.abstractmethod
    def _solve(self, p: QPProblem) -> tuple[QPStatus, np.ndarray | None, int, float, str]:
        """Solve ``p``; ``self._structure`` is None iff setup must be (re)run."""

    @abc.abstractmethod
    def _reset(self) -> None: ...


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
# factory
# --------------------------------------------------------------------------------------

_SOLVERS: dict[str, type[QPSolver]] = {
    "daqp": DaqpSolver,
    "osqp": OsqpSolver,
    "proxsuite": ProxsuiteSolver,
}


def make_solver(name: SolverName = DEFAULT_SOLVER, **settings) -> QPSolver:
    """Build a QP backend by name (``"daqp"``, ``"osqp"``, ``"proxsuite"``)."""
    try:
        cls = _SOLVERS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown QP solver {name!r}; valid names: {', '.join(SOLVER_NAMES)}"
        ) from None
    return cls(**settings)
