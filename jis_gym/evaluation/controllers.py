"""Controllers the evaluation can run, behind one small interface and a name registry.

A controller is reset once per episode with the first measurement and the footstep plan,
then asked once per control tick for the joint servo references. Registered:

* ``"jis"``: JIS-MPC executing the plan;
* ``"jis-adapt"``: JIS-MPC with the analytic feasibility-driven step adaptation
  (:mod:`jis_gym.mpc.adaptation`; its settings from ``MPCConfig.step_adaptation``, else
  the defaults);
* ``"jis-policy"``: JIS-MPC with a learned footstep residual
  (:class:`~jis_gym.training.policy.Policy`, option ``policy``: a path, by default the
  shipped policy), acting through the environment's own action and observation
  (:mod:`jis_gym.envs.action`, :mod:`jis_gym.envs.observation`) every decision period;
* ``"ismpc"``: the IS-MPC (LIP) baseline.

Others can be added with :func:`register_controller` without touching the scenario runner.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from jis_gym.gait.footsteps import FootstepPlan
    from jis_gym.mpc.config import MPCConfig
    from jis_gym.sim.simulator import Measurement

__all__ = [
    "CONTROLLERS",
    "Controller",
    "ControllerOutput",
    "JisController",
    "controller_names",
    "make_controller",
    "register_controller",
]


@dataclass(frozen=True)
class ControllerOutput:
    """What a controller returns each tick.

    Attributes:
        q_ref, qdot_ref: ``(20,)`` servo references [rad], [rad/s].
        ok: the controller's optimisation (if any) succeeded this tick.
        status: solver status text (``"solved"``, ``"infeasible"``, ...; ``"n/a"``).
        compute_time_s: time of one controller iteration as the controller measures it
            (for JIS-MPC: QP preparation + solve, ``ControlOutput.mpc_time_s``).
        timings: optional breakdown [s].
        predicted_zmp: optional ``(C, 2)`` ZMP over the horizon.
        joint_acceleration: optional ``(20,)`` commanded ``q̈_j`` [rad/s²], what an
            acceleration-actuated simulation applies (None: only servo references).
        region: the MPC's feasibility region and ``f`` this tick (eq. 18), if it has one.
        solve_time_s: the QP solver's own time [s] (NaN without one).
    """

    q_ref: np.ndarray
    qdot_ref: np.ndarray
    ok: bool = True
    status: str = "n/a"
    compute_time_s: float = math.nan
    timings: dict[str, float] = field(default_factory=dict)
    predicted_zmp: np.ndarray | None = None
    joint_acceleration: np.ndarray | None = None
    region: Any = None
    solve_time_s: float = math.nan


@runtime_checkable
class Controller(Protocol):
    """Interface of a walking controller driven by :func:`run_scenario`."""

    name: str

    def reset(self, measurement: Measurement, plan: FootstepPlan) -> None:
        """Start an episode from ``measurement`` (at rest) executing ``plan``."""
        ...

    def step(self, measurement: Measurement) -> ControllerOutput:
        """One control tick from the latest measurement."""
        ...


#: name -> factory(mpc_config=..., control_dt=..., **options) -> Controller
CONTROLLERS: dict[str, Callable[..., Controller]] = {}


def register_controller(name: str, factory: Callable[..., Controller], *, replace: bool = False):
    """Make ``factory`` available as ``name`` to :func:`make_controller` and the CLI.

    The factory is called with keyword arguments ``mpc_config`` (an ``MPCConfig``, which
    non-MPC controllers may ignore), ``control_dt`` [s] and any extra options.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"controller name must be a non-empty string, got {name!r}")
    if name in CONTROLLERS and not replace:
        raise ValueError(f"controller {name!r} is already registered")
    CONTROLLERS[name] = factory
    return factory


def unregister_controller(name: str) -> None:
    CONTROLLERS.pop(name, None)


def controller_names() -> tuple[str, ...]:
    return tuple(CONTROLLERS)


def check_controller_name(name: str, field_name: str = "controller") -> None:
    if name not in CONTROLLERS:
        valid = ", ".join(repr(n) for n in CONTROLLERS)
        raise ValueError(f"{field_name}: unknown controller {name!r}; valid names: {valid}")


