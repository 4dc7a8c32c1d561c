"""JIS-MPC as a controller: measured state and time in, joint servo references out.

One tick (Section V): evaluate the model along the auxiliary trajectory (the previous
solution integrated from the current state), sample the gait references over the horizons,
compute the feasibility region (Section VI), build and solve one condensed QP, apply the
first optimal acceleration, and integrate it into the servo position and velocity references.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np
import pinocchio as pin

from jis_gym.gait.footsteps import EVENT_TOLERANCE_S, FootstepPlan
from jis_gym.gait.swing import feet_pose_reference
from jis_gym.gait.zmp import ZmpPreview
from jis_gym.mpc.adaptation import StepAdaptation, adapt_plan
from jis_gym.mpc.condensed import CondensedQP, HorizonKinematics, TaskState
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.kalman import ComKalmanFilter
from jis_gym.mpc.null_space import ReducedQP
from jis_gym.mpc.prediction import FeasibilityMaps
from jis_gym.mpc.qp import QPProblem, blas_threads, make_solver
from jis_gym.robot import description as desc
from jis_gym.robot.model import RobotModel


@dataclass(frozen=True)
class FeasibilityRegion:
    """The centroidal feasibility region ``F^k`` of Prop. 1 (eq. 18) at one tick.

    Attributes:
        lower: ``(2,)`` ``(f_x^min, f_y^min)``; upper: ``(2,)`` ``(f_x^max, f_y^max)``.
        f: ``(2,)`` the current ``f^k`` of the measured (Kalman-filtered) CoM state.
        centre: ``(2,)`` ``f̃^k``.
        f_model: ``(2,)`` ``f^k`` of the CoM state the prediction started from (equal to
            ``f`` unless ``feedback="internal"`` blends in the model's CoM, see
            ``MPCConfig.com_feedback_gain``).
    """

    lower: np.ndarray
    upper: np.ndarray
    f: np.ndarray
    centre: np.ndarray
    f_model: np.ndarray | None = None

    @property
    def half_width(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    @property
    def contains_f(self) -> bool:
        return bool(np.all(self.f >= self.lower) and np.all(self.f <= self.upper))

    def normalised_offset(self) -> np.ndarray:
        """``(f − f̃) / half width``: inside the region iff every entry is in [−1, 1]."""
        return (self.f - self.centre) / np.maximum(self.half_width, 1e-9)


@dataclass(frozen=True)
class ControlOutput:
    """Result of one tick.

    Attributes:
        q_ref, qdot_ref: ``(20,)`` servo references [rad], [rad/s].
        joint_acceleration: ``(20,)`` applied ``u = q̈_j`` [rad/s²].
        qp_status: solver status string; qp_ok: the QP was solved this tick.
        region: the feasibility region and ``f``.
        mpc_time_s: QP preparation + solve; solve_time_s: solver only.
        com, com_velocity: the measured CoM state, Kalman-filtered.
        predicted_com: ``(C + 1, 3)`` CoM over the horizon (from the linear prediction).
        predicted_zmp: ``(C, 2)`` ZMP over the horizon (eq. 10).
    """

    q_ref: np.ndarray
    qdot_ref: np.ndarray
    joint_acceleration: np.ndarray
    qp_status: str
    qp_ok: bool
    region: FeasibilityRegion
    mpc_time_s: float
    solve_time_s: float
    com: np.ndarray
    com_velocity: np.ndarray
    predicted_com: np.ndarray
    predicted_zmp: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)


_log3 = pin.log3

#: The world's vertical axis.
_VERTICAL = np.array([0.0, 0.0, 1.0])


def rigid_turn_velocity(q: np.ndarray, com: np.ndarray) -> np.ndarray:
    """``ν`` ``(nv,)`` that turns the whole robot at 1 rad/s as one rigid body about the
    vertical through ``com``: the joints at rest, the base's angular velocity the vertical
    and its origin's velocity ``e_z × (p_b − c)``, both in the base frame (Pinocchio's
    free-flyer convention)."""
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()  # base to world
    nu = np.zeros(q.size - 1)
    nu[:3] = R.T @ np.cross(_VERTICAL, q[:3] - com)
    nu[3:6] = R.T @ _VERTICAL
    return nu


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def turn_towards_heading(
    model: RobotModel, plan: FootstepPlan, q_model: np.ndarray, q_meas: np.ndarray, t: float,
    fraction: float,
) -> np.ndarray:  # fmt: skip
    """``q_model`` with its base yaw turned by ``fraction`` of its error to ``q_meas``.

    A first-order correction (``fraction = Δt / τ``) of the controller's own state towards
    the measured heading. Only yaw: it is what the floor lets drift (the soles turn slightly
    at each step) and what the footstep plan is defined in. The rotation pivots about the
    soles the plan has in contact at ``t``, so that the model's contacts stay on their
    footprints. The base twist is in the base frame (Pinocchio), so it turns with the base.
    """
    # In quaternions (x, y, z, w), on Python floats: the relative rotation
    # R_meas R_modelᵀ = q_meas ⊗ q_model⁻¹, its rotation vector's vertical component (the
    # yaw error), and the turn (cos a/2, 0, 0, sin a/2) composed with q_model.
    x, y, z, w = q_model[3:7].tolist()
    xm, ym, zm, wm = q_meas[3:7].tolist()
    rw = wm * w + xm * x + ym * y + zm * z
    rx = -wm * x + w * xm - ym * z + zm * y
    ry = -wm * y + w * ym - zm * x + xm * z
    rz = -wm * z + w * zm - xm * y + ym * x
    if rw < 0.0:  # the same rotation, angle in [0, π]
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    sin_half = math.sqrt(rx * rx + ry * ry + rz * rz)
    # log3: angle θ = 2 atan2(sin θ/2, cos θ/2) about the axis r_v / sin θ/2
    yaw_error = 2.0 * math.atan2(sin_half, rw) * rz / sin_half if sin_half > 0.0 else 0.0
    angle = fraction * yaw_error
    tw, tz = math.cos(0.5 * angle), math.sin(0.5 * angle)
    support = plan.contact_flags(np.array([t]))[0]
    names = [n for n, c in zip(desc.SOLE_FRAMES, support, strict=True) if c] or list(
        desc.SOLE_FRAMES
    )

    positions = model.frame_positions(q_model, names)
    px, py, _ = (positions.sum(axis=0) / len(names)).tolist()  # the pivot: their mean
    q_new = q_model.copy()
    q_new[3:7] = (tw * x - tz * y, tw * y + tz * x, tw * z + tz * w, tw * w - tz * z)
    # The pivot is a mean of points fixed to the body, so turning the body about it moves
    # the base origin to pivot + turn (base − pivot): no second kinematics pass.
    c, s = math.cos(angle), math.sin(angle)
    bx, by, bz = q_model[:3].tolist()
    q_new[:3] = (px + c * (bx - px) - s * (by - py), py + s * (bx - px) + c * (by - py), bz)
    return q_new


class FootstepPlanHolder:
    """The footstep plan a controller executes, replaceable between ticks (validated)."""

    _plan: FootstepPlan

    @property
    def plan(self) -> FootstepPlan:
        """Footstep plan being executed; assign a modified plan between ticks."""
        return self._plan

    @plan.setter
    def plan(self, plan: FootstepPlan) -> None:
        if not isinstance(plan, FootstepPlan):
            raise ValueError(f"plan must be a FootstepPlan, got {type(plan).__name__}")
        self._plan = plan


class JisMpc(FootstepPlanHolder):
    """The Joint-Level IS-MPC controller.

    Args:
        model: Pinocchio model of the robot.
        plan: footstep plan to execute (replaceable between ticks, see :attr:`plan`).
        config: MPC settings.
        q0: ``(27,)`` initial configuration (Pinocchio convention); its joint angles are the
            regulation reference ``q_j^0`` and the initial servo reference.
        control_dt: control period [s] (the paper: 0.01).

    Attributes:
        qp_failures: ticks whose QP failed (the shifted previous solution was applied).
        adaptations: the :class:`~jis_gym.mpc.adaptation.StepAdaptation` s made to the plan
            (only with ``MPCConfig.step_adaptation``).
        plan_hook: ``None``, or ``hook(plan, t, f) -> plan`` called every tick before the
            QP is built, after the step adaptation, with ``f^k`` (eq. 18) of the CoM state
            the prediction starts from; the plan it returns is executed from this tick on
            (the environment's footstep residual and feasibility filter,
            :mod:`jis_gym.envs.action`).
    """

    def __init__(
        self, model: RobotModel, plan: FootstepPlan, config: MPCConfig, q0: np.ndarray,
        control_dt: float = 0.01,
    ) -> None:  # fmt: skip
        self.model = model
        self.config = config
        self._plan = plan
        self.control_dt = control_dt
        C, nv = config.control_steps, model.nv
        self.C, self.nv = C, nv
        self.maps = FeasibilityMaps.build(C, config.delta_t, config.eta)
        lower = model.joint_lower + config.joint_limit_margin
        upper = model.joint_upper - config.joint_limit_margin
        self.qp = CondensedQP(
            control_steps=C, delta_t=config.delta_t, nv=nv, maps=self.maps, mass=model.mass,
            gravity=config.gravity, weights=config.weights,
            joint_lower=lower if config.joint_limits else None,
            joint_upper=upper if config.joint_limits else None, tracking=config.tracking,
            touchdown=config.touchdown_constraint, zmp_height=config.zmp_height,
        )  # fmt: skip
        self._servo_lower, self._servo_upper = model.joint_lower, model.joint_upper
        self.preview = ZmpPreview(
            eta=config.eta, delta_t_s=config.delta_t, control_steps=C,
            preview_steps=config.preview_steps,
        )  # fmt: skip
        self.solver = make_solver(config.solver)
        self.kalman = ComKalmanFilter(config.kalman)
        self._hk = HorizonKinematics.allocate(C, nv, heights=config.zmp_height == "auxiliary")
        self._v_bars = np.empty((C, nv))  # ν̄^i of the auxiliary trajectory
        # Rows of the previous solution a shift of s samples takes (the last one held).
        self._shift_rows = [np.minimum(np.arange(C) + s, C - 1) for s in range(C)]
        self._offsets = config.delta_t * np.arange(1, C + 1)
        self._offsets0 = np.concatenate([[0.0], self._offsets])  # j δ, j = 0..C
        # Instants the contact flags are read at (see _task_state): t_{k+j}, just before,
        # and t_{k+j−1}.
        self._contact_shifts = np.array([[0.0], [-self.CLOSED_CONTACT_S], [-config.delta_t]])
        self._contact_queries = np.empty((3, C))
        self._windows = np.arange(1, C + 1)[:, None] + np.arange(C)[None, :]  # samples j..j+C−1
        self.q_joint_reference = np.asarray(q0[7:], dtype=float).copy()
        self.plan_hook: Callable[[FootstepPlan, float, np.ndarray], FootstepPlan] | None = None
        self.reset(q0)

    # ------------------------------------------------------------ state
    def reset(self, q0: np.ndarray) -> None:
        """Start from rest at ``q0``: zero initial guess, servo references at ``q0``."""
        self.solution = np.zeros((self.C, self.nv))  # w of the last tick, (C, nv)
        self._solution_time = 0.0
        self.q_ref = np.asarray(q0[7:], dtype=float).copy()
        self.qdot_ref = np.zeros(self.nv - 6)
        self.qp_failures = 0
        self.adaptations: list[StepAdaptation] = []
        self.ticks = 0
        self._q_int = np.asarray(q0, dtype=float).copy()
        self._v_int = np.zeros(self.nv)
        self.solver.reset()
        com = self.model.com(q0)
        self.kalman.reset(com, np.zeros(3))
        self._last_com_acc = np.zeros(3)

    @property
    def model_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q, ν)`` of the prediction model one control period after the last tick.

        The last tick's first acceleration integrated from the state its prediction started
        from: what ``feedback="internal"`` continues from, and how a caller walks the MPC on
        its own model (``evaluation/long_step_branch.py``, ``push_on_model.py``).
        """
        return self._q_int.copy(), self._v_int.copy()

    def _correct_heading(self, q_meas: np.ndarray, t: float) -> None:
        """Turn the model's base towards the measured heading (:func:`turn_towards_heading`)."""
        self._q_int = turn_towards_heading(
            self.model, self._plan, self._q_int, q_meas, t,
            self.control_dt / self.config.heading_feedback_s,
        )  # fmt: skip

    def _prediction_start(self, q_meas, v_meas, t):
        """State ``(q, ν)`` the prediction starts from, per ``MPCConfig.feedback``."""
        cfg = self.config
        if cfg.feedback == "internal":
            if cfg.heading_feedback_s > 0.0:
                self._correct_heading(q_meas, t)
            return self._q_int, self._v_int
        return q_meas, v_meas

    def _com_for_prediction(self, com, com_vel, kin0):
        """CoM state for the prediction: the filtered measurement, blended with the model's
        own with ``feedback="internal"`` (``com_feedback_gain``, ``com_velocity_feedback_gain``).

        With the measured state the prediction starts from the filtered CoM, as the paper's
        does; with ``feedback="internal"`` it starts from the model's state, ``kin0``, and the
        gains set how much of the filtered measurement it is given."""
        cfg = self.config
        if cfg.feedback == "internal" and (
            cfg.com_feedback_gain < 1.0 or cfg.com_velocity_feedback_gain < 1.0
        ):
            com = kin0.com + cfg.com_feedback_gain * (com - kin0.com)
            com_vel = kin0.com_velocity + cfg.com_velocity_feedback_gain * (
                com_vel - kin0.com_velocity
            )
        return com, com_vel

    #: Torso yaw reference steps below this [rad per sample, 1 mrad/s at δ_t = 0.1 s] are
    #: a straight plan's: its first swings turn the feet from their measured yaws (HRP-4
    #: settles with the soles 1e-4 rad apart) to the plan's heading, by up to 8e-6 rad per
    #: sample. A momentum reference from that (1e-4 N m s) would perturb the paper's cost
    #: in its last bits only, and a diverging run's instant of falling moves with them.
    STRAIGHT_YAW_STEP_RAD = 1e-4

    #: Build and solve the QP with its one-sample contact rows (17) eliminated (the same
    #: minimiser, :meth:`CondensedQP.build_reduced`). The result's ``x`` is then still ``w``;
    #: its objective and residual are those of the reduced QP.
    reduce_equalities = True

    def _build(self, hk, ts, limit_rows, previous=None):
        if self.reduce_equalities:
            # Re-solves differ by joint-limit rows only: keep the previous cost and Z.
            reuse = previous if isinstance(previous, ReducedQP) else None
            reduced = self.qp.build_reduced(hk, ts, limit_rows, reuse=reuse)
            if reduced is not None:
                return reduced
        return self.qp.build(hk, ts, limit_rows)

    def _solve(self, qp_data):
        reduced = qp_data if isinstance(qp_data, ReducedQP) else None
        data = qp_data if reduced is None else reduced.data
        problem = QPProblem(
            H=data.H, g=data.g, A_eq=data.A_eq, b_eq=data.b_eq,
            A_in=data.A_in, l=data.l, u=data.u, check_symmetry=False,
        )  # fmt: skip
        result = self.solver.solve(problem)
        if reduced is not None and result.x is not None:
            result = result.with_x(reduced.expand(result.x))
        return result

    #: A sole whose origin is this far above its footprint has not touched down yet [m]
    #: (``MPCConfig.touchdown_constraint``). A loaded sole (> 100 N) rests up to 1.3 mm above
    #: it in the paper setup (rolled on an edge on the soft contact): with 1 mm such soles
    #: were pressed flat within 0.1 s at every step, and the standard gait's torso leaned
    #: back (mean pitch −14° instead of +1°).
    AIRBORNE_M = 2e-3

    #: A sample this close after the end of a contact phase [s] still holds the sole (17):
    #: past the plan's event tolerance, far below a tick.
    CLOSED_CONTACT_S = 3 * EVENT_TOLERANCE_S

    #: Joint-limit rows are included when the previous plan comes this close [rad].
    LIMIT_WATCH_RAD = 0.15

    def _near_limit_rows(self, ts: TaskState, guess: np.ndarray):
        """Rows of (16) whose joint the previous (shifted) plan brings near a limit."""
        if not self.config.joint_limits:
            return None
        return self.qp.joint_limit_rows_within(ts, guess, self.LIMIT_WATCH_RAD)

    def _shifted_solution(self, t: float) -> np.ndarray:
        """Previous solution resampled at ``t + i δ`` (piecewise constant, last one held)."""
        shift = int(round((t - self._solution_time) / self.config.delta_t - 0.5 + 1e-9))
        shift = min(max(shift, 0), self.C - 1)
        # (no shift, the common case: the solution itself, which no one writes to)
        return self.solution if shift == 0 else self.solution[self._shift_rows[shift]]

    # ------------------------------------------------------------ one tick
    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> ControlOutput:
        """Run one MPC iteration at time ``t`` from the measured state ``(q, ν)``."""
        t0 = time.perf_counter()
        cfg, C, nv, dt = self.config, self.C, self.nv, self.config.delta_t
        model, hk = self.model, self._hk
        guess = self._shifted_solution(t)
        q_meas, v_meas = q, v
        q, v = self._prediction_start(q_meas, v_meas, t)

        # Auxiliary trajectory: the previous solution integrated from the current state.
        # Sample 0 also gives the task state (full Kinematics); the others are written
        # straight into hk. ν̄^i = ν + δ Σ_{l<i} a_l (accumulated in order, as sequential
        # sums) and the configuration steps δ ν̄^i + δ²/2 a_i are formed for all i at once.
        v_bars = self._v_bars
        v_bars[0] = v
        np.multiply(dt, guess[:-1], out=v_bars[1:])
        np.add.accumulate(v_bars, axis=0, out=v_bars)
        steps = dt * v_bars + 0.5 * dt * dt * guess
        kin0 = model.kinematics(q, v, hk)  # sample 0 (z̄_0: the current state)
        model.auxiliary_horizon(q, v_bars, steps, hk)
        if cfg.zmp_height == "auxiliary":
            # z̄̈_i = J_c,z^i ν̄̇^i + (J̇_c ν̄)_z^i along the auxiliary trajectory.
            hk.com_height_acceleration[:] = (
                np.einsum("in,in->i", hk.com_jacobian[:, 2], guess) + hk.com_drift[:, 2]
            )
        t_kin = time.perf_counter()

        # CoM through the Kalman filter (double integrator, CoM acceleration input), or
        # as measured (MPCConfig.com_filter).
        if cfg.feedback == "measured":
            com_meas, com_vel_meas = kin0.com, kin0.com_velocity
        else:
            com_meas, com_vel_meas = model.com_state(q_meas, v_meas)
        if cfg.com_filter == "kalman":
            com_filtered, com_vel_filtered = self.kalman.step(
                com_meas, com_vel_meas, self._last_com_acc, self.control_dt
            )
        else:
            com_filtered, com_vel_filtered = com_meas.copy(), com_vel_meas.copy()
        com, com_vel = self._com_for_prediction(com_filtered, com_vel_filtered, kin0)

        if cfg.step_adaptation is not None:
            self._plan, adaptation = adapt_plan(
                self._plan, t, self.maps.f(com[:2], com_vel[:2]), self.preview, self.maps,
                cfg.step_adaptation,
            )  # fmt: skip
            if adaptation is not None:
                self.adaptations.append(adaptation)
        if self.plan_hook is not None:
            self._plan = self.plan_hook(self._plan, t, self.maps.f(com[:2], com_vel[:2]))
        ts = self._task_state(kin0, q, v, t, com, com_vel)
        # One BLAS thread for the build and the solves (see blas_threads); entered once
        # here, the builder's and the solver's own blas_threads(1) are then no-ops.
        with blas_threads(1):
            limit_rows = self._near_limit_rows(ts, guess)
            qp_data = self._build(hk, ts, limit_rows)
            t_build = time.perf_counter()
            result = self._solve(qp_data)
            # Constraint generation for (16): add any omitted joint-limit row the solution
            # violates and solve again, so the limits hold as if all rows were present.
            for _ in range(3):
                if limit_rows is None or not result.found:
                    break
                # (rows already in the QP excluded)
                violated = self.qp.joint_limit_rows_within(ts, result.x, -1e-7, limit_rows)
                if violated.size == 0:
                    break
                limit_rows = np.union1d(limit_rows, violated)
                qp_data = self._build(hk, ts, limit_rows, previous=qp_data)
                result = self._solve(qp_data)
        t_solve = time.perf_counter()

        if result.found:
            w = result.x.reshape(C, nv)
            self.solution = w.copy()
            self._solution_time = t
        else:
            self.qp_failures += 1
            w = guess
        u = w[0, 6:]
        self._last_com_acc = hk.com_jacobian[0] @ w[0] + hk.com_drift[0]

        # Servo references: integrate the first acceleration over one control period.
        h = self.control_dt
        # (np.clip is minimum(maximum()) behind a slower wrapper)
        self.q_ref = np.minimum(
            np.maximum(self.q_ref + h * self.qdot_ref + 0.5 * h * h * u, self._servo_lower),
            self._servo_upper,
        )
        self.qdot_ref = self.qdot_ref + h * u
        self._q_int = model.integrate(q, h * v + 0.5 * h * h * w[0])
        self._v_int = v + h * w[0]
        self.ticks += 1

        # The region is reported for the measured (filtered) CoM: that is where the robot is,
        # whatever share of it the prediction was given (com_feedback_gain).
        region = self._region(
            ts, com_filtered, com_vel_filtered, f_model=self.maps.f(com[:2], com_vel[:2])
        )
        predicted_com, predicted_zmp = self._predictions(w, hk, ts)
        t_end = time.perf_counter()
        return ControlOutput(
            q_ref=self.q_ref.copy(), qdot_ref=self.qdot_ref.copy(), joint_acceleration=u.copy(),
            qp_status=result.status.value, qp_ok=result.found, region=region,
            mpc_time_s=t_solve - t0, solve_time_s=result.solve_time_s, com=com_filtered,
            com_velocity=com_vel_filtered,
            predicted_com=predicted_com, predicted_zmp=predicted_zmp,
            timings={"kinematics_s": t_kin - t0, "build_s": t_build - t_kin,
                     "solve_s": t_solve - t_build, "total_s": t_end - t0},
        )  # fmt: skip

    # ------------------------------------------------------------ pieces
    def _task_state(self, kin0, q, v, t, com, com_vel) -> TaskState:
        C = self.C
        times0 = t + self._offsets0  # t_{k+j}, j = 0..C
        times = times0[1:]
        plan = self._plan
        position, yaw = feet_pose_reference(plan, times0)
        # Torso yaw reference (the mean of the feet yaws, as torso_yaw_reference) and the
        # soles' and torso's references relative to t_k, in one pass.
        torso_yaw = np.empty(C + 1)
        foot_reference, torso_reference = np.empty((C, 2, 6)), np.empty((C, 3))
        _pose_references(position, yaw, torso_yaw, foot_reference, torso_reference)

        foot_pose = np.empty((2, 6))
        foot_velocity = np.empty((2, 6))
        frames = kin0.frames
        for s, name in enumerate(desc.SOLE_FRAMES):
            fk = frames[name]
            foot_pose[s, :3] = fk.position
            # Orientation coordinates: rotation vector w.r.t. the reference at t_k.
            foot_pose[s, 3:] = _log3(fk.rotation @ _yaw_rotation(yaw[s, 0]).T)
            foot_velocity[s] = fk.jacobian @ v

        tk = frames[desc.TORSO_FRAME]
        torso_pose = _log3(tk.rotation @ _yaw_rotation(torso_yaw[0]).T)
        momentum_reference = self._turning_momentum(kin0, q, torso_yaw[1:] - torso_yaw[:-1])

        # "interval": a sole is held still over every sampling interval it is in contact at
        # either end of, ṗ^j = 0 where the plan has contact at t_{k+j} or t_{k+j−1}, so that
        # it never starts lifting while the ZMP box of sample j−1 still relies on it.
        # "sample": ṗ^j = 0 where it has contact at t_{k+j}, as (17) is written.
        # A contact phase is closed: a sole is at rest at the instants it lands and lifts
        # off, so a sample on a lift-off holds it too (the plan reads that instant as the
        # swing's first).
        # (One query of the plan for all the instants: t_{k+j}, just before, and t_{k+j−1}.)
        interval = self.config.contact_sampling == "interval"
        n_queries = 3 if interval else 2
        queries = self._contact_queries[:n_queries]
        np.add(times, self._contact_shifts[:n_queries], out=queries)
        instants = queries.reshape(-1)
        flags = plan.contact_flags(instants).reshape(-1, C, 2)
        contact = flags[0] | flags[1]
        if interval:
            contact = contact | flags[2]
        if self.config.double_support_contact == "support":
            flags = plan.support_flags(instants).reshape(-1, C, 2)
            support = flags[0] | flags[1]
            if interval:
                support = support | flags[2]
            contact &= support
        # Touch-down pending: the sole is more than AIRBORNE_M above its reference now.
        airborne = foot_pose[:, 2] - position[:, 0, 2] > self.AIRBORNE_M
        # A sole held by (17) while rolled or pitched on an edge stays there (17 only zeroes
        # its velocity): land it again, keeping its horizontal position and yaw.
        limit = self.config.relanding_tilt_rad
        if limit > 0.0:
            tilt = np.abs(foot_pose[:, 3:5]).max(axis=1)
            tilted = (tilt > limit) & contact[0] & ~airborne
            airborne = airborne | tilted
        else:
            tilted = np.zeros(2, dtype=bool)
        sample = self.preview(plan, t)
        # Moving-box bounds (eq. 12) as (2, P) rows x, y: the box around its centre.
        half, centre = self._half_box(plan), sample.centre.T
        zmp_min, zmp_max = np.empty(centre.shape), np.empty(centre.shape)  # C-ordered rows
        np.subtract(centre, half, out=zmp_min)
        np.add(centre, half, out=zmp_max)
        # f̃^j, j = 1..C: tail x̃_u^{k+j+C} and the boxes over samples j..j+C−1.
        windows = centre[:, self._windows]  # (2, C, C)
        f_centre = self.maps.centre_of_boxes(sample.tails[1:].T, windows)  # (2, C)
        self._region_inputs = (sample.tails[0], zmp_min[:, :C], zmp_max[:, :C])
        return TaskState(
            com=com, com_velocity=com_vel, angular_momentum=kin0.momentum[3:],
            foot_pose=foot_pose, foot_velocity=foot_velocity, foot_reference=foot_reference,
            torso_pose=torso_pose, torso_velocity=tk.jacobian[3:] @ v,
            torso_reference=torso_reference, joint_position=q[7:], joint_velocity=v[6:],
            joint_reference=self.q_joint_reference, com_height=self.config.com_height,
            contact=contact, airborne=airborne, tilted=tilted, zmp_min=zmp_min[:, :C],
            zmp_max=zmp_max[:, :C],
            zmp_centre=sample.centre[:C].T, dcm_tail=sample.tails[0], f_centre=f_centre,
            angular_momentum_reference=momentum_reference,
        )  # fmt: skip

    @staticmethod
    def _half_box(plan: FootstepPlan) -> np.ndarray:
        """``(2, 1)`` half size of the plan's moving ZMP box (x, y) [m]."""
        box = plan.config.zmp_box_m
        return np.array([[0.5 * box[0]], [0.5 * box[1]]])

    def _turning_momentum(self, kin0, q, yaw_steps: np.ndarray) -> np.ndarray | None:
        """``l_d^j``: the vertical angular momentum of the whole body turning, as one rigid
        body about the vertical through its CoM, at the torso yaw reference's rate
        ``ψ̇^j = (ψ^j − ψ^{j−1}) / δ_t`` (``yaw_steps``: the ``C`` differences); None when
        the plan does not turn over the horizon (no step above
        :attr:`STRAIGHT_YAW_STEP_RAD`), and the cost is then the paper's exactly.

        The paper regulates ``l`` to zero (W_l = diag(1e-4, 1e-4, 1)): on its straight
        gaits the arm swing emerges from it. A turn needs ``l_z = I_zz ψ̇``, which a zero
        reference resists with the chest and arms counter-rotating until the hips reach
        their limits (0.3 rad/s in place: a fall at 10.3 s; docs/deviations.md). ``I_zz ψ̇``
        is ``A_l ν`` of the rigid motion ``ν`` turning the base at ``ψ̇`` about that axis.
        """
        if np.abs(yaw_steps).max() < self.STRAIGHT_YAW_STEP_RAD:
            return None
        turn = rigid_turn_velocity(q, kin0.com)
        reference = np.zeros((self.C, 3))
        reference[:, 2] = (kin0.centroidal_matrix[5] @ turn) * yaw_steps / self.config.delta_t
        return reference

    def _region(self, ts: TaskState, com, com_vel, f_model=None) -> FeasibilityRegion:
        tail, zmin, zmax = self._region_inputs
        lower, upper = self.maps.region(tail, zmin, zmax)
        return FeasibilityRegion(
            lower=lower,
            upper=upper,
            f=self.maps.f(com[:2], com_vel[:2]),
            centre=0.5 * (lower + upper),
            f_model=f_model,
        )

    def _predictions(self, w, hk, ts):
        """CoM and ZMP over the horizon from the linear prediction models (eq. 7, 10)."""
        C = self.C
        # The QP's ZMP model: 1/η² and 1/(m g), or eq. (6) about the auxiliary trajectory.
        M, inv_mg = self.qp.zmp_coefficients(hk)
        com, zmp = np.empty((C + 1, 3)), np.empty((C, 2))
        _predict_com_zmp(
            hk.com_jacobian, hk.com_drift, hk.momentum_jacobian, hk.momentum_drift, w, ts.com,
            ts.com_velocity, self.config.delta_t, -np.diag(M), self.qp.inv_mg_samples(inv_mg),
            com, zmp,
        )  # fmt: skip
        return com, zmp


