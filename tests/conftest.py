"""Shared fixtures: the Pinocchio model, the MuJoCo world and random robot states."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

# jis_gym first: it sets the headless MUJOCO_GL default, read when mujoco is imported.
import jis_gym  # noqa: F401
from jis_gym.robot.model import RobotModel
from jis_gym.sim.world import build_model

if TYPE_CHECKING:
    import mujoco

#: Number of random states the model tests check (the brief asks for at least 50).
N_RANDOM_STATES = 60


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def mj_model() -> mujoco.MjModel:
    return build_model()


@pytest.fixture()
def mj_data(mj_model: mujoco.MjModel) -> mujoco.MjData:
    import mujoco

    return mujoco.MjData(mj_model)


def random_state(robot: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random Pinocchio ``(q, ν)``: any base pose and orientation, joints within limits."""
    q = robot.neutral()
    q[:3] = rng.uniform(-2.0, 2.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)  # uniform on SO(3)
    q[7:] = rng.uniform(robot.joint_lower, robot.joint_upper)
    v = np.concatenate([rng.normal(0.0, 1.0, 6), rng.normal(0.0, 2.0, robot.nv - 6)])
    return q, v


@pytest.fixture(scope="session")
def random_states(robot: RobotModel) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(20240514)
    return [random_state(robot, rng) for _ in range(N_RANDOM_STATES)]
