"""The one tick loop: every scenario, on every plant, with every planner, runs through `run`.

The tick k (t = k dt from the plan start), in this order, each stage timed into `RunResult.stage_ns`:

    estimate   est = plant.read()              the measured state (COM, velocities, feet, contacts, COP), as
                                               the controller sees it (sensor noise, latency: Sensors), its
                                               COM through the profile's complementary filter (ComFilter)
    law        cmd = walker.tick(k, est)       step phase, desired ZMP and COM acceleration (eq. 9 and the
    swing                                      extension), swing target from the virtual tractor (eqs. 29-32)
    wbc        plant.write(k, cmd, est)        the plant's whole-body controller (full body: one placo IK
                                               step, inverse-dynamics feed-forward) -> actuator targets
    physics    plant.step(k)                   one tick of physics (and the contact wrenches -> COP)
    log        trace row, plant signals, observations; every `CHUNK` ticks the observer (live recording);
               the fall and end-of-run checks (so that `total` is the whole tick)

A run ends when the plant falls, the controller cannot continue (`ControllerError`), a stop is requested
(SIGINT / SIGTERM: `StopRequest`), the imposed duration is over, or `SETTLE_DURATION` after the plan is done and
after the last disturbance that ends (a push late in the walk, or after it, is given the same time to settle).
Whatever was traced is kept in every case.
"""

from __future__ import annotations

import array
import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from controller.estimator import ComFilter
from controller.gait import Walker
from controller.planners import DcmPlanner, FootGuidedPlanner, PreviewPlanner, zmp_reference
from controller.support import Side
from controller.types import ControllerError, EventKind, Phase, WalkParams
from models.profile import Profile
from models.robots import PROFILES, load_robot
from tools.plants.disturbances import Sensors
from tools.scenario import MAX_TICKS, NO_END, Scenario, ScenarioError
from tools.trace import SIGNALS, Trace

STAGES = ("estimate", "law", "swing", "wbc", "physics", "log", "total")
# Preview control's ZMP reference shifts to the pivot over this fraction of each step (its double support).
# Shorter ramps (0.2 T) make the point mass fall in Cases I and II (a lateral kick far outside the soles).
PREVIEW_DOUBLE_SUPPORT_FRACTION = 0.35
SETTLE_DURATION = 2.0  # [s] after the plan is done and the last disturbance is over, when the scenario gives no duration
REST_SPEED = 0.01  # [m/s] COM speed under which the robot is at rest
# Ticks between two calls of the observer (a live recording sends its columns then). A call costs ~25 ms
# whatever its rows (rerun's per-call cost: ~60 send_columns): every 100 ticks that was 250 us a tick, more
# than the tick itself; every 1000 (1 s simulated, a few updates a second in a live viewer) ~25 us.
CHUNK = 1000


class StopRequest:
    """Set `reason` (e.g. from a signal handler) to stop a run at the current tick."""

    def __init__(self):
        self.reason: str | None = None


@dataclass
class RunResult:
    scenario: Scenario
    planner: str
    seed: int
    trace: Trace
    walker: Walker
    plant: object
    wall_time: float  # [s]
    stage_ns: dict[str, np.ndarray]
    fall_reason: str | None
    stop_reason: str  # "completed" | "fell" | "interrupted" | "duration" | "not_completed"
    at_rest: bool
    final_cp_inside: bool
    extra: dict = field(default_factory=dict)  # plant-specific summary entries

    @property
    def completed(self) -> bool:
        return self.stop_reason == "completed"


@dataclass
class Setup:
    """A scenario made ready to run: its plant (started), walker and planner."""

    scenario: Scenario
    profile: Profile
    planner: str
    seed: int
    plant: object
    walker: Walker
    capacity: int  # ticks at most
    until_settled: bool  # stop SETTLE_DURATION after the plan is done (no imposed duration)
    sensors: Sensors  # what the controller measures: noise, latency


