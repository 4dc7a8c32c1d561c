"""The controller registry: jis, jis-adapt, jis-policy and ismpc, and how runs name them."""

from __future__ import annotations

import numpy as np
import pytest

from jis_gym.evaluation.campaign import push_campaign_configs
from jis_gym.evaluation.controllers import controller_names, make_controller
from jis_gym.evaluation.scenario import ScenarioConfig
from jis_gym.mpc.adaptation import StepAdaptationConfig
from jis_gym.training.policy import Policy


def _policy(tmp_path, n_obs: int = 43, n_act: int = 3) -> str:
    rng = np.random.default_rng(0)
    policy = Policy(
        weights=(rng.normal(0, 0.1, (8, n_obs)), rng.normal(0, 0.1, (n_act, 8))),
        biases=(np.zeros(8), np.zeros(n_act)), activations=("tanh",),
        metadata={"env_id": "jis_gym/HRP4PushRecovery-v1", "env_kwargs": {}},
    )  # fmt: skip
    tmp_path.mkdir(parents=True, exist_ok=True)
    return str(policy.save(tmp_path / f"policy{n_obs}"))


def test_the_four_controllers_are_registered() -> None:
    assert {"jis", "jis-adapt", "jis-policy", "ismpc"} <= set(controller_names())


def test_jis_adapt_turns_the_step_adaptation_on() -> None:
    controller = make_controller("jis-adapt")
    assert controller.config.step_adaptation == StepAdaptationConfig()
    assert make_controller("jis").config.step_adaptation is None


def test_jis_policy_checks_its_policy(tmp_path) -> None:
    path = _policy(tmp_path)
    controller = make_controller("jis-policy", policy=path)
    assert controller.decision_ticks == 10 and controller.action_config.size == 3
    from jis_gym.evaluation.scenario import start_closed_loop

    config = ScenarioConfig(gait="standard", controller="jis-policy", policy=path)
    _, m, _, ctrl = start_closed_loop(config)
    assert ctrl.step(m).ok
    wrong = _policy(tmp_path, n_obs=12)
    _, m, plan, _ = start_closed_loop(ScenarioConfig(gait="standard"))
    with pytest.raises(ValueError, match="observes 12 numbers, the environment gives 43"):
        make_controller("jis-policy", policy=wrong).reset(m, plan)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        make_controller("jis-policy", policy=str(tmp_path / "nothing"))


def test_only_jis_policy_runs_take_a_policy(tmp_path) -> None:
    path = _policy(tmp_path)
    with pytest.raises(ValueError, match="policy: only for controller 'jis-policy', not 'jis'"):
        ScenarioConfig(controller="jis", policy=path)
    configs = push_campaign_configs(["jis", "jis-policy"], directions_deg=[0.0],
                                    forces_n=[30.0], policy=path)  # fmt: skip
    assert [(c.controller, c.policy) for c in configs] == [("jis", None), ("jis-policy", path)]
    # The policy is part of the run's identity: another file is another run.
    other = ScenarioConfig(controller="jis-policy", policy=_policy(tmp_path / "b", n_obs=44))
    first = ScenarioConfig(controller="jis-policy", policy=path)
    assert other.key() != first.key()
    # ... and so are its contents: a policy rewritten in place is another run too.
    key = first.key()
    Policy.load(path).save(path)
    assert first.key() == key
    rewritten = Policy.load(path)
    Policy(weights=tuple(2.0 * w for w in rewritten.weights), biases=rewritten.biases,
           activations=rewritten.activations, metadata=rewritten.metadata).save(path)  # fmt: skip
    assert first.key() != key
    with pytest.raises(FileNotFoundError, match="does not exist"):
        ScenarioConfig(controller="jis-policy", policy=path + "-missing").key()
