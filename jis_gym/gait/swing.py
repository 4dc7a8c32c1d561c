"""Swing-foot and torso-orientation references (paper Section VII).

"The desired swing trajectory follows a linear profile for x and y and a parabolic profile
along z, with maximum height equal to 0.06 m." With the swing progress
``α = (t - t_start) / (t_land - t_start) ∈ [0, 1]`` between the lift-off footprint ``p⁰``
and the landing footprint ``p¹``:

    p_xy(t) = p⁰_xy + α (p¹_xy - p⁰_xy)
    p_z(t)  = p⁰_z + α (p¹_z - p⁰_z) + 4 h α (1 - α)          (apex h at α = 1/2)
    ψ(t)    = ψ¹ - (1 - α) wrap(ψ¹ - ψ⁰)                        (yaw, linear)

whose analytic derivatives, with ``T_s = t_land - t_start``, are

    ṗ_xy = (p¹_xy - p⁰_xy) / T_s,    ṗ_z = (p¹_z - p⁰_z) / T_s + 4 h (1 - 2 α) / T_s,
    p̈_xy = 0,                        p̈_z = -8 h / T_s²,          ψ̇ = wrap(ψ¹ - ψ⁰) / T_s.

A swing redirected in flight (its landing footprint or touch-down time changed at ``t_s``,
:func:`redirect_swing`) adds to this path the difference ``e`` between the reference it
was following and the new path at ``t_s``, blended out by the cubic Hermite basis with
``s = (t − t_s) / (t_land − t_s)``:

    e(t) = h₀₀(s) e(t_s) + h₁₀(s) (t_land − t_s) ė(t_s),
    h₀₀ = 2s³ − 3s² + 1,   h₁₀ = s³ − 2s² + s,

so position and velocity stay continuous at ``t_s`` and the correction is gone, with zero
rate, at the touch-down.

A foot in contact returns its footprint with zero velocity and acceleration. The vertical
velocity of a parabola does not vanish at its ends (it is ``±4 h / T_s`` there), so the
reference velocity is discontinuous at lift-off and touch-down, as in the paper's
reference implementation; the position is continuous.

The torso yaw reference is the mean of the two feet yaws; when walking straight it equals
the starting orientation, as in the paper ("the torso reference angle is always assumed to
be equal to the starting orientation").
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from jis_gym.gait.config import Foot
from jis_gym.gait.footsteps import EVENT_TOLERANCE_S, FootstepPlan, SwingRedirect, wrap_angle

__all__ = [
    "FootTrajectory",
    "redirect_swing",
    "feet_pose_reference",
    "feet_reference",
    "foot_reference",
    "torso_yaw_reference",
]


class FootTrajectory(NamedTuple):
    """Reference of one foot's sole frame at ``N`` times (unpacks like a tuple).

    Attributes:
        position: ``(N, 3)`` position [m].
        velocity: ``(N, 3)`` linear velocity [m/s].
        acceleration: ``(N, 3)`` linear acceleration [m/s²].
        yaw: ``(N,)`` yaw [rad].
        yaw_rate: ``(N,)`` yaw rate [rad/s].
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    yaw: NDArray[np.float64]
    yaw_rate: NDArray[np.float64]


def foot_reference(
    plan: FootstepPlan, foot: Foot, t: ArrayLike, *, time_law: str | None = None
) -> FootTrajectory:
    """Reference pose and its derivatives for one foot (Section VII).

    Args:
        plan: The footstep plan.
        foot: ``"left"`` or ``"right"``.
        t: Times [s], shape ``(N,)``; before the start and after the end of the plan the
            foot rests on its initial / final footprint.
        time_law: ``"linear"`` or ``"quintic"`` to override ``plan.config.swing_time_law``.

    Returns:
        The :class:`FootTrajectory` (position, velocity, acceleration, yaw, yaw rate).
    """
    t = np.asarray(t, dtype=float)
    return _reference(plan, plan.footprint_index(foot, t), t, time_law)


