"""Feasibility-driven adaptation of the next footstep and its timing (optional).

JIS-MPC executes a given footstep plan and does not alter it (paper Section II); for
perturbations the paper points to "a real-time planner [16] which adapts footsteps and
timing so as to always guarantee feasibility of the MPC", built on the same feasibility
region (Section VI; for IS-MPC, step timing [14] and plan adaptation [16]). This module is
that planner, in its simplest exact form, and it is **off** unless
``MPCConfig.step_adaptation`` is set: the paper's experiments run without it.

Prop. 1: the QP of the stability (15) and ZMP (12) constraints is feasible iff
``f^k ∈ F^k`` (eq. 18), and ``F^k`` depends on the plan only through the ZMP bounds over
the control horizon and the anticipative tail ``x̃_u^{k+C}``. Both are affine in a
horizontal shift ``d`` of the footprint being swung to and of every later one (the path
moves with it), so

    F(Δ, d) = F(Δ, 0) + S(Δ) ⊙ d,        S(Δ) = F(Δ, e) − F(Δ, 0)  per axis,

where ``Δ`` is how much earlier the swing in progress lands (:meth:`FootstepPlan.retimed`).

The rule, evaluated every tick of a single support before the QP is built:

* **Trigger.** An axis triggers when ``f`` is beyond ``1 − trigger_margin`` of the
  region's half width from its centre. The default 0.2 is the ZMP box's excess over the
  physical sole: the 0.1-m box is centred on the sole frame, while the sole's collision box
  sits 1 cm outward of it (as in the reference description), so on the inner side the box
  reaches 1 cm (0.2 of its 5-cm half width) past the sole's edge, where the measured ZMP
  cannot go. With the trigger at ``F``'s edge itself, 30 N from the left rolled the stance
  sole onto that edge at 3.46 s before ``f`` left ``F`` and the QP failed at 3.50 s.
* **Candidates.** For each advance ``Δ = 0, δΔ, ... <= max_advance_s`` (keeping a swing of
  ``min_swing_s`` and ``min_time_to_land_s`` to the touch-down), the shift ``d`` in closed
  form: on a triggered axis the least one that brings ``f`` to ``1 − target_margin`` of the
  half width; on the other axis the one that keeps ``f``'s normalised offset (an earlier
  touch-down moves ``F`` along the walk, and the step shortens with it). ``d`` is then
  clipped to the kinematic box of the stance footprint (:func:`kinematic_clip`).
* **Choice.** The candidate of least (distance of ``f`` outside ``F``, outside its target
  part, ``|d| + advance_cost · Δ``), lexicographically; it is applied if it does better
  than the plan on the first two.

The defaults were set on the push gait of the paper's Section VII-C in the ``paper`` loop,
before its prediction started from the filtered CoM (README, Deviations 1 and 10).
``max_advance_s`` 0.3 let a 60-N push from the left land a 0.4-s swing 0.15 s late and tilt
the torso past 45°; 0.2 does not. ``target_margin`` 0.9 (``f`` put within a tenth of the
half width of the centre) over-corrects: after 60 N from the left every later step was
adapted again, at the start of its single support, with the lateral offset alternating in
sign and growing to 1.2 half widths by the 14th step; with 0.6 (and 0.5) each push of a test
set of ten took 1-3 adaptations, with 0.7 two of them still cycled. With the trigger at
``F``'s edge (``trigger_margin`` 0), 30 N from the left fell; with the untriggered axis only
kept inside its trigger zone, 70-100 N from the left fell (both measured with
``max_advance_s`` 0.3 and ``target_margin`` 0.9).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jis_gym.gait.footsteps import FootstepPlan
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.mpc.prediction import FeasibilityMaps

__all__ = [
    "StepAdaptation",
    "StepAdaptationConfig",
    "adapt_plan",
    "kinematic_clip",
    "plan_region",
]


@dataclass(frozen=True)
class StepAdaptationConfig:
    """Settings of the feasibility-driven step adaptation.

    Attributes:
        trigger_margin: adapt when ``|f − f̃|`` exceeds ``1 − trigger_margin`` of the
            region's half width on an axis, in [0, 1).
        target_margin: put ``f`` at ``1 − target_margin`` of the half width (or further
            inside), in [trigger_margin, 1).
        max_advance_s: the swing in progress lands at most this much earlier [s].
        advance_increment_s: the advances tried, ``0, δΔ, 2δΔ, ... <= max_advance_s`` [s].
        min_swing_s: shortest swing an advance may leave [s].
        min_time_to_land_s: no adaptation leaves less than this to the touch-down [s]:
            closer to it the swing can no longer be redirected, and the ZMP bounds of the
            first samples jump as the touch-down crosses them.
        max_shift_m: largest shift of the landing footprint per adaptation, ``(x, y)`` in
            the world frame [m].
        min_step_width_m, max_step_width_m: the landing footprint's offset to its own
            side of the stance footprint (stance-yaw frame) stays in this range [m] (the
            feet do not cross; the hip-roll range bounds the reach).
        max_step_length_m: its forward offset from the stance footprint stays within
            ``±`` this [m].
        advance_cost_m_per_s: among the candidates that bring ``f`` into ``F``, the one of
            least ``|d| + advance_cost · Δ`` is taken [m/s].
    """

    trigger_margin: float = 0.2
    target_margin: float = 0.6
    max_advance_s: float = 0.2
    advance_increment_s: float = 0.1
    min_swing_s: float = 0.3
    min_time_to_land_s: float = 0.2
    max_shift_m: tuple[float, float] = (0.2, 0.2)
    min_step_width_m: float = 0.12
    max_step_width_m: float = 0.40
    max_step_length_m: float = 0.55
    advance_cost_m_per_s: float = 0.0

    def __post_init__(self) -> None:
        shift = tuple(float(s) for s in self.max_shift_m)
        object.__setattr__(self, "max_shift_m", shift)
        checks = [
            ("trigger_margin", 0.0 <= self.trigger_margin < 1.0, "[0, 1)"),
            (
                "target_margin",
                self.trigger_margin <= self.target_margin < 1.0,
                f"[trigger_margin = {self.trigger_margin}, 1)",
            ),
            ("max_advance_s", 0.0 <= self.max_advance_s <= 1.0, "[0, 1]"),
            ("advance_increment_s", 0.0 < self.advance_increment_s <= 1.0, "(0, 1]"),
            ("min_swing_s", 0.05 <= self.min_swing_s <= 2.0, "[0.05, 2]"),
            ("min_time_to_land_s", 0.0 < self.min_time_to_land_s <= 1.0, "(0, 1]"),
            ("max_shift_m", len(shift) == 2 and all(0.0 <= s <= 0.5 for s in shift),
             "two values in [0, 0.5]"),
            ("min_step_width_m", 0.0 <= self.min_step_width_m <= 0.5, "[0, 0.5]"),
            (
                "max_step_width_m",
                self.min_step_width_m <= self.max_step_width_m <= 1.0,
                f"[min_step_width_m = {self.min_step_width_m}, 1]",
            ),
            ("max_step_length_m", 0.0 < self.max_step_length_m <= 1.0, "(0, 1]"),
            ("advance_cost_m_per_s", 0.0 <= self.advance_cost_m_per_s <= 10.0, "[0, 10]"),
        ]  # fmt: skip
        for name, ok, valid in checks:
            if not ok:
                raise ValueError(
                    f"StepAdaptationConfig.{name} = {getattr(self, name)!r}: expected {valid}"
                )


@dataclass(frozen=True)
class StepAdaptation:
    """One adaptation: the swing in progress lands ``advance_s`` earlier, its footprint
    and every later one shifted by ``shift_m`` ``(dx, dy)`` [m]."""

    time_s: float
    footstep: int
    advance_s: float
    shift_m: tuple[float, float]
    f: tuple[float, float]
    inside: bool


def plan_region(
    plan: FootstepPlan, t: float, preview: ZmpPreview, maps: FeasibilityMaps
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(f^min, f^max)`` of ``F^k`` (eq. 18) that ``plan`` gives at ``t``, ``(2,)`` each."""
    C = maps.control_steps
    sample = preview(plan, t)
    b = sample.bounds
    zmp_min = np.array([b.x_min[:C], b.y_min[:C]])
    zmp_max = np.array([b.x_max[:C], b.y_max[:C]])
    return maps.region(sample.tails[0], zmp_min, zmp_max)