@numba.njit(cache=True)
def _pose_references(
    position, yaw, torso_yaw, foot_reference, torso_reference
):  # fmt: skip  # pragma: no cover - compiled
    """The pose references of the tick from the feet's, sample by sample.

    Args:
        position: ``(2, C + 1, 3)`` feet reference positions at ``t_{k+j}``, j = 0..C;
            yaw: ``(2, C + 1)`` their yaws (:func:`feet_pose_reference`).
        torso_yaw: ``(C + 1,)`` output, the torso yaw reference ``ψ^j``: the mean of the
            feet yaws, ``ψ_l + wrap(ψ_r − ψ_l) / 2`` (``wrap_angle``: to ``[−π, π)``).
        foot_reference: ``(C, 2, 6)`` output, the soles' reference poses at j = 1..C, their
            position and their yaw relative to that at ``t_k`` (roll and pitch 0).
        torso_reference: ``(C, 3)`` output, the torso's orientation reference at j = 1..C,
            its yaw relative to that at ``t_k``.
    """
    C = foot_reference.shape[0]
    for j in range(C + 1):
        turn = (yaw[1, j] - yaw[0, j] + np.pi) % (2.0 * np.pi) - np.pi
        torso_yaw[j] = yaw[0, j] + 0.5 * turn
    for j in range(C):
        for s in range(2):
            for a in range(3):
                foot_reference[j, s, a] = position[s, j + 1, a]
            foot_reference[j, s, 3] = 0.0
            foot_reference[j, s, 4] = 0.0
            foot_reference[j, s, 5] = yaw[s, j + 1] - yaw[s, 0]
        torso_reference[j, 0] = 0.0
        torso_reference[j, 1] = 0.0
        torso_reference[j, 2] = torso_yaw[j + 1] - torso_yaw[0]


