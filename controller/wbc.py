"""Whole-body control: the walker's command -> joint targets of position actuators (placo IK + feed-forward).

Per 1 ms tick (`WholeBodyController.update`):
1. Reference COM. A COM-ZMP model (eqs. 1-2) integrated exactly over the tick, driven by the desired ZMP of
   the law minus `eps`, the multibody ZMP compensation: eps is a low-pass (time constant
   `zmp_compensation_time`) of (COP of the reference's inverse-dynamics wrench - the model's input ZMP), so
   that the whole-body reference, swing leg and all, puts its multibody ZMP on the desired ZMP (with
   `zmp_compensation_measured` the measured COP takes that share of the reference's COP's place: the robot's
   own; with `zmp_compensation_bias_time` the rest of it enters too, low-passed: a complementary filter). The law itself
   runs on the MEASURED COM relative to the measured support foot (controller.gait): the closed loop is
   measured state -> law -> reference -> robot. With `com_reference_measured` the model's acceleration is taken
   at the measured COM, and with `zmp_reference_max_outside` the desired ZMP that drives it (and splits the
   load between the feet) is drawn back toward the support region: after a push the reference neither runs off
   on its own pendulum nor follows a saturated demand no contact can meet. Height: `com_height` over the
   support ground (the pivot sole, or the mean of both in double support), reached with a first-order lag
   `com_height_time` whose vertical acceleration is bounded (`com_height_max_acceleration`, `com_height_step`).
2. Feet. A foot on the ground is held where it touched down (its measured pose, levelled); with
   `anchor_time` its target starts where the IK had the foot and reaches that pose with this time constant,
   so that the IK's solution does not jump on the touchdown tick. The swing foot
   follows a reference state integrated from the tractor's traction f_VT (eq. 32: the foot acceleration,
   computed by the tractor on the measured foot), so the reference leads the measurement as position
   control needs; with `swing_reach_margin` its IK target is drawn toward the hip to within the straight leg's
   length (`straight_leg_reach`) less that margin, so that a stretched leg never makes the IK's step diverge.
   The stabilizer (controller.stabilizer) splits the desired ZMP between the feet on the ground; with
   `force_difference_gain` the feet's targets move apart vertically until the measured normal forces share the
   weight so.
3. One placo KinematicsSolver step: support feet hard, swing foot, COM, trunk upright, posture (soft); with
   `joint_limit_damping_time` the joint limits it keeps are a velocity damper (`damped_joint_limits`).
4. dq = (q_k - q_{k-1}) / dt (with `lift_off_keep_velocity`, kept on a lift-off tick: releasing the foot's
   hard task jumps the IK's solution, which is no motion), ddq by finite difference (low-passed), feed-forward
   torques of (q, dq, ddq) (controller.feedforward), actuator targets  ctrl = q + (kv / kp) dq + tau_ff / kp;
   with `cop_feedback_gain`, each foot's ankle targets add the torque that moves its measured COP toward its
   share of the split.

Frames: world; the IK's world is anchored on the measured feet at every touchdown.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controller.feedforward import FeedForward, InverseDynamicsFeedForward
from controller.stabilizer import (ankle_torque_map, cop_feedback_torque, distribute_zmp, force_difference_step,
                                   sole_point)
from controller.support import Side
from controller.types import Command, Estimate, Phase, WbcParams, mid_angle, wrap_angle



@dataclass
class JointTargets:
    ctrl: np.ndarray  # (nu,) [rad] position-actuator targets
    kp: np.ndarray  # (nu,) [N m/rad] position gains these targets were computed for (stance-ankle compliance)
    kv: np.ndarray  # (nu,) [N m s/rad]
    q: np.ndarray  # placo q of the reference
    dq: np.ndarray  # placo qd [local]
    ff: FeedForward
    p_world_com_ref: np.ndarray  # (3,) [m]
    eps: np.ndarray  # (2,) [m] multibody ZMP compensation


def _level(T_world_foot: np.ndarray, ground_z: float | None = None) -> np.ndarray:
    """The pose flattened on the ground: same position (z = ground_z if given) and yaw, no roll or pitch."""
    R = T_world_foot[:3, :3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = T_world_foot[:3, 3]
    if ground_z is not None:
        T[2, 3] = ground_z
    return T


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def com_height_step(z: float, vz: float, z_target: float, alpha: float, a_max: float, dt: float
                    ) -> tuple[float, float]:
    """The reference COM height z [m] and its rate vz [m/s] one tick dt [s] toward z_target [m]: the first-order
    lag z += alpha (z_target - z), its vertical acceleration bounded by a_max [m/s^2] (inf: the plain lag), and
    braking in time to stop at the target. Unbounded, a new support height (a step down, a lift-off on stairs)
    jumps the reference's vertical velocity: the stance legs retract faster than gravity pulls and the feet unload."""
    error = z_target - z
    if a_max == math.inf:
        return z + alpha * error, vz
    v_goal = alpha / dt * error
    brake = math.sqrt(2.0 * a_max * abs(error))  # the speed from which a_max still stops at the target
    v_goal = min(max(v_goal, -brake), brake)
    dv = a_max * dt
    vz += min(max(v_goal - vz, -dv), dv)
    return z + vz * dt, vz


