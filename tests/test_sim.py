"""The simulated HRP-4: standing with the position servos, pushes, bad input, rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jis_gym.robot import description as desc
from jis_gym.robot.model import RobotModel
from jis_gym.sim.simulator import Measurement, Push, Simulator
from jis_gym.sim.world import WorldConfig

# --- helpers ---------------------------------------------------------------------------


def _sole_corners(m: Measurement) -> np.ndarray:
    """``(8, 2)`` ground-plane corners of both sole boxes."""
    hx, hy = desc.SOLE_SIZE_M[0] / 2, desc.SOLE_SIZE_M[1] / 2
    local = np.array([[hx, hy, 0], [hx, -hy, 0], [-hx, -hy, 0], [-hx, hy, 0]])
    return np.vstack(
        [(p + local @ R.T)[:, :2] for p, R in zip(m.sole_positions, m.sole_rotations, strict=True)]
    )


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull vertices (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _inside_margin(hull: np.ndarray, point: np.ndarray) -> float:
    """Signed distance of ``point`` to the hull boundary, > 0 inside."""
    distances = []
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)  # inward for CCW
        distances.append(float(normal @ (point - a)))
    return min(distances)


def test_hull_helpers() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    hull = _convex_hull(square)
    assert len(hull) == 4
    assert _inside_margin(hull, np.array([0.5, 0.5])) == pytest.approx(0.5)
    assert _inside_margin(hull, np.array([1.5, 0.5])) < 0


def _run(sim: Simulator, seconds: float, q_ref: np.ndarray) -> dict:
    """Hold ``q_ref`` for ``seconds``; collect the standing statistics."""
    start = sim.measure()
    stats = {
        "start": start, "slip": 0.0, "min_com_z": start.com[2], "lost_contact": 0,
        "other_contact": 0, "min_zmp_margin": np.inf,
    }  # fmt: skip
    m = start
    for _ in range(round(seconds / sim.dt)):
        m = sim.step(q_ref)
        slip = np.abs(m.sole_positions[:, :2] - start.sole_positions[:, :2]).max()
        stats["slip"] = max(stats["slip"], float(slip))
        stats["min_com_z"] = min(stats["min_com_z"], float(m.com[2]))
        stats["lost_contact"] += int(not m.contact.all())
        stats["other_contact"] += int(m.other_contact)
        if np.all(np.isfinite(m.zmp)):
            margin = _inside_margin(_convex_hull(_sole_corners(m)), m.zmp)
        else:
            margin = -np.inf
        stats["min_zmp_margin"] = min(stats["min_zmp_margin"], margin)
    stats["end"] = m
    stats["drift"] = float(np.linalg.norm(m.com - start.com))
    return stats


# --- standing --------------------------------------------------------------------------


def test_initial_posture() -> None:
    sim = Simulator()
    m = sim.measure()
    assert m.time_s == 0.0
    assert m.contact.all() and not m.other_contact
    np.testing.assert_allclose(m.com[2], 0.77, atol=0.005)
    np.testing.assert_allclose(m.sole_positions[:, 2], 0.0, atol=1e-3)
    assert abs(m.sole_positions[0, 1] - m.sole_positions[1, 1]) == pytest.approx(0.20, abs=0.005)
    for R in m.sole_rotations:  # soles flat
        assert R[2, 2] == pytest.approx(1.0, abs=1e-4)
    assert m.normal_force.sum() == pytest.approx(desc.TOTAL_MASS_KG * 9.81, rel=0.01)


def test_stands_ten_seconds() -> None:
    """Half-sitting held by the servos: the robot stays up for 10 s.

    Measured: CoM drift 1.0 mm, sole slip 0.28 mm; about 0.3 s of wall time here, so this
    runs with the fast tests.
    """
    sim = Simulator()
    stats = _run(sim, 10.0, sim.half_sitting())
    assert stats["end"].time_s == pytest.approx(10.0)
    assert stats["drift"] < 0.005
    assert stats["slip"] < 0.001
    assert stats["lost_contact"] == 0
    assert stats["other_contact"] == 0
    assert stats["min_zmp_margin"] > 0.0
    assert stats["min_com_z"] > 0.75


def test_push_from_front_still_standing() -> None:
    """40 N for 0.1 s from the front (measured: survives 80 N, falls at 100 N)."""
    sim = Simulator()
    sim.set_pushes([Push(angle_deg=0.0, magnitude_n=40.0, start_s=1.0, duration_s=0.1)])
    stats = _run(sim, 4.0, sim.half_sitting())
    assert stats["min_com_z"] > 0.7
    assert stats["other_contact"] == 0
    assert stats["end"].contact.all()
    assert stats["end"].com[2] > 0.75


def test_push_force_direction_and_timing() -> None:
    sim = Simulator()
    q_ref = sim.half_sitting()
    sim.set_pushes([Push(angle_deg=90.0, magnitude_n=30.0, start_s=0.05, duration_s=0.02)])
    forces = [sim.step(q_ref).push_force for _ in range(10)]
    np.testing.assert_allclose(forces[0], 0.0)
    np.testing.assert_allclose(forces[5], [0.0, -30.0, 0.0], atol=1e-12)  # from the left: −y
    np.testing.assert_allclose(forces[9], 0.0)
    front = Push(angle_deg=0.0, magnitude_n=10.0, start_s=0.0)
    np.testing.assert_allclose(front.force(0.05), [-10.0, 0.0, 0.0])
    np.testing.assert_allclose(front.force(0.1), 0.0)


def test_measurement_is_consistent(robot: RobotModel) -> None:
    """All fields of a measurement refer to the same state (also while moving)."""
    sim = Simulator()
    sim.set_pushes([Push(angle_deg=30.0, magnitude_n=60.0, start_s=0.0, duration_s=0.2)])
    q_ref = sim.half_sitting()
    for _ in range(15):
        m = sim.step(q_ref)
        kin = robot.kinematics(m.q, m.v)
        np.testing.assert_allclose(m.com, kin.com, atol=1e-9)
        np.testing.assert_allclose(m.com_velocity, kin.com_velocity, atol=1e-9)
        for i, name in enumerate(desc.SOLE_FRAMES):
            np.testing.assert_allclose(m.sole_positions[i], kin.frames[name].position, atol=1e-9)
            np.testing.assert_allclose(m.sole_rotations[i], kin.frames[name].rotation, atol=1e-9)
    assert np.linalg.norm(m.com_velocity) > 1e-3  # the check above ran on a moving robot


def test_reset_placement() -> None:
    sim = Simulator()
    m = sim.reset(base_xy_yaw=(0.5, -0.3, math.pi / 2), settle_s=0.2)
    assert m.time_s == 0.0
    np.testing.assert_allclose(m.com[:2], [0.5, -0.3], atol=0.02)
    assert m.sole_positions[0, 0] < m.sole_positions[1, 0]  # left sole on −x after +90° yaw
    np.testing.assert_allclose(sim.joint_positions(), sim.half_sitting(), atol=0.02)


# --- bad input -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator()


def test_command_with_nan_raises(sim: Simulator) -> None:
    q = sim.half_sitting()
    q[3] = np.nan
    with pytest.raises(ValueError, match="q_ref"):
        sim.step(q)
    with pytest.raises(ValueError, match="qdot_ref"):
        sim.step(sim.half_sitting(), np.full(desc.N_JOINTS, np.inf))


def test_command_with_wrong_shape_raises(sim: Simulator) -> None:
    with pytest.raises(ValueError, match=r"q_ref must have shape \(20,\)"):
        sim.step(np.zeros(19))
    with pytest.raises(ValueError, match="q_ref"):
        sim.step(np.zeros((20, 1)))
    with pytest.raises(ValueError, match="qdot_ref"):
        sim.step(sim.half_sitting(), np.zeros(26))
    with pytest.raises(ValueError, match="joint_positions"):
        sim.reset(joint_positions=np.zeros(27))


def test_unknown_joint_name_raises() -> None:
    assert desc.joint_index("L_KNEE_P") == 11
    with pytest.raises(ValueError, match="joint name 'NECK_Y'"):
        desc.joint_index("NECK_Y")


def test_bad_push_raises(sim: Simulator) -> None:
    with pytest.raises(ValueError, match="duration_s"):
        Push(angle_deg=0.0, magnitude_n=40.0, start_s=1.0, duration_s=-0.1)
    with pytest.raises(ValueError, match="magnitude_n"):
        Push(angle_deg=0.0, magnitude_n=-1.0, start_s=1.0)
    with pytest.raises(ValueError, match="start_s"):
        Push(angle_deg=0.0, magnitude_n=1.0, start_s=-1.0)
    with pytest.raises(ValueError, match="angle_deg"):
        Push(angle_deg=math.nan, magnitude_n=1.0, start_s=0.0)
    with pytest.raises(ValueError, match="pushes"):
        sim.set_pushes([(0.0, 40.0, 1.0)])  # type: ignore[list-item]


def test_bad_settle_time_raises(sim: Simulator) -> None:
    with pytest.raises(ValueError, match="settle_s"):
        sim.reset(settle_s=-1.0)


# --- rendering -------------------------------------------------------------------------


def test_acceleration_actuation_realises_the_commanded_joint_accelerations() -> None:
    """With ``actuation="acceleration"`` every joint follows q̈_j exactly while the soles are
    on the floor: the velocities change by u·Δt over each tick and the positions integrate
    it (the base moves as the dynamics and the contacts make it)."""
    sim = Simulator(WorldConfig(actuation="acceleration"))
    m = sim.measure()
    q0 = m.q[7:].copy()
    ticks = 60
    k = np.arange(desc.N_JOINTS)
    u_of = lambda i: 0.8 * np.sin(0.3 * i + k) * (k < 8) + 0.1 * np.cos(0.2 * i) * (k >= 8)  # noqa: E731
    qdot_expected = np.zeros(desc.N_JOINTS)
    q_expected = q0.copy()
    for i in range(ticks):
        u = u_of(i)
        # Each physics step is an (implicit-fast) Euler step with this acceleration.
        for _ in range(sim.config.substeps):
            qdot_expected = qdot_expected + sim.config.physics_dt_s * u
            q_expected = q_expected + sim.config.physics_dt_s * qdot_expected
        m = sim.step(q0, None, joint_acceleration=u)
    np.testing.assert_allclose(m.v[6:], qdot_expected, atol=1e-8)
    np.testing.assert_allclose(m.q[7:], q_expected, atol=1e-8)
    assert sim.saturated_steps == 0
    assert m.contact.all()
    # The same commands with position servos do not give these joint motions.
    servo = Simulator()
    for _ in range(ticks):
        ms = servo.step(q_expected, qdot_expected)
    assert np.max(np.abs(ms.v[6:] - qdot_expected)) > 1e-3


def test_acceleration_actuation_bad_input() -> None:
    with pytest.raises(ValueError, match="actuation must be one of"):
        WorldConfig(actuation="torque")
    with pytest.raises(ValueError, match="contact_solref"):
        WorldConfig(contact_solref=(0.001, 1.0))
    sim = Simulator(WorldConfig(actuation="acceleration"))
    q = sim.joint_positions()
    with pytest.raises(ValueError, match="joint_acceleration is required"):
        sim.step(q)
    with pytest.raises(ValueError, match="joint_acceleration"):
        sim.step(q, None, joint_acceleration=np.full(desc.N_JOINTS, np.nan))


def test_render_rgb_frame(sim: Simulator) -> None:
    from jis_gym.sim.render import render_rgb

    sim.reset(settle_s=0.0)
    frame = render_rgb(sim.model, sim.data, width=320, height=240)
    assert frame.dtype == np.uint8
    assert frame.shape == (240, 320, 3)
    assert frame.std() > 5.0  # not uniform
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


def test_frame_renderer_png_and_mp4(sim: Simulator, tmp_path) -> None:
    import imageio.v3 as iio

    from jis_gym.sim.render import FrameRenderer, save_png, write_mp4

    q_ref = sim.half_sitting()
    sim.reset(settle_s=0.0)
    with FrameRenderer(sim.model, width=160, height=120) as renderer:
        frames = []
        for _ in range(5):
            sim.step(q_ref)
            frames.append(renderer.render(sim.data))
    assert all(f.shape == (120, 160, 3) and f.dtype == np.uint8 for f in frames)
    with pytest.raises(RuntimeError, match="closed"):
        renderer.render(sim.data)
    png = save_png(tmp_path / "frame.png", frames[-1])
    np.testing.assert_array_equal(iio.imread(png), frames[-1])
    mp4 = write_mp4(tmp_path / "clip.mp4", frames, fps=10)
    assert mp4.stat().st_size > 0


def test_render_bad_input(sim: Simulator) -> None:
    from jis_gym.sim.render import FrameRenderer, save_png

    with pytest.raises(ValueError, match="camera"):
        FrameRenderer(sim.model, camera="nose")
    with pytest.raises(ValueError, match="width"):
        FrameRenderer(sim.model, width=100000)
    with pytest.raises(ValueError, match="rgb"):
        save_png("unused.png", np.zeros((4, 4), dtype=np.uint8))


# --- command line ----------------------------------------------------------------------


def test_demo_stand(tmp_path, capsys) -> None:
    from jis_gym.cli import demo_main

    png = tmp_path / "stand.png"
    assert demo_main(["stand", "--seconds", "0.5", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "CoM height" in out and "standing" in out and "wall time" in out
    assert png.stat().st_size > 0


def test_eval_stub(capsys) -> None:
    from jis_gym.cli import eval_main

    assert eval_main([]) == 2  # no command: usage
    out = capsys.readouterr().out
    assert "usage: jis-eval" in out and "push-campaign" in out


# --- visual geometry and lighting ----------------------------------------------------------


def _model_without_visuals(config: WorldConfig | None = None):
    """The world as :func:`~jis_gym.sim.world.build_model` compiles it, minus the drawn robot."""
    from jis_gym.sim.visuals import VISUAL_GROUP
    from jis_gym.sim.world import build_spec

    spec = build_spec(config or WorldConfig())
    for geom in [g for g in spec.geoms if g.group == VISUAL_GROUP]:
        spec.delete(geom)
    return spec.compile()


def _posed(model, seed: int = 7):
    """MjData at a random posture (joints within their limits), kinematics computed."""
    import mujoco

    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    data.qpos[3:7] = rng.normal(size=4) / 2 + [1.0, 0.0, 0.0, 0.0]
    data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
    for name in desc.ACTUATED_JOINTS:
        joint = model.joint(name)
        data.qpos[joint.qposadr[0]] = rng.uniform(*joint.range)
    mujoco.mj_forward(model, data)
    return data


def _capsule_ends(model, data, g: int) -> tuple[np.ndarray, np.ndarray]:
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g, 1]
    return data.geom_xpos[g] - axis, data.geom_xpos[g] + axis


def _inside(model, data, g: int, point: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether ``point`` lies in geom ``g`` (capsule, cylinder, box, sphere or ellipsoid)."""
    import mujoco

    local = data.geom_xmat[g].reshape(3, 3).T @ (point - data.geom_xpos[g])
    size, kind = model.geom_size[g], model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        local[2] -= np.clip(local[2], -size[1], size[1])
        return bool(np.linalg.norm(local) <= size[0] + tol)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return bool(np.hypot(*local[:2]) <= size[0] + tol and abs(local[2]) <= size[1] + tol)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return bool(np.all(np.abs(local) <= size + tol))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return bool(np.linalg.norm(local) <= size[0] + tol)
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return bool(np.sum((local / size) ** 2) <= 1.0 + tol)
    raise AssertionError(f"unexpected geom type {kind}")


