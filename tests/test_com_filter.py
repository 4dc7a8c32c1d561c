"""MPCConfig.com_filter: both controllers start from the Kalman-filtered or the measured CoM."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.evaluation.scenario import ScenarioConfig, plan_for
from jis_gym.ismpc.controller import IsMpc, IsMpcConfig
from jis_gym.mpc.config import MPCConfig
from jis_gym.mpc.controller import JisMpc
from jis_gym.mpc.kalman import KalmanConfig
from jis_gym.robot.model import RobotModel
from jis_gym.sim.simulator import Push, Simulator


@pytest.mark.parametrize("config", [MPCConfig, IsMpcConfig])
def test_unknown_filter_is_rejected_by_name(config) -> None:
    with pytest.raises(ValueError, match=r"com_filter must be one of \('kalman', 'none'\)"):
        config(com_filter="ekf")


def test_ismpc_takes_the_filter_of_the_mpc_settings() -> None:
    """The two controllers start from the same CoM estimate."""
    assert IsMpcConfig.from_mpc_config(MPCConfig(com_filter="none")).com_filter == "none"
    assert IsMpcConfig.from_mpc_config(MPCConfig()).com_filter == "kalman"


def _f_gap(controller: str, com_filter: str, **mpc) -> float:
    """Largest gap between the controller's reported ``f`` and ``f`` of the measured CoM
    over 0.2 s of the paper setup's standard gait, pushed from t = 0.05 s."""
    scenario = ScenarioConfig(
        gait="standard", setup="paper", gait_config={"num_steps": 2},
        mpc={"com_filter": com_filter, **mpc},
    )  # fmt: skip
    sim = Simulator(scenario.world)
    meas = sim.reset()
    plan = plan_for(scenario, meas)
    model = RobotModel()
    mpc_config = scenario.mpc
    if controller == "jis":
        ctrl = JisMpc(model, plan, mpc_config, meas.q, sim.dt)
    else:
        ctrl = IsMpc(model, plan, IsMpcConfig.from_mpc_config(mpc_config), meas.q, sim.dt)
    sim.set_pushes([Push(angle_deg=0.0, magnitude_n=60.0, start_s=0.05, duration_s=0.1)])
    gap = 0.0
    for _ in range(20):
        out = ctrl.step(meas.q, meas.v, meas.time_s)
        com, com_velocity = model.com_state(meas.q, meas.v)
        gap = max(gap, float(np.abs(out.region.f - ctrl.maps.f(com[:2], com_velocity[:2])).max()))
        meas = sim.step(out.q_ref, out.qdot_ref, out.joint_acceleration)
    return gap


@pytest.mark.parametrize("controller", ["jis", "ismpc"])
def test_unfiltered_estimate_is_the_measured_com(controller) -> None:
    """With ``com_filter="none"`` the reported ``f`` (of the CoM estimate) is that of the
    measured CoM at every tick; the Kalman filter's lags it under the push."""
    assert _f_gap(controller, "none") < 1e-12
    assert _f_gap(controller, "kalman") > 1e-3


@pytest.mark.parametrize("controller", ["jis", "ismpc"])
def test_both_controllers_take_the_filter_noise(controller) -> None:
    """``MPCConfig.kalman`` reaches the filter of either controller: measurement variances
    scaled by 1e-3 (steady-state gain 0.99 instead of 0.27) follow the pushed CoM closely."""
    trusting = {"kalman": {"cov_meas_pos": 1e-3, "cov_meas_vel": 1e-2}}
    assert _f_gap(controller, "kalman", **trusting) < 0.2 * _f_gap(controller, "kalman")


def test_filter_noise_is_validated_by_name() -> None:
    with pytest.raises(ValueError, match=r"mpc\.kalman\.cov_meas_vel: must be > 0"):
        ScenarioConfig(gait="standard", mpc={"kalman": {"cov_meas_vel": 0.0}})
    assert IsMpcConfig.from_mpc_config(
        MPCConfig(kalman=KalmanConfig(cov_meas_pos=0.5))
    ).kalman == KalmanConfig(cov_meas_pos=0.5)


def test_the_default_filter_noise_is_left_out_of_the_key() -> None:
    """Recorded runs keep their keys; other variances are another run."""
    default = ScenarioConfig(gait="long-step")
    explicit = ScenarioConfig(gait="long-step", mpc={"kalman": KalmanConfig()})
    scaled = ScenarioConfig(gait="long-step", mpc={"kalman": {"cov_meas_pos": 0.5}})
    assert explicit.key() == default.key() != scaled.key()
    assert "mpc.kalman.cov_meas_pos=0.5" in scaled.label
    assert ScenarioConfig.from_dict(scaled.to_dict()).key() == scaled.key()


def test_the_unfiltered_estimate_is_another_run() -> None:
    """Runs recorded before ``com_filter`` existed keep their keys (the default is left out
    of the key); ``"none"`` is another run, and its label says so."""
    kalman = ScenarioConfig(gait="push-recovery", controller="ismpc")
    unfiltered = ScenarioConfig(
        gait="push-recovery", controller="ismpc", mpc={"com_filter": "none"}
    )
    assert "com_filter" not in kalman.label and "com_filter=none" in unfiltered.label
    assert kalman.key() != unfiltered.key()
    assert ScenarioConfig.from_dict(unfiltered.to_dict()).key() == unfiltered.key()
