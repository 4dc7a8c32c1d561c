"""Gait parameters: the velocity command, the step timing and the reference sizes.

The defaults are the paper's *standard gait* (Section VII-A): 0.3 m/s with steps of
1 s, split into 0.7 s of single support and 0.3 s of double support, a 0.06 m swing
apex, a 0.1 m × 0.1 m moving ZMP box and a desired CoM height of 0.77 m. The other
gaits of Section VII are available through :data:`GAIT_PRESETS` and :func:`gait_preset`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

from jis_gym.config import replace_nested

__all__ = [
    "GAIT_NAMES",
    "GAIT_PRESETS",
    "GRAVITY_MPS2",
    "Foot",
    "GaitConfig",
    "GaitName",
    "StepTimingRule",
    "SwingTimeLaw",
    "gait_preset",
    "other_foot",
    "first_support_for",
    "velocity_gait",
]

#: A foot name. Arrays indexed by foot always use the order ``("left", "right")``.
Foot = Literal["left", "right"]
#: How the swing foot moves along its path (:class:`GaitConfig`).
SwingTimeLaw = Literal["linear", "quintic"]
#: A gait by name: the paper's four (:data:`GAIT_PRESETS`) and ``"velocity"``, the standard
#: gait at a commanded velocity, with the step timing of :class:`StepTimingRule`
#: (:func:`velocity_gait`).
GaitName = Literal["standard", "long-step", "short-step", "push-recovery", "velocity"]
GAIT_NAMES: tuple[GaitName, ...] = get_args(GaitName)

#: Standard gravity used for ``η`` [m/s²] (MuJoCo's default gravity).
GRAVITY_MPS2 = 9.81

#: Largest yaw change of the path during one step [rad]; beyond it the feet could cross.
MAX_YAW_PER_STEP_RAD = 0.5


def other_foot(foot: Foot) -> Foot:
    """The foot that is not ``foot``."""
    return "right" if foot == "left" else "left"


def _check_range(
    name: str, value: float, low: float, high: float, *, open_low: bool = False
) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``low (<|<=) value <= high``."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = number and ((low < value <= high) if open_low else (low <= value <= high))
    if not ok:
        bracket = "(" if open_low else "["
        raise ValueError(f"{name} must be in {bracket}{low}, {high}], got {value!r}")


@dataclass(frozen=True, kw_only=True)
class GaitConfig:
    """Parameters of a velocity-commanded gait (paper Section VII, "Reference trajectories").

    The footstep plan built from it (:func:`jis_gym.gait.footsteps.plan_from_velocity`)
    starts and ends with the feet side by side; every step is a single-support phase
    (the swing foot moves) followed by a double-support phase.

    Attributes:
        velocity_mps: Forward speed of the path along its heading [m/s], in [-1, 1].
        lateral_velocity_mps: Sideways speed of the path [m/s], in [-0.5, 0.5]; one step
            must move less than the foot separation sideways so that the feet never cross.
        yaw_rate_rps: Turning rate of the path [rad/s], in [-1, 1] (beyond the paper, which
            only walks straight); one step may turn by at most 0.5 rad.
        single_support_s: Duration of a single-support (swing) phase [s], in (0, 5].
        double_support_s: Duration of a double-support phase [s], in (0, 5].
        num_steps: Number of walking footsteps (swings), in [1, 1000]; the first one is a
            half stride, and the last two are the stop steps (``stop_step_fraction``).
        stop_step_fraction: Length of the last advancing step, as a fraction of the step
            length ``v T``, in [0, 1], before the closing swing brings the feet side by
            side: 0.5 (default) as the paper's reference implementation, whose speed
            command halves over the step before the stop; 1.0 stops from full speed.
        foot_separation_m: Lateral distance between the sole centres [m], in [0.05, 0.5];
            our HRP-4's soles stand at y = ±0.10 m in half-sitting.
        swing_height_m: Apex height of the parabolic swing trajectory [m], in (0, 0.3].
        swing_time_law: How the swing foot moves along its path: ``"linear"`` (the paper:
            constant speed in x and y, so it touches down moving) or ``"quintic"`` (the same
            path, starting and ending at rest).
        com_height_m: Desired constant CoM height ``z_c`` [m], in (0.2, 1.5]; it also sets
            ``η = sqrt(g / z_c)`` of the stability constraint (eq. 13-15).
        zmp_box_m: Size of the moving ZMP box along x and y [m], each in (0, 0.5]
            (Section IV-A).
        zmp_box_offset_m: Outward lateral offset of the box centre from the sole frame, in
            the footprint's frame [m], in [-0.05, 0.05]: ``0`` centres the box on the sole
            frame (the default); HRP-4's sole box is centred 0.0108 m outward of it.
        initial_double_support_s: Duration of the initial "dummy step" [s], in (0, 10]: both
            feet are on the ground and the ZMP moves from the midpoint between the feet to
            the first support foot.
        final_double_support_s: Duration of the final double support [s], in (0, 10]: the
            ZMP moves from the last support foot back to the midpoint between the feet.
        first_support: The foot that supports the robot during the first swing. The
            default ``"right"`` makes the *left* foot swing first. When walking sideways,
            let the foot on the side of the motion swing first.
    """

    velocity_mps: float = 0.3
    lateral_velocity_mps: float = 0.0
    yaw_rate_rps: float = 0.0
    single_support_s: float = 0.7
    double_support_s: float = 0.3
    num_steps: int = 15
    stop_step_fraction: float = 0.5
    foot_separation_m: float = 0.20
    swing_height_m: float = 0.06
    swing_time_law: SwingTimeLaw = "linear"
    com_height_m: float = 0.77
    zmp_box_m: tuple[float, float] = (0.1, 0.1)
    zmp_box_offset_m: float = 0.0
    initial_double_support_s: float = 1.0
    final_double_support_s: float = 1.0
    first_support: Foot = "right"

    def __post_init__(self) -> None:
        """Check every field against its valid range (``ValueError`` names the field)."""
        _check_range("velocity_mps", self.velocity_mps, -1.0, 1.0)
        _check_range("lateral_velocity_mps", self.lateral_velocity_mps, -0.5, 0.5)
        _check_range("yaw_rate_rps", self.yaw_rate_rps, -1.0, 1.0)
        _check_range("single_support_s", self.single_support_s, 0.0, 5.0, open_low=True)
        _check_range("double_support_s", self.double_support_s, 0.0, 5.0, open_low=True)
        if not (
            isinstance(self.num_steps, int)
            and not isinstance(self.num_steps, bool)
            and 1 <= self.num_steps <= 1000
        ):
            raise ValueError(f"num_steps must be an integer in [1, 1000], got {self.num_steps!r}")
        _check_range("stop_step_fraction", self.stop_step_fraction, 0.0, 1.0)
        _check_range("foot_separation_m", self.foot_separation_m, 0.05, 0.5)
        _check_range("swing_height_m", self.swing_height_m, 0.0, 0.3, open_low=True)
        if self.swing_time_law not in get_args(SwingTimeLaw):
            raise ValueError(
                f"swing_time_law must be one of {get_args(SwingTimeLaw)}, got "
                f"{self.swing_time_law!r}"
            )
        _check_range("com_height_m", self.com_height_m, 0.2, 1.5, open_low=True)
        box = self.zmp_box_m
        if not (isinstance(box, tuple) and len(box) == 2):
            raise ValueError(f"zmp_box_m must be a tuple (size_x, size_y), got {box!r}")
        for axis, size in zip("xy", box, strict=True):
            _check_range(f"zmp_box_m[{axis}]", size, 0.0, 0.5, open_low=True)
        _check_range("zmp_box_offset_m", self.zmp_box_offset_m, -0.05, 0.05)
        _check_range(
            "initial_double_support_s", self.initial_double_support_s, 0.0, 10.0, open_low=True
        )
        _check_range(
            "final_double_support_s", self.final_double_support_s, 0.0, 10.0, open_low=True
        )
        if self.first_support not in ("left", "right"):
            raise ValueError(f"first_support must be 'left' or 'right', got {self.first_support!r}")
        sideways_per_step = abs(self.lateral_velocity_mps) * self.step_duration_s
        if sideways_per_step >= self.foot_separation_m:
            raise ValueError(
                "lateral_velocity_mps * step_duration_s must be below foot_separation_m "
                f"(feet would cross): |{self.lateral_velocity_mps}| * {self.step_duration_s} "
                f">= {self.foot_separation_m}"
            )
        if abs(self.yaw_rate_rps) * self.step_duration_s > MAX_YAW_PER_STEP_RAD:
            raise ValueError(
                "yaw_rate_rps * step_duration_s must be in "
                f"[-{MAX_YAW_PER_STEP_RAD}, {MAX_YAW_PER_STEP_RAD}] rad per step, got "
                f"{self.yaw_rate_rps * self.step_duration_s:.3f}"
            )

    @property
    def step_duration_s(self) -> float:
        """Duration of one step, single plus double support [s]."""
        return self.single_support_s + self.double_support_s

    @property
    def step_length_m(self) -> float:
        """Forward advance between consecutive footprints, ``v · T_step`` [m]."""
        return self.velocity_mps * self.step_duration_s

    @property
    def eta_rps(self) -> float:
        """Natural frequency of the LIP, ``η = sqrt(g / z_c)`` [1/s] (eq. 10, 13)."""
        return math.sqrt(GRAVITY_MPS2 / self.com_height_m)

    def replace(self, **changes: Any) -> GaitConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: The gaits of the paper's Section VII.
GAIT_PRESETS: dict[str, GaitConfig] = {
    # VII-A: 0.3 m/s, steps of 1 s (0.7 s single + 0.3 s double support).
    "standard": GaitConfig(),
    # VII-B.1: 0.5 m/s, same timing, CoM lowered to 0.76 m.
    "long-step": GaitConfig(velocity_mps=0.5, com_height_m=0.76),
    # VII-B.2: 0.3 m/s, steps of 0.6 s (0.4 s single + 0.2 s double support).
    "short-step": GaitConfig(velocity_mps=0.3, single_support_s=0.4, double_support_s=0.2),
    # VII-C: 0.2 m/s, same timing as the standard gait (pushes at t = 3 s). The right foot
    # swings first, so that at t = 3 s "the robot is initiating a swing with the right foot"
    # (Fig. 5), as in the reference implementation: the phase decides which side is weak.
    "push-recovery": GaitConfig(velocity_mps=0.2, first_support="left"),
}


def first_support_for(lateral_velocity_mps: float, yaw_rate_rps: float) -> Foot:
    """The first support foot for a velocity command: the foot on the side of a sideways
    motion swings first (walking left, the left foot: the right one supports), so that the
    first step opens the feet instead of crossing them; without sideways motion the side of
    the turn decides, and straight ahead the standard gait's (the left foot swings first)."""
    sideways = lateral_velocity_mps if lateral_velocity_mps != 0.0 else yaw_rate_rps
    return "left" if sideways < 0.0 else "right"


