"""A MuJoCo humanoid with its whole-body controller, behind the plant interface (tools.plants.base.Plant).

    read()    mj_step1: COM, velocities, feet, contacts of the last step (tools.plants.mujoco_plant)
    write()   the walker's command -> reference COM, foot targets, one placo IK step, inverse-dynamics
              feed-forward (controller.wbc) -> position-actuator targets, and the scenario's pushes
    step()    mj_step2, then the contact wrenches that acted over the tick -> centre of pressure

Before scenario time 0 the robot stands still on its standing pose for `SETTLE_BEFORE` (not traced, not
counted): `start()`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from controller.support import Side
from controller.types import Command, ControllerError, Estimate, EventKind, Phase
from controller.wbc import WholeBodyController
from models.robots import RobotModel
from tools.plants.disturbances import ZmpDisturbances
from tools.plants.mujoco_plant import MujocoPlant

SETTLE_BEFORE = 0.8  # [s] standing still before scenario time 0
BODY_POSE_DECIMATION = 20  # ticks between two recorded link poses (50 Hz)
SIGNALS = {"cop_left": 3, "cop_right": 3, "force_left": 3, "force_right": 3, "com_ref": 3, "zmp_model": 3,
           "eps": 2, "push": 3}  # `record` writes them in this order


@dataclass
class BodyPoses:
    """World poses of the robot's bodies every `decimation` ticks (for the recording)."""

    names: list
    ticks: list = field(default_factory=list)
    pos: list = field(default_factory=list)  # (nbody, 3) [m] each
    quat_wxyz: list = field(default_factory=list)  # (nbody, 4) each


class FullBodyPlant:
    """robot: a models.robots.RobotModel; terrain: models.terrain.Terrain; disturbances: the scenario's;
    p_world_left / p_world_right: initial sole centres [m] (None: the robot's default stance)."""

    trace_signals = SIGNALS

    def __init__(self, robot: RobotModel, terrain, disturbances=(), p_world_left=None, p_world_right=None,
                 dt: float = 0.001, viewer: bool = False, mismatch=None, seed: int = 0):
        self.robot = robot
        self.q0 = robot.standing_placo_q(terrain, p_world_left, p_world_right)
        self.mj = MujocoPlant(robot, terrain, disturbances, mismatch=mismatch)
        self.zmp_disturbances = ZmpDisturbances(disturbances, seed, dt)
        if abs(self.mj.dt - dt) > 1e-12:
            raise ValueError(f"the MuJoCo model runs at {self.mj.dt} s, the scenario at {dt} s")
        self.mj.reset(robot.mj_qpos_from_placo_q(self.q0))
        self.wbc = WholeBodyController(robot, self.q0, terrain, dt, robot.profile.wbc)
        self.dt = dt
        self.stage_ns = {"ik": 0, "feedforward": 0}
        self.bodies = BodyPoses([self.mj.model.body(b).name for b in range(self.mj.model.nbody)])
        self._viewer = _viewer(self.mj) if viewer else None
        self._targets = None
        self._gains = None
        self._edge_episodes = 0

    @property
    def model(self):
        return self.mj.model

    @property
    def zmp_actual(self) -> np.ndarray:
        return self.mj.zmp_actual

    # ---- the interface ----------------------------------------------------------------------------
    def start(self) -> None:
        mj, wbc = self.mj, self.wbc
        for _ in range(int(round(SETTLE_BEFORE / self.dt))):
            mj.sense()
            targets = wbc.update(None, mj.foot_pose, hold=True)
            mj.actuate(-1, targets.ctrl)
            mj.step()
            if self._viewer is not None:
                self._viewer.tick()
        self._edge_episodes = mj.edge_contacts

    def read(self) -> Estimate:
        self.mj.sense()
        return self.mj.estimate()

    def write(self, k: int, command: Command, est: Estimate) -> None:
        t0 = time.perf_counter_ns()
        if self.zmp_disturbances:  # the paper's Cases III and IV on the full body: the ZMP handed to the WBC
            zmp = command.zmp.copy()
            zmp[:2] += self.zmp_disturbances.at(k)
            command = dataclasses.replace(command, zmp=zmp)
        try:
            targets = self.wbc.update(command, self.mj.foot_pose, est=est, cop=est.p_world_cop,
                                      foot_cop=self.mj.foot_cop, foot_load=self.mj.foot_load)
        except RuntimeError as e:  # placo: the reference asks what the joints cannot do (a fall, usually)
            raise ControllerError(f"whole-body IK failed ({e})") from None
        self.stage_ns["ik"] = self.wbc.ik_ns
        self.stage_ns["feedforward"] = time.perf_counter_ns() - t0 - self.wbc.ik_ns
        if targets.kp is not self._gains:
            self._gains = targets.kp
            self.mj.set_gains(targets.kp, targets.kv)
        self.mj.actuate(k, targets.ctrl)
        self._targets = targets

    def step(self, k: int) -> None:
        self.mj.step()
        if self._viewer is not None:
            self._viewer.tick()

    def record(self, trace) -> None:
        n, mj, targets = trace.n, self.mj, self._targets
        row = mj.foot_cop[Side.LEFT].tolist()  # SIGNALS, in order, written as one row
        row += mj.foot_cop[Side.RIGHT].tolist()
        row += mj.foot_force[Side.LEFT].tolist()
        row += mj.foot_force[Side.RIGHT].tolist()
        row += targets.p_world_com_ref.tolist()
        row += targets.ff.cop.tolist()
        row += targets.eps.tolist()
        row += mj.push_force().tolist()
        trace.table[n, trace.row_slice("cop_left", "push")] = row
        if n % BODY_POSE_DECIMATION == 0:
            self.bodies.ticks.append(n)
            self.bodies.pos.append(mj.data.xpos.copy())
            self.bodies.quat_wxyz.append(mj.data.xquat.copy())

    def observations(self) -> list[tuple]:
        if self.mj.edge_contacts == self._edge_episodes:
            return []
        self._edge_episodes = self.mj.edge_contacts  # a toe/heel box or shin started touching the terrain
        return [(EventKind.EDGE_CONTACT, {"geoms": self.mj.edge_geoms_touching()})]

    def fell(self) -> str | None:
        return self.mj.fell()

    def summary(self, trace) -> dict:
        return {"zmp_tracking": zmp_tracking(trace), "edge_contacts": self.mj.edge_contacts,
                "settle_time": SETTLE_BEFORE}

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def zmp_tracking(trace) -> dict:
    """|desired ZMP - measured COP| in x-y [m] per phase: mean and 95th percentile (ticks with a COP); and in
    single support over the ticks whose desired ZMP lies in the support region (`single_support_feasible`): a
    demand outside it (the law saturated, as in the last ticks of a horizon with the capture point off its
    target) is an error no COP can follow, counted apart in `zmp_saturated_share`."""
    err = np.linalg.norm(trace["zmp_desired"][:, :2] - trace["zmp_actual"][:, :2], axis=1)
    phase = trace["phase"][:, 0]
    inside = trace["zmp_outside"][:, 0] <= 0.0

    def stats(e):
        return {"mean": float(f"{e.mean():.4e}"), "p95": float(f"{np.percentile(e, 95):.4e}")} if len(e) \
            else {"mean": None, "p95": None}

    out = {p.value: stats(err[(phase == p.index) & np.isfinite(err)]) for p in Phase}
    out["single_support_feasible"] = stats(err[(phase == Phase.SINGLE_SUPPORT.index) & inside & np.isfinite(err)])
    return out


