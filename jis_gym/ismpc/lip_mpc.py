"""Standard IS-MPC on the linear inverted pendulum (Scianca et al., T-RO 2020).

Model (per horizontal axis, decoupled)
    ẍ_c = η² (x_c − x_z),  η = √(g / z_c),  with the ZMP ``x_z`` a *state* and its velocity
    ``ẋ_z`` the input, piecewise constant over the sampling intervals ``δ`` (0.1 s). The state
    is ``x = (x_c, ẋ_c, x_z)``.

Exact discretisation
    With ``u`` constant, ``y = x_c − x_z`` obeys ``ÿ = η² y``, hence over a time ``τ``
    (``ch = cosh ητ``, ``sh = sinh ητ``)::

        x_c(τ) = ch x_c + (sh/η) ẋ_c + (1 − ch) x_z + (τ − sh/η) u
        ẋ_c(τ) = η sh x_c + ch ẋ_c − η sh x_z + (1 − ch) u
        x_z(τ) = x_z + τ u

    (:func:`lip_transition`). Stacking ``C`` steps gives ``X = S_x x⁰ + S_u U``
    (:func:`prediction_matrices`).

QP (one per axis, ``C = 10`` variables ``U = (ẋ_z^k .. ẋ_z^{k+C−1})``)
    minimise   Σ_{i=0}^{C−1} (ẋ_z^{k+i})² + β Σ_{i=1}^{C} (x_z^{k+i} − x̃_z^{k+i})²
    subject to x_z^{min,k+i} ≤ x_z^{k+i} ≤ x_z^{max,k+i},  i = 1 .. C     (moving box)
               x_u^{k+C} = x̃_u^{k+C}                                     (stability)

    with ``x_u = x_c + ẋ_c / η`` the DCM, ``x̃_z`` the moving-box centre and ``x̃_u^{k+C}``
    the anticipative tail (eq. 14 of the JIS-MPC paper, ``ZmpPreview.tails[0]``), the same
    references and bounds as JIS-MPC. Default weights: 1 on ``ẋ_z²`` [(m/s)²] and
    ``β = 100`` on the ZMP tracking error [m²], the values of the IS-MPC reference
    implementation. The stability constraint is the T-RO 2020 one written on the predicted
    DCM (``Φ_u`` row of ``S_u``), which is algebraically the same as their
    ``Σ e^{−iηδ}``-weighted sum of the inputs.

:class:`LipMpc` holds the state: the CoM comes from outside (in :class:`IsMpc`, the tracker's
own CoM corrected by the low-pass-filtered measured deviation), the ZMP is the MPC's own
state, integrated with the first optimal input over each control period ``h`` (10 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jis_gym.mpc.qp import QPProblem, QPSolver, make_solver

__all__ = [
    "LipMpc",
    "LipMpcResult",
    "LipQP",
    "build_axis_qp",
    "soften_stability",
    "dcm_row",
    "lip_transition",
    "prediction_matrices",
    "simulate_lip",
]


def lip_transition(eta: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of the LIP with ZMP-velocity input over ``tau`` seconds.

    Returns:
        ``(A, B)`` with ``A (3, 3)``, ``B (3,)``: ``x(τ) = A x(0) + B u``.
    """
    ch, sh = math.cosh(eta * tau), math.sinh(eta * tau)
    A = np.array(
        [[ch, sh / eta, 1.0 - ch], [eta * sh, ch, -eta * sh], [0.0, 0.0, 1.0]]
    )  # fmt: skip
    B = np.array([tau - sh / eta, 1.0 - ch, tau])
    return A, B


