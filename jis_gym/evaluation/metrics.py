"""Per-tick log of a closed-loop run and the metrics computed from it (pure functions)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from jis_gym.robot import description as desc

__all__ = [
    "ScenarioLog",
    "arm_swing",
    "compute_metrics",
    "convex_hull",
    "point_in_convex_polygon",
]

_L_SHOULDER = desc.joint_index("L_SHOULDER_P")
_R_SHOULDER = desc.joint_index("R_SHOULDER_P")
_L_HIP = desc.joint_index("L_HIP_P")
_R_HIP = desc.joint_index("R_HIP_P")


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of ``(N, 2)`` points, counter-clockwise, ``(M, 2)`` (Andrew's chain)."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def point_in_convex_polygon(point: np.ndarray, hull: np.ndarray, tol: float = 1e-4) -> bool:
    """Whether ``point`` lies in the counter-clockwise convex ``hull`` (within ``tol`` [m])."""
    p = np.asarray(point, dtype=float)
    if not np.all(np.isfinite(p)) or len(hull) == 0:
        return False
    if len(hull) == 1:
        return bool(np.linalg.norm(p - hull[0]) <= tol)
    if len(hull) == 2:
        a, b = hull
        ab = b - a
        s = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
        return bool(np.linalg.norm(a + s * ab - p) <= tol)
    edges = np.roll(hull, -1, axis=0) - hull
    rel = p - hull
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    dist = cross / np.maximum(np.linalg.norm(edges, axis=1), 1e-18)  # signed, > 0 inside
    return bool(np.all(dist >= -tol))


@dataclass
class ScenarioLog:
    """Per-tick record of a run (row ``k`` is the state after tick ``k``).

    Attributes:
        time: ``(N,)`` [s]; com: ``(N, 3)`` [m]; zmp: ``(N, 2)`` measured ZMP [m] (NaN
        without contact); contact: ``(N, 2)`` left/right sole contact; zmp_inside: ``(N,)``
        the measured ZMP lies in the convex hull of the soles in contact (False without
        contact); sole_positions: ``(N, 2, 3)``; joints: ``(N, 20)`` [rad]; torso_pitch,
        torso_tilt: ``(N,)`` [rad]; qp_ok: ``(N,)``; qp_status: N strings; mpc_time:
        ``(N,)`` controller iteration [s]; tick_time: ``(N,)`` controller + simulator [s];
        push_force: ``(N, 3)`` [N].
    """

    time: np.ndarray
    com: np.ndarray
    zmp: np.ndarray
    contact: np.ndarray
    zmp_inside: np.ndarray
    sole_positions: np.ndarray
    joints: np.ndarray
    torso_pitch: np.ndarray
    torso_tilt: np.ndarray
    qp_ok: np.ndarray
    qp_status: list[str]
    mpc_time: np.ndarray
    tick_time: np.ndarray
    push_force: np.ndarray

    def __len__(self) -> int:
        return len(self.time)

    @classmethod
    def from_rows(cls, rows: list[dict[str, Any]]) -> ScenarioLog:
        kwargs: dict[str, Any] = {}
        shapes = {"com": (0, 3), "zmp": (0, 2), "contact": (0, 2), "sole_positions": (0, 2, 3),
                  "joints": (0, desc.N_JOINTS), "push_force": (0, 3)}  # fmt: skip
        for f in fields(cls):
            values = [r[f.name] for r in rows]
            if f.name == "qp_status":
                kwargs[f.name] = [str(v) for v in values]
            elif values:
                kwargs[f.name] = np.array(values)
            else:
                kwargs[f.name] = np.zeros(shapes.get(f.name, (0,)))
        kwargs["contact"] = kwargs["contact"].astype(bool)
        kwargs["zmp_inside"] = kwargs["zmp_inside"].astype(bool)
        kwargs["qp_ok"] = kwargs["qp_ok"].astype(bool)
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        return {
            f.name: (getattr(self, f.name) if f.name == "qp_status"
                     else np.asarray(getattr(self, f.name)).tolist())
            for f in fields(self)
        }  # fmt: skip


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def arm_swing(
    joints: np.ndarray,
    time: np.ndarray | None = None,
    *,
    min_amplitude_rad: float = math.radians(1),
) -> dict[str, Any]:
    """Arm swing amplitude and its phase with respect to the same-side hip pitch.

    Amplitude: half the peak-to-peak range of each shoulder pitch, averaged over both arms.
    Phase: Pearson correlation of each shoulder pitch with the same-side hip pitch (both
    de-meaned, same axis convention), averaged over both sides; ``"in opposition"`` when
    it is below -0.3 (the arm swings back as the same-side leg swings forward, as in human
    walking), ``"in phase"`` above 0.3, ``"unclear"`` in between, ``"no swing"`` when the
    amplitude is below ``min_amplitude_rad``. The lag [s] is the shift of the same-side hip
    signal that maximises its anti-correlation with the shoulder, within ± 1 s.
    """
    joints = np.asarray(joints, dtype=float)
    out: dict[str, Any] = {
        "arm_swing_amplitude_deg": None, "arm_swing_amplitude_left_deg": None,
        "arm_swing_amplitude_right_deg": None, "arm_hip_correlation": None,
        "arm_swing_phase": "no data", "arm_hip_opposition_lag_s": None,
    }  # fmt: skip
    if len(joints) < 3:
        return out
    amps, corrs, lags = [], [], []
    dt = float(np.median(np.diff(time))) if time is not None and len(time) > 1 else 0.01
    for sh, hip in ((_L_SHOULDER, _L_HIP), (_R_SHOULDER, _R_HIP)):
        a = joints[:, sh] - joints[:, sh].mean()
        h = joints[:, hip] - joints[:, hip].mean()
        amps.append(0.5 * (joints[:, sh].max() - joints[:, sh].min()))
        na, nh = np.linalg.norm(a), np.linalg.norm(h)
        if na < 1e-12 or nh < 1e-12:
            corrs.append(0.0)
            continue
        corrs.append(float(np.dot(a, h) / (na * nh)))
        max_shift = min(len(a) - 2, int(round(1.0 / dt)))
        shifts = np.arange(-max_shift, max_shift + 1)
        xc = np.array([
            np.dot(a[max(0, s):len(a) + min(0, s)], h[max(0, -s):len(h) - max(0, s)])
            for s in shifts
        ])  # fmt: skip
        lags.append(float(shifts[int(np.argmin(xc))] * dt))
    amp = float(np.mean(amps))
    corr = float(np.mean(corrs))
    out.update(
        arm_swing_amplitude_deg=math.degrees(amp),
        arm_swing_amplitude_left_deg=math.degrees(amps[0]),
        arm_swing_amplitude_right_deg=math.degrees(amps[1]),
        arm_hip_correlation=corr,
        arm_hip_opposition_lag_s=float(np.mean(lags)) if lags else None,
    )
    if amp < min_amplitude_rad:
        out["arm_swing_phase"] = "no swing"
    elif corr < -0.3:
        out["arm_swing_phase"] = "in opposition"
    elif corr > 0.3:
        out["arm_swing_phase"] = "in phase"
    else:
        out["arm_swing_phase"] = "unclear"
    return out


def steps_completed(log: ScenarioLog, footsteps: list[dict[str, Any]], t_last: float) -> int:
    """Swings, in order, whose foot was measured back on the floor before the run ended.

    Swing ``s`` (footprint ``s + 2``) counts when its foot is measured in contact at some
    tick in ``[t_land - 0.2 s, t_land + 0.5 s]`` after having been lifted off (a
    touch-down up to 0.5 s late still counts), before the end of the run or the fall;
    counting stops at the first swing that does not land.
    """
    count = 0
    for fs in footsteps[2:]:
        t_land = fs["t_land"]
        if t_land - 0.2 > t_last + 1e-9:
            break
        side = 0 if fs["foot"] == "left" else 1
        window = (log.time >= t_land - 0.2) & (log.time <= t_land + 0.5 + 1e-9)
        swing = (log.time >= fs["t_start"]) & (log.time <= t_land + 0.5 + 1e-9)
        lifted = np.flatnonzero(swing & ~log.contact[:, side])
        if not lifted.size or not np.any(
            log.contact[window & (log.time > log.time[lifted[0]]), side]
        ):
            break
        count += 1
    return count


def compute_metrics(
    log: ScenarioLog,
    *,
    scenario: str,
    footsteps: list[dict[str, Any]],
    fell_at_s: float | None,
    fall_reason: str | None,
    joint_lower: np.ndarray,
    joint_upper: np.ndarray,
    walk_interval_s: tuple[float, float] | None = None,
    wall_time_s: float | None = None,
) -> dict[str, Any]:
    """The metrics of one run from its log.

    Args:
        walk_interval_s: the plan's walk, ``(first lift-off, landing of the last full
            step)`` (:func:`jis_gym.evaluation.scenario.run_scenario`); arm swing is
            measured over it (cut at the fall). None: the whole log.
    """
    n = len(log)
    t_last = float(log.time[-1]) if n else 0.0
    com_xy = log.com[:, :2] if n else np.zeros((0, 2))
    distance = float(np.linalg.norm(com_xy[-1] - com_xy[0])) if n >= 2 else 0.0
    duration = float(log.time[-1] - log.time[0]) if n >= 2 else 0.0
    has_contact = log.contact.any(axis=1) if n else np.zeros(0, bool)
    inside = log.zmp_inside[has_contact]
    viol = np.maximum(np.maximum(joint_lower - log.joints, log.joints - joint_upper), 0.0)
    mpc_ms = 1e3 * log.mpc_time[np.isfinite(log.mpc_time)] if n else np.zeros(0)
    tick_ms = 1e3 * log.tick_time[np.isfinite(log.tick_time)] if n else np.zeros(0)
    if walk_interval_s is not None and n:
        sel = (log.time >= walk_interval_s[0]) & (log.time <= walk_interval_s[1])
    else:
        sel = np.ones(n, bool)
    swing = arm_swing(log.joints[sel], log.time[sel]) if n else arm_swing(np.zeros((0, 20)))
    wall = wall_time_s if wall_time_s is not None else float(np.sum(log.tick_time)) if n else 0.0
    metrics: dict[str, Any] = {
        "scenario": scenario,
        "success": fell_at_s is None,
        "fell_at_s": fell_at_s,
        "fall_reason": fall_reason,
        "duration_s": t_last,
        "ticks": n,
        "distance_m": distance,
        "mean_speed_mps": distance / duration if duration > 0 else 0.0,
        "steps_planned": max(len(footsteps) - 2, 0),
        "steps_completed": steps_completed(log, footsteps, t_last) if n else 0,
        "zmp_inside_fraction": float(inside.mean()) if inside.size else None,
        "contact_ticks": int(has_contact.sum()),
        "max_joint_limit_violation_rad": float(viol.max()) if viol.size else 0.0,
        "qp_failures": int(np.sum(~log.qp_ok)) if n else 0,
        "mpc_ms_median": _finite_or_none(float(np.median(mpc_ms))) if mpc_ms.size else None,
        "mpc_ms_p95": _finite_or_none(float(np.percentile(mpc_ms, 95))) if mpc_ms.size else None,
        "tick_ms_median": float(np.median(tick_ms)) if tick_ms.size else None,
        "torso_pitch_max_deg": math.degrees(float(np.max(np.abs(log.torso_pitch)))) if n else 0.0,
        "torso_tilt_max_deg": math.degrees(float(np.max(log.torso_tilt))) if n else 0.0,
        "com_height_min_m": float(log.com[:, 2].min()) if n else None,
        "real_time_factor": (t_last / wall) if wall and wall > 0 else None,
        **swing,
    }
    return metrics