def _shifted(plan: FootstepPlan, first: int, d: np.ndarray, t: float) -> FootstepPlan:
    if not np.any(d):
        return plan
    offsets = {j: (float(d[0]), float(d[1])) for j in range(first, len(plan))}
    return plan.adjusted(offsets, t=t)


def _outside(f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """How far ``f`` is outside the box ``[lower, upper]`` (0 inside), max over the axes."""
    return float(np.max(np.maximum(lower - f, 0.0) + np.maximum(f - upper, 0.0)))


def _misses(f, lower, upper, margin: np.ndarray) -> tuple[float, float]:
    """How far ``f`` is outside ``F = [lower, upper]`` and outside its target part (``F``
    shrunk to ``1 − margin`` of its half width, per axis), rounded so that ties compare
    equal."""
    centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    reach = (1.0 - margin) * half
    return (
        round(_outside(f, lower, upper), 6),
        round(_outside(f, centre - reach, centre + reach), 6),
    )


def kinematic_clip(
    plan: FootstepPlan, j: int, d: np.ndarray, cfg: StepAdaptationConfig
) -> np.ndarray:
    """``d`` clipped so that footprint ``j`` stays in the kinematic box of its stance
    footprint ``j − 1`` (stance-yaw frame): forward offset within ``±max_step_length_m``,
    offset to the landing foot's own side within ``[min_step_width_m, max_step_width_m]``,
    and ``|d| <= max_shift_m`` per world axis."""
    stance, landing = plan.footsteps[j - 1], plan.footsteps[j]
    limit = np.array(cfg.max_shift_m)
    d = np.clip(d, -limit, limit)
    c, s = np.cos(stance.yaw), np.sin(stance.yaw)
    R = np.array([[c, -s], [s, c]])
    side = 1.0 if landing.foot == "left" else -1.0
    rel = R.T @ (landing.xy + d - stance.xy)  # (forward, left) in the stance frame
    rel[0] = np.clip(rel[0], -cfg.max_step_length_m, cfg.max_step_length_m)
    rel[1] = side * np.clip(side * rel[1], cfg.min_step_width_m, cfg.max_step_width_m)
    return R @ rel + stance.xy - landing.xy


def adapt_plan(
    plan: FootstepPlan,
    t: float,
    f: np.ndarray,
    preview: ZmpPreview,
    maps: FeasibilityMaps,
    config: StepAdaptationConfig,
) -> tuple[FootstepPlan, StepAdaptation | None]:
    """Adapt the footstep of the swing in progress so that ``f ∈ F`` (module docstring).

    Args:
        plan: the plan being executed; t: current time [s];
        f: ``(2,)`` ``f^k`` of the CoM state the prediction starts from.

    Returns:
        ``(plan, None)`` when ``f`` is well inside ``F``, no swing is in progress or no
        candidate improves on the plan; else the adapted plan and what was done.
    """
    f = np.asarray(f, dtype=float)
    pending = plan.upcoming_indices(t, 1)
    if not pending:
        return plan, None
    j = pending[0]
    landing = plan.footsteps[j]
    if landing.t_start > t or j < 2:
        return plan, None  # double support: no swing to adapt
    lower, upper = plan_region(plan, t, preview, maps)
    centre, half = 0.5 * (lower + upper), np.maximum(0.5 * (upper - lower), 1e-9)
    offset = (f - centre) / half
    triggered = np.abs(offset) > 1.0 - config.trigger_margin
    if not triggered.any():
        return plan, None
    # An axis that left its part of F is brought to 1 − target_margin of the half width;
    # the other one keeps its normalised offset.
    margin = np.where(triggered, config.target_margin, config.trigger_margin)

    best = None  # ((violation, size), advance, d, plan)
    unit = 0.1
    n_adv = int(np.floor(config.max_advance_s / config.advance_increment_s + 1e-9))
    for k in range(n_adv + 1):
        advance = k * config.advance_increment_s
        t_land = landing.t_land - advance
        if t_land - t < config.min_time_to_land_s - 1e-9 or (
            k > 0 and t_land - landing.t_start < config.min_swing_s - 1e-9
        ):
            break
        p0 = plan.retimed(advance, t=t) if k > 0 else plan
        lo0, hi0 = plan_region(p0, t, preview, maps)
        lo1, _ = plan_region(_shifted(p0, j, np.full(2, unit), t), t, preview, maps)
        S = (lo1 - lo0) / unit  # (2,): ∂F/∂d per axis, both bounds alike
        c0, h0 = 0.5 * (lo0 + hi0), np.maximum(0.5 * (hi0 - lo0), 1e-9)
        reach = (1.0 - margin) * h0
        d = np.zeros(2)
        for a in range(2):
            if abs(S[a]) < 1e-6:
                continue
            if not triggered[a]:
                # Keep this axis where it was in its region: a re-timed touch-down moves
                # F, and the footprint moves with it (a shorter swing, a shorter step).
                d[a] = (f[a] - c0[a] - offset[a] * h0[a]) / S[a]
                continue
            # Want |f − c0 − S d| <= reach: d in [(f − c0 − reach)/S, (f − c0 + reach)/S].
            e1, e2 = (f[a] - c0[a] - reach[a]) / S[a], (f[a] - c0[a] + reach[a]) / S[a]
            lo_d, hi_d = min(e1, e2), max(e1, e2)
            d[a] = 0.0 if lo_d <= 0.0 <= hi_d else (lo_d if lo_d > 0.0 else hi_d)
        d = kinematic_clip(plan, j, d, config)
        lo, hi = lo0 + S * d, hi0 + S * d
        size = float(np.linalg.norm(d)) + config.advance_cost_m_per_s * advance
        score = (*_misses(f, lo, hi, margin), size)
        if best is None or score < best[0]:
            best = (score, advance, d, p0)
    if best is None:
        return plan, None  # too close to the touch-down to redirect the swing
    score, advance, d, p0 = best
    if advance == 0.0 and not np.any(np.abs(d) > 1e-4):
        return plan, None
    if score[:2] >= _misses(f, lower, upper, margin):
        return plan, None  # no candidate does better than the plan
    # (The swing reference retargets as FootstepPlan.adjusted / retimed say: the analytic
    # baseline is kept as measured; the environment's residual redirects without a jump,
    # jis_gym.gait.swing.redirect_swing.)
    adapted = _shifted(p0, j, d, t)
    return adapted, StepAdaptation(
        time_s=float(t), footstep=int(j), advance_s=float(advance),
        shift_m=(float(d[0]), float(d[1])), f=(float(f[0]), float(f[1])),
        inside=score[0] == 0.0,
    )  # fmt: skip