def make_controller(
    name: str, *, mpc_config: MPCConfig | None = None, control_dt: float = 0.01, **options: Any
) -> Controller:
    """Build the controller registered as ``name``.

    Raises:
        ValueError: unknown name (the message lists the valid names).
    """
    check_controller_name(name)
    return CONTROLLERS[name](mpc_config=mpc_config, control_dt=control_dt, **options)


class MpcController:
    """A controller with the :class:`jis_gym.mpc.controller.JisMpc` interface behind
    :class:`Controller` (``step(q, v, t) -> ControlOutput``)."""

    name = "jis"

    def __init__(self, *, mpc_config: MPCConfig | None = None, control_dt: float = 0.01) -> None:
        from jis_gym.mpc.config import MPCConfig
        from jis_gym.robot.model import RobotModel

        self.config = mpc_config or MPCConfig()
        self.control_dt = control_dt
        self.model = RobotModel()
        self.mpc = None

    def configure(self, mpc_config: MPCConfig) -> None:
        """Use ``mpc_config`` from the next :meth:`reset` on (e.g. another gait's CoM
        height in an environment that walks a mixture of gaits)."""
        self.config = mpc_config

    def _build(self, plan: FootstepPlan, q0):
        from jis_gym.mpc.controller import JisMpc

        return JisMpc(self.model, plan, self.config, q0, self.control_dt)

    def reset(self, measurement: Measurement, plan: FootstepPlan) -> None:
        self.mpc = self._build(plan, measurement.q)

    @property
    def qp_failures(self) -> int:
        return 0 if self.mpc is None else int(self.mpc.qp_failures)

    @property
    def step_adaptations(self) -> int:
        """How many times the MPC adapted its plan (``MPCConfig.step_adaptation``)."""
        return len(getattr(self.mpc, "adaptations", ()))

    @property
    def plan(self) -> FootstepPlan | None:
        """The footstep plan being executed (None before :meth:`reset`)."""
        return None if self.mpc is None else self.mpc.plan

    def step(self, measurement: Measurement) -> ControllerOutput:
        if self.mpc is None:
            raise RuntimeError(f"{type(self).__name__}.step called before reset")
        t0 = time.perf_counter()
        out = self._mpc_step(measurement)
        timings = dict(out.timings)
        timings.setdefault("total_s", time.perf_counter() - t0)
        return ControllerOutput(
            q_ref=out.q_ref, qdot_ref=out.qdot_ref, ok=bool(out.qp_ok), status=str(out.qp_status),
            compute_time_s=float(out.mpc_time_s), timings=timings,
            predicted_zmp=out.predicted_zmp, joint_acceleration=out.joint_acceleration,
            region=out.region, solve_time_s=float(out.solve_time_s),
        )  # fmt: skip

    def _mpc_step(self, measurement: Measurement):
        return self.mpc.step(measurement.q, measurement.v, measurement.time_s)


#: Kept under its first name for callers that imported it.
JisController = MpcController


class AdaptController(MpcController):
    """JIS-MPC with the analytic step adaptation (``"jis-adapt"``): the settings'
    ``step_adaptation``, or :class:`~jis_gym.mpc.adaptation.StepAdaptationConfig`'s
    defaults when it is None."""

    name = "jis-adapt"

    def __init__(self, *, mpc_config: MPCConfig | None = None, control_dt: float = 0.01) -> None:
        super().__init__(mpc_config=mpc_config, control_dt=control_dt)
        self.configure(self.config)

    def configure(self, mpc_config: MPCConfig) -> None:
        if mpc_config.step_adaptation is None:
            from dataclasses import replace

            from jis_gym.mpc.adaptation import StepAdaptationConfig

            mpc_config = replace(mpc_config, step_adaptation=StepAdaptationConfig())
        self.config = mpc_config


