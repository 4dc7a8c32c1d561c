"""The condensed QP of Section V, assembled from the tasks and constraints of Sections III-IV.

Decision variables ``w = (ν̇^0, …, ν̇^{C−1})`` (``C · nv``); states are not variables.
Each task is linear in ``w`` through the auxiliary-trajectory Jacobians ``J^i`` and drifts
``J̇^i ν̄^i`` (eq. 7-9): a task with prediction matrix ``Ψ`` (``C × C``) has
``R = (Ψ ⊗ J) w + e``, so its Hessian block ``(i, l)`` is ``(ΨᵀΨ)_{il} J^iᵀ W J^l``.
We exploit that structure: one ``m × (C·nv)`` product per group of tasks sharing ``Ψ``,
then a Hadamard product with the precomputed mask ``(ΨᵀΨ) ⊗ 1``. The constraint rows have
the same form (``M``, ``Φ_u``, ``Ψ_p`` combinations of per-sample rows, eq. 12-16), which
:meth:`CondensedQP.build_reduced` uses to project everything on the contact null spaces
sample by sample.

The reduced build runs every control tick. Its loops over samples and rows (the null spaces
of the contact rows, the residuals and gradient, the masked Hessian sum, the constraint
rows) are compiled with numba (:mod:`jis_gym.mpc.condensed_kernels`): as numpy calls they
were ~150 small operations of 2-15 us each, whatever they computed. The products with real
flops (the Gram matrices of the cost groups, ``X^i [Z_i | w_p^i]``) stay in BLAS. The
right-hand sides of stability (15), ZMP (12) and joint limits (16) come from one of those
kernels in both builds. The null-space elimination itself (:class:`ReducedQP`) is in
:mod:`jis_gym.mpc.null_space`; the contact rows (17), their layout by contact pattern and
their values, in :mod:`jis_gym.mpc.contact_rows`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.blas import dsyrk as _dsyrk

from jis_gym.mpc.condensed_kernels import (
    _constraint_bounds,
    _constraint_rows,
    _cost_gradient,
    _limit_bounds,
    _limit_rows_within,
    _masked_hessian,
)
from jis_gym.mpc.config import ZMP_HEIGHTS
from jis_gym.mpc.contact_rows import ContactRows
from jis_gym.mpc.null_space import ReducedQP, _NullSpacePattern
from jis_gym.mpc.prediction import (
    FeasibilityMaps,
    position_matrix,
    velocity_matrix,
)
from jis_gym.mpc.qp import blas_threads


@dataclass
class HorizonKinematics:
    """Jacobians and drifts along the auxiliary trajectory, samples ``i = 0..C−1``.

    Attributes:
        com_jacobian: ``(C, 3, nv)``; com_drift: ``(C, 3)`` (``J̇_c ν̄``).
        momentum_jacobian: ``(C, 3, nv)`` ``A_l``; momentum_drift: ``(C, 3)`` ``Ȧ_l ν̄``.
        foot_jacobian: ``(C, 2, 6, nv)`` left, right; foot_drift: ``(C, 2, 6)``.
        torso_jacobian: ``(C, 3, nv)`` angular rows; torso_drift: ``(C, 3)``.
        com_height: ``(C,)`` CoM height ``z̄_i``; com_height_acceleration: ``(C,)`` its
            acceleration ``z̄̈_i = J_c,z^i ν̄̇^i + (J̇_c ν̄)_z^i`` (the ZMP rows with
            ``MPCConfig.zmp_height="auxiliary"``; unused with ``"constant"``).
    """

    com_jacobian: np.ndarray
    com_drift: np.ndarray
    momentum_jacobian: np.ndarray
    momentum_drift: np.ndarray
    foot_jacobian: np.ndarray
    foot_drift: np.ndarray
    torso_jacobian: np.ndarray
    torso_drift: np.ndarray
    com_height: np.ndarray | None = None
    com_height_acceleration: np.ndarray | None = None

    @classmethod
    def allocate(cls, control_steps: int, nv: int, heights: bool = True) -> HorizonKinematics:
        """Zeroed arrays for ``C`` samples; ``heights=False`` leaves ``com_height`` and
        ``com_height_acceleration`` None (the constant-height ZMP rows do not read them, and
        the model then does not write them)."""
        C = control_steps
        return cls(
            np.zeros((C, 3, nv)), np.zeros((C, 3)), np.zeros((C, 3, nv)), np.zeros((C, 3)),
            np.zeros((C, 2, 6, nv)), np.zeros((C, 2, 6)), np.zeros((C, 3, nv)), np.zeros((C, 3)),
            np.zeros(C) if heights else None, np.zeros(C) if heights else None,
        )  # fmt: skip


@dataclass
class TaskState:
    """Current values ``r^0, ṙ^0`` of the tasks and their references over ``j = 1..C``.

    Attributes:
        com: ``(3,)``, com_velocity: ``(3,)`` filtered CoM state (Section VII).
        angular_momentum: ``(3,)`` ``l^0``.
        foot_pose: ``(2, 6)`` left/right pose ``r^0``: world position and rotation
            vector, relative to the reference frame used by ``foot_reference``.
        foot_velocity: ``(2, 6)`` current linear and angular velocity of the soles.
        foot_reference: ``(C, 2, 6)`` desired poses at ``j = 1..C`` in the same coordinates.
        torso_pose: ``(3,)`` rotation vector of the torso w.r.t. its reference at ``t_k``.
        torso_velocity: ``(3,)``; torso_reference: ``(C, 3)``.
        joint_position: ``(n,)``, joint_velocity: ``(n,)``, joint_reference: ``(n,)`` ``q_j^0``.
        com_height: desired ``z_c,d``.
        contact: ``(C, 2)`` bool, left/right in contact at ``j = 1..C``.
        airborne: ``(2,)`` bool, the sole is above its footprint now (touch-down pending).
        tilted: ``(2,)`` bool, the sole is in contact but rolled or pitched on an edge now:
            it is landed again (touch-down rows at ``j = 1``) while (17) keeps its
            horizontal position and yaw (``MPCConfig.relanding_tilt_rad``).
        zmp_min, zmp_max: ``(2, C)`` moving-box bounds (x, y) at ``i = 0..C−1`` (eq. 12).
        zmp_centre: ``(2, C)`` box centres at ``i = 0..C−1`` (ablation ``tracking="zmp"``).
        dcm_tail: ``(2,)`` ``x̃_u^{k+C}, ỹ_u^{k+C}`` (eq. 15).
        f_centre: ``(2, C)`` ``f̃^j`` at ``j = 1..C`` (Section VI-B).
        angular_momentum_reference: ``(C, 3)`` ``l_d^j`` the angular-momentum term of the
            cost regulates ``l^j`` to at ``j = 1..C``; None: zero, as the paper writes it.
            JIS-MPC gives the vertical momentum of the whole body turning with the plan
            (:meth:`JisMpc._turning_momentum`; docs/deviations.md).
    """

    com: np.ndarray
    com_velocity: np.ndarray
    angular_momentum: np.ndarray
    foot_pose: np.ndarray
    foot_velocity: np.ndarray
    foot_reference: np.ndarray
    torso_pose: np.ndarray
    torso_velocity: np.ndarray
    torso_reference: np.ndarray
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    joint_reference: np.ndarray
    com_height: float
    contact: np.ndarray
    zmp_min: np.ndarray
    zmp_max: np.ndarray
    zmp_centre: np.ndarray
    dcm_tail: np.ndarray
    f_centre: np.ndarray
    airborne: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))
    tilted: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))
    angular_momentum_reference: np.ndarray | None = None


@dataclass(frozen=True)
class QPData:
    """Arrays of one condensed QP (``½ wᵀ H w + gᵀ w``)."""

    H: np.ndarray
    g: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    A_in: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray


class CondensedQP:
    """Builds the JIS-MPC QP each tick; constant matrices are computed once.

    Args:
        control_steps: ``C``; delta_t: ``δ_t``; nv: generalized velocity size;
        maps: feasibility maps for ``(C, δ_t, η)``; mass: robot mass [kg]; gravity [m/s²];
        weights: the ``MPCWeights`` dataclass; joint_lower, joint_upper: limits (16) or
        None to drop them; tracking: ``"feasibility"`` or ``"zmp"``; touchdown: add the
        position rows of :meth:`ContactRows.touchdown_rows
        <jis_gym.mpc.contact_rows.ContactRows.touchdown_rows>` (not in the paper; off by
        default); zmp_height: ``"constant"`` (eq. 10) or ``"auxiliary"`` (eq. 6 about the
        auxiliary trajectory), see :meth:`zmp_coefficients`.
    """

    def __init__(
        self, *, control_steps, delta_t, nv, maps: FeasibilityMaps, mass, gravity, weights,
        joint_lower, joint_upper, tracking, touchdown=False, zmp_height="constant",
    ) -> None:  # fmt: skip
        C, self.C, self.nv, self.dt = control_steps, control_steps, nv, delta_t
        self.n = C * nv
        self.nj = nv - 6
        self.maps = maps
        self.mg = mass * gravity
        self.mass, self.gravity = mass, gravity
        self._inv_mg = 1.0 / self.mg
        if zmp_height not in ZMP_HEIGHTS:
            raise ValueError(f"zmp_height must be one of {ZMP_HEIGHTS}, got {zmp_height!r}")
        self.zmp_height = zmp_height
        self.tracking = tracking
        self.touchdown = touchdown
        self.Psi_p = position_matrix(C, delta_t)
        self.Psi_v = velocity_matrix(C, delta_t)
        self.Psi_f = maps.alpha * self.Psi_p + maps.beta * self.Psi_v
        ones = np.ones((nv, nv))
        self._mask_p = np.kron(self.Psi_p.T @ self.Psi_p, ones)
        self._mask_v = np.kron(self.Psi_v.T @ self.Psi_v, ones)
        self._mask_f = np.kron(self.Psi_f.T @ self.Psi_f, ones)
        self._ramp = delta_t * np.arange(1, C + 1)  # j δ, j = 1..C
        self._ramp0 = delta_t * np.arange(C)  # i δ, i = 0..C−1
        # The DCM's free response at t_{k+C}: x_u = x_c + (1/η + C δ) ẋ_c (eq. 15).
        self._tail_gain = 1.0 / maps.eta + C * delta_t

        wj = np.asarray(weights.joint_position, dtype=float)
        # Position group: torso orientation (3), left foot (6), right foot (6), CoM z (1), joints.
        self._w_p = np.concatenate(
            [np.full(3, weights.torso_orientation), np.full(12, weights.foot_pose),
             [weights.com_height], wj]
        )  # fmt: skip
        self._w_v = np.concatenate([weights.joint_velocity_ratio * wj, weights.angular_momentum])
        self._w_f = np.full(2, weights.feasibility)
        self._w_zmp = weights.zmp_tracking
        self._w_acc = weights.acceleration
        self._selector = np.zeros((self.nj, nv))
        self._selector[:, 6:] = np.eye(self.nj)

        self._limits = None
        if joint_lower is not None:
            self._limits = (np.asarray(joint_lower, float), np.asarray(joint_upper, float))
            # (16): q_j^j = q_j^0 + j δ q̇_j^0 + Σ_i Ψ_{ji} u^i, one row per (j, joint).
            self._A_limits = np.kron(self.Psi_p, self._selector)

        # Preallocated work arrays.
        self._J_p = np.zeros((C, self._w_p.size, nv))
        self._J_p[:, 16:, :] = self._selector
        self._J_v = np.zeros((C, self._w_v.size, nv))
        self._J_v[:, : self.nj, :] = self._selector
        self._H = np.zeros((self.n, self.n))
        # The joint tasks have the constant Jacobian [0 I]: their Hessian blocks, and the
        # acceleration weight, never change and are added once (rows 16: of the position
        # group, rows :nj of the velocity group).
        self._rows_p, self._rows_v = slice(0, 16), slice(self.nj, None)
        H0 = np.zeros((self.n, self.n))
        H0[np.diag_indices(self.n)] = self._w_acc
        self._add_hessian(H0, self._mask_p, self._J_p[:, 16:], self._w_p[16:])
        self._add_hessian(H0, self._mask_v, self._J_v[:, : self.nj], self._w_v[: self.nj])
        self._H_constant = H0
        # Reduced build (:meth:`build_reduced`): per-sample rows X^i of the tasks — torso
        # (3), soles (12), CoM z, the joints (S = [0 I], constant), angular momentum (3),
        # CoM x, y — and the contact layouts and null-space patterns by contact pattern.
        self._m_g = 21 + self.nj  # rows of G
        self._X = np.zeros((C, self._m_g, nv))
        self._X[:, 16 : 16 + self.nj] = self._selector
        self._rows_position = slice(0, 16 + self.nj)
        self._rows_velocity = slice(16, 19 + self.nj)
        self._rows_feasibility = slice(19 + self.nj, 21 + self.nj)
        # The groups' Ψ (position, velocity, feasibility) and their weights on their own
        # rows of G (zero elsewhere).
        self._Psi_groups = np.array([self.Psi_p, self.Psi_v, self.Psi_f])
        self._W_groups = np.zeros((3, self._m_g))
        self._W_groups[0, self._rows_position] = self._w_p
        self._W_groups[1, self._rows_velocity] = self._w_v
        if tracking == "feasibility":
            self._W_groups[2, self._rows_feasibility] = self._w_f
        self._no_momentum_reference = np.zeros((C, 3))
        self._no_rows = np.zeros(0, dtype=np.int64)
        self._inv_mg_constant = np.full(C, self._inv_mg)
        self._D = np.zeros((C, self._m_g))  # drifts of the rows of G (0 for the joints)
        # The reduced Hessian Σ_g ((J Z)ᵀ W_g (J Z)) ∘ ((Ψ_gᵀΨ_g) ⊗ 1) regrouped by the
        # mask each row of G carries: the torso, soles and CoM z Ψ_pᵀΨ_p; the joints both
        # Ψ_pᵀΨ_p (W_qj) and Ψ_vᵀΨ_v (W_q̇j = ratio · W_qj), one Gram matrix with the mask
        # Ψ_pᵀΨ_p + ratio Ψ_vᵀΨ_v instead of one in each group; the angular momentum
        # Ψ_vᵀΨ_v; CoM x, y Ψ_fᵀΨ_f (weight 0 with tracking="zmp"). Rows of G, square-root
        # weights and mask of each (:func:`_masked_hessian`):
        mask_p, mask_v, mask_f = (Psi.T @ Psi for Psi in (self.Psi_p, self.Psi_v, self.Psi_f))
        nj = self.nj
        self._hessian_terms = (
            (slice(0, 16), np.sqrt(self._w_p[:16])),
            (slice(16, 16 + nj), np.sqrt(wj)),
            (slice(16 + nj, 19 + nj), np.sqrt(self._w_v[nj:])),
            (self._rows_feasibility, np.sqrt(self._W_groups[2, self._rows_feasibility])),
        )  # fmt: skip
        # (the terms' rows are all of G's, in order: one scaling by the square-root weights)
        self._hessian_sqrt_weights = np.concatenate([sw for _, sw in self._hessian_terms])
        ratio = weights.joint_velocity_ratio
        self._hessian_masks = np.array([mask_p, mask_p + ratio * mask_v, mask_v, mask_f])
        self._pattern_cache: dict = {}
        self._contact = ContactRows(
            control_steps=C, delta_t=delta_t, nv=nv, Psi_p=self.Psi_p, touchdown=touchdown
        )
        self._gram = np.empty((4, 0, 0))
        # Drifts of the position and velocity groups of the full build (eq. 8-9); the joint
        # columns stay 0.
        self._d_p = np.zeros((C, self._w_p.size))
        self._d_v = np.zeros((C, self._w_v.size))
        # f^j = α x_c^j + β ẋ_c^j of the free response: α x_c + (α j δ + β) ẋ_c (Section VI).
        self._f_ramp = maps.alpha * self._ramp[:, None] + maps.beta

    # ------------------------------------------------------------------ cost
    @staticmethod
    def _add_hessian(H, mask, J, w) -> None:
        """Hessian of ``Σ_j ‖Σ_i Ψ_{ji} J^i w_i‖²_W``: block ``(i, l)`` is
        ``(ΨᵀΨ)_{il} J^iᵀ W J^l``, one ``m × C nv`` product and the mask ``(ΨᵀΨ) ⊗ 1``."""
        C, m, nv = J.shape
        Jt = J * np.sqrt(w)[None, :, None]
        Jcat = Jt.transpose(1, 0, 2).reshape(m, C * nv)
        H += (Jcat.T @ Jcat) * mask

    @classmethod
    def _add_group(cls, H, g, mask, Psi, J, e, w, rows=slice(None)) -> None:
        """Add ``Σ_j ‖Σ_i Ψ_{ji} J^i w_i + e_j‖²_W`` (halved) to ``H``, ``g``.

        Only the task rows ``rows`` enter ``H`` (the others are in the constant part).
        """
        cls._add_hessian(H, mask, J[:, rows], w[rows])
        sw = np.sqrt(w)
        Pe = Psi.T @ (e * sw)
        g += np.einsum("imn,im->in", J, Pe * sw).reshape(-1)

    def joint_limit_rows(self, ts: TaskState, limit_rows=None):
        """Joint positions (16) over the horizon and their bounds, one row per (j, joint).

        ``q_j^j = q_j^0 + j δ q̇_j^0 + Σ_i Ψ_{ji} u^i``: the rows are ``Σ_i Ψ_{ji} u^i``, the
        bounds the limits less the free motion ``q_j^0 + j δ q̇_j^0``
        (:func:`~jis_gym.mpc.condensed_kernels._limit_bounds`, as in :meth:`build_reduced`).

        Args:
            limit_rows: indices ``(j − 1) n + joint`` of the rows to return (all if None).

        Returns:
            ``(A, lower, upper)``: rows ``A`` (``C n × C nv``, or those of ``limit_rows``) and
            the bounds on ``A w``.
        """
        sel = self._limit_selection(limit_rows)
        lower, upper = np.empty(sel.size), np.empty(sel.size)
        _limit_bounds(
            ts.joint_position, ts.joint_velocity, self._ramp, *self._limits, sel,
            np.zeros(sel.size), lower, upper,
        )  # fmt: skip
        return (self._A_limits if limit_rows is None else self._A_limits[sel]), lower, upper

    def joint_limit_rows_within(
        self, ts: TaskState, w: np.ndarray, margin: float, exclude=None
    ) -> np.ndarray:
        """Indices of the rows of :meth:`joint_limit_rows` whose joint ``w`` brings within
        ``margin`` of a limit (a negative margin: beyond it by more than ``−margin``),
        ``exclude`` (indices) left out."""
        q_min, q_max = self._limits
        return _limit_rows_within(
            self.Psi_p, np.reshape(w, (self.C, self.nv)), ts.joint_position, ts.joint_velocity,
            self._ramp, q_min, q_max, float(margin),
            self._no_rows if exclude is None else np.asarray(exclude, dtype=np.int64),
        )  # fmt: skip

    def build(self, hk: HorizonKinematics, ts: TaskState, limit_rows=None) -> QPData:
        """Assemble the QP for the current tick.

        Args:
            limit_rows: indices of the joint-limit rows (16) to include (all if None); see
                :meth:`joint_limit_rows`. The controller adds the rows of joints near their
                limits and re-solves if an omitted row is violated, so (16) holds exactly.

        BLAS runs on one thread here (see :func:`jis_gym.mpc.qp.blas_threads`): at these
        sizes a second thread gains little and, on a loaded machine, costs milliseconds.
        """
        with blas_threads(1):
            return self._build(hk, ts, limit_rows)

    def _build(self, hk: HorizonKinematics, ts: TaskState, limit_rows) -> QPData:
        H = self._H
        H[:] = self._H_constant
        g = np.zeros(self.n)
        for mask, Psi, J, e, w, rows in self._cost_groups(hk, ts):
            self._add_group(H, g, mask, Psi, J, e, w, rows)
        cons = self._constraints(hk, ts, limit_rows)
        if self.tracking != "feasibility":
            # Ablation: ZMP tracks the moving-box centre over i = 0..C−1.
            for Z, r in self._zmp_tracking(cons, ts):
                H += self._w_zmp * (Z.T @ Z)
                g += self._w_zmp * (Z.T @ r)
        A_eq, b_eq, A_in, lower, upper = cons[:5]
        return QPData(H=H, g=g, A_eq=A_eq, b_eq=b_eq, A_in=A_in, l=lower, u=upper)

    def build_reduced(
        self, hk: HorizonKinematics, ts: TaskState, limit_rows=None, rank_tol: float = 1e-9,
        reuse: ReducedQP | None = None,
    ) -> ReducedQP | None:  # fmt: skip
        """The QP of :meth:`build` with its block-local equality rows eliminated.

        Same minimiser as :meth:`build` (``w* = w_p + Z y*``, see
        :func:`reduce_block_equalities`), but the cost is assembled directly in ``y``: every
        task Jacobian ``J^i`` becomes ``J^i Z_i`` and its drift ``J̇^i ν̄^i`` gains
        ``J^i w_p^i``, so the ``C nv × C nv`` Hessian is never formed. None when nothing can
        be eliminated (or a block's rows are rank deficient); then use :meth:`build`.

        ``reuse``: a ReducedQP built from the same ``hk`` and ``ts`` (only ``limit_rows``
        differ): its cost, equalities and ``Z`` are kept, only the inequalities are rebuilt
        (from its per-sample products, only the joint-limit rows).
        """
        with blas_threads(1):
            if reuse is not None:
                return self._rebuild_inequalities(reuse, hk, ts, limit_rows)
            return self._build_reduced(hk, ts, limit_rows, rank_tol)

    def _rebuild_inequalities(self, reuse: ReducedQP, hk, ts, limit_rows) -> ReducedQP:
        if reuse.products is not None and self._limits is not None:
            # Only the joint-limit rows change: rebuild them from the kept products.
            G, pattern = reuse.products
            sel = self._limit_selection(limit_rows)
            A_lim, shift = np.empty((sel.size, pattern.columns.size)), np.empty(sel.size)
            _constraint_rows(
                G, False, np.empty((0, self.C, pattern.kz + 1)), self.maps.Phi_u, self.maps.M,
                self._inv_mg_constant, self.Psi_p, sel, pattern.columns, pattern.sample, A_lim,
                shift,
            )  # fmt: skip
            lo_lim, up_lim = np.empty(sel.size), np.empty(sel.size)
            _limit_bounds(
                ts.joint_position, ts.joint_velocity, self._ramp, *self._limits, sel, shift,
                lo_lim, up_lim,
            )  # fmt: skip
            m_z = 2 * self.C
            old = reuse.data
            data = QPData(
                H=old.H, g=old.g, A_eq=old.A_eq, b_eq=old.b_eq,
                A_in=np.concatenate([old.A_in[:m_z], A_lim]),
                l=np.concatenate([old.l[:m_z], lo_lim]),
                u=np.concatenate([old.u[:m_z], up_lim]),
            )  # fmt: skip
            return ReducedQP(data, reuse.w_p, reuse.Z, reuse.valid, reuse.products)
        _, _, A_in, lower, upper = self._constraints(hk, ts, limit_rows)[:5]
        AZ, shift = self._project(A_in, reuse.Z, reuse.w_p, reuse.valid)
        data = dataclasses.replace(reuse.data, A_in=AZ, l=lower - shift, u=upper - shift)
        return ReducedQP(data, reuse.w_p, reuse.Z, reuse.valid)

    def _limit_selection(self, limit_rows) -> np.ndarray:
        """Indices of the joint-limit rows (16) in the QP (all when ``limit_rows`` is None)."""
        if limit_rows is None:
            return np.arange(self.C * self.nj)
        return np.asarray(limit_rows, dtype=int)

    def _project(self, A, Z, w_p, valid):
        """``(A Z, A w_p)`` for rows ``A`` (``m × C nv``), kept columns only."""
        C, nv, kz = self.C, self.nv, Z.shape[2]
        m = A.shape[0]
        AZ = np.empty((m, C * kz))
        np.matmul(A.reshape(m, C, nv).transpose(1, 0, 2), Z,
                  out=AZ.reshape(m, C, kz).transpose(1, 0, 2))  # fmt: skip
        if valid.size < C * kz:
            AZ = AZ.take(valid, axis=1)
        return AZ, A @ w_p

    def _build_reduced(self, hk, ts, limit_rows, rank_tol) -> ReducedQP | None:
        """:meth:`build_reduced` from the per-sample products ``G^i = [J^i; S] [Z_i | w_p^i]``.

        Every cost and constraint row is a combination ``Σ_i c_i X^i ν̇^i`` of per-sample rows
        ``X^i`` (task Jacobians, ``S = [0 I]``) with coefficients from ``Ψ``, ``M``, ``Φ_u``
        (eq. 7-16): projecting ``X^i`` on ``Z_i`` (and applying it to ``w_p^i``) once per
        sample and then combining gives ``A Z`` and ``A w_p`` without forming any
        ``C nv``-wide row. The row layout of (17) and the null-space bookkeeping are those
        of the contact pattern (:meth:`ContactRows.layout
        <jis_gym.mpc.contact_rows.ContactRows.layout>`, cached); the loops over rows and
        samples are compiled (:func:`_contact_null_spaces`, :func:`_cost_gradient`,
        :func:`_masked_hessian`, :func:`_constraint_rows`).
        """
        C, nv, nj = self.C, self.nv, self.nj
        layout = self._contact.layout(ts, self._pattern_for)
        pattern = layout.pattern
        if pattern is None:
            return None
        E_rows, b_rows = self._contact.local_rows(layout, hk, ts)
        ns = pattern.null_spaces_rows(E_rows, b_rows, rank_tol)
        if ns is None:
            return None
        Z, w_p = ns
        kz = pattern.kz
        Zw = np.empty((C, nv, kz + 1))
        Zw[:, :, :kz] = Z
        Zw[:, :, kz] = w_p.reshape(C, nv)
        # G (C, m_g, kz + 1): rows of sample i, torso 0:3, soles 3:15, CoM z 15, joints
        # 16:16+nj (S Z_i, the selector rows of X are constant), angular momentum, CoM x, y;
        # their last column X^i w_p^i.
        X = self._X
        X[:, 0:3] = hk.torso_jacobian
        X[:, 3:15] = hk.foot_jacobian.reshape(C, 12, nv)
        X[:, 15] = hk.com_jacobian[:, 2]
        X[:, 16 + nj : 19 + nj] = hk.momentum_jacobian
        X[:, 19 + nj :] = hk.com_jacobian[:, :2]
        G = np.matmul(X, Zw)
        Gv = G.take(pattern.g_index)  # (m_g, n_r): the rows on the variables y
        n_r = Gv.shape[1]

        # Cost: r_g = (Ψ_g ⊗ J)(w_p + Z y) + e_g per group (position: rows 0:16+nj, eq. 8;
        # velocity: 16:19+nj, eq. 9; feasibility: the CoM x, y rows, Section VI-B).
        g = np.empty(n_r)
        l_ref = ts.angular_momentum_reference
        _cost_gradient(
            G, pattern.columns, pattern.sample, self._Psi_groups, self._W_groups, self._ramp,
            self._f_ramp[:, 0], self.maps.alpha,
            self._task_values(ts.torso_pose, ts.foot_pose, ts.com, ts.joint_position),
            self._task_values(ts.torso_velocity, ts.foot_velocity, ts.com_velocity,
                              ts.joint_velocity), ts.torso_reference,
            ts.foot_reference.reshape(C, 12), float(ts.com_height), ts.joint_reference,
            ts.angular_momentum, self._no_momentum_reference if l_ref is None else l_ref,
            ts.f_centre, ts.com[:2], ts.com_velocity[:2], self._horizon_drifts(hk), g,
        )  # fmt: skip
        # Hessian: Σ_g ((J Z)ᵀ W_g (J Z)) ∘ ((Ψ_gᵀΨ_g) ⊗ 1) + w_a I (Z_iᵀ Z_i = I), its
        # terms grouped by mask (see __init__).
        K = self._gram_buffer(n_r)  # K[t]: upper triangle of the Gram matrix, F order
        Gv *= self._hessian_sqrt_weights[:, None]  # (Gv: a copy, read by the Hessian only)
        for t, (rows, _) in enumerate(self._hessian_terms):
            _dsyrk(1.0, Gv[rows].T, trans=0, lower=0, c=K[t].T, overwrite_c=1)
        H = np.empty((n_r, n_r))
        _masked_hessian(K, self._hessian_masks, pattern.starts, self._w_acc, H)

        # Constraints: stability (15), the contact rows (17) that are not eliminated, ZMP
        # (12), joint limits (16); their rows on y and values at w_p.
        m_d = layout.dense_rows
        m_eq = 2 + m_d
        sel = self._no_rows if self._limits is None else self._limit_selection(limit_rows)
        m = m_eq + 2 * C + sel.size
        # The contact rows over several samples, Σ_{i<j} c_i J_sf^i ν̇^i: sole rows of G.
        R_dense = layout.dense_coefficients[:, :, None] * G[:, layout.dense_g_rows].transpose(
            1, 0, 2
        )
        M, inv_mg = self.zmp_coefficients(hk)
        AZ, shift = np.empty((m, n_r)), np.empty(m)
        _constraint_rows(
            G, True, R_dense, self.maps.Phi_u, M, self.inv_mg_samples(inv_mg), self.Psi_p, sel,
            pattern.columns, pattern.sample, AZ, shift,
        )  # fmt: skip

        # Right-hand sides and bounds, less the rows' values at w_p (:meth:`_constraint_rhs`).
        b_eq = np.empty(m_eq)
        self._contact.dense_rhs(layout, hk, ts, b_eq[2:])
        m_in = m - m_eq
        lower, upper = np.empty(m_in), np.empty(m_in)
        zmp_const = np.empty((2, C))
        self._constraint_rhs(hk, ts, (M, inv_mg), sel, shift, b_eq, lower, upper, zmp_const)
        if self.tracking != "feasibility":
            # Ablation: ZMP tracks the box centre; its rows are those of (12), projected.
            for axis in range(2):
                rows = slice(m_eq + axis * C, m_eq + (axis + 1) * C)
                Zr, r = AZ[rows], zmp_const[axis] - ts.zmp_centre[axis] + shift[rows]
                H += self._w_zmp * (Zr.T @ Zr)
                g += self._w_zmp * (Zr.T @ r)
        H.setflags(write=False)  # kept by the re-solves (_rebuild_inequalities), factored once
        data = QPData(H=H, g=g, A_eq=AZ[:m_eq], b_eq=b_eq, A_in=AZ[m_eq:], l=lower, u=upper)
        return ReducedQP(data, w_p, Z, pattern.valid, (G, pattern))

    def _gram_buffer(self, n_r: int) -> np.ndarray:
        """``(4, n_r, n_r)`` work array of the Gram matrices of :meth:`_build_reduced`, kept
        from tick to tick (n_r changes with the contact pattern only)."""
        if self._gram.shape[1] != n_r:
            self._gram = np.empty((4, n_r, n_r))
        return self._gram

    @staticmethod
    def _task_values(torso, feet, com, joints) -> np.ndarray:
        """``(16 + nj,)`` position-group task rows (torso, soles, CoM z, joints) of the
        given values (the current ones or their rates)."""
        return np.concatenate([torso, feet.reshape(12), com[2:3], joints])

    def inv_mg_samples(self, inv_mg) -> np.ndarray:
        """``1 / (m (g + z̄̈_i))`` per sample (``(C,)``), from the second item of
        :meth:`zmp_coefficients` (the scalar ``1 / (m g)`` with the constant height)."""
        if isinstance(inv_mg, float):
            return self._inv_mg_constant
        return np.asarray(inv_mg, dtype=float)

    def _horizon_drifts(self, hk: HorizonKinematics) -> np.ndarray:
        """``(C, m_g)`` drifts ``J̇^i ν̄^i`` of the task rows of ``G`` (0 for the joints)."""
        nj = self.nj
        D = self._D
        D[:, 0:3] = hk.torso_drift
        D[:, 3:15] = hk.foot_drift.reshape(self.C, 12)
        D[:, 15] = hk.com_drift[:, 2]
        D[:, 16 + nj : 19 + nj] = hk.momentum_drift
        D[:, 19 + nj :] = hk.com_drift[:, :2]
        return D

    def _pattern_for(self, owner: np.ndarray) -> _NullSpacePattern | None:
        """The :class:`_NullSpacePattern` of one-sample contact rows of samples ``owner``,
        with the gather of the task rows of ``G`` on its kept columns (cached: the contact
        pattern changes a few times per step)."""
        key = owner.tobytes()
        if key in self._pattern_cache:
            return self._pattern_cache[key]
        pattern = _NullSpacePattern.of(owner, self.C, self.nv)
        if pattern is not None:
            # Flat indices in G (C, m_g, kz + 1) of the rows on the variables y (m_g, n_r).
            width = pattern.kz + 1
            first = pattern.sample * (self._m_g * width) + (pattern.columns % width)
            pattern.g_index = first[None, :] + width * np.arange(self._m_g)[:, None]
        if len(self._pattern_cache) > 256:
            self._pattern_cache.clear()
        self._pattern_cache[key] = pattern
        return pattern

    def _residuals(self, hk: HorizonKinematics, ts: TaskState):
        """Residuals ``e`` (``(C, m)``) at ``w = 0`` of the position, velocity and
        feasibility groups of :meth:`_cost_groups` (the last one None with ZMP tracking)."""
        C, nj = self.C, self.nj
        # Position-level tasks (eq. 8): residual e_j = r^0 + j δ ṙ^0 + (Ψ d)_j − r_d^j.
        d_p = self._d_p
        d_p[:, 0:3] = hk.torso_drift
        d_p[:, 3:15] = hk.foot_drift.reshape(C, 12)
        d_p[:, 15] = hk.com_drift[:, 2]
        r0, rdot0 = np.empty(16 + nj), np.empty(16 + nj)
        r0[0:3], rdot0[0:3] = ts.torso_pose, ts.torso_velocity
        r0[3:15], rdot0[3:15] = ts.foot_pose.reshape(12), ts.foot_velocity.reshape(12)
        r0[15], rdot0[15] = ts.com[2], ts.com_velocity[2]
        r0[16:], rdot0[16:] = ts.joint_position, ts.joint_velocity
        r_des = np.empty((C, 16 + nj))
        r_des[:, 0:3] = ts.torso_reference
        r_des[:, 3:15] = ts.foot_reference.reshape(C, 12)
        r_des[:, 15] = ts.com_height
        r_des[:, 16:] = ts.joint_reference
        e_p = r0 + self._ramp[:, None] * rdot0 + self.Psi_p @ d_p - r_des

        # Velocity-level tasks: joint velocities and angular momentum (eq. 9).
        d_v = self._d_v
        d_v[:, nj:] = hk.momentum_drift
        v0 = np.empty(nj + 3)
        v0[:nj], v0[nj:] = ts.joint_velocity, ts.angular_momentum
        e_v = v0 + self.Psi_v @ d_v
        if ts.angular_momentum_reference is not None:
            e_v[:, nj:] -= ts.angular_momentum_reference

        e_f = None
        if self.tracking == "feasibility":
            # ‖f^j − f̃^j‖², f^j = α x_c^j + β ẋ_c^j (Section VI).
            x0, xd0 = ts.com[:2], ts.com_velocity[:2]
            f_free = self.maps.alpha * x0 + self._f_ramp * xd0  # (C, 2)
            e_f = f_free + self.Psi_f @ hk.com_drift[:, :2] - ts.f_centre.T
        return e_p, e_v, e_f

    def _cost_groups(self, hk: HorizonKinematics, ts: TaskState):
        """The cost terms ``Σ_j ‖Σ_i Ψ_{ji} J^i ν̇^i + e_j‖²_W`` grouped by ``Ψ``: tuples
        ``(mask, Ψ, J (C, m, nv), e (C, m), w (m,), rows)``; ``rows`` are the task rows whose
        Hessian is not in the constant part (see ``__init__``)."""
        C, nv = self.C, self.nv
        e_p, e_v, e_f = self._residuals(hk, ts)
        J_p = self._J_p
        J_p[:, 0:3] = hk.torso_jacobian
        J_p[:, 3:15] = hk.foot_jacobian.reshape(C, 12, nv)
        J_p[:, 15] = hk.com_jacobian[:, 2]
        groups = [(self._mask_p, self.Psi_p, J_p, e_p, self._w_p, self._rows_p)]
        J_v = self._J_v
        J_v[:, self.nj :] = hk.momentum_jacobian
        groups.append((self._mask_v, self.Psi_v, J_v, e_v, self._w_v, self._rows_v))
        if self.tracking == "feasibility":
            groups.append(
                (self._mask_f, self.Psi_f, hk.com_jacobian[:, :2], e_f, self._w_f, slice(None))
            )
        return groups

    def _constraints(self, hk: HorizonKinematics, ts: TaskState, limit_rows):
        """``(A_eq, b_eq, A_in, l, u, zmp_rows, zmp_const)``: stability (15), contact (17);
        ZMP (12) and joint limits (16)."""
        Jc_xy = hk.com_jacobian[:, :2]  # (C, 2, nv)
        coefficients = self.zmp_coefficients(hk)
        zmp_rows = self._zmp_rows(hk, coefficients)
        # Right-hand side of (15) and bounds of (12) (:meth:`_constraint_rhs`, no shift).
        C = self.C
        b_stab, zmp_const = np.empty(2), np.empty((2, C))
        lower_zmp, upper_zmp = np.empty(2 * C), np.empty(2 * C)
        self._constraint_rhs(
            hk, ts, coefficients, self._no_rows, np.zeros(2 + 2 * C), b_stab, lower_zmp,
            upper_zmp, zmp_const,
        )  # fmt: skip

        # Equalities: stability (15) in x and y, contact (17).
        Phi_u = self.maps.Phi_u
        A_stab = np.zeros((2, self.n))
        for axis in range(2):
            A_stab[axis] = (Phi_u[:, None] * Jc_xy[:, axis]).reshape(-1)
        A_contact, b_contact = self._contact.rows(hk, ts)
        A_eq = np.vstack([A_stab, A_contact])
        b_eq = np.concatenate([b_stab, b_contact])

        # Inequalities: ZMP (12) and joint limits (16).
        A_in, lower, upper = [zmp_rows[0], zmp_rows[1]], [lower_zmp], [upper_zmp]
        if self._limits is not None:
            A_lim, lo_lim, up_lim = self.joint_limit_rows(ts, limit_rows)
            A_in.append(A_lim)
            lower.append(lo_lim)
            upper.append(up_lim)
        return (
            A_eq, b_eq, np.vstack(A_in), np.concatenate(lower), np.concatenate(upper),
            zmp_rows, zmp_const,
        )  # fmt: skip

    def _constraint_rhs(
        self, hk: HorizonKinematics, ts: TaskState, coefficients, limit_rows, shift, b_eq, lower,
        upper, zmp_const,
    ) -> None:  # fmt: skip
        """Right-hand sides and bounds of stability (15), ZMP (12) and the joint-limit rows
        (16) ``limit_rows``, each less ``shift`` (its row's value at ``w_p`` in the reduced
        build, 0 in the full one), into ``b_eq[:2]``, ``lower``, ``upper`` (ZMP x, y, then the
        limits); ``b_eq[2:]`` only loses its shift. ``zmp_const`` ``(2, C)`` gets the free
        response and drift terms of the ZMP (x, y over ``i = 0..C−1``). ``coefficients``: of
        :meth:`zmp_coefficients`. Both builds take these from the one kernel,
        :func:`~jis_gym.mpc.condensed_kernels._constraint_bounds`.

        (15): ``Σ_i Φ_u,i ẍ_c^i`` must equal ``x̃_u^{k+C}`` less the free response
        ``x_c + (1/η + C δ) ẋ_c`` and the drift terms ``Σ_i Φ_u,i ẍ_c,drift^i``. (12): ``X_z
        = Z w + z_const`` with ``z_const = x_c + i δ ẋ_c + M Ẍ_c,drift ∓ l̇_{y,x},drift /
        (m g)`` (:meth:`_zmp_rows`). (16): the limits less ``q_j^0 + j δ q̇_j^0``.
        """
        M, inv_mg = coefficients
        q_min, q_max = self._limits if self._limits is not None else (ts.joint_position,) * 2
        _constraint_bounds(
            ts.com[:2], ts.com_velocity[:2], ts.dcm_tail, self._tail_gain, self.maps.Phi_u, M,
            self.inv_mg_samples(inv_mg), hk.com_drift, hk.momentum_drift, self._ramp0,
            ts.zmp_min, ts.zmp_max, ts.joint_position, ts.joint_velocity, self._ramp, q_min,
            q_max, limit_rows, shift, b_eq, lower, upper, zmp_const,
        )  # fmt: skip

    @staticmethod
    def _zmp_tracking(cons, ts: TaskState):
        """Ablation ``tracking="zmp"``: rows ``Z`` and offsets ``r`` of ``ZMP − box centre``."""
        zmp_rows, zmp_const = cons[5], cons[6]
        return [(zmp_rows[axis], zmp_const[axis] - ts.zmp_centre[axis]) for axis in range(2)]

    # ------------------------------------------------------------ constraints
    #: Lower bound on ``(g + z̄̈_i) / g`` in the auxiliary ZMP rows: an auxiliary trajectory
    #: falling faster than 0.9 g (a failed plan) must not flip or blow up their coefficients.
    MIN_VERTICAL_LOAD = 0.1

    def zmp_coefficients(self, hk: HorizonKinematics):
        """``(M, 1 / (m (g + z̄̈)))`` of the ZMP rows: ``X_z = M Ẍ_c + M_l L̇ + μ``.

        ``"constant"``: ``M`` of eq. (11) (diagonal ``−1/η²``) and the scalar ``1/(m g)``
        of eq. (10). ``"auxiliary"``: eq. (6) linearised about the auxiliary trajectory,
        diagonal ``−z̄_i / (g + z̄̈_i)`` and ``1 / (m (g + z̄̈_i))`` per sample (``(C,)``);
        with ``z̄_i = z_c`` and ``z̄̈_i = 0`` it is (10) exactly.
        """
        if self.zmp_height == "constant":
            return self.maps.M, self._inv_mg
        load = np.maximum(
            self.gravity + hk.com_height_acceleration, self.MIN_VERTICAL_LOAD * self.gravity
        )
        M = self.maps.M.copy()
        diag = np.arange(self.C)
        M[diag, diag] = -hk.com_height / load
        return M, 1.0 / (self.mass * load)

    def _zmp_rows(self, hk: HorizonKinematics, coefficients):
        """ZMP (10-11) along x and y: the rows ``Z`` of ``X_z = Z w + z_const`` over
        ``i = 0..C−1`` (``z_const``: :meth:`_constraint_rhs`), ``coefficients`` those of
        :meth:`zmp_coefficients`.

        ``x_z^i = x_c^i − ẍ_c^i / η² − l̇_y^i / (m g)``,
        ``y_z^i = y_c^i − ÿ_c^i / η² + l̇_x^i / (m g)``; with ``zmp_height="auxiliary"``
        ``1/η²`` is ``z̄_i / (g + z̄̈_i)`` and ``m g`` is ``m (g + z̄̈_i)`` (eq. 6).
        """
        C, nv = self.C, self.nv
        M, inv_mg = coefficients
        inv_mg_col = np.reshape(inv_mg, (-1, 1))
        diag = np.arange(C)
        rows = []
        for axis, (l_axis, sign) in enumerate(((1, -1.0), (0, 1.0))):
            Jc = hk.com_jacobian[:, axis]  # (C, nv)
            Z = M[:, :, None] * Jc[None, :, :]  # (C, C, nv)
            # Angular-momentum term on the diagonal blocks (M_l = ∓ I / (m g)).
            Z[diag, diag] += sign * inv_mg_col * hk.momentum_jacobian[:, l_axis]
            rows.append(Z.reshape(C, C * nv))
        return rows
