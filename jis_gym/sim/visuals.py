"""What the world looks like: the robot drawn joint to joint, in a lit scene.

The description's geoms are collision volumes, sized for contacts rather than for the eye:
drawn as they are, the thighs end a hand's width above the shanks and the head floats above
the torso. :func:`add_robot_visuals` moves them into :data:`COLLISION_GROUP`, which the
renderer hides (:mod:`jis_gym.sim.render`), and draws the robot in :data:`VISUAL_GROUP` from
its kinematic tree, the way MuJoCo Menagerie's humanoids are drawn:

- a *bone*, a capsule from a link's origin (its joint) to the origin of each child link;
- a *girdle*, a capsule joining a left/right pair of child joints (the hips, the shoulders);
  the link holding it is a *trunk*, a box from its origin up to its highest child joint
  (the pelvis, the torso) over the footprint of its collision box;
- a *housing*, a short cylinder along the axis of each joint outside the trunk;
- end effectors from the description's frames: a *hand* on the farthest collision geom of a
  link without children, a *head* on each collision sphere of a trunk above its girdle, with
  a visor on the face (+x) and a neck down to the girdle, and a *foot* box on each sole's
  collision box, with an ankle post down to it from the ankle joint.

Sizes come from the description (the collision geoms' radii and boxes); only proportions
(housings, neck, visor, foot height) are set here. Drawn geoms neither collide
(``contype = conaffinity = 0``) nor weigh anything (the compiler reads the inertias from the
description, ``inertiafromgeom="false"``): the physics is the same with or without them.
:func:`light_scene` adds the floor's material, the sky and the lights.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from jis_gym.robot import description as desc

#: Geom group of the drawn robot (MuJoCo Menagerie's convention; drawn by the renderer).
VISUAL_GROUP = 2
#: Geom group of the robot's collision volumes (hidden by the renderer, still colliding).
COLLISION_GROUP = 3
#: Name of the floor's material (:func:`light_scene`).
FLOOR_MATERIAL = "floor"

#: Materials of the drawn robot: name -> (rgba, specular, shininess).
_MATERIALS: dict[str, tuple[tuple[float, float, float, float], float, float]] = {
    "shell": ((0.88, 0.89, 0.91, 1.0), 0.4, 0.6),
    "pelvis": ((0.52, 0.55, 0.60, 1.0), 0.3, 0.5),
    "joint": ((0.22, 0.24, 0.28, 1.0), 0.3, 0.4),
    "foot": ((0.16, 0.27, 0.55, 1.0), 0.2, 0.3),
}
#: Height of a foot box above its sole [m].
_FOOT_HEIGHT_M = 0.03
#: Housing radius and half-length, relative to the radius of the link's bone.
_HOUSING_RADIUS, _HOUSING_HALF_LENGTH = 1.2, 0.9
#: Neck radius, visor centre and visor semi-axes, relative to the head's radius.
_NECK_RADIUS = 0.45
_VISOR_POS, _VISOR_SIZE = np.array([0.45, 0.0, 0.1]), np.array([0.6, 0.85, 0.4])
#: Positions closer than this are the same point [m].
_TOL_M = 1e-9

_CAPSULE, _CYLINDER = mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER
_SPHERE, _BOX = mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_BOX
_ELLIPSOID = mujoco.mjtGeom.mjGEOM_ELLIPSOID
_ROUND = (_SPHERE, _CYLINDER, _CAPSULE)

#: A point in a link's frame [m].
_Point = Sequence[float] | np.ndarray


def _collision_geoms(
    body: mujoco.MjsBody, types: Sequence[mujoco.mjtGeom] | None = None
) -> list[mujoco.MjsGeom]:
    """``body``'s collision geoms, of the given types only if ``types`` is given."""
    return [
        g for g in body.geoms
        if g.group == COLLISION_GROUP and (types is None or g.type in types)
    ]  # fmt: skip


def _bone_radius(body: mujoco.MjsBody) -> float:
    """Radius of a link's limb: its widest round collision geom, else its parent link's."""
    radii = [g.size[0] for g in _collision_geoms(body, _ROUND)]
    return max(radii) if radii else _bone_radius(body.parent)


