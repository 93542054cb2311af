"""Humanoid robot models from example-robot-data, for placo (kinematics) and MuJoCo (physics).

Everything robot-specific is data in a `RobotProfile` (one module a robot: models/talos.py, models/g1.py); `load_robot(name)` turns it into a
`RobotModel` that builds a fresh `placo.HumanoidRobot`, a MuJoCo scene (`mujoco.MjSpec`) on a `Terrain`, and
maps states between the two by joint name.

Frames. Both models share one URDF text with three fixed frames added: `left_foot` / `right_foot` at the centre
of the sole contact area on the sole plane (orientation of the ankle link: the point a footstep plan places)
and `trunk` (at the trunk link). MuJoCo also gets sites `left_foot` / `right_foot` at the same places.

Conventions (checked in tests/test_models.py):
  placo q  = [p_world_base (3), quat_world_base xyzw (4), joints]   (pinocchio)
  placo qd = [v_base in the BASE frame (3), w_base in the base frame (3), joints]   (pinocchio, local)
  MuJoCo qpos = [p_world_base (3), quat_world_base wxyz (4), joints]
  MuJoCo qvel = [v_base in the WORLD frame (3), w_base in the base frame (3), joints]   (freejoint)
Joint values sit at different indices in the two vectors: always go through the maps of `RobotModel`.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import pkgutil
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from controller.support import Side, SoleShape
from models.profile import JointGroup, Profile, RobotProfile
from models.terrain import Terrain

FOOT_FRAMES = {Side.LEFT: "left_foot", Side.RIGHT: "right_foot"}  # placo frames == MuJoCo sites
SOLE_GEOMS = {Side.LEFT: "left_sole", Side.RIGHT: "right_sole"}  # the only foot geoms touching flat ground
TRUNK_FRAME = "trunk"
FREEJOINT = "floating_base"

SOLE_SOLREF = (0.005, 1.0)  # [s], [-]: stiffer than MuJoCo's default 0.02 (feet rock ~0.6 deg with it)
FOOT_BOX_CLEARANCE = 0.005  # [m] bottom of the toe/heel box above the sole plane
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1  # robot geoms touch the terrain (contype 1), never each other
CONTACT_GROUP = 3  # geom group of the contact geometry (hidden by default when the meshes are shown)


@contextlib.contextmanager
def _native_stderr_silenced():
    """Silence what native code writes to file descriptor 2 (Python's own sys.stderr is untouched)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def robots_dir() -> Path:
    """The example-robot-data robots folder."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


def _discover() -> dict[str, Profile]:
    """Every `PROFILE` defined by a module of this package (one module a robot)."""
    import models

    found = {}
    for info in sorted(pkgutil.iter_modules(models.__path__), key=lambda i: i.name):
        profile = getattr(importlib.import_module(f"models.{info.name}"), "PROFILE", None)
        if isinstance(profile, Profile):
            if profile.name in found:
                raise ValueError(f"two profiles are named {profile.name!r}")
            found[profile.name] = profile
    return found


PROFILES: dict[str, Profile] = _discover()  # every walker: the point mass and the humanoids
ROBOTS: dict[str, RobotProfile] = {n: p for n, p in PROFILES.items() if isinstance(p, RobotProfile)}


def load_robot(name: str) -> "RobotModel":
    """The RobotModel of `name` (a key of ROBOTS): a fresh one, every array its own."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; valid names: {sorted(ROBOTS)}")
    return RobotModel(ROBOTS[name])


# ---- URDF text ----------------------------------------------------------------------------------------------
def _add_fixed_frame(root: ET.Element, name: str, parent: str, xyz) -> None:
    if root.find(f"link[@name='{name}']") is not None:
        raise ValueError(f"the URDF already has a link named {name!r}")
    if root.find(f"link[@name='{parent}']") is None:
        raise ValueError(f"the URDF has no link {parent!r}")
    ET.SubElement(root, "link", name=name)
    joint = ET.SubElement(root, "joint", name=f"{name}_fixed_joint", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=name)
    ET.SubElement(joint, "origin", xyz=" ".join(f"{v:.9g}" for v in xyz), rpy="0 0 0")


def _strip(root: ET.Element, tags: tuple[str, ...]) -> ET.Element:
    """A copy of the URDF tree without the link children named in `tags` ("visual", "collision")."""
    root = ET.fromstring(ET.tostring(root))
    for link in root.iter("link"):
        for tag in tags:
            for child in link.findall(tag):
                link.remove(child)
    return root


