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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from jis_gym.config import changed_fields, replace_nested
from jis_gym.evaluation.controllers import check_controller_name, make_controller
from jis_gym.evaluation.metrics import (
    ScenarioLog,
    compute_metrics,
    convex_hull,
    point_in_convex_polygon,
)
from jis_gym.gait.config import GAIT_NAMES, GaitConfig, GaitName, gait_preset
from jis_gym.loop import FALL_COM_HEIGHT_M, FALL_TILT_DEG
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.kalman import KalmanConfig
from jis_gym.setups import DEFAULT_SETUP, SetupName, loop_setup
from jis_gym.sim.simulator import Push
from jis_gym.sim.world import WorldConfig

if TYPE_CHECKING:
    from jis_gym.evaluation.controllers import Controller
    from jis_gym.gait.footsteps import FootstepPlan
    from jis_gym.sim.simulator import Measurement, Simulator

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




def _same_numbers(x: Any) -> Any:
    """``x`` (JSON data) with every number a float: 30 and 30.0 are the same setting."""
    if isinstance(x, dict):
        return {k: _same_numbers(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_same_numbers(v) for v in x]
    if isinstance(x, int) and not isinstance(x, bool):
        return float(x)
    return x


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """Settings of one closed-loop run: what to walk, with which controller, in which world,
    pushed how (validated; ``ValueError`` names the field).

    The nested settings (``gait_config``, ``mpc``, ``world``) are whole frozen dataclasses,
    resolved on construction. Each may be given as a mapping of changes instead, applied to
    its reference: the gait's preset (:func:`~jis_gym.gait.config.gait_preset`), the setup's
    MPC settings with the gait's CoM height, the setup's world
    (:data:`~jis_gym.setups.LOOP_SETUPS`). So ``ScenarioConfig(gait="long-step",
    mpc={"joint_limits": False})`` is the joint-limit ablation in the paper setup, and
    :meth:`from_dict` of :meth:`to_dict` is the same run.

    Attributes:
        gait: the gait's name (:data:`~jis_gym.gait.config.GAIT_NAMES`).
        setup: how the loop is closed (:data:`~jis_gym.setups.SETUP_NAMES`; default
            ``"paper"``).
        controller: registered controller name (:func:`make_controller`).
        gait_config: the gait's parameters (default: the named gait's).
        mpc: JIS-MPC's settings (default: the setup's, with the gait's CoM height; IS-MPC
            takes its horizons, height and CoM filter from it).
        world: the simulated world (default: the setup's).
        push: a push on the torso, or None.
        policy: with ``controller="jis-policy"``, the path of its policy (``<name>.json`` +
            ``<name>.npz``); None: the shipped policy.
        max_duration_s: cap on the simulated time [s]; None: plan end + settle_after_s.
        settle_after_s: simulated time after the plan's end [s].
        fall_tilt_deg: the torso tilt from the vertical past which the walk has fallen
            [deg], in (0, 180]; 180 leaves the fall to the CoM height and the contacts
            (:func:`jis_gym.loop.fall_reason`). Left out of :meth:`key` at its default, so
            the runs recorded before it existed keep their identity.
        name: label; derived from the settings when empty (:attr:`label`).
    """

    gait: GaitName = "standard"
    setup: SetupName = DEFAULT_SETUP
    controller: str = "jis"
    gait_config: GaitConfig | Mapping[str, Any] = field(default_factory=dict)
    mpc: MPCConfig | Mapping[str, Any] = field(default_factory=dict)
    world: WorldConfig | Mapping[str, Any] = field(default_factory=dict)
    push: Push | None = None
    policy: str | None = None
    max_duration_s: float | None = None
    settle_after_s: float = 1.0
    fall_tilt_deg: float = FALL_TILT_DEG
    name: str = ""

    def __post_init__(self) -> None:
        if self.gait not in GAIT_NAMES:
            valid = ", ".join(repr(k) for k in GAIT_NAMES)
            raise ValueError(f"gait: unknown gait {self.gait!r}; valid names: {valid}")
        setup = loop_setup(self.setup)
        if not isinstance(self.controller, str):
            raise ValueError(f"controller must be a string, got {self.controller!r}")
        check_controller_name(self.controller, "controller")
        if isinstance(self.gait_config, Mapping):
            try:
                gait = gait_preset(self.gait, **self.gait_config)
            except ValueError as exc:
                raise ValueError(f"gait_config: {exc}") from None
            object.__setattr__(self, "gait_config", gait)
        for name, reference in (("mpc", self.reference_mpc()), ("world", setup.world)):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                value = replace_nested(reference, value, path=f"{name}.")
            if not isinstance(value, type(reference)):
                raise ValueError(f"{name} must be a {type(reference).__name__} or a mapping of "
                                 f"its fields, got {type(value).__name__}")  # fmt: skip
            object.__setattr__(self, name, value)
        if self.mpc.com_height != self.gait_config.com_height_m:
            raise ValueError(
                f"mpc.com_height ({self.mpc.com_height} m) must be the gait's CoM height "
                f"gait_config.com_height_m ({self.gait_config.com_height_m} m)"
            )
        if self.push is not None and not isinstance(self.push, Push):
            raise ValueError(f"push must be a Push or None, got {type(self.push).__name__}")
        if self.mpc.step_adaptation is not None and self.controller not in ("jis", "jis-adapt"):
            raise ValueError(
                "mpc.step_adaptation: implemented for the 'jis' and 'jis-adapt' controllers, "
                f"not {self.controller!r}"
            )
        if self.policy is not None:
            if self.controller != "jis-policy":
                raise ValueError(f"policy: only for controller 'jis-policy', not "
                                 f"{self.controller!r}")  # fmt: skip
            if not isinstance(self.policy, str) or not self.policy:
                raise ValueError(f"policy must be a path or None, got {self.policy!r}")
            object.__setattr__(self, "policy", str(self.policy))
        if self.max_duration_s is not None and not (
            _is_number(self.max_duration_s) and self.max_duration_s > 0
        ):
            raise ValueError(f"max_duration_s must be > 0 s or None, got {self.max_duration_s!r}")
        if not (_is_number(self.settle_after_s) and 0 <= self.settle_after_s <= 60):
            raise ValueError(f"settle_after_s must be in [0, 60] s, got {self.settle_after_s!r}")
        if not (_is_number(self.fall_tilt_deg) and 0 < self.fall_tilt_deg <= 180):
            raise ValueError(f"fall_tilt_deg must be in (0, 180] deg, got {self.fall_tilt_deg!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")

    # ----------------------------------------------------------------- derived
    def reference_mpc(self) -> MPCConfig:
        """The setup's MPC settings at the gait's CoM height: what ``mpc`` changes."""
        return loop_setup(self.setup).mpc_config(com_height=self.gait_config.com_height_m)

    def changes(self) -> dict[str, Any]:
        """What this run changes of its references (gait preset, setup), as dotted paths:
        ``{"mpc.joint_limits": False, "world.friction": 0.8}``."""
        out = {}
        for name, reference in (
            ("gait_config", gait_preset(self.gait)), ("mpc", self.reference_mpc()),
            ("world", loop_setup(self.setup).world),
        ):  # fmt: skip
            out.update(changed_fields(getattr(self, name), reference, prefix=f"{name}."))
        if self.fall_tilt_deg != FALL_TILT_DEG:
            out["fall_tilt_deg"] = self.fall_tilt_deg
        return out

    @property
    def label(self) -> str:
        """``name``, or the gait, controller and setup with every change and the push:
        ``"long-step/jis/paper/mpc.joint_limits=False"``."""
        if self.name:
            return self.name
        parts = [self.gait, self.controller, self.setup]
        parts += [f"{k}={v}" for k, v in self.changes().items()]
        if self.push is not None:
            parts.append(f"push{self.push.magnitude_n:g}N@{self.push.angle_deg:g}deg")
        return "/".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Every setting, nested, as JSON-ready data (:meth:`from_dict` reads it back)."""
        return json_safe(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ScenarioConfig:
        """The run :meth:`to_dict` describes (``ValueError`` names an unknown field)."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"ScenarioConfig: unknown field(s) {', '.join(unknown)}; valid "
                             f"fields: {', '.join(names)}")  # fmt: skip
        data = dict(data)
        if isinstance(data.get("push"), Mapping):
            try:
                data["push"] = Push(**data["push"])
            except TypeError as exc:
                raise ValueError(f"push: {exc}") from None
        return cls(**data)

    def key(self) -> str:
        """Stable hash of the settings (16 hex digits): the identity of a run. A
        ``jis-policy`` run includes its policy's :func:`~jis_gym.training.policy.
        policy_digest`, so that a campaign resumed after the policy changed (a new shipped
        one, or a file rewritten in place) runs again instead of reusing the old rows."""
        d = self.to_dict()
        d.pop("name")
        for *parents, leaf, default in _ADDED_SETTINGS:
            holder = d
            for name in parents:
                holder = holder[name]
            if holder[leaf] == default:
                del holder[leaf]
        if self.controller == "jis-policy":
            from jis_gym.training.policy import policy_digest

            d["policy_digest"] = policy_digest(self.policy)
        text = json.dumps(_same_numbers(d), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


#: Settings added after campaigns were recorded, as (path..., default): a run leaves each
#: out of its key at its default, so that the recorded runs keep their keys and a resumed
#: campaign does not run them again.
_ADDED_SETTINGS = (
    ("fall_tilt_deg", FALL_TILT_DEG), ("mpc", "com_filter", "kalman"),
    ("mpc", "kalman", json_safe(dataclasses.asdict(KalmanConfig()))),
)  # fmt: skip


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


def _mean_yaw(yaws) -> float:
    return math.atan2(float(np.mean(np.sin(yaws))), float(np.mean(np.cos(yaws))))


def _heading_metrics(plan: FootstepPlan, sole_yaws: np.ndarray) -> dict[str, float]:
    """The robot's heading at the end of the run, the mean yaw of its soles (the feet side
    by side once the plan has ended), against the plan's, the mean yaw of its last two
    footprints, in degrees; the error wrapped to [-180, 180]."""
    planned, final = _mean_yaw(plan.yaws[-2:]), _mean_yaw(sole_yaws)
    error = math.remainder(final - planned, 2.0 * math.pi)
    return {
        "heading_final_deg": math.degrees(final), "heading_plan_deg": math.degrees(planned),
        "heading_error_deg": math.degrees(error),
    }  # fmt: skip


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

    def yaw(self, side: int) -> float:
        """The sole box's yaw [rad] in the world."""
        return _yaw(self.sim.data.geom_xmat[self.ids[side]].reshape(3, 3))

    def torso_rotation(self) -> np.ndarray:
        return self.sim.data.xmat[self.torso].reshape(3, 3).copy()


def plan_for(config: ScenarioConfig, measurement: Measurement) -> FootstepPlan:
    """The footstep plan of ``config``'s gait, starting from the measured soles."""
    from jis_gym.gait.footsteps import plan_from_velocity

    m = measurement
    left = (*m.sole_positions[0, :2], _yaw(m.sole_rotations[0]))
    right = (*m.sole_positions[1, :2], _yaw(m.sole_rotations[1]))
    return plan_from_velocity(
        config.gait_config, left, right, sole_height_m=float(np.mean(m.sole_positions[:, 2]))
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

    sim = Simulator(config.world)
    measurement = sim.measure()
    plan = plan_for(config, measurement)
    options = {"policy": config.policy} if config.controller == "jis-policy" else {}
    controller = make_controller(
        config.controller, mpc_config=config.mpc, control_dt=sim.dt, **options
    )
    controller.reset(measurement, plan)
    return ClosedLoopStart(sim, measurement, plan, controller)


#: Valid ``start`` values of :func:`push_on_model`.
PUSH_START_STATES: tuple[str, ...] = ("model", "mujoco")


def push_on_model(config: ScenarioConfig, start: str = "model") -> float | None:
    """``config``'s push on JIS-MPC's own prediction model, the footstep plan fixed.

    The gait is walked to ``config.push.start_s`` on the prediction model (``start="model"``)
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
    push = config.push
    if push is None or push.magnitude_n <= 0:
        raise ValueError(f"push must be a push of more than 0 N, got {push}")
    from jis_gym.robot import description as desc

    sim, measurement, plan, controller = start_closed_loop(config)
    if not plan.start_time < push.start_s < plan.end_time:
        raise ValueError(
            f"push.start_s must be within the plan ({plan.start_time:g}, {plan.end_time:g}) s,"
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
    from jis_gym.loop import ClosedLoop
    from jis_gym.robot import description as desc

    wall0 = time.perf_counter()
    sim, m, plan, controller = start_closed_loop(config)
    push = config.push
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
    loop = ClosedLoop(sim, controller, m, fall_tilt_deg=config.fall_tilt_deg)
    try:
        for _ in range(n_ticks):
            t0 = time.perf_counter()
            step = loop.tick()
            out, m = step.output, step.measurement
            if step.end == "diverged":
                fell_at, reason = sim.time_s, f"simulation diverged ({step.detail})"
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
            tilt = step.torso_tilt_rad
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
            if step.end is not None:  # the loop's fall checks (jis_gym.loop.fall_reason)
                fell_at, reason = m.time_s, step.detail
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
    metrics.update(_heading_metrics(plan, np.array([geometry.yaw(0), geometry.yaw(1)])))
    metrics["completed_plan"] = fell_at is None and metrics["duration_s"] >= plan.end_time - 1e-9
    if hasattr(controller, "qp_failures"):
        metrics["qp_failures"] = int(controller.qp_failures)
    if config.mpc.step_adaptation is not None or config.controller in ("jis-adapt", "jis-policy"):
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