def walk_params(sc: Scenario, profile: Profile, sole) -> WalkParams:
    """The walker's parameters: the profile's gait settings (every field WalkParams shares by name; `reach` is
    its max_step_length), the scenario's walk, the robot's sole."""
    g = profile.gait
    shared = {f.name for f in dataclasses.fields(WalkParams)}
    settings = {f.name: getattr(g, f.name) for f in dataclasses.fields(g) if f.name in shared}
    if sc.walk.swing_clearance is not None:
        settings["swing_clearance"] = sc.walk.swing_clearance
    return WalkParams(**settings, dt=sc.dt, step_duration=sc.walk.step_duration, tractor_mass=sc.walk.tractor_mass,
                      tractor_alpha=sc.walk.tractor_alpha, sole=sole, max_step_length=g.reach)


def make_planner(name: str, sc: Scenario, params: WalkParams, zeta: float, start_feet: dict, horizon_ticks: int):
    if name == "foot_guided":
        return FootGuidedPlanner()
    if name in ("preview", "dcm") and sc.walk.steps is None:
        what = "preview control" if name == "preview" else "DCM tracking"
        raise ScenarioError(f"{sc.path}: walk.goal: {what} needs a footstep list (got {list(sc.walk.goal)!r})")
    if name == "preview":
        step_ticks = int(round(params.step_duration / params.dt))
        ref = zmp_reference(start_feet, list(sc.walk.steps), step_ticks,
                            ramp_ticks=int(round(PREVIEW_DOUBLE_SUPPORT_FRACTION * step_ticks)),
                            tail_ticks=horizon_ticks, first_step_extra_ticks=int(round(params.first_step_extra / params.dt)))
        # The point mass clips the ZMP and reports the COM acceleration; a full body tracks a pattern.
        return PreviewPlanner(zeta, params.dt, ref, measured_state=sc.is_point_mass)
    if name == "dcm":  # step 0's standing transfer as long as preview control's first double support
        return DcmPlanner(zeta, params.dt, start_feet, list(sc.walk.steps), params.step_duration,
                          PREVIEW_DOUBLE_SUPPORT_FRACTION * params.step_duration,
                          first_step_extra=params.first_step_extra)
    raise ValueError(f"unknown planner {name!r} (foot_guided, preview, dcm)")


def make_allocator(sc: Scenario, profile: Profile, sole, start_feet: dict, start_yaws: dict | None = None):
    """The online footstep allocator for a `walk.goal` scenario, its nominal plan checked now: an unreachable
    goal is bad input (ScenarioError naming walk.goal)."""
    from controller.footsteps import FootstepAllocator, FootstepError

    stance = float(abs(start_feet[Side.LEFT][1] - start_feet[Side.RIGHT][1]))
    limits = dataclasses.replace(profile.steps, stance_width=stance)
    if sc.walk.step_length is not None:
        limits = dataclasses.replace(limits, nominal_length=sc.walk.step_length)
    try:
        allocator = FootstepAllocator(sc.terrain, sole, limits, sc.walk.goal)
        plan = allocator.plan(start_feet, yaws=start_yaws)
    except FootstepError as e:
        raise ScenarioError(f"{sc.path}: walk.goal: {e} (got {list(sc.walk.goal)!r})") from None
    return allocator, plan


def max_ticks(sc: Scenario, params: WalkParams, duration: float | None, n_steps: int) -> int:
    if duration is not None:
        return int(round(duration / sc.dt))
    worst = n_steps * (params.step_duration + params.first_step_extra / max(n_steps, 1) + params.max_extension) \
        + SETTLE_DURATION + 1.0
    return max(int(math.ceil(worst / sc.dt)), _ticks_to_settle_disturbances(sc))


def last_disturbance_tick(sc: Scenario) -> int:
    """The tick after the last disturbance that ends is over (0 without one); one that never ends is not waited for."""
    ends = [k1 for k0, k1 in (d.ticks(sc.dt) for d in sc.disturbances) if k1 != NO_END]
    return max(ends, default=0)


def _ticks_to_settle_disturbances(sc: Scenario) -> int:
    """The ticks a run needs for its last disturbance to end and SETTLE_DURATION to pass after it."""
    return last_disturbance_tick(sc) + int(round(SETTLE_DURATION / sc.dt)) + 1


