"""The MuJoCo physics of a humanoid: measured state out, actuator targets and pushes in (tools.plants.full_body
wraps it, with the whole-body controller, behind the plant interface).

One tick is split around the controller so that every measurement is consistent with the state it describes:

    plant.sense()          mj_step1: kinematics, COM, velocities of the current state; `estimate()` reads them
    plant.actuate(k, ctrl) actuator targets and the scenario's pushes (xfrc_applied on the base) for this tick
    plant.step()           mj_step2: forces and integration; then mj_rnePostConstraint: the contact wrenches
                           that acted over the tick (cfrc_ext, ~20 us) -> per-foot and total centre of pressure

Contact wrenches come from `cfrc_ext` of the ankle bodies: [moment about the robot COM, force], world axes;
their centre of pressure (COP) from `controller.wrench.cop_on_plane` on the sole plane of the feet in contact.
A foot is in contact while its normal force exceeds `contact_fraction` of the robot's weight.

Falls: the base below `fall_height_fraction` of its standing height, a robot geom that is neither a sole nor
an edge geom (toe/heel box, shin) touching the terrain, or a non-finite state. Toe/heel box and shin contacts
are counted as "edge contacts" (episodes), not falls.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from controller.support import Side
from controller.types import Estimate
from models.robots import FOOT_FRAMES, SOLE_GEOMS, RobotModel
from tools.plants.disturbances import Pushes

CONTACT_FRACTION = 0.08  # [-] of the robot weight: a foot carrying more is in contact
FALL_HEIGHT_FRACTION = 0.6  # [-] of the standing base height
FOOT_LATCH_TOLERANCE = 2e-3  # [m] a foot in contact moving less than this reports its touchdown point
FOOT_LATCH_YAW_TOLERANCE = 5e-3  # [rad] and turning less than this, its touchdown heading (support hulls stay cached)
FALL_CHECK_TICKS = 10  # the base height is checked every this many ticks (non-finite state: every tick)
_NAN3 = np.full(3, np.nan)
_SIDES = (Side.LEFT, Side.RIGHT)
_OBJ_SITE = mujoco.mjtObj.mjOBJ_SITE


class MujocoPlant:
    """A `RobotModel` standing on the scenario terrain in MuJoCo; see the module docstring for the tick."""

    def __init__(self, robot: RobotModel, terrain, disturbances=(), meshes: bool = True,
                 contact_fraction: float = CONTACT_FRACTION, mismatch=None):
        """mismatch: a tools.scenario.ModelMismatch (the simulated robot differs from the controller's model)
        or None. Raises KeyError naming a pushed body the model does not have."""
        self.robot = robot
        self.terrain = terrain
        spec = robot.mj_spec(terrain, meshes=meshes)
        if mismatch is not None:
            apply_mismatch(spec, robot, mismatch)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self.base_id = m.body(robot.profile.base_link).id
        self.pushes = Pushes(disturbances, self.dt)
        names = {b: m.body(b).name for b in range(m.nbody)}
        self.push_body_id = {}  # pushed body name (None: the base) -> body id
        for name in self.pushes.bodies:
            if name is not None and name not in names.values():
                raise KeyError(name)
            self.push_body_id[name] = self.base_id if name is None else m.body(name).id
        self._pushed_ids = sorted(set(self.push_body_id.values()))  # a body may be named twice (None, its name)
        self.site_id = {s: m.site(FOOT_FRAMES[s]).id for s in Side}
        self.ankle_id = {s: m.body(link).id for s, link in zip(Side, robot.profile.ankle_links)}
        self.sole_geom = {s: m.geom(SOLE_GEOMS[s]).id for s in Side}
        self.weight = float(robot.total_mass * -m.opt.gravity[2])  # [N]
        self.contact_threshold = contact_fraction * self.weight  # [N]
        robot_geoms = np.flatnonzero((m.geom_bodyid != 0) & ((m.geom_contype != 0) | (m.geom_conaffinity != 0)))
        names = {g: m.geom(g).name for g in robot_geoms}
        self.edge_geoms = np.array([g for g, n in names.items() if n.endswith(("_foot_box", "_shin"))], dtype=int)
        soles = set(self.sole_geom.values())
        self.other_geoms = np.array([g for g in robot_geoms if g not in soles and g not in set(self.edge_geoms)],
                                    dtype=int)
        self.ctrl_q_index = m.jnt_qposadr[m.actuator_trnid[:, 0]]
        self.nominal_base_height = None  # set by `reset`
        # Contact measurements of the last step (per foot: force (3,) [N], COP (3,) [m]; total COP).
        self.foot_force = {s: np.zeros(3) for s in Side}
        self.foot_cop = {s: np.full(3, np.nan) for s in Side}
        self.foot_load = {s: 0.0 for s in Side}
        self.zmp_actual = np.full(3, np.nan)
        self.edge_contacts = 0  # episodes of toe/heel box or shin contact
        self._edge_active: set[int] = set()
        self._foreign_contact: str | None = None
        self._latched = {s: None for s in Side}
        self._is_edge = np.zeros(m.ngeom, dtype=bool)
        self._is_edge[self.edge_geoms] = True
        self._is_other = np.zeros(m.ngeom, dtype=bool)
        self._is_other[self.other_geoms] = True
        self._site_pair = np.array([self.site_id[s] for s in _SIDES])
        self._ankle_pair = np.array([self.ankle_id[s] for s in _SIDES])
        self._watched = frozenset(self.edge_geoms.tolist()) | frozenset(self.other_geoms.tolist())
        self._ticks = 0

    # ---- state ------------------------------------------------------------------------------------------
    def reset(self, qpos: np.ndarray) -> None:
        """Put the robot at qpos (MuJoCo order) at rest, actuators holding it."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.ctrl[:] = qpos[self.ctrl_q_index]
        mujoco.mj_forward(self.model, d)
        self.nominal_base_height = float(d.xpos[self.base_id, 2] - self.terrain.height_at(d.xpos[self.base_id, 0]))
        self._measure_contacts()

    def sense(self) -> None:
        """Kinematics and velocities of the current state (mj_step1)."""
        mujoco.mj_step1(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)

    def foot_pose(self, side: Side) -> np.ndarray:
        """T_world_foot (4, 4) of the foot site [m]."""
        T = np.empty((4, 4))
        T[:3, :3] = self.data.site_xmat[self.site_id[side]].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.site_id[side]]
        T[3] = (0.0, 0.0, 0.0, 1.0)
        return T

    def estimate(self) -> Estimate:
        """The measured state (after `sense`): COM of the base subtree, foot points, contacts, last COP."""
        m, d = self.model, self.data
        points = d.site_xpos[self._site_pair]  # (2, 3), a copy: both feet in one call
        twists = np.empty((2, 6))  # [angular, linear] of each foot site, world axes
        feet, vel, contact, yaw = {}, {}, {}, {}
        for i, s in enumerate(_SIDES):
            site = self._site_pair[i]
            p = points[i]
            R = d.site_xmat[site]  # row-major 3x3: heading of the sole's x axis
            yaw[s] = math.atan2(R[3], R[0])
            mujoco.mj_objectVelocity(m, d, _OBJ_SITE, site, twists[i], 0)
            down = self.foot_load[s] > self.contact_threshold
            latched = self._latched[s]  # (x, y, z [m], yaw [rad])
            if down and latched is not None and float(np.abs(p - latched[:3]).max()) < FOOT_LATCH_TOLERANCE \
                    and abs(yaw[s] - latched[3]) < FOOT_LATCH_YAW_TOLERANCE:
                p = latched[:3].copy()  # a foot on the ground reports where it came to rest
                yaw[s] = float(latched[3])
            elif down:
                self._latched[s] = np.append(p, yaw[s])
            else:
                self._latched[s] = None
            feet[s], vel[s], contact[s] = p, twists[i, 3:], down
        return Estimate(d.subtree_com[self.base_id].copy(), d.subtree_linvel[self.base_id].copy(), feet, vel,
                        contact, p_world_cop=self.zmp_actual.copy(), yaw_world_foot=yaw)

    # ---- actuation and physics ----------------------------------------------------------------------------
    def actuate(self, k: int, ctrl: np.ndarray) -> None:
        """Actuator targets [rad] (actuator order) and the pushes active during tick k (scenario time)."""
        d = self.data
        d.ctrl[:] = ctrl
        if self._pushed_ids:
            d.xfrc_applied[self._pushed_ids, :3] = 0.0
            for name, force in self.pushes.at(k).items():  # forces on the same body add up
                d.xfrc_applied[self.push_body_id[name], :3] += force

    def push_force(self) -> np.ndarray:
        """(3,) [N] the sum of the pushes acting now."""
        if not self._pushed_ids:
            return np.zeros(3)
        return self.data.xfrc_applied[self._pushed_ids, :3].sum(axis=0)

    def set_gains(self, kp: np.ndarray, kv: np.ndarray) -> None:
        """Position-actuator gains [N m/rad], [N m s/rad] (actuator order): force = kp (ctrl - q) - kv qdot."""
        m = self.model
        m.actuator_gainprm[:, 0] = kp
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kv

    def step(self) -> None:
        """Forces and integration (mj_step2), then the contact wrenches that acted over the tick."""
        mujoco.mj_step2(self.model, self.data)
        self._measure_contacts()

    def _measure_contacts(self) -> None:
        """Per-foot force and COP, and the total COP, from cfrc_ext (`controller.wrench.cop_on_plane`'s
        formula on plain floats: ~1 us instead of ~3 us a call)."""
        m, d = self.model, self.data
        mujoco.mj_rnePostConstraint(m, d)
        cx, cy, cz = d.subtree_com[self.base_id].tolist()
        wrenches = d.cfrc_ext[self._ankle_pair]  # (2, 6) [moment, force], a copy
        heights = d.site_xpos[self._site_pair, 2].tolist()
        Fx = Fy = Fz = Mx = My = h = 0.0
        n = 0
        for i, (mx, my, _, fx, fy, fz) in enumerate(wrenches.tolist()):
            s = _SIDES[i]
            self.foot_force[s] = wrenches[i, 3:]
            self.foot_load[s] = fz
            if fz > self.contact_threshold:
                z = heights[i]
                dz = z - cz
                self.foot_cop[s] = np.array([cx + (dz * fx - my) / fz, cy + (dz * fy + mx) / fz, z])
                Fx, Fy, Fz = Fx + fx, Fy + fy, Fz + fz
                Mx, My = Mx + mx, My + my
                h += z
                n += 1
            else:
                self.foot_cop[s] = _NAN3
        if n and Fz > 1e-9:
            h = h / n
            dz = h - cz
            self.zmp_actual = np.array([cx + (dz * Fx - My) / Fz, cy + (dz * Fy + Mx) / Fz, h])
        else:
            self.zmp_actual = _NAN3
        self._contact_geoms()

    def _contact_geoms(self) -> None:
        d = self.data
        geoms = d.contact.geom[: d.ncon]
        if not self._edge_active and self._watched.isdisjoint(geoms.ravel().tolist()):
            return  # only soles touch (the usual tick)
        edge = self._is_edge[geoms]
        if edge.any() or self._edge_active:
            active = set(geoms[edge].tolist())
            self.edge_contacts += len(active - self._edge_active)
            self._edge_active = active
        if self._foreign_contact is None and self._is_other[geoms].any():
            g = int(geoms[self._is_other[geoms]].min())
            self._foreign_contact = self.model.geom(g).name

    def edge_geoms_touching(self) -> list[str]:
        """Names of the toe/heel boxes and shins touching the terrain now."""
        return sorted(self.model.geom(g).name for g in self._edge_active)

    # ---- fall -------------------------------------------------------------------------------------------
    def fell(self) -> str | None:
        d = self.data
        if not math.isfinite(d.qpos.sum() + d.qvel.sum()):  # a NaN or inf anywhere (overflow needs ~1e308)
            return "non-finite state"
        if self._foreign_contact is not None:
            return f"{self._foreign_contact} touched the terrain"
        self._ticks += 1
        if self._ticks % FALL_CHECK_TICKS:
            return None
        p_base = d.xpos[self.base_id]
        height = float(p_base[2] - self.terrain.height_at(p_base[0]))
        if height < FALL_HEIGHT_FRACTION * self.nominal_base_height:
            return (f"base {height:.3f} m above the ground, below {FALL_HEIGHT_FRACTION:.0%} of its standing "
                    f"height {self.nominal_base_height:.3f} m")
        return None


def apply_mismatch(spec, robot: RobotModel, mismatch) -> None:
    """Make the simulated robot differ from the controller's model: every robot body's mass and inertia times
    `mass_scale`, the trunk link's centre of mass moved by `trunk_com_offset` [m] (in its frame), the sliding
    friction of the soles (which win the contact pair, priority 1) and of the terrain set to `friction`."""
    s = mismatch.mass_scale
    if s != 1.0:
        for body in spec.bodies:
            if body.name == "world" or body.mass == 0.0:
                continue
            body.mass = body.mass * s
            body.inertia = np.asarray(body.inertia) * s
            full = np.asarray(body.fullinertia)
            if np.all(np.isfinite(full)):
                body.fullinertia = full * s
    if any(mismatch.trunk_com_offset):
        trunk = spec.body(robot.profile.trunk_link)
        trunk.ipos = np.asarray(trunk.ipos) + np.asarray(mismatch.trunk_com_offset)
    if mismatch.friction is not None:
        for geom in spec.geoms:
            if geom.name in SOLE_GEOMS.values() or geom.name.startswith("terrain"):
                friction = np.asarray(geom.friction, dtype=float).copy()
                friction[0] = mismatch.friction
                geom.friction = friction
