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
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from jis_gym.mpc.config import ZMP_HEIGHTS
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
    def allocate(cls, control_steps: int, nv: int) -> HorizonKinematics:
        C = control_steps
        return cls(
            np.zeros((C, 3, nv)), np.zeros((C, 3)), np.zeros((C, 3, nv)), np.zeros((C, 3)),
            np.zeros((C, 2, 6, nv)), np.zeros((C, 2, 6)), np.zeros((C, 3, nv)), np.zeros((C, 3)),
            np.zeros(C), np.zeros(C),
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
        position rows of :meth:`_touchdown_rows` (not in the paper; off by default);
        zmp_height: ``"constant"`` (eq. 10) or ``"auxiliary"`` (eq. 6 about the auxiliary
        trajectory), see :meth:`zmp_coefficients`.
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
            self._limits_tiled = (np.tile(self._limits[0], C), np.tile(self._limits[1], C))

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
        # Reduced build (:meth:`build_reduced`): per-sample rows X^i of the tasks that are
        # not joint rows — torso (3), soles (12), CoM z, angular momentum (3), CoM x, y —
        # and the null-space patterns (with their Hessian masks) by contact pattern.
        self._X = np.zeros((C, 21, nv))
        self._sw = (np.sqrt(self._w_p), np.sqrt(self._w_v), np.sqrt(self._w_f))
        self._pattern_cache: dict = {}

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

    def joint_limit_rows(self, ts: TaskState, w: np.ndarray | None = None):
        """Joint positions (16) over the horizon and their bounds, one row per (j, joint).

        Returns:
            ``(A, lower, upper, q)``: rows ``A`` (``C n × C nv``), bounds on ``A w``, and the
            predicted positions ``q`` for ``w`` (the free response when ``w`` is None).
        """
        q_free = (ts.joint_position + self._ramp[:, None] * ts.joint_velocity).reshape(-1)
        lower = self._limits_tiled[0] - q_free
        upper = self._limits_tiled[1] - q_free
        q = q_free if w is None else q_free + self.joint_limit_product(w)
        return self._A_limits, lower, upper, q

    def joint_limit_product(self, w: np.ndarray) -> np.ndarray:
        """``A w`` for the rows ``A`` of :meth:`joint_limit_rows`: ``Σ_i Ψ_{ji} u^i``."""
        return (self.Psi_p @ np.reshape(w, (self.C, self.nv))[:, 6:]).reshape(-1)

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
            R = self._limit_products(G, sel)
            A_lim = R.reshape(sel.size, -1).take(pattern.columns, axis=1)
            shift = R[:, :, pattern.kz].sum(axis=1)
            _, lo_lim, up_lim, _ = self.joint_limit_rows(ts)
            m_z = 2 * self.C
            old = reuse.data
            data = dataclasses.replace(
                old, A_in=np.vstack([old.A_in[:m_z], A_lim]),
                l=np.concatenate([old.l[:m_z], lo_lim[sel] - shift]),
                u=np.concatenate([old.u[:m_z], up_lim[sel] - shift]),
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

    def _limit_products(self, G, sel, out=None) -> np.ndarray:
        """Joint-limit rows (16) ``(j, r)`` on G's layout: ``Σ_i Ψ_{ji} (S Z_i)_r``."""
        j, r = np.divmod(sel, self.nj)
        return np.multiply(self.Psi_p[j][:, :, None], G[16 + r], out=out)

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
        """:meth:`build_reduced` from the per-sample products ``[J^i; S] [Z_i | w_p^i]``.

        Every cost and constraint row is a combination ``Σ_i c_i X^i ν̇^i`` of per-sample rows
        ``X^i`` (task Jacobians, ``S = [0 I]``) with coefficients from ``Ψ``, ``M``, ``Φ_u``
        (eq. 7-16): projecting ``X^i`` on ``Z_i`` (and applying it to ``w_p^i``) once per
        sample and then combining gives ``A Z`` and ``A w_p`` without forming any
        ``C nv``-wide row.
        """
        C, nv, nj = self.C, self.nv, self.nj
        groups = self._contact_groups(hk, ts)
        local = [grp for grp in groups if grp[0] >= 0]
        if not local:
            return None
        pattern = self._pattern(local)
        if pattern is None:
            return None
        ns = pattern.null_spaces(
            np.concatenate([E for _, E, _ in local]), np.concatenate([b for _, _, b in local]),
            rank_tol,
        )  # fmt: skip
        if ns is None:
            return None
        Z, w_p = ns
        kz = pattern.kz
        Zw = np.empty((C, nv, kz + 1))
        Zw[:, :, :kz] = Z
        Zw[:, :, kz] = w_p.reshape(C, nv)
        X = self._X
        X[:, 0:3] = hk.torso_jacobian
        X[:, 3:15] = hk.foot_jacobian.reshape(C, 12, nv)
        X[:, 15] = hk.com_jacobian[:, 2]
        X[:, 16:19] = hk.momentum_jacobian
        X[:, 19:21] = hk.com_jacobian[:, :2]
        # G (rows, i, kz + 1): position tasks 0:16, joints 16:16+nj (S Z_i: rows of Z_i),
        # angular momentum, CoM x, y; last column X^i w_p^i.
        m_g = 21 + nj
        G = np.empty((m_g, C, kz + 1))
        XZ = np.matmul(X, Zw)
        G[:16] = XZ[:, :16].transpose(1, 0, 2)
        G[16 : 16 + nj] = Zw[:, 6:].transpose(1, 0, 2)
        G[16 + nj :] = XZ[:, 16:].transpose(1, 0, 2)
        Gv = G.reshape(m_g, -1).take(pattern.columns, axis=1)  # (m_g, n_r)
        Gw = G[:, :, kz]  # (m_g, C)

        # Cost: r = (Ψ ⊗ J)(w_p + Z y) + e, Jacobians J Z, residual e + Ψ (J w_p); the
        # position group is rows 0:16+nj of G, the velocity group 16:19+nj.
        e_p, e_v, e_f = self._residuals(hk, ts)
        sw_p, sw_v, sw_f = self._sw
        cost = [(self.Psi_p, slice(0, 16 + nj), e_p, sw_p),
                (self.Psi_v, slice(16, 19 + nj), e_v, sw_v)]  # fmt: skip
        if self.tracking == "feasibility":
            cost.append((self.Psi_f, slice(19 + nj, 21 + nj), e_f, sw_f))
        H = None
        coef = np.zeros((m_g, C))  # gradient: Σ_groups √w Ψᵀ(√w e) per row and sample
        for (Psi, rows, e, sw), mask in zip(cost, pattern.masks, strict=False):
            e = e + Psi @ Gw[rows].T
            A = Gv[rows] * sw[:, None]
            K = A.T @ A
            K *= mask
            if H is None:
                H = K
            else:
                H += K
            coef[rows] += (Psi.T @ (e * sw)).T * sw[:, None]
        n_r = H.shape[0]
        H.flat[:: n_r + 1] += self._w_acc  # Z_iᵀ Z_i = I
        g = np.einsum("rn,rn->n", Gv, coef[:, pattern.sample])

        # Constraints on G's layout: stability (15), the contact rows (17) that are not
        # eliminated, ZMP (12), joint limits (16); then A Z, A w_p.
        dense = [grp for grp in groups if grp[0] < 0]
        m_d = sum(b.size for _, _, b in dense)
        m_eq = 2 + m_d
        sel = None if self._limits is None else self._limit_selection(limit_rows)
        m = m_eq + 2 * C + (0 if sel is None else sel.size)
        Rw = np.empty((m, C, kz + 1))
        Gc, Gm = G[19 + nj :], G[16 + nj : 19 + nj]
        np.multiply(self.maps.Phi_u[None, :, None], Gc, out=Rw[:2])
        if dense:
            A_d = np.concatenate([A for _, A, _ in dense]).reshape(m_d, C, nv).transpose(1, 0, 2)
            np.matmul(A_d, Zw, out=Rw[2:m_eq].transpose(1, 0, 2))
        diag = np.arange(C)
        M, inv_mg = self.zmp_coefficients(hk)
        inv_mg_col = np.reshape(inv_mg, (-1, 1))
        for axis, (l_axis, sign) in enumerate(((1, -1.0), (0, 1.0))):
            Zr = Rw[m_eq + axis * C : m_eq + (axis + 1) * C]
            np.multiply(M[:, :, None], Gc[axis][None], out=Zr)
            Zr[diag, diag] += sign * inv_mg_col * Gm[l_axis]
        if sel is not None:
            self._limit_products(G, sel, out=Rw[m_eq + 2 * C :])
        AZ = Rw.reshape(m, -1).take(pattern.columns, axis=1)
        shift = Rw[:, :, kz].sum(axis=1)

        x0, xd0 = ts.com[:2], ts.com_velocity[:2]
        b_eq = np.concatenate([self._stability_rhs(hk, ts)] + [b for _, _, b in dense])
        zmp_const = self._zmp_consts(hk, x0, xd0, (M, inv_mg))
        lower = [ts.zmp_min[0] - zmp_const[0], ts.zmp_min[1] - zmp_const[1]]
        upper = [ts.zmp_max[0] - zmp_const[0], ts.zmp_max[1] - zmp_const[1]]
        if sel is not None:
            _, lo_lim, up_lim, _ = self.joint_limit_rows(ts)
            lower.append(lo_lim[sel])
            upper.append(up_lim[sel])
        lower, upper = np.concatenate(lower), np.concatenate(upper)
        if self.tracking != "feasibility":
            # Ablation: ZMP tracks the box centre; its rows are those of (12), projected.
            for axis in range(2):
                rows = slice(m_eq + axis * C, m_eq + (axis + 1) * C)
                Zr, r = AZ[rows], zmp_const[axis] - ts.zmp_centre[axis] + shift[rows]
                H += self._w_zmp * (Zr.T @ Zr)
                g += self._w_zmp * (Zr.T @ r)
        data = QPData(
            H=H, g=g, A_eq=AZ[:m_eq], b_eq=b_eq - shift[:m_eq], A_in=AZ[m_eq:],
            l=lower - shift[m_eq:], u=upper - shift[m_eq:],
        )  # fmt: skip
        return ReducedQP(data, w_p, Z, pattern.valid, (G, pattern))

    def _pattern(self, local) -> _NullSpacePattern | None:
        """The :class:`_NullSpacePattern` of the one-sample contact rows ``local``, with the
        masks ``(ΨᵀΨ) ⊗ 1`` of each cost group on its kept columns (cached: the contact
        pattern changes a few times per step)."""
        key = tuple((owner, b.size) for owner, _, b in local)
        if key in self._pattern_cache:
            return self._pattern_cache[key]
        owner = np.concatenate([np.full(b.size, i) for i, _, b in local])
        pattern = _NullSpacePattern.of(owner, self.C, self.nv)
        if pattern is not None:
            # ((ΨᵀΨ) ⊗ 1) on the kept columns: entry (a, b) is (ΨᵀΨ) at their samples.
            P = [self.Psi_p, self.Psi_v] + ([self.Psi_f] if self.tracking == "feasibility" else [])
            ix = np.ix_(pattern.sample, pattern.sample)
            pattern.masks = [(Psi.T @ Psi)[ix] for Psi in P]
        if len(self._pattern_cache) > 64:
            self._pattern_cache.clear()
        self._pattern_cache[key] = pattern
        return pattern

    def _residuals(self, hk: HorizonKinematics, ts: TaskState):
        """Residuals ``e`` (``(C, m)``) at ``w = 0`` of the position, velocity and
        feasibility groups of :meth:`_cost_groups` (the last one None with ZMP tracking)."""
        C = self.C
        # Position-level tasks (eq. 8): residual e_j = r^0 + j δ ṙ^0 + (Ψ d)_j − r_d^j.
        d_p = np.concatenate(
            [hk.torso_drift, hk.foot_drift.reshape(C, 12), hk.com_drift[:, 2:3],
             np.zeros((C, self.nj))], axis=1,
        )  # fmt: skip
        r0 = np.concatenate(
            [ts.torso_pose, ts.foot_pose.reshape(12), [ts.com[2]], ts.joint_position]
        )
        rdot0 = np.concatenate(
            [ts.torso_velocity, ts.foot_velocity.reshape(12), [ts.com_velocity[2]],
             ts.joint_velocity]
        )  # fmt: skip
        r_des = np.empty((C, 16 + self.nj))
        r_des[:, 0:3] = ts.torso_reference
        r_des[:, 3:15] = ts.foot_reference.reshape(C, 12)
        r_des[:, 15] = ts.com_height
        r_des[:, 16:] = ts.joint_reference
        e_p = r0 + self._ramp[:, None] * rdot0 + self.Psi_p @ d_p - r_des

        # Velocity-level tasks: joint velocities and angular momentum (eq. 9).
        d_v = np.concatenate([np.zeros((C, self.nj)), hk.momentum_drift], axis=1)
        v0 = np.concatenate([ts.joint_velocity, ts.angular_momentum])
        e_v = v0 + self.Psi_v @ d_v
        if ts.angular_momentum_reference is not None:
            e_v[:, self.nj :] -= ts.angular_momentum_reference

        e_f = None
        if self.tracking == "feasibility":
            # ‖f^j − f̃^j‖², f^j = α x_c^j + β ẋ_c^j (Section VI).
            a, b = self.maps.alpha, self.maps.beta
            x0, xd0 = ts.com[:2], ts.com_velocity[:2]
            f_free = a * x0 + (a * self._ramp[:, None] + b) * xd0  # (C, 2)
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

    def _constraints(self, hk: HorizonKinematics, ts: TaskState, limit_rows, split=False):
        """``(A_eq, b_eq, A_in, l, u, zmp_rows, zmp_const)``: stability (15), contact (17);
        ZMP (12) and joint limits (16). ``split``: ``A_eq`` has the rows that involve more
        than one sample only, and an 8th item lists the others, ``(owner, E, b)``."""
        Jc_xy = hk.com_jacobian[:, :2]  # (C, 2, nv)
        x0, xd0 = ts.com[:2], ts.com_velocity[:2]
        zmp_rows, zmp_const = self._zmp_rows(hk, x0, xd0)

        # Equalities: stability (15) in x and y, contact (17).
        Phi_u = self.maps.Phi_u
        A_stab = np.zeros((2, self.n))
        for axis in range(2):
            A_stab[axis] = (Phi_u[:, None] * Jc_xy[:, axis]).reshape(-1)
        b_stab = self._stability_rhs(hk, ts)
        if split:
            groups = self._contact_groups(hk, ts)
            local = [grp for grp in groups if grp[0] >= 0]
            dense = [grp for grp in groups if grp[0] < 0]
            A_eq = np.vstack([A_stab] + [A for _, A, _ in dense])
            b_eq = np.concatenate([b_stab] + [b for _, _, b in dense])
        else:
            A_contact, b_contact = self._contact_rows(hk, ts)
            A_eq = np.vstack([A_stab, A_contact])
            b_eq = np.concatenate([b_stab, b_contact])

        # Inequalities: ZMP (12) and joint limits (16).
        A_in = [zmp_rows[0], zmp_rows[1]]
        lower = [ts.zmp_min[0] - zmp_const[0], ts.zmp_min[1] - zmp_const[1]]
        upper = [ts.zmp_max[0] - zmp_const[0], ts.zmp_max[1] - zmp_const[1]]
        if self._limits is not None:
            A_lim, lo_lim, up_lim, _ = self.joint_limit_rows(ts)
            if limit_rows is not None:
                A_lim, lo_lim, up_lim = A_lim[limit_rows], lo_lim[limit_rows], up_lim[limit_rows]
            A_in.append(A_lim)
            lower.append(lo_lim)
            upper.append(up_lim)
        out = (
            A_eq, b_eq, np.vstack(A_in), np.concatenate(lower), np.concatenate(upper),
            zmp_rows, zmp_const,
        )  # fmt: skip
        return out + (local,) if split else out

    def _stability_rhs(self, hk: HorizonKinematics, ts: TaskState) -> np.ndarray:
        """Right-hand side of the stability constraint (15) in x and y: ``Σ_i Φ_u,i ẍ_c^i``
        must equal ``x̃_u^{k+C}`` minus the free response and the drift terms."""
        x0, xd0 = ts.com[:2], ts.com_velocity[:2]
        phi = x0 + (1.0 / self.maps.eta + self.C * self.dt) * xd0
        return ts.dcm_tail[:2] - phi - self.maps.Phi_u @ hk.com_drift[:, :2]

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
            return self.maps.M, 1.0 / self.mg
        load = np.maximum(
            self.gravity + hk.com_height_acceleration, self.MIN_VERTICAL_LOAD * self.gravity
        )
        M = self.maps.M.copy()
        diag = np.arange(self.C)
        M[diag, diag] = -hk.com_height / load
        return M, 1.0 / (self.mass * load)

    def _zmp_rows(self, hk: HorizonKinematics, x0, xd0):
        """ZMP (10-11) along x and y: ``X_z = Z w + z_const`` over ``i = 0..C−1``.

        ``x_z^i = x_c^i − ẍ_c^i / η² − l̇_y^i / (m g)``,
        ``y_z^i = y_c^i − ÿ_c^i / η² + l̇_x^i / (m g)``; with ``zmp_height="auxiliary"``
        ``1/η²`` is ``z̄_i / (g + z̄̈_i)`` and ``m g`` is ``m (g + z̄̈_i)`` (eq. 6).
        """
        C, nv = self.C, self.nv
        coefficients = self.zmp_coefficients(hk)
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
        return rows, self._zmp_consts(hk, x0, xd0, coefficients)

    def _zmp_consts(self, hk: HorizonKinematics, x0, xd0, coefficients=None) -> list[np.ndarray]:
        """``z_const`` of :meth:`_zmp_rows` for x and y: free response and drift terms."""
        M, inv_mg = self.zmp_coefficients(hk) if coefficients is None else coefficients
        consts = []
        for axis, (l_axis, sign) in enumerate(((1, -1.0), (0, 1.0))):
            mu = x0[axis] + self._ramp0 * xd0[axis]
            consts.append(
                mu + M @ hk.com_drift[:, axis] + sign * inv_mg * hk.momentum_drift[:, l_axis]
            )
        return consts

    def _contact_rows(self, hk: HorizonKinematics, ts: TaskState):
        """Contact (17) rows ``(A, b)`` of :meth:`_contact_groups`, stacked."""
        groups = self._contact_groups(hk, ts)
        if not groups:
            return np.zeros((0, self.n)), np.zeros(0)
        nv = self.nv
        A = np.zeros((sum(b.size for _, _, b in groups), self.n))
        r = 0
        for owner, Ag, b in groups:
            if owner < 0:
                A[r : r + b.size] = Ag
            else:
                A[r : r + b.size, owner * nv : (owner + 1) * nv] = Ag
            r += b.size
        return A, np.concatenate([b for _, _, b in groups])

    def _contact_groups(self, hk: HorizonKinematics, ts: TaskState):
        """Contact (17): ``ṗ_sf^j = 0`` for every foot in contact at ``j = 1..C``.

        ``ṗ^j = ṗ^0 + δ Σ_{i<j} (J^i ν̇^i + J̇^i ν̄^i)``. When the foot is also in contact at
        ``j − 1`` the row reduces to ``J^{j−1} ν̇^{j−1} = −J̇^{j−1} ν̄^{j−1}`` (same set,
        block-sparse); the first sample of a contact keeps the full sum.

        Returns:
            ``[(owner, A, b)]`` in row order: rows that involve sample ``owner`` only have
            ``A`` of shape ``(r, nv)`` (its block); the others ``owner = −1``, ``A (r, C nv)``.
        """
        C, nv, dt = self.C, self.nv, self.dt
        groups = []
        contact = np.asarray(ts.contact, dtype=bool).tolist()  # Python bools: a cheap loop
        neg_drift = -hk.foot_drift
        for foot in range(2):
            # A sole above its footprint now must first touch down at j = 1 (position rows);
            # one constant acceleration cannot also zero its velocity there, so the
            # full-sum velocity row moves to j = 2.
            pending = False
            for j in range(1, C + 1):
                if not contact[j - 1][foot]:
                    pending = False
                    continue
                landing = self.touchdown and j == 1 and ts.airborne[foot]
                if landing or (self.touchdown and j > 1 and not contact[j - 2][foot]):
                    A_land, b_land = self._touchdown_rows(hk, ts, foot, j)
                    if j == 1:
                        groups.append((0, A_land[:, :nv], b_land))
                    else:
                        groups.append((-1, A_land, b_land))
                if landing:
                    if ts.tilted[foot]:
                        # A loaded sole on its edge is seated again by the rows above; it
                        # must not slide or turn meanwhile: x, y and yaw of (17) at j = 1.
                        rows = self._SLIDE
                        b = -ts.foot_velocity[foot, rows] - dt * hk.foot_drift[0, foot, rows]
                        groups.append((0, dt * hk.foot_jacobian[0, foot][rows], b))
                    pending = True
                    continue
                if j > 1 and contact[j - 2][foot] and not pending:
                    groups.append((j - 1, hk.foot_jacobian[j - 1, foot], neg_drift[j - 1, foot]))
                else:
                    b = -ts.foot_velocity[foot] - dt * hk.foot_drift[:j, foot].sum(axis=0)
                    if j == 1:
                        groups.append((0, dt * hk.foot_jacobian[0, foot], b))
                    else:
                        A = np.zeros((6, self.n))
                        A[:, : j * nv] = dt * hk.foot_jacobian[:j, foot].transpose(1, 0, 2).reshape(
                            6, j * nv
                        )
                        groups.append((-1, A, b))
                pending = False
        return groups

    #: Velocity coordinates of (17) kept at j = 1 while a tilted sole is seated again.
    _SLIDE = np.array([0, 1, 5])

    #: Pose coordinates fixed at touch-down: height, roll and pitch of the sole.
    _TOUCHDOWN = np.array([2, 3, 4])

    def _touchdown_rows(self, hk: HorizonKinematics, ts: TaskState, foot: int, j: int):
        """Touch-down: the sole reaches its footprint flat at its first contact sample ``j``.

        The velocity form (17) of the contact constraint keeps a sole still from then on; it
        presumes the position form (2), ``p_sf = footprint``, already holds. With 0.1-s
        samples the swing foot otherwise brakes early and stops above the floor, and the
        moving box shifts the ZMP onto a foot that carries no load. Rows:
        ``r^j = r^0 + j δ ṙ^0 + Σ_{i<j} Ψ_{ji} (J^i ν̇^i + J̇^i ν̄^i) = r_d^j`` for height, roll
        and pitch (eq. 8).
        """
        nv, rows = self.nv, self._TOUCHDOWN
        A = np.zeros((rows.size, self.n))
        psi = self.Psi_p[j - 1, :j]
        A[:, : j * nv] = (
            (psi[:, None, None] * hk.foot_jacobian[:j, foot][:, rows])
            .transpose(1, 0, 2)
            .reshape(rows.size, j * nv)
        )
        free = ts.foot_pose[foot, rows] + j * self.dt * ts.foot_velocity[foot, rows]
        free = free + psi @ hk.foot_drift[:j, foot][:, rows]
        return A, ts.foot_reference[j - 1, foot, rows] - free


# ------------------------------------------------------------ block-local equalities
@dataclass(frozen=True)
class ReducedQP:
    """A :class:`QPData` with its block-local equality rows eliminated.

    ``w = w_p + Z y``: ``Z`` is block diagonal, block ``i`` an orthonormal basis ``Z_i`` of the
    null space of the equality rows that involve block ``i`` only; ``w_p`` satisfies those
    rows. ``data`` is the same QP in ``y`` (fewer variables and rows).

    Attributes:
        Z: ``(nb, block, kz)`` the ``Z_i``, zero-padded to ``kz`` columns.
        valid: ``(nb · kz,)`` indices of the padded columns that are variables of ``y``.
        products: what :meth:`CondensedQP.build_reduced` needs to rebuild the joint-limit
            rows for ``reuse`` (its per-sample products and null-space pattern), or None.
    """

    data: QPData
    w_p: np.ndarray
    Z: np.ndarray
    valid: np.ndarray
    products: tuple | None = field(default=None, repr=False, compare=False)

    def expand(self, y: np.ndarray) -> np.ndarray:
        """``w = w_p + Z y``."""
        nb, block, kz = self.Z.shape
        yp = np.zeros(nb * kz)
        yp[self.valid] = y
        return self.w_p + np.matmul(self.Z, yp.reshape(nb, kz, 1)).reshape(-1)


def reduce_block_equalities(data: QPData, block: int, rank_tol: float = 1e-9):
    """Eliminate the equality rows whose support is one block of ``block`` variables.

    The contact rows (17) of a foot that stays in contact are ``J^{j−1} ν̇^{j−1} = b``: they
    involve sample ``j − 1`` only. Each block's rows ``E_i`` (``k_i × nv``, full row rank) give
    ``ν̇^i = E_i⁺ b_i + Z_i y_i`` with ``Z_i`` an orthonormal null-space basis (QR of
    ``E_iᵀ``), so the QP shrinks by ``Σ k_i`` variables and rows; the remaining rows and the
    Hessian are projected block by block (``Z`` orthonormal: the conditioning of ``H`` is
    kept). The minimiser is the same: ``w* = w_p + Z y*``. Returns None when there is nothing
    to eliminate or a block's rows are rank deficient (the caller then solves ``data``).
    """
    with blas_threads(1):
        return _reduce_block_equalities(data, block, rank_tol)


def _block_null_spaces(A_eq: np.ndarray, b_eq: np.ndarray, block: int, rank_tol: float):
    """``(local, Z, w_p, valid)`` of :func:`reduce_block_equalities`, or None."""
    n = A_eq.shape[1]
    m_eq = A_eq.shape[0]
    if m_eq == 0 or n % block:
        return None
    nb = n // block
    touched = np.abs(A_eq).reshape(m_eq, nb, block).sum(axis=2) > 0.0  # (m_eq, nb)
    local = np.count_nonzero(touched, axis=1) == 1
    if not local.any():
        return None
    rows = np.flatnonzero(local)
    owner = np.argmax(touched[rows], axis=1)
    E = A_eq[rows[:, None], owner[:, None] * block + np.arange(block)]
    ns = _null_spaces(owner, E, b_eq[rows], nb, rank_tol)
    return None if ns is None else (local, *ns)


def _null_spaces(owner, E, b, nb: int, rank_tol: float):
    """Null spaces of block-local equality rows ``E_r ν̇^{owner_r} = b_r``.

    Args:
        owner: ``(r,)`` block of each row; E: ``(r, block)`` the rows; b: ``(r,)``.

    Returns:
        ``(Z, w_p, valid)`` (see :class:`ReducedQP`), or None if a block's rows are rank
        deficient (or as many as its variables).
    """
    pattern = _NullSpacePattern.of(owner, nb, E.shape[1])
    ns = None if pattern is None else pattern.null_spaces(E, b, rank_tol)
    return None if ns is None else (*ns, pattern.valid)


@dataclass
class _NullSpacePattern:
    """Index bookkeeping of :func:`_null_spaces` for one row pattern ``owner`` (kept by
    :meth:`CondensedQP.build_reduced` while the contact pattern is unchanged).

    ``order`` sorts the rows by block (stable); ``pos`` is each sorted row's place in its
    block; ``counts`` the rows per block; ``kz = block − min counts``; ``valid`` the kept
    columns of the padded ``(nb, kz)`` layout, ``columns`` the same on a ``(nb, kz + 1)``
    layout, ``sample`` the block of each; ``z_take`` / ``z_zero`` gather ``Z`` from ``Q``;
    ``u_index`` places the ``R_i`` in a block-diagonal matrix (``u_buffer``).
    """

    nb: int
    block: int
    order: np.ndarray
    owner: np.ndarray
    pos: np.ndarray
    counts: np.ndarray
    k_max: int
    kz: int
    pad: np.ndarray
    valid: np.ndarray
    columns: np.ndarray
    sample: np.ndarray
    z_take: np.ndarray
    z_zero: np.ndarray
    u_index: np.ndarray
    u_buffer: np.ndarray
    masks: list = field(default_factory=list)

    @classmethod
    def of(cls, owner: np.ndarray, nb: int, block: int) -> _NullSpacePattern | None:
        order = np.argsort(owner, kind="stable")  # grouped by block, order kept
        owner = owner[order]
        counts = np.bincount(owner, minlength=nb)
        k_max = int(counts.max())
        if k_max >= block:
            return None
        first = np.cumsum(counts) - counts
        pos = np.arange(owner.size) - first[owner]
        kz = block - int(counts.min())
        keep = np.arange(kz)[None, :] < (block - counts)[:, None]  # (nb, kz)
        valid = np.flatnonzero(keep.reshape(-1))
        bi, ci = np.divmod(valid, kz)
        # Z_i = Q_i[:, k_i:], padded to kz columns: Z[i, r, c] = Q[i, r, k_i + c].
        src = np.minimum(counts[:, None] + np.arange(kz)[None, :], block - 1)  # (nb, kz)
        z_take = (np.arange(nb)[:, None, None] * block * block
                  + np.arange(block)[None, :, None] * block + src[:, None, :])  # fmt: skip
        z_zero = np.flatnonzero(np.broadcast_to(~keep[:, None, :], z_take.shape))
        pad = (np.arange(k_max)[None, :] >= counts[:, None]).astype(float)
        # Flat positions of the blocks R_i in the transposed (C-ordered) block-diagonal
        # (nb k_max)² matrix U = diag(R_i).
        rows = np.arange(nb)[:, None, None] * k_max + np.arange(k_max)[None, :, None]
        cols = np.arange(nb)[:, None, None] * k_max + np.arange(k_max)[None, None, :]
        u_index = (cols * nb * k_max + rows).reshape(-1)
        return cls(
            nb=nb, block=block, order=order, owner=owner, pos=pos, counts=counts, k_max=k_max,
            kz=kz, pad=pad, valid=valid, columns=bi * (kz + 1) + ci, sample=bi,
            z_take=z_take.reshape(-1), z_zero=z_zero, u_index=u_index,
            u_buffer=np.zeros((nb * k_max) ** 2),
        )  # fmt: skip

    def null_spaces(self, E: np.ndarray, b: np.ndarray, rank_tol: float):
        """``(Z, w_p)`` for rows ``E`` (``(r, block)``), right-hand sides ``b`` in the order
        of ``owner``; None if a block's rows are rank deficient."""
        nb, block, k_max, owner, pos = self.nb, self.block, self.k_max, self.owner, self.pos
        E, b = E[self.order], b[self.order]
        # E_i (k_i × block) zero-padded to k_max rows: one batched QR of the E_iᵀ. The padding
        # columns of E_iᵀ are zero, their Householder reflectors the identity, so the first k_i
        # columns of Q_i span the rows of E_i and the others their orthogonal complement.
        Ep = np.zeros((nb, block, k_max))
        Ep[owner, :, pos] = E
        Q, R = np.linalg.qr(Ep, mode="complete")  # Q (nb, block, block)
        d = np.abs(R[owner, pos, pos])
        if d.min() <= rank_tol * max(d.max(), 1.0):
            return None
        # E_i = R_iᵀ Q_iᵀ (first k_i columns): w_p = Q₁ R⁻ᵀ b, padded with a unit diagonal
        # (the padding rows and columns of R_i are exactly zero).
        # One triangular solve with the block-diagonal matrix of the R_i (one BLAS call
        # instead of a batched LU).
        ar = np.arange(k_max)
        Rp = R[:, :k_max, :k_max].copy()
        Rp[:, ar, ar] += self.pad
        N = nb * k_max
        self.u_buffer[self.u_index] = Rp.reshape(-1)  # off-block entries stay zero
        rhs = np.zeros((nb, k_max))
        rhs[owner, pos] = b
        # u_buffer holds Uᵀ in C order: U.T is the Fortran-ordered U (no copy for BLAS).
        z = sla.blas.dtrsv(self.u_buffer.reshape(N, N).T, rhs.reshape(-1), lower=0, trans=1)
        w_p = np.matmul(Q[:, :, :k_max], z.reshape(nb, k_max, 1)).reshape(-1)
        Z = np.ascontiguousarray(Q).reshape(-1).take(self.z_take)
        Z[self.z_zero] = 0.0
        return Z.reshape(nb, block, self.kz), w_p


def _reduce_block_equalities(data: QPData, block: int, rank_tol: float):
    n = data.H.shape[0]
    ns = _block_null_spaces(data.A_eq, data.b_eq, block, rank_tol)
    if ns is None:
        return None
    local, Z, w_p, valid = ns
    nb, kz = n // block, Z.shape[2]
    A_eq = data.A_eq
    rest = np.flatnonzero(~local)
    m_r = rest.size
    A = np.vstack([A_eq[rest], data.A_in])
    m = A.shape[0]
    H = data.H
    n_r = valid.size
    # H Z block by block (batched, padded columns), its valid columns, then Zᵀ (H Z).
    HZ = np.empty((n, nb * kz))
    np.matmul(H.reshape(n, nb, block).transpose(1, 0, 2), Z,
              out=HZ.reshape(n, nb, kz).transpose(1, 0, 2))  # fmt: skip
    HZ = HZ.take(valid, axis=1)
    H_r = np.matmul(Z.transpose(0, 2, 1), HZ.reshape(nb, block, n_r)).reshape(nb * kz, n_r)
    AZ = np.empty((m, nb * kz))
    np.matmul(A.reshape(m, nb, block).transpose(1, 0, 2), Z,
              out=AZ.reshape(m, nb, kz).transpose(1, 0, 2))  # fmt: skip
    g_full = data.g + H @ w_p
    g_r = np.matmul(Z.transpose(0, 2, 1), g_full.reshape(nb, block, 1)).reshape(-1)
    if n_r < nb * kz:
        H_r = H_r.take(valid, axis=0)
        AZ = AZ.take(valid, axis=1)
        g_r = g_r[valid]
    shift = A @ w_p
    reduced = QPData(
        H=H_r, g=g_r, A_eq=AZ[:m_r], b_eq=data.b_eq[rest] - shift[:m_r], A_in=AZ[m_r:],
        l=data.l - shift[m_r:], u=data.u - shift[m_r:],
    )  # fmt: skip
    return ReducedQP(reduced, w_p, Z, valid)
