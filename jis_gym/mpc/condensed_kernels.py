"""Numba-compiled kernels of the condensed QP's reduced build (:mod:`jis_gym.mpc.condensed`).

The loops over samples and rows of :meth:`CondensedQP.build_reduced
<jis_gym.mpc.condensed.CondensedQP.build_reduced>`, which numpy can only express as dozens
of small calls (each ~2-15 us in the closed loop, whatever it computes), compiled once
(cached on disk); everything with real flops stays in BLAS / LAPACK:

- :func:`_contact_null_spaces`: orthonormal null spaces ``Z_i`` and minimum-norm particular
  solutions ``w_p^i`` of the one-sample contact rows (17) of each sample (Householder QR);
- :func:`_masked_hessian`: the cost Hessian of Section V as the masked sum
  ``Σ_t ((J Z)ᵀ W_t (J Z)) ∘ ((Ψ_tᵀΨ_t) ⊗ 1) + W_v̇ I`` of the Gram matrices of the task
  groups;
- :func:`_cost_gradient`: its gradient, from the residuals of the position and velocity
  tasks (eq. 8-9) and of the feasibility task (Section VI-B);
- :func:`_constraint_rows`: the rows of stability (15), contact (17) over several samples,
  ZMP (10)-(12) and joint limits (16) on the reduced variables, and their values at ``w_p``;
- :func:`_constraint_bounds`: the right-hand sides of (15) and the bounds of (12) and (16)
  (:func:`_limit_bounds`), the one implementation of both builds of
  :class:`~jis_gym.mpc.condensed.CondensedQP`;
- :func:`_limit_rows_within`: the rows of (16) that a plan brings near a limit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _reflect(v, tau, j, s, x):  # pragma: no cover - compiled
    """``x[:s] ← (I − τ v vᵀ) x[:s]`` in place for the Householder reflector ``H_j`` whose
    vector ``v`` is 1 at ``j``, zero before it and ``v[j+1:s]`` after (``geqrf``'s layout)."""
    dot = x[j]
    for r in range(j + 1, s):
        dot += v[r] * x[r]
    dot *= tau
    x[j] -= dot
    for r in range(j + 1, s):
        x[r] -= dot * v[r]


@numba.njit(cache=True)
def _contact_null_spaces(E, rhs, counts, Z, w_p):  # pragma: no cover - compiled
    """Null spaces of the one-sample contact rows (17) of each sample, by Householder QR.

    Args:
        E: ``(nb, k_max, n)`` the rows ``E_i`` of block ``i``, its first ``counts[i]`` rows
            used; rhs: ``(nb, k_max)`` their right-hand sides ``b_i``.
        Z: ``(nb, n, kz)`` output: an orthonormal basis ``Z_i`` of ``{x : E_i x = 0}`` in its
            first ``n − counts[i]`` columns (the others zero); w_p: ``(nb, n)`` output,
            ``w_p^i = E_i⁺ b_i``, the minimum-norm solution of ``E_i x = b_i``.

    Returns:
        ``(min, max)`` of ``|R_jj|`` over the blocks (rank test of the caller); min is 0 when
        a block has fewer nonzero coordinates than rows.

    The QR is of ``E_iᵀ`` restricted to its support, the coordinates some row involves (a
    sole's rows: the base and that leg's joints): the others are left alone by every
    reflector, so ``Z_i`` holds their unit vectors as they are, and the QR is of at most
    18 × 12 instead of 26 × 12. ``E_iᵀ = Q_i [R_i; 0]``: ``Z_i`` is ``Q_i [0; I]`` and
    ``w_p^i = Q_i [R_i⁻ᵀ b_i; 0]``.
    """
    nb, k_max, n = E.shape
    kz = Z.shape[2]
    V = np.empty((k_max, n))  # columns of E_iᵀ on the support: reflectors below R's diagonal
    tau = np.empty(k_max)
    support = np.empty(n, np.bool_)
    perm = np.empty(n, np.int64)  # support coordinates first, then the others
    W = np.empty((n, n))  # null-space columns on the support (rows of W: columns of Z_i)
    y = np.empty(n)
    d_min, d_max = np.inf, 0.0
    for i in range(nb):
        k = counts[i]
        s = 0
        for r in range(n):
            support[r] = False
            for c in range(k):
                if E[i, c, r] != 0.0:
                    support[r] = True
                    break
            if support[r]:
                perm[s] = r
                s += 1
        if s < k:
            return 0.0, 1.0
        t = s
        for r in range(n):
            if not support[r]:
                perm[t] = r
                t += 1
        for c in range(k):
            for r in range(s):
                V[c, r] = E[i, c, perm[r]]
        # Householder QR (LAPACK's dgeqr2: H_j = I − τ_j v_j v_jᵀ, v_j[j] = 1).
        for j in range(k):
            vj = V[j]
            alpha = vj[j]
            sigma = 0.0
            for r in range(j + 1, s):
                sigma += vj[r] * vj[r]
            if sigma == 0.0:
                tau[j] = 0.0
                beta = alpha
            else:
                beta = -np.copysign(np.sqrt(alpha * alpha + sigma), alpha)
                tau[j] = (beta - alpha) / beta
                scale = 1.0 / (alpha - beta)
                for r in range(j + 1, s):
                    vj[r] *= scale
            vj[j] = beta
            for c in range(j + 1, k):
                vc = V[c]
                dot = vc[j]
                for r in range(j + 1, s):
                    dot += vj[r] * vc[r]
                dot *= tau[j]
                vc[j] -= dot
                for r in range(j + 1, s):
                    vc[r] -= dot * vj[r]
        for j in range(k):
            d = abs(V[j, j])
            d_min = min(d_min, d)
            d_max = max(d_max, d)
        # y = [R⁻ᵀ b; 0] (R[c, j] = V[j, c], c ≤ j), and the unit vectors of the null space.
        for r in range(s):
            y[r] = 0.0
        for j in range(k):
            acc = rhs[i, j]
            for c in range(j):
                acc -= V[j, c] * y[c]
            y[j] = acc / V[j, j]
        m = s - k
        for c in range(m):
            wc = W[c]
            for r in range(s):
                wc[r] = 0.0
            wc[k + c] = 1.0
        # Apply Q_i = H_0 H_1 ⋯ H_{k−1} (from the last reflector).
        for j in range(k - 1, -1, -1):
            t_j = tau[j]
            if t_j == 0.0:
                continue
            vj = V[j]
            for c in range(m):
                _reflect(vj, t_j, j, s, W[c])
            _reflect(vj, t_j, j, s, y)
        Zi = Z[i]
        for r in range(n):
            for c in range(kz):
                Zi[r, c] = 0.0
            w_p[i, r] = 0.0
        for r in range(s):
            pr = perm[r]
            w_p[i, pr] = y[r]
            for c in range(m):
                Zi[pr, c] = W[c, r]
        for u in range(n - s):
            Zi[perm[s + u], m + u] = 1.0
    return d_min, d_max


@numba.njit(cache=True)
def _masked_hessian(K, masks, starts, w_acc, H):  # pragma: no cover - compiled
    """``H = Σ_t K_t ∘ (M_t ⊗ 1) + w_a I`` for the four terms of the reduced Hessian of the
    cost (task rows by the ``Ψᵀ Ψ`` mask they carry, :class:`CondensedQP`).

    Args:
        K: ``(4, n, n)`` Gram matrices ``(J Z)ᵀ W (J Z)`` of the terms, each its upper
            triangle in Fortran order (BLAS dsyrk's output): entry ``(a, b)``, ``a ≤ b``, is
            ``K[t, b, a]``; masks: ``(4, C, C)`` their masks ``M_t``;
        starts: ``(C + 1,)``: the variables of sample ``s`` are ``starts[s]:starts[s + 1]``;
        w_acc: the acceleration weight; H: ``(n, n)`` output (both triangles).

    Row by row, a sample's variables at a time: the masks are constant there and ``K`` is
    read along its rows.
    """
    n = H.shape[0]
    sb = 0
    for b in range(n):
        while b >= starts[sb + 1]:
            sb += 1
        for s in range(sb + 1):
            m0, m1, m2, m3 = masks[0, s, sb], masks[1, s, sb], masks[2, s, sb], masks[3, s, sb]
            for a in range(starts[s], min(starts[s + 1], b + 1)):
                h = K[0, b, a] * m0 + K[1, b, a] * m1 + K[2, b, a] * m2 + K[3, b, a] * m3
                H[b, a] = h
                H[a, b] = h
        H[b, b] += w_acc


@numba.njit(cache=True)
def _cost_gradient(
    G, columns, sample, Psi, weights, ramp, f_ramp, alpha, r0, rdot0, torso_reference,
    foot_reference, com_height, joint_reference, l0, l_ref, f_centre, com, com_velocity, drift,
    g,
):  # fmt: skip  # pragma: no cover - compiled
    """Gradient of the reduced cost at ``y = 0``: ``g = Σ_g Σ_j (J Z)ᵀ W_g e_g^j``.

    Args:
        G: ``(C, m_g, kz + 1)`` per-sample products ``X^i [Z_i | w_p^i]`` (task rows: torso
            0:3, soles 3:15, CoM z 15, joints 16:16+nj, angular momentum, CoM x, y);
        columns, sample: the variables' columns on ``G``'s ``(C, kz + 1)`` layout and samples;
        Psi: ``(3, C, C)`` ``Ψ`` of the position, velocity and feasibility groups; weights:
            ``(3, m_g)`` their weights on their rows (0 elsewhere);
        ramp: ``(C,)`` ``j δ``; f_ramp: ``(C,)`` ``α j δ + β``; alpha: ``α``;
        r0, rdot0: ``(16 + nj,)`` position-group task values and rates at ``t_k`` (eq. 8);
        torso_reference ``(C, 3)``, foot_reference ``(C, 12)``, com_height, joint_reference
            ``(nj,)``: its references; l0: ``(3,)`` angular momentum ``l^0``; l_ref: ``(C, 3)``
            its reference ``l_d^j`` (eq. 9);
        f_centre: ``(2, C)`` ``f̃^j``; com, com_velocity: ``(2,)`` CoM x, y state (Section VI);
        drift: ``(C, m_g)`` the drifts ``J̇^i ν̄^i`` of the task rows (0 for the joints);
        g: ``(n_r,)`` output.

    The residuals are those of eq. (8)-(9) and Section VI-B: ``e_g^j = free_g^j − ref_g^j +
    Σ_i Ψ_g[j, i] (drift^i + X^i w_p^i)``.
    """
    C, m_g, width = G.shape
    kz = width - 1
    n_p = r0.shape[0]  # position rows 0:n_p, joints n_p − nj:n_p
    nj = joint_reference.shape[0]
    D = np.empty((C, m_g))
    for i in range(C):
        for r in range(m_g):
            D[i, r] = drift[i, r] + G[i, r, kz]
    free = np.zeros((3, C, m_g))
    for j in range(C):
        for r in range(n_p):
            free[0, j, r] = r0[r] + ramp[j] * rdot0[r]
        for r in range(3):
            free[0, j, r] -= torso_reference[j, r]
        for r in range(12):
            free[0, j, 3 + r] -= foot_reference[j, r]
        free[0, j, 15] -= com_height
        for r in range(nj):
            free[0, j, 16 + r] -= joint_reference[r]
            free[1, j, 16 + r] = rdot0[16 + r]  # joint velocities q̇_j^0
        for r in range(3):
            free[1, j, n_p + r] = l0[r] - l_ref[j, r]  # angular momentum l^0 − l_d^j
        for a in range(2):
            free[2, j, n_p + 3 + a] = alpha * com[a] + f_ramp[j] * com_velocity[a] - f_centre[a, j]
    coef = np.zeros((C, m_g))  # Σ_g Ψ_gᵀ W_g e_g
    for grp in range(3):
        for j in range(C):
            for r in range(m_g):
                w = weights[grp, r]
                if w == 0.0:
                    continue
                e = free[grp, j, r]
                for i in range(C):
                    e += Psi[grp, j, i] * D[i, r]
                e *= w
                for i in range(C):
                    coef[i, r] += Psi[grp, j, i] * e
    for c in range(columns.shape[0]):
        i = sample[c]
        k = columns[c] - i * width
        acc = 0.0
        for r in range(m_g):
            acc += G[i, r, k] * coef[i, r]
        g[c] = acc


@numba.njit(cache=True)
def _constraint_rows(
    G, with_equalities, dense, Phi_u, M, inv_mg, Psi_p, limit_rows, columns, sample, AZ, shift
):  # fmt: skip  # pragma: no cover - compiled
    """Constraint rows on the variables ``y`` (``A Z``) and their values at ``w_p`` (``A w_p``).

    Rows, in order: with ``with_equalities``, stability (15) in x and y, the contact rows (17)
    that involve several samples (``dense`` ``(m_d, C, kz + 1)``, their products formed by the
    caller), ZMP (12) in x (``C`` rows) and y; then the joint-limit rows (16) ``limit_rows``
    (indices ``(j − 1) nj + joint``). ``G`` as in :func:`_cost_gradient` (joints from row 16,
    the angular momentum and CoM x, y its last five rows); ``M`` ``(C, C)`` and ``inv_mg``
    ``(C,)`` the ZMP model's ``M`` and ``1 / (m (g + z̄̈))``. Output ``AZ`` ``(m, n_r)``,
    ``shift`` ``(m,)``.
    """
    C, m_g, width = G.shape
    kz = width - 1
    nj = m_g - 21
    com0, mom0 = m_g - 2, m_g - 5
    m_head = 2 + dense.shape[0] + 2 * C if with_equalities else 0
    row = np.empty((C, width))
    for q in range(m_head + limit_rows.shape[0]):
        if q >= m_head:  # joint limit: q_j^j = Σ_i Ψ_ji q̈_j^i + ...
            j, joint = divmod(limit_rows[q - m_head], nj)
            for i in range(C):
                for k in range(width):
                    row[i, k] = Psi_p[j, i] * G[i, 16 + joint, k]
        elif q < 2:  # stability: Σ_i Φ_u,i ẍ_c^i
            for i in range(C):
                for k in range(width):
                    row[i, k] = Phi_u[i] * G[i, com0 + q, k]
        elif q < 2 + dense.shape[0]:
            for i in range(C):
                for k in range(width):
                    row[i, k] = dense[q - 2, i, k]
        else:  # ZMP: x_z^j = Σ_i M_ji ẍ_c^i ∓ l̇_{y,x}^j / (m g)
            axis, j = divmod(q - 2 - dense.shape[0], C)
            for i in range(C):
                for k in range(width):
                    row[i, k] = M[j, i] * G[i, com0 + axis, k]
            sign = -1.0 if axis == 0 else 1.0
            for k in range(width):
                row[j, k] += sign * inv_mg[j] * G[j, mom0 + 1 - axis, k]
        total = 0.0
        for i in range(C):
            total += row[i, kz]
        shift[q] = total
        for c in range(columns.shape[0]):
            i = sample[c]
            AZ[q, c] = row[i, columns[c] - i * width]


@numba.njit(cache=True)
def _constraint_bounds(
    x0, xd0, dcm_tail, tail_gain, Phi_u, M, inv_mg, com_drift, momentum_drift, ramp0, zmp_min,
    zmp_max, q0, qd0, ramp, q_min, q_max, limit_rows, shift, b_eq, lower, upper, zmp_const,
):  # fmt: skip  # pragma: no cover - compiled
    """Right-hand sides and bounds of the QP's stability, ZMP and joint-limit rows, each less
    its row's value at ``w_p`` (``shift``, :func:`_constraint_rows`' row order; zeros for the
    full build, :meth:`CondensedQP._constraint_rhs`).

    Stability (15) into ``b_eq[:2]``: ``x̃_u^{k+C} − x_c − (1/η + C δ) ẋ_c − Σ_i Φ_u,i
    ẍ_c,drift^i`` (``tail_gain = 1/η + C δ``); the rest of ``b_eq`` (the contact rows, filled
    by the caller) only loses its shift. ZMP (12) into ``lower[:2C]``, ``upper[:2C]`` (x, then
    y): the box bounds ``zmp_min``, ``zmp_max`` ``(2, C)`` less ``z_const = x_c + i δ ẋ_c +
    Σ_l M_il ẍ_c,drift^l ∓ l̇_{y,x},drift^i / (m g)`` (``inv_mg`` ``(C,)``; eq. 10-11, or eq. 6
    with ``zmp_height="auxiliary"``), which goes into ``zmp_const`` ``(2, C)`` (the ZMP
    tracking ablation reads it). Joint limits (16), rows ``limit_rows`` (``j nj + joint``),
    after them: :func:`_limit_bounds`.
    """
    C, m_eq = Phi_u.shape[0], b_eq.shape[0]
    for a in range(2):
        drift = 0.0
        for i in range(C):
            drift += Phi_u[i] * com_drift[i, a]
        b_eq[a] = dcm_tail[a] - (x0[a] + tail_gain * xd0[a]) - drift
    for r in range(m_eq):
        b_eq[r] -= shift[r]
    for a in range(2):
        sign = -1.0 if a == 0 else 1.0
        for j in range(C):
            z = ramp0[j] * xd0[a] + x0[a]
            drift = 0.0
            for i in range(C):
                drift += M[j, i] * com_drift[i, a]
            z += drift
            z += sign * (inv_mg[j] * momentum_drift[j, 1 - a])
            zmp_const[a, j] = z
            q = a * C + j
            lower[q] = zmp_min[a, j] - z - shift[m_eq + q]
            upper[q] = zmp_max[a, j] - z - shift[m_eq + q]
    m_z = m_eq + 2 * C
    _limit_bounds(
        q0, qd0, ramp, q_min, q_max, limit_rows, shift[m_z:], lower[2 * C :], upper[2 * C :]
    )


@numba.njit(cache=True)
def _limit_bounds(q0, qd0, ramp, q_min, q_max, limit_rows, shift, lower, upper):  # pragma: no cover
    """Bounds of the joint-limit rows (16) ``limit_rows`` (``j nj + joint``), less ``shift``:
    ``q_min``, ``q_max`` less the free motion ``q_j^0 + (j + 1) δ q̇_j^0`` (``ramp``), into
    ``lower``, ``upper`` (one entry per row of ``limit_rows``)."""
    nj = q0.shape[0]
    for k in range(limit_rows.shape[0]):
        j, joint = divmod(limit_rows[k], nj)
        q_free = q0[joint] + ramp[j] * qd0[joint]
        lower[k] = q_min[joint] - q_free - shift[k]
        upper[k] = q_max[joint] - q_free - shift[k]


@numba.njit(cache=True)
def _limit_rows_within(Psi_p, w, q0, qd0, ramp, q_min, q_max, margin, exclude):  # pragma: no cover
    """Rows ``j nj + joint`` of (16) whose predicted position ``q_j^{j+1} = q_j^0 + (j+1) δ
    q̇_j^0 + Σ_i Ψ_{j i} q̈_j^i`` (accelerations ``w[:, 6:]``) is within ``margin`` of a limit
    (beyond it by more than ``−margin`` for a negative margin), the rows ``exclude`` left out.
    """
    C, nj = w.shape[0], q0.shape[0]
    hit = np.zeros(C * nj, np.bool_)
    for j in range(C):
        for r in range(nj):
            q = q0[r] + ramp[j] * qd0[r]
            for i in range(C):
                q += Psi_p[j, i] * w[i, 6 + r]
            if q - q_min[r] < margin or q_max[r] - q < margin:
                hit[j * nj + r] = True
    for e in exclude:
        hit[e] = False
    return np.nonzero(hit)[0]
