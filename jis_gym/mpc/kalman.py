"""Kalman filter of the measured CoM (paper, Section VII).

The model is a double integrator per axis with the CoM acceleration as input::

    p_{k+1} = p_k + dt v_k + dt^2/2 a_k
    v_{k+1} = v_k + dt a_k

and both the CoM position and the CoM velocity are measured (``H = I``).
The three axes (x, y, z) are filtered jointly and independently: the state is a
pair of 3-vectors (position, velocity).  Because all axes share the same model and
the same noise variances, their 2x2 covariances evolve identically; the filter
therefore keeps a *single* 2x2 covariance (three scalars) and a single 2x2 gain,
applied to all three axes.  This is exactly equivalent to three independent
2-state filters (or one 6-state filter with block-diagonal matrices).

Noise convention
----------------
``[kalman]`` of the reference simulation parameters gives ``cov_meas_pos = 1``,
``cov_meas_vel = 10``, ``cov_mod_pos = 0.1``, ``cov_mod_vel = 1``.  In the
reference implementation these are used *directly* as the diagonal of the
discrete measurement covariance ``R`` and of the discrete process covariance
``Q`` added at every controller tick (no scaling with the time step), starting
from an identity covariance.  We assume the same here:

* ``cov_meas_*`` are variances of one measurement (position [m^2], velocity
  [m^2/s^2]); they are not scaled.
* ``cov_mod_*`` are the variances of the process noise added over one nominal
  tick ``dt_ref = 0.01 s`` (our 10-ms control period).  When ``predict`` is called
  with another ``dt`` they are scaled by ``dt / dt_ref`` (random-walk convention:
  variance grows linearly with time), so at 10 ms the reference numbers are used
  unchanged.  Set ``scale_process_noise_with_dt=False`` to always add ``Q``
  unscaled.

Only the ratios Q/R set the gains; with the defaults at dt = 10 ms the
steady-state gain is about 0.27 on both the position and the velocity
innovation (small cross terms, 0.003 / 0.03), i.e. a first-order low-pass with a
time constant of roughly 3 ticks on top of the model prediction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = ["ComKalmanFilter", "KalmanConfig"]


@dataclass(frozen=True)
class KalmanConfig:
    """Noise variances of :class:`ComKalmanFilter` (see module docstring)."""

    cov_meas_pos: float = 1.0  # [m^2]          measurement variance of the CoM position
    cov_meas_vel: float = 10.0  # [m^2/s^2]     measurement variance of the CoM velocity
    cov_mod_pos: float = 0.1  # [m^2]           process variance per dt_ref, position
    cov_mod_vel: float = 1.0  # [m^2/s^2]       process variance per dt_ref, velocity
    dt_ref: float = 0.01  # [s]                 tick at which cov_mod_* are given
    initial_cov_pos: float = 1.0  # [m^2]       covariance after reset(), position
    initial_cov_vel: float = 1.0  # [m^2/s^2]   covariance after reset(), velocity
    scale_process_noise_with_dt: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "scale_process_noise_with_dt":
                if not isinstance(self.scale_process_noise_with_dt, bool | np.bool_):
                    raise ValueError("KalmanConfig.scale_process_noise_with_dt: must be a bool")
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise ValueError(f"KalmanConfig.{f.name}: must be a real number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"KalmanConfig.{f.name}: must be finite, got {v}")
            if f.name.startswith("cov_mod"):
                if v < 0.0:
                    raise ValueError(f"KalmanConfig.{f.name}: must be >= 0, got {v}")
            elif v <= 0.0:
                raise ValueError(f"KalmanConfig.{f.name}: must be > 0, got {v}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> KalmanConfig:
        """Build from a mapping such as the ``[kalman]`` table of a TOML file."""
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"KalmanConfig: unknown keys {sorted(unknown)}")
        return cls(**dict(data))


def _vec3(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"ComKalmanFilter: {name} must have shape (3,), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"ComKalmanFilter: {name} contains NaN or infinite entries")
    return arr


def _floats3(name: str, value: Any) -> list[float]:
    """``value`` as three finite Python floats (validated as :func:`_vec3`, cheaper: the
    filter's arithmetic on 3-vectors runs on Python floats, the same IEEE operations)."""
    if type(value) is np.ndarray and value.shape == (3,) and value.dtype == np.float64:
        x = value.tolist()
    else:
        x = _vec3(name, value).tolist()
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        _vec3(name, value)  # raises, naming the entries
    return x


class ComKalmanFilter:
    """Double-integrator Kalman filter of CoM position and velocity (3 axes).

    Typical use, once per control tick::

        kf = ComKalmanFilter()
        kf.reset(p0, v0)
        ...
        p_f, v_f = kf.step(p_meas, v_meas, com_acc_applied, dt)

    ``step`` = ``predict(acceleration, dt)`` then ``update(p_meas, v_meas)``.
    ``acceleration`` is the CoM acceleration applied over the interval that just
    ended (e.g. the one commanded at the previous tick).  If ``update``/``step``
    is called before ``reset``, the filter is initialised with the measurement.
    The state lives in preallocated arrays; the returned arrays are fresh copies.
    """

    def __init__(self, config: KalmanConfig | None = None):
        if config is None:
            config = KalmanConfig()
        if not isinstance(config, KalmanConfig):
            raise TypeError("ComKalmanFilter: config must be a KalmanConfig")
        self.config = config
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._initialized = False
        # shared 2x2 covariance [[p00, p01], [p01, p11]]
        self._p00 = config.initial_cov_pos
        self._p01 = 0.0
        self._p11 = config.initial_cov_vel

    # ------------------------------------------------------------------ state access
    @property
    def initialized(self) -> bool:
        return self._initialized

    @property
    def position(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def velocity(self) -> np.ndarray:
        return self._vel.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Per-axis 2x2 covariance of (position, velocity) (same for all axes)."""
        return np.array([[self._p00, self._p01], [self._p01, self._p11]])

    # ------------------------------------------------------------------ API
    def reset(self, position, velocity=None) -> None:
        """Set the state (velocity defaults to zero) and the initial covariance."""
        p = _vec3("position", position)
        v = np.zeros(3) if velocity is None else _vec3("velocity", velocity)
        self._pos[:] = p
        self._vel[:] = v
        self._p00 = self.config.initial_cov_pos
        self._p01 = 0.0
        self._p11 = self.config.initial_cov_vel
        self._initialized = True

    def predict(self, acceleration, dt: float) -> None:
        """Propagate the state with the double integrator over ``dt`` seconds."""
        if not self._initialized:
            raise RuntimeError("ComKalmanFilter.predict: call reset() (or update()) first")
        ax, ay, az = _floats3("acceleration", acceleration)
        dt = self._check_dt(dt)
        c = self.config
        # x <- F x + G a (per axis: p + dt v + dt²/2 a, v + dt a)
        (px, py, pz), (vx, vy, vz) = self._pos.tolist(), self._vel.tolist()
        h = 0.5 * dt * dt
        self._pos[:] = (px + vx * dt + ax * h, py + vy * dt + ay * h, pz + vz * dt + az * h)
        self._vel[:] = (vx + ax * dt, vy + ay * dt, vz + az * dt)
        # P <- F P F^T + Q,  F = [[1, dt], [0, 1]]
        p00, p01, p11 = self._p00, self._p01, self._p11
        s = dt / c.dt_ref if c.scale_process_noise_with_dt else 1.0
        self._p00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + s * c.cov_mod_pos
        self._p01 = p01 + dt * p11
        self._p11 = p11 + s * c.cov_mod_vel

    def update(self, measured_position, measured_velocity) -> tuple[np.ndarray, np.ndarray]:
        """Correct with a measurement of CoM position and velocity; returns (p, v)."""
        zp = _floats3("measured_position", measured_position)
        zv = _floats3("measured_velocity", measured_velocity)
        if not self._initialized:
            self.reset(zp, zv)
            return self.position, self.velocity
        c = self.config
        p00, p01, p11 = self._p00, self._p01, self._p11
        r0, r1 = c.cov_meas_pos, c.cov_meas_vel
        # S = P + R, K = P S^{-1}
        s00, s01, s11 = p00 + r0, p01, p11 + r1
        det = s00 * s11 - s01 * s01
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        k00 = p00 * i00 + p01 * i01
        k01 = p00 * i01 + p01 * i11
        k10 = p01 * i00 + p11 * i01
        k11 = p01 * i01 + p11 * i11
        # innovations y = z - x, per axis: p + k00 y_p + k01 y_v, v + k10 y_p + k11 y_v
        pos, vel = self._pos.tolist(), self._vel.tolist()
        yp = [z - x for z, x in zip(zp, pos, strict=True)]
        yv = [z - x for z, x in zip(zv, vel, strict=True)]
        self._pos[:] = [x + (k00 * a + k01 * b) for x, a, b in zip(pos, yp, yv, strict=True)]
        self._vel[:] = [x + (k10 * a + k11 * b) for x, a, b in zip(vel, yp, yv, strict=True)]
        # Joseph form: P <- (I-K) P (I-K)^T + K R K^T (symmetric, PSD-preserving)
        a00, a01, a10, a11 = 1.0 - k00, -k01, -k10, 1.0 - k11
        b00 = a00 * p00 + a01 * p01
        b01 = a00 * p01 + a01 * p11
        b10 = a10 * p00 + a11 * p01
        b11 = a10 * p01 + a11 * p11
        self._p00 = b00 * a00 + b01 * a01 + r0 * k00 * k00 + r1 * k01 * k01
        self._p01 = b00 * a10 + b01 * a11 + r0 * k00 * k10 + r1 * k01 * k11
        self._p11 = b10 * a10 + b11 * a11 + r0 * k10 * k10 + r1 * k11 * k11
        return self.position, self.velocity

    def step(
        self, measured_position, measured_velocity, acceleration, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``predict(acceleration, dt)`` then ``update(...)``; returns filtered (p, v).

        On the very first call (not initialised) the filter is initialised with the
        measurement and the prediction is skipped.
        """
        if self._initialized:
            self.predict(acceleration, dt)
        else:
            _vec3("acceleration", acceleration)
            self._check_dt(dt)
        return self.update(measured_position, measured_velocity)

    def steady_state_gain(self, dt: float | None = None, iters: int = 10000) -> np.ndarray:
        """2x2 steady-state gain K (acting on [pos, vel] innovations) for tick ``dt``."""
        dt = self.config.dt_ref if dt is None else self._check_dt(dt)
        f = ComKalmanFilter(self.config)
        f.reset(np.zeros(3), np.zeros(3))
        z = np.zeros(3)
        prev = None
        for _ in range(iters):
            f.predict(z, dt)
            P = f.covariance
            K = P @ np.linalg.inv(P + np.diag([self.config.cov_meas_pos, self.config.cov_meas_vel]))
            f.update(z, z)
            if prev is not None and np.abs(K - prev).max() < 1e-14:
                break
            prev = K
        return K

    @staticmethod
    def _check_dt(dt) -> float:
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"ComKalmanFilter: dt must be a number, got {dt!r}") from None
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"ComKalmanFilter: dt must be finite and > 0, got {dt}")
        return dt
