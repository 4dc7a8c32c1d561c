"""The environment's action: a footstep residual on a base planner, behind a feasibility filter.

The agent redirects the swing in progress: it shifts the footprint being swung to (and
every later one with it), optionally the next footprint too, and advances or delays the
touch-down. The shift and the timing are a **residual** on a base planner, re-applied
every control tick (:class:`FootstepResidual` is the MPC's ``plan_hook``):

* ``base="nominal"``: the plan as built from the velocity command;
* ``base="adaptation"``: that plan as the analytic feasibility-driven adaptation
  (:func:`jis_gym.mpc.adaptation.adapt_plan`) changes it, tick by tick.

A residual is absolute (not cumulative) and belongs to one footprint: it holds until that
footprint lands, and the plan it leaves is then the base of the next one.

**Feasibility filter** (on by default). Prop. 1: the MPC's QP is feasible iff
``f^k ∈ F^k`` (eq. 18), and ``F`` is affine in a horizontal shift ``d`` of the landing
footprint for each touch-down advance ``Δ`` (:mod:`jis_gym.mpc.adaptation`):
``F(Δ, d) = F(Δ, 0) + S(Δ) ⊙ d``. On a tick where the requested ``(d, Δ)`` would leave
``f`` outside ``F`` (shrunk by ``filter_margin`` of its half width, 0 by default), the
filter applies
instead the nearest ``(d, Δ)`` (scaled distance, :func:`filtered_residual`) for which it
is inside, when one exists within the bounds; else the one that leaves ``f`` least
outside. On the other ticks the request passes unchanged, so a zero action changes the
base plan only on ticks where ``f`` would leave ``F``.

**No jumps.** Every redirection of a swing in flight goes through
:func:`jis_gym.gait.swing.redirect_swing`, whose reference keeps the position and velocity
the foot was following. Closer than ``freeze_s`` to the touch-down nothing changes any
more, as in the adaptation (``min_time_to_land_s``).

**Continuous at zero.** A small residual walks close to the base, not only a zero one:

* a change the base makes to the swing in flight (the adaptation's) goes through as the
  base makes it, and only the residual's own change is blended in;
* the touch-down advance is a whole number of control ticks (:func:`on_ticks`): the plan's
  events lie on the tick grid, and one advanced by a fraction of a tick would move the
  contact schedule by a whole tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from jis_gym.gait.footsteps import FootstepPlan
from jis_gym.gait.swing import redirect_swing
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.mpc.adaptation import (
    StepAdaptation,
    StepAdaptationConfig,
    adapt_plan,
    kinematic_clip,
    plan_region,
)
from jis_gym.mpc.controller import FeasibilityRegion
from jis_gym.mpc.prediction import FeasibilityMaps

__all__ = [
    "AUTHORITIES",
    "BASES",
    "RATE_LAWS",
    "ActionConfig",
    "AppliedResidual",
    "Base",
    "FootstepResidual",
    "LATERAL_ACTION_INDICES",
    "feasibility_authority",
    "filtered_residual",
    "mirror_action",
    "on_ticks",
]

#: The action's lateral shifts, ``a_y`` and ``a_y2``: those that change sign when left and
#: right are exchanged (the stance frame's y axis points left).
LATERAL_ACTION_INDICES: tuple[int, ...] = (1, 4)


def mirror_action(action: np.ndarray) -> np.ndarray:
    """The action of the robot mirrored in its sagittal plane (``(..., 3)`` or ``(..., 5)``):
    the lateral shifts change sign, the forward shifts and the advance do not."""
    out = np.array(action, dtype=np.float64, copy=True)
    for k in LATERAL_ACTION_INDICES:
        if k < out.shape[-1]:
            out[..., k] = -out[..., k]
    return out


Base = Literal["nominal", "adaptation"]
BASES: tuple[Base, ...] = ("nominal", "adaptation")
RateLaw = Literal["constant", "swing"]
RATE_LAWS: tuple[RateLaw, ...] = ("constant", "swing")
Authority = Literal["full", "feasibility"]
AUTHORITIES: tuple[Authority, ...] = ("full", "feasibility")


@dataclass(frozen=True, kw_only=True)
class ActionConfig:
    """What the action moves, by how much, and the filter that keeps it feasible.

    The action is ``a ∈ [-1, 1]^n``, ``n = 3`` or ``5``: ``(a_x, a_y, a_τ[, a_x2, a_y2])``.
    ``(a_x, a_y) · max_shift_m`` shifts the footprint of the swing in progress (the next one
    to land) in the frame of the stance footprint (x forward, y left); ``a_τ ·
    max_retiming_s`` lands it that much **earlier** (negative: later); ``(a_x2, a_y2)``
    shift the footprint after it (``adjusted_steps=2``).

    Attributes:
        base: the planner the residual is added to (module docstring).
        feasibility_filter: map the request to the nearest feasible one (module docstring).
        adjusted_steps: 1 (the swing in progress) or 2 (and the next footprint).
        max_shift_m: shift per unit action [m], in (0, 0.3].
        max_retiming_s: touch-down advance per unit action [s], in [0, 0.3].
        min_swing_s: shortest swing an advance may leave [s], in [0.1, 2].
        freeze_s: no redirection closer than this to the touch-down [s], in (0, 1].
        max_shift_rate_mps: the applied shift follows the requested one at most this fast
            [m/s] per axis, in (0, 10] (a swing leg redirected faster pitches the body).
        max_retiming_rate: the applied advance follows the requested one at most this fast
            [s/s], in (0, 10].
        rate_law: ``"constant"`` (default): the two rates above at every tick; ``"swing"``:
            scaled by ``min(1, (τ / rate_full_s)²)``, ``τ`` the time left to the touch-down,
            so that a swing can be redirected fast early and only slowly near its end
            (the falls without rate limits came from late changes, docs/deviations.md §15).
        rate_full_s: with ``rate_law="swing"``, the time to the touch-down above which the
            full rates apply [s], in (0, 2].
        authority: ``"full"`` (default): the action as it is; ``"feasibility"``: the action
            scaled by :func:`feasibility_authority` of ``f``'s offset in ``F``, held at its
            peak for ``authority_hold_s``, so that the residual acts only where the region
            says the MPC needs help (docs/deviations.md §15).
        authority_offsets: ``(low, high)``, ``0 <= low < high <= 10``: the normalised offset
            ``‖(f − f̃) / half width‖_∞`` at which the authority starts to rise from 0, and at
            which it is full; by default from where ``f`` leaves ``F`` (the unpushed long
            step reaches 0.96) to half a half width beyond.
        authority_hold_s: how long the authority stays at its peak [s], in [0, 10].
        filter_margin: the filter acts when ``f`` would come within this fraction of
            ``F``'s half width of its edge, and brings it that far inside, in [0, 0.9];
            0 (default): when ``f`` would leave ``F`` (0.1 made the zero residual fall in
            the unpushed long-step gait, docs/deviations.md §15).
        filter_advances: touch-down advances the filter tries besides the requested one
            (clipped to the bounds), as fractions of ``max_retiming_s``.
        adaptation: the analytic adaptation of ``base="adaptation"``; its kinematic box
            (step width, length, per-axis shift) also bounds the residual.
    """

    base: Base = "adaptation"
    feasibility_filter: bool = True
    adjusted_steps: int = 1
    max_shift_m: float = 0.1
    max_retiming_s: float = 0.1
    min_swing_s: float = 0.3
    freeze_s: float = 0.2
    max_shift_rate_mps: float = 0.1
    max_retiming_rate: float = 0.1
    rate_law: RateLaw = "constant"
    rate_full_s: float = 0.5
    authority: Authority = "full"
    authority_offsets: tuple[float, float] = (1.0, 1.5)
    authority_hold_s: float = 1.0
    filter_margin: float = 0.0
    filter_advances: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
    adaptation: StepAdaptationConfig = field(default_factory=StepAdaptationConfig)

    def __post_init__(self) -> None:
        advances = tuple(float(a) for a in self.filter_advances)
        object.__setattr__(self, "filter_advances", advances)
        raw = self.authority_offsets
        offsets = tuple(raw) if isinstance(raw, (tuple, list)) else ()
        offsets_ok = len(offsets) == 2 and all(_finite(x) for x in offsets)
        if offsets_ok:
            offsets = (float(offsets[0]), float(offsets[1]))
            object.__setattr__(self, "authority_offsets", offsets)
            offsets_ok = 0.0 <= offsets[0] < offsets[1] <= 10.0
        checks = [
            ("base", self.base in BASES, f"one of {list(BASES)}"),
            ("feasibility_filter", isinstance(self.feasibility_filter, bool), "True or False"),
            ("adjusted_steps", self.adjusted_steps in (1, 2)
             and not isinstance(self.adjusted_steps, bool), "1 or 2"),
            ("max_shift_m", _finite(self.max_shift_m) and 0.0 < self.max_shift_m <= 0.3,
             "(0, 0.3] m"),
            ("max_retiming_s", _finite(self.max_retiming_s)
             and 0.0 <= self.max_retiming_s <= 0.3, "[0, 0.3] s"),
            ("min_swing_s", _finite(self.min_swing_s) and 0.1 <= self.min_swing_s <= 2.0,
             "[0.1, 2] s"),
            ("freeze_s", _finite(self.freeze_s) and 0.0 < self.freeze_s <= 1.0, "(0, 1] s"),
            ("max_shift_rate_mps", _finite(self.max_shift_rate_mps)
             and 0.0 < self.max_shift_rate_mps <= 10.0, "(0, 10] m/s"),
            ("max_retiming_rate", _finite(self.max_retiming_rate)
             and 0.0 < self.max_retiming_rate <= 10.0, "(0, 10] s/s"),
            ("rate_law", self.rate_law in RATE_LAWS, f"one of {list(RATE_LAWS)}"),
            ("rate_full_s", _finite(self.rate_full_s) and 0.0 < self.rate_full_s <= 2.0,
             "(0, 2] s"),
            ("authority", self.authority in AUTHORITIES, f"one of {list(AUTHORITIES)}"),
            ("authority_offsets", offsets_ok, "(low, high) with 0 <= low < high <= 10"),
            ("authority_hold_s", _finite(self.authority_hold_s)
             and 0.0 <= self.authority_hold_s <= 10.0, "[0, 10] s"),
            ("filter_margin", _finite(self.filter_margin)
             and 0.0 <= self.filter_margin <= 0.9, "[0, 0.9]"),
            ("filter_advances", len(advances) > 0 and all(-1.0 <= a <= 1.0 for a in advances),
             "one or more fractions in [-1, 1]"),
            ("adaptation", isinstance(self.adaptation, StepAdaptationConfig),
             "a StepAdaptationConfig"),
        ]  # fmt: skip
        for name, ok, valid in checks:
            if not ok:
                raise ValueError(f"action.{name} = {getattr(self, name)!r}: expected {valid}")

    @property
    def size(self) -> int:
        """Length of the action vector."""
        return 3 if self.adjusted_steps == 1 else 5


def _finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def feasibility_authority(offset: np.ndarray, low: float, high: float) -> float:
    """The residual's authority, ``clip((‖n‖_∞ − low) / (high − low), 0, 1)``, from the
    normalised offset ``n = (f − f̃) / half width`` of ``f`` in ``F`` (eq. 18): none while
    ``‖n‖_∞ <= low``, full from ``high`` on."""
    n = float(np.max(np.abs(offset)))
    return min(max((n - low) / (high - low), 0.0), 1.0)


@dataclass(frozen=True)
class AppliedResidual:
    """A residual on the base plan's footprint ``footstep``.

    Attributes:
        footstep: index of the footprint the swing in progress (or the next swing) lands on
            (-1: none left).
        shift_m: ``(dx, dy)`` world-frame shift of it and of every later footprint [m].
        advance_s: how much earlier it lands [s] (negative: later).
        next_shift_m: ``(dx, dy)`` further shift of the footprint after it and the later ones.
    """

    footstep: int = -1
    shift_m: tuple[float, float] = (0.0, 0.0)
    advance_s: float = 0.0
    next_shift_m: tuple[float, float] = (0.0, 0.0)

    def vector(self) -> np.ndarray:
        """``(dx, dy, Δ, dx2, dy2)``."""
        return np.array([*self.shift_m, self.advance_s, *self.next_shift_m])

    @property
    def is_zero(self) -> bool:
        return not np.any(self.vector())


def _apply(plan: FootstepPlan, r: AppliedResidual, t: float) -> FootstepPlan:
    """``plan`` with the residual ``r``: footprints ``j..`` shifted by ``d``, ``j+1..`` by
    ``d + d2`` (:meth:`FootstepPlan.adjusted`), the swing in progress re-timed by ``Δ``
    (:meth:`FootstepPlan.retimed`); no continuity term here: see :func:`redirect_swing`."""
    j = r.footstep
    if r.is_zero or j < 0:
        return plan
    d = r.shift_m
    d2 = (d[0] + r.next_shift_m[0], d[1] + r.next_shift_m[1])
    shifted = plan.adjusted({k: d if k == j else d2 for k in range(j, len(plan))}, t=t)
    return shifted.retimed(r.advance_s, t=t) if r.advance_s else shifted


def _with_redirect(plan: FootstepPlan, source: FootstepPlan, j: int) -> FootstepPlan:
    """``plan`` with footprint ``j``'s swing redirection taken from ``source``."""
    redirect = source.footsteps[j].redirect
    if plan.footsteps[j].redirect == redirect:
        return plan
    steps = list(plan.footsteps)
    steps[j] = replace(steps[j], redirect=redirect)
    return FootstepPlan(footsteps=tuple(steps), config=plan.config)


