"""One evaluation scenario: a gait, a controller, an optional push, run in closed loop.

:func:`run_scenario` drives :class:`~jis_gym.sim.simulator.Simulator` and a controller at
the simulator's control rate (100 Hz) until the footstep plan has ended plus
``settle_after_s`` (1 s), or until a fall: CoM below 0.5 m, torso tilted more than 45°,
a robot geom other than the soles touching the floor, or the simulation diverging.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from jis_gym.evaluation.controllers import check_controller_name, make_controller
from jis_gym.evaluation.metrics import (
    ScenarioLog,
    compute_metrics,
    convex_hull,
    point_in_convex_polygon,
)

if TYPE_CHECKING:
    from jis_gym.evaluation.controllers import Controller
    from jis_gym.gait.footsteps import FootstepPlan
    from jis_gym.sim.simulator import Measurement, Simulator
    from jis_gym.sim.world import WorldConfig

__all__ = [
    "FALL_COM_HEIGHT_M",
    "FALL_TILT_DEG",
    "ScenarioConfig",
    "ScenarioResult",
    "ClosedLoopStart",
    "PUSH_START_STATES",
    "plan_for",
    "push_on_model",
    "run_scenario",
    "start_closed_loop",
    "json_safe",
]


def json_safe(x: Any) -> Any:
    """``x`` as strict JSON data: numpy scalars as Python numbers, tuples as lists, dict keys
    as strings, and NaN or infinite floats as None (null), which ``json.dumps`` would
    otherwise write as the non-standard ``NaN`` / ``Infinity`` tokens that strict readers
    (JavaScript, most JSON tools) refuse. The log's ZMP is NaN on ticks without contact."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


FALL_COM_HEIGHT_M = 0.5
FALL_TILT_DEG = 45.0
TRACKING_MODES = ("feasibility", "zmp")


#: What the resolved settings of :meth:`ScenarioConfig.key` were in the first results files.
_RESOLVED_AS_FIRST_RUN: dict[str, Any] = {
    "first_support": "right", "swing_time_law": "linear", "stop_step_fraction": 1.0,
    "touchdown": False,
    "contact_sampling": "interval", "relanding_tilt_rad": 0.0, "zmp_height": "constant",
}  # fmt: skip