def test_visual_geoms_draw_every_link_without_contacts(mj_model) -> None:
    from jis_gym.sim.render import scene_option
    from jis_gym.sim.visuals import COLLISION_GROUP, VISUAL_GROUP

    robot_geoms = np.flatnonzero(mj_model.geom_bodyid > 0)
    visual = robot_geoms[mj_model.geom_group[robot_geoms] == VISUAL_GROUP]
    collision = robot_geoms[mj_model.geom_group[robot_geoms] != VISUAL_GROUP]
    # 18 joint housings (all hinges but the chest's two), 6 bones, 2 forearms with their
    # hands, 2 girdles with their trunks, head, visor and neck, 2 feet with their ankles.
    assert len(visual) == 18 + 6 + 2 * 2 + 2 * 2 + 3 + 2 * 2
    assert not mj_model.geom_contype[visual].any() and not mj_model.geom_conaffinity[visual].any()
    assert np.all(mj_model.geom_group[collision] == COLLISION_GROUP)
    assert mj_model.geom_group[mj_model.geom("floor").id] == 0
    # Every link is drawn: its origin (its joint) lies in a visual geom, and every link but
    # the chest's pitch link (a point between the pelvis and the torso) owns visual geoms.
    data = _posed(mj_model)
    bodies = range(1, mj_model.nbody)
    for b in bodies:
        assert any(_inside(mj_model, data, g, data.xpos[b]) for g in visual), mj_model.body(b).name
    undrawn = {mj_model.body(b).name for b in bodies} - {
        mj_model.body(b).name for b in mj_model.geom_bodyid[visual]
    }
    assert undrawn == {"chest_p_link"}
    # The renderer draws the floor and the visual geoms, not the collision volumes.
    drawn = np.flatnonzero(scene_option().geomgroup)
    assert 0 in drawn and VISUAL_GROUP in drawn and COLLISION_GROUP not in drawn


