"""MuJoCo world: our HRP-4 description completed with floor, servos, sensors and cameras.

The robot comes from the same URDF that Pinocchio reads (:func:`description.urdf_path`);
:class:`mujoco.MjSpec` adds what a URDF cannot say: the free joint on the root link, the
floor, the position servos, joint armature, contact filtering, a tracking camera, and what
the robot and the scene look like (:mod:`jis_gym.sim.visuals`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import mujoco
import numpy as np

from jis_gym.robot import description as desc
from jis_gym.sim import visuals

#: Contact bits: the floor collides with every robot geom, robot geoms not with each other.
_FLOOR_BIT, _ROBOT_BIT = 1, 2

#: How the joints are driven (:class:`WorldConfig`).
Actuation = Literal["position", "acceleration"]
ACTUATION_MODES: tuple[Actuation, ...] = get_args(Actuation)

#: How the soles meet the floor (:class:`WorldConfig`).
ContactModel = Literal["soft", "rigid"]
CONTACT_MODELS: tuple[ContactModel, ...] = get_args(ContactModel)


@dataclass(frozen=True, kw_only=True)
class WorldConfig:
    """Physics settings of the simulated world.

    Attributes:
        physics_dt_s: physics step [s], at most 5 ms (10 ms with rigid contacts).
        control_dt_s: servo reference period [s]; the paper controls at 100 Hz.
        friction: sliding friction coefficient sole-floor.
        contact_solref: MuJoCo ``solref`` (time constant [s], damping ratio) of floor contacts.
        servo_kp: servo stiffness [N m/rad]; servo_kv: servo damping [N m s/rad].
        armature: reflected rotor inertia per joint [kg m²].
        actuation: ``"position"`` (default): the joints are position servos tracking the
            references of each tick, as on the real HRP-4. ``"acceleration"``: the joints
            follow commanded accelerations exactly, as the acceleration-actuated joints of
            the paper's DART simulation; the torques come from MuJoCo's inverse dynamics
            (:meth:`Simulator.step`), bounded by the joint effort limits.
        contact: ``"soft"`` (default): MuJoCo's soft contacts (``contact_solref``).
            ``"rigid"``: rigid, inelastic sole contacts with a friction pyramid, stepped by
            :mod:`jis_gym.sim.rigid_contact` as DART's LCP contacts in the paper's
            simulation; needs ``actuation="acceleration"`` and allows steps up to 10 ms.
    """

    physics_dt_s: float = 0.001
    control_dt_s: float = 0.01
    friction: float = 1.0
    contact_solref: tuple[float, float] = (0.01, 1.0)
    servo_kp: float = desc.SERVO_KP
    servo_kv: float = desc.SERVO_KV
    armature: float = desc.ARMATURE
    actuation: Actuation = "position"
    contact: ContactModel = "soft"

    def __post_init__(self) -> None:
        if self.actuation not in ACTUATION_MODES:
            raise ValueError(f"actuation must be one of {ACTUATION_MODES}, got {self.actuation!r}")
        if self.contact not in CONTACT_MODELS:
            raise ValueError(f"contact must be one of {CONTACT_MODELS}, got {self.contact!r}")
        if self.contact == "rigid" and self.actuation != "acceleration":
            raise ValueError("contact='rigid' needs actuation='acceleration'")
        max_dt = 0.01 if self.contact == "rigid" else 0.005
        if not 0.0001 <= self.physics_dt_s <= max_dt:
            raise ValueError(
                f"physics_dt_s must be in [0.0001, {max_dt}] s with {self.contact} contacts,"
                f" got {self.physics_dt_s}"
            )
        ratio = self.control_dt_s / self.physics_dt_s
        if self.control_dt_s <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control_dt_s must be a positive multiple of physics_dt_s ({self.physics_dt_s}),"
                f" got {self.control_dt_s}"
            )
        timeconst, damping = self.contact_solref
        # Rigid mode uses MuJoCo's contacts only to detect non-sole geoms on the floor.
        shortest = 0.0 if self.contact == "rigid" else 2 * self.physics_dt_s
        if not (shortest <= timeconst <= 1.0 and 0.1 <= damping <= 10.0):
            raise ValueError(
                "contact_solref must be (time constant in [2 physics_dt_s, 1] s, damping ratio"
                f" in [0.1, 10]), got {self.contact_solref}"
            )
        if not 0.1 <= self.friction <= 3.0:
            raise ValueError(f"friction must be in [0.1, 3], got {self.friction}")
        for name in ("servo_kp", "servo_kv", "armature"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.control_dt_s / self.physics_dt_s)


def build_spec(config: WorldConfig) -> mujoco.MjSpec:
    """The world as an editable :class:`mujoco.MjSpec`."""
    spec = mujoco.MjSpec.from_file(str(desc.urdf_path()))
    # The description's <mujoco><compiler discardvisual="true"/> would drop every geom that
    # collides with nothing (the drawn robot of visuals.add_robot_visuals, the ankle boxes
    # below) and the materials and textures no robot geom references (the floor's).
    spec.compiler.discardvisual = False
    spec.option.timestep = config.physics_dt_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    # Acceleration actuation reads the constraint Jacobian as a dense matrix.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960

    root = spec.body(desc.ROOT_LINK)
    root.add_freejoint(name="root")

    for geom in spec.geoms:
        geom.contype, geom.conaffinity = _ROBOT_BIT, 0
        geom.friction = [config.friction, 0.005, 0.0001]
        geom.solref = list(config.contact_solref)
        geom.condim = 3
        geom.rgba = [0.75, 0.75, 0.8, 1.0]
    for body in spec.bodies:
        if "ankle" in body.name:  # the feet touch the floor only through their sole boxes
            for geom in body.geoms:
                geom.contype = geom.conaffinity = 0
    for name in desc.SOLE_GEOMS:
        spec.geom(name).rgba = [0.2, 0.3, 0.8, 1.0]
        if config.contact == "rigid":  # the soles' contacts are stepped outside MuJoCo
            spec.geom(name).contype = spec.geom(name).conaffinity = 0

    visuals.add_robot_visuals(spec)
    visuals.light_scene(spec)
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
        material=visuals.FLOOR_MATERIAL, contype=_FLOOR_BIT, conaffinity=_FLOOR_BIT | _ROBOT_BIT,
        friction=[config.friction, 0.005, 0.0001], solref=list(config.contact_solref), condim=3,
    )  # fmt: skip

    # Tracking camera: follows the robot's CoM from the front-right, looking at it.
    eye = np.array([1.3, -2.6, 0.35])
    z_axis = eye / np.linalg.norm(eye)
    x_axis = np.cross([0.0, 0.0, 1.0], z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    root.add_camera(
        name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=eye.tolist(),
        xyaxes=[*x_axis, *y_axis], fovy=45,
    )  # fmt: skip

    # Position servos with a velocity reference: τ = kp (q_ref − q) + kv (q̇_ref − q̇),
    # written as ctrl = q_ref + (kv / kp) q̇_ref so MuJoCo's affine actuator does it exactly.
    for joint_name in desc.ACTUATED_JOINTS:
        joint = spec.joint(joint_name)
        joint.armature = config.armature
        effort = joint.actfrcrange[1] if joint.actfrclimited else None
        actuator = spec.add_actuator(name=joint_name, target=joint_name)
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        actuator.gainprm[0] = config.servo_kp
        actuator.biasprm[:3] = [0.0, -config.servo_kp, -config.servo_kv]
        if effort is not None:
            actuator.forcelimited = True
            actuator.forcerange = [-effort, effort]
    return spec


def build_model(config: WorldConfig | None = None) -> mujoco.MjModel:
    """Compile the world."""
    return build_spec(config or WorldConfig()).compile()
