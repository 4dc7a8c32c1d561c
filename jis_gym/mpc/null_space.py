"""Elimination of block-local equality rows: the QP on the null spaces of the contact rows.

The contact rows (17) of a foot that stays in contact, ``J^{j−1} ν̇^{j−1} = −J̇^{j−1}
ν̄^{j−1}``, involve one sample ``j − 1`` (one block of ``nv`` variables of
``w = (ν̇^0, …, ν̇^{C−1})``) only. Each block's rows ``E_i`` give ``ν̇^i = w_p^i + Z_i y_i``,
with ``Z_i`` an orthonormal basis of their null space and ``w_p^i = E_i⁺ b_i``
(:func:`~jis_gym.mpc.condensed_kernels._contact_null_spaces`), so ``w = w_p + Z y`` with
``Z`` block diagonal: the QP in ``y`` has ``Σ_i k_i`` variables and rows fewer, and the same
minimiser.

:func:`reduce_block_equalities` projects an assembled :class:`~jis_gym.mpc.condensed.QPData`
(any rows); :meth:`CondensedQP.build_reduced <jis_gym.mpc.condensed.CondensedQP.build_reduced>`
assembles the projected QP directly, with the bookkeeping of :class:`_NullSpacePattern`.
Both return a :class:`ReducedQP`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from jis_gym.mpc.condensed_kernels import _contact_null_spaces
from jis_gym.mpc.qp import blas_threads

if TYPE_CHECKING:
    from jis_gym.mpc.condensed import QPData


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
    layout, ``sample`` the block of each, ``starts`` ``(nb + 1,)`` where each block's kept
    columns start (they are in block order). :meth:`CondensedQP._pattern_for` adds the
    gather of the task rows (``g_index``).
    """

    nb: int
    block: int
    order: np.ndarray
    owner: np.ndarray
    pos: np.ndarray
    counts: np.ndarray
    k_max: int
    kz: int
    valid: np.ndarray
    columns: np.ndarray
    sample: np.ndarray
    starts: np.ndarray
    g_index: np.ndarray | None = None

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
        return cls(
            nb=nb, block=block, order=order, owner=owner, pos=pos, counts=counts, k_max=k_max,
            kz=kz, valid=valid, columns=bi * (kz + 1) + ci, sample=bi,
            starts=np.searchsorted(bi, np.arange(nb + 1)),
        )  # fmt: skip

    def null_spaces(self, E: np.ndarray, b: np.ndarray, rank_tol: float):
        """``(Z, w_p)`` for rows ``E`` (``(r, block)``), right-hand sides ``b`` in the order
        of ``owner``; None if a block's rows are rank deficient."""
        E_rows = np.zeros((self.nb, self.k_max, self.block))
        E_rows[self.owner, self.pos] = E[self.order]
        rhs = np.zeros((self.nb, self.k_max))
        rhs[self.owner, self.pos] = b[self.order]
        return self.null_spaces_rows(E_rows, rhs, rank_tol)

    def null_spaces_rows(self, E_rows: np.ndarray, rhs: np.ndarray, rank_tol: float):
        """``(Z, w_p)`` for the rows ``E_i`` of each block given zero-padded, ``E_rows``
        ``(nb, k_max, block)``, with their right-hand sides ``rhs`` ``(nb, k_max)``; None if a
        block's rows are rank deficient (:func:`_contact_null_spaces`)."""
        Z = np.empty((self.nb, self.block, self.kz))
        w_p = np.empty((self.nb, self.block))
        d_min, d_max = _contact_null_spaces(E_rows, rhs, self.counts, Z, w_p)
        if d_min <= rank_tol * max(d_max, 1.0):
            return None
        return Z, w_p.reshape(-1)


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
    # (a QPData of the same class: this module does not import jis_gym.mpc.condensed, which
    # imports it)
    reduced = dataclasses.replace(
        data, H=H_r, g=g_r, A_eq=AZ[:m_r], b_eq=data.b_eq[rest] - shift[:m_r], A_in=AZ[m_r:],
        l=data.l - shift[m_r:], u=data.u - shift[m_r:],
    )  # fmt: skip
    return ReducedQP(reduced, w_p, Z, valid)
