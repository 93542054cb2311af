"""One run of a scenario: plant + walker, ticked at dt, traced, then summarised (and recorded by the caller).

The tick, in order: read the plant -> controller (step phase, law, tractor) -> plant step -> trace.
Every stage is timed (tick_us in the summary). A fall stops the run; whatever was traced is kept.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from controller.gait import Walker
from controller.planners import FootGuidedPlanner, PreviewPlanner, zmp_reference
from controller.support import Side
from controller.types import WalkParams
from tools.scenario import Scenario, max_step_length
from tools.trace import PHASES, Trace

# Preview control's ZMP reference shifts to the pivot over this fraction of each step (its double support).
# Shorter ramps (0.2 T) demand a lateral kick far outside the soles from a standing start and the point mass
# falls in Cases I and II (measured); 0.35 T is the shortest tried that completes both.
PREVIEW_DOUBLE_SUPPORT_FRACTION = 0.35
SETTLE_DURATION = 2.0  # [s] after the plan is done, when the scenario gives no duration
REST_SPEED = 0.01  # [m/s] COM speed under which the robot is at rest


@dataclass
class RunResult:
    scenario: Scenario
    planner: str
    seed: int
    trace: Trace
    walker: Walker
    wall_time: float
    stage_ns: dict[str, np.ndarray]
    fall_reason: str | None
    at_rest: bool
    final_cp_inside: bool
    extra: dict = field(default_factory=dict)  # plant-specific summary entries
    extra_logger: object = None  # plant-specific recording entities: callable(result)

    @property
    def completed(self) -> bool:
        return self.fall_reason is None and self.walker.done and self.at_rest and self.final_cp_inside


def walk_params(sc: Scenario, sole) -> WalkParams:
    return WalkParams(dt=sc.dt, step_duration=sc.walk.step_duration, swing_clearance=sc.walk.swing_clearance,
                      tractor_mass=sc.walk.tractor_mass, tractor_alpha=sc.walk.tractor_alpha, sole=sole,
                      max_step_length=max_step_length(sc.robot))


def make_planner(name: str, sc: Scenario, params: WalkParams, zeta: float, start_feet: dict, horizon_ticks: int):
    if name == "foot_guided":
        return FootGuidedPlanner()
    if name == "preview":
        step_ticks = int(round(params.step_duration / params.dt))
        ref = zmp_reference(start_feet, list(sc.walk.steps), step_ticks, ramp_ticks=int(round(PREVIEW_DOUBLE_SUPPORT_FRACTION * step_ticks)),
                            tail_ticks=horizon_ticks)
        return PreviewPlanner(zeta, params.dt, ref)
    raise ValueError(f"unknown planner {name!r} (foot_guided, preview)")


# Reach of each robot kind for online allocation (walk.goal) [m]; the stance comes from the initial feet.
# max_yaw [rad], the most a landing turns from the pivot foot on a step that walks on: the largest measured on
# a listed-step curve (each step turned by it, 0.15 / 0.12 m ahead): TALOS 0.4 completes (0.6 is beyond its
# reach at the widened stance), the G1 0.3 (0.4 falls at step 6). max_yaw_in_place, for a step whose foot moves
# at most in_place_reach (0.2 m): both robots turned in place by 1.5 rad a step (two opening steps, goal
# heading 2.99 rad) with the CP at landing within 25 mm; 1.2 keeps a margin.
STEP_LIMITS = {
    "point-mass": dict(nominal_length=0.15, max_length=0.15, max_rise=0.05, edge_margin=0.005, lateral_gap=0.005),
    "talos": dict(nominal_length=0.25, max_length=0.32, max_rise=0.16, edge_margin=0.02, riser_margin=0.045,
                  max_yaw=0.4, max_yaw_in_place=1.2),
    "g1": dict(nominal_length=0.15, max_length=0.25, max_rise=0.08, edge_margin=0.03, riser_margin=0.035,
               max_yaw=0.3, max_yaw_in_place=1.2, max_backward=0.08, max_lateral=0.06),
}


def make_allocator(sc: Scenario, sole, start_feet: dict, start_yaws: dict | None = None):
    """The online footstep allocator for a `walk.goal` scenario, its nominal plan checked now: an unreachable
    goal is bad input (ScenarioError naming walk.goal)."""
    from controller.footsteps import FootstepAllocator, FootstepError, StepLimits
    from tools.scenario import ScenarioError

    stance = float(abs(start_feet[Side.LEFT][1] - start_feet[Side.RIGHT][1]))
    limits = StepLimits(stance_width=stance, **STEP_LIMITS.get(sc.robot, {}))  # a new robot: the defaults
    allocator = FootstepAllocator(sc.terrain, sole, limits, sc.walk.goal)
    try:
        plan = allocator.plan(start_feet, yaws=start_yaws)
    except FootstepError as e:
        raise ScenarioError(f"{sc.path}: walk.goal: {e} (got {list(sc.walk.goal)!r})") from None
    return allocator, plan


def max_ticks(sc: Scenario, params: WalkParams, duration: float | None, n_planned: int = 0) -> int:
    if duration is not None:
        return int(round(duration / sc.dt))
    n_steps = len(sc.walk.steps) if sc.walk.steps else 0
    if sc.walk.goal is not None:
        n_steps = n_planned
    worst = n_steps * (params.step_duration + params.max_extension) + SETTLE_DURATION + 1.0
    return int(math.ceil(worst / sc.dt))


def run_scenario(sc: Scenario, planner_name: str = "foot_guided", seed: int = 0, duration: float | None = None,
                 progress=None, viewer: bool = False) -> RunResult:
    """Run a scenario on its plant: the point mass, or a MuJoCo humanoid."""
    if sc.is_point_mass:
        return run_point_mass(sc, planner_name, seed, duration, progress)
    from tools.full_body import run_full_body

    return run_full_body(sc, planner_name, seed, duration, progress, viewer=viewer)


def run_point_mass(sc: Scenario, planner_name: str = "foot_guided", seed: int = 0,
                   duration: float | None = None, progress=None) -> RunResult:
    from tools.plants.point_mass import PointMassPlant

    params = walk_params(sc, sc.sole)
    ini = sc.initial
    plant = PointMassPlant(ini.com, ini.left_foot, ini.right_foot, ini.mass, sc.sole, sc.dt, sc.terrain,
                           sc.disturbances, seed=seed)
    zeta0 = math.sqrt(9.8 / plant.com_height)
    duration = duration if duration is not None else sc.duration
    start_feet = {Side.LEFT: np.array(ini.left_foot), Side.RIGHT: np.array(ini.right_foot)}
    allocator, plan = (None, list(sc.walk.steps)) if sc.walk.steps else make_allocator(sc, sc.sole, start_feet)
    capacity = max_ticks(sc, params, duration, len(plan))
    planner = make_planner(planner_name, sc, params, zeta0, start_feet, capacity)
    walker = Walker(list(sc.walk.steps or ()), params, planner, ground=sc.terrain, allocator=allocator)
    return _loop(sc, plant, walker, planner_name, seed, capacity, duration is None, progress)


class RunEnd:
    """When a run stops, besides a fall: SETTLE_DURATION after the plan is done, unless a duration is imposed."""

    def __init__(self, dt: float, until_settled: bool):
        self.settle_ticks = int(round(SETTLE_DURATION / dt))
        self.until_settled = until_settled
        self.done_tick: int | None = None

    def reached(self, k: int, walker: Walker) -> bool:
        if walker.done and self.done_tick is None:
            self.done_tick = k
        return self.until_settled and self.done_tick is not None and k - self.done_tick >= self.settle_ticks


def _loop(sc, plant, walker, planner_name, seed, capacity, stop_after_settle, progress) -> RunResult:
    trace = Trace(capacity, sc.dt)
    stages = {name: np.zeros(capacity, dtype=np.int64)
              for name in ("estimate", "law", "swing", "controller", "plant", "log", "total")}
    end = RunEnd(sc.dt, stop_after_settle)
    fall = None
    clock = time.perf_counter_ns
    wall0 = time.perf_counter()
    k = 0
    for k in range(capacity):
        t0 = clock()
        est = plant.estimate()
        t1 = clock()
        cmd = walker.tick(k, est)
        t2 = clock()
        plant.apply(k, cmd)
        t3 = clock()
        _trace_tick(trace, est, cmd, plant)
        t4 = clock()
        stages["estimate"][k], stages["controller"][k] = t1 - t0, t2 - t1
        stages["law"][k], stages["swing"][k] = walker.tick_ns["law"], walker.tick_ns["swing"]
        stages["plant"][k], stages["log"][k], stages["total"][k] = t3 - t2, t4 - t3, t4 - t0
        if progress is not None and k % 100 == 0:
            progress(k, capacity)
        fall = plant.fell()
        if fall is not None or end.reached(k, walker):
            break
    wall = time.perf_counter() - wall0
    n = trace.n
    at_rest, final_cp_inside = final_state(plant.estimate(), walker)
    return RunResult(sc, planner_name, seed, trace, walker, wall, {kk: v[:n] for kk, v in stages.items()},
                     fall, at_rest, final_cp_inside)


def final_state(est, walker: Walker) -> tuple[bool, bool]:
    """(at rest: COM speed under REST_SPEED, capture point inside the support of both feet) at the end."""
    at_rest = bool(np.linalg.norm(est.v_world_com[:2]) < REST_SPEED)
    zeta = math.sqrt(9.8 / max(est.p_world_com[2] - min(est.p_world_foot[s][2] for s in Side), 1e-6))
    cp = est.p_world_com[:2] + est.v_world_com[:2] / zeta
    return at_rest, bool(walker.support_region(est, None).contains(cp))


def trace_tick(trace: Trace, est, cmd, zmp_actual) -> None:
    """The signals every plant records (tools.trace.SIGNALS); the caller advances the trace.
    Rows are written in place (one dict lookup a signal): this runs every tick of every plant."""
    d, n = trace.data, trace.n
    p, v = est.p_world_com, est.v_world_com
    d["com"][n] = p
    d["com_vel"][n] = v
    cp = d["cp"][n]
    cp[0], cp[1] = p[0] + v[0] / cmd.zeta, p[1] + v[1] / cmd.zeta
    d["zmp_desired"][n] = cmd.zmp
    d["zmp_actual"][n] = zmp_actual
    d["com_acc_desired"][n] = cmd.com_acc
    d["left_foot"][n] = est.p_world_foot[Side.LEFT]
    d["right_foot"][n] = est.p_world_foot[Side.RIGHT]
    yaw = d["foot_yaw"][n]
    yaw[0], yaw[1] = est.yaw_world_foot[Side.LEFT], est.yaw_world_foot[Side.RIGHT]
    if cmd.swing_p_ref is not None:
        d["swing_ref"][n] = cmd.swing_p_ref
    if cmd.tractor_point is not None:
        d["tractor"][n] = cmd.tractor_point
    d["zeta"][n] = cmd.zeta
    d["remaining_time"][n] = cmd.remaining_time
    d["zmp_outside"][n] = max(cmd.support.signed_distance(cmd.zmp), 0.0)
    d["phase"][n] = PHASES.index(cmd.phase)
    d["swing"][n] = -1 if cmd.swing_side is None else (0 if cmd.swing_side is Side.LEFT else 1)


def _trace_tick(trace: Trace, est, cmd, plant) -> None:
    trace_tick(trace, est, cmd, plant.zmp_actual)
    trace.advance()
