"""The condensed QP of Section V against explicit sample-by-sample predictions.

Every quantity the QP constrains or penalises is linear in ``w = (ν̇^0, …, ν̇^{C−1})``;
here it is recomputed by integrating the double integrator (7) (first-order model (9) for
the angular momentum) one sample at a time, and compared with the condensed matrices of
:class:`jis_gym.mpc.condensed.CondensedQP`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jis_gym.mpc.condensed import CondensedQP, HorizonKinematics, TaskState
from jis_gym.mpc.config import MPCConfig, MPCWeights
from jis_gym.mpc.prediction import FeasibilityMaps, position_matrix, velocity_matrix

C = 10
DT = 0.1
NV = 26
NJ = NV - 6
ETA = math.sqrt(9.81 / 0.77)
MASS, GRAVITY = 38.0, 9.81
MG = MASS * GRAVITY


# ---------------------------------------------------------------- explicit integration
def _integrate(p0, v0, acc):
    """Eq. (7) sample by sample. ``acc`` (..., C, m); returns positions and velocities
    (..., C + 1, m) at samples 0..C (sample 0 is the initial state)."""
    acc = np.asarray(acc)
    pos = np.empty(acc.shape[:-2] + (C + 1, acc.shape[-1]))
    vel = np.empty_like(pos)
    pos[..., 0, :], vel[..., 0, :] = p0, v0
    for i in range(C):
        pos[..., i + 1, :] = pos[..., i, :] + DT * vel[..., i, :] + 0.5 * DT**2 * acc[..., i, :]
        vel[..., i + 1, :] = vel[..., i, :] + DT * acc[..., i, :]
    return pos, vel


def _task_acc(J, d, w):
    """``r̈^i = J^i ν̇^i + J̇^i ν̄^i`` for a batch ``w`` (..., C, nv); J (C, m, nv), d (C, m)."""
    return np.einsum("imn,...in->...im", J, w) + d


def test_position_prediction_matches_forward_integration():
    rng = np.random.default_rng(0)
    Psi, Psi_v = position_matrix(C, DT), velocity_matrix(C, DT)
    j = np.arange(1, C + 1)[:, None]
    for m in (1, 3, 7):
        J = rng.normal(size=(C, m, NV))
        d = rng.normal(size=(C, m))
        w = rng.normal(size=(C, NV))
        r0, rd0 = rng.normal(size=m), rng.normal(size=m)
        acc = np.einsum("imn,in->im", J, w) + d
        pos, vel = _integrate(r0, rd0, acc)
        R = Psi @ acc + r0 + j * DT * rd0
        np.testing.assert_allclose(R, pos[1:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(Psi_v @ acc + rd0, vel[1:], rtol=0, atol=1e-12)
        # Condensed form R = (Ψ ⊗ J) w + e with the block-lower-triangular (Ψ ⊗ J)_{ji}.
        G = np.block([[Psi[a, b] * J[b] for b in range(C)] for a in range(C)])
        e = Psi @ d + r0 + j * DT * rd0
        np.testing.assert_allclose((G @ w.reshape(-1)).reshape(C, m) + e, pos[1:], atol=1e-12)
    # Lower triangular and strictly positive on and below the diagonal (Section III-B).
    assert np.all(np.triu(Psi, 1) == 0) and np.all(Psi[np.tril_indices(C)] > 0)
    # The first-order model (9): l^{i+1} = l^i + δ l̇^i.
    ldot, l0 = rng.normal(size=(C, 3)), rng.normal(size=3)
    l_explicit = l0 + DT * np.cumsum(ldot, axis=0)
    np.testing.assert_allclose(Psi_v @ ldot + l0, l_explicit, atol=1e-12)


# ---------------------------------------------------------------- structured Hessian
@pytest.mark.parametrize("which", ["position", "velocity", "feasibility"])
def test_structured_hessian_equals_dense(which):
    rng = np.random.default_rng({"position": 1, "velocity": 2, "feasibility": 3}[which])
    maps = FeasibilityMaps.build(C, DT, ETA)
    Psi = {
        "position": position_matrix(C, DT),
        "velocity": velocity_matrix(C, DT),
        "feasibility": maps.alpha * position_matrix(C, DT) + maps.beta * velocity_matrix(C, DT),
    }[which]
    m, nv = 5, 7
    J = rng.normal(size=(C, m, nv))
    e = rng.normal(size=(C, m))
    weights = rng.uniform(0.1, 3.0, m)
    mask = np.kron(Psi.T @ Psi, np.ones((nv, nv)))
    H = np.zeros((C * nv, C * nv))
    g = np.zeros(C * nv)
    CondensedQP._add_group(H, g, mask, Psi, J, e, weights)
    G = np.block([[Psi[a, b] * J[b] for b in range(C)] for a in range(C)])
    W = np.kron(np.eye(C), np.diag(weights))
    scale = max(1.0, np.abs(G.T @ W @ G).max())
    np.testing.assert_allclose(H, G.T @ W @ G, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(g, G.T @ W @ e.reshape(-1), rtol=0, atol=1e-10 * scale)
    # Adding is cumulative (the groups share H and g).
    CondensedQP._add_group(H, g, mask, Psi, J, e, weights)
    np.testing.assert_allclose(H, 2 * G.T @ W @ G, rtol=0, atol=2e-10 * scale)


# ---------------------------------------------------------------- synthetic QP
CONTACT = np.zeros((C, 2), dtype=bool)
CONTACT[:, 0] = True  # left foot in contact over the whole horizon
CONTACT[:3, 1] = True  # right foot: lifts off after j = 3 ...
CONTACT[7:, 1] = True  # ... and lands again at j = 8
N_CONTACT = int(CONTACT.sum())  # 16 foot-in-contact samples


def _synthetic(seed: int) -> tuple[HorizonKinematics, TaskState]:
    rng = np.random.default_rng(seed)

    def jac(*shape):  # well conditioned: i.i.d. Gaussian entries of unit row norm
        return rng.normal(size=shape) / math.sqrt(shape[-1])

    hk = HorizonKinematics(
        com_jacobian=jac(C, 3, NV), com_drift=0.1 * rng.normal(size=(C, 3)),
        momentum_jacobian=3.0 * jac(C, 3, NV), momentum_drift=0.3 * rng.normal(size=(C, 3)),
        foot_jacobian=jac(C, 2, 6, NV), foot_drift=0.1 * rng.normal(size=(C, 2, 6)),
        torso_jacobian=jac(C, 3, NV), torso_drift=0.1 * rng.normal(size=(C, 3)),
    )  # fmt: skip
    zmin = rng.uniform(-0.1, 0.0, (2, C)) + 0.01 * np.arange(C)
    zmax = zmin + rng.uniform(0.05, 0.15, (2, C))
    ts = TaskState(
        com=np.array([0.01, -0.02, 0.77]) + 0.01 * rng.normal(size=3),
        com_velocity=0.1 * rng.normal(size=3),
        angular_momentum=0.5 * rng.normal(size=3),
        foot_pose=0.1 * rng.normal(size=(2, 6)),
        foot_velocity=0.05 * rng.normal(size=(2, 6)),
        foot_reference=0.1 * rng.normal(size=(C, 2, 6)),
        torso_pose=0.05 * rng.normal(size=3),
        torso_velocity=0.1 * rng.normal(size=3),
        torso_reference=0.05 * rng.normal(size=(C, 3)),
        joint_position=rng.uniform(-1.0, 1.0, NJ),
        joint_velocity=0.3 * rng.normal(size=NJ),
        joint_reference=rng.uniform(-1.0, 1.0, NJ),
        com_height=0.77,
        contact=CONTACT.copy(),
        zmp_min=zmin, zmp_max=zmax, zmp_centre=0.5 * (zmin + zmax),
        dcm_tail=0.05 * rng.normal(size=2),
        f_centre=0.1 * rng.normal(size=(2, C)),
    )  # fmt: skip
    return hk, ts


LOWER = -1.5 - np.linspace(0.0, 1.0, NJ)  # distinct per joint: catches a wrong ordering
UPPER = 1.5 + np.linspace(0.5, 0.0, NJ)


def _qp(joint_limits: bool = True, tracking: str = "feasibility") -> CondensedQP:
    lower, upper = LOWER, UPPER
    return CondensedQP(
        control_steps=C, delta_t=DT, nv=NV, maps=FeasibilityMaps.build(C, DT, ETA), mass=MASS,
        gravity=GRAVITY, weights=MPCWeights(), joint_lower=lower if joint_limits else None,
        joint_upper=upper if joint_limits else None, tracking=tracking,
    )  # fmt: skip


class _Explicit:
    """Everything the QP talks about, for a batch of ``w`` (..., C, nv), sample by sample."""

    def __init__(self, hk: HorizonKinematics, ts: TaskState, w: np.ndarray):
        self.hk, self.ts, self.w = hk, ts, w
        self.com_acc = _task_acc(hk.com_jacobian, hk.com_drift, w)  # (..., C, 3)
        self.com, self.com_vel = _integrate(ts.com, ts.com_velocity, self.com_acc)
        self.ldot = _task_acc(hk.momentum_jacobian, hk.momentum_drift, w)
        self.l = ts.angular_momentum + DT * np.cumsum(self.ldot, axis=-2)  # (9), j = 1..C
        self.torso, _ = _integrate(
            ts.torso_pose, ts.torso_velocity, _task_acc(hk.torso_jacobian, hk.torso_drift, w)
        )
        self.foot, self.foot_vel = [], []
        for s in range(2):
            acc = _task_acc(hk.foot_jacobian[:, s], hk.foot_drift[:, s], w)
            p, v = _integrate(ts.foot_pose[s], ts.foot_velocity[s], acc)
            self.foot.append(p)
            self.foot_vel.append(v)
        self.q, self.qd = _integrate(ts.joint_position, ts.joint_velocity, w[..., 6:])

    def zmp(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (10) at i = 0..C−1, with the errata's angular-momentum signs."""
        x_c, acc, ld = self.com[..., :C, :], self.com_acc, self.ldot
        x_z = x_c[..., 0] - acc[..., 0] / ETA**2 - ld[..., 1] / MG
        y_z = x_c[..., 1] - acc[..., 1] / ETA**2 + ld[..., 0] / MG
        return x_z, y_z

    def dcm(self) -> np.ndarray:
        """``x_u^{k+C} = x_c^{k+C} + ẋ_c^{k+C} / η`` for x and y, (..., 2)."""
        return self.com[..., C, :2] + self.com_vel[..., C, :2] / ETA

    def residuals(self, weights: MPCWeights, maps: FeasibilityMaps, tracking: str) -> np.ndarray:
        """Weighted residuals ρ: the QP cost is ½‖ρ‖² + ½ W_v̇ ‖w‖² (up to a constant)."""
        ts = self.ts
        wj = np.asarray(weights.joint_position)
        parts = [
            math.sqrt(weights.torso_orientation) * (self.torso[..., 1:, :] - ts.torso_reference),
            math.sqrt(weights.com_height) * (self.com[..., 1:, 2] - ts.com_height),
            np.sqrt(wj) * (self.q[..., 1:, :] - ts.joint_reference),
            np.sqrt(weights.joint_velocity_ratio * wj) * self.qd[..., 1:, :],
            np.sqrt(np.asarray(weights.angular_momentum)) * self.l,
        ]
        for s in range(2):
            ref = ts.foot_reference[:, s]
            parts.append(math.sqrt(weights.foot_pose) * (self.foot[s][..., 1:, :] - ref))
        if tracking == "feasibility":
            # f^j = α x_c^j + β ẋ_c^j tracks f̃^j, j = 1..C (Section VI).
            f = maps.alpha * self.com[..., 1:, :2] + maps.beta * self.com_vel[..., 1:, :2]
            parts.append(math.sqrt(weights.feasibility) * (f - ts.f_centre.T))
        else:
            x_z, y_z = self.zmp()
            parts.append(math.sqrt(weights.zmp_tracking) * (x_z - ts.zmp_centre[0]))
            parts.append(math.sqrt(weights.zmp_tracking) * (y_z - ts.zmp_centre[1]))
        batch = self.w.shape[:-2]
        return np.concatenate([p.reshape(batch + (-1,)) for p in parts], axis=-1)