def _plant(sc: Scenario, seed: int, viewer: bool):
    """(plant, sole) of the scenario's robot, the plant started (a full-body robot settled on its pose)."""
    if sc.is_point_mass:
        from tools.plants.point_mass import PointMassPlant

        if viewer:
            raise ScenarioError(f"--viewer: the point mass has no MuJoCo scene to show; open the recording "
                                f"with rerun instead (got robot {sc.robot!r})")
        for i, d in enumerate(sc.disturbances):
            if d.kind == "push" and d.body is not None:
                raise ScenarioError(f"{sc.path}: disturbances[{i}].body: the point mass has no bodies to push "
                                    f"(got {d.body!r})")
        ini = sc.initial
        plant = PointMassPlant(ini.com, ini.left_foot, ini.right_foot, ini.mass, sc.sole, sc.dt, sc.terrain,
                               sc.disturbances, seed=seed)
        sole = sc.sole
    else:
        from tools.plants.full_body import FullBodyPlant, ViewerError

        robot = load_robot(sc.robot)
        try:
            plant = FullBodyPlant(robot, sc.terrain, sc.disturbances, sc.initial.left_foot, sc.initial.right_foot,
                                  sc.dt, viewer=viewer, mismatch=sc.model, seed=seed)
        except ViewerError as e:
            raise ScenarioError(str(e)) from None
        except RuntimeError as e:  # placo: no standing pose puts the soles there
            feet = [list(sc.initial.left_foot or ()), list(sc.initial.right_foot or ())]
            raise ScenarioError(f"{sc.path}: initial: {robot.name} cannot stand with its soles there (standing "
                                f"IK: {str(e).splitlines()[0]}) (got left_foot {feet[0]}, right_foot {feet[1]})") from None
        except KeyError as e:  # a pushed body the model does not have
            i = next(i for i, d in enumerate(sc.disturbances) if d.kind == "push" and d.body == e.args[0])
            raise ScenarioError(f"{sc.path}: disturbances[{i}].body: {robot.name} has no body named that "
                                f"(e.g. {robot.profile.base_link!r}, {robot.profile.trunk_link!r}) "
                                f"(got {e.args[0]!r})") from None
        sole = robot.sole_shape
    plant.start()
    return plant, sole


def build(sc: Scenario, planner: str = "foot_guided", seed: int = 0, duration: float | None = None,
          viewer: bool = False) -> Setup:
    """The plant (started), the walker and the planner of a scenario. Bad input (an unreachable goal, footsteps
    the robot cannot take, a run too long) raises ScenarioError before any tick."""
    from tools.scenario import check_footsteps, check_run_length

    profile = PROFILES[sc.robot]
    duration = duration if duration is not None else sc.duration
    plant, sole = _plant(sc, seed, viewer)
    est0 = plant.read()
    start_feet = {s: est0.p_world_foot[s].copy() for s in Side}
    params = walk_params(sc, profile, sole)
    if sc.walk.steps is not None:
        if not sc.is_point_mass:
            check_footsteps(sc, sole, start_feet, est0.yaw_world_foot)  # with the model's soles, from its feet
        allocator, plan = None, list(sc.walk.steps)
    else:
        allocator, plan = make_allocator(sc, profile, sole, start_feet, est0.yaw_world_foot)
        check_run_length(sc, len(plan))  # a goal's step count is known only now
    capacity = max_ticks(sc, params, duration, len(plan))
    if capacity > MAX_TICKS:
        quiet = last_disturbance_tick(sc)
        if duration is None and capacity == _ticks_to_settle_disturbances(sc):
            raise ScenarioError(f"{sc.path}: disturbances: the last ends at {quiet * sc.dt:g} s, and with "
                                f"{SETTLE_DURATION:g} s to settle the run would be {capacity} ticks of {sc.dt} s, more "
                                f"than {MAX_TICKS} (got an end at {quiet * sc.dt:g} s)")
        raise ScenarioError(f"{sc.path}: duration: {capacity} ticks of {sc.dt} s is more than {MAX_TICKS} "
                            f"(got {duration!r})")
    zeta0 = math.sqrt(9.8 / (est0.p_world_com[2] - est0.p_world_foot[Side.LEFT][2]))
    walker = Walker(list(sc.walk.steps or ()), params, make_planner(planner, sc, params, zeta0, start_feet, capacity),
                    ground=sc.terrain, allocator=allocator)
    return Setup(sc, profile, planner, seed, plant, walker, capacity, duration is None,
                 Sensors(sc.disturbances, seed, sc.dt))