def _advance_bounds(plan: FootstepPlan, j: int, t: float, cfg: ActionConfig) -> tuple[float, float]:
    """``[Δ_min, Δ_max]`` of the touch-down advance of footprint ``j``'s swing at ``t``: at
    most ``max_retiming_s`` either way, a swing of ``min_swing_s`` at least and ``freeze_s``
    left to the touch-down; ``(0, 0)`` before the swing has started."""
    t_land, t_start = float(plan.t_land[j]), float(plan.t_start[j])
    if t_start > t:
        return 0.0, 0.0
    hi = min(cfg.max_retiming_s, t_land - t - cfg.freeze_s, t_land - t_start - cfg.min_swing_s)
    return -cfg.max_retiming_s, max(hi, 0.0)


def on_ticks(advance_s: float, lo: float, hi: float, tick_s: float | None) -> float:
    """``advance_s`` within ``[lo, hi]``, rounded to a whole number of control ticks
    (``tick_s`` None: not rounded). The plan's events lie on the tick grid, where each is
    taken at the first tick at or after it, so an advance of a microsecond would move the
    touch-down, and the contact schedule after it, by a whole tick (docs/deviations.md
    §15)."""
    if tick_s is None:
        return min(max(advance_s, lo), hi)
    k = min(max(round(advance_s / tick_s), math.ceil(lo / tick_s - 1e-6)),
            math.floor(hi / tick_s + 1e-6))  # fmt: skip
    return k * tick_s if k else 0.0


