"""Robot models: placo and MuJoCo agree (mass, COM, foot frames, velocities), scenes compile and simulate."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio
import pytest

from controller.support import Side
from models.robots import FOOT_FRAMES, ROBOTS, SOLE_GEOMS, SOLE_SOLREF, load_robot, robots_dir
from models.terrain import Block, Terrain

NAMES = sorted(ROBOTS)
FLAT = Terrain()
STAIRS = Terrain(kind="stairs", start=0.5, rise=0.03, run=0.25, count=3)


@pytest.fixture(scope="module", params=NAMES)
def robot(request):
    return load_robot(request.param)


def compile_scene(robot, terrain, meshes=False):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # MuJoCo compile warnings are UserWarnings
        model = robot.mj_spec(terrain, meshes=meshes).compile()
    return model, mujoco.MjData(model)


def assert_no_mj_warning(data):
    for w in range(int(mujoco.mjtWarning.mjNWARNING)):
        assert data.warning[w].number == 0, f"MuJoCo warning {mujoco.mjtWarning(w).name}"


def robot_terrain_contacts(model, data):
    """Names of the robot geoms touching the terrain."""
    names = set()
    for c in data.contact[: data.ncon]:
        g1, g2 = model.geom(c.geom1).name, model.geom(c.geom2).name
        names.add(g2 if g1.startswith("terrain_") else g1)
    return names


def random_placo_q(robot, rng):
    q = np.zeros(robot.nq)
    q[0:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[robot.actuator_q_index] = rng.uniform(*robot.joint_range.T)
    return q


def test_unknown_robot_names_the_valid_ones():
    with pytest.raises(ValueError, match="nao.*g1.*talos"):
        load_robot("nao")


def test_properties_in_actuator_order(robot):
    model, data = compile_scene(robot, FLAT)
    assert model.nu == robot.nu == len(robot.joint_names)
    assert [model.actuator(i).name for i in range(model.nu)] == list(robot.joint_names)
    assert [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)] == list(robot.joint_names)
    np.testing.assert_array_equal(model.actuator_forcerange[:, 1], robot.effort_limits)
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], robot.kp)
    np.testing.assert_array_equal(model.actuator_biasprm[:, 2], -robot.kv)
    np.testing.assert_array_equal(model.dof_armature[6:], robot.armature)
    assert model.opt.timestep == 0.001 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.all(robot.kp > 0) and np.all(robot.effort_limits > 0)
    # ctrl_from_placo_q puts each joint angle on the actuator that drives it
    q = random_placo_q(robot, np.random.default_rng(1))
    data.qpos[:] = robot.mj_qpos_from_placo_q(q)
    ctrl = robot.ctrl_from_placo_q(q)
    np.testing.assert_array_equal(ctrl, data.qpos[model.jnt_qposadr[model.actuator_trnid[:, 0]]])


def test_urdf_effort_limits():
    g1 = load_robot("g1")
    limits = dict(zip(g1.joint_names, g1.effort_limits))
    assert limits["left_knee_joint"] == 139.0 and limits["right_ankle_roll_joint"] == 35.0
    talos = load_robot("talos")
    assert dict(zip(talos.joint_names, talos.effort_limits))["leg_left_4_joint"] == 300.0


@pytest.mark.parametrize("name", NAMES)
def test_sole_matches_the_urdf_foot_contacts(name):
    """The sole plane is the lowest point of the URDF's own foot collision geometry, centred on it in x."""
    spec = ROBOTS[name]
    root = ET.parse(robots_dir() / spec.urdf).getroot()
    link = root.find(f"link[@name='{spec.ankle_links[0]}']")
    lo, hi = [], []
    for collision in link.findall("collision"):
        xyz = np.array([float(v) for v in collision.find("origin").get("xyz").split()])
        shape = collision.find("geometry")[0]
        half = (np.full(3, float(shape.get("radius"))) if shape.tag == "sphere"
                else 0.5 * np.array([float(v) for v in shape.get("size").split()]))  # fmt: skip
        lo.append(xyz - half)
        hi.append(xyz + half)
    lo, hi = np.min(lo, axis=0), np.max(hi, axis=0)
    assert -lo[2] == pytest.approx(spec.sole_depth, abs=1e-9)
    assert 0.5 * (lo[0] + hi[0]) == pytest.approx(spec.sole_offset_x, abs=1e-9)
    assert hi[0] - lo[0] == pytest.approx(spec.sole_size[0], abs=1e-9)
    assert spec.sole_size[1] <= hi[1] - lo[1] + 1e-9


