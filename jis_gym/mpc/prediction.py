"""Prediction matrices of Section III-B and the centroidal feasibility region of Section VI.

Time indices are relative to the current tick ``t_k``: sample ``i`` is ``t_k + i δ_t``.
Accelerations are piecewise constant over ``[t_{k+i}, t_{k+i+1})``, ``i = 0..C-1``; predicted
task positions and velocities are at ``j = 1..C`` (rows ``j − 1`` of the matrices).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def position_matrix(control_steps: int, delta_t: float) -> np.ndarray:
    """``Ψ`` of eq. (8): ``(C, C)`` lower-triangular map from task accelerations to positions.

    Propagating the double integrator (7) gives
    ``r^j = r^0 + j δ ṙ^0 + Σ_{i<j} δ² (j − i − ½) r̈^i``.
    """
    j = np.arange(1, control_steps + 1)[:, None]
    i = np.arange(control_steps)[None, :]
    return np.where(i < j, delta_t**2 * (j - i - 0.5), 0.0)


def velocity_matrix(control_steps: int, delta_t: float) -> np.ndarray:
    """``(C, C)`` map from accelerations to velocities: ``ṙ^j = ṙ^0 + Σ_{i<j} δ r̈^i``.

    The same matrix propagates the angular momentum with the first-order model (9).
    """
    return delta_t * np.tril(np.ones((control_steps, control_steps)))


def zmp_matrix(control_steps: int, delta_t: float, eta: float) -> np.ndarray:
    """``M`` of eq. (11): ``X_z = M Ẍ_c + M_l L̇ + μ`` over ``i = 0..C−1``.

    ``M = −I/η² + Ψ`` shifted down by one row, since the CoM position at sample ``i``
    depends on the accelerations of samples ``0..i−1`` only. ``−M`` is a non-singular
    M-matrix (lower triangular, negative diagonal, non-negative off-diagonal).
    """
    shifted = np.zeros((control_steps, control_steps))
    shifted[1:] = position_matrix(control_steps, delta_t)[:-1]
    return -np.eye(control_steps) / eta**2 + shifted


def dcm_row(control_steps: int, delta_t: float, eta: float) -> np.ndarray:
    """``Φ_u``: last row of ``Ψ_u``, mapping ``Ẍ_c`` to ``x_u^{k+C}`` (eq. 13, 15)."""
    return (
        position_matrix(control_steps, delta_t)[-1]
        + velocity_matrix(control_steps, delta_t)[-1] / eta
    )


@dataclass(frozen=True)
class FeasibilityMaps:
    """Constant matrices of the feasibility analysis for one ``(C, δ_t, η)``.

    Attributes:
        Phi_u: ``(C,)`` row ``Φ_u`` of eq. (15).
        M: ``(C, C)`` matrix of eq. (11).
        Phi_u_Minv: ``(C,)`` row ``Φ_u M^{-1}`` (non-positive entries, Prop. 1).
        alpha, beta: ``f = α x_c + β ẋ_c``, i.e. ``f = φ − Φ_u M^{-1} μ`` (Section VI-A).
    """

    Phi_u: np.ndarray
    M: np.ndarray
    Phi_u_Minv: np.ndarray
    alpha: float
    beta: float
    control_steps: int
    delta_t: float
    eta: float

    @classmethod
    def build(cls, control_steps: int, delta_t: float, eta: float) -> FeasibilityMaps:
        M = zmp_matrix(control_steps, delta_t, eta)
        Phi_u = dcm_row(control_steps, delta_t, eta)
        Phi_u_Minv = np.linalg.solve(M.T, Phi_u)
        # μ = x_c 1 + ẋ_c δ (0, 1, ..., C−1); φ = x_c + (1/η + C δ) ẋ_c.
        ramp = delta_t * np.arange(control_steps)
        alpha = 1.0 - Phi_u_Minv.sum()
        beta = 1.0 / eta + control_steps * delta_t - Phi_u_Minv @ ramp
        return cls(Phi_u, M, Phi_u_Minv, float(alpha), float(beta), control_steps, delta_t, eta)

    def f(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """``f^k`` of Section VI-A for CoM position and velocity (any broadcastable shape)."""
        return self.alpha * np.asarray(position) + self.beta * np.asarray(velocity)

    def region(
        self, dcm_tail: np.ndarray, zmp_min: np.ndarray, zmp_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(f^min, f^max)`` of the feasibility region ``F`` (eq. 18).

        Args:
            dcm_tail: ``x̃_u^{k+C}`` of eq. (15), shape ``(...)``.
            zmp_min, zmp_max: ZMP bounds over ``i = k..k+C−1``, shape ``(..., C)``.

        Returns:
            ``f^min = x̃_u − Φ_u M^{-1} X_z^min`` and ``f^max = x̃_u − Φ_u M^{-1} X_z^max``.
        """
        return dcm_tail - zmp_min @ self.Phi_u_Minv, dcm_tail - zmp_max @ self.Phi_u_Minv

    def centre(self, dcm_tail: np.ndarray, zmp_min: np.ndarray, zmp_max: np.ndarray) -> np.ndarray:
        """Centre ``f̃`` of the feasibility region (Section VI-B).

        The extracted text prints ``x̃_u + ½ Φ_u M^{-1}(X^min + X^max)``; the midpoint of the
        bounds (18) carries a minus sign, which is what we use.
        """
        lo, hi = self.region(dcm_tail, zmp_min, zmp_max)
        return 0.5 * (lo + hi)

    def centre_of_boxes(self, dcm_tail: np.ndarray, zmp_centre: np.ndarray) -> np.ndarray:
        """:meth:`centre` for ZMP bounds that are boxes about ``zmp_centre`` (``(..., C)``,
        the moving box of Section IV-A): ``f̃ = x̃_u − Φ_u M^{-1} X̃_z`` (the bounds' half
        widths cancel in the midpoint)."""
        return dcm_tail - zmp_centre @ self.Phi_u_Minv