def _add_contact_geom(body, name: str, shape: str, group: int):
    """A geom on `body` that touches the terrain only (never the robot itself)."""
    import mujoco

    gtype = {"box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}[shape]
    geom = body.add_geom(name=name, type=gtype, group=group, rgba=[0.3, 0.3, 0.8, 0.4])
    geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
    return geom


def _quat_xyzw_to_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    """3x3 rotation of a unit quaternion [x y z w]."""
    x, y, z, w = quat_xyzw
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


class RobotModel:
    """One robot: URDF text, placo and MuJoCo builders, and the placo <-> MuJoCo state maps.

    Attributes (arrays in actuator order = `joint_names` order = MuJoCo joint order):
      profile, urdf_path, urdf_text (absolute mesh paths, frames left_foot / right_foot / trunk added)
      joint_names: actuated joints; nq, nv: sizes of q / qpos and qd / qvel (equal in placo and MuJoCo)
      joint_range [rad] (nu, 2); effort_limits [N m]; kp [N m/rad]; kv [N m s/rad]; armature [kg m^2]
      default_posture [rad]; total_mass [kg]
      actuator_q_index / actuator_v_index: placo q / qd index of each actuator's joint
    """

    def __init__(self, profile: RobotProfile):
        self.profile = spec = profile
        self.urdf_path = robots_dir() / spec.urdf
        share_dir = robots_dir().parent.parent  # package://example-robot-data/... resolves here
        text = self.urdf_path.read_text().replace("package://", f"{share_dir}/")
        root = ET.fromstring(text)
        for side, ankle in zip(Side, spec.ankle_links):
            p_ankle_foot = (spec.sole_offset_x, 0.0, -spec.sole_depth)
            _add_fixed_frame(root, FOOT_FRAMES[side], ankle, p_ankle_foot)
        _add_fixed_frame(root, TRUNK_FRAME, spec.trunk_link, (0.0, 0.0, 0.0))
        self._root = root
        self.urdf_text: str = ET.tostring(root, encoding="unicode")
        self._placo_urdf = ET.tostring(_strip(root, ("visual", "collision")), encoding="unicode")

        # Actuated joints: every 1-DoF URDF joint, in MuJoCo order (= actuator order).
        bare = self._mj_spec_from_urdf(meshes=False).compile()
        self.joint_names: tuple[str, ...] = tuple(bare.joint(j).name for j in range(1, bare.njnt))
        self.nq, self.nv = bare.nq, bare.nv
        self._mj_q_idx = np.array([bare.jnt_qposadr[j] for j in range(1, bare.njnt)])
        self._mj_v_idx = np.array([bare.jnt_dofadr[j] for j in range(1, bare.njnt)])
        self.joint_range = np.array(bare.jnt_range[1:])  # [rad] (lower, upper), actuator order

        robot = self.placo_robot()
        self.total_mass: float = float(robot.total_mass())  # [kg]
        self.actuator_q_index = np.array([robot.get_joint_offset(j) for j in self.joint_names])
        self.actuator_v_index = np.array([robot.get_joint_v_offset(j) for j in self.joint_names])
        if len(robot.state.q) != self.nq or len(robot.state.qd) != self.nv:
            raise ValueError(f"{spec.name}: placo and MuJoCo disagree on nq / nv")

        limits = {j.get("name"): j.find("limit") for j in root.findall("joint")}  # not <transmission>s
        self.effort_limits = np.array([float(limits[j].get("effort")) for j in self.joint_names])  # [N m]
        groups = [self._group(j) for j in self.joint_names]
        self.kp = np.array([g.kp for g in groups])  # [N m / rad]
        self.kv = np.array([g.kv for g in groups])  # [N m s / rad]
        self.armature = np.array([g.armature for g in groups])  # [kg m^2]
        unknown = set(spec.posture) - set(self.joint_names)
        if unknown:
            raise ValueError(f"{spec.name}: posture names unknown joints {sorted(unknown)}")
        self.default_posture = np.array([spec.posture.get(j, 0.0) for j in self.joint_names])  # [rad]

    def _group(self, joint: str) -> JointGroup:
        for group in self.profile.joint_groups:
            if re.search(group.pattern, joint):
                return group
        raise ValueError(f"{self.profile.name}: no joint group matches {joint!r}")

    # ---- properties ---------------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.profile.name

    @property
    def sole_size(self) -> tuple[float, float]:
        """(length, width) [m] of each sole."""
        return self.profile.sole_size

    @property
    def sole_shape(self) -> SoleShape:
        """The sole rectangle around the foot point (the foot frame is at the sole centre)."""
        length, width = self.profile.sole_size
        return SoleShape(length=length, width=width, heel_to_point=0.5 * length)

    @property
    def nu(self) -> int:
        return len(self.joint_names)

    # ---- placo ------------------------------------------------------------------------------------------------
    def placo_robot(self):
        """A fresh placo.HumanoidRobot (kinematics and inertia only: no visual or collision geometry)."""
        import placo

        with _native_stderr_silenced():  # placo warns on stderr about head/trunk frames it does not need
            return placo.HumanoidRobot(str(self.urdf_path.parent), placo.Flags.ignore_collisions, self._placo_urdf)

    # ---- MuJoCo -----------------------------------------------------------------------------------------------
    def _mj_spec_from_urdf(self, meshes: bool):
        import mujoco

        root = _strip(self._root, ("collision",) if meshes else ("visual", "collision"))
        extension = ET.SubElement(root, "mujoco")
        ET.SubElement(extension, "compiler", discardvisual="false")  # else the URDF parser skips <visual>
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        spec.compiler.fusestatic = False  # keep the fixed frame bodies (left_foot, right_foot, trunk)
        spec.body(self.profile.base_link).add_freejoint(name=FREEJOINT)
        return spec

    def mj_spec(self, terrain: Terrain, meshes: bool = True):
        """The MuJoCo scene: this robot standing on `terrain`, as an uncompiled mujoco.MjSpec.

        meshes: keep the URDF visual meshes (no contact) for rendering; compiling them costs 0.2-0.4 s.
        Contact geometry (geom group 3, or 0 without meshes) replaces the URDF collision geometry: one box sole
        per foot (the only foot geom touching flat ground), a toe/heel box over each foot and a capsule per shin.
        """
        import mujoco

        s = self.profile
        spec = self._mj_spec_from_urdf(meshes)
        spec.option.timestep = 0.001
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

        for j, name in enumerate(self.joint_names):
            spec.joint(name).armature = self.armature[j]
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=self.kp[j], kv=self.kv[j])
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-self.effort_limits[j], self.effort_limits[j]]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

        group = CONTACT_GROUP if meshes else 0
        length, width = s.sole_size
        x_heel, x_toe, half_width, z_top = s.foot_box
        z_box = -s.sole_depth + FOOT_BOX_CLEARANCE
        for side, ankle, shin in zip(Side, s.ankle_links, s.shin_links):
            sole = _add_contact_geom(spec.body(ankle), SOLE_GEOMS[side], "box", group)
            sole.size = [0.5 * length, 0.5 * width, 0.5 * s.sole_thickness]
            sole.pos = [s.sole_offset_x, 0.0, -s.sole_depth + 0.5 * s.sole_thickness]
            sole.priority = 1  # its solref and friction win over the terrain's
            sole.solref = list(SOLE_SOLREF)
            sole.rgba = [0.9, 0.4, 0.1, 1.0]

            box = _add_contact_geom(spec.body(ankle), f"{side.value}_foot_box", "box", group)
            box.size = [0.5 * (x_toe - x_heel), half_width, 0.5 * (z_top - z_box)]
            box.pos = [0.5 * (x_toe + x_heel), 0.0, 0.5 * (z_top + z_box)]

            shin_body = spec.body(shin)
            p_shin_ankle = list(shin_body.first_body().pos)  # origin of the next link towards the foot
            capsule = _add_contact_geom(shin_body, f"{side.value}_shin", "capsule", group)
            capsule.fromto = [0.0, 0.0, 0.0, *p_shin_ankle]
            capsule.size = [s.shin_radius, 0.0, 0.0]

            spec.body(FOOT_FRAMES[side]).add_site(name=FOOT_FRAMES[side], size=[0.01, 0.01, 0.01], group=group)

        terrain.add_to_spec(spec)
        spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 4.0], dir=[0.3, 0.3, -1.0], castshadow=False,
                                 type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)  # fmt: skip
        # side view that follows the COM: 3 m to the right of it, looking along +y, image up = world z
        spec.body(s.base_link).add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                                          pos=[0.0, -3.0, 0.0], quat=[np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
        return spec

    # ---- placo <-> MuJoCo maps --------------------------------------------------------------------------------
    def mj_qpos_from_placo_q(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos [m, wxyz, rad] from a placo q [m, xyzw, rad]."""
        q = np.asarray(q, dtype=float)
        qpos = np.empty(self.nq)
        qpos[0:3] = q[0:3]
        qpos[3] = q[6]
        qpos[4:7] = q[3:6]
        qpos[self._mj_q_idx] = q[self.actuator_q_index]
        return qpos

    def placo_q_from_mj_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """placo q [m, xyzw, rad] from a MuJoCo qpos [m, wxyz, rad]."""
        qpos = np.asarray(qpos, dtype=float)
        q = np.empty(self.nq)
        q[0:3] = qpos[0:3]
        q[3:6] = qpos[4:7]
        q[6] = qpos[3]
        q[self.actuator_q_index] = qpos[self._mj_q_idx]
        return q

    def mj_qvel_from_placo_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """MuJoCo qvel [world m/s, local rad/s, rad/s] from placo (q, qd [local m/s, local rad/s, rad/s])."""
        qd = np.asarray(qd, dtype=float)
        R_world_base = _quat_xyzw_to_matrix(np.asarray(q, dtype=float)[3:7])
        qvel = np.empty(self.nv)
        qvel[0:3] = R_world_base @ qd[0:3]
        qvel[3:6] = qd[3:6]
        qvel[self._mj_v_idx] = qd[self.actuator_v_index]
        return qvel

    def placo_qd_from_mj_qvel(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """placo qd [local m/s, local rad/s, rad/s] from MuJoCo (qpos, qvel [world m/s, local rad/s, rad/s])."""
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        R_world_base = _quat_xyzw_to_matrix(np.r_[qpos[4:7], qpos[3]])
        qd = np.empty(self.nv)
        qd[0:3] = R_world_base.T @ qvel[0:3]
        qd[3:6] = qvel[3:6]
        qd[self.actuator_v_index] = qvel[self._mj_v_idx]
        return qd

    def ctrl_from_placo_q(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo position-actuator targets [rad] (actuator order) from a placo q."""
        return np.asarray(q, dtype=float)[self.actuator_q_index]

    # ---- standing pose ----------------------------------------------------------------------------------------
    def default_foot_points(self, terrain: Terrain) -> dict[Side, np.ndarray]:
        """World sole centres [m] of the nominal stance at x = 0: +-stance_width / 2 in y, on the ground."""
        half = 0.5 * self.profile.stance_width
        return {side: np.array([0.0, side.lateral_sign * half, terrain.height_at(0.0)]) for side in Side}

    def standing_placo_q(self, terrain: Terrain, p_world_left=None, p_world_right=None) -> np.ndarray:
        """placo q of the default posture standing on `terrain` (see `standing_qpos`)."""
        import placo

        feet = self.default_foot_points(terrain)
        for side, p in ((Side.LEFT, p_world_left), (Side.RIGHT, p_world_right)):
            if p is not None:
                p = np.asarray(p, dtype=float)
                feet[side] = p if p.size == 3 else np.array([p[0], p[1], terrain.height_at(p[0])])
        p_world_com = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT]) + [0.0, 0.0, self.profile.com_height]

        robot = self.placo_robot()
        q = robot.state.q.copy()
        q[0:3] = p_world_com
        q[3:7] = [0.0, 0.0, 0.0, 1.0]
        q[self.actuator_q_index] = self.default_posture
        robot.state.q = q
        robot.update_kinematics()

        solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(False)
        solver.enable_joint_limits(True)
        for side, p in feet.items():
            T_world_foot = np.eye(4)
            T_world_foot[:3, 3] = p
            solver.add_frame_task(FOOT_FRAMES[side], T_world_foot).configure(FOOT_FRAMES[side], "hard", 1.0)
        solver.add_com_task(p_world_com).configure("com", "soft", 1.0)
        solver.add_orientation_task(TRUNK_FRAME, np.eye(3)).configure("trunk", "soft", 1.0)
        posture = solver.add_joints_task()
        posture.set_joints(dict(zip(self.joint_names, self.default_posture)))
        posture.configure("posture", "soft", 1e-6)  # only picks the redundant directions (arms, head)
        for _ in range(60):  # converges to ~1e-6 m in < 50 iterations
            solver.solve(True)
            robot.update_kinematics()
        for side, p in feet.items():
            error = np.linalg.norm(robot.get_T_world_frame(FOOT_FRAMES[side])[:3, 3] - p)
            if error > 1e-5:
                raise RuntimeError(f"{self.name}: standing IK misses the {side.value} foot by {error:.2e} m")
        return robot.state.q.copy()

    def standing_qpos(self, terrain: Terrain, p_world_left=None, p_world_right=None) -> np.ndarray:
        """MuJoCo qpos of the default posture with both soles flat on `terrain`.

        p_world_left / p_world_right: world sole centres [m], (x, y) (z from the terrain) or (x, y, z);
        default `default_foot_points`. The IK puts the COM `profile.com_height` above the midpoint of the sole
        centres and the trunk upright, and stays near the default posture otherwise.
        """
        return self.mj_qpos_from_placo_q(self.standing_placo_q(terrain, p_world_left, p_world_right))