def straight_leg_reach(model, foot_frame: str) -> tuple[str, float]:
    """The leg of `foot_frame`: (its first joint from the floating base (the hip), the distance [m] from that joint to
    the foot frame with every joint at zero (the straight leg))."""
    chain = [j for j in model.supports[model.frames[model.getFrameId(foot_frame)].parentJoint] if j > 1]
    hip = model.names[chain[0]]  # 0: the universe, 1: the floating base
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return hip, float(np.linalg.norm(data.oMf[model.getFrameId(foot_frame)].translation
                                     - data.oMf[model.getFrameId(hip)].translation))


def damped_joint_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, fraction: float,
                        distance: float) -> tuple[np.ndarray, np.ndarray]:
    """The IK's bounds (lower, upper) on q + dq [rad] for one tick, a velocity damper: a joint within `distance`
    [rad] of a limit closes at most `fraction` (dt / damping time) of its gap to it, so it comes to rest on the
    limit exponentially; farther from it, or already past it, the limit itself."""
    gap_lower, gap_upper = q - lower, upper - q
    damped_lower = np.where((gap_lower < distance) & (gap_lower > 0.0), q - fraction * gap_lower, lower)
    damped_upper = np.where((gap_upper < distance) & (gap_upper > 0.0), q + fraction * gap_upper, upper)
    return damped_lower, damped_upper


def zmp_within(zmp_xy: np.ndarray, support, max_outside: float) -> np.ndarray:
    """The ZMP (2,) [m] drawn back toward the support region (`controller.support.SupportRegion`, None: none) to at
    most max_outside [m] outside it, along its offset from the region's closest point (inf: unchanged)."""
    if max_outside == math.inf or support is None:
        return zmp_xy
    outside = support.signed_distance(zmp_xy)
    if outside <= max_outside:
        return zmp_xy
    edge = support.closest_point(zmp_xy)
    return edge + (zmp_xy - edge) * (max_outside / outside)


class ComReference:
    """x-y COM state of the COM-ZMP model, integrated exactly with the ZMP held over each tick; fixed z."""

    def __init__(self, p_world_com: np.ndarray):
        self.p = np.array(p_world_com, dtype=float)  # (3,) [m]
        self.v = np.zeros(3)  # (3,) [m/s]

    def step(self, zmp_xy: np.ndarray, zeta: float, dt: float) -> None:
        c, s = math.cosh(zeta * dt), math.sinh(zeta * dt)
        px, py, _ = self.p.tolist()  # plain floats: the same arithmetic as on the (2,) arrays, ~3x cheaper
        vx, vy, _ = self.v.tolist()
        zx, zy = float(zmp_xy[0]), float(zmp_xy[1])
        dx, dy = px - zx, py - zy
        k, w = s / zeta, zeta * s
        self.p[0], self.p[1] = zx + dx * c + vx * k, zy + dy * c + vy * k
        self.v[0], self.v[1] = dx * w + vx * c, dy * w + vy * c

    def step_measured(self, zmp_xy: np.ndarray, zeta: float, dt: float, p_world_com: np.ndarray) -> None:
        """One tick with the COM-ZMP model's acceleration zeta^2 (x - zmp) (eq. 1) at the MEASURED COM x [m]."""
        ax = zeta * zeta * (float(p_world_com[0]) - float(zmp_xy[0]))
        ay = zeta * zeta * (float(p_world_com[1]) - float(zmp_xy[1]))
        h = 0.5 * dt * dt
        self.p[0] += self.v[0] * dt + ax * h
        self.p[1] += self.v[1] * dt + ay * h
        self.v[0] += ax * dt
        self.v[1] += ay * dt


