"""Names and paths of our HRP-4 description: the single place they are spelled out.

The description file ``robots/hrp4/hrp4.urdf`` is the one source of truth: Pinocchio
reads it with a free-flyer root, MuJoCo compiles it through :class:`mujoco.MjSpec`
(see :mod:`jis_gym.sim.world`), and tests check the two against each other.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

#: The 20 joints the paper actuates (Section VII), in the order of the description file,
#: which is also Pinocchio's and MuJoCo's joint order: chest, left arm, right arm, left leg,
#: right leg.
ACTUATED_JOINTS: tuple[str, ...] = (
    "CHEST_P", "CHEST_Y",
    "L_SHOULDER_P", "L_SHOULDER_R", "L_ELBOW_P",
    "R_SHOULDER_P", "R_SHOULDER_R", "R_ELBOW_P",
    "L_HIP_Y", "L_HIP_R", "L_HIP_P", "L_KNEE_P", "L_ANKLE_P", "L_ANKLE_R",
    "R_HIP_Y", "R_HIP_R", "R_HIP_P", "R_KNEE_P", "R_ANKLE_P", "R_ANKLE_R",
)  # fmt: skip
N_JOINTS: int = len(ACTUATED_JOINTS)
#: Velocity dimension of the floating-base robot: 6 (base) + 20 (joints).
NV: int = 6 + N_JOINTS
#: Configuration dimension: position, unit quaternion, joints.
NQ: int = 7 + N_JOINTS

ROOT_LINK = "waist"
TORSO_FRAME = "torso"
LEFT_SOLE = "l_sole"
RIGHT_SOLE = "r_sole"
SOLE_FRAMES: tuple[str, str] = (LEFT_SOLE, RIGHT_SOLE)
#: Collision boxes of the soles, the only robot geoms meant to touch the floor.
SOLE_GEOMS: tuple[str, str] = ("l_sole_box", "r_sole_box")
#: Sole box size along x, y [m] (0.18 × 0.10 m, as in the reference description).
SOLE_SIZE_M: tuple[float, float] = (0.18, 0.10)
#: Distance of each sole frame below its ankle joint [m].
SOLE_BELOW_ANKLE_M = 0.093
#: Total mass of HRP-4 in the reference description [kg].
TOTAL_MASS_KG = 38.05

#: Servo gains (position control as on the real HRP-4), shared by all 20 joints.
#: kp = 2000, kv = 50 holds the robot standing but leaves the whole-body sway mode
#: (about 18 kg m² about the ankles) at 1.7 Hz with a damping ratio of 0.13: the joints then
#: lag the MPC's accelerations and the walk fell at the first single support. kp = 1e4,
#: kv = 300 (ratio about 0.35, lag kv/kp = 30 ms) tracks closely without the contact
#: chatter seen at kp = 1e5.
SERVO_KP = 10000.0  # [N m / rad]
SERVO_KV = 300.0  # [N m s / rad]
ARMATURE = 0.05  # [kg m^2], reflected rotor inertia

#: Half-sitting posture, joint angles [rad] (unlisted: zero): soles flat and 0.20 m apart,
#: CoM 0.77 m above the floor, the paper's desired CoM height.
HALF_SITTING: dict[str, float] = {
    "L_HIP_R": 0.05, "L_HIP_P": -0.40, "L_KNEE_P": 0.80, "L_ANKLE_P": -0.40, "L_ANKLE_R": -0.05,
    "R_HIP_R": -0.05, "R_HIP_P": -0.40, "R_KNEE_P": 0.80, "R_ANKLE_P": -0.40, "R_ANKLE_R": 0.05,
    "L_SHOULDER_P": 0.0, "L_SHOULDER_R": 0.15, "L_ELBOW_P": -0.40,
    "R_SHOULDER_P": 0.0, "R_SHOULDER_R": -0.15, "R_ELBOW_P": -0.40,
}  # fmt: skip


def robots_dir() -> Path:
    """Folder holding the robot descriptions (``JIS_GYM_ROBOTS`` overrides it).

    The descriptions are the package data of :mod:`jis_gym.robots`, which ``pyproject.toml``
    maps onto the repository's ``robots/`` folder: :mod:`importlib.resources` finds them in
    ``site-packages`` after ``pip install .`` or a wheel, and in the repository after
    ``pip install -e .``. A checkout used without installing it (``PYTHONPATH=.``) has no
    ``jis_gym.robots``; its ``robots/`` folder is then read directly.
    """
    env = os.environ.get("JIS_GYM_ROBOTS")
    if env:
        return Path(env)
    try:
        package = resources.files("jis_gym.robots")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "robots"
    # A package installed as files (wheels, editable installs) gives a pathlib.Path; Pinocchio
    # and MuJoCo need such a real file path.
    return Path(str(package))


def urdf_path() -> Path:
    """Path of our HRP-4 description.

    Raises:
        FileNotFoundError: if the description is not where :func:`robots_dir` points.
    """
    path = robots_dir() / "hrp4" / "hrp4.urdf"
    if not path.is_file():
        raise FileNotFoundError(
            f"HRP-4 description not found at {path}; reinstall jis-gym (pip install . or "
            "pip install -e . in its repository, or its wheel) or set JIS_GYM_ROBOTS to the "
            "folder holding hrp4/hrp4.urdf"
        )
    return path


def joint_index(name: str) -> int:
    """Index of an actuated joint in :data:`ACTUATED_JOINTS`.

    Raises:
        ValueError: if ``name`` is not one of the 20 actuated joints.
    """
    try:
        return ACTUATED_JOINTS.index(name)
    except ValueError:
        raise ValueError(
            f"joint name {name!r} is not an actuated joint; "
            f"valid names: {', '.join(ACTUATED_JOINTS)}"
        ) from None
