"""Standard IS-MPC (LIP, fixed footsteps) with a whole-body kinematic tracking layer.

A drop-in replacement for :class:`jis_gym.mpc.controller.JisMpc`: same constructor shape,
``step(q, v, t) -> ControlOutput``, ``plan`` property, ``reset`` and ``qp_failures``.

One tick:

1. the measured CoM goes through the same :class:`ComKalmanFilter` as JIS-MPC (double
   integrator driven by the CoM acceleration commanded at the previous tick);
2. the gait references are sampled with the same :class:`ZmpPreview` (moving box, centre,
   anticipative tail ``tails[0]``) at ``t + j δ``, ``j = 1 .. C``;
3. the tracking layer's state is the controller's own integrated configuration
   (``feedback="internal"``), its base yaw turned towards the measured heading with a 2-s
   time constant as in JIS-MPC; the LIP's CoM state is that model's CoM corrected by the
   low-pass-filtered deviation of the filtered measurement from it (see "Closing the
   loop" below);
4. IS-MPC (:class:`jis_gym.ismpc.lip_mpc.LipMpc`) solves one QP per axis from that CoM
   state and its own ZMP state, and advances the ZMP state by one control period;
5. the whole-body tracker (:class:`jis_gym.ismpc.tracking.WholeBodyTracker`) turns the LIP
   CoM acceleration ``η² (x_c − x_z)`` (with the position / velocity reference obtained by
   integrating it from the tracker's own CoM, so that the tracker's PD terms only keep its
   kinematics consistent while the CoM feedback is IS-MPC's; the height goes to ``z_c``),
   the feet references (:func:`foot_reference`, optionally time-warped, see
   :func:`smoothed_foot_reference`) and the torso yaw (:func:`torso_yaw_reference`) into
   ``ν̇``;
6. the joint part of ``ν̇`` is integrated into the servo references exactly as JIS-MPC does.

Closing the loop (where this differs from Scianca et al.)
    IS-MPC starts every QP from the measured CoM. We start it from
    ``c = c_own + K · LP_τ(c_meas − c_own)`` (and the same for ``ċ``), where ``c_own`` is
    the CoM of the tracker's own configuration, ``c_meas`` the Kalman-filtered
    measurement and ``LP_τ`` a first-order low-pass of time constant ``τ``
    (``com_feedback_gain`` K = 1, ``com_feedback_time_constant_s`` τ = 1 s by default):
    a complementary filter, the measured CoM below ``1 / (2π τ) ≈ 0.16 Hz``, the model's
    above. The measured CoM still sets where the LIP is (K = 1 at steady state), but the
    step-rate (1 Hz) and sway (1.7–2.7 Hz) deviations the position servos add are not fed
    back. Measured in MuJoCo, standard gait (15 steps, 0.3 m/s), scripts in /tmp/ismpc:

    * the tracking layer is not what fails: until the fall it realises the LIP CoM
      acceleration to ≤ 0.07 m/s² (of up to 0.8 m/s²) and the swing foot to ≤ 6 mm, with
      no joint limit active (with the default loop the trailing ankle pitch reaches its
      upper limit for 1–2 ticks at the end of each single support);
    * the measured CoM deviates from the commanded one: the measured ZMP is 4–5 cm ahead
      of the LIP's ``x_z`` on average (in double support the front sole takes the load
      at touch-down, 13 cm ahead of ``x_z``), and the measured DCM departs from the
      model's by 17–34 mm per step;
    * fed back unfiltered (K = 1, τ = 0: the paper's loop, the previous behaviour), that
      deviation goes round the loop through the stability constraint and the servo lag and
      grows: DCM deviation 20 → 95 → 190 mm in steps 1–3, the LIP ZMP on a box bound on
      94–100 % of the ticks from t = 2 s, the QP infeasible on 74–85 % of them, fall at
      4.1 s after 2 steps (174 QP failures);
    * servo lag is not the only source of that deviation: on exactly realised joint
      accelerations (``WorldConfig(actuation="acceleration")``, 6 steps) the paper's loop
      still falls, at 6.0 s after 4 steps (the default loop walks all 6 in both
      actuations); the tracker's own motion already has a multibody ZMP (with ``l̇``) 37 mm
      (median, x, single support) off the LIP's ``x_z``, and an angular-momentum damping
      task in the tracker (weight 1 or 10) made the standard gait fall (10.0 / 3.2 s);
    * unfiltered blends walk the 15 steps for K ≤ 0.3 (K = 0.5 falls at 6.5 s), but
      K = 0.2 falls at 0.1 m/s; with the filter (K = 1) τ = 0.1 s falls at 5.7 s, τ = 0.2 s
      and above walk 0.3 m/s, τ ≥ 0.5 s also 0.1 and 0.2 m/s (τ = 0.5, 1, 2 s: all 15
      steps at 0.1, 0.2 and 0.3 m/s, 0 QP failures);
    * with τ = 1 s the measured CoM stays within 18 mm (x) / 16 mm (y) of the model's over
      the whole walk and ends at x = 4.207 m (the plan, then stopping from full speed:
      4.20 m); without any CoM feedback (K = 0, JIS-MPC's default) it also walks, but
      drifts 68 mm ahead of the model and ends at 4.272 m;
    * without the heading feedback the standard gait falls at 15.2 s, in the last step;
      with ``feedback="measured"`` at 2.4 s (a measured base with the model's joints: 2.7 s);
      without the smoothed swing (``smooth_swing=False``) at 3.7 s.

    Neither K nor τ goes into the returned CoM, region or ``f``: they are those of the
    filtered measurement.

On an infeasible IS-MPC QP the stability constraint is softened (weight 1e4) and, if that
fails too, the shifted previous inputs are applied; on a failed tracking QP the
joints are only damped. Both count in :attr:`IsMpc.qp_failures`; nothing raises.

Feasibility region
    :attr:`ControlOutput.region` is the *same centroidal region as JIS-MPC*,
    :class:`FeasibilityMaps` (eq. 18) over the moving-box bounds of samples ``0 .. C−1`` and
    the tail ``x̃_u^{k+C}``, with ``f`` from the filtered CoM. It is the exact region of a
    CoM model with piecewise-constant acceleration; for the LIP with ZMP-velocity inputs
    used here it is an approximation (the IS-MPC region differs slightly because the ZMP
    is a continuous state), kept identical so that the two controllers report comparable
    numbers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from jis_gym.gait.footsteps import FootstepPlan
from jis_gym.gait.swing import FootTrajectory, foot_reference, torso_yaw_reference
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.ismpc.lip_mpc import LipMpc
from jis_gym.ismpc.tracking import (
    FootTarget,
    TrackingGains,
    TrackingReference,
    TrackingWeights,
    WholeBodyTracker,
)
from jis_gym.mpc.config import COM_FILTERS, FEEDBACK_MODES, ComFilter, Feedback, MPCConfig
from jis_gym.mpc.controller import (
    ControlOutput,
    FeasibilityRegion,
    FootstepPlanHolder,
    turn_towards_heading,
)
from jis_gym.mpc.kalman import ComKalmanFilter, KalmanConfig
from jis_gym.mpc.prediction import FeasibilityMaps
from jis_gym.robot.model import RobotModel

__all__ = ["IsMpc", "IsMpcConfig", "smoothed_foot_reference"]


@dataclass(frozen=True, kw_only=True)
class IsMpcConfig:
    """IS-MPC settings.

    Attributes:
        delta_t, control_steps, preview_steps: ``δ`` [s], ``C``, ``H`` (as JIS-MPC).
        input_weight: weight of ``ẋ_z²``; zmp_weight: ``β`` on ``(x_z − x̃_z)²``.
        com_height: ``z_c`` [m] (sets ``η``); gravity [m/s²].
        solver: QP backend of both the LIP QPs and the tracking QP.
        joint_limit_margin: joint limits shrunk by this much [rad].
        feedback: the state the tracking layer starts from: ``"internal"`` (default: the
            controller's own integrated configuration, i.e. kinematic control of the
            position-controlled robot) or ``"measured"`` (see :class:`MPCConfig`). With the
            default CoM loop, the standard gait falls at 2.4 s with "measured" (module
            docstring). Not taken from an :class:`MPCConfig`.
        com_feedback_gain, com_feedback_time_constant_s: ``K`` and ``τ`` [s] of the CoM
            state the LIP starts from, ``c_own + K · LP_τ(c_meas − c_own)`` (module
            docstring, "Closing the loop"); ``τ = 0`` is no filter, ``K = 1, τ = 0`` the
            paper's loop (falls at 4.1 s), ``K = 0`` no CoM feedback (JIS-MPC's default).
        com_filter: the CoM estimate the loop above is fed, ``"kalman"`` or ``"none"``
            (``MPCConfig.com_filter``, from which :meth:`from_mpc_config` takes it, so that
            both controllers start from the same estimate).
        kalman: that filter's noise variances (``MPCConfig.kalman``, from which
            :meth:`from_mpc_config` takes them).
        heading_feedback_s: with ``feedback="internal"``, time constant [s] with which the
            tracker's base yaw follows the measured heading, pivoting about the soles in
            contact (as ``MPCConfig.heading_feedback_s``, from which
            :meth:`from_mpc_config` takes it); 0 turns it off.
        gains, weights: tracking gains and weights.
        smooth_swing: track the swing references of :func:`foot_reference` along the
            time warp :func:`smoothed_foot_reference` (zero velocity and acceleration at
            lift-off and touch-down) instead of the paper's linear / parabolic timing,
            whose touch-down velocity (0.43 m/s forward, 0.34 m/s down in the standard
            gait) is an impact in MuJoCo that lifts the other foot.
    """

    delta_t: float = 0.1
    control_steps: int = 10
    preview_steps: int = 20
    input_weight: float = 1.0
    zmp_weight: float = 100.0
    com_height: float = 0.77
    gravity: float = 9.81
    solver: str = "daqp"
    joint_limit_margin: float = 0.01
    feedback: Feedback = "internal"
    gains: TrackingGains = field(default_factory=TrackingGains)
    weights: TrackingWeights = field(default_factory=TrackingWeights)
    smooth_swing: bool = True
    height_rate: float = 2.0
    com_feedback_gain: float = 1.0
    com_feedback_time_constant_s: float = 1.0
    heading_feedback_s: float = 2.0
    com_filter: ComFilter = "kalman"
    kalman: KalmanConfig = field(default_factory=KalmanConfig)

    def __post_init__(self) -> None:
        if not 0.01 <= self.delta_t <= 0.5:
            raise ValueError(f"delta_t must be in [0.01, 0.5] s, got {self.delta_t}")
        if not 2 <= self.control_steps < self.preview_steps <= 100:
            raise ValueError(
                "need 2 <= control_steps < preview_steps <= 100, got "
                f"{self.control_steps}, {self.preview_steps}"
            )
        if not (self.input_weight > 0 and self.zmp_weight >= 0):
            raise ValueError("input_weight must be > 0 and zmp_weight >= 0")
        if not 0.3 <= self.com_height <= 1.0:
            raise ValueError(f"com_height must be in [0.3, 1.0] m, got {self.com_height}")
        if self.feedback not in FEEDBACK_MODES:
            raise ValueError(f"feedback must be one of {FEEDBACK_MODES}, got {self.feedback!r}")
        if self.com_filter not in COM_FILTERS:
            raise ValueError(f"com_filter must be one of {COM_FILTERS}, got {self.com_filter!r}")
        if not isinstance(self.kalman, KalmanConfig):
            raise ValueError(f"kalman must be a KalmanConfig, got {type(self.kalman).__name__}")
        if not (math.isfinite(self.com_feedback_gain) and self.com_feedback_gain >= 0.0):
            raise ValueError(f"com_feedback_gain must be >= 0, got {self.com_feedback_gain}")
        for name in ("com_feedback_time_constant_s", "heading_feedback_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be >= 0 s, got {value}")

    @property
    def eta(self) -> float:
        return math.sqrt(self.gravity / self.com_height)

    @classmethod
    def from_mpc_config(cls, config: MPCConfig, **overrides) -> IsMpcConfig:
        """The IS-MPC settings sharing a JIS-MPC configuration's horizons, height, solver.

        The loop settings (``feedback``, ``com_feedback_*``) stay IS-MPC's own: in the paper's
        setup (``jis_gym.setups``, acceleration-actuated joints) the standard gait walks 6/6
        steps with them, while the tracker started from the measured state
        (``feedback="measured"``) falls at 3.2 s with the unfiltered CoM (``τ = 0``) and at
        2.9 s with ``τ = 1`` s.
        """
        values = dict(
            delta_t=config.delta_t, control_steps=config.control_steps,
            preview_steps=config.preview_steps, com_height=config.com_height,
            gravity=config.gravity, solver=config.solver,
            joint_limit_margin=config.joint_limit_margin,
            heading_feedback_s=config.heading_feedback_s, com_filter=config.com_filter,
            kalman=config.kalman,
        )  # fmt: skip
        values.update(overrides)
        return cls(**values)


def smoothed_foot_reference(plan: FootstepPlan, foot: str, t: float) -> FootTrajectory:
    """:func:`foot_reference` at one time with the quintic time law (the paper's path,
    starting and ending at rest), whatever the plan's own ``swing_time_law``."""
    return foot_reference(plan, foot, np.array([t]), time_law="quintic")