def _mirror_pair(body: mujoco.MjsBody) -> tuple[mujoco.MjsBody, mujoco.MjsBody] | None:
    """The (left, right) child links whose origins mirror each other through the x-z plane."""
    children = list(body.bodies)
    for i, one in enumerate(children):
        for other in children[i + 1 :]:
            mirrored = np.array(other.pos) * [1.0, -1.0, 1.0]
            if abs(one.pos[1]) > _TOL_M and np.allclose(one.pos, mirrored, rtol=0, atol=_TOL_M):
                return (one, other) if one.pos[1] > 0 else (other, one)
    return None


def _in_spine(body: mujoco.MjsBody) -> bool:
    """Trunk links and the links between them, whose joints sit inside the trunk boxes."""
    return _mirror_pair(body) is not None or any(_in_spine(child) for child in body.bodies)


def _add_visual(
    body: mujoco.MjsBody, name: str, material: str, geom_type: mujoco.mjtGeom, **attributes
) -> None:
    """A drawn, contact-free geom of ``body``."""
    body.add_geom(
        name=name, type=geom_type, material=material, group=VISUAL_GROUP, contype=0,
        conaffinity=0, **attributes,
    )  # fmt: skip


def _add_capsule(
    body: mujoco.MjsBody, name: str, material: str, start: _Point, end: _Point, radius: float
) -> None:
    """A capsule of ``body`` from ``start`` to ``end`` (in the link's frame)."""
    _add_visual(body, name, material, _CAPSULE, fromto=[*start, *end], size=[radius, 0, 0])


def _add_bone(body: mujoco.MjsBody, child: mujoco.MjsBody) -> None:
    """A capsule from the link's joint to its child's."""
    _add_capsule(
        body, f"{body.name}_to_{child.name}", "shell", [0, 0, 0], child.pos, _bone_radius(body)
    )


def _add_housings(body: mujoco.MjsBody) -> None:
    """A cylinder along each hinge's axis, centred on the joint."""
    for joint in body.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        radius = _HOUSING_RADIUS * _bone_radius(body)
        half = _HOUSING_HALF_LENGTH * radius * np.array(joint.axis) / np.linalg.norm(joint.axis)
        _add_visual(
            body, f"{joint.name}_housing", "joint", _CYLINDER,
            fromto=[*(joint.pos - half), *(joint.pos + half)], size=[radius, 0, 0],
        )  # fmt: skip


def _add_trunk(body: mujoco.MjsBody, left: mujoco.MjsBody, right: mujoco.MjsBody) -> None:
    """Girdle, trunk box and heads of a link with a left/right pair of child joints."""
    _add_capsule(body, f"{body.name}_girdle", "joint", left.pos, right.pos, _bone_radius(left))
    box = max(_collision_geoms(body, [_BOX]), key=lambda g: float(np.prod(g.size)))
    heights = [0.0, *(child.pos[2] for child in body.bodies)]
    bottom, top = min(heights), max(heights)
    _add_visual(
        body, f"{body.name}_trunk", "pelvis" if body.name == desc.ROOT_LINK else "shell", _BOX,
        pos=[box.pos[0], box.pos[1], (bottom + top) / 2],
        size=[box.size[0], box.size[1], (top - bottom) / 2],
    )  # fmt: skip
    girdle_middle = (np.array(left.pos) + right.pos) / 2
    for sphere in _collision_geoms(body, [_SPHERE]):
        if sphere.pos[2] > girdle_middle[2]:
            _add_head(body, sphere, girdle_middle)


def _add_head(body: mujoco.MjsBody, sphere: mujoco.MjsGeom, neck_base: np.ndarray) -> None:
    """A head on a collision sphere, with a visor on its face and a neck to ``neck_base``."""
    radius = sphere.size[0]
    _add_visual(body, f"{body.name}_head", "shell", _SPHERE, pos=sphere.pos, size=[radius, 0, 0])
    _add_visual(
        body, f"{body.name}_visor", "joint", _ELLIPSOID, pos=sphere.pos + _VISOR_POS * radius,
        size=_VISOR_SIZE * radius,
    )  # fmt: skip
    _add_capsule(body, f"{body.name}_neck", "joint", neck_base, sphere.pos, _NECK_RADIUS * radius)