def run_scenario(sc: Scenario, planner: str = "foot_guided", seed: int = 0, duration: float | None = None,
                 progress=None, viewer: bool = False, observer=None, stop: StopRequest | None = None) -> RunResult:
    """Build and run a scenario; see the module docstring."""
    setup = build(sc, planner, seed, duration, viewer)
    try:
        return run(setup, progress, observer, stop)
    finally:
        setup.plant.close()


def run(setup: Setup, progress=None, observer=None, stop: StopRequest | None = None) -> RunResult:
    """Tick the setup's plant and walker until the run ends. progress(k, capacity) every 100 ticks;
    observer(trace, walker) every CHUNK ticks and once at the end (live recording)."""
    sc, plant, walker, capacity = setup.scenario, setup.plant, setup.walker, setup.capacity
    measure = setup.sensors.measure if setup.sensors.active else None
    rate = setup.profile.gait.com_filter_rate
    com_filter = ComFilter(rate, sc.dt) if rate > 0 else None
    trace = Trace(capacity, sc.dt, plant.trace_signals)
    plant_stages = tuple(plant.stage_ns)
    ticks_ns = array.array("q")  # a row a tick, flat: STAGES then the plant's stages [ns] (8 bytes a value)
    settled = _SettleClock(sc.dt, setup.until_settled, last_disturbance_tick(sc))
    stop = stop if stop is not None else StopRequest()
    fall, stop_reason = None, None
    clock = time.perf_counter_ns
    tick_ns, plant_ns = walker.tick_ns, plant.stage_ns
    wall0 = time.perf_counter()
    for k in range(capacity):
        if stop.reason is not None:
            stop_reason = "interrupted"
            walker.record_event(k, EventKind.INTERRUPTED, signal=stop.reason)
            break
        t0 = clock()
        est = true = plant.read()
        if measure is not None:
            est = measure(k, true)
        if com_filter is not None:
            est = com_filter(est)
        t1 = clock()
        try:
            cmd = walker.tick(k, est)
            t2 = clock()
            plant.write(k, cmd, est)
        except ControllerError as e:
            fall = plant.fell() or f"controller stopped: {e}"
            break
        t3 = clock()
        plant.step(k)
        t4 = clock()
        trace_tick(trace, true, cmd, plant.zmp_actual)  # the plant's state, not the controller's view
        plant.record(trace)
        trace.advance()
        for kind, data in plant.observations():
            walker.record_event(k, kind, **data)
        if k % CHUNK == CHUNK - 1:
            fill_zmp_outside(trace)
            if observer is not None:
                observer(trace, walker)
        if progress is not None and k % 100 == 0:
            progress(k, capacity)
        fall = plant.fell()
        end = fall is not None or settled.reached(k, walker)
        t5 = clock()  # "log": everything after physics, the end-of-run checks included
        ticks_ns.extend((t1 - t0, tick_ns["law"], tick_ns["swing"], t3 - t2, t4 - t3, t5 - t4, t5 - t0,
                         *plant_ns.values()))
        if end:
            break
    wall = time.perf_counter() - wall0
    fill_zmp_outside(trace)
    n = trace.n
    at_rest, final_cp_inside = final_state(plant.read(), walker)
    if fall is not None:
        walker.record_event(max(n - 1, 0), EventKind.FALL, reason=fall)
        stop_reason = "fell"
    elif stop_reason is None:
        if walker.done and at_rest and final_cp_inside:
            stop_reason = "completed"
        else:
            stop_reason = "duration" if not setup.until_settled and not walker.done else "not_completed"
    if observer is not None:
        observer(trace, walker)
    table = np.frombuffer(ticks_ns, dtype=np.int64).reshape(-1, len(STAGES) + len(plant_stages))
    stage_ns = {name: table[:n, i].copy() for i, name in enumerate(STAGES + plant_stages)}
    return RunResult(sc, setup.planner, setup.seed, trace, walker, plant, wall, stage_ns,
                     fall, stop_reason, at_rest, final_cp_inside, plant.summary(trace))


