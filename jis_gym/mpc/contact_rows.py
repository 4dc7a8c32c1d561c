"""The contact constraints (17) of the condensed QP: which rows, their layout, their values.

A sole in contact at ``j = 1..C`` must not move, ``ṗ_sf^j = 0`` with ``ṗ^j = ṗ^0 + δ
Σ_{i<j} (J^i ν̇^i + J̇^i ν̄^i)`` (eq. 17). When the foot is also in contact at ``j − 1``
the rows reduce to ``J^{j−1} ν̇^{j−1} = −J̇^{j−1} ν̄^{j−1}``, rows of sample ``j − 1``
alone; the first sample of a contact keeps the full sum. With the touch-down rows (not in
the paper, off by default) a sole also reaches its footprint flat at its first contact
sample (position rows, eq. 8), and a sole tilted on an edge is seated again while (17)
keeps its x, y and yaw.

:class:`ContactRows` gives these rows in two forms: as rows of ``w`` for the full build
(:meth:`ContactRows.rows`), and, for the reduced build of
:meth:`CondensedQP.build_reduced <jis_gym.mpc.condensed.CondensedQP.build_reduced>`, as the
layout of the contact pattern (:class:`_ContactLayout`, cached): the one-sample rows of each
sample, which :mod:`jis_gym.mpc.null_space` eliminates, and the rows over several samples
as coefficients of the sole rows of ``G``, with the values of both each tick
(:meth:`ContactRows.local_rows`, :meth:`ContactRows.dense_rhs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from jis_gym.mpc.condensed import HorizonKinematics, TaskState
    from jis_gym.mpc.null_space import _NullSpacePattern


class ContactRows:
    """The contact rows (17) of a :class:`~jis_gym.mpc.condensed.CondensedQP`.

    Args:
        control_steps: ``C``; delta_t: ``δ_t``; nv: generalized velocity size; Psi_p: the
        position prediction matrix ``Ψ_p`` (``C × C``, eq. 8); touchdown: add the position
        rows of :meth:`touchdown_rows`.

    The layouts of the reduced build are cached by contact pattern (:meth:`layout`).
    """

    #: Velocity coordinates of (17) kept at j = 1 while a tilted sole is seated again.
    _SLIDE = np.array([0, 1, 5])

    #: Pose coordinates fixed at touch-down: height, roll and pitch of the sole.
    _TOUCHDOWN = np.array([2, 3, 4])

    def __init__(self, *, control_steps, delta_t, nv, Psi_p, touchdown) -> None:
        self.C, self.nv, self.dt = control_steps, nv, delta_t
        self.n = control_steps * nv
        self.Psi_p = Psi_p
        self.touchdown = touchdown
        self._layout_cache: dict = {}

    def layout(self, ts: TaskState, pattern_for) -> _ContactLayout:
        """The row layout of the contact constraints (17) for the contact pattern of ``ts``
        (:meth:`groups`' rows, as specifications; cached by the pattern). ``pattern_for``:
        the null-space pattern of one-sample rows of given samples
        (:meth:`CondensedQP._pattern_for <jis_gym.mpc.condensed.CondensedQP._pattern_for>`,
        which adds the gather of the rows of ``G``), called on a cache miss only."""
        contact = np.asarray(ts.contact, dtype=bool)
        key = (contact.tobytes(), contact.shape)
        if self.touchdown:
            key += (np.asarray(ts.airborne, bool).tobytes(), np.asarray(ts.tilted, bool).tobytes())
        layout = self._layout_cache.get(key)
        if layout is None:
            if len(self._layout_cache) > 256:
                self._layout_cache.clear()
            layout = self._layout_cache[key] = self._make_layout(ts, pattern_for)
        return layout

    def schedule(self, ts: TaskState) -> list[tuple[int, str, int, int, int]]:
        """The contact rows (17) of the horizon, in row order, as ``(owner, kind, foot, j,
        rows)``: ``owner`` the one sample the rows involve (−1: several), ``kind`` one of
        ``"land"`` (touch-down position rows, :meth:`touchdown_rows`), ``"slide"`` (x, y,
        yaw of a tilted sole seated again), ``"hold"`` (the sole still over a sample it was
        already in contact at) or ``"first"`` (its first contact sample: the full sum).

        A sole above its footprint now must first touch down at j = 1 (position rows); one
        constant acceleration cannot also zero its velocity there, so the full-sum velocity
        row moves to j = 2."""
        C = self.C
        contact = np.asarray(ts.contact, dtype=bool).tolist()  # Python bools: a cheap loop
        specs = []
        for foot in range(2):
            pending = False
            for j in range(1, C + 1):
                if not contact[j - 1][foot]:
                    pending = False
                    continue
                landing = self.touchdown and j == 1 and bool(ts.airborne[foot])
                if landing or (self.touchdown and j > 1 and not contact[j - 2][foot]):
                    specs.append((0 if j == 1 else -1, "land", foot, j, self._TOUCHDOWN.size))
                if landing:
                    if ts.tilted[foot]:
                        specs.append((0, "slide", foot, j, self._SLIDE.size))
                    pending = True
                    continue
                if j > 1 and contact[j - 2][foot] and not pending:
                    specs.append((j - 1, "hold", foot, j, 6))
                else:
                    specs.append((0 if j == 1 else -1, "first", foot, j, 6))
                pending = False
        return specs

    def _make_layout(self, ts: TaskState, pattern_for) -> _ContactLayout:
        """:meth:`schedule` as the index layout of the reduced build."""
        C = self.C
        specs = self.schedule(ts)
        local = [s for s in specs if s[0] >= 0]
        dense = [s for s in specs if s[0] < 0]
        extra = [s for s in local if s[1] in ("land", "slide")]
        # Source rows of the local rows: the sole Jacobians J^i (C · 12 rows), δ J^0 of
        # both soles (12), the touch-down and slide rows computed per tick, a zero row.
        n_plain = 12 * C + 12
        n_src = n_plain + sum(s[4] for s in extra) + 1
        source, r_extra = [], n_plain
        for _, kind, foot, j, rows in local:
            if kind == "hold":
                source.append(12 * (j - 1) + 6 * foot + np.arange(6))
            elif kind == "first":
                source.append(12 * C + 6 * foot + np.arange(6))
            else:
                source.append(r_extra + np.arange(rows))
                r_extra += rows
        # The rows over several samples as coefficients c_i (i < j) of sole rows of G: δ
        # for the full sum of a first contact sample, Ψ_{j i} for the touch-down rows.
        g_rows, coefficients = [], []
        for _, kind, foot, j, rows in dense:
            coordinates = self._TOUCHDOWN if kind == "land" else np.arange(6)
            g_rows.append(3 + 6 * foot + coordinates)
            c = np.zeros(C)
            c[:j] = self.Psi_p[j - 1, :j] if kind == "land" else self.dt
            coefficients.append(np.tile(c, (rows, 1)))
        pattern = None
        ep_index = None
        if local:
            owner = np.concatenate([np.full(s[4], s[0]) for s in local])
            pattern = pattern_for(owner)
        if pattern is not None:
            # E_i padded to k_max rows (as _NullSpacePattern.null_spaces lays them out).
            ep_index = np.full((self.C, pattern.k_max), n_src - 1)
            ep_index[pattern.owner, pattern.pos] = np.concatenate(source)[pattern.order]
            ep_index = ep_index.reshape(-1)
        return _ContactLayout(
            pattern=pattern, ep_index=ep_index, n_src=n_src, extra=extra, dense=dense,
            dense_rows=sum(s[4] for s in dense),
            dense_g_rows=np.concatenate(g_rows) if dense else np.zeros(0, dtype=int),
            dense_coefficients=np.concatenate(coefficients) if dense else np.zeros((0, C)),
        )  # fmt: skip

    def local_rows(self, layout: _ContactLayout, hk, ts):
        """``(E_rows, b_rows)``: the one-sample rows of (17) of each sample, ``E_i`` zero-padded
        to ``(C, k_max, nv)`` and their right-hand sides ``(C, k_max)``."""
        C, nv, dt = self.C, self.nv, self.dt
        n_plain = 12 * C + 12
        src = np.empty((layout.n_src, nv))
        b_src = np.empty(layout.n_src)
        src[: 12 * C] = hk.foot_jacobian.reshape(12 * C, nv)
        np.negative(hk.foot_drift.reshape(-1), out=b_src[: 12 * C])
        # First sample of a contact (j = 1): ṗ^1 = ṗ^0 + δ (J^0 ν̇^0 + J̇^0 ν̄^0) = 0.
        np.multiply(dt, hk.foot_jacobian[0].reshape(12, nv), out=src[12 * C : n_plain])
        b_src[12 * C : n_plain] = (-ts.foot_velocity - dt * hk.foot_drift[0]).reshape(-1)
        r = n_plain
        for _, kind, foot, j, rows in layout.extra:
            if kind == "land":  # (j = 1: the touch-down rows of sample 0 alone)
                src[r : r + rows] = self.Psi_p[0, 0] * hk.foot_jacobian[0, foot][self._TOUCHDOWN]
                b = self.touchdown_rhs(hk, ts, foot, j)
            else:
                sl = self._SLIDE
                src[r : r + rows] = dt * hk.foot_jacobian[0, foot][sl]
                b = -ts.foot_velocity[foot, sl] - dt * hk.foot_drift[0, foot, sl]
            b_src[r : r + rows] = b
            r += rows
        src[-1] = 0.0
        b_src[-1] = 0.0
        k_max = layout.pattern.k_max
        E_rows = src.take(layout.ep_index, axis=0).reshape(C, k_max, nv)
        return E_rows, b_src.take(layout.ep_index).reshape(C, k_max)

    def dense_rhs(self, layout: _ContactLayout, hk, ts, out: np.ndarray) -> None:
        """Right-hand sides of the rows of (17) that involve more than one sample (their
        rows: ``layout.dense_g_rows``, ``layout.dense_coefficients``) into ``out``."""
        r = 0
        for _, kind, foot, j, rows in layout.dense:
            if kind == "land":
                out[r : r + rows] = self.touchdown_rhs(hk, ts, foot, j)
            else:  # ṗ^j = ṗ^0 + δ Σ_{i<j} (J^i ν̇^i + J̇^i ν̄^i) = 0
                drift = hk.foot_drift[:j, foot].sum(axis=0)
                out[r : r + rows] = -ts.foot_velocity[foot] - self.dt * drift
            r += rows

    def rows(self, hk: HorizonKinematics, ts: TaskState):
        """Contact (17) rows ``(A, b)`` of :meth:`groups`, stacked."""
        groups = self.groups(hk, ts)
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

    def groups(self, hk: HorizonKinematics, ts: TaskState):
        """Contact (17): ``ṗ_sf^j = 0`` for every foot in contact at ``j = 1..C``.

        ``ṗ^j = ṗ^0 + δ Σ_{i<j} (J^i ν̇^i + J̇^i ν̄^i)``. When the foot is also in contact at
        ``j − 1`` the row reduces to ``J^{j−1} ν̇^{j−1} = −J̇^{j−1} ν̄^{j−1}`` (same set,
        block-sparse); the first sample of a contact keeps the full sum.

        Returns:
            ``[(owner, A, b)]`` in row order: rows that involve sample ``owner`` only have
            ``A`` of shape ``(r, nv)`` (its block); the others ``owner = −1``, ``A (r, C nv)``.
        """
        nv, dt = self.nv, self.dt
        groups = []
        neg_drift = -hk.foot_drift
        for owner, kind, foot, j, _ in self.schedule(ts):
            if kind == "land":
                A_land, b_land = self.touchdown_rows(hk, ts, foot, j)
                groups.append((0, A_land[:, :nv], b_land) if j == 1 else (-1, A_land, b_land))
            elif kind == "slide":
                # A loaded sole on its edge is seated again by the rows above; it must not
                # slide or turn meanwhile: x, y and yaw of (17) at j = 1.
                rows = self._SLIDE
                b = -ts.foot_velocity[foot, rows] - dt * hk.foot_drift[0, foot, rows]
                groups.append((0, dt * hk.foot_jacobian[0, foot][rows], b))
            elif kind == "hold":
                groups.append((owner, hk.foot_jacobian[j - 1, foot], neg_drift[j - 1, foot]))
            else:  # "first"
                b = -ts.foot_velocity[foot] - dt * hk.foot_drift[:j, foot].sum(axis=0)
                if j == 1:
                    groups.append((0, dt * hk.foot_jacobian[0, foot], b))
                else:
                    A = np.zeros((6, self.n))
                    A[:, : j * nv] = dt * hk.foot_jacobian[:j, foot].transpose(1, 0, 2).reshape(
                        6, j * nv
                    )
                    groups.append((-1, A, b))
        return groups

    def touchdown_rows(self, hk: HorizonKinematics, ts: TaskState, foot: int, j: int):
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
        return A, self.touchdown_rhs(hk, ts, foot, j)

    def touchdown_rhs(self, hk: HorizonKinematics, ts: TaskState, foot: int, j: int):
        """Right-hand side of :meth:`touchdown_rows`: ``r_d^j − r^0 − j δ ṙ^0 − Σ_{i<j}
        Ψ_{ji} J̇^i ν̄^i``."""
        rows, psi = self._TOUCHDOWN, self.Psi_p[j - 1, :j]
        free = ts.foot_pose[foot, rows] + j * self.dt * ts.foot_velocity[foot, rows]
        free = free + psi @ hk.foot_drift[:j, foot][:, rows]
        return ts.foot_reference[j - 1, foot, rows] - free


@dataclass(frozen=True)
class _ContactLayout:
    """Row layout of the contact constraints (17) for one contact pattern (cached by
    :meth:`ContactRows.layout`).

    The rows of :meth:`ContactRows.groups` as specifications
    ``(owner, kind, foot, j, rows)``: ``kind`` ``"hold"`` (``J^{j−1} ν̇^{j−1} = −J̇ ν̄``),
    ``"first"`` (the full sum from ``ṗ^0``), ``"land"`` (touch-down rows) or ``"slide"``
    (x, y, yaw of a tilted sole); ``owner`` the one sample the rows involve, −1 for several.

    Attributes:
        pattern: null-space bookkeeping of the one-sample rows (None: nothing to eliminate).
        ep_index: ``(C · k_max,)`` row of the per-tick row source (sole Jacobians, ``δ J^0``,
            the ``extra`` rows, a zero row) of each padded column of the ``E_iᵀ``.
        n_src: rows of that source; extra: its per-tick one-sample rows (land, slide).
        dense: the rows that involve several samples, in row order; dense_rows: their count;
        dense_g_rows: ``(dense_rows,)`` the sole row of ``G`` (:meth:`CondensedQP.build_reduced
            <jis_gym.mpc.condensed.CondensedQP.build_reduced>`) each is a combination of;
            dense_coefficients: ``(dense_rows, C)`` its coefficient at each sample.
    """

    pattern: _NullSpacePattern | None
    ep_index: np.ndarray | None
    n_src: int
    extra: list
    dense: list
    dense_rows: int
    dense_g_rows: np.ndarray
    dense_coefficients: np.ndarray
