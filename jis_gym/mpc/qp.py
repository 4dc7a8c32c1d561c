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

The backends, daqp (the default, :data:`DEFAULT_SOLVER`), OSQP and proxsuite, and
their benchmark are in :mod:`jis_gym.mpc.qp_solvers`; :func:`make_solver` builds one by
name. This module holds what they share: the problem and result containers
(:class:`QPProblem`, validated on construction, :class:`QPResult`, :class:`QPStatus`), the
base class :class:`QPSolver` (warm-start bookkeeping; a failure becomes a result) and
:func:`blas_threads`.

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

__all__ = [
    "DEFAULT_SOLVER",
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
# factory
# --------------------------------------------------------------------------------------


def make_solver(name: SolverName = DEFAULT_SOLVER, **settings) -> QPSolver:
    """Build a QP backend by name (``"daqp"``, ``"osqp"``, ``"proxsuite"``)."""
    from jis_gym.mpc.qp_solvers import SOLVERS  # (that module imports this one)

    try:
        cls = SOLVERS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown QP solver {name!r}; valid names: {', '.join(SOLVER_NAMES)}"
        ) from None
    return cls(**settings)