def filtered_residual(
    base: FootstepPlan,
    request: AppliedResidual,
    t: float,
    f: np.ndarray,
    preview: ZmpPreview,
    maps: FeasibilityMaps,
    cfg: ActionConfig,
    tick_s: float | None = None,
) -> tuple[AppliedResidual, bool]:
    """The residual nearest to ``request`` for which ``f ∈ F`` (``F`` shrunk by
    ``cfg.filter_margin``), and whether ``f`` is inside with it.

    The candidates are the requested advance and ``cfg.filter_advances`` (clipped to
    :func:`_advance_bounds`); for each, ``F(Δ, d) = F(Δ, 0) + S(Δ) ⊙ d`` gives per axis the
    interval of shifts ``d`` that put ``f`` inside, and the requested shift is projected
    onto it, then into the kinematic box. Among the candidates inside, the one of least
    ``‖(d − d_req) / max_shift‖² + ((Δ − Δ_req) / max_retiming)²``; if none is inside, the
    one least outside. ``request.next_shift_m`` is kept as it is. With ``tick_s``, every
    advance is a whole number of ticks (:func:`on_ticks`).
    """
    j = request.footstep
    lo_adv, hi_adv = _advance_bounds(base, j, t, cfg)
    tried = (request.advance_s, *(x * cfg.max_retiming_s for x in cfg.filter_advances))
    advances = {on_ticks(a, lo_adv, hi_adv, tick_s) for a in tried}
    d_req = np.asarray(request.shift_m, dtype=float)
    scale_t = max(cfg.max_retiming_s, 1e-9)
    keep = 1.0 - cfg.filter_margin
    unit = 0.1
    best: tuple[tuple[float, float], AppliedResidual] | None = None
    for advance in sorted(advances):
        timed = base.retimed(advance, t=t) if advance else base
        lo0, hi0 = plan_region(timed, t, preview, maps)
        shifted = timed.adjusted({k: (unit, unit) for k in range(j, len(base))}, t=t)
        lo1, _ = plan_region(shifted, t, preview, maps)
        slope = (lo1 - lo0) / unit  # ∂F/∂d per axis (both bounds alike)
        centre, reach = 0.5 * (lo0 + hi0), keep * 0.5 * (hi0 - lo0)
        d = d_req.copy()
        for a in range(2):
            if abs(slope[a]) < 1e-6:
                continue
            e1 = (f[a] - centre[a] - reach[a]) / slope[a]
            e2 = (f[a] - centre[a] + reach[a]) / slope[a]
            d[a] = min(max(d[a], min(e1, e2)), max(e1, e2))
        d = kinematic_clip(base, j, d, cfg.adaptation)
        lower, upper = centre - reach + slope * d, centre + reach + slope * d
        outside = float(np.max(np.maximum(lower - f, 0.0) + np.maximum(f - upper, 0.0)))
        distance = float(np.sum(((d - d_req) / cfg.max_shift_m) ** 2))
        distance += ((advance - request.advance_s) / scale_t) ** 2
        score = (round(outside, 9), distance)
        candidate = AppliedResidual(j, (float(d[0]), float(d[1])), float(advance),
                                    request.next_shift_m)  # fmt: skip
        if best is None or score < best[0]:
            best = (score, candidate)
    assert best is not None
    return best[1], best[0][0] == 0.0