class ResidualController(MpcController):
    """JIS-MPC executing a footstep residual on a base planner behind the feasibility
    filter (:class:`~jis_gym.envs.action.FootstepResidual` as the MPC's ``plan_hook``): the
    controller of ``HRP4Walk``'s ``mode="residual"``, whose agent sets the action with
    :meth:`request`.

    Args:
        action: the residual's settings (default :class:`~jis_gym.envs.action.ActionConfig`).
    """

    name = "jis-residual"

    def __init__(
        self, *, mpc_config: MPCConfig | None = None, control_dt: float = 0.01, action=None
    ) -> None:
        from jis_gym.envs.action import ActionConfig

        super().__init__(mpc_config=mpc_config, control_dt=control_dt)
        self.action_config = ActionConfig() if action is None else action
        self.residual = None

    def reset(self, measurement: Measurement, plan: FootstepPlan) -> None:
        from jis_gym.envs.action import FootstepResidual

        super().reset(measurement, plan)
        self.residual = FootstepResidual(plan, self.action_config, self.mpc.preview,
                                         self.mpc.maps, self.control_dt)  # fmt: skip
        self.mpc.plan_hook = self.residual

    def request(self, action: np.ndarray) -> None:
        """Set the (checked, clipped) action for the next ticks."""
        self.residual.request(action)

    @property
    def step_adaptations(self) -> int:
        return len(self.residual.adaptations) if self.residual is not None else 0


class PolicyController(ResidualController):
    """JIS-MPC with a learned footstep residual (``"jis-policy"``).

    Every decision period of the policy's training env (``decision_period``, 0.1 s by
    default) it builds the environment's observation
    (:class:`~jis_gym.envs.observation.Observer`) and requests the action the policy
    gives; the residual and its filter then act every tick, as in ``HRP4Walk``.

    Args:
        policy: path of a policy (``<name>.json`` + ``<name>.npz``), or a loaded
            :class:`~jis_gym.training.policy.Policy`; None: the shipped policy.
    """

    name = "jis-policy"

    def __init__(
        self, *, mpc_config: MPCConfig | None = None, control_dt: float = 0.01, policy=None
    ) -> None:
        from jis_gym.config import replace_nested
        from jis_gym.envs.action import ActionConfig
        from jis_gym.training.policy import Policy

        policy = policy if isinstance(policy, Policy) else Policy.load(policy)
        kwargs = policy.env_kwargs
        action = kwargs.get("action") or {}
        if not isinstance(action, ActionConfig):
            action = replace_nested(ActionConfig(), action, path="policy action.")
        super().__init__(mpc_config=mpc_config, control_dt=control_dt, action=action)
        self.policy = policy
        period = kwargs.get("decision_period", 0.1)
        if period == "footstep":
            raise ValueError("jis-policy: policies with decision_period='footstep' are not "
                             "supported by the evaluation")  # fmt: skip
        self.decision_ticks = max(1, round(float(period) / control_dt))
        if self.action_config.size != self.policy.action_size:
            raise ValueError(
                f"jis-policy: the policy acts with {self.policy.action_size} numbers, its "
                f"action config with {self.action_config.size}"
            )

    def reset(self, measurement: Measurement, plan: FootstepPlan) -> None:
        from jis_gym.envs.observation import Observer

        super().reset(measurement, plan)
        self.observer = Observer(self.model, self.action_config.size, self.config.eta)
        if self.observer.space.shape[0] != self.policy.observation_size:
            raise ValueError(
                f"jis-policy: the policy observes {self.policy.observation_size} numbers, "
                f"the environment gives {self.observer.space.shape[0]}"
            )
        g = plan.config
        self._command = np.array([g.velocity_mps, g.lateral_velocity_mps, g.yaw_rate_rps])
        self._previous_action = np.zeros(self.action_config.size)
        self._region = None
        self._ticks = 0

    def _mpc_step(self, measurement: Measurement):
        if self._ticks % self.decision_ticks == 0:
            obs = self.observer(measurement, self._region, self.mpc.plan, self._command,
                                self._previous_action,
                                self.residual.applied_units(self.mpc.plan))  # fmt: skip
            action = np.clip(self.policy(obs), -1.0, 1.0)
            self.request(action)
            self._previous_action = action
        self._ticks += 1
        out = super()._mpc_step(measurement)
        self._region = out.region
        return out


class IsMpcController(MpcController):
    """The IS-MPC (LIP) baseline of :mod:`jis_gym.ismpc` behind :class:`Controller`.

    It shares the JIS-MPC configuration's horizons, CoM height and solver
    (:meth:`jis_gym.ismpc.controller.IsMpcConfig.from_mpc_config`).
    """

    name = "ismpc"

    def _build(self, plan: FootstepPlan, q0):
        from jis_gym.ismpc.controller import IsMpc

        return IsMpc(self.model, plan, self.config, q0, self.control_dt)


register_controller("jis", MpcController)
register_controller("jis-adapt", AdaptController)
register_controller("jis-policy", PolicyController)
register_controller("ismpc", IsMpcController)