def _progress(plan: FootstepPlan, target: NDArray[np.int64], t: NDArray[np.float64], law: str):
    """``(origin, swinging, duration, phase, alpha)`` of :func:`_reference`: the footprint
    lifted off from, the swing mask, its duration, progress and path parameter."""
    origin = np.where(target >= 2, target - 2, target)  # footprint it lifted off from
    t_start, t_land = plan.t_start[target], plan.t_land[target]
    # Events read on the plan's clock (EVENT_TOLERANCE_S), as footprint_index does.
    t_event = t + EVENT_TOLERANCE_S
    swinging = (t_event >= t_start) & (t_event < t_land)
    duration = np.where(swinging, t_land - t_start, 1.0)
    phase = np.where(swinging, np.maximum(t - t_start, 0.0) / duration, 1.0)
    # Time law along the swing path: s(phase) = phase (the paper), or a quintic that
    # starts and ends at rest.
    if law not in ("linear", "quintic"):
        raise ValueError(f"time_law must be 'linear' or 'quintic', got {law!r}")
    alpha = phase**3 * (10.0 - 15.0 * phase + 6.0 * phase**2) if law == "quintic" else phase
    return origin, swinging, duration, phase, alpha


def _pose(plan: FootstepPlan, origin, target, alpha):
    """``(position, yaw, delta, yaw_change)`` along the swing path at parameter ``alpha``."""
    p0, p1 = plan.positions[origin], plan.positions[target]
    delta = p1 - p0
    height = plan.config.swing_height_m
    # Path in the path parameter α: linear in x, y, parabolic in z (Section VII).
    position = p0 + alpha[..., None] * delta
    position[..., 2] += 4.0 * height * alpha * (1.0 - alpha)
    yaw_change = wrap_angle(plan.yaws[target] - plan.yaws[origin])
    yaw = plan.yaws[target] - (1.0 - alpha) * yaw_change
    return position, yaw, delta, yaw_change


def _redirect_terms(plan: FootstepPlan, target, t, swinging, derivatives: bool):
    """The blended-out redirect correction ``(e, ė, ë)``, each ``(..., 4)`` (x, y, z, yaw),
    or ``None`` when no swing of ``plan`` was redirected (module docstring)."""
    table = plan.redirects
    if table is None:
        return None
    t_r, offset, rate = (a[target] for a in table)
    t_land = plan.t_land[target]
    active = swinging & (t + EVENT_TOLERANCE_S >= t_r)  # NaN t_r: False
    span = np.where(active, t_land - np.where(active, t_r, 0.0), 1.0)
    s = np.where(active, np.clip((t - np.where(active, t_r, 0.0)) / span, 0.0, 1.0), 1.0)
    e0 = np.where(active[..., None], offset, 0.0)
    de0 = np.where(active[..., None], rate, 0.0) * span[..., None]
    s2, s3 = s * s, s * s * s
    e = (2 * s3 - 3 * s2 + 1)[..., None] * e0 + (s3 - 2 * s2 + s)[..., None] * de0
    if not derivatives:
        return e, None, None
    de = ((6 * s2 - 6 * s)[..., None] * e0 + (3 * s2 - 4 * s + 1)[..., None] * de0) / span[
        ..., None
    ]
    dde = ((12 * s - 6)[..., None] * e0 + (6 * s - 4)[..., None] * de0) / (span**2)[..., None]
    return e, de, dde