class _Viewer:
    """MuJoCo's passive viewer, synced every ~16 ms of simulated time, paced to real time at most."""

    def __init__(self, handle, dt: float):
        self.handle, self.dt, self.k = handle, dt, 0
        self.wall0 = time.perf_counter()

    def tick(self) -> None:
        self.k += 1
        if self.k % 16 or not self.handle.is_running():
            return
        self.handle.sync()
        ahead = self.k * self.dt - (time.perf_counter() - self.wall0)
        if ahead > 0:
            time.sleep(ahead)

    def close(self) -> None:
        self.handle.close()


class ViewerError(Exception):
    """The viewer cannot open (the message names --viewer)."""


def _viewer(mj: MujocoPlant) -> _Viewer:
    import os
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError("--viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset); run headless without it")
    try:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(mj.model, mj.data)
    except (Exception, SystemExit) as e:  # pragma: no cover - GLFW failing exits the process
        raise ViewerError(f"--viewer: cannot open MuJoCo's viewer ({type(e).__name__}: {e})") from None
    return _Viewer(handle, mj.dt)


def export_mjcf(sc, path) -> None:
    """Write the MuJoCo scene of a full-body scenario (robot with meshes on its terrain) as MJCF XML, with a
    keyframe `standing`: the qpos and actuator targets of the robot after it settled on its standing pose
    (gravity feed-forward included), so that `mj_resetDataKeyframe(model, data, key)` makes it stand."""
    from pathlib import Path

    from models.robots import load_robot

    robot = load_robot(sc.robot)
    plant = FullBodyPlant(robot, sc.terrain, (), sc.initial.left_foot, sc.initial.right_foot, sc.dt)
    plant.start()
    spec = robot.mj_spec(sc.terrain, meshes=True)
    spec.add_key(name="standing", qpos=plant.mj.data.qpos.copy(), ctrl=plant.mj.data.ctrl.copy())
    spec.compile()
    Path(path).write_text(spec.to_xml())