class IsMpc(FootstepPlanHolder):
    """IS-MPC baseline controller with the :class:`JisMpc` interface.

    Args:
        model: Pinocchio model of the robot.
        plan: footstep plan (replaceable between ticks, see :attr:`plan`).
        config: :class:`IsMpcConfig`, or an :class:`MPCConfig` whose shared settings are
            used (:meth:`IsMpcConfig.from_mpc_config`), or None for the defaults.
        q0: ``(27,)`` initial configuration (Pinocchio convention).
        control_dt: control period [s].
    """

    def __init__(
        self, model: RobotModel, plan: FootstepPlan,
        config: IsMpcConfig | MPCConfig | None, q0: np.ndarray, control_dt: float = 0.01,
    ) -> None:  # fmt: skip
        if config is None:
            config = IsMpcConfig()
        elif isinstance(config, MPCConfig):
            config = IsMpcConfig.from_mpc_config(config)
        elif not isinstance(config, IsMpcConfig):
            raise ValueError(
                f"config must be IsMpcConfig or MPCConfig, got {type(config).__name__}"
            )
        self.model = model
        self.config = config
        self.plan = plan
        self.control_dt = control_dt
        C = config.control_steps
        self.C, self.nv = C, model.nv
        self.lip = LipMpc(
            config.eta, config.delta_t, C, config.input_weight, config.zmp_weight,
            control_dt=control_dt, solver=config.solver,
        )  # fmt: skip
        self.tracker = WholeBodyTracker(
            model, q0, control_dt=control_dt, gains=config.gains, weights=config.weights,
            joint_limit_margin=config.joint_limit_margin, solver=config.solver,
        )  # fmt: skip
        self.preview = ZmpPreview(
            eta=config.eta, delta_t_s=config.delta_t, control_steps=C,
            preview_steps=config.preview_steps,
        )  # fmt: skip
        self.maps = FeasibilityMaps.build(C, config.delta_t, config.eta)
        self.kalman = ComKalmanFilter(config.kalman)
        self._servo_lower, self._servo_upper = model.joint_lower, model.joint_upper
        self.reset(q0)

    # ------------------------------------------------------------ state
    def reset(self, q0: np.ndarray) -> None:
        """Start from rest at ``q0``: ZMP state under the CoM, servo references at ``q0``."""
        q0 = np.asarray(q0, dtype=float)
        self.q_ref = q0[7:].copy()
        self.qdot_ref = np.zeros(self.nv - 6)
        self.qp_failures = 0
        self.mpc_failures = 0
        self.tracking_failures = 0
        self.ticks = 0
        self._q_int = q0.copy()
        self._v_int = np.zeros(self.nv)
        com = self.model.com(q0)
        self.kalman.reset(com, np.zeros(3))
        self.lip.reset(com[:2])
        self.tracker.reset()
        self._last_com_acc = np.zeros(3)
        self._com_ref_p, self._com_ref_v, self._com_ref_a = com.copy(), np.zeros(3), np.zeros(3)
        self._last_u = np.zeros(self.nv - 6)
        self._com_error = np.zeros((2, 3))  # filtered (c, ċ) measured − tracker's own

    def _correct_heading(self, q_meas: np.ndarray, t: float) -> None:
        """Turn the tracker's base towards the measured heading, as JIS-MPC does
        (:func:`jis_gym.mpc.controller.turn_towards_heading`, time constant ``τ``)."""
        self._q_int = turn_towards_heading(
            self.model, self._plan, self._q_int, q_meas, t,
            self.control_dt / self.config.heading_feedback_s,
        )  # fmt: skip

    def _lip_com_state(self, com, com_vel, kin) -> tuple[np.ndarray, np.ndarray]:
        """CoM state ``(c, ċ)`` the LIP starts from: the tracker's own CoM plus the filtered,
        weighted deviation of the (Kalman-filtered) measurement from it (module docstring,
        "Closing the loop")."""
        cfg = self.config
        error = np.stack([com - kin.com, com_vel - kin.com_velocity])
        tau = cfg.com_feedback_time_constant_s
        if tau > 0.0:
            self._com_error += min(1.0, self.control_dt / tau) * (error - self._com_error)
            error = self._com_error
        return (
            kin.com + cfg.com_feedback_gain * error[0],
            kin.com_velocity + cfg.com_feedback_gain * error[1],
        )

    def _measured_com(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, d = self.model.model, self.model.data
        com = pin.centerOfMass(m, d, q, v, False)
        return com.copy(), d.vcom[0].copy()

    # ------------------------------------------------------------ one tick
    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> ControlOutput:
        """One IS-MPC + tracking iteration at time ``t`` from the measured ``(q, ν)``."""
        t0 = time.perf_counter()
        cfg, C, model, h = self.config, self.C, self.model, self.control_dt
        q_meas, v_meas = np.asarray(q, dtype=float), np.asarray(v, dtype=float)

        # 1. CoM through the Kalman filter, or as measured (com_filter).
        com_meas, vel_meas = self._measured_com(q_meas, v_meas)
        if cfg.com_filter == "kalman":
            com, com_vel = self.kalman.step(com_meas, vel_meas, self._last_com_acc, h)
        else:
            com, com_vel = com_meas, vel_meas  # (fresh arrays)

        # 2. References over the horizon.
        sample = self.preview(self._plan, t)
        b = sample.bounds
        zmin = np.stack([b.x_min, b.y_min])  # (2, P), samples j = 0 .. P-1
        zmax = np.stack([b.x_max, b.y_max])
        centre = sample.centre.T
        tail = sample.tails[0]
        t_prep = time.perf_counter()

        # 3. Tracking state, and the CoM state of the LIP.
        if cfg.feedback == "internal":
            if cfg.heading_feedback_s > 0.0:
                self._correct_heading(q_meas, t)
            qt, vt = self._q_int, self._v_int
        else:
            qt, vt = q_meas, v_meas
        kin = model.kinematics(qt, vt)
        lip_com, lip_vel = self._lip_com_state(com, com_vel, kin)
        t_kin = time.perf_counter()

        # 4. IS-MPC.
        res = self.lip.step(
            t, lip_com[:2], lip_vel[:2], centre[:, 1 : C + 1], zmin[:, 1 : C + 1],
            zmax[:, 1 : C + 1], tail,
        )  # fmt: skip
        if not res.ok:
            self.mpc_failures += 1
        t_mpc = time.perf_counter()

        # 5. Whole-body tracking.
        ref = self._reference(t, res.com_acceleration_now)
        try:
            a, tres = self.tracker.solve(kin, qt, vt, ref)
            tracking_ok, tracking_status = a is not None, tres.status.value
        except (ValueError, np.linalg.LinAlgError) as exc:  # never crash
            a, tracking_ok, tracking_status = None, False, f"error: {exc}"
        if not tracking_ok:
            self.tracking_failures += 1
            a = np.zeros(self.nv)
            a[6:] = -cfg.gains.joint_kd * vt[6:]
        if not (res.ok and tracking_ok):
            self.qp_failures += 1
        t_solve = time.perf_counter()

        u = a[6:]
        self._last_u = u.copy()
        self._last_com_acc = kin.com_jacobian @ a + kin.com_drift
        self.q_ref = np.clip(
            self.q_ref + h * self.qdot_ref + 0.5 * h * h * u, self._servo_lower, self._servo_upper
        )
        self.qdot_ref = self.qdot_ref + h * u
        self._q_int = model.integrate(qt, h * vt + 0.5 * h * h * a)
        self._com_ref_p = self._com_ref_p + h * self._com_ref_v + 0.5 * h * h * self._com_ref_a
        self._com_ref_v = self._com_ref_v + h * self._com_ref_a
        self._v_int = vt + h * a
        self.ticks += 1

        lower, upper = self.maps.region(tail, zmin[:, :C], zmax[:, :C])
        region = FeasibilityRegion(
            lower=lower, upper=upper, f=self.maps.f(com[:2], com_vel[:2]),
            centre=0.5 * (lower + upper),
        )  # fmt: skip
        predicted_com = np.empty((C + 1, 3))
        predicted_com[:, :2] = res.predicted[:, :, 0]
        predicted_com[:, 2] = cfg.com_height
        predicted_zmp = res.predicted[:C, :, 2].copy()
        status = "solved" if res.ok and tracking_ok else (
            f"mpc: {'/'.join(res.status)}; tracking: {tracking_status}"
        )  # fmt: skip
        t_end = time.perf_counter()
        return ControlOutput(
            q_ref=self.q_ref.copy(), qdot_ref=self.qdot_ref.copy(), joint_acceleration=u.copy(),
            qp_status=status, qp_ok=bool(res.ok and tracking_ok), region=region,
            mpc_time_s=t_solve - t0, solve_time_s=res.solve_time_s, com=com,
            com_velocity=com_vel, predicted_com=predicted_com, predicted_zmp=predicted_zmp,
            timings={"prepare_s": t_prep - t0, "kinematics_s": t_kin - t_prep,
                     "lip_mpc_s": t_mpc - t_kin, "tracking_s": t_solve - t_mpc,
                     "total_s": t_end - t0},
        )  # fmt: skip

    def _reference(self, t: float, com_acc_xy: np.ndarray) -> TrackingReference:
        plan = self._plan
        tt = np.array([t])
        left, right = (
            smoothed_foot_reference(plan, foot, t) if self.config.smooth_swing
            else foot_reference(plan, foot, tt)
            for foot in ("left", "right")
        )  # fmt: skip
        yaw, yaw_rate = torso_yaw_reference(plan, tt)
        contact = plan.contact_flags(tt)[0]
        feet = tuple(
            FootTarget(
                position=f.position[0], velocity=f.velocity[0], acceleration=f.acceleration[0],
                yaw=float(f.yaw[0]), yaw_rate=float(f.yaw_rate[0]), contact=bool(c),
            )
            for f, c in zip((left, right), contact, strict=True)
        )  # fmt: skip
        # CoM reference: the LIP acceleration integrated from the tracker's own CoM (see
        # the module docstring); the height converges to z_c with a slow critically
        # damped second-order (2 rad/s).
        p_ref, v_ref = self._com_ref_p, self._com_ref_v
        kz = self.config.height_rate**2
        dz = 2.0 * self.config.height_rate
        a_ref = np.array([
            com_acc_xy[0], com_acc_xy[1],
            kz * (self.config.com_height - p_ref[2]) - dz * v_ref[2],
        ])  # fmt: skip
        self._com_ref_a = a_ref
        return TrackingReference(
            com_position=p_ref, com_velocity=v_ref, com_acceleration=a_ref, feet=feet,
            torso_yaw=float(yaw[0]), torso_yaw_rate=float(yaw_rate[0]),
        )  # fmt: skip
