"""jis-gym: Joint-Level IS-MPC for HRP-4 in MuJoCo, as a Gymnasium environment."""

import os as _os
import sys as _sys

# Headless default for offscreen rendering: EGL works through Mesa without a display.
# Set before anything imports mujoco; a user's own MUJOCO_GL always wins.
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"


def _register_envs() -> None:
    """Register the Gymnasium environments (the env module itself loads on ``make``)."""
    import gymnasium

    # The training task's pushes: one per episode, 20-150 N from any direction, 0.05-0.2 s
    # long, starting between 1.5 and 6 s.
    pushes = {"magnitude_n": (20.0, 150.0), "window_s": (1.5, 6.0), "duration_s": (0.05, 0.2)}
    mixture = {"gait": ("push-recovery", "standard", "long-step", "short-step"), "pushes": pushes}
    ids = {
        # Residual footstep actions; mode="mpc" gives plain JIS-MPC (the action is ignored).
        "jis_gym/HRP4Walk-v1": {},
        # The same environment in plain-MPC mode, for baselines.
        "jis_gym/HRP4WalkMPC-v1": {"mode": "mpc"},
        # The training task of the footstep residual: the push-recovery gait (0.2 m/s),
        # 10 s per episode.
        "jis_gym/HRP4PushRecovery-v1": {"gait": "push-recovery", "pushes": pushes},
        # v2: the same pushes on a mixture of the paper's four gaits (standard, long-step,
        # short-step, push-recovery; one drawn per episode), each walked to its plan's end.
        "jis_gym/HRP4PushRecovery-v2": mixture,
        # v3: v2 whose episodes go on standing for 1 s after the plan's end, the evaluation's
        # settle (jis_gym.evaluation.scenario), so that a residual that leaves the robot in
        # a stance it cannot hold is seen failing in training.
        "jis_gym/HRP4PushRecovery-v3": mixture | {"settle_s": 1.0},
    }
    steps = {
        "jis_gym/HRP4PushRecovery-v1": 100,
        "jis_gym/HRP4PushRecovery-v2": 170,
        "jis_gym/HRP4PushRecovery-v3": 180,
    }
    for env_id, kwargs in ids.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="jis_gym.envs.hrp4_walk:HRP4WalkEnv",
                max_episode_steps=steps.get(env_id, 300),
                kwargs=kwargs,
            )


_register_envs()