@dataclass(frozen=True, kw_only=True)
class StepTimingRule:
    """The step duration of a velocity-commanded gait: the IS-MPC footstep planner's
    heuristic (the planner of [13], as in DIAG's reference implementation),

        ``T = T̄ (1 − (|v| − v̄) / (α + |v|))``, clamped to ``[T_min, T̄]``,

    with ``|v|`` the speed of the command in the ground plane. With ``α = 0`` it keeps the
    nominal step length: ``T = T̄ v̄ / |v|`` above ``v̄``, so a faster command takes more
    steps rather than longer ones (at 0.4 m/s: steps of 0.75 s and 0.3 m instead of 1 s and
    0.4 m). Up to ``v̄`` the step is the nominal one (the upper clamp), so every command
    at or below the standard gait's speed walks the standard gait's timing.

    Attributes:
        nominal_step_s: ``T̄`` [s], in (0, 5] (the standard gait's 1 s).
        nominal_speed_mps: ``v̄`` [m/s], in (0, 1] (the standard gait's 0.3 m/s).
        alpha_mps: ``α`` [m/s], ``>= 0``: larger values shorten the steps less.
        min_step_s: ``T_min`` [s], in (0, nominal_step_s] (the short-step gait's 0.6 s,
            the quickest steps the paper walks).
        single_support_fraction: the share of single support in a step, in (0, 1) (the
            standard gait's 0.7); both phases are rounded down to ``resolution_s``.
        resolution_s: the phases' time resolution [s], > 0 (the 10-ms control tick).
    """

    nominal_step_s: float = 1.0
    nominal_speed_mps: float = 0.3
    alpha_mps: float = 0.0
    min_step_s: float = 0.6
    single_support_fraction: float = 0.7
    resolution_s: float = 0.01

    def __post_init__(self) -> None:
        _check_range("timing.nominal_step_s", self.nominal_step_s, 0.0, 5.0, open_low=True)
        _check_range("timing.nominal_speed_mps", self.nominal_speed_mps, 0.0, 1.0, open_low=True)
        _check_range("timing.alpha_mps", self.alpha_mps, 0.0, 10.0)
        _check_range("timing.min_step_s", self.min_step_s, 0.0, self.nominal_step_s,
                     open_low=True)  # fmt: skip
        _check_range("timing.single_support_fraction", self.single_support_fraction, 0.0, 1.0,
                     open_low=True)  # fmt: skip
        if self.single_support_fraction >= 1.0:
            raise ValueError("timing.single_support_fraction must be in (0, 1), got 1.0")
        _check_range("timing.resolution_s", self.resolution_s, 0.0, 0.1, open_low=True)

    def step_duration(self, speed_mps: float) -> float:
        """``T`` [s] at the planar speed ``|v|`` [m/s], rounded to :attr:`resolution_s`."""
        v = abs(speed_mps)
        t_bar, v_bar = self.nominal_step_s, self.nominal_speed_mps
        t = t_bar if v <= v_bar else t_bar * (1.0 - (v - v_bar) / (self.alpha_mps + v))
        t = min(max(t, self.min_step_s), t_bar)
        return round(t / self.resolution_s) * self.resolution_s

    def phases(self, speed_mps: float) -> tuple[float, float]:
        """``(single_support_s, double_support_s)`` of a step at the planar speed [m/s]."""
        r = self.resolution_s
        ticks = round(self.step_duration(speed_mps) / r)
        single = math.floor(self.single_support_fraction * ticks + 1e-9)
        return round(single * r, 10), round((ticks - single) * r, 10)


