"""Configuration of JIS-MPC: the paper's Section VII values as defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

from jis_gym.mpc.adaptation import StepAdaptationConfig
from jis_gym.mpc.kalman import KalmanConfig
from jis_gym.robot import description as desc

#: What the cost tracks (see :class:`MPCConfig`).
Tracking = Literal["feasibility", "zmp"]
#: QP backend (:mod:`jis_gym.mpc.qp`).
Solver = Literal["daqp", "osqp", "proxsuite"]
#: Which state the MPC starts each prediction from (see :class:`MPCConfig`).
Feedback = Literal["measured", "internal"]
#: Which soles the contact constraint (17) holds in double support (see :class:`MPCConfig`).
DoubleSupportContact = Literal["support", "both"]
#: When the contact constraint (17) holds a sole at sample ``j`` (see :class:`MPCConfig`).
ContactSampling = Literal["sample", "interval"]
#: The CoM height in the ZMP rows (12) (see :class:`MPCConfig`).
ZmpHeight = Literal["constant", "auxiliary"]
#: How the measured CoM is estimated before the prediction (see :class:`MPCConfig`).
ComFilter = Literal["kalman", "none"]

TRACKING_MODES: tuple[Tracking, ...] = get_args(Tracking)
SOLVERS: tuple[Solver, ...] = get_args(Solver)
FEEDBACK_MODES: tuple[Feedback, ...] = get_args(Feedback)
DOUBLE_SUPPORT_CONTACTS: tuple[DoubleSupportContact, ...] = get_args(DoubleSupportContact)
CONTACT_SAMPLINGS: tuple[ContactSampling, ...] = get_args(ContactSampling)
ZMP_HEIGHTS: tuple[ZmpHeight, ...] = get_args(ZmpHeight)
COM_FILTERS: tuple[ComFilter, ...] = get_args(ComFilter)


def _joint_regulation_weights() -> tuple[float, ...]:
    """``W_qj`` of Section VII in the joint order of :data:`ACTUATED_JOINTS`.

    The paper lists 1e-3·diag{10, 5, 10, 50, 5, 5, 10, 50, 5, 5, 0×10} "on chest pitch, chest
    yaw, left/right shoulder pitch and roll, elbow pitch, hip yaw". We read the ten entries as
    chest pitch, chest yaw, then per side (left, right) shoulder pitch, shoulder roll, elbow
    pitch and hip yaw, the one reading that treats both sides alike; the legs' other joints
    are not regulated.
    """
    per_side = {"SHOULDER_P": 10.0, "SHOULDER_R": 50.0, "ELBOW_P": 5.0, "HIP_Y": 5.0}
    weights = dict.fromkeys(desc.ACTUATED_JOINTS, 0.0)
    weights["CHEST_P"], weights["CHEST_Y"] = 10.0, 5.0
    for side in "LR":
        for joint, w in per_side.items():
            weights[f"{side}_{joint}"] = w
    return tuple(1e-3 * weights[name] for name in desc.ACTUATED_JOINTS)


@dataclass(frozen=True, kw_only=True)
class MPCWeights:
    """Cost weights of Section V (diagonal entries), defaults from Section VII.

    Attributes:
        acceleration: ``W_v̇`` on every generalized acceleration (the paper's 1e-4). With
            ``MPCConfig.contact_sampling="interval"`` the long-step gait (1-m swings) fails
            on the MPC's own prediction model at the first 1-m lift-off (2.0 s): the rear
            sole is held until ``t_k + δ_t`` and must then catch up with the linear swing
            reference, which starts at 1.43 m/s, within one sample (up to 54 m/s²); the
            planned leg accelerations reach hundreds of rad/s², the auxiliary trajectory
            integrated from them is far off, and the QP turns infeasible. With
            ``contact_sampling="sample"`` (as (17) is written) the same weights walk the
            whole plan on the model, planned accelerations below 30 rad/s².
        feasibility: ``W_f`` on ``f − f̃`` (x, y).
        angular_momentum: ``W_l`` on ``l`` (x, y, z).
        torso_orientation: ``W_ϑt``.
        foot_pose: ``W_lf = W_rf`` on each foot's position and orientation.
        com_height: ``W_zc``.
        joint_position: ``W_qj`` per actuated joint (see :func:`_joint_regulation_weights`).
        joint_velocity_ratio: ``W_q̇j = ratio · W_qj`` (the paper: 1e-2).
        zmp_tracking: weight of the ZMP-box-centre term that replaces ``W_f`` in the
            ablation ``tracking="zmp"`` (not given by the paper; the reference implementation
            ships ``zmp_pos = 100``, commented out).
    """

    acceleration: float = 1e-4
    feasibility: float = 0.5
    angular_momentum: tuple[float, float, float] = (1e-4, 1e-4, 1.0)
    torso_orientation: float = 1e-2
    foot_pose: float = 500.0
    com_height: float = 1.0
    joint_position: tuple[float, ...] = field(default_factory=_joint_regulation_weights)
    joint_velocity_ratio: float = 1e-2
    zmp_tracking: float = 100.0

    def __post_init__(self) -> None:
        scalars = (
            "acceleration", "feasibility", "torso_orientation", "foot_pose", "com_height",
            "joint_velocity_ratio", "zmp_tracking",
        )  # fmt: skip
        for name in scalars:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"weights.{name} must be finite and >= 0, got {value}")
        if self.acceleration <= 0:
            raise ValueError(
                "weights.acceleration must be > 0 (it makes the QP strictly convex), "
                f"got {self.acceleration}"
            )
        if len(self.angular_momentum) != 3 or min(self.angular_momentum) < 0:
            raise ValueError(
                f"weights.angular_momentum must be 3 values >= 0, got {self.angular_momentum}"
            )
        if len(self.joint_position) != desc.N_JOINTS or min(self.joint_position) < 0:
            raise ValueError(
                f"weights.joint_position must be {desc.N_JOINTS} values >= 0,"
                f" got {len(self.joint_position)}"
            )


@dataclass(frozen=True, kw_only=True)
class MPCConfig:
    """JIS-MPC settings (Section VII).

    Attributes:
        delta_t: prediction sampling ``δ_t`` [s].
        control_steps: ``C``: control horizon ``T_C = C δ_t``.
        preview_steps: ``H``: preview horizon of the anticipative tail ``T_H = H δ_t``.
        weights: cost weights.
        tracking: ``"feasibility"`` tracks the feasibility-region centre ``f̃`` (the paper);
            ``"zmp"`` tracks the ZMP-box centre instead (the paper's ablation).
        joint_limits: enforce the joint position limits (16); False for the ablation.
        solver: QP backend.
        joint_limit_margin: the limits (16) are shrunk by this much [rad].
        com_height: desired CoM height ``z_c,d`` [m]; also sets ``η = √(g / z_c)``.
        feedback: initial state of each prediction. ``"measured"`` (default): the full
            measured state, its CoM through the Kalman filter, as in the paper's simulations
            (acceleration-actuated joints: the ``"paper"`` setup, :mod:`jis_gym.setups`).
            ``"internal"``: the controller's own integrated state, for position-servoed
            joints, whose tracking lag would otherwise close a loop through the MPC (the
            ``"servo"`` setup; docs/deviations.md).
        com_feedback_gain, com_velocity_feedback_gain: with ``feedback="internal"``, the
            CoM state the MPC uses is ``c_model + K (c_filtered − c_model)`` (position and
            velocity gains); 0 (default) leaves CoM disturbances to the servos.
        heading_feedback_s: with ``feedback="internal"``, time constant [s] with which the
            model's base yaw follows the measured (IMU) heading; 0 turns it off.
        touchdown_constraint: also fix the height, roll and pitch of a sole at its first
            contact sample (the position form (2) of the contact constraint, not in the
            paper's (17); on by default): a sole that lands late is otherwise held by (17)
            wherever the next support phase finds it (1-2 mm up and rolled by 0.9° in the
            short-step gait, docs/deviations.md).
        double_support_contact: the soles (17) holds still in double support.
            ``"support"`` (default), as the paper's reference implementation does it: only
            the foot that carried the preceding single support (the next one's stance foot
            before the first step); the foot that has just landed is held on its footprint
            by its pose task alone, so that a sole that touches down late or tilted is still
            brought onto its footprint instead of being frozen where it is. ``"both"``, as
            the paper states it.
        contact_sampling: when (17) holds a sole still at ``t_{k+j}``. ``"sample"``
            (default): where the plan has it in contact at ``t_{k+j}``, as (17) is written
            and as the paper's reference implementation samples it; a sole is then free to
            start its swing up to ``δ_t`` before its lift-off. ``"interval"``: where the plan
            has it in contact at ``t_{k+j}`` or ``t_{k+j−1}``, so a sole never starts lifting
            before its lift-off time; with a linear swing law the swing reference starts at
            full speed (1.43 m/s in the long-step gait), which a sole must then catch up on
            within one sample from rest (docs/deviations.md). Either way a contact phase is
            closed: a sample on the lift-off instant holds the sole.
        relanding_tilt_rad: with ``touchdown_constraint``, a sole that (17) holds while it
            is rolled or pitched by more than this [rad] w.r.t. its footprint is landed again:
            the touch-down rows (height, roll, pitch on the footprint) at ``j = 1`` and, of
            (17), only its horizontal velocity and yaw rate there (full (17) from ``j = 2``).
            (17) zeroes a sole's velocity only, so a sole that the measured ZMP has rolled
            onto an edge stays there and the ZMP cannot leave that edge (the long-step
            gait's stance soles, 0.8°). 0 turns it off (the paper); default 0.007.
        zmp_height: the CoM height in the ZMP rows (12) (and the ZMP-centre tracking of the
            ablation). ``"constant"`` (default, the paper): eq. (10), ``z_c`` constant,
            ``x_z = x_c − ẍ_c / η² − l̇_y / (m g)``. ``"auxiliary"`` (not in the paper): eq. (6)
            linearised about the auxiliary trajectory as every other task is,
            ``x_z^i = x_c^i − z̄_i ẍ_c^i / (g + z̄̈_i) − l̇_y^i / (m (g + z̄̈_i))`` with the
            auxiliary CoM height ``z̄_i`` and vertical acceleration ``z̄̈_i``; exact (6) when
            the plan keeps its height, and (10) when ``z̄_i = z_c``, ``z̄̈_i = 0``. The
            stability constraint (15) and the feasibility region (18) keep the constant
            ``η``: they are the LIP's, and define Prop. 1.
        com_filter: how the measured CoM is estimated. ``"kalman"`` (default, Section VII):
            through :class:`~jis_gym.mpc.kalman.ComKalmanFilter`, a double integrator with
            the planned CoM acceleration as input. ``"none"``: the measured CoM position and
            velocity as they are; the paper reports that JIS-MPC works without the filter,
            added "to make the comparison fair". IS-MPC takes this setting too
            (:meth:`~jis_gym.ismpc.controller.IsMpcConfig.from_mpc_config`), so the two
            controllers always start from the same CoM estimate (docs/deviations.md §16).
        kalman: the filter's noise variances (:class:`~jis_gym.mpc.kalman.KalmanConfig`;
            default: the reference implementation's). IS-MPC takes them too. Only their
            ratios set the gains: scaling both measurement variances by ``s`` trusts the
            measurement more (``s < 1``) or less. The long step walks only near the default
            (docs/deviations.md §8).
        step_adaptation: feasibility-driven adaptation of the next footstep and its timing
            (:mod:`jis_gym.mpc.adaptation`; the planner the paper defers to, [14], [16]):
            when ``f`` leaves ``F``, the swing in progress lands earlier and its footprint
            (with the rest of the path) moves so that ``f ∈ F``. None (default, the paper):
            the plan is executed as given.
    """

    delta_t: float = 0.1
    control_steps: int = 10
    preview_steps: int = 20
    weights: MPCWeights = field(default_factory=MPCWeights)
    tracking: Tracking = "feasibility"
    joint_limits: bool = True
    solver: Solver = "daqp"
    joint_limit_margin: float = 0.01
    com_height: float = 0.77
    gravity: float = 9.81
    feedback: Feedback = "measured"
    com_feedback_gain: float = 0.0
    com_velocity_feedback_gain: float = 0.0
    heading_feedback_s: float = 2.0
    touchdown_constraint: bool = True
    double_support_contact: DoubleSupportContact = "support"
    contact_sampling: ContactSampling = "sample"
    relanding_tilt_rad: float = 0.007
    zmp_height: ZmpHeight = "constant"
    com_filter: ComFilter = "kalman"
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    step_adaptation: StepAdaptationConfig | None = None

    def __post_init__(self) -> None:
        if self.step_adaptation is not None and not isinstance(
            self.step_adaptation, StepAdaptationConfig
        ):
            raise ValueError(
                "step_adaptation must be a StepAdaptationConfig or None, got "
                f"{type(self.step_adaptation).__name__}"
            )
        if not isinstance(self.kalman, KalmanConfig):
            raise ValueError(f"kalman must be a KalmanConfig, got {type(self.kalman).__name__}")
        if not isinstance(self.weights, MPCWeights):
            raise ValueError(f"weights must be an MPCWeights, got {type(self.weights).__name__}")
        for name in ("joint_limits", "touchdown_constraint"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if not 0.01 <= self.delta_t <= 0.5:
            raise ValueError(f"delta_t must be in [0.01, 0.5] s, got {self.delta_t}")
        if not 2 <= self.control_steps <= 50:
            raise ValueError(f"control_steps must be in [2, 50], got {self.control_steps}")
        if not self.control_steps < self.preview_steps <= 100:
            raise ValueError(
                f"preview_steps must be in ({self.control_steps}, 100], got {self.preview_steps}"
            )
        if self.tracking not in TRACKING_MODES:
            raise ValueError(f"tracking must be one of {TRACKING_MODES}, got {self.tracking!r}")
        if self.feedback not in FEEDBACK_MODES:
            raise ValueError(f"feedback must be one of {FEEDBACK_MODES}, got {self.feedback!r}")
        if self.double_support_contact not in DOUBLE_SUPPORT_CONTACTS:
            raise ValueError(
                f"double_support_contact must be one of {DOUBLE_SUPPORT_CONTACTS}, got "
                f"{self.double_support_contact!r}"
            )
        if self.contact_sampling not in CONTACT_SAMPLINGS:
            raise ValueError(
                f"contact_sampling must be one of {CONTACT_SAMPLINGS}, got "
                f"{self.contact_sampling!r}"
            )
        if self.zmp_height not in ZMP_HEIGHTS:
            raise ValueError(f"zmp_height must be one of {ZMP_HEIGHTS}, got {self.zmp_height!r}")
        if self.com_filter not in COM_FILTERS:
            raise ValueError(f"com_filter must be one of {COM_FILTERS}, got {self.com_filter!r}")
        if not 0.0 <= self.relanding_tilt_rad <= 0.2:
            raise ValueError(
                f"relanding_tilt_rad must be in [0, 0.2] rad, got {self.relanding_tilt_rad}"
            )
        for name in ("com_feedback_gain", "com_velocity_feedback_gain"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.heading_feedback_s <= 100.0:
            raise ValueError(
                f"heading_feedback_s must be in [0, 100] s, got {self.heading_feedback_s}"
            )
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if not 0.3 <= self.com_height <= 1.0:
            raise ValueError(f"com_height must be in [0.3, 1.0] m, got {self.com_height}")
        if not 0 <= self.joint_limit_margin < 0.2:
            raise ValueError(
                f"joint_limit_margin must be in [0, 0.2) rad, got {self.joint_limit_margin}"
            )

    @property
    def eta(self) -> float:
        """``η = √(g / z_c)`` [1/s] (eq. 10)."""
        return math.sqrt(self.gravity / self.com_height)