class _SettleClock:
    """SETTLE_DURATION after the plan is done, and after `quiet_tick` (the last disturbance's end), the run ends
    (unless a duration is imposed)."""

    def __init__(self, dt: float, until_settled: bool, quiet_tick: int = 0):
        self.settle_ticks = int(round(SETTLE_DURATION / dt))
        self.until_settled = until_settled
        self.quiet_tick = quiet_tick
        self.done_tick: int | None = None

    def reached(self, k: int, walker: Walker) -> bool:
        if self.done_tick is None:
            if not walker.done:
                return False
            self.done_tick = k
        return self.until_settled and k - max(self.done_tick, self.quiet_tick) >= self.settle_ticks


def final_state(est, walker: Walker) -> tuple[bool, bool]:
    """(at rest: COM speed under REST_SPEED, capture point inside the support of both feet) at the end."""
    at_rest = bool(np.linalg.norm(est.v_world_com[:2]) < REST_SPEED)
    height = est.p_world_com[2] - min(est.p_world_foot[s][2] for s in Side)
    if not height > 0.0:
        return at_rest, False
    zeta = math.sqrt(9.8 / height)
    cp = est.p_world_com[:2] + est.v_world_com[:2] / zeta
    return at_rest, bool(walker.support_region(est, None).contains(cp))


_NAN3 = [math.nan] * 3


def trace_tick(trace: Trace, est, cmd, zmp_actual) -> None:
    """The signals every plant records (tools.trace.SIGNALS, in that order) into the current row, written at
    once (one table write instead of one a signal: this runs every tick of every plant); the caller advances."""
    p, v = est.p_world_com.tolist(), est.v_world_com.tolist()
    zeta = cmd.zeta
    swing = cmd.swing_side
    row = p + v
    row += (p[0] + v[0] / zeta, p[1] + v[1] / zeta)
    row += cmd.zmp.tolist()
    row += zmp_actual.tolist()
    row += cmd.com_acc.tolist()
    row += est.p_world_foot[Side.LEFT].tolist()
    row += est.p_world_foot[Side.RIGHT].tolist()
    row += _NAN3 if cmd.swing_p_ref is None else cmd.swing_p_ref.tolist()
    row += _NAN3 if cmd.tractor_point is None else cmd.tractor_point.tolist()
    row += (zeta, cmd.remaining_time, math.nan, cmd.phase.index,  # zmp_outside: fill_zmp_outside
            -1 if swing is None else (0 if swing is Side.LEFT else 1),
            est.yaw_world_foot[Side.LEFT], est.yaw_world_foot[Side.RIGHT])
    trace.table[trace.n, :_SIGNALS_WIDTH] = row
    trace.regions.append(cmd.support)


def fill_zmp_outside(trace: Trace) -> None:
    """The `zmp_outside` signal (how far the desired ZMP lies outside the support region in force [m], 0
    inside) of the rows traced since the last call, in batches: one vectorised inside test per run of ticks
    under the same region (regions are cached objects), `signed_distance` only for the ticks not surely inside.
    The same values as computing it every tick, at a fraction of the cost."""
    regions, first = trace.regions, trace.n - len(trace.regions)
    if not regions:
        return
    zmp = trace.data["zmp_desired"]
    out = trace.data["zmp_outside"]
    start = 0
    for i in range(1, len(regions) + 1):
        if i < len(regions) and regions[i] is regions[start]:
            continue
        region, rows = regions[start], slice(first + start, first + i)
        inside = region.contains_many(zmp[rows, :2], margin=_SURELY_INSIDE)
        out[rows, 0] = 0.0
        for j in np.flatnonzero(~inside):
            out[first + start + j, 0] = max(region.signed_distance(zmp[first + start + j]), 0.0)
        start = i
    regions.clear()


_SURELY_INSIDE = 1e-12  # [m] deeper than this inside, rounding cannot put a point outside


_SIGNALS_WIDTH = sum(SIGNALS.values())
assert tuple(SIGNALS) == ("com", "com_vel", "cp", "zmp_desired", "zmp_actual", "com_acc_desired", "left_foot",
                          "right_foot", "swing_ref", "tractor", "zeta", "remaining_time", "zmp_outside", "phase",
                          "swing", "foot_yaw"), "trace_tick writes the signals in this order"
