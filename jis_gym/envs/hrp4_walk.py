"""``jis_gym/HRP4Walk-v1``: HRP-4 walking under JIS-MPC, with learned footstep residuals.

The environment composes its parts: the action (:mod:`jis_gym.envs.action`: the residual
on a base planner and the feasibility filter), the observation (:mod:`jis_gym.envs.
observation`), the reward terms (:mod:`jis_gym.envs.reward`) and the random pushes
(:mod:`jis_gym.envs.pushes`) around the closed loop of MPC and simulator.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from jis_gym.config import replace_nested
from jis_gym.envs.action import ActionConfig, AppliedResidual, FootstepResidual
from jis_gym.envs.observation import OBSERVATION_LAYOUT, Observer, rot2, support_of, yaw_of
from jis_gym.envs.pushes import PushDistribution
from jis_gym.envs.reward import (
    REWARD_TERMS,
    RewardWeights,
    action_cost,
    action_rate_cost,
    feasibility_cost,
    outside_cost,
    tracking_cost,
)
from jis_gym.evaluation.controllers import (
    ControllerOutput,
    ResidualController,
    make_controller,
)
from jis_gym.gait.config import (
    GAIT_PRESETS,
    GaitConfig,
    first_support_for,
    gait_preset,
    velocity_gait,
)
from jis_gym.gait.footsteps import FootstepPlan, plan_from_velocity
from jis_gym.loop import ClosedLoop
from jis_gym.mpc.config import MPCConfig
from jis_gym.setups import loop_setup
from jis_gym.sim.simulator import Measurement, Push, Simulator

__all__ = [
    "ActionConfig",
    "DEFAULT_MAX_EPISODE_STEPS",
    "GAIT_OPTIONS",
    "MODES",
    "OBSERVATION_LAYOUT",
    "HRP4WalkEnv",
    "PushDistribution",
    "RewardWeights",
    "StepTimings",
    "viewer_unavailable_reason",
]

#: Valid values of ``mode``.
MODES: tuple[str, ...] = ("residual", "mpc")
#: Valid values of ``gait`` given as a string (a :class:`GaitConfig` is accepted too).
GAIT_OPTIONS: tuple[str, ...] = (*GAIT_PRESETS, "velocity")
#: Valid string values of ``pushes``.
PUSH_OPTIONS: tuple[str, ...] = ("none", "random")
#: Render modes the env implements (``"human"`` needs a display, see
#: :func:`viewer_unavailable_reason`).
RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")
#: Time limit in env steps set in the registry (30 s at the default decision period).
DEFAULT_MAX_EPISODE_STEPS = 300


# ----------------------------------------------------------------------------- options
@dataclass(frozen=True, kw_only=True)
class StepTimings:
    """Wall-clock cost of the last ``reset`` or ``step`` (``HRP4WalkEnv.last_timings``).

    Measured with :func:`time.perf_counter`, so they depend on the machine and its load, not
    on the seed and the actions; that is why they are kept out of ``info`` (see the env
    docstring, *Timings*).

    Attributes:
        mpc_time_s: MPC time [s] summed over the ticks of the call: QP preparation and
            solve (``ControllerOutput.compute_time_s``); 0 for ``reset``.
        qp_solve_time_s: the QP solver alone [s], summed (``ControllerOutput.solve_time_s``).
        wall_time_s: the whole call [s]: MPC, simulator, reward, observation and info (for
            ``reset`` also the construction of the MPC), without ``render_mode="human"``'s
            window update.
        ticks: control ticks run (0 for ``reset``).
    """

    mpc_time_s: float = 0.0
    qp_solve_time_s: float = 0.0
    wall_time_s: float = 0.0
    ticks: int = 0


# ----------------------------------------------------------------------------- helpers
def _choice_error(name: str, value: Any, valid: Sequence[Any]) -> ValueError:
    return ValueError(f"{name} must be one of {list(valid)}, got {value!r}")


def _settings(name: str, value: Any, cls: type) -> Any:
    """``value`` as a ``cls``: None gives the defaults, a mapping changes them field by
    field (:func:`replace_nested`, which names a bad field by its path)."""
    if value is None:
        return cls()
    if isinstance(value, Mapping):
        return replace_nested(cls(), value, path=f"{name}.")
    if not isinstance(value, cls):
        article = "an" if cls.__name__[0] in "AEIOU" else "a"
        raise ValueError(
            f"{name} must be {article} {cls.__name__} or a dict of its fields, got "
            f"{type(value).__name__}"
        )
    return value


def viewer_unavailable_reason(probe: bool = False) -> str | None:
    """Why MuJoCo's interactive viewer (``render_mode="human"``) cannot open here, or ``None``.

    Asked before the viewer is launched because, when GLFW cannot start, the viewer does not
    raise: MuJoCo ends the whole Python process ("ERROR: could not initialize GLFW", exit
    code 1). On Linux and the BSDs GLFW needs an X11 or Wayland display (``DISPLAY`` or
    ``WAYLAND_DISPLAY``); with ``probe`` GLFW is also initialised and terminated again,
    which catches a ``DISPLAY`` that names no reachable server. On Windows and macOS the
    viewer is left to report its own errors (on macOS it raises unless run under
    ``mjpython``).
    """
    if sys.platform in ("win32", "cygwin", "darwin"):
        return None
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"
    if not probe:
        return None
    try:
        import glfw
    except Exception as exc:  # ImportError, or no GLFW shared library
        return f"GLFW is not available: {exc}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ok = glfw.init()
        except Exception as exc:  # glfw.ERROR_REPORTING = "raise"
            return f"GLFW could not be initialised: {exc}"
    if not ok:
        reason = "; ".join(str(w.message) for w in caught) or "no reason given"
        return f"GLFW could not be initialised: {reason}"
    glfw.terminate()
    return None


# ----------------------------------------------------------------------------- the env
class HRP4WalkEnv(gym.Env, EzPickle):
    r"""HRP-4 walking in MuJoCo under Joint-Level IS-MPC; the agent adjusts footsteps.

    ## Description

    A whole-body MPC (JIS-MPC, :class:`jis_gym.mpc.controller.JisMpc`) makes the simulated
    HRP-4 (:class:`jis_gym.sim.simulator.Simulator`, controlled at 100 Hz) walk along a
    footstep plan built from a velocity command (:func:`jis_gym.gait.plan_from_velocity`).
    By default the loop is closed as in the paper's simulation (``setup="paper"``, see
    :mod:`jis_gym.setups`): joints that realise the MPC's accelerations, and the MPC started
    every tick from the measured state; ``setup="servo"`` puts the real robot's position
    servos in between.
    In ``mode="residual"`` the agent redirects the swing in progress: where and when it
    lands, as a residual on a base planner (the nominal plan, or the analytic
    feasibility-driven adaptation's), behind a filter that keeps the MPC feasible, e.g. to
    recover from random pushes on the torso. In ``mode="mpc"`` the action is ignored and
    the plan is executed as planned (with ``controller={"step_adaptation": {}}``: as the
    analytic adaptation changes it): the model-based baselines, with exactly the same
    observations, rewards and episode ends.

    Every env step runs the closed loop (one MPC tick + one simulator tick of 0.01 s) for
    ``decision_period`` seconds (default 0.1 s, the MPC's sampling time), or until the next
    footstep touches down (``decision_period="footstep"``). :attr:`dt` is the length of one
    step (for ``"footstep"``: the gait's nominal step), :attr:`control_dt` the tick's.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, ``n = 3`` (``action.adjusted_steps=1``) or 5:
    ``(a_x, a_y, a_τ[, a_x2, a_y2])``, see :class:`jis_gym.envs.action.ActionConfig`. The
    footprint of the swing in progress (in double support: of the next swing) and every
    later one shift by ``(a_x, a_y) · max_shift_m`` in the stance footprint's frame, and the
    touch-down comes ``a_τ · max_retiming_s`` earlier (negative: later), within the bounds
    the swing allows (a swing of at least ``min_swing_s``, nothing closer than ``freeze_s``
    to the touch-down, the kinematic box of the step). The residual is on ``action.base``
    (``"adaptation"`` by default, or ``"nominal"``), re-applied every tick, absolute (not
    cumulative) and held until its footprint lands. The feasibility filter (on by default)
    maps a request that would put ``f`` outside ``F`` to the nearest one that does not.
    With ``action.authority="feasibility"`` the action is scaled by an authority in [0, 1]
    that rises as ``f`` nears the edge of ``F`` (``info["residual_authority"]``).
    ``info["residual_requested"]`` and ``info["residual_applied"]`` report both, as
    ``(dx, dy, Δ, dx2, dy2)`` [m, m, s, m, m]. Redirected swings re-plan from where their
    reference is, so the reference never jumps. Out-of-range values are clipped to [-1, 1];
    NaN, inf or a wrong shape raise ``ValueError``. In ``mode="mpc"`` the action may be
    ``None``.

    ## Observation Space

    ``Box(low, high, (N,), float32)``, every entry clipped to its bounds (always finite);
    :attr:`observation_slices` maps each name to its slice; the entries are those of
    :mod:`jis_gym.envs.observation` (the robot's state in the support-foot frame, the
    feasibility region and ``f``'s normalised offset in it, the next footprints, the gait
    phase, contacts, the command, the time to the touch-down, the residual in force and
    the previous action).

    ## Rewards

    ``reward`` is the sum of the terms in ``info`` (``reward_feasibility``,
    ``reward_outside``, ``reward_alive``, ``reward_tracking``, ``reward_action``,
    ``reward_action_rate``), added in that order. With ``n = (f − f̃)/half width`` and the
    simulated ticks of the step (``dt = 0.01`` s each), weights from ``reward_weights``:

    * feasibility: ``−w · Σ dt · min(‖n‖₂, 10)`` (distance of f from the region centre);
    * outside: ``−w · Σ dt · min(Σ_i max(|n_i| − 1, 0), 10)`` (strong, default w = 10);
    * alive: ``+w · Σ dt`` over the ticks survived (default 10 per second);
    * tracking: ``−w · Σ dt · ‖ṗ_c,xy − v_ref‖²``, ``v_ref`` the commanded velocity rotated
      by the support-foot yaw while walking, 0 in the initial and final double support;
    * action: ``−w · mean(a²)``; action rate: ``−w · mean((a − a_prev)²)`` (0 in mpc mode).

    The terms are :mod:`jis_gym.envs.reward`'s.

    Defaults: feasibility 1, outside 10, alive 10, tracking 1, action 0.1, action_rate 0.1.

    ## Starting State

    Half-sitting posture with both soles flat, settled for 0.5 s under the servos, at rest
    (deterministic); the randomness is in the pushes, drawn from the generator seeded by
    ``reset(seed=...)``. The plan starts with the gait's initial double support (1 s).

    ## Episode End

    Terminated (``info["termination_reason"]``): ``"fall"`` (:func:`jis_gym.loop.fall_reason`:
    CoM below 0.5 m, torso tilt over 45°, or a robot geom other than the soles touching the
    floor), ``"diverged"``
    (:class:`SimulationDiverged` or a non-finite state or controller output), or
    ``"qp_failure"`` (``max_qp_failures`` consecutive QP failures, default 5). Truncated
    (``info["truncation_reason"] == "plan_end"``) ``settle_s`` after the footstep plan has
    ended (0 by default: at its end), or by the
    registry's time limit (``max_episode_steps``, 300 by default).

    ## Rendering

    ``render_mode="rgb_array"``: offscreen frames, ``(height, width, 3)`` uint8, from
    ``camera`` (headless through EGL: ``import jis_gym`` sets ``MUJOCO_GL=egl`` when there
    is no ``DISPLAY``). ``render_mode="human"``: MuJoCo's interactive viewer, updated after
    every ``reset`` and ``step``; it needs a display. Without one
    (:func:`viewer_unavailable_reason`) the constructor raises ``ValueError``, since the
    viewer would end the whole process, and the instance's ``metadata["render_modes"]``
    leaves ``"human"`` out: it lists what this instance can render on this machine, which is
    what Gymnasium's ``check_env`` tests (it makes one env per listed mode). That list is
    decided from ``DISPLAY`` / ``WAYLAND_DISPLAY`` alone; a display variable that names no
    reachable server is found when a human-mode env is made (GLFW is tried), which then
    raises the same error. The class attribute ``HRP4WalkEnv.metadata`` keeps both modes,
    what the env implements, so that ``gym.make(..., render_mode="human")`` reaches the
    constructor's error instead of Gymnasium putting its pygame ``HumanRendering`` wrapper
    around ``"rgb_array"``.

    ## Timings

    ``info`` holds only quantities that the seed and the actions determine: the same
    ``reset(seed=...)`` and actions give equal infos, as Gymnasium's ``check_env`` and
    rollout comparisons require. The wall-clock cost of the last call (MPC and QP-solver
    time, the whole call, the ticks run) is in :attr:`last_timings`, a :class:`StepTimings`
    replaced at every ``reset`` and ``step``. It is an attribute rather than an opt-in
    ``info`` entry so that no setting makes the infos depend on the machine's load, and the
    timings are there for whoever asks without choosing them at construction: through
    wrappers ``env.unwrapped.last_timings`` or ``env.get_wrapper_attr("last_timings")``,
    through vector envs ``envs.get_attr("last_timings")``.

    ## Arguments

    ====================== ========================= =========== ===========================
    argument               type                      default     description
    ====================== ========================= =========== ===========================
    mode                   str                       "residual"  "residual" or "mpc"
    gait                   str | GaitConfig          "standard"  "standard", "long-step",
                           | sequence of them                    "short-step",
                                                                 "push-recovery", "velocity";
                                                                 a sequence: each reset
                                                                 draws one (uniform;
                                                                 info["gait_index"])
    velocity_command       (vx, vy, wz) | None       None        overrides the gait's velocity
                                                                 ("velocity": default
                                                                 (0.3, 0, 0), the timing of
                                                                 gait.StepTimingRule)
    gait_overrides         dict | None               None        GaitConfig fields, e.g.
                                                                 {"num_steps": 4}
    decision_period        float | "footstep"        0.1         seconds per env step
                                                                 (multiple of 0.01 s)
    action                 ActionConfig | dict       defaults    the residual, its base and
                                                                 the feasibility filter
    pushes                 None | "none" | "random"  None        random pushes
                           | PushDistribution | dict
                           | sequence of Push
    controller             "jis" | "jis-adapt" |     None        the low-level controller
                           "ismpc" | MPCConfig |                 (jis_gym.evaluation.
                           dict | None                           controllers): a name, or
                                                                 JIS-MPC settings (a dict
                                                                 without com_height takes the
                                                                 gait's); "jis-adapt" and
                                                                 "ismpc" with mode="mpc" only
    setup                  "paper" | "servo"         "paper"     how the loop is closed
                                                                 (jis_gym.setups): world and,
                                                                 unless an MPCConfig is given,
                                                                 the MPC's feedback
    reward_weights         RewardWeights | dict      defaults    see Rewards
    max_qp_failures        int                       5           consecutive QP failures
    settle_s               float                     0           time standing after the
                                                                 plan's end [s], in [0, 10]
    plan_steps             (low, high) | None        None        each reset draws the plan's
                                                                 number of steps in it
                                                                 (info["plan_steps"])
    render_mode            None | "rgb_array" |      None        see Rendering ("human"
                           "human"                               needs a display)
    width, height          int                       640, 480    frame size [px]
    camera                 str                       "track"     MuJoCo camera
    ====================== ========================= =========== ===========================

    ## Version History

    The ``HRP4PushRecovery`` tasks are this env with registered arguments (``jis_gym``):
    v1 the push-recovery gait for 10 s, v2 a mixture of the four gaits to their plans'
    ends, v3 the same with ``settle_s=1`` (the evaluation's settle after the plan).

    * v1: the action redirects the swing in progress, landing position and time, as a
      residual on a base planner (``action.base``) behind a feasibility filter
      (``action.feasibility_filter``); ``action`` replaces ``adjusted_steps``,
      ``max_adjustment_m`` and the step-box arguments; the observation gains
      ``time_to_touchdown`` and ``residual``; :attr:`dt` is the length of one step.
    * v0: initial version (footstep offsets relative to the nominal plan, plain-MPC mode,
      random pushes); later the default ``setup`` became ``"paper"``, the wall-clock entries
      of ``info`` moved to :attr:`last_timings`, and ``render_mode="human"`` without a
      display raises.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(
        self,
        mode: str = "residual",
        gait: str | GaitConfig | Sequence[str | GaitConfig] = "standard",
        velocity_command: Sequence[float] | None = None,
        gait_overrides: Mapping[str, Any] | None = None,
        decision_period: float | str = 0.1,
        action: ActionConfig | Mapping[str, Any] | None = None,
        pushes: None | str | PushDistribution | Mapping[str, Any] | Sequence[Push] = None,
        controller: MPCConfig | Mapping[str, Any] | None = None,
        setup: str = "paper",
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        max_qp_failures: int = 5,
        settle_s: float = 0.0,
        plan_steps: Sequence[int] | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "track",
    ) -> None:
        EzPickle.__init__(
            self, mode=mode, gait=gait, velocity_command=velocity_command,
            gait_overrides=gait_overrides, decision_period=decision_period,
            action=action, pushes=pushes, controller=controller,
            setup=setup, reward_weights=reward_weights, max_qp_failures=max_qp_failures,
            settle_s=settle_s, plan_steps=plan_steps,
            render_mode=render_mode, width=width, height=height, camera=camera,
        )  # fmt: skip
        if mode not in MODES:
            raise _choice_error("mode", mode, MODES)
        self.mode = mode
        #: The gaits an episode walks; with several, ``reset`` draws one uniformly.
        self.gait_configs: tuple[GaitConfig, ...] = self._make_gaits(
            gait, velocity_command, gait_overrides
        )
        #: The gait of the current episode (the first of :attr:`gait_configs` before reset).
        self.gait_config = self.gait_configs[0]
        #: Index of the current episode's gait in :attr:`gait_configs`.
        self.gait_index = 0
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise _choice_error("render_mode", render_mode, [None, *RENDER_MODES])
        if render_mode == "human":
            reason = viewer_unavailable_reason(probe=True)
            if reason is not None:
                raise ValueError(
                    f"render_mode='human' needs a display for MuJoCo's viewer ({reason}); "
                    "valid here: None or 'rgb_array' (offscreen frames), or run with a "
                    "display (DISPLAY / WAYLAND_DISPLAY)"
                )
        self.render_mode = render_mode
        self.action_config = action = _settings("action", action, ActionConfig)
        if not (isinstance(max_qp_failures, int) and 1 <= max_qp_failures <= 1000):
            raise ValueError(
                f"max_qp_failures must be an integer in [1, 1000], got {max_qp_failures!r}"
            )
        self.max_qp_failures = max_qp_failures
        if not (isinstance(settle_s, (int, float)) and math.isfinite(settle_s)
                and 0.0 <= settle_s <= 10.0):  # fmt: skip
            raise ValueError(f"settle_s must be in [0, 10] s, got {settle_s!r}")
        #: Simulated time the episode goes on after the plan's end, standing [s].
        self.settle_s = float(settle_s)
        #: ``(low, high)``: each reset draws the plan's number of steps in it; None: the gait's.
        self.plan_steps = self._make_plan_steps(plan_steps)
        self.push_distribution, self.fixed_pushes = self._make_pushes(pushes)
        self.setup = loop_setup(setup)
        self.setup_name = setup
        #: JIS-MPC's settings for each gait (the gait sets the CoM height), and the
        #: current episode's.
        self.mpc_configs = tuple(self._make_controller(controller, g) for g in self.gait_configs)
        self.mpc_config = self.mpc_configs[0]
        if self.mpc_config.step_adaptation is not None and self.controller_name == "ismpc":
            raise ValueError("controller.step_adaptation: implemented for 'jis' only")
        if self.mpc_config.step_adaptation is not None and mode != "mpc":
            # In residual mode the adaptation is the residual's base (action.base).
            raise ValueError(
                "controller.step_adaptation: only with mode='mpc' (the model-based baseline); "
                f"in mode={mode!r} set action.base='adaptation' instead"
            )
        if mode == "residual" and self.controller_name != "jis":
            raise ValueError(
                f"mode='residual' needs controller 'jis' (the residual and its feasibility "
                f"filter act on JIS-MPC's region), got {self.controller_name!r}"
            )
        self.reward_weights = _settings("reward_weights", reward_weights, RewardWeights)

        self.sim = Simulator(self.setup.world)
        #: The control period [s] (one MPC tick + one simulator tick).
        self.control_dt = self.sim.dt
        if isinstance(decision_period, str):
            if decision_period != "footstep":
                raise ValueError(
                    f"decision_period must be a number of seconds (a multiple of "
                    f"{self.control_dt} s in [{self.control_dt}, 5]) or one of ['footstep'], "
                    f"got {decision_period!r}"
                )
            self.decision_ticks: int | None = None
            fps = 1
        else:
            ok = isinstance(decision_period, (int, float)) and not isinstance(decision_period, bool)
            period = decision_period if ok and math.isfinite(decision_period) else 0.0
            ticks = round(period / self.control_dt)
            if not (ok and 1 <= ticks <= 500 and abs(ticks * self.control_dt - period) < 1e-9):
                raise ValueError(
                    f"decision_period must be a number of seconds (a multiple of "
                    f"{self.control_dt} s in [{self.control_dt}, 5]) or one of ['footstep'], "
                    f"got {decision_period!r}"
                )
            self.decision_ticks = ticks
            fps = max(1, round(1.0 / (ticks * self.control_dt)))
        self.decision_period = decision_period
        # This instance's modes: "human" only where the viewer can open (see Rendering).
        usable = [m for m in RENDER_MODES if m != "human" or viewer_unavailable_reason() is None]
        self.metadata = {**type(self).metadata, "render_modes": usable, "render_fps": fps}

        # The controller of the loop, from the evaluation's registry (one per env: reset
        # builds its MPC on each episode's plan); in residual mode the residual's.
        if mode == "residual":
            self.controller = ResidualController(
                mpc_config=self.mpc_config, control_dt=self.control_dt, action=action
            )
        else:
            self.controller = make_controller(self.controller_name, mpc_config=self.mpc_config,
                                              control_dt=self.control_dt)  # fmt: skip
        self.robot = self.controller.model
        self.loop: ClosedLoop | None = None
        self._width, self._height, self._camera = width, height, camera
        self._renderer = None
        self._viewer = None
        if render_mode == "rgb_array":
            from jis_gym.sim.render import _check_camera, _check_size

            _check_size(self.sim.model, width, height)
            _check_camera(self.sim.model, camera)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(action.size,), dtype=np.float32)
        self.observer = Observer(self.robot, action.size, self.mpc_config.eta)
        self.observation_space = self.observer.space
        #: Name -> slice of the observation vector (:mod:`jis_gym.envs.observation`).
        self.observation_slices: dict[str, slice] = self.observer.slices
        self.residual: FootstepResidual | None = None

        self._closed = False
        self._needs_reset = True
        #: Wall-clock cost of the last reset or step (see Timings).
        self.last_timings = StepTimings()

    # ------------------------------------------------------------------ construction
    @classmethod
    def _make_gaits(cls, gait, velocity_command, overrides) -> tuple[GaitConfig, ...]:
        """One gait, or a mixture: a non-empty sequence of names or GaitConfigs (each
        with ``gait_overrides`` applied; a velocity command belongs to one gait only)."""
        if isinstance(gait, (str, GaitConfig)):
            return (cls._make_gait(gait, velocity_command, overrides),)
        if not (isinstance(gait, Sequence) and gait):
            raise ValueError(
                f"gait must be one of {list(GAIT_OPTIONS)}, a GaitConfig, or a non-empty "
                f"sequence of them (a mixture), got {gait!r}"
            )
        if velocity_command is not None:
            raise ValueError("velocity_command: only with a single gait, not a mixture "
                             f"({list(gait)!r})")  # fmt: skip
        return tuple(cls._make_gait(g, None, overrides) for g in gait)

    @staticmethod
    def _make_gait(gait, velocity_command, overrides) -> GaitConfig:
        if not (isinstance(gait, GaitConfig) or (isinstance(gait, str) and gait in GAIT_OPTIONS)):
            raise _choice_error("gait", gait, GAIT_OPTIONS)
        if gait == "velocity" and velocity_command is None:
            velocity_command = (0.3, 0.0, 0.0)
        cmd = None
        if velocity_command is not None:
            cmd = np.asarray(velocity_command, dtype=float)
            if cmd.shape != (3,) or not np.all(np.isfinite(cmd)):
                raise ValueError(
                    f"velocity_command must be 3 finite numbers (vx [m/s], vy [m/s], "
                    f"yaw rate [rad/s]), got {velocity_command!r}"
                )
        changes: dict[str, Any] = {}
        if gait == "velocity":  # the CLI's velocity gait, its step timing included
            config = velocity_gait(*(float(c) for c in cmd))
        else:
            config = gait if isinstance(gait, GaitConfig) else gait_preset(gait)
            if cmd is not None:  # a preset's timing at another velocity
                changes.update(velocity_mps=float(cmd[0]), lateral_velocity_mps=float(cmd[1]),
                               yaw_rate_rps=float(cmd[2]))  # fmt: skip
                changes["first_support"] = first_support_for(float(cmd[1]), float(cmd[2]))
        if overrides:
            if not isinstance(overrides, Mapping):
                raise ValueError(f"gait_overrides must be a dict, got {type(overrides).__name__}")
            changes.update(overrides)
        return replace_nested(config, changes, path="gait_overrides.") if changes else config

    @staticmethod
    def _make_plan_steps(plan_steps) -> tuple[int, int] | None:
        if plan_steps is None:
            return None
        pair = tuple(plan_steps) if isinstance(plan_steps, Sequence) else ()
        if not (len(pair) == 2 and all(isinstance(n, int) and not isinstance(n, bool)
                                       for n in pair) and 1 <= pair[0] <= pair[1] <= 1000):
            raise ValueError(f"plan_steps must be None or integers (low, high) with "
                             f"1 <= low <= high <= 1000, got {plan_steps!r}")  # fmt: skip
        return (int(pair[0]), int(pair[1]))

    @staticmethod
    def _make_pushes(pushes) -> tuple[PushDistribution | None, tuple[Push, ...]]:
        if pushes is None or (isinstance(pushes, str) and pushes == "none"):
            return None, ()
        if isinstance(pushes, str):
            if pushes == "random":
                return PushDistribution(), ()
            raise _choice_error("pushes", pushes, [None, *PUSH_OPTIONS])
        if isinstance(pushes, PushDistribution):
            return pushes, ()
        if isinstance(pushes, Mapping):
            return replace_nested(PushDistribution(), pushes, path="pushes."), ()
        if isinstance(pushes, Sequence) and all(isinstance(p, Push) for p in pushes):
            return None, tuple(pushes)
        raise ValueError(
            "pushes must be None, 'none', 'random', a PushDistribution, a dict of its fields "
            f"or a sequence of Push, got {pushes!r}"
        )

    #: Low-level controllers by name (:mod:`jis_gym.evaluation.controllers`); they share
    #: MPCConfig's horizons and CoM height. ``"jis-adapt"`` is ``"jis"`` with the step
    #: adaptation.
    CONTROLLERS: tuple[str, ...] = ("jis", "jis-adapt", "ismpc")

    def _make_controller(self, controller, gait: GaitConfig) -> MPCConfig:
        self.controller_name = "jis"
        if isinstance(controller, str):
            if controller not in self.CONTROLLERS:
                raise ValueError(
                    f"controller {controller!r} is not known; valid names: "
                    f"{', '.join(self.CONTROLLERS)} (or an MPCConfig / dict of its fields)"
                )
            self.controller_name = controller
            controller = None
        if isinstance(controller, MPCConfig):
            return controller
        if controller is None:
            controller = {}
        if not isinstance(controller, Mapping):
            raise ValueError(
                f"controller must be 'jis', 'ismpc', an MPCConfig or a dict of its fields, got "
                f"{type(controller).__name__}"
            )
        # The setup's loop settings at the gait's CoM height, with the given changes.
        reference = self.setup.mpc_config(com_height=gait.com_height_m)
        return replace_nested(reference, controller, path="controller.")

    @property
    def mpc(self) -> Any:
        """The controller's MPC (:class:`~jis_gym.mpc.controller.JisMpc` or
        :class:`~jis_gym.ismpc.controller.IsMpc`); None before the first reset."""
        return self.controller.mpc

    @property
    def dt(self) -> float:
        """Length of one :meth:`step` [s]: the decision period (for ``"footstep"``, the
        gait's nominal step: single plus double support)."""
        if self.decision_ticks is not None:
            return self.decision_ticks * self.control_dt
        g = self.gait_config
        return g.single_support_s + g.double_support_s

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("the environment is closed")
        t_call = time.perf_counter()
        m = self.sim.reset()
        self.pushes = (
            self.push_distribution.sample(self.np_random)
            if self.push_distribution is not None
            else self.fixed_pushes
        )
        self.sim.set_pushes(self.pushes)
        if len(self.gait_configs) > 1:  # a mixture (one gait draws no random number)
            k = int(self.np_random.integers(len(self.gait_configs)))
            self.gait_index = k
            self.gait_config, self.mpc_config = self.gait_configs[k], self.mpc_configs[k]
            self.controller.configure(self.mpc_config)
            self.observer.eta = self.mpc_config.eta
        if self.plan_steps is not None:  # (no random number drawn without it)
            steps = int(self.np_random.integers(self.plan_steps[0], self.plan_steps[1] + 1))
            self.gait_config = dataclasses.replace(self.gait_configs[self.gait_index],
                                                   num_steps=steps)  # fmt: skip
        soles = [
            (float(m.sole_positions[i, 0]), float(m.sole_positions[i, 1]),
             yaw_of(m.sole_rotations[i]))
            for i in range(2)
        ]  # fmt: skip
        self.nominal_plan: FootstepPlan = plan_from_velocity(
            self.gait_config, soles[0], soles[1],
            sole_height_m=float(m.sole_positions[:, 2].mean()),
        )  # fmt: skip
        self.plan = self.nominal_plan
        self.controller.reset(m, self.plan)
        self.loop = ClosedLoop(self.sim, self.controller, m)
        self.residual = getattr(self.controller, "residual", None)
        self._measurement = m
        self._output: ControllerOutput | None = None
        self._previous_action = np.zeros(self.action_space.shape, dtype=np.float64)
        self._consecutive_failures = 0
        self._needs_reset = False
        self._filtered_ticks = 0
        info = self._info(m, None, {})
        info["pushes"] = [dataclasses.asdict(p) for p in self.pushes]
        info["gait_index"] = self.gait_index
        info["plan_steps"] = self.plan.num_swings
        obs = self._observation(m, None)
        self.last_timings = StepTimings(wall_time_s=time.perf_counter() - t_call)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._closed:
            raise RuntimeError("the environment is closed")
        if self._needs_reset or self.loop is None:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        t_call = time.perf_counter()
        if self.mode == "mpc":
            if action is not None:
                self._check_action(action)
            act = np.zeros(self.action_space.shape)
        else:
            act = self._check_action(action)
            self.controller.request(act)
        filtered_before = self.residual.filtered_ticks if self.residual is not None else 0

        w = self.reward_weights
        terms = dict.fromkeys(REWARD_TERMS, 0.0)
        terms["action"] = -w.action * action_cost(act)
        terms["action_rate"] = -w.action_rate * action_rate_cost(act, self._previous_action)
        self._previous_action = act
        m, out = self._measurement, self._output
        termination = None
        detail = ""
        mpc_time = solve_time = 0.0
        ticks = 0
        stop_time = self._stop_time()
        cmd = self._velocity_command()[:2]
        while True:
            tick = self.loop.tick()
            out = tick.output
            # The plan the MPC executed: changed by the step adaptation (mode="mpc") or by the
            # residual and its filter (mode="residual", JisMpc.plan_hook).
            self.plan = self.controller.plan
            mpc_time += out.compute_time_s
            solve_time += out.solve_time_s
            self._output = out
            self._consecutive_failures = 0 if out.ok else self._consecutive_failures + 1
            ticks += 1
            m = tick.measurement
            if tick.end == "diverged":
                termination, detail = tick.end, tick.detail
                break
            self._measurement = m
            n = out.region.normalised_offset()
            if not np.all(np.isfinite(n)) or not np.all(np.isfinite(m.com_velocity)):
                termination, detail = "diverged", "non-finite feasibility offset or CoM velocity"
                break
            terms["feasibility"] -= w.feasibility * self.control_dt * feasibility_cost(n)
            terms["outside"] -= w.outside * self.control_dt * outside_cost(n)
            terms["tracking"] -= (
                w.tracking
                * self.control_dt
                * tracking_cost(m.com_velocity[:2], self._velocity_reference(m, cmd))
            )
            if tick.end is not None:
                termination, detail = tick.end, tick.detail
                break
            if self._consecutive_failures >= self.max_qp_failures:
                termination = "qp_failure"
                detail = f"{self._consecutive_failures} consecutive QP failures"
                break
            terms["alive"] += w.alive * self.control_dt
            if m.time_s >= stop_time - 1e-9:
                break
        reward_terms = {f"reward_{k}": float(v) for k, v in terms.items()}
        reward = 0.0
        for v in reward_terms.values():
            reward += v
        terminated = termination is not None
        truncated = (not terminated) and m.time_s >= self._episode_end() - 1e-9
        self._needs_reset = terminated or truncated
        self._filtered_ticks = (
            self.residual.filtered_ticks - filtered_before if self.residual is not None else 0
        )
        info = self._info(m, out, reward_terms)
        info.update(
            ticks=ticks, termination_reason=termination, termination_detail=detail,
            truncation_reason="plan_end" if truncated else None,
        )  # fmt: skip
        obs = self._observation(m, out)
        self.last_timings = StepTimings(
            mpc_time_s=mpc_time, qp_solve_time_s=solve_time,
            wall_time_s=time.perf_counter() - t_call, ticks=ticks,
        )  # fmt: skip
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                "You can specify the render_mode at initialization, "
                f'e.g. gym.make("{self.spec.id if self.spec else "jis_gym/HRP4Walk-v1"}", '
                'render_mode="rgb_array")'
            )
            return None
        if self._closed:
            raise RuntimeError("the environment is closed")
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from jis_gym.sim.render import FrameRenderer

                self._renderer = FrameRenderer(
                    self.sim.model, self._width, self._height, self._camera
                )
            return self._renderer.render(self.sim.data)
        if self._viewer is None:
            reason = viewer_unavailable_reason()  # the display may have gone since __init__
            if reason is not None:
                raise RuntimeError(f"render_mode='human' needs a display for MuJoCo's viewer "
                                   f"({reason})")  # fmt: skip
            try:
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
            except Exception as exc:  # no display, no GLFW, ...
                raise RuntimeError(
                    f"render_mode='human' needs a display and MuJoCo's viewer: {exc}"
                ) from exc
        self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._closed = True

    # ------------------------------------------------------------------ actions
    def _check_action(self, action: Any) -> np.ndarray:
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be a numeric array of shape {self.action_space.shape}, "
                             f"got {action!r}") from exc  # fmt: skip
        if arr.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got shape {arr.shape}"
            )
        if np.any(np.isnan(arr)):
            raise ValueError(f"action contains NaN: {arr}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"action contains inf: {arr}")
        return np.clip(arr, -1.0, 1.0)

    def _stop_time(self) -> float:
        t = self._measurement.time_s
        if self.decision_ticks is not None:
            return t + self.decision_ticks * self.control_dt
        pending = self.plan.upcoming_indices(t, 1)
        return float(self.plan.t_land[pending[0]]) if pending else self._episode_end()

    def _episode_end(self) -> float:
        """Simulated time of the ``plan_end`` truncation: the plan's end + ``settle_s``."""
        return self.plan.end_time + self.settle_s

    # ------------------------------------------------------------------ observation
    def _velocity_command(self) -> np.ndarray:
        g = self.gait_config
        return np.array([g.velocity_mps, g.lateral_velocity_mps, g.yaw_rate_rps])

    def _velocity_reference(self, m: Measurement, cmd: np.ndarray) -> np.ndarray:
        step = int(self.plan.step_index(m.time_s))
        if step < 0 or step >= self.plan.num_swings:
            return np.zeros(2)
        _, col = support_of(self.plan, m.time_s)
        return rot2(yaw_of(m.sole_rotations[col])) @ cmd

    def _observation(self, m: Measurement, out: ControllerOutput | None) -> np.ndarray:
        return self.observer(
            m, None if out is None else out.region, self.plan, self._velocity_command(),
            self._previous_action,
            np.zeros(3) if self.residual is None else self.residual.applied_units(self.plan),
        )  # fmt: skip

    # ------------------------------------------------------------------ episode end, info
    def _residual_info(self) -> dict[str, Any]:
        r = self.residual
        requested = r.requested if r is not None else AppliedResidual()
        applied = r.applied if r is not None else AppliedResidual()
        return {
            "footstep_index": applied.footstep,
            "residual_requested": requested.vector(),
            "residual_applied": applied.vector(),
            "residual_authority": r.authority if r is not None else 0.0,
            "filter_ticks": self._filtered_ticks,
            "step_adaptations": len(
                r.adaptations if r is not None else getattr(self.mpc, "adaptations", ())
            ),
        }

    def _info(
        self, m: Measurement, out: ControllerOutput | None, reward_terms: dict[str, float]
    ) -> dict[str, Any]:
        info: dict[str, Any] = {
            "time_s": m.time_s,
            "com": m.com.copy(),
            "com_velocity": m.com_velocity.copy(),
            "zmp": m.zmp.copy(),
            "contact": m.contact.copy(),
            "push_force": m.push_force.copy(),
            "push_active": bool(np.any(m.push_force != 0.0)),
            "qp_failures_consecutive": self._consecutive_failures,
            **self._residual_info(),
            "termination_reason": None,
            "truncation_reason": None,
        }
        if out is not None:
            r = out.region
            info.update(
                f=r.f.copy(), region_lower=r.lower.copy(), region_upper=r.upper.copy(),
                region_centre=r.centre.copy(), f_offset=r.normalised_offset(),
                f_inside=r.contains_f, qp_status=out.status, qp_ok=out.ok,
            )  # fmt: skip
        else:
            nan2 = np.full(2, np.nan)
            info.update(
                f=nan2.copy(), region_lower=nan2.copy(), region_upper=nan2.copy(),
                region_centre=nan2.copy(), f_offset=np.zeros(2), f_inside=True,
                qp_status="not_run", qp_ok=True,
            )  # fmt: skip
        info.update(reward_terms)  # no wall-clock entries: see Timings, last_timings
        return info
