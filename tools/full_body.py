"""A scenario on a MuJoCo humanoid: the 1 ms loop around the foot-guided walker and the whole-body controller.

The tick, in this fixed order (each stage timed into `stage_ns`):
    estimation   read the plant (mj_step1: COM, velocities, feet; contact wrenches of the last step)
    law, swing   walker.tick: step phase, foot-guided law (eq. 9), virtual tractor (eqs. 29-32)
    ik           reference COM, foot targets, one placo IK step
    feedforward  inverse dynamics of the reference -> actuator targets
    physics      actuators + pushes, mj_step2, contact wrenches -> COP
    log          the trace
Before scenario time 0 the robot settles on its standing pose for `SETTLE_BEFORE` (not traced, not counted).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from controller.gait import Walker
from controller.support import Side
from controller.types import WalkParams
from controller.wbc import WbcParams, WholeBodyController
from models.robots import load_robot
from tools.plants.mujoco_plant import MujocoPlant
from tools.run import RunEnd, RunResult, final_state, make_allocator, make_planner, max_ticks, trace_tick
from tools.scenario import Scenario, ScenarioError, check_footsteps, max_step_length
from tools.trace import PHASES, Trace

SETTLE_BEFORE = 0.8  # [s] standing still before scenario time 0
BODY_POSE_DECIMATION = 20  # ticks between two recorded link poses (50 Hz)
STAGES = ("estimation", "law", "swing", "ik", "feedforward", "physics", "log", "total")
EXTRA_SIGNALS = {"cop_left": 3, "cop_right": 3, "force_left": 3, "force_right": 3, "com_ref": 3,
                 "zmp_model": 3, "eps": 2, "push": 3}


@dataclass(frozen=True)
class FullBodyParams:
    """Robot-specific control settings of the full-body loop."""

    wbc: WbcParams = WbcParams()
    touchdown_depth: float = 0.005  # [m] the swing path ends this far under the landing point
    touchdown_lead: float = 0.0  # [s] the law lands the capture point this long before the swing's T
    min_swing_duration: float = 0.3  # [s]
    first_step_extra: float = 0.0  # [s] added to the first step's T (narrow soles: the CP reaches the pivot late)
    # The walker's landing-point modification (step out when no extension helps), off by default: on the G1 a
    # 2 mm excursion of the desired ZMP at lift-off moved the landing 7 cm; the guards below bound it.
    modify_landing: bool = False
    modify_landing_deadband: float = 0.0  # [m] guards of the modification (controller.types.WalkParams)
    modify_landing_min_time: float = 0.0  # [s]
    modify_landing_rate: float = float("inf")  # [m/s]
    modify_landing_tread_margin: float = 0.0  # [m]
    cp_offset: bool = True  # the law aims at the periodic-gait capture point (controller.gait._cp_target)
    tow_clearance: bool = False  # raise the swing path until the predicted towed foot clears the edges
    tow_clearance_up: bool = False  # the same on step ups only


PARAMS = {
    # Stance-ankle compliance (controller.wbc): the ankles of the feet on the ground at 0.3 x kp (kv kept).
    # With stiff ankles the ankle PD fought the whole-body feed-forward (G1: |tau - tau_ff| 4.4 N m rms on the
    # stance ankle roll = a 1.4 cm COP error), the COP rode the sole edges and the G1 fell at step 2-3; TALOS
    # fell under a 10 N s push. With 0.3 both walk 10 steps and TALOS takes +-10 N s (0.4: the G1 falls again;
    # 0.1: TALOS falls under the push).
    # Multibody ZMP compensation: TALOS's 18 kg swing leg moves the multibody ZMP up to ~10 cm from the
    # pendulum's; a 10 ms filter tracked best (single-support error 8.3 mm vs 9.8 mm at 40 ms, 22 mm without).
    # COM height lead on step ups (1.0: the COM's ground follows the trailing swing foot until it is above the
    # stance sole): without it the COM rose over the higher tread at lift-off while the trailing foot was still
    # on the lower one, that leg went straight (knee 0.9 -> 0.23 rad), the IK solution oscillated tick to tick
    # and every joint saturated: 5 x 0.05 m fell at step 6 (0.08 / 0.10 / 0.12 m at steps 4-5); with it all
    # complete (0.5: 0.10 m falls). tow_clearance_up stays off: it removed the 2-3 riser strikes at 0.10-0.12 m
    # but blocks.toml then fell at its 0.05 m step down (as with tow_clearance).
    # Law horizon lead 0.010 s: the contact touchdown comes ~19 ms before T (touchdown_depth) while the capture
    # point moves ~0.7 m/s; CP error at touchdown p95 18 -> 9.5 mm on talos_flat (0.019 s: 1.6 mm, but an
    # outward 10 N s lateral push then fell). Reference COM pulled toward the measured state at 5/s: the open-
    # loop reference no longer holds a pushed robot back (forward 20 N s and backward 30 N s survived only with
    # it). Landing-point modification with a 10 mm dead band, none in the last 0.1 s, at most 5 m/s, soles
    # 0.02 m inside their tread. All three together, talos_flat, 0.1 s pushes at mid single support of step 4:
    # outward / inward lateral 20 / 25 N s, forward 30, backward 30 survived (before: 10 lateral, 15 forward,
    # 20 backward);
    # a 2 mm dead band made the blocks scene fall. Late in single support (80%) 10 N s outward still falls.
    "talos": FullBodyParams(WbcParams(fixed_joints=r"^(arm|gripper|head)_", ankle_joints=r"^leg_{side}_[56]_joint",
                                      stance_ankle_gain=0.3, zmp_compensation_time=0.01,
                                      zmp_compensation_max=0.1, zmp_compensation_hold=0.0,
                                      zmp_compensation_reset=False, com_height_lead_down=True,
                                      com_height_lead_up=1.0, com_pull_position=5.0, com_pull_velocity=5.0),
                          touchdown_lead=0.010, modify_landing=True, modify_landing_deadband=0.01,
                          modify_landing_min_time=0.1, modify_landing_rate=5.0, modify_landing_tread_margin=0.02),
    # G1 (0.06 m wide soles): from standing the desired ZMP enters the pivot sole only ~0.52 s into the first
    # step whatever T is (COM-ZMP model), so the first step gets 0.5 s more for a usable swing.
    # ZMP compensation bound 0.1 m (default 0.04): the swing leg's multibody ZMP shift reaches ~8 cm before
    # touchdown; clipped at 4 cm the reference's own COP ran off the desired one (SS error 27.9 -> 17.2 mm).
    # A weak pull (5 /s) of the reference COM state toward the measurement: the stance-ankle PD saw up to
    # 13 mrad of reference-vs-measured ankle error (~10 N m, ~3 cm of COP) as the open-loop reference drifted
    # from the robot; 5 /s: 16.4 mm; 30 /s falls at step 2 (measured COM noise enters the IK through stiff joints).
    # Measured-ZMP compensation (eps from the MEASURED COP, 10 ms): the reference's model input moves until the
    # measured COP is on the desired ZMP; single support 16.4 -> 6.6 mm mean (p95 45 -> 30 mm), double support
    # 11.2 -> 7.4, settle 46 -> 8 mm; survives +-3 N s lateral pushes at mid single support (fell at 2 N s).
    # Blend weight 0.3 / 0.6 / 1: 13.2 / 11.2 / 8.5 mm at 20 ms; 5 ms: 5.3 mm; 40 ms: 11.7 mm. Tried and dropped:
    # stance-ankle admittance (ankle pitch/roll targets integrating desired - measured COP, leak 0.05-0.5 s):
    # fell at step 2-5 in all 8 variants (the ankle rotates the stiff body and the law's ZMP follows the COM).
    # Landing-point modification (dead band 10 mm, none in the last 0.2 s, at most 2 m/s; with 0.1 s and 5 m/s
    # a forward 8 N s push fell): mid-single-support pushes survived 6 / 8 N s inward / outward lateral (5 / 7
    # without), forward 8 and backward 12 as without. No law-horizon lead: the goal-driven stairs fell with any.
    "g1": FullBodyParams(WbcParams(fixed_joints=r"_(shoulder|elbow|wrist)_", ankle_joints=r"^{side}_ankle_",
                                   stance_ankle_gain=0.3, zmp_compensation_max=0.1,
                                   com_pull_position=5.0, com_pull_velocity=5.0, zmp_compensation_measured=1.0,
                                   zmp_compensation_time=0.01), first_step_extra=0.5,
                       modify_landing=True, modify_landing_deadband=0.01, modify_landing_min_time=0.2,
                       modify_landing_rate=2.0, modify_landing_tread_margin=0.03),
}


@dataclass
class BodyPoses:
    """World poses of the robot's bodies every `decimation` ticks (for the recording)."""

    names: list
    ticks: list = field(default_factory=list)
    pos: list = field(default_factory=list)  # (nbody, 3) [m] each
    quat_wxyz: list = field(default_factory=list)  # (nbody, 4) each