def _reference(
    plan: FootstepPlan,
    target: NDArray[np.int64],
    t: NDArray[np.float64],
    time_law: str | None,
    redirects: bool = True,
) -> FootTrajectory:
    """:func:`foot_reference` for footprint indices ``target`` at times ``t`` (same shape,
    any number of dimensions: the feet can be evaluated in one pass). ``target`` is the
    footprint the foot is on, or moving to."""
    law = plan.config.swing_time_law if time_law is None else time_law
    origin, swinging, duration, phase, alpha = _progress(plan, target, t, law)
    # ds, dds: derivatives of the time law with respect to phase.
    if law == "quintic":
        ds = 30.0 * phase**2 * (1.0 - phase) ** 2
        dds = 60.0 * phase * (1.0 - phase) * (1.0 - 2.0 * phase)
    else:
        ds, dds = np.ones_like(phase), np.zeros_like(phase)
    ds = np.where(swinging, ds, 0.0)
    dds = np.where(swinging, dds, 0.0)

    position, yaw, delta, yaw_change = _pose(plan, origin, target, alpha)
    height = plan.config.swing_height_m
    dp = np.broadcast_to(delta, position.shape).copy()  # ∂p/∂α
    dp[..., 2] += 4.0 * height * (1.0 - 2.0 * alpha)
    ddp = np.zeros_like(position)  # ∂²p/∂α²
    ddp[..., 2] = -8.0 * height
    rate = ds / duration
    velocity = dp * rate[..., None]
    acceleration = ddp * (rate**2)[..., None] + dp * (dds / duration**2)[..., None]
    yaw_rate = yaw_change * rate
    correction = _redirect_terms(plan, target, t, swinging, True) if redirects else None
    if correction is not None:
        e, de, dde = correction
        position = position + e[..., :3]
        velocity = velocity + de[..., :3]
        acceleration = acceleration + dde[..., :3]
        yaw = yaw + e[..., 3]
        yaw_rate = yaw_rate + de[..., 3]
    return FootTrajectory(position, velocity, acceleration, yaw, yaw_rate)