class WholeBodyController:
    """robot: a models.robots.RobotModel (placo robot, joint maps, gains); q0: placo q of the standing pose;
    ground: an object with height_at(x) [m]."""

    def __init__(self, robot, q0: np.ndarray, ground, dt: float, params: WbcParams = WbcParams()):
        import placo

        self.params = params
        self.dt = dt
        self.ground = ground
        self.robot = robot.placo_robot()
        self.robot.state.q = np.array(q0, dtype=float)
        self.robot.update_kinematics()
        self.model = self.robot.model
        self.q_index = robot.actuator_q_index
        self.v_index = robot.actuator_v_index
        self.kv_over_kp = robot.kv / robot.kp
        self.kp_nominal, self.kv_nominal = np.asarray(robot.kp, float), np.asarray(robot.kv, float)
        self.ankles = {s: np.array([bool(re.search(params.ankle_joints.format(side=s.value), j))
                                    for j in robot.joint_names]) if params.ankle_joints else
                       np.zeros(len(robot.joint_names), bool) for s in Side}
        self.kp, self.kv = self.kp_nominal.copy(), self.kv_nominal.copy()
        self.inv_kp = 1.0 / self.kp
        self.foot_frames = {s: f"{s.value}_foot" for s in Side}
        self.hip_reach = {s: straight_leg_reach(self.model, self.foot_frames[s]) for s in Side}  # (hip frame, [m])
        m = params.cop_feedback_margin  # the stabilizer's soles: [m] half length and width, shrunk by the margin
        self.sole_half = (0.5 * robot.sole_size[0] - m, 0.5 * robot.sole_size[1] - m)
        self.ankle_actuators = {s: np.flatnonzero(self.ankles[s]) for s in Side}
        self.ankle_torque_map = {s: ankle_torque_map(self.model, q0, self.foot_frames[s], self.q_index,
                                                     self.ankle_actuators[s]) for s in Side}

        solver = placo.KinematicsSolver(self.robot)
        solver.mask_fbase(False)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)
        if params.fixed_joints:
            for joint in robot.joint_names:
                if re.search(params.fixed_joints, joint):
                    solver.mask_dof(joint)
        self.solver = solver
        # the model's joint limits; with joint_limit_damping_time the IK's (placo reads the model's) move each tick
        self._joint_limits = (self.model.lowerPositionLimit[7:].copy(), self.model.upperPositionLimit[7:].copy())
        self._damping_fraction = dt / params.joint_limit_damping_time if params.joint_limit_damping_time > 0 else 0.0
        self.foot_target = {s: _level(self.robot.get_T_world_frame(self.foot_frames[s])) for s in Side}
        self.foot_task = {}
        for s in Side:
            task = solver.add_frame_task(self.foot_frames[s], self.foot_target[s])
            task.configure(self.foot_frames[s], "hard", 1.0, 1.0)
            self.foot_task[s] = task
        self.com = ComReference(self.robot.com_world())
        self.com_height = float(self.com.p[2] - 0.5 * sum(self.foot_target[s][2, 3] for s in Side))  # [m]
        self.com_task = solver.add_com_task(self.com.p.copy())
        self.com_task.configure("com", "soft", params.com_weight)
        self.trunk_task = solver.add_orientation_task("trunk", np.eye(3))
        self.trunk_task.configure("trunk", "soft", params.trunk_weight)
        posture = solver.add_joints_task()
        posture.set_joints(dict(zip(robot.joint_names, np.asarray(q0)[self.q_index])))
        posture.configure("posture", "soft", params.posture_weight)

        self.feedforward = InverseDynamicsFeedForward(self.model, self.foot_frames, self.v_index, robot.armature)
        self.q = self.robot.state.q.copy()
        self.dq = np.zeros(self.model.nv)
        self.ddq = np.zeros(self.model.nv)
        self.eps = np.zeros(2)
        self._zmp_input = None
        self.swing: Side | None = None
        self._anchor: dict[Side, np.ndarray] = {}  # the measured pose a landed foot's target is moving to
        self._anchor_alpha = dt / (params.anchor_time + dt) if params.anchor_time > 0 else 1.0
        self._p_swing = np.zeros(3)
        self._v_swing = np.zeros(3)
        self.ik_ns = 0
        self._hold_ticks = 0
        self._zero_v = np.zeros(self.model.nv)
        tf, tc = params.acceleration_filter_time, params.zmp_compensation_time
        self._acc_alpha = dt / (tf + dt) if tf > 0 else 1.0
        self._eps_alpha = dt / (tc + dt) if tc > 0 else 0.0
        tb = params.zmp_compensation_bias_time
        self._bias_alpha = dt / (tb + dt) if tb > 0 else 0.0
        self.cop_bias = np.zeros(2)  # [m] low-passed (1 - w) * (measured COP - the reference's COP), world frame
        self._height_alpha = dt / (params.com_height_time + dt)
        self._dz_feet = 0.0  # [m] force difference control's vertical offset between the feet (left down > 0)

    # ---- feet -----------------------------------------------------------------------------------------
    def _set_swing(self, swing: Side | None, foot_pose) -> None:
        """Phase bookkeeping: a foot that stops swinging is held where it touched down (measured, levelled; with
        `anchor_time`, its target moves there from where the IK had the foot)."""
        if swing == self.swing:
            return
        if self.swing is not None:
            T = foot_pose(self.swing)
            anchor = _level(T, float(self.ground.height_at(T[0, 3])))
            if self.params.anchor_time > 0.0:
                self._anchor[self.swing] = anchor
                self.foot_target[self.swing] = _level(self.robot.get_T_world_frame(self.foot_frames[self.swing]))
            else:
                self.foot_target[self.swing] = anchor
            self.foot_task[self.swing].configure(self.foot_frames[self.swing], "hard", 1.0, 1.0)
        if swing is not None:
            self._anchor.pop(swing, None)
            self._p_swing = self.robot.get_T_world_frame(self.foot_frames[swing])[:3, 3].copy()
            self._v_swing = np.zeros(3)
            p = self.params
            self.foot_task[swing].configure(self.foot_frames[swing], "soft", p.swing_position_weight,
                                            p.swing_orientation_weight)
        self.swing = swing
        self._set_gains()
        # held after a touchdown only: the impact and the landed foot's IK snap move both the reference's COP and
        # the measured one for a few tens of ms; after a lift-off the swing leg's share starts at once
        self._hold_ticks = int(round(self.params.zmp_compensation_hold / self.dt)) if swing is None else 0
        if self.params.zmp_compensation_reset:
            self.eps[:] = 0.0  # the swing leg's share of the multibody ZMP ends (or starts) here

    def _swing_step(self, a_ref: np.ndarray, yaw_ref: float | None = None) -> None:
        """The swing reference state, integrated from the traction f_VT [m/s^2] over one tick; the sole level,
        turned to the walker's heading yaw_ref [rad] (None: kept)."""
        dt, h = self.dt, 0.5 * self.dt
        (px, py, pz), (vx, vy, vz) = self._p_swing.tolist(), self._v_swing.tolist()  # floats: same arithmetic
        ax, ay, az = np.asarray(a_ref, dtype=float).tolist()
        self._p_swing[:] = (px + (vx + h * ax) * dt, py + (vy + h * ay) * dt, pz + (vz + h * az) * dt)
        self._v_swing[:] = (vx + ax * dt, vy + ay * dt, vz + az * dt)
        T = self.foot_target[self.swing]
        T[:3, 3] = self._p_swing
        if self.params.swing_reach_margin != math.inf:
            hip, length = self.hip_reach[self.swing]
            p_hip = self.robot.get_T_world_frame(hip)[:3, 3]
            reach, offset = length - self.params.swing_reach_margin, T[:3, 3] - p_hip
            distance = float(np.linalg.norm(offset))
            if distance > reach:  # toward the hip: the leg stays bent enough for a well-conditioned IK step
                T[:3, 3] = p_hip + offset * (reach / distance)
        if yaw_ref is not None:
            T[:3, :3] = _yaw_matrix(yaw_ref)
        self.foot_task[self.swing].T_world_frame = T

    def _ik_step(self) -> None:
        """One placo step from the IK's own state, its joint limits damped (`joint_limit_damping_time`)."""
        if self._damping_fraction > 0.0:
            self.model.lowerPositionLimit[7:], self.model.upperPositionLimit[7:] = damped_joint_limits(
                self.robot.state.q[7:], *self._joint_limits, self._damping_fraction,
                self.params.joint_limit_damping_distance)
        self.solver.solve(True)
        self.robot.update_kinematics()

    # ---- the tick ---------------------------------------------------------------------------------------
    def update(self, cmd: Command | None, foot_pose, hold: bool = False,
               est: Estimate | None = None, cop: np.ndarray | None = None,
               foot_cop: dict | None = None, foot_load: dict | None = None) -> JointTargets:
        """One tick. cmd: the walker's command (None or hold=True: keep the reference still, e.g. while the
        robot settles); foot_pose(side) -> measured T_world_foot (4, 4), called when a foot touches down; est: the
        measured state, for the optional pull of the reference COM toward it (`com_pull_*`); cop: the measured
        COP (3,) [m] of the last tick (NaN in the air), for the measured-ZMP compensation
        (`zmp_compensation_measured`); foot_cop / foot_load: Side -> each foot's measured COP (3,) [m] and
        normal force [N] of the last tick, for the stabilizer (`cop_feedback_gain`, `force_difference_gain`)."""
        t0 = time.perf_counter_ns()
        dt, p = self.dt, self.params
        swing = cmd.swing_side if (cmd is not None and cmd.phase is Phase.SINGLE_SUPPORT) else None
        switched = swing != self.swing
        if switched:
            self._set_swing(swing, foot_pose)
            for s in Side:
                self.foot_task[s].T_world_frame = self.foot_target[s]
        for s, anchor in self._anchor.items():
            self._approach(s, anchor)
        zmp = None if cmd is None else zmp_within(cmd.zmp[:2], cmd.support, p.zmp_reference_max_outside)
        if not hold and cmd is not None:
            u = zmp - self.eps
            if p.com_reference_measured and est is not None:
                self.com.step_measured(u, cmd.zeta, dt, est.p_world_com)
            else:
                self.com.step(u, cmd.zeta, dt)
            if est is not None and (p.com_pull_position > 0 or p.com_pull_velocity > 0):
                self.com.p[:2] += p.com_pull_position * dt * (est.p_world_com[:2] - self.com.p[:2])
                self.com.v[:2] += p.com_pull_velocity * dt * (est.v_world_com[:2] - self.com.v[:2])
            self._zmp_input = u
            ground = self.foot_target[swing.other][2, 3] if swing is not None else \
                0.5 * (self.foot_target[Side.LEFT][2, 3] + self.foot_target[Side.RIGHT][2, 3])
            if p.com_height_lead_down and cmd.landing_target is not None:
                ground = min(ground, float(cmd.landing_target[2]))
            if p.com_height_lead_up > 0.0 and swing is not None:
                ground -= p.com_height_lead_up * max(0.0, ground - float(self._p_swing[2]))
            z, vz = com_height_step(float(self.com.p[2]), float(self.com.v[2]), ground + self.com_height,
                                    self._height_alpha, p.com_height_max_acceleration, dt)
            self.com.p[2], self.com.v[2] = z, vz
            if swing is not None:
                self._swing_step(cmd.swing_a_ref, cmd.swing_yaw_ref)
            self.trunk_task.R_world_frame = _yaw_matrix(self._trunk_yaw())
        self.com_task.target_world = self.com.p
        supports = self._supports(zmp)
        split = self._split(zmp, swing) if (p.cop_feedback_gain > 0.0 or p.force_difference_gain > 0.0) else None
        if p.force_difference_gain > 0.0 and foot_load is not None and not hold:
            self._force_difference(split, foot_load)

        self._ik_step()
        self.ik_ns = time.perf_counter_ns() - t0  # profiling only
        q = self.robot.state.q.copy()  # state.q is a view on placo's memory
        if hold:
            dq = self._zero_v
        elif switched and swing is not None and p.lift_off_keep_velocity:
            dq = self.dq.copy()  # the IK's jump as the foot's hard task is released is no motion
        else:
            dq = pin.difference(self.model, self.q, q)
            dq *= 1.0 / dt
        # ddq: finite difference of dq, low-passed (one-pole, time constant acceleration_filter_time)
        self.ddq += self._acc_alpha * ((dq - self.dq) * (1.0 / dt) - self.ddq)
        self.q, self.dq = q, dq

        ff = self.feedforward.compute(q, dq, self.ddq, supports)
        if self._hold_ticks > 0:
            self._hold_ticks -= 1
        elif self._eps_alpha > 0.0 and self._zmp_input is not None and ff.cop[0] == ff.cop[0]:  # not NaN
            target = ff.cop[:2]
            w = p.zmp_compensation_measured
            if cop is not None and cop[0] == cop[0]:  # not NaN
                if self._bias_alpha > 0.0:
                    self.cop_bias += self._bias_alpha * ((1.0 - w) * (cop[:2] - target) - self.cop_bias)
                target = (1.0 - w) * target + w * cop[:2]
            if self._bias_alpha > 0.0:
                target = target + self.cop_bias  # held while the COP is unmeasured (in the air)
            self.eps += self._eps_alpha * (target - self._zmp_input - self.eps)
            bound = p.zmp_compensation_max  # np.clip costs ~4 us on a 2-vector
            self.eps[0] = min(max(float(self.eps[0]), -bound), bound)
            self.eps[1] = min(max(float(self.eps[1]), -bound), bound)
        ctrl = q[self.q_index] + self.kv_over_kp * dq[self.v_index] + ff.tau * self.inv_kp
        if p.cop_feedback_gain > 0.0 and foot_cop is not None and not hold and split is not None:
            for side, cop_desired in split[1].items():
                self._cop_feedback(ctrl, side, cop_desired, foot_cop[side], foot_load[side])
        return JointTargets(ctrl, self.kp, self.kv, q, dq, ff, self.com.p.copy(), self.eps.copy())

    def _split(self, zmp: np.ndarray | None, swing: Side | None) -> tuple[float, dict] | None:
        """(right foot's load share [-], Side -> desired COP (x, y) [m]) of the feet on the ground, from the desired
        ZMP (2,) [m] (None: none): in single support the ZMP on the stance sole, in double support its split."""
        if zmp is None:
            return None
        if swing is not None:
            stance = swing.other
            return (1.0 if stance is Side.RIGHT else 0.0,
                    {stance: sole_point(self.foot_target[stance], self.sole_half, zmp)})
        r, cl, cr = distribute_zmp(zmp, self.foot_target[Side.LEFT], self.foot_target[Side.RIGHT], self.sole_half)
        return r, {Side.LEFT: cl, Side.RIGHT: cr}

    def _force_difference(self, split, foot_load: dict) -> None:
        """Foot force difference control (controller.stabilizer): in double support toward the split's normal
        forces, the measured total shared by its load share; in single support dz leaks away. The feet on the
        ground are held dz / 2 below (left) and above (right) where they touched down."""
        p = self.params
        fl, fr = float(foot_load[Side.LEFT]), float(foot_load[Side.RIGHT])
        if self.swing is None and split is not None:
            r = split[0]
            df_desired = (1.0 - 2.0 * r) * (fl + fr)  # (1 - r) F - r F
            self._dz_feet = force_difference_step(self._dz_feet, df_desired, fl - fr, p.force_difference_gain,
                                                  p.force_difference_leak_time, self.dt)
        else:
            self._dz_feet = force_difference_step(self._dz_feet, 0.0, 0.0, 0.0, p.force_difference_leak_time,
                                                  self.dt)
        for s, sign in ((Side.LEFT, -0.5), (Side.RIGHT, 0.5)):
            if s is not self.swing:
                T = self.foot_target[s].copy()
                T[2, 3] += sign * self._dz_feet
                self.foot_task[s].T_world_frame = T

    def _cop_feedback(self, ctrl: np.ndarray, side: Side, cop_desired, cop: np.ndarray, load: float) -> None:
        """Add to the ankle targets of the foot `side` the torque (`cop_feedback_gain`) that moves its measured COP
        (3,) [m] under the normal force load [N] toward cop_desired (2,) [m]."""
        if not cop[0] == cop[0] or load <= 0.0:  # NaN: not in contact
            return
        tx, ty = cop_feedback_torque(self.foot_target[side], cop_desired, cop, load, self.params.cop_feedback_gain)
        inv_kp = self.inv_kp
        for i, (mx, my) in zip(self.ankle_actuators[side].tolist(), self.ankle_torque_map[side].tolist()):
            ctrl[i] += (mx * tx + my * ty) * float(inv_kp[i])  # floats: no fancy indexing on a 2-vector

    def _approach(self, side: Side, anchor: np.ndarray) -> None:
        """Move a landed foot's target one tick toward its measured pose (first-order, `anchor_time`)."""
        T, a = self.foot_target[side], self._anchor_alpha
        T[:3, 3] += a * (anchor[:3, 3] - T[:3, 3])
        yaw = math.atan2(T[1, 0], T[0, 0])
        yaw += a * wrap_angle(math.atan2(anchor[1, 0], anchor[0, 0]) - yaw)
        T[:3, :3] = _yaw_matrix(yaw)
        self.foot_task[side].T_world_frame = T

    def _trunk_yaw(self) -> float:
        """[rad] the trunk's heading: midway between the feet targets' headings (the short way round)."""
        yl = math.atan2(self.foot_target[Side.LEFT][1, 0], self.foot_target[Side.LEFT][0, 0])
        yr = math.atan2(self.foot_target[Side.RIGHT][1, 0], self.foot_target[Side.RIGHT][0, 0])
        return mid_angle(yr, yl)

    def _set_gains(self) -> None:
        """Scale the stiffness of the ankles of the feet on the ground (stance-ankle compliance; damping kept)."""
        kp_scale = np.ones(len(self.kp))
        for s in Side:
            if s is not self.swing:
                kp_scale[self.ankles[s]] = self.params.stance_ankle_gain
        self.kp, self.kv = self.kp_nominal * kp_scale, self.kv_nominal
        self.kv_over_kp = self.kv / self.kp
        self.inv_kp = 1.0 / self.kp

    def _supports(self, zmp: np.ndarray | None) -> dict:
        """Load share of each foot on the ground: the desired ZMP's (2,) [m] position between the two foot
        points."""
        if self.swing is not None:
            return {self.swing.other: 1.0}
        pl, pr = self.foot_target[Side.LEFT][:2, 3], self.foot_target[Side.RIGHT][:2, 3]
        if zmp is None:
            return {Side.LEFT: 0.5, Side.RIGHT: 0.5}
        dx, dy = pr[0] - pl[0], pr[1] - pl[1]
        right = ((zmp[0] - pl[0]) * dx + (zmp[1] - pl[1]) * dy) / (dx * dx + dy * dy)
        right = min(max(right, 0.0), 1.0)
        return {Side.LEFT: 1.0 - right, Side.RIGHT: right}