def test_visual_capsules_connect_the_joints(mj_model) -> None:
    import mujoco

    from jis_gym.sim.visuals import VISUAL_GROUP

    data = _posed(mj_model, seed=11)
    joints = data.xpos[1:]
    visual = np.flatnonzero((mj_model.geom_group == VISUAL_GROUP) & (mj_model.geom_bodyid > 0))
    capsules = visual[mj_model.geom_type[visual] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    joint_to_joint = []
    for g in capsules:
        at_joint = []
        for end in _capsule_ends(mj_model, data, g):
            at = bool(np.min(np.linalg.norm(joints - end, axis=1)) <= 1e-9)
            # An end not at a joint lies in the drawn end effector (hand, head, foot) it holds.
            assert at or any(_inside(mj_model, data, o, end) for o in visual if o != g), (
                mj_model.geom(g).name
            )
            at_joint.append(at)
        if all(at_joint):
            joint_to_joint.append(mj_model.geom(g).name)
    # Thigh, shank and upper arm of each side, the hips' and the shoulders' girdles.
    assert len(joint_to_joint) == 8, joint_to_joint
    assert all("_to_" in n or n.endswith("_girdle") for n in joint_to_joint)


def test_visual_geoms_leave_the_mass_and_the_physics_unchanged(mj_model, monkeypatch) -> None:
    from jis_gym.sim import simulator
    from jis_gym.sim.visuals import VISUAL_GROUP

    bare = _model_without_visuals()
    assert mj_model.body_mass.sum() == pytest.approx(38.0549, abs=1e-4)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos"):
        np.testing.assert_array_equal(getattr(mj_model, field), getattr(bare, field))
    kept = mj_model.geom_group != VISUAL_GROUP
    assert kept.sum() == bare.ngeom
    for field in ("geom_type", "geom_size", "geom_pos", "geom_quat", "geom_bodyid",
                  "geom_contype", "geom_conaffinity", "geom_friction", "geom_solref"):  # fmt: skip
        np.testing.assert_array_equal(getattr(mj_model, field)[kept], getattr(bare, field))

    def stand(sim: Simulator) -> np.ndarray:
        q_ref = sim.half_sitting()
        return np.array([sim.step(q_ref).qpos for _ in range(200)])

    drawn = stand(Simulator())
    monkeypatch.setattr(simulator, "build_model", _model_without_visuals)
    undrawn = Simulator()
    assert undrawn.model.ngeom == bare.ngeom
    np.testing.assert_array_equal(drawn, stand(undrawn))


def test_rendered_frame_is_lit_and_hides_the_collision_geoms(sim: Simulator) -> None:
    import mujoco

    from jis_gym.sim.render import DEFAULT_CAMERA, scene_option
    from jis_gym.sim.visuals import COLLISION_GROUP

    sim.reset(settle_s=0.0)
    option = scene_option()
    with mujoco.Renderer(sim.model, 120, 160) as renderer:
        renderer.update_scene(sim.data, camera=DEFAULT_CAMERA, scene_option=option)
        frame = renderer.render().astype(int)
        option.geomgroup[COLLISION_GROUP] = 1
        renderer.update_scene(sim.data, camera=DEFAULT_CAMERA, scene_option=option)
        with_collisions = renderer.render().astype(int)
    assert frame[:30].mean() > 180  # a light sky
    assert frame[90:].mean() > 120  # a light floor
    assert np.abs(with_collisions - frame).max() > 50  # drawn only on request