#: ScenarioConfig's numeric overrides of the setup's world (None: the setup's).
_NUMERIC_OVERRIDES: tuple[str, ...] = ("friction", "contact_time_constant_s", "physics_dt_s")
#: All of its world overrides; a run's identity holds those that are set.
_WORLD_OVERRIDES: tuple[str, ...] = (*_NUMERIC_OVERRIDES, "contact")


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """Settings of one closed-loop run (validated; ``ValueError`` names the field).

    Attributes:
        gait: gait preset name (:data:`jis_gym.gait.config.GAIT_PRESETS`).
        num_steps: number of footsteps; None keeps the preset's.
        velocity_mps: forward speed overriding the preset's; None keeps it.
        controller: registered controller name (:func:`make_controller`).
        tracking: MPC tracking mode override, ``"feasibility"`` or ``"zmp"``.
        joint_limits: MPC joint-limit constraints on/off.
        push_force_n: push magnitude [N]; 0 means no push.
        push_angle_deg: direction the push comes from (0 front, 90 left) [deg].
        push_time_s: push start [s]; push_duration_s: its duration [s].
        setup: how the loop is closed, ``"servo"`` (default) or ``"paper"``
            (:data:`jis_gym.setups.LOOP_SETUPS`).
        swing_time_law: ``GaitConfig.swing_time_law`` override, ``"linear"`` (the paper) or
            ``"quintic"``; None keeps the preset's (linear).
        stop_step_fraction: ``GaitConfig.stop_step_fraction`` override in [0, 1], the last
            advancing step's length over a full step's; None keeps the preset's (0.5, as
            the reference implementation; results before it were run with 1.0).
        touchdown: ``MPCConfig.touchdown_constraint`` override (the contact condition (2)
            at a support phase's first sample); None keeps the setup's (on in ``"paper"``).
        contact_sampling: ``MPCConfig.contact_sampling`` override, ``"interval"`` or
            ``"sample"`` (the contact constraint (17) as written); None keeps the setup's
            (``"sample"`` in ``"paper"``, ``"interval"`` in ``"servo"``).
        relanding_tilt_rad: ``MPCConfig.relanding_tilt_rad`` override [rad] in [0, 0.2]
            (0: off); None keeps the setup's.
        zmp_height: ``MPCConfig.zmp_height`` override, ``"constant"`` (eq. 10) or
            ``"auxiliary"`` (eq. 6 about the auxiliary trajectory); None keeps the setup's.
        friction: sole-floor friction coefficient override, in [0.1, 3]; None keeps the
            setup's world (``WorldConfig.friction``, 1.0).
        contact_time_constant_s: floor contact time constant override [s] (MuJoCo ``solref``,
            damping ratio kept), at least two physics steps; None keeps the setup's (0.01).
        contact: ``WorldConfig.contact`` override, ``"soft"`` (MuJoCo's contacts) or
            ``"rigid"`` (rigid sole contacts, as DART's in the paper's simulation; with the
            ``"paper"`` setup only); None keeps the setup's (soft).
        physics_dt_s: physics step override [s] (up to 5 ms, 10 ms with rigid contacts);
            None keeps the setup's.
        step_adaptation: adapt the next footstep and its timing when ``f`` leaves the
            feasibility region (``MPCConfig.step_adaptation``, :mod:`jis_gym.mpc.adaptation`;
            not in the paper's experiments; ``jis`` controller only).
        max_duration_s: cap on the simulated time [s]; None: plan end + settle_after_s.
        settle_after_s: simulated time after the plan's end [s].
        name: label; derived from the settings when empty.
    """

    gait: str = "standard"
    num_steps: int | None = None
    velocity_mps: float | None = None
    controller: str = "jis"
    tracking: str = "feasibility"
    joint_limits: bool = True
    push_force_n: float = 0.0
    push_angle_deg: float = 0.0
    push_time_s: float = 3.0
    push_duration_s: float = 0.1
    setup: str = "servo"
    swing_time_law: str | None = None
    stop_step_fraction: float | None = None
    touchdown: bool | None = None
    contact_sampling: str | None = None
    relanding_tilt_rad: float | None = None
    zmp_height: str | None = None
    friction: float | None = None
    contact_time_constant_s: float | None = None
    contact: str | None = None
    physics_dt_s: float | None = None
    step_adaptation: bool = False
    max_duration_s: float | None = None
    settle_after_s: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        from jis_gym.gait.config import GAIT_PRESETS

        if self.gait not in GAIT_PRESETS:
            valid = ", ".join(repr(k) for k in GAIT_PRESETS)
            raise ValueError(f"gait: unknown preset {self.gait!r}; valid names: {valid}")
        if self.num_steps is not None and not (
            isinstance(self.num_steps, int) and not isinstance(self.num_steps, bool)
            and 1 <= self.num_steps <= 1000
        ):  # fmt: skip
            raise ValueError(f"num_steps must be an integer in [1, 1000] or None, got "
                             f"{self.num_steps!r}")  # fmt: skip
        if self.velocity_mps is not None and not (
            _is_number(self.velocity_mps) and -1.0 <= self.velocity_mps <= 1.0
        ):
            raise ValueError(
                f"velocity_mps must be in [-1, 1] m/s or None, got {self.velocity_mps!r}"
            )
        if not isinstance(self.controller, str):
            raise ValueError(f"controller must be a string, got {self.controller!r}")
        check_controller_name(self.controller, "controller")
        if self.tracking not in TRACKING_MODES:
            raise ValueError(f"tracking must be one of {TRACKING_MODES}, got {self.tracking!r}")
        if not isinstance(self.joint_limits, bool):
            raise ValueError(f"joint_limits must be a bool, got {self.joint_limits!r}")
        if not (_is_number(self.push_force_n) and 0 <= self.push_force_n <= 5000):
            raise ValueError(f"push_force_n must be in [0, 5000] N, got {self.push_force_n!r}")
        if not _is_number(self.push_angle_deg):
            raise ValueError(f"push_angle_deg must be a finite number, got {self.push_angle_deg!r}")
        if not (_is_number(self.push_time_s) and self.push_time_s >= 0):
            raise ValueError(f"push_time_s must be >= 0 s, got {self.push_time_s!r}")
        if not (_is_number(self.push_duration_s) and 0 < self.push_duration_s <= 10):
            raise ValueError(f"push_duration_s must be in (0, 10] s, got {self.push_duration_s!r}")
        from jis_gym.setups import loop_setup

        loop_setup(self.setup)
        if self.swing_time_law not in (None, "linear", "quintic"):
            raise ValueError(
                f"swing_time_law must be 'linear', 'quintic' or None, got {self.swing_time_law!r}"
            )
        if self.touchdown is not None and not isinstance(self.touchdown, bool):
            raise ValueError(f"touchdown must be a bool or None, got {self.touchdown!r}")
        from jis_gym.mpc.config import CONTACT_SAMPLINGS

        if self.contact_sampling is not None and self.contact_sampling not in CONTACT_SAMPLINGS:
            raise ValueError(
                f"contact_sampling must be one of {CONTACT_SAMPLINGS}, got "
                f"{self.contact_sampling!r}"
            )
        if self.relanding_tilt_rad is not None and not (
            _is_number(self.relanding_tilt_rad) and 0.0 <= self.relanding_tilt_rad <= 0.2
        ):
            raise ValueError(
                f"relanding_tilt_rad must be in [0, 0.2] rad or None, got "
                f"{self.relanding_tilt_rad!r}"
            )
        from jis_gym.mpc.config import ZMP_HEIGHTS

        if self.zmp_height is not None and self.zmp_height not in ZMP_HEIGHTS:
            raise ValueError(
                f"zmp_height must be one of {ZMP_HEIGHTS} or None, got {self.zmp_height!r}"
            )
        for name in _NUMERIC_OVERRIDES:
            value = getattr(self, name)
            if value is not None and not _is_number(value):
                raise ValueError(f"{name} must be a finite number or None, got {value!r}")
        try:
            self.world_config()
        except ValueError as exc:  # WorldConfig names its own fields; name ours
            raise ValueError(
                f"friction / contact_time_constant_s / contact / physics_dt_s (setup "
                f"{self.setup!r}): {exc}"
            ) from None
        if not isinstance(self.step_adaptation, bool):
            raise ValueError(f"step_adaptation must be a bool, got {self.step_adaptation!r}")
        if self.step_adaptation and self.controller != "jis":
            raise ValueError(
                f"step_adaptation: implemented for the 'jis' controller, not {self.controller!r}"
            )
        if self.max_duration_s is not None and not (
            _is_number(self.max_duration_s) and self.max_duration_s > 0
        ):
            raise ValueError(f"max_duration_s must be > 0 s or None, got {self.max_duration_s!r}")
        if not (_is_number(self.settle_after_s) and 0 <= self.settle_after_s <= 60):
            raise ValueError(f"settle_after_s must be in [0, 60] s, got {self.settle_after_s!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        self.gait_config()  # the combined gait overrides must be valid too

    # ----------------------------------------------------------------- derived
    @property
    def label(self) -> str:
        if self.name:
            return self.name
        parts = [self.gait, self.controller]
        if self.tracking != "feasibility":
            parts.append(f"track-{self.tracking}")
        if not self.joint_limits:
            parts.append("no-joint-limits")
        if self.push_force_n > 0:
            parts.append(f"push{self.push_force_n:g}N@{self.push_angle_deg:g}deg")
        if self.setup != "servo":
            parts.append(f"{self.setup}-setup")
        if self.swing_time_law is not None:
            parts.append(f"{self.swing_time_law}-swing")
        if self.stop_step_fraction is not None:
            parts.append(f"stop-step{self.stop_step_fraction:g}")
        if self.touchdown is not None:
            parts.append(f"touchdown-{'on' if self.touchdown else 'off'}")
        if self.contact_sampling is not None:
            parts.append(f"contact-{self.contact_sampling}")
        if self.relanding_tilt_rad is not None:
            parts.append(f"reland{self.relanding_tilt_rad:g}rad")
        if self.zmp_height is not None:
            parts.append(f"zmp-height-{self.zmp_height}")
        if self.friction is not None:
            parts.append(f"friction{self.friction:g}")
        if self.contact_time_constant_s is not None:
            parts.append(f"contact-tc{self.contact_time_constant_s * 1e3:g}ms")
        if self.contact is not None:
            parts.append(f"{self.contact}-contact")
        if self.physics_dt_s is not None:
            parts.append(f"physics{self.physics_dt_s * 1e3:g}ms")
        if self.step_adaptation:
            parts.append("adapt-steps")
        return "/".join(parts)

    def gait_config(self):
        from jis_gym.gait.config import gait_preset

        overrides: dict[str, Any] = {}
        if self.num_steps is not None:
            overrides["num_steps"] = self.num_steps
        if self.velocity_mps is not None:
            overrides["velocity_mps"] = float(self.velocity_mps)
        if self.swing_time_law is not None:
            overrides["swing_time_law"] = self.swing_time_law
        if self.stop_step_fraction is not None:
            overrides["stop_step_fraction"] = self.stop_step_fraction
        try:
            return gait_preset(self.gait, **overrides)
        except ValueError as exc:
            raise ValueError(f"gait overrides: {exc}") from None

    def mpc_config(self):
        from jis_gym.setups import loop_setup

        extra = {} if self.touchdown is None else {"touchdown_constraint": self.touchdown}
        if self.relanding_tilt_rad is not None:
            extra["relanding_tilt_rad"] = float(self.relanding_tilt_rad)
        if self.contact_sampling is not None:
            extra["contact_sampling"] = self.contact_sampling
        if self.zmp_height is not None:
            extra["zmp_height"] = self.zmp_height
        if self.step_adaptation:
            from jis_gym.mpc.adaptation import StepAdaptationConfig

            extra["step_adaptation"] = StepAdaptationConfig()
        return loop_setup(self.setup).mpc_config(
            tracking=self.tracking, joint_limits=self.joint_limits,
            com_height=self.gait_config().com_height_m, **extra,
        )  # fmt: skip

    def world_config(self) -> WorldConfig:
        """The setup's simulated world with this run's overrides (floor, contact model, step)."""
        from jis_gym.setups import loop_setup

        world = loop_setup(self.setup).world
        overrides: dict[str, Any] = {}
        if self.friction is not None:
            overrides["friction"] = float(self.friction)
        if self.contact_time_constant_s is not None:
            damping = world.contact_solref[1]
            overrides["contact_solref"] = (float(self.contact_time_constant_s), damping)
        if self.contact is not None:
            overrides["contact"] = self.contact
        if self.physics_dt_s is not None:
            overrides["physics_dt_s"] = float(self.physics_dt_s)
        return dataclasses.replace(world, **overrides) if overrides else world

    def push(self):
        from jis_gym.sim.simulator import Push

        if self.push_force_n <= 0:
            return None
        return Push(
            angle_deg=float(self.push_angle_deg), magnitude_n=float(self.push_force_n),
            start_s=float(self.push_time_s), duration_s=float(self.push_duration_s),
        )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScenarioConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown ScenarioConfig fields: {sorted(unknown)}")
        return cls(**data)

    def key(self) -> str:
        """Stable hash of the settings (16 hex digits): the identity of a run."""
        d = self.to_dict()
        d.pop("name")
        # Settings added later are part of the identity only when they are not the default,
        # so that results files written before them still resume.
        if d["setup"] == "servo":
            d.pop("setup")
        for name in _WORLD_OVERRIDES:
            if d[name] is None:
                d.pop(name)
        if not d["step_adaptation"]:
            d.pop("step_adaptation")
        # Overrides count through what they resolve to, not as given: what the gait and the
        # loop settings resolve to (preset, setup or override) is part of the identity where
        # it differs from what the first results were run with. Those results still resume;
        # results of a default that has changed since (the push gait's first support foot,
        # the paper setup's touch-down rows, contact sampling and re-landing) do not.
        for name in _RESOLVED_AS_FIRST_RUN:
            d.pop(name, None)
        gait, mpc = self.gait_config(), self.mpc_config()
        resolved = {
            "first_support": gait.first_support, "swing_time_law": gait.swing_time_law,
            "stop_step_fraction": gait.stop_step_fraction,
            "touchdown": mpc.touchdown_constraint, "contact_sampling": mpc.contact_sampling,
            "relanding_tilt_rad": mpc.relanding_tilt_rad, "zmp_height": mpc.zmp_height,
        }  # fmt: skip
        for name, value in resolved.items():
            if value != _RESOLVED_AS_FIRST_RUN[name]:
                d[name] = value
        for k, v in d.items():  # 30 and 30.0 are the same setting
            if isinstance(v, int) and not isinstance(v, bool) and k != "num_steps":
                d[k] = float(v)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class ScenarioResult:
    """Outcome of :func:`run_scenario`.

    Attributes:
        config: the settings; metrics: see :func:`compute_metrics`; log: per tick;
        footsteps: the planned footprints (dicts with foot, position, yaw, t_start,
        t_land); timings: controller timing breakdown medians [s].
    """

    config: ScenarioConfig
    metrics: dict[str, Any]
    log: ScenarioLog
    footsteps: list[dict[str, Any]]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])

    def to_dict(self, *, include_log: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {
            "config": self.config.to_dict(), "key": self.config.key(),
            "metrics": self.metrics, "footsteps": self.footsteps, "timings": self.timings,
        }  # fmt: skip
        if include_log:
            d["log"] = self.log.to_dict()
        return d

    def save_json(self, path: str | Path, *, include_log: bool = True) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = json_safe(self.to_dict(include_log=include_log))
        path.write_text(json.dumps(data, indent=1, allow_nan=False))
        return path


def _footstep_dicts(plan) -> list[dict[str, Any]]:
    return [
        {"index": j, "foot": fs.foot, "position": list(fs.position), "yaw": fs.yaw,
         "t_start": fs.t_start, "t_land": fs.t_land}
        for j, fs in enumerate(plan.footsteps)
    ]  # fmt: skip


def _yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


class _SoleGeometry:
    """Corners of the sole boxes' bottom faces in the world, from the MuJoCo state."""

    def __init__(self, sim) -> None:
        from jis_gym.robot import description as desc

        self.sim = sim
        self.ids = [sim.model.geom(n).id for n in desc.SOLE_GEOMS]
        self.torso = sim.model.body(desc.TORSO_FRAME).id
        signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
        self.local = []
        for g in self.ids:
            sx, sy, sz = sim.model.geom_size[g]
            self.local.append(np.column_stack([signs[:, 0] * sx, signs[:, 1] * sy,
                                               np.full(4, -sz)]))  # fmt: skip

    def corners(self, side: int) -> np.ndarray:
        g = self.ids[side]
        R = self.sim.data.geom_xmat[g].reshape(3, 3)
        return (self.sim.data.geom_xpos[g] + self.local[side] @ R.T)[:, :2]

    def torso_rotation(self) -> np.ndarray:
        return self.sim.data.xmat[self.torso].reshape(3, 3).copy()


def plan_for(config: ScenarioConfig, measurement: Measurement) -> FootstepPlan:
    """The footstep plan of ``config``'s gait, starting from the measured soles."""
    from jis_gym.gait.footsteps import plan_from_velocity

    m = measurement
    left = (*m.sole_positions[0, :2], _yaw(m.sole_rotations[0]))
    right = (*m.sole_positions[1, :2], _yaw(m.sole_rotations[1]))
    return plan_from_velocity(
        config.gait_config(), left, right, sole_height_m=float(np.mean(m.sole_positions[:, 2]))
    )


class ClosedLoopStart(NamedTuple):
    """A closed loop ready for its first tick (:func:`start_closed_loop`)."""

    sim: Simulator
    measurement: Measurement
    plan: FootstepPlan
    controller: Controller


def start_closed_loop(config: ScenarioConfig) -> ClosedLoopStart:
    """``config``'s simulated world, its plan from the measured soles and its controller,
    reset on them (no push scheduled: see :meth:`ScenarioConfig.push`)."""
    import jis_gym  # noqa: F401 - headless MUJOCO_GL before mujoco loads
    from jis_gym.sim.simulator import Simulator

    sim = Simulator(config.world_config())
    measurement = sim.measure()
    plan = plan_for(config, measurement)
    controller = make_controller(
        config.controller, mpc_config=config.mpc_config(), control_dt=sim.dt
    )
    controller.reset(measurement, plan)
    return ClosedLoopStart(sim, measurement, plan, controller)


#: Valid ``start`` values of :func:`push_on_model`.
PUSH_START_STATES: tuple[str, ...] = ("model", "mujoco")


def push_on_model(config: ScenarioConfig, start: str = "model") -> float | None:
    """``config``'s push on JIS-MPC's own prediction model, the footstep plan fixed.

    The gait is walked to ``config.push_time_s`` on the prediction model (``start="model"``)
    or in MuJoCo (``"mujoco"``: the measured state then); the push enters the model as the
    rigid-body impulse ``F Δt`` on the torso with the soles in contact held
    (:meth:`RobotModel.impulse_response`), and the MPC runs on its model (its accelerations
    integrated, :attr:`JisMpc.model_state`) to the plan's end + ``settle_after_s``.

    Returns:
        The time [s] of the first failed QP after the push, None if none failed.

    Raises:
        ValueError: for a ``start`` not in :data:`PUSH_START_STATES`, a controller other
            than ``"jis"``, no push, or a push outside the plan.
    """
    if start not in PUSH_START_STATES:
        raise ValueError(f"start must be one of {PUSH_START_STATES}, got {start!r}")
    if config.controller != "jis":
        raise ValueError(
            f"controller must be 'jis' (the model is JIS-MPC's), got {config.controller!r}"
        )
    push = config.push()
    if push is None:
        raise ValueError(f"push_force_n must be > 0 N, got {config.push_force_n}")
    from jis_gym.robot import description as desc

    sim, measurement, plan, controller = start_closed_loop(config)
    if not plan.start_time < push.start_s < plan.end_time:
        raise ValueError(
            f"push_time_s must be within the plan ({plan.start_time:g}, {plan.end_time:g}) s,"
            f" got {push.start_s}"
        )
    mpc, h = controller.mpc, sim.dt
    q, v, t = measurement.q.copy(), measurement.v.copy(), measurement.time_s
    while t < push.start_s - 1e-9:
        if start == "mujoco":
            out = controller.step(measurement)
            measurement = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
            q, v, t = measurement.q.copy(), measurement.v.copy(), measurement.time_s
        else:
            if not mpc.step(q, v, t).qp_ok:
                raise RuntimeError(f"the unpushed gait fails on the model at {t:.2f} s")
            (q, v), t = mpc.model_state, t + h
    in_contact = plan.contact_flags(np.array([t]))[0]
    held = tuple(f for f, c in zip(desc.SOLE_FRAMES, in_contact, strict=True) if c)
    impulse = push.force(push.start_s) * push.duration_s
    v = v + mpc.model.impulse_response(q, impulse, desc.TORSO_FRAME, held)
    while t < plan.end_time + config.settle_after_s:
        if not mpc.step(q, v, t).qp_ok:
            return t
        (q, v), t = mpc.model_state, t + h
    return None


def run_scenario(
    config: ScenarioConfig,
    *,
    video_path: str | Path | None = None,
    progress: bool = False,
    video_fps: float = 30.0,
    video_size: tuple[int, int] = (640, 480),
) -> ScenarioResult:
    """Run ``config`` in closed loop and measure it.

    Args:
        video_path: write an MP4 of the run (tracking camera) there.
        progress: show a tqdm bar over the simulated ticks.

    The controller's own exceptions propagate; a diverging simulation counts as a fall.
    """
    from jis_gym.robot import description as desc
    from jis_gym.sim.simulator import SimulationDiverged

    wall0 = time.perf_counter()
    sim, m, plan, controller = start_closed_loop(config)
    push = config.push()
    if push is not None:
        sim.set_pushes([push])
    t_stop = plan.end_time + config.settle_after_s
    if config.max_duration_s is not None:
        t_stop = min(t_stop, config.max_duration_s)
    n_ticks = max(1, int(round(t_stop / sim.dt)))
    ranges = sim.model.jnt_range[[sim.model.joint(n).id for n in desc.ACTUATED_JOINTS]]
    geometry = _SoleGeometry(sim)

    renderer = writer = None
    if video_path is not None:
        from jis_gym.sim.render import FrameRenderer, VideoWriter

        renderer = FrameRenderer(sim.model, *video_size)
        writer = VideoWriter(video_path, fps=video_fps)
        writer.append(renderer.render(sim.data))
    frames_written = 1

    rows: list[dict[str, Any]] = []
    timing_rows: list[dict[str, float]] = []
    fell_at: float | None = None
    reason: str | None = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_ticks, desc=config.label, unit="tick", leave=False)
    tilt_limit = math.radians(FALL_TILT_DEG)
    try:
        for _ in range(n_ticks):
            t0 = time.perf_counter()
            out = controller.step(m)
            try:
                m = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
            except SimulationDiverged:
                fell_at, reason = sim.time_s, "simulation diverged"
                break
            tick = time.perf_counter() - t0
            timing_rows.append(out.timings)
            hull_pts = [geometry.corners(s) for s in (0, 1) if m.contact[s]]
            if hull_pts:
                hull = convex_hull(np.concatenate(hull_pts))
                inside = point_in_convex_polygon(m.zmp, hull)
            else:
                inside = False
            R = geometry.torso_rotation()
            tilt = math.acos(float(np.clip(R[2, 2], -1.0, 1.0)))
            pitch = math.asin(float(np.clip(-R[2, 0], -1.0, 1.0)))
            rows.append({
                "time": m.time_s, "com": m.com, "zmp": m.zmp, "contact": m.contact,
                "zmp_inside": inside, "sole_positions": m.sole_positions,
                "joints": m.q[7:], "torso_pitch": pitch, "torso_tilt": tilt,
                "qp_ok": out.ok, "qp_status": out.status, "mpc_time": out.compute_time_s,
                "tick_time": tick, "push_force": m.push_force,
            })  # fmt: skip
            if writer is not None and m.time_s * video_fps >= frames_written - 1e-9:
                writer.append(renderer.render(sim.data))
                frames_written += 1
            if bar is not None:
                bar.update(1)
            if m.com[2] < FALL_COM_HEIGHT_M:
                fell_at, reason = m.time_s, f"CoM below {FALL_COM_HEIGHT_M} m"
            elif tilt > tilt_limit:
                fell_at, reason = m.time_s, f"torso tilt above {FALL_TILT_DEG:g} deg"
            elif m.other_contact:
                fell_at, reason = m.time_s, "non-sole contact with the floor"
            if fell_at is not None:
                break
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if renderer is not None:
            renderer.close()

    log = ScenarioLog.from_rows(rows)
    # The plan as executed: a step adaptation (or any other change between ticks) replaces
    # the controller's plan.
    executed = getattr(controller, "plan", None)
    if executed is not None:
        plan = executed
    footsteps = _footstep_dicts(plan)
    # The arm swing of the walk: from the first lift-off to the landing of the last full
    # step. The two stop swings after it (a half step and the closing one) are a transient
    # in which the arms swing further: in the paper setup's standard gait the amplitude is
    # 12.5 deg with them in the window and 8.2 deg without.
    last_full = -3 if plan.num_swings >= 3 else -1
    walk = (float(plan.footsteps[2].t_start), float(plan.footsteps[last_full].t_land))
    if fell_at is not None:
        walk = (walk[0], min(walk[1], fell_at))
    metrics = compute_metrics(
        log, scenario=config.label, footsteps=footsteps, fell_at_s=fell_at,
        fall_reason=reason, joint_lower=ranges[:, 0], joint_upper=ranges[:, 1],
        walk_interval_s=walk, wall_time_s=float(np.sum(log.tick_time)) if len(log) else None,
    )  # fmt: skip
    metrics["wall_time_s"] = time.perf_counter() - wall0
    metrics["plan_end_s"] = float(plan.end_time)
    metrics["completed_plan"] = fell_at is None and metrics["duration_s"] >= plan.end_time - 1e-9
    if hasattr(controller, "qp_failures"):
        metrics["qp_failures"] = int(controller.qp_failures)
    if config.step_adaptation:
        metrics["step_adaptations"] = int(controller.step_adaptations)
    if video_path is not None:
        metrics["video"] = str(video_path)
    timings: dict[str, float] = {}
    if timing_rows:
        for k in timing_rows[0]:
            vals = [r[k] for r in timing_rows if k in r]
            timings[f"{k}_median"] = float(np.median(vals))
    return ScenarioResult(
        config=config, metrics=metrics, log=log, footsteps=footsteps, timings=timings
    )