def _cost_matrices(hk, ts, qp: CondensedQP, tracking: str):
    """Dense ``H = GᵀG + W_v̇ I`` and ``g = Gᵀ e`` from the explicit residuals ρ = G w + e."""
    n = C * NV
    basis = np.concatenate([np.zeros((1, n)), np.eye(n)]).reshape(n + 1, C, NV)
    rho = _Explicit(hk, ts, basis).residuals(MPCWeights(), qp.maps, tracking)
    e = rho[0]
    G = (rho[1:] - e).T
    w_acc = MPCWeights().acceleration
    return G.T @ G + w_acc * np.eye(n), G.T @ e


@pytest.mark.parametrize("tracking", ["feasibility", "zmp"])
def test_build_cost_equals_explicit_dense_cost(tracking):
    hk, ts = _synthetic(10)
    qp = _qp(tracking=tracking)
    data = qp.build(hk, ts)
    H_ref, g_ref = _cost_matrices(hk, ts, qp, tracking)
    scale = np.abs(H_ref).max()
    np.testing.assert_allclose(data.H, H_ref, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(data.g, g_ref, rtol=0, atol=1e-10 * max(scale, np.abs(g_ref).max()))
    np.testing.assert_allclose(data.H, data.H.T, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("joint_limits", [True, False])
def test_build_shapes(joint_limits):
    hk, ts = _synthetic(11)
    data = _qp(joint_limits=joint_limits).build(hk, ts)
    n = C * NV
    assert n == 260
    n_eq = 2 + 6 * N_CONTACT
    n_in = 2 * C + (C * NJ if joint_limits else 0)
    assert n_in == (220 if joint_limits else 20)
    assert data.H.shape == (n, n) and data.g.shape == (n,)
    assert data.A_eq.shape == (n_eq, n) and data.b_eq.shape == (n_eq,)
    assert data.A_in.shape == (n_in, n)
    assert data.l.shape == (n_in,) and data.u.shape == (n_in,)
    assert np.all(data.l <= data.u)
    # Double support over the whole horizon: 2 + 6·2C rows; no contact: 2 rows.
    for contact, rows in ((np.ones((C, 2), bool), 2 + 12 * C), (np.zeros((C, 2), bool), 2)):
        ts.contact = contact
        assert _qp(joint_limits=joint_limits).build(hk, ts).A_eq.shape == (rows, n)


def test_zmp_rows_reproduce_eq_10_11():
    hk, ts = _synthetic(12)
    data = _qp().build(hk, ts)
    rng = np.random.default_rng(12)
    w = rng.normal(size=(5, C, NV))
    x_z, y_z = _Explicit(hk, ts, w).zmp()
    A, lo, up = data.A_in, data.l, data.u
    for k in range(w.shape[0]):
        z = A[: 2 * C] @ w[k].reshape(-1)
        # Rows are zmp_min − const ≤ Z w ≤ zmp_max − const, with X_z = Z w + const.
        np.testing.assert_allclose(z[:C] + ts.zmp_min[0] - lo[:C], x_z[k], atol=1e-12)
        np.testing.assert_allclose(z[C:] + ts.zmp_min[1] - lo[C : 2 * C], y_z[k], atol=1e-12)
        np.testing.assert_allclose(z[:C] + ts.zmp_max[0] - up[:C], x_z[k], atol=1e-12)
        np.testing.assert_allclose(z[C:] + ts.zmp_max[1] - up[C : 2 * C], y_z[k], atol=1e-12)
    # The angular-momentum term matters here (and has the signs of eq. 10): dropping it or
    # flipping it would change the ZMP by far more than the tolerance.
    ex = _Explicit(hk, ts, w)
    assert np.abs(ex.ldot[..., 1] / MG).max() > 1e-4
    assert np.abs(ex.ldot[..., 0] / MG).max() > 1e-4


def _varying_height(hk: HorizonKinematics, seed: int) -> None:
    """An auxiliary CoM height that moves as the long-step plan's does (0.73-0.80 m)."""
    rng = np.random.default_rng(seed)
    hk.com_height = rng.uniform(0.73, 0.80, C)
    hk.com_height_acceleration = rng.uniform(-1.5, 1.5, C)


def _qp_height(zmp_height: str, tracking: str = "feasibility") -> CondensedQP:
    return CondensedQP(
        control_steps=C, delta_t=DT, nv=NV, maps=FeasibilityMaps.build(C, DT, ETA), mass=MASS,
        gravity=GRAVITY, weights=MPCWeights(), joint_lower=LOWER, joint_upper=UPPER,
        tracking=tracking, zmp_height=zmp_height,
    )  # fmt: skip


def test_auxiliary_zmp_rows_reproduce_eq_6():
    hk, ts = _synthetic(13)
    _varying_height(hk, 13)
    data = _qp_height("auxiliary").build(hk, ts)
    w = np.random.default_rng(13).normal(size=(5, C, NV))
    ex = _Explicit(hk, ts, w)
    x_c, acc, ld = ex.com[..., :C, :], ex.com_acc, ex.ldot
    load = GRAVITY + hk.com_height_acceleration
    # Eq. (6) with z_c, z̈_c taken from the auxiliary trajectory at each sample.
    x_z = x_c[..., 0] - hk.com_height / load * acc[..., 0] - ld[..., 1] / (MASS * load)
    y_z = x_c[..., 1] - hk.com_height / load * acc[..., 1] + ld[..., 0] / (MASS * load)
    z = np.einsum("rn,kn->kr", data.A_in[: 2 * C], w.reshape(5, -1))
    np.testing.assert_allclose(z[:, :C] + ts.zmp_min[0] - data.l[:C], x_z, atol=1e-12)
    np.testing.assert_allclose(z[:, C:] + ts.zmp_min[1] - data.l[C : 2 * C], y_z, atol=1e-12)
    # The height matters: eq. (10) differs by far more than the tolerance here.
    x_10, _ = ex.zmp()
    assert np.abs(x_10 - x_z).max() > 1e-3


@pytest.mark.parametrize("tracking", ["feasibility", "zmp"])
def test_auxiliary_zmp_with_constant_height_is_eq_10(tracking):
    hk, ts = _synthetic(14)
    hk.com_height = np.full(C, GRAVITY / ETA**2)  # z̄_i = z_c
    hk.com_height_acceleration = np.zeros(C)  # z̄̈_i = 0
    const = _qp_height("constant", tracking).build(hk, ts)
    const = type(const)(**{k: np.array(v) for k, v in vars(const).items()})
    aux = _qp_height("auxiliary", tracking).build(hk, ts)
    for name in ("H", "g", "A_eq", "b_eq", "A_in", "l", "u"):
        a, b = getattr(aux, name), getattr(const, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()),
                                   err_msg=name)  # fmt: skip
    red_c = _qp_height("constant", tracking).build_reduced(hk, ts).data
    red_a = _qp_height("auxiliary", tracking).build_reduced(hk, ts).data
    for name in ("H", "g", "A_in", "l", "u"):
        a, b = getattr(red_a, name), getattr(red_c, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()),
                                   err_msg=name)  # fmt: skip