def _add_foot(ankle: mujoco.MjsBody, sole: mujoco.MjsBody) -> None:
    """A box on the sole's collision box, and a post from the ankle joint down to its top."""
    (box,) = _collision_geoms(sole, [_BOX])
    bottom = box.pos[2] - box.size[2]  # the sole frame lies on the sole box's underside
    _add_visual(
        sole, f"{sole.name}_foot", "foot", _BOX,
        pos=[box.pos[0], box.pos[1], bottom + _FOOT_HEIGHT_M / 2],
        size=[box.size[0], box.size[1], _FOOT_HEIGHT_M / 2],
    )  # fmt: skip
    top = np.zeros(3)
    mujoco.mju_rotVecQuat(top, np.array([0.0, 0.0, bottom + _FOOT_HEIGHT_M]), sole.quat)
    _add_capsule(
        ankle, f"{sole.name}_ankle", "joint", [0, 0, 0], sole.pos + top, _bone_radius(ankle)
    )


def _add_hand(body: mujoco.MjsBody) -> None:
    """A bone to the farthest collision geom of a link without children, drawn as the hand."""
    end = max(_collision_geoms(body), key=lambda g: float(np.linalg.norm(g.pos)))
    _add_capsule(body, f"{body.name}_to_hand", "shell", [0, 0, 0], end.pos, _bone_radius(body))
    _add_visual(body, f"{body.name}_hand", "joint", end.type, pos=end.pos, size=end.size)


def _draw_link(body: mujoco.MjsBody) -> None:
    """The visual geoms of one link (see the module's docstring)."""
    if not _in_spine(body):
        _add_housings(body)
    pair = _mirror_pair(body)
    if pair is not None:
        _add_trunk(body, *pair)
        return
    children = list(body.bodies)
    if not children and body.name not in desc.SOLE_FRAMES:
        _add_hand(body)
    for child in children:
        if child.name in desc.SOLE_FRAMES:
            _add_foot(body, child)
        elif np.linalg.norm(child.pos) > _TOL_M:
            _add_bone(body, child)


def add_robot_visuals(spec: mujoco.MjSpec) -> None:
    """Move the robot's geoms to :data:`COLLISION_GROUP`; draw it in :data:`VISUAL_GROUP`."""
    root = spec.body(desc.ROOT_LINK)
    links = [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]
    for link in links:
        for geom in link.geoms:
            geom.group = COLLISION_GROUP
    for name, (rgba, specular, shininess) in _MATERIALS.items():
        spec.add_material(name=name, rgba=list(rgba), specular=specular, shininess=shininess)
    for link in links:
        _draw_link(link)


def light_scene(spec: mujoco.MjSpec) -> None:
    """Floor material, sky, head light and two directional lights that follow the robot.

    The sun shines straight down and casts the shadows: MuJoCo draws a directional light's
    shadows in a box around the light (``vis.map.shadowclip``) and a slanted one speckles
    the floor beyond it, which a vertical one leaves clean. The key light, slanted from the
    front-left and casting no shadow, models the robot's shapes.
    """
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.quality.offsamples = 8
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.72, 0.82, 0.93], rgb2=[0.97, 0.98, 1.0], width=512, height=3072,
    )  # fmt: skip
    grid = spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.80, 0.82, 0.84], rgb2=[0.68, 0.71, 0.74], width=512, height=512,
    )  # fmt: skip
    floor = spec.add_material(name=FLOOR_MATERIAL, texrepeat=[8, 8])
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = grid.name
    root = spec.body(desc.ROOT_LINK)
    directional = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    follow = mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    root.add_light(
        name="sun", type=directional, mode=follow, pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0],
        diffuse=[0.4, 0.4, 0.4], specular=[0.2, 0.2, 0.2], castshadow=True,
    )  # fmt: skip
    root.add_light(
        name="key", type=directional, mode=follow, pos=[2.0, 1.0, 2.0], dir=[-2.0, -1.0, -2.0],
        diffuse=[0.35, 0.35, 0.35], specular=[0.2, 0.2, 0.2], castshadow=False,
    )  # fmt: skip