def test_only_the_contact_geoms_collide(robot):
    model, _ = compile_scene(robot, FLAT, meshes=True)
    robot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    colliding = {model.geom(g).name for g in robot_geoms if model.geom_contype[g] or model.geom_conaffinity[g]}
    assert colliding == {f"{s}_{part}" for s in ("left", "right") for part in ("sole", "foot_box", "shin")}
    meshes = [g for g in robot_geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(meshes) > 20  # the visual meshes are kept (for rendering), without contact


@pytest.mark.parametrize("terrain", [FLAT, STAIRS], ids=["flat", "stairs"])
def test_scene_steps_without_warnings(robot, terrain):
    model, data = compile_scene(robot, terrain, meshes=terrain is FLAT)
    data.qpos[:] = robot.standing_qpos(terrain)
    q_stand = robot.ctrl_from_placo_q(robot.placo_q_from_mj_qpos(data.qpos))
    rng = np.random.default_rng(0)
    z0 = data.qpos[2]
    for step in range(1000):  # 1 s; a new small random target every 0.1 s
        if step % 100 == 0:
            data.ctrl[:] = q_stand + rng.normal(scale=0.02, size=robot.nu)
        mujoco.mj_step(model, data)
    assert_no_mj_warning(data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.qpos[2] > 0.9 * z0


def test_placo_and_mujoco_agree(robot):
    model, data = compile_scene(robot, STAIRS)
    placo_robot = robot.placo_robot()
    base = model.body(robot.profile.base_link).id
    assert placo_robot.total_mass() == pytest.approx(model.body_subtreemass[base], abs=1e-9)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_placo_q(robot, rng)
        placo_robot.state.q = q
        placo_robot.update_kinematics()
        data.qpos[:] = robot.mj_qpos_from_placo_q(q)
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.subtree_com[base], placo_robot.com_world(), atol=1e-6)
        for frame in FOOT_FRAMES.values():
            T_world_foot = placo_robot.get_T_world_frame(frame)
            np.testing.assert_allclose(data.site(frame).xpos, T_world_foot[:3, 3], atol=1e-6)
            np.testing.assert_allclose(data.site(frame).xmat.reshape(3, 3), T_world_foot[:3, :3], atol=1e-6)
        np.testing.assert_allclose(robot.placo_q_from_mj_qpos(data.qpos), q, atol=1e-12)


def test_velocity_maps(robot):
    """MuJoCo COM velocity (finite difference) equals pinocchio's for the mapped velocity."""
    model, data = compile_scene(robot, FLAT)
    placo_robot = robot.placo_robot()
    base = model.body(robot.profile.base_link).id
    rng = np.random.default_rng(3)

    def mj_com(qpos):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        return data.subtree_com[base].copy()

    for _ in range(3):
        q = random_placo_q(robot, rng)
        qd = rng.normal(size=robot.nv)
        pin_data = placo_robot.model.createData()
        pinocchio.centerOfMass(placo_robot.model, pin_data, q, qd)
        v_world_com = pin_data.vcom[0].copy()

        qpos, qvel = robot.mj_qpos_from_placo_q(q), robot.mj_qvel_from_placo_qd(q, qd)
        eps = 1e-6
        ends = []
        for sign in (1.0, -1.0):
            qpos_eps = qpos.copy()
            mujoco.mj_integratePos(model, qpos_eps, qvel, sign * eps)
            ends.append(mj_com(qpos_eps))
        np.testing.assert_allclose((ends[0] - ends[1]) / (2 * eps), v_world_com, atol=1e-6)
        np.testing.assert_allclose(robot.placo_qd_from_mj_qvel(qpos, qvel), qd, atol=1e-12)

        # the test is sensitive: copying the base linear velocity without rotating it is wrong
        raw = qvel.copy()
        raw[0:3] = qd[0:3]
        qpos_eps = qpos.copy()
        mujoco.mj_integratePos(model, qpos_eps, raw, eps)
        assert np.abs((mj_com(qpos_eps) - mj_com(qpos)) / eps - v_world_com).max() > 1e-3


@pytest.mark.parametrize("terrain", [FLAT, STAIRS], ids=["flat", "stairs"])
def test_standing_pose_holds(robot, terrain):
    feet = {Side.LEFT: None, Side.RIGHT: None}
    if terrain is STAIRS:  # both soles on the first tread
        feet = {s: (0.65, s.lateral_sign * 0.5 * robot.profile.stance_width) for s in Side}
    q = robot.standing_placo_q(terrain, feet[Side.LEFT], feet[Side.RIGHT])
    placo_robot = robot.placo_robot()
    placo_robot.state.q = q
    placo_robot.update_kinematics()
    p_soles = [placo_robot.get_T_world_frame(f)[:3, 3] for f in FOOT_FRAMES.values()]
    ground = terrain.height_at(p_soles[0][0])
    for p in p_soles:
        assert p[2] == pytest.approx(ground, abs=1e-6)
    assert np.all(np.abs(placo_robot.get_T_world_frame("left_foot")[:3, :3] - np.eye(3)) < 1e-6)
    com = placo_robot.com_world()
    np.testing.assert_allclose(com[:2], 0.5 * (p_soles[0][:2] + p_soles[1][:2]), atol=1e-3)
    assert com[2] - ground == pytest.approx(robot.profile.com_height, abs=1e-3)

    model, data = compile_scene(robot, terrain)
    data.qpos[:] = robot.mj_qpos_from_placo_q(q)
    data.ctrl[:] = robot.ctrl_from_placo_q(q)
    z0 = data.qpos[2]
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert_no_mj_warning(data)
    assert data.qpos[2] > 0.9 * z0
    assert robot_terrain_contacts(model, data) == set(SOLE_GEOMS.values())
    sole_ids = {model.geom(g).id for g in SOLE_GEOMS.values()}
    for c in data.contact[: data.ncon]:
        if c.geom1 in sole_ids or c.geom2 in sole_ids:
            np.testing.assert_allclose(c.solref, SOLE_SOLREF)


def test_toe_and_shin_strikes_are_contacts(robot):
    """A riser just in front of the toes, or a block in front of the shin, touches the collision geometry."""
    spec = robot.profile
    x_toe = spec.foot_box[1] - spec.sole_offset_x  # world x of the toes, sole centres at x = 0
    riser = Terrain(kind="stairs", start=x_toe - 0.01, rise=0.05, run=0.3, count=1)
    model, data = compile_scene(robot, riser)
    data.qpos[:] = robot.standing_qpos(FLAT)
    mujoco.mj_forward(model, data)
    assert {"left_foot_box", "right_foot_box"} <= robot_terrain_contacts(model, data)

    model, data = compile_scene(robot, FLAT)
    data.qpos[:] = robot.standing_qpos(FLAT)
    mujoco.mj_forward(model, data)
    p_shin = data.geom("left_shin").xpos
    block = Block(x0=p_shin[0] + spec.shin_radius - 0.01, x1=p_shin[0] + 1.0, height=p_shin[2])
    model, data = compile_scene(robot, Terrain(kind="blocks", blocks=(block,)))
    data.qpos[:] = robot.standing_qpos(FLAT)
    mujoco.mj_forward(model, data)
    assert {"left_shin", "right_shin"} <= robot_terrain_contacts(model, data)


@pytest.mark.parametrize("name", NAMES)
def test_pd_gains_are_stable_with_the_real_joint_inertia(name):
    """The explicit-stiffness bound wn dt < 2 holds with the joint's real inertia (the mass-matrix diagonal at
    the standing pose, armature included), not only with the armature the gains were designed on."""
    robot = load_robot(name)
    model = robot.mj_spec(Terrain(), meshes=False).compile()
    data = mujoco.MjData(model)
    data.qpos[:] = robot.standing_qpos(Terrain())
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dof = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    wn_dt = np.sqrt(robot.kp / np.diag(M)[dof]) * model.opt.timestep
    assert np.all(np.diag(M)[dof] >= robot.armature)
    assert wn_dt.max() < 2.0, robot.joint_names[int(np.argmax(wn_dt))]
    assert wn_dt.max() < 0.65  # measured: TALOS at most 0.30, G1 0.58 (the ankle roll on its light link)