class FootstepResidual:
    """The residual and the filter, run by the MPC every tick (``JisMpc.plan_hook``).

    :meth:`request` sets the action (at each decision); the MPC then calls the instance
    with ``(plan, t, f)`` every tick and executes the plan it returns.

    Attributes:
        requested: the residual asked for by the last action, on the current footprint.
        applied: the residual in the executed plan, after the bounds and the filter.
        authority: the factor on the action, in [0, 1] (always 1 with ``authority="full"``).
        filtered_ticks: ticks on which the filter changed the request.
        outside_ticks: ticks on which no candidate put ``f`` inside ``F``.
        adaptations: what the analytic adaptation did (``base="adaptation"``).
    """

    def __init__(
        self,
        plan: FootstepPlan,
        config: ActionConfig,
        preview: ZmpPreview,
        maps: FeasibilityMaps,
        control_dt: float,
    ) -> None:
        self.config = config
        self.control_dt = control_dt
        self.preview, self.maps = preview, maps
        self.base = plan
        self._action = np.zeros(config.size)
        self.requested = AppliedResidual()
        self.applied = AppliedResidual()
        self._advance_s = 0.0  # the rate-limited advance, before its rounding to ticks
        self._base_applied = plan
        self.authority = 1.0 if config.authority == "full" else 0.0
        self._authority_since = -math.inf
        self.filtered_ticks = 0
        self.outside_ticks = 0
        self.adaptations: list[StepAdaptation] = []

    def applied_units(self, plan: FootstepPlan) -> np.ndarray:
        """The applied residual ``(dx, dy, Δ)`` in action units, the shift in the stance
        footprint's frame (the observation's ``residual``)."""
        r, cfg = self.applied, self.config
        if r.footstep < 1:
            return np.zeros(3)
        yaw = float(plan.yaws[r.footstep - 1])
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = r.shift_m
        shift = np.array([c * dx + s * dy, -s * dx + c * dy]) / cfg.max_shift_m
        timing = r.advance_s / cfg.max_retiming_s if cfg.max_retiming_s > 0 else 0.0
        return np.array([shift[0], shift[1], timing])

    def request(self, action: np.ndarray) -> None:
        """Set the (clipped, checked) action ``a ∈ [-1, 1]^n`` for the next ticks."""
        self._action = np.asarray(action, dtype=float).copy()

    def _requested(self, plan: FootstepPlan, j: int, t: float) -> AppliedResidual:
        """The action as a residual on footprint ``j``: shifts in the stance frame turned to
        the world, clipped to the kinematic box; the advance clipped to its bounds; both
        moved from the applied residual towards their targets at most at the rate limits,
        and the advance then rounded to whole control ticks (:func:`on_ticks`)."""
        cfg, a = self.config, self.authority * self._action
        stance_yaw = float(plan.yaws[j - 1]) if j >= 1 else 0.0
        c, s = math.cos(stance_yaw), math.sin(stance_yaw)
        rot = np.array([[c, -s], [s, c]])
        target = rot @ (cfg.max_shift_m * a[:2])
        now = np.asarray(self.applied.shift_m)
        scale = 1.0
        if cfg.rate_law == "swing":
            scale = min(1.0, ((float(plan.t_land[j]) - t) / cfg.rate_full_s) ** 2)
        step = cfg.max_shift_rate_mps * self.control_dt * scale
        d = now + np.clip(target - now, -step, step)
        clipped = kinematic_clip(self.base, j, d, cfg.adaptation)
        # (the box's frame turns d and back: keep d itself where the box does not bind)
        d = np.where(np.abs(clipped - d) > 1e-12, clipped, d)
        lo, hi = _advance_bounds(self.base, j, t, cfg)
        step_t = cfg.max_retiming_rate * self.control_dt * scale
        want = cfg.max_retiming_s * float(a[2])
        self._advance_s = min(max(self._advance_s + min(max(want - self._advance_s, -step_t),
                                                        step_t), lo), hi)  # fmt: skip
        advance = on_ticks(self._advance_s, lo, hi, self.control_dt)
        d2 = (0.0, 0.0)
        if cfg.adjusted_steps == 2 and j + 1 < len(plan):
            d2v = rot @ (cfg.max_shift_m * a[3:5])
            d2 = (float(d2v[0]), float(d2v[1]))
        return AppliedResidual(j, (float(d[0]), float(d[1])), float(advance), d2)

    def _update_authority(
        self, plan: FootstepPlan, t: float, f: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``authority`` from ``f``'s offset in the ``F`` that ``plan`` (the plan executed so
        far) gives at ``t``, held at its peak for ``authority_hold_s``; returns that ``F``'s
        bounds, which the filter reuses when the plan does not change on this tick."""
        cfg = self.config
        lower, upper = plan_region(plan, t, self.preview, self.maps)
        region = FeasibilityRegion(lower=lower, upper=upper, f=f, centre=0.5 * (lower + upper))
        now = feasibility_authority(region.normalised_offset(), *cfg.authority_offsets)
        if now >= self.authority or t - self._authority_since >= cfg.authority_hold_s - 1e-9:
            self.authority, self._authority_since = now, t
        return lower, upper

    def __call__(self, plan: FootstepPlan, t: float, f: np.ndarray) -> FootstepPlan:
        cfg = self.config
        pending = plan.upcoming_indices(t, 1)
        if not pending:
            return plan
        j = pending[0]
        region_of_plan = None  # F of the incoming plan at t, once computed
        if cfg.authority == "feasibility":
            region_of_plan = self._update_authority(plan, t, f)
        if j != self.applied.footstep:
            # A new footprint: the plan executed so far is the base of its residual.
            self.base = self._base_applied = plan
            self.applied = AppliedResidual(j)
            self._advance_s = 0.0
        if cfg.base == "adaptation":
            self.base, adaptation = adapt_plan(self.base, t, f, self.preview, self.maps,
                                               cfg.adaptation)  # fmt: skip
            if adaptation is not None:
                self.adaptations.append(adaptation)
        swinging = float(plan.t_start[j]) <= t
        if swinging and float(plan.t_land[j]) - t < cfg.freeze_s - 1e-9:
            return plan  # too close to the touch-down: the swing goes on as it is
        self.requested = self._requested(plan, j, t)
        residual = self.requested
        unchanged = residual == self.applied and self.base is self._base_applied
        executed = None  # the plan of (base, residual), once built
        if cfg.feasibility_filter and j >= 2:
            candidate = plan if unchanged else _apply(self.base, residual, t)
            if unchanged and region_of_plan is not None:
                lower, upper = region_of_plan
            else:
                lower, upper = plan_region(candidate, t, self.preview, self.maps)
            centre, reach = 0.5 * (lower + upper), (1 - cfg.filter_margin) * 0.5 * (upper - lower)
            if np.any(np.abs(f - centre) > reach):
                residual, inside = filtered_residual(
                    self.base, residual, t, f, self.preview, self.maps, cfg, self.control_dt
                )
                if residual.advance_s != self.requested.advance_s:
                    self._advance_s = residual.advance_s  # the filter's advance
                self.filtered_ticks += residual != self.requested
                self.outside_ticks += not inside
            else:
                executed = candidate
        if residual.is_zero and self.applied.is_zero:
            # The executed plan has been the base all along: it is the base's own plan.
            self.applied, self._base_applied = residual, self.base
            return self.base
        base_moved = self.base is not self._base_applied
        if residual == self.applied and not base_moved:
            return plan  # nothing changed since the last tick
        previous = plan
        if base_moved:  # the base's own change goes through as the base makes it
            previous = _with_redirect(_apply(self.base, self.applied, t), plan, j)
        self.applied, self._base_applied = residual, self.base
        if executed is None:
            executed = self.base if residual.is_zero else _apply(self.base, residual, t)
        return redirect_swing(previous, executed, t)