def run_full_body(sc: Scenario, planner_name: str = "foot_guided", seed: int = 0, duration: float | None = None,
                  progress=None, viewer: bool = False) -> RunResult:
    """Run `sc` on its MuJoCo robot; see the module docstring. seed is unused (nothing is random)."""
    robot = load_robot(sc.robot)
    cfg = PARAMS.get(sc.robot, FullBodyParams())  # a robot without tuned settings starts from the defaults
    terrain = sc.terrain
    q0 = robot.standing_placo_q(terrain, sc.initial.left_foot, sc.initial.right_foot)
    plant = MujocoPlant(robot, terrain, sc.disturbances)
    plant.reset(robot.mj_qpos_from_placo_q(q0))
    wbc = WholeBodyController(robot, q0, terrain, sc.dt, cfg.wbc)

    view = _viewer(plant) if viewer else None
    settle_ticks = int(round(SETTLE_BEFORE / sc.dt))
    for _ in range(settle_ticks):
        plant.sense()
        targets = wbc.update(None, plant.foot_pose, hold=True)
        plant.actuate(-1, targets.ctrl)
        plant.step()
        if view is not None:
            view.tick()

    params = WalkParams(dt=sc.dt, step_duration=sc.walk.step_duration, swing_clearance=sc.walk.swing_clearance,
                        tractor_mass=sc.walk.tractor_mass, tractor_alpha=sc.walk.tractor_alpha,
                        sole=robot.sole_shape, landing_by_contact=True,
                        min_swing_duration=cfg.min_swing_duration, touchdown_depth=cfg.touchdown_depth,
                        touchdown_lead=cfg.touchdown_lead,
                        max_step_length=max_step_length(sc.robot), first_step_extra=cfg.first_step_extra,
                        modify_landing=cfg.modify_landing, cp_offset=cfg.cp_offset,
                        modify_landing_deadband=cfg.modify_landing_deadband,
                        modify_landing_min_time=cfg.modify_landing_min_time,
                        modify_landing_rate=cfg.modify_landing_rate,
                        modify_landing_tread_margin=cfg.modify_landing_tread_margin,
                        tow_clearance=cfg.tow_clearance, tow_clearance_up=cfg.tow_clearance_up)
    plant.sense()
    est0 = plant.estimate()
    duration = duration if duration is not None else sc.duration
    start_feet = dict(est0.p_world_foot)
    if sc.walk.steps is not None:
        check_footsteps(sc, robot.sole_shape, start_feet)  # reach and overlap with the model's soles
        allocator, plan = None, list(sc.walk.steps)
    else:
        allocator, plan = make_allocator(sc, robot.sole_shape, start_feet)
    capacity = max_ticks(sc, params, duration, len(plan))
    zeta0 = float(np.sqrt(9.8 / (est0.p_world_com[2] - est0.p_world_foot[Side.LEFT][2])))
    planner = make_planner(planner_name, sc, params, zeta0, start_feet, capacity)
    walker = Walker(list(sc.walk.steps or ()), params, planner, ground=terrain, allocator=allocator)

    trace = Trace(capacity, sc.dt, EXTRA_SIGNALS)
    stages = {name: np.zeros(capacity, dtype=np.int64) for name in STAGES}
    bodies = BodyPoses([plant.model.body(b).name for b in range(plant.model.nbody)])
    end = RunEnd(sc.dt, until_settled=duration is None)
    fall = None
    edge_episodes = plant.edge_contacts
    gains = None
    clock = time.perf_counter_ns
    wall0 = time.perf_counter()
    for k in range(capacity):
        t0 = clock()
        if k > 0:
            plant.sense()
        est = plant.estimate()
        if plant.edge_contacts != edge_episodes:  # a toe/heel box or shin started touching the terrain
            edge_episodes = plant.edge_contacts
            walker.record_event(k, "edge_contact", f"edge contact: {', '.join(plant.edge_geoms_touching())}")
        t1 = clock()
        try:
            cmd = walker.tick(k, est)
        except ValueError as e:  # the law's preconditions fail on a falling robot (COM below the pivot sole)
            fall = plant.fell() or f"controller stopped: {e}"
            break
        t2 = clock()
        try:
            targets = wbc.update(cmd, plant.foot_pose, est=est, cop=plant.zmp_actual)
        except RuntimeError as e:  # placo: the reference asks what the joints cannot do (a fall, usually)
            fall = f"whole-body IK failed ({e})"
            break
        t3 = clock()
        if targets.kp is not gains:
            gains = targets.kp
            plant.set_gains(targets.kp, targets.kv)
        plant.actuate(k, targets.ctrl)
        plant.step()
        t4 = clock()
        _trace(trace, est, cmd, plant, targets)
        if k % BODY_POSE_DECIMATION == 0:
            bodies.ticks.append(k)
            bodies.pos.append(plant.data.xpos.copy())
            bodies.quat_wxyz.append(plant.data.xquat.copy())
        t5 = clock()
        st = stages
        st["estimation"][k], st["swing"][k] = t1 - t0, walker.tick_ns["swing"]
        st["law"][k] = t2 - t1 - walker.tick_ns["swing"]
        st["ik"][k], st["feedforward"][k] = wbc.ik_ns, t3 - t2 - wbc.ik_ns
        st["physics"][k], st["log"][k], st["total"][k] = t4 - t3, t5 - t4, t5 - t0
        if view is not None:
            view.tick()
        if progress is not None and k % 100 == 0:
            progress(k, capacity)
        fall = plant.fell()
        if fall is not None or end.reached(k, walker):
            break
    wall = time.perf_counter() - wall0
    if view is not None:
        view.close()
    n = trace.n
    plant.sense()
    at_rest, final_cp_inside = final_state(plant.estimate(), walker)
    if fall is not None:
        walker.record_event(n - 1, "fall", f"fell: {fall}")
    extra = {"zmp_tracking": zmp_tracking(trace), "edge_contacts": plant.edge_contacts,
             "settle_time": SETTLE_BEFORE}
    result = RunResult(sc, planner_name, seed, trace, walker, wall, {kk: v[:n] for kk, v in stages.items()},
                       fall, at_rest, final_cp_inside, extra=extra)
    from tools.full_body_recording import logger

    result.extra_logger = logger(plant.model, bodies)
    return result