def feet_pose_reference(
    plan: FootstepPlan, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Reference positions ``(2, N, 3)`` and yaws ``(2, N)`` of (left, right): those of
    :func:`feet_reference` without the derivatives (what the controller reads each tick)."""
    t = np.asarray(t, dtype=float)
    if plan.redirects is None and t.ndim == 1:
        # The same formulas sample by sample, compiled (this runs every control tick).
        position, yaw = np.empty((2, t.size, 3)), np.empty((2, t.size))
        _feet_pose(
            t, *plan.foot_footprints, plan.t_start, plan.t_land,
            plan.positions, plan.yaws, plan.config.swing_height_m,
            plan.config.swing_time_law == "quintic", EVENT_TOLERANCE_S, position, yaw,
        )  # fmt: skip
        return position, yaw
    target = np.array([plan.footprint_index("left", t), plan.footprint_index("right", t)])
    origin, swinging, _, _, alpha = _progress(plan, target, t, plan.config.swing_time_law)
    position, yaw, _, _ = _pose(plan, origin, target, alpha)  # t broadcasts
    correction = _redirect_terms(plan, target, np.broadcast_to(t, target.shape), swinging, False)
    if correction is not None:
        position = position + correction[0][..., :3]
        yaw = yaw + correction[0][..., 3]
    return position, yaw


@numba.njit(cache=True)
def _feet_pose(
    t, left_steps, right_steps, t_start, t_land, positions, yaws, height, quintic, tolerance,
    position, yaw,
):  # fmt: skip  # pragma: no cover - compiled
    """:func:`feet_pose_reference` of a plan without redirected swings, time by time.

    Args:
        t: ``(N,)`` times [s]; left_steps, right_steps: each foot's footprints in order
            (:attr:`FootstepPlan.foot_footprints`); t_start, t_land, positions, yaws: the plan's
            footprint tables; height: the swing apex [m]; quintic: the time law;
            tolerance: :data:`EVENT_TOLERANCE_S`.
        position: ``(2, N, 3)`` output; yaw: ``(2, N)`` output.

    :meth:`FootstepPlan.footprint_index`, :func:`_progress` and :func:`_pose` on scalars:
    the footprint the foot is on or swinging to (the last one of the foot whose swing has
    started), the one it lifted off from, the path parameter ``α`` and the pose on the path
    (module docstring).
    """
    two_pi = 2.0 * np.pi
    for foot in range(2):
        steps = left_steps if foot == 0 else right_steps
        for n in range(t.shape[0]):
            t_event = t[n] + tolerance
            k = 0  # the last footprint of the foot whose t_start <= t_event (the first one)
            while k + 1 < steps.shape[0] and t_start[steps[k + 1]] <= t_event:
                k += 1
            target = steps[k]
            origin = target - 2 if target >= 2 else target
            swinging = t_event >= t_start[target] and t_event < t_land[target]
            if swinging:
                duration = t_land[target] - t_start[target]
                phase = max(t[n] - t_start[target], 0.0) / duration
            else:
                phase = 1.0
            if quintic:
                alpha = phase**3 * (10.0 - 15.0 * phase + 6.0 * phase**2)
            else:
                alpha = phase
            for a in range(3):
                p0 = positions[origin, a]
                position[foot, n, a] = p0 + alpha * (positions[target, a] - p0)
            position[foot, n, 2] += 4.0 * height * alpha * (1.0 - alpha)
            yaw_change = (yaws[target] - yaws[origin] + np.pi) % two_pi - np.pi
            yaw[foot, n] = yaws[target] - (1.0 - alpha) * yaw_change


def redirect_swing(previous: FootstepPlan, plan: FootstepPlan, t: float) -> FootstepPlan:
    """``plan`` with the swing in progress at ``t`` redirected from ``previous`` without a
    jump: its reference keeps the position and velocity it had under ``previous`` at ``t``
    and converges to ``plan``'s path by the touch-down (module docstring).

    ``plan`` is ``previous`` with footprints shifted and/or the swing re-timed
    (:meth:`FootstepPlan.adjusted`, :meth:`FootstepPlan.retimed`). Without a swing in
    progress at ``t`` (double support, or a swing that has not started), or when the
    swing's path is unchanged, ``plan`` is returned as it is.
    """
    t_arr = np.array([float(t)])
    for foot in ("left", "right"):
        j = int(plan.footprint_index(foot, t_arr)[0])
        if j < 2 or not plan.t_start[j] <= t + EVENT_TOLERANCE_S < plan.t_land[j]:
            continue
        if plan.footsteps[j] == previous.footsteps[j]:
            return plan  # the same landing and timing: the swing goes on as it was
        before = foot_reference(previous, foot, t_arr)
        target = plan.footprint_index(foot, t_arr)
        after = _reference(plan, target, t_arr, None, redirects=False)  # the new path alone
        steps = list(plan.footsteps)
        offset = np.append(before.position[0] - after.position[0],
                           wrap_angle(before.yaw[0] - after.yaw[0]))  # fmt: skip
        rate = np.append(before.velocity[0] - after.velocity[0],
                         before.yaw_rate[0] - after.yaw_rate[0])  # fmt: skip
        if not (np.any(np.abs(offset) > 1e-12) or np.any(np.abs(rate) > 1e-12)):
            steps[j] = replace(steps[j], redirect=None)
            return FootstepPlan(footsteps=tuple(steps), config=plan.config)
        steps[j] = replace(steps[j], redirect=SwingRedirect(t_s=float(t), offset=tuple(offset),
                                                            rate=tuple(rate)))  # fmt: skip
        return FootstepPlan(footsteps=tuple(steps), config=plan.config)
    return plan


def feet_reference(plan: FootstepPlan, t: ArrayLike) -> tuple[FootTrajectory, FootTrajectory]:
    """References of both feet, ``(left, right)``; see :func:`foot_reference` (both feet
    in one vectorised pass: this runs every control tick)."""
    t = np.asarray(t, dtype=float)
    target = np.stack([plan.footprint_index("left", t), plan.footprint_index("right", t)])
    both = _reference(plan, target, np.broadcast_to(t, target.shape), None)
    return tuple(FootTrajectory(*(field[side] for field in both)) for side in (0, 1))


def torso_yaw_reference(
    plan: FootstepPlan, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Torso yaw reference: the mean of the two feet yaws (Section VII).

    Walking straight, both feet keep the starting orientation, and so does the torso.

    Args:
        plan: The footstep plan.
        t: Times [s], shape ``(N,)``.

    Returns:
        ``(yaw [rad], yaw_rate [rad/s])``, each of shape ``(N,)``.
    """
    left, right = feet_reference(plan, t)
    yaw = left.yaw + 0.5 * wrap_angle(right.yaw - left.yaw)
    yaw_rate = 0.5 * (left.yaw_rate + right.yaw_rate)
    return yaw, yaw_rate