def prediction_matrices(
    eta: float, delta_t: float, control_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Stacked prediction ``X = S_x x⁰ + S_u U`` over ``C`` steps.

    Returns:
        ``S_x (C, 3, 3)`` and ``S_u (C, 3, C)``: row block ``j − 1`` is the state at
        ``t_k + j δ``, ``j = 1 .. C``.
    """
    A, B = lip_transition(eta, delta_t)
    C = control_steps
    S_x = np.zeros((C, 3, 3))
    S_u = np.zeros((C, 3, C))
    Ak = np.eye(3)
    for j in range(C):
        Ak = A @ Ak
        S_x[j] = Ak
        if j > 0:
            S_u[j] = A @ S_u[j - 1]
        S_u[j, :, j] = B
    return S_x, S_u


def dcm_row(eta: float) -> np.ndarray:
    """``(3,)`` row mapping the state to the DCM ``x_u = x_c + ẋ_c / η``."""
    return np.array([1.0, 1.0 / eta, 0.0])


def simulate_lip(eta: float, x0: np.ndarray, inputs: np.ndarray, delta_t: float) -> np.ndarray:
    """States ``(len(inputs) + 1, 3)`` from ``x0`` under piecewise-constant inputs (exact)."""
    A, B = lip_transition(eta, delta_t)
    out = [np.asarray(x0, dtype=float)]
    for u in inputs:
        out.append(A @ out[-1] + B * u)
    return np.array(out)


@dataclass(frozen=True)
class LipQP:
    """Constant parts of the per-axis QP for one ``(η, δ, C, weights)``.

    Attributes:
        S_x, S_u: prediction matrices (:func:`prediction_matrices`).
        zmp_x, zmp_u: ``(C, 3)``, ``(C, C)``: ZMP rows ``x_z^{k+j} = zmp_x x⁰ + zmp_u U``.
        dcm_x, dcm_u: ``(3,)``, ``(C,)``: ``x_u^{k+C} = dcm_x x⁰ + dcm_u U``.
        H: ``(C, C)`` Hessian ``2 (I + β zmp_uᵀ zmp_u)``.
    """

    eta: float
    delta_t: float
    control_steps: int
    input_weight: float
    zmp_weight: float
    S_x: np.ndarray
    S_u: np.ndarray
    zmp_x: np.ndarray
    zmp_u: np.ndarray
    dcm_x: np.ndarray
    dcm_u: np.ndarray
    H: np.ndarray

    @classmethod
    def build(
        cls, eta: float, delta_t: float = 0.1, control_steps: int = 10,
        input_weight: float = 1.0, zmp_weight: float = 100.0,
    ) -> LipQP:  # fmt: skip
        if not (eta > 0 and delta_t > 0 and control_steps >= 1):
            raise ValueError(
                f"need eta, delta_t > 0 and C >= 1, got {eta}, {delta_t}, {control_steps}"
            )
        if not (input_weight > 0 and zmp_weight >= 0):
            raise ValueError(
                f"need input_weight > 0, zmp_weight >= 0, got {input_weight}, {zmp_weight}"
            )
        S_x, S_u = prediction_matrices(eta, delta_t, control_steps)
        zmp_x, zmp_u = S_x[:, 2, :], S_u[:, 2, :]
        d = dcm_row(eta)
        dcm_x, dcm_u = d @ S_x[-1], d @ S_u[-1]
        H = 2.0 * (input_weight * np.eye(control_steps) + zmp_weight * zmp_u.T @ zmp_u)
        return cls(
            float(eta), float(delta_t), int(control_steps), float(input_weight),
            float(zmp_weight), S_x, S_u, zmp_x, zmp_u, dcm_x, dcm_u, H,
        )  # fmt: skip


def build_axis_qp(
    qp: LipQP, x0: np.ndarray, zmp_ref: np.ndarray, zmp_min: np.ndarray, zmp_max: np.ndarray,
    dcm_target: float,
) -> QPProblem:  # fmt: skip
    """The QP of one axis (module docstring).

    Args:
        qp: constant matrices.
        x0: ``(3,)`` current ``(x_c, ẋ_c, x_z)``.
        zmp_ref, zmp_min, zmp_max: ``(C,)`` box centre and bounds at ``t_k + j δ``, j = 1..C.
        dcm_target: the anticipative tail ``x̃_u^{k+C}``.
    """
    free = qp.zmp_x @ x0
    g = 2.0 * qp.zmp_weight * qp.zmp_u.T @ (free - zmp_ref)
    return QPProblem(
        H=qp.H, g=g, A_eq=qp.dcm_u[None, :], b_eq=np.array([dcm_target - qp.dcm_x @ x0]),
        A_in=qp.zmp_u, l=zmp_min - free, u=zmp_max - free, check_symmetry=False,
    )  # fmt: skip


def soften_stability(problem: QPProblem, weight: float) -> QPProblem:
    """The QP with the stability equality moved into the cost as ``weight ‖A U − b‖²``.

    Used when the hard problem is infeasible (the state has left the feasibility region):
    the ZMP stays in the box and the DCM gets as close to the tail as it can.
    """
    a, b = problem.A_eq[0], problem.b_eq[0]
    return QPProblem(
        H=problem.H + 2.0 * weight * np.outer(a, a), g=problem.g - 2.0 * weight * b * a,
        A_in=problem.A_in, l=problem.l, u=problem.u, check_symmetry=False,
    )  # fmt: skip


@dataclass(frozen=True)
class LipMpcResult:
    """One IS-MPC iteration.

    Attributes:
        ok: both axis QPs were solved (otherwise the softened QP's or the shifted previous
            inputs were used for the failed axis).
        status: per-axis solver status strings.
        inputs: ``(C, 2)`` ZMP velocities applied/planned [m/s].
        com, com_velocity, com_acceleration: ``(2,)`` LIP state at ``t + h`` [m, m/s, m/s²]
            (acceleration ``η² (x_c − x_z)`` at ``t + h``).
        com_acceleration_now: ``(2,)`` ``η² (x_c − x_z)`` at ``t``.
        zmp: ``(2,)`` ZMP state at ``t + h``; zmp_now: at ``t``.
        predicted: ``(C + 1, 2, 3)`` predicted states (j = 0 .. C), axes x, y.
        solve_time_s: total solver time of both QPs.
    """

    ok: bool
    status: tuple[str, str]
    inputs: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    com_acceleration_now: np.ndarray
    zmp: np.ndarray
    zmp_now: np.ndarray
    predicted: np.ndarray
    solve_time_s: float


class LipMpc:
    """IS-MPC state and solve loop (x and y decoupled, one daqp QP per axis).

    Args:
        eta: LIP natural frequency [1/s]; delta_t: sampling ``δ`` [s]; control_steps: ``C``.
        input_weight, zmp_weight: cost weights (1 and β = 100 by default).
        control_dt: control period ``h`` over which the first input is applied [s].
        solver: QP backend name.
        soft_weight: on an infeasible QP, re-solve with the stability constraint as a cost
            of this weight (:func:`soften_stability`); 0 falls back directly to the shifted
            previous inputs (also used if the softened QP fails).
    """

    def __init__(
        self, eta: float, delta_t: float = 0.1, control_steps: int = 10,
        input_weight: float = 1.0, zmp_weight: float = 100.0, control_dt: float = 0.01,
        solver: str = "daqp", soft_weight: float = 1e4,
    ) -> None:  # fmt: skip
        self.soft_weight = float(soft_weight)
        self.qp = LipQP.build(eta, delta_t, control_steps, input_weight, zmp_weight)
        self.control_dt = control_dt
        self._A_h, self._B_h = lip_transition(eta, control_dt)
        self.solvers: tuple[QPSolver, QPSolver] = (make_solver(solver), make_solver(solver))
        self.reset(np.zeros(2))

    @property
    def eta(self) -> float:
        return self.qp.eta

    def reset(self, zmp: np.ndarray) -> None:
        """ZMP state at ``zmp`` (``(2,)``), zero previous inputs."""
        self.zmp = np.asarray(zmp, dtype=float)[:2].copy()
        self.inputs = np.zeros((self.qp.control_steps, 2))
        self._inputs_time = 0.0
        self.failures = 0
        for s in self.solvers:
            s.reset()

    def _shifted_inputs(self, t: float) -> np.ndarray:
        """Previous inputs resampled at ``t + i δ`` (last one held)."""
        C = self.qp.control_steps
        shift = int(math.floor((t - self._inputs_time) / self.qp.delta_t + 1e-9))
        idx = np.minimum(np.arange(C) + max(shift, 0), C - 1)
        return self.inputs[idx]

    def step(
        self, t: float, com: np.ndarray, com_velocity: np.ndarray, zmp_ref: np.ndarray,
        zmp_min: np.ndarray, zmp_max: np.ndarray, dcm_target: np.ndarray,
    ) -> LipMpcResult:  # fmt: skip
        """Solve at ``t`` and advance the ZMP state by one control period.

        Args:
            com, com_velocity: ``(2,)`` current CoM state (e.g. filtered measurement).
            zmp_ref, zmp_min, zmp_max: ``(2, C)`` centre and bounds at ``t + j δ``, j = 1..C.
            dcm_target: ``(2,)`` anticipative tails ``x̃_u^{k+C}``.
        """
        qp = self.qp
        x0 = np.stack([com[:2], com_velocity[:2], self.zmp])  # (3, 2): rows x_c, ẋ_c, x_z
        guess = self._shifted_inputs(t)
        inputs = np.empty_like(guess)
        status, ok, solve_time = [], True, 0.0
        for axis in range(2):
            problem = build_axis_qp(
                qp, x0[:, axis], zmp_ref[axis], zmp_min[axis], zmp_max[axis],
                float(dcm_target[axis]),
            )  # fmt: skip
            res = self.solvers[axis].solve(problem)
            solve_time += res.solve_time_s
            status.append(res.status.value)
            if res.found:
                inputs[:, axis] = res.x
                continue
            ok = False
            soft = soften_stability(problem, self.soft_weight) if self.soft_weight > 0 else None
            res = self.solvers[axis].solve(soft) if soft is not None else res
            solve_time += res.solve_time_s
            inputs[:, axis] = res.x if res.found else guess[:, axis]
        if ok:
            self.inputs = inputs.copy()
            self._inputs_time = t
        else:
            self.failures += 1
        u0 = inputs[0]
        x_h = self._A_h @ x0 + np.outer(self._B_h, u0)  # (3, 2)
        eta2 = qp.eta**2
        predicted = np.empty((qp.control_steps + 1, 2, 3))
        predicted[0] = x0.T
        predicted[1:] = np.einsum("jab,bx->jxa", qp.S_x, x0) + np.einsum(
            "jac,cx->jxa", qp.S_u, inputs
        )
        zmp_now = self.zmp.copy()
        self.zmp = x_h[2].copy()
        return LipMpcResult(
            ok=ok, status=(status[0], status[1]), inputs=inputs, com=x_h[0].copy(),
            com_velocity=x_h[1].copy(), com_acceleration=eta2 * (x_h[0] - x_h[2]),
            com_acceleration_now=eta2 * (x0[0] - x0[2]), zmp=x_h[2].copy(), zmp_now=zmp_now,
            predicted=predicted, solve_time_s=solve_time,
        )  # fmt: skip