def velocity_gait(
    velocity_mps: float = 0.3,
    lateral_velocity_mps: float = 0.0,
    yaw_rate_rps: float = 0.0,
    *,
    timing: StepTimingRule | None = StepTimingRule(),  # noqa: B008  (frozen, immutable)
    **overrides: Any,
) -> GaitConfig:
    """The standard gait's sizes at the velocity command ``(v_x, v_y, ω_z)``, starting on
    :func:`first_support_for` the command, with the steps of ``timing``
    (:class:`StepTimingRule`: the standard gait's 1 s up to 0.3 m/s, shorter above; None:
    always the standard gait's). ``single_support_s`` / ``double_support_s`` among
    ``overrides`` replace the rule's."""
    fields: dict[str, Any] = {
        "velocity_mps": velocity_mps, "lateral_velocity_mps": lateral_velocity_mps,
        "yaw_rate_rps": yaw_rate_rps,
        "first_support": first_support_for(lateral_velocity_mps, yaw_rate_rps),
    }  # fmt: skip
    if timing is not None:
        single, double = timing.phases(math.hypot(velocity_mps, lateral_velocity_mps))
        fields |= {"single_support_s": single, "double_support_s": double}
    return replace_nested(GAIT_PRESETS["standard"], fields | overrides)


def gait_preset(name: str, **overrides: Any) -> GaitConfig:
    """A gait by name (:data:`GAIT_NAMES`), optionally with some fields overridden.

    Args:
        name: ``"standard"``, ``"long-step"``, ``"short-step"``, ``"push-recovery"`` (the
            paper's, :data:`GAIT_PRESETS`) or ``"velocity"`` (:func:`velocity_gait`; its
            velocity fields among ``overrides``).
        **overrides: Fields of :class:`GaitConfig` to change, e.g. ``num_steps=8``.

    Returns:
        The validated configuration.

    Raises:
        ValueError: If ``name`` is not a preset (the message lists the valid names) or an
            override is out of range.
    """
    if name == "velocity":
        return velocity_gait(**overrides)
    try:
        config = GAIT_PRESETS[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(key) for key in GAIT_NAMES)
        raise ValueError(f"gait: unknown gait {name!r}; valid names: {valid}") from None
    return replace_nested(config, overrides) if overrides else config