def _trace(trace: Trace, est, cmd, plant: MujocoPlant, targets) -> None:
    trace_tick(trace, est, cmd, plant.zmp_actual)
    d, n = trace.data, trace.n
    d["cop_left"][n] = plant.foot_cop[Side.LEFT]
    d["cop_right"][n] = plant.foot_cop[Side.RIGHT]
    d["force_left"][n] = plant.foot_force[Side.LEFT]
    d["force_right"][n] = plant.foot_force[Side.RIGHT]
    d["com_ref"][n] = targets.p_world_com_ref
    d["zmp_model"][n] = targets.ff.cop
    d["eps"][n] = targets.eps
    d["push"][n] = plant.data.xfrc_applied[plant.base_id, :3]
    trace.advance()


def zmp_tracking(trace: Trace) -> dict:
    """|desired ZMP - measured COP| in x-y [m] per phase: mean and 95th percentile (ticks with a COP)."""
    err = np.linalg.norm(trace["zmp_desired"][:, :2] - trace["zmp_actual"][:, :2], axis=1)
    phase = trace["phase"][:, 0]
    out = {}
    for name in ("single_support", "double_support", "settle"):
        e = err[(phase == PHASES.index(name)) & np.isfinite(err)]
        out[name] = {"mean": float(f"{e.mean():.4e}"), "p95": float(f"{np.percentile(e, 95):.4e}")} if len(e) \
            else {"mean": None, "p95": None}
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


def _viewer(plant: MujocoPlant):
    import os
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ScenarioError("--viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset); run headless without it")
    try:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(plant.model, plant.data)
    except (Exception, SystemExit) as e:  # pragma: no cover - GLFW failing exits the process
        raise ScenarioError(f"--viewer: cannot open MuJoCo's viewer ({type(e).__name__}: {e})") from None
        raise ScenarioError(f"--viewer: cannot open MuJoCo's viewer ({type(e).__name__}: {e})") from None
    return _Viewer(handle, plant.dt)