def test_zmp_height_is_validated():
    with pytest.raises(ValueError, match="zmp_height"):
        MPCConfig(zmp_height="measured")
    with pytest.raises(ValueError, match="zmp_height"):
        _qp_height("varying")


def test_stability_row_reproduces_dcm():
    hk, ts = _synthetic(13)
    data = _qp().build(hk, ts)
    rng = np.random.default_rng(13)
    w = rng.normal(size=(5, C, NV))
    dcm = _Explicit(hk, ts, w).dcm()  # (5, 2)
    for k in range(w.shape[0]):
        residual = data.A_eq[:2] @ w[k].reshape(-1) - data.b_eq[:2]
        np.testing.assert_allclose(residual, dcm[k] - ts.dcm_tail, atol=1e-12)


def test_joint_limit_rows_reproduce_eq_16():
    hk, ts = _synthetic(14)
    data = _qp().build(hk, ts)
    rng = np.random.default_rng(14)
    w = rng.normal(size=(C, NV))
    q = _Explicit(hk, ts, w).q[1:]  # (C, nj) at j = 1..C
    rows = data.A_in[2 * C :] @ w.reshape(-1)
    np.testing.assert_allclose(rows + np.tile(LOWER, C) - data.l[2 * C :],
                               q.reshape(-1), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(rows + np.tile(UPPER, C) - data.u[2 * C :],
                               q.reshape(-1), atol=1e-12)  # fmt: skip


def _affine_solution(A, b, rng):
    """A random point of ``{w : A w = b}`` (A of full row rank)."""
    w0 = np.linalg.lstsq(A, b, rcond=None)[0]
    _, _, Vt = np.linalg.svd(A)
    null = Vt[A.shape[0] :]
    return w0 + null.T @ rng.normal(size=null.shape[0])


def test_equalities_are_contact_and_stability():
    """``A_eq w = b_eq`` iff ``ṗ_sf^j = 0`` at every contact sample and ``x_u^C = x̃_u``."""
    hk, ts = _synthetic(15)
    data = _qp().build(hk, ts)
    rng = np.random.default_rng(15)
    n = C * NV
    assert np.linalg.matrix_rank(data.A_eq) == data.A_eq.shape[0]
    # (a) Solutions of the library's rows satisfy the explicit constraints (17), (15).
    for _ in range(3):
        w = _affine_solution(data.A_eq, data.b_eq, rng).reshape(C, NV)
        ex = _Explicit(hk, ts, w)
        for s in range(2):
            v = ex.foot_vel[s][1:]  # ṗ^j, j = 1..C
            np.testing.assert_allclose(v[CONTACT[:, s]], 0.0, atol=1e-10)
            if (~CONTACT[:, s]).any():  # free where not in contact
                assert np.abs(v[~CONTACT[:, s]]).max() > 1e-3
        np.testing.assert_allclose(ex.dcm(), ts.dcm_tail, atol=1e-10)
    # (b) Solutions of the explicit constraints (every contact velocity as a full sum)
    # satisfy the library's rows: the two affine sets coincide.
    basis = np.concatenate([np.zeros((1, n)), np.eye(n)]).reshape(n + 1, C, NV)
    ex = _Explicit(hk, ts, basis)
    rows = [ex.dcm() - ts.dcm_tail]
    for s in range(2):
        rows.append(ex.foot_vel[s][:, 1:][:, CONTACT[:, s]].reshape(n + 1, -1))
    lin = np.concatenate(rows, axis=1)  # (n + 1, rows): value at 0, then at each unit vector
    A_ref, b_ref = (lin[1:] - lin[0]).T, -lin[0]
    assert A_ref.shape == data.A_eq.shape
    for _ in range(3):
        w = _affine_solution(A_ref, b_ref, rng)
        np.testing.assert_allclose(data.A_eq @ w, data.b_eq, atol=1e-10)


# ---------------------------------------------------------------- real model
def test_jis_mpc_first_qp_at_rest(robot):
    from jis_gym.gait.config import gait_preset
    from jis_gym.gait.footsteps import plan_from_velocity
    from jis_gym.mpc.controller import JisMpc
    from jis_gym.sim.simulator import Simulator

    measurement = Simulator().reset()

    def xy_yaw(s: int) -> tuple[float, float, float]:
        p, R = measurement.sole_positions[s], measurement.sole_rotations[s]
        return float(p[0]), float(p[1]), math.atan2(R[1, 0], R[0, 0])

    plan = plan_from_velocity(
        gait_preset("standard"), xy_yaw(0), xy_yaw(1),
        sole_height_m=float(measurement.sole_positions[:, 2].mean()),
    )  # fmt: skip
    config = MPCConfig()
    mpc = JisMpc(robot, plan, config, measurement.q)
    out = mpc.step(measurement.q, measurement.v, measurement.time_s)
    assert out.qp_ok, out.qp_status
    region = out.region
    assert region.contains_f
    assert np.all(region.lower < region.upper)
    assert np.all(np.abs(region.normalised_offset()) < 1.0)
    # The region the controller reports is eq. (18) on its own inputs, f is α x + β ẋ.
    maps = FeasibilityMaps.build(config.control_steps, config.delta_t, config.eta)
    np.testing.assert_allclose(region.f, maps.f(out.com[:2], out.com_velocity[:2]), atol=1e-12)
    assert np.all(np.isfinite(out.q_ref)) and np.all(np.isfinite(out.joint_acceleration))
    # Predicted ZMP inside the bounds the QP imposed (up to the solver tolerance).
    _tail, zmin, zmax = mpc._region_inputs
    assert np.all(out.predicted_zmp.T >= zmin - 1e-6) and np.all(out.predicted_zmp.T <= zmax + 1e-6)


# ---------------------------------------------------------------- block-local equalities
def _solve_dense(data):
    """Minimiser of the equality-constrained QP (no inequalities) by the KKT system."""
    n, m = data.H.shape[0], data.A_eq.shape[0]
    K = np.block([[data.H, data.A_eq.T], [data.A_eq, np.zeros((m, m))]])
    return np.linalg.solve(K, np.concatenate([-data.g, data.b_eq]))[:n]


@pytest.mark.parametrize(
    ("tracking", "touchdown", "zmp_height"),
    [("feasibility", False, "constant"), ("zmp", False, "constant"),
     ("feasibility", True, "constant"), ("feasibility", False, "auxiliary"),
     ("zmp", True, "auxiliary")],
)  # fmt: skip
def test_build_reduced_is_the_same_qp(tracking, touchdown, zmp_height):
    from jis_gym.mpc.null_space import reduce_block_equalities

    hk, ts = _synthetic(21)
    _varying_height(hk, 21)
    ts.airborne = np.array([False, touchdown])
    ts.contact[0, 1] = True  # with touchdown: the right sole lands at j = 1
    qp = CondensedQP(
        control_steps=C, delta_t=DT, nv=NV, maps=FeasibilityMaps.build(C, DT, ETA), mass=MASS,
        gravity=GRAVITY, weights=MPCWeights(), joint_lower=LOWER, joint_upper=UPPER,
        tracking=tracking, touchdown=touchdown, zmp_height=zmp_height,
    )  # fmt: skip
    full = qp.build(hk, ts)
    full = type(full)(**{k: np.array(v) for k, v in vars(full).items()})
    reduced = qp.build_reduced(hk, ts)
    generic = reduce_block_equalities(full, NV)
    assert reduced is not None and generic is not None
    r, n_r = reduced.data, reduced.data.H.shape[0]
    # Left foot: 6 one-sample rows per sample; right foot: 3 samples before lift-off; the
    # landing at j = 8 keeps its full-sum rows (they involve samples 0..7).
    assert n_r < C * NV and r.A_eq.shape[0] < full.A_eq.shape[0]
    for name in ("H", "g", "A_eq", "b_eq", "A_in", "l", "u"):
        a, b = getattr(r, name), getattr(generic.data, name)
        scale = max(1.0, np.abs(b).max())
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=name)
    np.testing.assert_allclose(r.H, r.H.T, rtol=0, atol=1e-12 * np.abs(r.H).max())
    # Z is orthonormal, w_p and w_p + Z y satisfy every equality of the full QP.
    y = np.random.default_rng(0).normal(size=n_r)
    Zy = reduced.expand(y) - reduced.w_p
    np.testing.assert_allclose(np.linalg.norm(Zy), np.linalg.norm(y), rtol=1e-12)
    local = np.abs(full.A_eq).reshape(-1, C, NV).sum(axis=2).astype(bool).sum(axis=1) == 1
    np.testing.assert_allclose(full.A_eq[local] @ reduced.expand(y), full.b_eq[local], atol=1e-12)
    # The same minimiser (equality-constrained; the inequalities are projected alike).
    w_full = _solve_dense(full)
    w_red = reduced.expand(_solve_dense(r))
    np.testing.assert_allclose(w_red, w_full, rtol=0, atol=1e-8 * max(1.0, np.abs(w_full).max()))
    np.testing.assert_allclose(r.A_in @ _solve_dense(r) - full.A_in @ w_full, r.l - full.l,
                               atol=1e-8)  # fmt: skip


