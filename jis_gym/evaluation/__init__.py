"""Evaluation of walking controllers: scenarios, metrics, campaigns and plots."""

from jis_gym.evaluation.controllers import (
    CONTROLLERS,
    Controller,
    ControllerOutput,
    JisController,
    controller_names,
    make_controller,
    register_controller,
    unregister_controller,
)
from jis_gym.evaluation.metrics import ScenarioLog, arm_swing, compute_metrics
from jis_gym.evaluation.scenario import ScenarioConfig, ScenarioResult, run_scenario

__all__ = [
    "CONTROLLERS",
    "Controller",
    "ControllerOutput",
    "JisController",
    "ScenarioConfig",
    "ScenarioLog",
    "ScenarioResult",
    "arm_swing",
    "compute_metrics",
    "controller_names",
    "make_controller",
    "register_controller",
    "run_scenario",
    "unregister_controller",
]