@numba.njit(cache=True)
def _predict_com_zmp(
    com_jacobian, com_drift, momentum_jacobian, momentum_drift, w, com0, vel0, dt, height,
    inv_mg, com, zmp,
):  # fmt: skip  # pragma: no cover - compiled
    """CoM ``(C + 1, 3)`` and ZMP ``(C, 2)`` over the horizon for the accelerations ``w``.

    ``p̈^i = J_c^i ν̇^i + J̇_c ν̄^i``, then eq. (7) sample by sample; the ZMP of eq. (10)
    ``x_z = x_c − h_i ẍ_c − l̇_y / (m g)``, ``y_z = y_c − h_i ÿ_c + l̇_x / (m g)`` with
    ``h_i = 1/η²`` (or ``z̄_i / (g + z̄̈_i)``) and ``l̇ = A_l^i ν̇^i + Ȧ_l ν̄^i``.
    """
    C, nv = w.shape
    vel = np.empty(3)
    acc = np.empty(3)
    ldot = np.empty(2)
    for a in range(3):
        com[0, a] = com0[a]
        vel[a] = vel0[a]
    for i in range(C):
        for a in range(3):
            s = com_drift[i, a]
            for k in range(nv):
                s += com_jacobian[i, a, k] * w[i, k]
            acc[a] = s
        for a in range(2):
            s = momentum_drift[i, a]
            for k in range(nv):
                s += momentum_jacobian[i, a, k] * w[i, k]
            ldot[a] = s
        zmp[i, 0] = com[i, 0] - height[i] * acc[0] - inv_mg[i] * ldot[1]
        zmp[i, 1] = com[i, 1] - height[i] * acc[1] + inv_mg[i] * ldot[0]
        for a in range(3):
            com[i + 1, a] = com[i, a] + dt * vel[a] + 0.5 * dt * dt * acc[a]
            vel[a] += dt * acc[a]