def _explicit_zmp(ex: _Explicit, hk: HorizonKinematics, zmp_height: str):
    """The ZMP at i = 0..C−1: eq. (10), or eq. (6) about the auxiliary trajectory."""
    if zmp_height == "constant":
        return ex.zmp()
    x_c, acc, ld = ex.com[..., :C, :], ex.com_acc, ex.ldot
    load = GRAVITY + hk.com_height_acceleration
    x_z = x_c[..., 0] - hk.com_height / load * acc[..., 0] - ld[..., 1] / (MASS * load)
    y_z = x_c[..., 1] - hk.com_height / load * acc[..., 1] + ld[..., 0] / (MASS * load)
    return x_z, y_z


@pytest.mark.parametrize("zmp_height", ["constant", "auxiliary"])
def test_reduced_rows_reproduce_eq_12_15_16(zmp_height):
    """The right-hand sides of the reduced build against the explicit predictions, not
    through :meth:`CondensedQP.build` (which takes them from the same kernel): at
    ``w = w_p + Z y`` the stability rows (15) give the DCM error, the ZMP rows (12) the ZMP
    (eq. 10 or 6) and the joint-limit rows (16), a subset in any order, the joint positions,
    for a fresh build and for one that reuses the products (the controller's re-solves)."""
    hk, ts = _synthetic(23)
    _varying_height(hk, 23)
    qp = _qp_height(zmp_height)
    first_rows, rows = np.array([0, 7]), np.array([150, 3, 17, 101, 199, 42])
    first = qp.build_reduced(hk, ts, limit_rows=first_rows)
    reuse = qp.build_reduced(hk, ts, limit_rows=rows, reuse=first)
    rng = np.random.default_rng(23)
    for reduced, sel in ((first, first_rows), (qp.build_reduced(hk, ts, limit_rows=rows), rows),
                         (reuse, rows)):  # fmt: skip
        r = reduced.data
        y = rng.normal(size=(4, r.H.shape[0]))
        w = np.stack([reduced.expand(yk) for yk in y]).reshape(4, C, NV)
        ex = _Explicit(hk, ts, w)
        np.testing.assert_allclose(y @ r.A_eq[:2].T - r.b_eq[:2], ex.dcm() - ts.dcm_tail,
                                   rtol=0, atol=1e-12)  # fmt: skip
        x_z, y_z = _explicit_zmp(ex, hk, zmp_height)
        z = y @ r.A_in[: 2 * C].T
        for bound, box in ((r.l, ts.zmp_min), (r.u, ts.zmp_max)):
            np.testing.assert_allclose(z[:, :C] + box[0] - bound[:C], x_z, rtol=0, atol=1e-12)
            np.testing.assert_allclose(z[:, C:] + box[1] - bound[C : 2 * C], y_z, rtol=0,
                                       atol=1e-12)  # fmt: skip
        q = ex.q[:, 1:].reshape(4, -1)[:, sel]  # q_j at j = 1..C, rows (j − 1) nj + joint
        lim = y @ r.A_in[2 * C :].T
        joint = sel % NJ
        np.testing.assert_allclose(lim + LOWER[joint] - r.l[2 * C :], q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(lim + UPPER[joint] - r.u[2 * C :], q, rtol=0, atol=1e-12)


def test_constraint_bounds_kernel_by_hand():
    """:func:`_constraint_bounds` on a two-sample case computed by hand (exact in binary):
    (15) ``x̃_u − x_c − (1/η + C δ) ẋ_c − Σ_i Φ_u,i ẍ_c,drift^i``, (12) the box less
    ``x_c + i δ ẋ_c + Σ_l M_il ẍ_c,drift^l ∓ l̇_{y,x},drift^i / (m g)``, (16) the limits less
    ``q^0 + j δ q̇^0``, each less its shift."""
    from jis_gym.mpc.condensed_kernels import _constraint_bounds

    x0, xd0 = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    dcm_tail, tail_gain = np.array([3.0, 4.0]), 2.0
    Phi_u = np.array([0.5, 0.25])
    com_drift = np.array([[1.0, 2.0, 9.0], [4.0, 8.0, 9.0]])  # z column unused
    M = np.array([[-0.5, 0.0], [1.0, -0.5]])
    inv_mg = np.array([0.25, 0.5])
    momentum_drift = np.array([[2.0, 4.0, 9.0], [8.0, 16.0, 9.0]])  # l̇_x, l̇_y (, l̇_z unused)
    ramp0, ramp = np.array([0.0, 0.5]), np.array([0.5, 1.0])
    zmp_min, zmp_max = np.zeros((2, 2)), np.ones((2, 2))
    q0, qd0 = np.array([0.5, -1.0]), np.array([2.0, 4.0])  # two joints
    q_min, q_max = np.array([-1.0, -2.0]), np.array([3.0, 5.0])
    limit_rows = np.array([3, 0])  # (j = 2, joint 1), (j = 1, joint 0)
    # rows: stability x, y, one contact row; ZMP x (2), y (2); the two limit rows
    shift = np.array([0.25, 0.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.125])
    b_eq = np.array([np.nan, np.nan, 7.0])
    lower, upper, zmp_const = np.empty(6), np.empty(6), np.empty((2, 2))
    _constraint_bounds(
        x0, xd0, dcm_tail, tail_gain, Phi_u, M, inv_mg, com_drift, momentum_drift, ramp0,
        zmp_min, zmp_max, q0, qd0, ramp, q_min, q_max, limit_rows, shift, b_eq, lower, upper,
        zmp_const,
    )  # fmt: skip
    # (15): x: 3 − (1 + 2·0.5) − (0.5·1 + 0.25·4) − 0.25; y: 4 − (2 − 2) − (0.5·2 + 0.25·8).
    np.testing.assert_array_equal(b_eq, [-0.75, 1.0, 6.0])
    # (12) x: 1 + 0 − 0.5·1 − 0.25·4 = −0.5; 1 + 0.25 + (1 − 2) − 0.5·16 = −7.75;
    #      y: 2 + 0 − 0.5·2 + 0.25·2 = 1.5; 2 − 0.5 + (2 − 4) + 0.5·8 = 3.5.
    np.testing.assert_array_equal(zmp_const, [[-0.5, -7.75], [1.5, 3.5]])
    # (16): joint 1 at j = 2: −1 + 1·4 = 3; joint 0 at j = 1: 0.5 + 0.5·2 = 1.5 (shift 0.125).
    np.testing.assert_array_equal(lower, [0.5, 7.25, -1.5, -3.5, -2.0 - 3.0, -1.0 - 1.625])
    np.testing.assert_array_equal(upper, [1.5, 8.25, -0.5, -2.5, 5.0 - 3.0, 3.0 - 1.625])


def test_reduction_declines_rank_deficient_rows():
    from jis_gym.mpc.condensed import QPData
    from jis_gym.mpc.null_space import reduce_block_equalities

    rng = np.random.default_rng(3)
    n = 2 * NV
    A = np.zeros((3, n))
    A[0, :NV] = rng.normal(size=NV)
    A[1, :NV] = 2.0 * A[0, :NV]  # the same row twice in block 0
    A[2] = rng.normal(size=n)
    data = QPData(H=np.eye(n), g=np.zeros(n), A_eq=A, b_eq=np.zeros(3), A_in=np.zeros((0, n)),
                  l=np.zeros(0), u=np.zeros(0))  # fmt: skip
    assert reduce_block_equalities(data, NV) is None
    A[1, :NV] = rng.normal(size=NV)
    assert reduce_block_equalities(data, NV).data.H.shape == (n - 2, n - 2)


def test_build_reduced_reuse_rebuilds_only_the_inequalities():
    hk, ts = _synthetic(22)
    qp = _qp()
    first = qp.build_reduced(hk, ts, limit_rows=np.arange(5))
    rows = np.array([0, 3, 17, 101, 150])
    again = qp.build_reduced(hk, ts, limit_rows=rows, reuse=first)
    fresh = qp.build_reduced(hk, ts, limit_rows=rows)
    for name in ("H", "g", "A_eq", "b_eq", "A_in", "l", "u"):
        np.testing.assert_allclose(
            getattr(again.data, name), getattr(fresh.data, name), rtol=0, atol=1e-12,
            err_msg=name,
        )  # fmt: skip
    assert again.data.A_in.shape[0] == 2 * C + rows.size


def test_daqp_keeps_its_model_as_the_joint_limit_rows_change():
    """The controller's joint-limit rows (16) change from tick to tick and between its
    re-solves: daqp's spare rows take them without a new setup (the working set is kept),
    and the minimiser is that of a cold solve."""
    from jis_gym.mpc.qp import QPProblem
    from jis_gym.mpc.qp_solvers import DaqpSolver

    hk, ts = _synthetic(22)
    qp = _qp()
    warm, model = DaqpSolver(), None
    for rows in (np.arange(5), np.array([0, 3, 17, 101, 150]), np.arange(12), np.array([7])):
        d = qp.build_reduced(hk, ts, limit_rows=rows).data
        problem = QPProblem(H=d.H, g=d.g, A_eq=d.A_eq, b_eq=d.b_eq, A_in=d.A_in, l=d.l, u=d.u)
        result, cold = warm.solve(problem), DaqpSolver(spare_rows=0).solve(problem)
        assert result.found and cold.found
        np.testing.assert_allclose(result.x, cold.x, rtol=0, atol=1e-9 * np.abs(cold.x).max())
        assert model is None or warm._model is model  # no setup after the first
        model = warm._model


def test_a_tilted_sole_is_landed_again_without_sliding():
    """``TaskState.tilted`` (MPCConfig.relanding_tilt_rad): a held sole rolled on an edge gets
    the touch-down rows at j = 1 (height, roll, pitch on the footprint) and keeps x, y and yaw
    of (17) there; from j = 2 on (17) holds in full. A sole that is only airborne may still
    move horizontally over its landing sample."""
    hk, ts = _synthetic(5)
    qp = CondensedQP(
        control_steps=C, delta_t=DT, nv=NV, maps=FeasibilityMaps.build(C, DT, ETA), mass=MASS,
        gravity=GRAVITY, weights=MPCWeights(), joint_lower=None, joint_upper=None,
        tracking="feasibility", touchdown=True,
    )  # fmt: skip
    assert ts.contact[:, 0].all()  # the left sole is held over the whole horizon

    def left_sole_at_1_and_2(tilted: bool):
        ts.airborne = np.array([True, False])
        ts.tilted = np.array([tilted, False])
        w = _solve_dense(qp.build(hk, ts)).reshape(C, NV)
        a0 = hk.foot_jacobian[0, 0] @ w[0] + hk.foot_drift[0, 0]
        v1 = ts.foot_velocity[0] + DT * a0
        r1 = ts.foot_pose[0] + DT * ts.foot_velocity[0] + 0.5 * DT**2 * a0
        v2 = v1 + DT * (hk.foot_jacobian[1, 0] @ w[1] + hk.foot_drift[1, 0])
        return r1, v1, v2

    r1, v1, v2 = left_sole_at_1_and_2(tilted=True)
    np.testing.assert_allclose(r1[[2, 3, 4]], ts.foot_reference[0, 0, [2, 3, 4]], atol=1e-9)
    np.testing.assert_allclose(v1[[0, 1, 5]], 0.0, atol=1e-9)
    np.testing.assert_allclose(v2, 0.0, atol=1e-9)
    _, v1, v2 = left_sole_at_1_and_2(tilted=False)
    assert np.abs(v1[[0, 1, 5]]).max() > 1e-3
    np.testing.assert_allclose(v2, 0.0, atol=1e-9)


def test_relanding_tilt_is_validated():
    from jis_gym.setups import loop_setup

    assert MPCConfig().relanding_tilt_rad == pytest.approx(0.007)  # the paper setup's
    assert loop_setup("servo").mpc.relanding_tilt_rad == 0.0
    with pytest.raises(ValueError, match="relanding_tilt_rad"):
        MPCConfig(relanding_tilt_rad=-0.01)
    with pytest.raises(ValueError, match="relanding_tilt_rad"):
        MPCConfig(relanding_tilt_rad=0.5)


@pytest.mark.parametrize("support", ["legs", "dense"])
def test_contact_null_spaces_kernel(support):
    """The compiled null spaces of the contact rows: ``E_i Z_i = 0``, ``Z_iᵀ Z_i = I``,
    ``E_i w_p^i = b_i`` with ``w_p^i`` orthogonal to ``Z_i`` (the minimum-norm solution), and
    the unit vectors of the coordinates no row involves kept as they are."""
    from jis_gym.mpc.condensed_kernels import _contact_null_spaces

    rng = np.random.default_rng(5)
    counts = np.array([6, 12, 6, 3, 12, 9, 6, 0, 6, 12])
    k_max, kz = counts.max(), NV - counts.min()
    E = np.zeros((C, k_max, NV))
    b = np.zeros((C, k_max))
    free = np.arange(6, 14)  # chest and arms: no sole row involves them
    for i, k in enumerate(counts):
        rows = rng.normal(size=(k, NV))
        if support == "legs":
            rows[:, free] = 0.0
        E[i, :k], b[i, :k] = rows, rng.normal(size=k)
    Z, w_p = np.empty((C, NV, kz)), np.empty((C, NV))
    d_min, d_max = _contact_null_spaces(E, b, counts, Z, w_p)
    assert d_min > 1e-6 * d_max
    for i, k in enumerate(counts):
        Zi = Z[i, :, : NV - k]
        np.testing.assert_allclose(E[i, :k] @ Zi, 0.0, atol=1e-12)
        np.testing.assert_allclose(Zi.T @ Zi, np.eye(NV - k), atol=1e-12)
        np.testing.assert_allclose(E[i, :k] @ w_p[i], b[i, :k], atol=1e-12)
        np.testing.assert_allclose(Zi.T @ w_p[i], 0.0, atol=1e-12)
        assert not Z[i, :, NV - k :].any()
        if support == "legs" and k:
            # the free coordinates keep their unit vectors (exactly)
            np.testing.assert_array_equal(np.sort(np.abs(Zi[free]).max(axis=1)), 1.0)
    # A block with fewer involved coordinates than rows is reported rank deficient.
    E[3, :3] = 0.0
    E[3, :3, 0] = [1.0, 2.0, 3.0]
    assert _contact_null_spaces(E, b, counts, Z, w_p)[0] == 0.0
