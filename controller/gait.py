"""The walker: a state machine of step phases around a ZMP planner and the virtual tractor (paper secs. II-A,
II-C, III), in the manner of lipm_walking_controller's states.

    DOUBLE_SUPPORT  enter: decide the step (online allocation)   run: the planner's desired ZMP travels into the
                    pivot sole; once it is inside (and, with `lift_off_wait`, the leaving foot is measured
                    unloaded), past T + max_extension (overdue), or once it has stayed outside both soles
                    for `saturated_lift_off` (a push), the swing foot lifts off (t + T_L) -> SINGLE_SUPPORT;
                    a saturated law whose capture point is over the leaving foot holds the double support,
                    drawing it toward the pivot until the law's ZMP is inside the pivot sole (`_update_hold`);
                    without `saturated_lift_off` the landing moves only for a capture point outside both soles
                    (inside, the double support brings it back; with it, the foot lifts off soon anyway);
                    a lift-off that comes late delays the landing, to keep `min_swing_duration` and, for the
                    path known at lift-off, a swing no faster than `max_swing_speed`
    SINGLE_SUPPORT  enter: a tractor on a new swing path          run: the law over the pivot sole, the tractor
                    tows the foot; touchdown (or T, on a plant without contact sensing) -> leave: record the
                    landing -> DOUBLE_SUPPORT, or SETTLE when the plan is done
    SETTLE          run: the capture point to the middle of both soles, the robot to rest

A step lands at T, counted in ticks; a duration extension (sec. II-C) moves T later, a landing-point
modification moves the landing point (with `shift_plan_with_landing`, the later steps with it), and step timing
(`shorten_steps`) moves T earlier when that point would be beyond the leg's reach, or when the capture point has
left the pivot sole outward and only a second step, the pivot foot's, can catch it; never sooner than the swing
foot gets to its landing at `max_swing_speed`. The law's support polygons
are the soles shrunk by `zmp_margin`, and its capture-point aim is drawn toward the pivot so that the target is
reached `transfer_time` after touchdown. Plant-agnostic: it reads an `Estimate` and returns a `Command` each tick;
it never integrates the plant.
"""

from __future__ import annotations

import collections
import math
import statistics
import time

import numpy as np

from controller import foot_guided, landing
from controller.footsteps import FootstepError
from controller.planners import FootGuidedPlanner, StepContext
from controller.support import Side, SoleShape, SupportRegion, rotation_2d, sole_x_envelope
from controller.tractor import VirtualTractor, clear_swing_path, predicted_touchdown, swing_path
from controller.types import (Command, ControllerError, Estimate, Event, EventKind, Footstep, Landing, Phase,
                              WalkParams, mid_angle, wrap_angle)

TOUCHDOWN_MIN_PROGRESS = 0.5  # share of the swing path's length before which a swing-foot contact is not a touchdown
TOUCHDOWN_HEIGHT_TOLERANCE = 0.03  # [m] a contact farther than this off its landing's height is no touchdown
TOUCHDOWN_GRACE = 0.2  # [s] a swing foot still in the air this long after T is put down where it is
MODIFIED_ZMP_MARGIN = 0.003  # [m] a modified landing aims the ZMP this far inside the support edge
REACH_TOLERANCE = 0.005  # [m] a landing demand farther than the reach by more than this is beyond it (step timing)
EDGE_HEIGHT_TOLERANCE = 0.01  # [m] a swing landing within this of its takeoff height stays on one level


class Walker:
    """Runs a footstep plan. `tick(k, estimate)` once per control tick k (t = k dt from the plan start)."""

    def __init__(self, steps: list[Footstep], params: WalkParams, planner=None, ground=None,
                 gravity: float = foot_guided.GRAVITY, allocator=None):
        """steps: the footstep plan; or none and an `allocator` (controller.footsteps) that decides each next
        landing online, from where the feet are when the step starts."""
        self.steps = list(steps)
        self.allocator = allocator
        self.params = params
        m = params.zmp_margin  # the law's soles: the real ones shrunk by the margin on every side
        if not 0.0 <= m < 0.5 * min(params.sole.length, params.sole.width):
            raise ValueError(f"zmp_margin must be in [0, half the sole's width) (got {m!r} for a "
                             f"{params.sole.length} x {params.sole.width} m sole)")
        self._law_sole = SoleShape(params.sole.length - 2.0 * m, params.sole.width - 2.0 * m,
                                   params.sole.heel_to_point - m)
        w = params.touchdown_lead_window
        if isinstance(w, bool) or not isinstance(w, int) or w < 0:
            raise ValueError(f"touchdown_lead_window must be a whole number of steps >= 0 (got {w!r})")
        for name in ("transfer_time", "lift_off_unloaded_time"):
            value = getattr(params, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0 s (got {value!r})")
        if not params.max_swing_speed > 0.0:  # also NaN
            raise ValueError(f"max_swing_speed must be > 0 m/s, inf for off (got {params.max_swing_speed!r})")
        if not params.saturated_lift_off > 0.0:  # also NaN
            raise ValueError(f"saturated_lift_off must be > 0 s, inf for off (got {params.saturated_lift_off!r})")
        self.planner = planner if planner is not None else FootGuidedPlanner()
        self.ground = ground
        # along a walk's heading the plan moves with a modified landing only where no tread edge is in the way
        self._ground_has_edges = ground is not None and hasattr(ground, "edges_x") and len(ground.edges_x()) > 0
        self.gravity = gravity
        self.events: list[Event] = []
        self.landings: list[Landing] = []
        self.step_index = 0
        self.phase: Phase | None = None  # set at tick 0
        self._step_start_tick = 0
        self._landing_tick = self._ticks(params.step_duration + params.first_step_extra)
        self._lift_tick = 0
        self.tractor: VirtualTractor | None = None
        self._extension_failed_reported = False
        self._landing_rate_limited = False  # this step's last landing modification was cut by its rate
        self._saturated_ds_ticks = 0  # consecutive double-support ticks of a saturated law (saturated_lift_off)
        self._unloaded_ticks = 0  # consecutive double-support ticks the leaving foot has been measured unloaded
        self._holding = False  # the double support holds the capture point (`_update_hold`)
        self.max_zmp_outside_support = 0.0  # [m], of the desired ZMP before any clipping
        self.saturated_ticks = 0  # ticks whose desired ZMP stayed outside the support region after extension
        self.rest_goal: np.ndarray | None = None
        self._retarget_swing = False
        self.extension_count = 0  # duration extensions over the run
        self._step_extension_ticks = 0  # ticks added to the current step by extensions
        self.tick_ns = {"law": 0, "swing": 0}  # wall time of the last tick's law and swing stages [ns]
        self._lead_ticks = self._ticks(params.touchdown_lead)  # the law's horizon ends this early
        self._lead_predicted = self._lead_ticks  # [ticks] the current step's lead before the correction
        self._swing_over_edges = False  # the current swing, at its lift-off, passes an edge or changes height
        # [ticks] how early each of the last touchdown_lead_window touchdowns came on its prediction: level swings
        # whose step was neither re-aimed nor shortened (a pushed step's timing error is the push's, not the tow's);
        # the correction is their median from the first one on
        self._lead_errors = collections.deque(maxlen=params.touchdown_lead_window)
        self._step_retimed = False  # the current step's landing was modified or its time shortened
        self._p_takeoff: np.ndarray | None = None  # [m] where the swing foot lifted off
        self._cp_error_scheduled: float | None = None  # [m] |CP - target| when the law's horizon ended
        # (tick, target [m], pivot ground [m], landing event data) of a law's horizon ending after its touchdown
        self._scheduled_after = None
        self._swing_extra = 0.0  # [m] added to the swing clearance at lift-off for the towed foot to clear edges
        self._enter = {Phase.DOUBLE_SUPPORT: self._enter_double_support,
                       Phase.SINGLE_SUPPORT: self._enter_single_support, Phase.SETTLE: self._enter_settle}
        self._run = {Phase.DOUBLE_SUPPORT: self._run_double_support,
                     Phase.SINGLE_SUPPORT: self._run_single_support, Phase.SETTLE: self._run_settle}
        self._leave = {Phase.DOUBLE_SUPPORT: lambda k, est: None, Phase.SINGLE_SUPPORT: self._leave_single_support,
                       Phase.SETTLE: lambda k, est: None}

    # ---- helpers ----------------------------------------------------------------------------------
    def _ticks(self, duration: float) -> int:
        return int(round(duration / self.params.dt))

    def record_event(self, tick: int, kind: EventKind, **data) -> None:
        """Add an event (also what a plant observes: edge contacts, a fall) to the run's events."""
        self.events.append(Event(tick, kind, data))

    @property
    def done(self) -> bool:
        return self.step_index >= len(self.steps)

    @property
    def current_step(self) -> Footstep | None:
        return None if self.done else self.steps[self.step_index]

    def support_region(self, est: Estimate, single_side: Side | None, sole: SoleShape | None = None
                       ) -> SupportRegion:
        """The convex hull of the measured soles (of one side only, or both); `sole` in place of the real one."""
        sole, yaw = sole if sole is not None else self.params.sole, est.yaw_world_foot
        if single_side is not None:
            return SupportRegion.of_soles(sole, [est.p_world_foot[single_side]], [yaw[single_side]])
        return SupportRegion.of_soles(sole, [est.p_world_foot[Side.LEFT], est.p_world_foot[Side.RIGHT]],
                                      [yaw[Side.LEFT], yaw[Side.RIGHT]])

    def _zeta(self, p_com: np.ndarray, ground_height: float) -> float:
        """zeta recomputed from the current COM height over the pivot sole (eq. 3)."""
        height = p_com[2] - ground_height
        if not height > 0.0:  # also NaN
            raise ControllerError(f"the COM is {float(height):.3f} m over the support sole: no pendulum left")
        return foot_guided.zeta_from_height(height, self.gravity)

    def _capture_point(self, est: Estimate, ground_height: float) -> tuple[np.ndarray, float]:
        """(the measured capture point (2,) [m], zeta [1/s]) over ground at ground_height [m]."""
        zeta = self._zeta(est.p_world_com, ground_height)
        return est.p_world_com[:2] + est.v_world_com[:2] / zeta, zeta

    # ---- the state machine ------------------------------------------------------------------------
    def tick(self, k: int, est: Estimate) -> Command:
        if self.phase is None:
            self._begin(k, est)
        self._note_law_horizon(k, est)
        if self.phase is Phase.SINGLE_SUPPORT and self._landed(k, est):
            self._switch(k, est, Phase.DOUBLE_SUPPORT)
        return self._run[self.phase](k, est)

    def _begin(self, k: int, est: Estimate) -> None:
        self.phase = Phase.DOUBLE_SUPPORT if (self.steps or self.allocator is not None) else Phase.SETTLE
        self._enter[self.phase](k, est)

    def _switch(self, k: int, est: Estimate, phase: Phase) -> None:
        """Leave the current phase and enter `phase` (entering double support with nothing left to do goes on
        to SETTLE)."""
        self._leave[self.phase](k, est)
        self.phase = phase
        self._enter[phase](k, est)

    # ---- DOUBLE_SUPPORT ---------------------------------------------------------------------------
    def _enter_double_support(self, k: int, est: Estimate) -> None:
        """Online allocation: decide the next landing from the measured feet (nothing left: settle)."""
        if self.allocator is not None and self.step_index >= len(self.steps):
            last = self.steps[-1].side if self.steps else None
            try:
                step = self.allocator.next_step(est.p_world_foot, last, est.yaw_world_foot)
            except FootstepError as e:  # the plan checked before the run held from the planned feet, not these
                raise ControllerError(f"no next footstep from where the feet are ({e})") from None
            if step is not None:
                self.steps.append(step)
                self.record_event(k, EventKind.FOOTSTEP, foot=step.side.value, at=step.p_world.tolist(),
                                  yaw=step.yaw)
        if self.done:
            self.phase = Phase.SETTLE
            self._enter_settle(k, est)

    def _run_double_support(self, k: int, est: Estimate) -> Command:
        p = self.params
        t_law = time.perf_counter_ns()
        # held, the step may lengthen but does not move its landing for a ZMP it does not command
        ctx, zmp, com_acc, region, pivot_sole, outside = self._law(k, est, both_feet=True, modify=not self._holding)
        law_zmp = zmp  # the lift-off waits for the law's own ZMP in the pivot sole, held or not
        if self._update_hold(k, est, ctx, outside, region, pivot_sole, law_zmp):
            cp = ctx.cp
            zmp = region.closest_point(cp + p.settle_rate / ctx.zeta * (cp - ctx.p_pivot))
            com_acc = foot_guided.com_acceleration(ctx.p_com, zmp, ctx.zeta)
        # A step whose capture-point target lies in the double-support hull (a short step beside the swing foot)
        # can hold the law's ZMP at the capture point, off the pivot sole, for ever: past the most a step may be
        # lengthened the swing foot lifts off anyway and the single-support law takes over.
        overdue = (self._landing_tick - self._step_start_tick) * p.dt > p.step_duration + p.max_extension
        # Only a planner that times and places its steps (`extends`) can catch the capture point by lifting off.
        self._saturated_ds_ticks = self._saturated_ds_ticks + 1 if (
            self.planner.extends and outside > p.modify_landing_deadband and not self._holding) else 0
        saturated = self._saturated_ds_ticks * p.dt >= p.saturated_lift_off
        self._unloaded_ticks = 0 if est.foot_contact[self.current_step.side] else self._unloaded_ticks + 1
        if overdue or saturated or (pivot_sole.contains(law_zmp) and self.planner.may_lift_off(ctx, pivot_sole)
                                    and self._unloaded(k)):
            if overdue:
                self.record_event(k, EventKind.LIFT_OFF_OVERDUE, waited=(k - self._step_start_tick) * p.dt)
            elif saturated:
                self.record_event(k, EventKind.LIFT_OFF_SATURATED, waited=(k - self._step_start_tick) * p.dt)
            self._saturated_ds_ticks = 0
            self._switch(k, est, Phase.SINGLE_SUPPORT)
            region = pivot_sole
        elif self._landing_tick - k <= (shortest := self._shortest_swing_ticks(est)):
            # The ZMP has not reached the pivot sole in time: keep a minimum swing (time, and speed over the
            # swing's length) by delaying the landing.
            self._landing_tick = k + shortest + 1
        command = self._command(k, est, zmp, com_acc, ctx.zeta, region)
        t_swing = time.perf_counter_ns()
        self.tick_ns["law"] = t_swing - t_law
        if self.phase is Phase.SINGLE_SUPPORT:
            self._tow(k, est, command)
        else:
            swing = self.current_step.side
            command.swing_yaw_ref = float(est.yaw_world_foot[swing])
            command.swing_p_ref = est.p_world_foot[swing].copy()
            command.swing_v_ref = np.zeros(3)
            command.swing_a_ref = np.zeros(3)
        self.tick_ns["swing"] = time.perf_counter_ns() - t_swing
        return command

    def _update_hold(self, k: int, est: Estimate, ctx, outside: float, region: SupportRegion,
                     pivot_sole: SupportRegion, law_zmp: np.ndarray) -> bool:
        """Whether the double support holds this tick (and `_holding` with it): the law is saturated (its ZMP
        `law_zmp` [m] `outside` [m] both soles, more than the dead band) with the capture point inside them but
        nearer the leaving sole than the pivot's, as after a catch step landed beside the foot the capture point
        is over. Lifting that foot would leave the capture point to diverge from the pivot faster than a step can
        follow. Held, the ZMP (settle_rate, clipped to both soles) brings it toward the pivot until the law's own
        ZMP is inside the pivot sole. Nearer the pivot sole, a saturated law lifts off (`saturated_lift_off`): the
        capture point runs toward the pivot, and the step catches it; outside both soles there is no double
        support to hold it with."""
        p = self.params
        was_holding = self._holding
        if not (self.planner.extends and (was_holding or outside > p.modify_landing_deadband)):
            self._holding = False  # the every-tick case: no capture point needed
            return False
        cp = ctx.cp
        self._holding = region.contains(cp) and not pivot_sole.contains(law_zmp)
        if self._holding and not was_holding:
            leaving = self.support_region(est, self.current_step.side, self._law_sole)
            self._holding = leaving.signed_distance(cp) < pivot_sole.signed_distance(cp)
            if self._holding:
                self.record_event(k, EventKind.DOUBLE_SUPPORT_HELD, outside=outside)
        return self._holding

    def _shortest_swing_ticks(self, est: Estimate) -> int:
        """The shortest swing [ticks]: min_swing_duration, and the swing path's length at max_swing_speed. Before
        the path exists its length is taken as the horizontal distance plus the height change and a rise to the
        clearance and back: on flat ground the path's control polygon, within 3 % of the paths built on the flat
        family's walks. A re-aimed landing or a shortened step later in the swing is not re-checked."""
        p = self.params
        ticks = self._ticks(p.min_swing_duration)
        if math.isinf(p.max_swing_speed):
            return ticks
        step = self.current_step
        foot, land = est.p_world_foot[step.side], step.p_world
        length = (math.hypot(float(land[0] - foot[0]), float(land[1] - foot[1])) + abs(float(land[2] - foot[2]))
                  + 2.0 * p.swing_clearance)
        return max(ticks, int(math.ceil(length / (p.max_swing_speed * p.dt))))

    def _unloaded(self, k: int) -> bool:
        """The foot about to lift carries no weight any more (its measured contact off for `lift_off_unloaded_time`
        [s], at least one tick), or `lift_off_wait` [s] is over since the step began: lifted while loaded, the
        foot takes its share of the weight with it and the pivot's centre of pressure jumps."""
        p = self.params
        if p.lift_off_wait <= 0.0 or k - self._step_start_tick >= self._ticks(p.lift_off_wait):
            return True
        return self._unloaded_ticks >= max(self._ticks(p.lift_off_unloaded_time), 1)

    # ---- SINGLE_SUPPORT ---------------------------------------------------------------------------
    def _enter_single_support(self, k: int, est: Estimate) -> None:
        self._holding = False  # an overdue lift-off can end a hold
        swing = self.current_step.side
        self._p_takeoff = np.asarray(est.p_world_foot[swing], dtype=float).copy()
        self._yaw_takeoff = float(est.yaw_world_foot[swing])
        path = self._start_tractor(self._p_takeoff, k, self._yaw_takeoff)
        self._lift_tick = k
        p = self.params
        duration = self._swing_time_left(k)
        lead = self._ticks(p.touchdown_lead)
        if p.touchdown_lead_predicted:  # the law's horizon ends when the towed foot is predicted to touch down
            touch = predicted_touchdown(path, duration, p.touchdown_depth, p.tractor_mass, p.tractor_alpha)
            lead = self._ticks(duration - touch)
        self._lead_predicted = lead
        # learnt on level swings, for level swings: over an edge or a height change the foot lands otherwise
        level = not self._swing_over_edges
        correction = int(round(statistics.median(self._lead_errors))) if self._lead_errors and level else 0
        # at least one tick of horizon left at the lift-off, and none past the swing's end
        self._lead_ticks = min(max(lead + correction, 0), max(self._ticks(duration) - 1, 0))
        self.record_event(k, EventKind.LIFT_OFF, foot=swing.value, path=path.sample(48))

    def _run_single_support(self, k: int, est: Estimate) -> Command:
        t_law = time.perf_counter_ns()
        ctx, zmp, com_acc, region, _, _ = self._law(k, est, both_feet=False)
        command = self._command(k, est, zmp, com_acc, ctx.zeta, region)
        t_swing = time.perf_counter_ns()
        self.tick_ns["law"] = t_swing - t_law
        if self._retarget_swing:
            self._reaim_tractor(k)
        self._tow(k, est, command)
        self.tick_ns["swing"] = time.perf_counter_ns() - t_swing
        return command

    def _landed(self, k: int, est: Estimate) -> bool:
        if self.params.landing_by_contact:
            if k >= self._landing_tick + self._ticks(TOUCHDOWN_GRACE):
                return True
            if not est.foot_contact[self.current_step.side]:
                return False
            # A contact early in the swing (a toe scraping the tread it leaves) is not a touchdown, nor one off the
            # landing's level (a foot box caught on a tread edge above or below it).
            late_in_swing = (self.tractor is not None and
                             self.tractor.path.arc_fraction(self.tractor.state.s) >= TOUCHDOWN_MIN_PROGRESS)
            step = self.current_step
            level = abs(float(est.p_world_foot[step.side][2]) - float(step.p_world[2])) <= TOUCHDOWN_HEIGHT_TOLERANCE
            return late_in_swing and level and k - self._lift_tick >= self._ticks(0.5 * self.params.min_swing_duration)
        return k >= self._landing_tick

    def _note_law_horizon(self, k: int, est: Estimate) -> None:
        """At the end of the law's horizon (the scheduled landing tick), how close the capture point is to the
        law's target: for the step in the air, or for the last landing when its touchdown came first."""
        if self.phase is Phase.SINGLE_SUPPORT and k == self._horizon_end_tick:
            self._cp_error_scheduled = self._cp_target_error(est)
        if self._scheduled_after is not None and k == self._scheduled_after[0]:
            _, target, ground_z, data = self._scheduled_after
            cp, _ = self._capture_point(est, ground_z)
            data["cp_target_error_scheduled"] = float(np.linalg.norm(cp - target))
            self._scheduled_after = None

    @property
    def _horizon_end_tick(self) -> int:
        """The tick the law's horizon ends: the landing tick less the touchdown lead."""
        return self._landing_tick - self._lead_ticks

    def _note_retimed(self, k: int) -> None:
        """A landing moved or a step shortened at tick k while the law's horizon was open: the touchdown's timing
        error is the disturbance's, and the tow's lead learns nothing from it. (After the horizon the law runs on
        its last tick, and a late touchdown's timing is still the tow's.)"""
        if k < self._horizon_end_tick:
            self._step_retimed = True

    def _cp_target_error(self, est: Estimate) -> float:
        """[m] the measured capture point's distance from the current step's target (`_cp_target`)."""
        step = self.current_step
        cp, zeta = self._capture_point(est, est.p_world_foot[step.side.other][2])
        return float(np.linalg.norm(cp - self._aim(step, zeta, est.p_world_foot[step.side.other][:2])))

    def _leave_single_support(self, k: int, est: Estimate) -> None:
        """Touchdown: record the landing (and the capture point then) and start the next step's clock."""
        step = self.current_step
        cp, zeta = self._capture_point(est, est.p_world_foot[step.side.other][2])
        landing = Landing(step.side, k, (k - self._step_start_tick) * self.params.dt,
                          np.asarray(step.p_world, dtype=float), est.p_world_foot[step.side].copy(), cp,
                          step.yaw, float(est.yaw_world_foot[step.side]))
        self.landings.append(landing)
        # The law aims at its own target (cp_offset: ahead of the landing point), by the scheduled landing tick.
        cp_target = self._aim(step, zeta, est.p_world_foot[step.side.other][:2])
        self.record_event(k, EventKind.LANDING, foot=step.side.value, error=landing.error,
                          cp_error=landing.cp_error, extended=self._step_extension_ticks * self.params.dt,
                          cp_target=cp_target.tolist(), cp_target_error=float(np.linalg.norm(cp - cp_target)),
                          scheduled_tick=self._horizon_end_tick,
                          cp_target_error_scheduled=self._cp_error_scheduled)
        early = self._landing_tick - self._lead_predicted - k  # [ticks] before the predicted touchdown
        # The tow's bias is of the order of its predicted lead; a touchdown further off is a disturbance's (a step
        # a push extended lands hundreds of ticks before its re-timed tick), and as the window's first sample it
        # would end the next horizon that early.
        if self.params.touchdown_lead_window > 0 and not self._swing_over_edges and not self._step_retimed \
                and abs(early) <= self._lead_predicted:
            self._lead_errors.append(early)
        if self._cp_error_scheduled is None:  # touchdown first: the CP is compared with this target then
            self._scheduled_after = (self._horizon_end_tick, cp_target,
                                     float(est.p_world_foot[step.side.other][2]), self.events[-1].data)
        self._cp_error_scheduled = None
        self._step_extension_ticks = 0
        self.step_index += 1
        self.tractor = None
        self._extension_failed_reported = False
        self._landing_rate_limited = False
        self._step_retimed = False
        self._unloaded_ticks = 0
        self._step_start_tick = k
        self._landing_tick = k + self._ticks(self.params.step_duration)

    # ---- SETTLE -----------------------------------------------------------------------------------
    def _enter_settle(self, k: int, est: Estimate) -> None:
        self.rest_goal = 0.5 * (est.p_world_foot[Side.LEFT][:2] + est.p_world_foot[Side.RIGHT][:2])

    def _run_settle(self, k: int, est: Estimate) -> Command:
        """Drive the capture point to the middle of both soles and hold it (at rest)."""
        t_law = time.perf_counter_ns()
        region = self.support_region(est, None, self._law_sole)
        ground_z = 0.5 * (est.p_world_foot[Side.LEFT][2] + est.p_world_foot[Side.RIGHT][2])
        cp, zeta = self._capture_point(est, ground_z)
        # xi' = zeta (xi - zmp) = -rate (xi - goal)  <=>  zmp = xi + rate / zeta (xi - goal)
        zmp = cp + self.params.settle_rate / zeta * (cp - self.rest_goal)
        zmp = region.closest_point(zmp)
        com_acc = foot_guided.com_acceleration(est.p_world_com[:2], zmp, zeta)
        self.tick_ns["law"], self.tick_ns["swing"] = time.perf_counter_ns() - t_law, 0
        return Command(np.array([zmp[0], zmp[1], ground_z]), np.array([com_acc[0], com_acc[1], 0.0]), zeta,
                       Phase.SETTLE, region)

    # ---- the law, shared by both stepping phases ------------------------------------------------------
    def _law(self, k: int, est: Estimate, both_feet: bool, modify: bool = True):
        """The planner's desired ZMP over the region in force, after any duration extension or (with `modify`)
        landing-point modification, which a double support that waits for the law (no `saturated_lift_off`) makes
        only for a capture point outside both soles: (context, zmp (2,), com_acc (2,), region, pivot sole, how far
        [m] the zmp lies outside the region, <= 0 inside)."""
        step = self.current_step
        pivot = step.side.other
        p_pivot = est.p_world_foot[pivot]
        zeta = self._zeta(est.p_world_com, p_pivot[2])
        remaining = max(self._horizon_end_tick - k, 1)
        ctx = StepContext(k, self.params.dt, zeta, est.p_world_com[:2], est.v_world_com[:2],
                          None if est.a_world_com is None else est.a_world_com[:2],
                          p_pivot[:2], self._aim(step, zeta, p_pivot[:2]), remaining)
        pivot_sole = self.support_region(est, pivot, self._law_sole)
        region = self.support_region(est, None, self._law_sole) if both_feet else pivot_sole
        zmp, com_acc = self.planner.desired(ctx)
        outside = region.signed_distance(zmp)
        if both_feet and modify and outside > 0.0 and math.isinf(self.params.saturated_lift_off) \
                and region.contains(ctx.cp):
            modify = False  # a double support that waits for the law brings a capture point inside it back
        if outside > 0.0 and self.planner.extends:
            zmp, com_acc, region, outside = self._extend(k, ctx, zmp, com_acc, region, outside,
                                                         float(est.yaw_world_foot[pivot]), modify,
                                                         est.p_world_foot[step.side])
        self.max_zmp_outside_support = max(self.max_zmp_outside_support, outside)
        if outside > 0.0:
            self.saturated_ticks += 1
        return ctx, zmp, com_acc, region, pivot_sole, outside

    def _command(self, k: int, est: Estimate, zmp, com_acc, zeta: float, region: SupportRegion) -> Command:
        step = self.current_step
        return Command(np.array([zmp[0], zmp[1], est.p_world_foot[step.side.other][2]]),
                       np.array([com_acc[0], com_acc[1], 0.0]), zeta, self.phase, region, swing_side=step.side,
                       landing_target=np.asarray(step.p_world, dtype=float),
                       remaining_time=(self._landing_tick - k) * self.params.dt)

    def _tow(self, k: int, est: Estimate, command: Command) -> None:
        """The tractor's step (eqs. 29-32): the swing-foot reference of this tick."""
        swing = self.current_step.side
        p_ref, v_ref, a_ref = self.tractor.step((self._landing_tick - k) * self.params.dt, self.params.dt,
                                                est.p_world_foot[swing], est.v_world_foot[swing])
        command.swing_p_ref, command.swing_v_ref, command.swing_a_ref = p_ref, v_ref, a_ref
        command.tractor_point = self.tractor.position.copy()
        command.swing_yaw_ref = self.tractor.yaw

    def _aim(self, step: Footstep, zeta: float, p_pivot: np.ndarray) -> np.ndarray:
        """The law's capture-point aim at its horizon [m]: the target (`_cp_target`) drawn toward the pivot point
        p_pivot [m] so that it is reached `transfer_time` tau [s] after the touchdown, while the load still passes
        to the new foot and the centre of pressure stays near the old one: xi(tau) = p + (xi_td - p) e^(zeta tau)
        (xi' = zeta (xi - p), from eqs. 1-2, with the ZMP held at p), hence xi_td = p + (target - p) e^(-zeta tau)."""
        target = self._cp_target(step, zeta)
        tau = self.params.transfer_time
        if tau <= 0.0:
            return target
        pivot = np.asarray(p_pivot, dtype=float)[:2]
        return pivot + math.exp(-zeta * tau) * (target - pivot)

    def _target_for_aim(self, aim: np.ndarray, zeta: float, p_pivot: np.ndarray) -> np.ndarray:
        """The inverse of `_aim`: the capture-point target [m] whose aim is `aim` [m]."""
        tau = self.params.transfer_time
        if tau <= 0.0:
            return np.asarray(aim, dtype=float)
        pivot = np.asarray(p_pivot, dtype=float)[:2]
        return pivot + math.exp(zeta * tau) * (np.asarray(aim, dtype=float) - pivot)

    def _cp_target(self, step: Footstep, zeta: float) -> np.ndarray:
        """The law's capture-point target dxS [m]: the landing point, or with `cp_offset` the capture point a
        periodic LIPM gait (ZMP on the pivot) starts the next step with: ahead of the landing point by
        L / (e^(zeta T) - 1) and toward the next landing by W / (e^(zeta T) + 1), (L, W) the next step's x, y
        from this landing point (walks along x). Without the offset a narrow-soled robot begins every step
        with the ZMP demand near the outer sole edge."""
        following = self.step_index + 1
        if not self.params.cp_offset or following >= len(self.steps):
            return np.asarray(step.p_world, dtype=float)[:2]
        x, y = float(step.p_world[0]), float(step.p_world[1])  # plain floats: same arithmetic, ~3x cheaper
        nx, ny = float(self.steps[following].p_world[0]), float(self.steps[following].p_world[1])
        growth = math.exp(zeta * self.params.step_duration)
        heading = mid_angle(step.yaw, self.steps[following].yaw)  # the walk's direction over the two steps
        if heading == 0.0:
            return np.array([x + (nx - x) / (growth - 1.0), y + (ny - y) / (growth + 1.0)])
        rot = rotation_2d(heading)
        rel = rot.T @ np.array([nx - x, ny - y])  # forward / lateral in the walk's direction
        return np.array([x, y]) + rot @ np.array([rel[0] / (growth - 1.0), rel[1] / (growth + 1.0)])

    def _extend(self, k, ctx, zmp, com_acc, region, outside, yaw_pivot: float, modify: bool,
                p_swing: np.ndarray):
        """Sec. II-C: lengthen the remaining time until the desired ZMP lies inside the region (else, with
        `modify`, modify the landing; yaw_pivot [rad]: the pivot foot's heading; p_swing [m]: the swinging
        foot, measured)."""
        p = self.params
        T = ctx.remaining_ticks * p.dt
        max_ext = p.max_extension - (self._landing_tick - self._step_start_tick) * p.dt + p.step_duration
        T_new = None
        if max_ext > 0.0:
            T_new = foot_guided.extended_duration(lambda t: self.planner.zmp_for_time(ctx, t), region, T,
                                                  max_extension=max_ext)
        if T_new is None:
            if not self._extension_failed_reported:
                self.record_event(k, EventKind.EXTENSION_FAILED, outside=outside)
                self._extension_failed_reported = True
            if modify and self._may_modify(ctx, outside):
                return self._modify_landing(k, ctx, zmp, com_acc, region, outside, yaw_pivot, p_swing)
            return zmp, com_acc, region, outside
        ticks = max(int(math.ceil(T_new / p.dt - 1e-9)), ctx.remaining_ticks)
        self._landing_tick = k + ticks + self._lead_ticks
        ctx.remaining_ticks = ticks
        zmp, com_acc = self.planner.desired(ctx)
        self.extension_count += 1
        if self._step_extension_ticks == 0:  # the first of this step: later ones are summed at the landing
            self.record_event(k, EventKind.EXTENSION, old_remaining=T, new_remaining=ticks * p.dt, outside=outside)
        self._step_extension_ticks += ticks - int(round(T / p.dt))
        return zmp, com_acc, region, max(region.signed_distance(zmp), 0.0)

    def _may_modify(self, ctx, outside: float) -> bool:
        """Landing-point modification is on, the ZMP is out by more than the dead band, and time is left, or this
        step's last modification was cut short by the rate limit: its landing is still owed, and the step may go
        on moving it (at the rate) until the touchdown, also after the ZMP came back within the dead band for a
        while (a step shortened to modify_landing_min_time would otherwise land where one tick's rate let it).
        A step whose modifications all completed starts none with less than modify_landing_min_time left."""
        p = self.params
        return (p.modify_landing and outside > p.modify_landing_deadband
                and (ctx.remaining_ticks * p.dt >= p.modify_landing_min_time or self._landing_rate_limited))

    def _modify_landing(self, k, ctx, zmp, com_acc, region, outside, yaw_pivot: float, p_swing: np.ndarray):
        """Move the landing point so that the law's ZMP becomes the support point nearest its demand."""
        p = self.params
        step = self.current_step
        edge = region.closest_point(zmp)
        # Inward along the violated edge's normal only: a step toward the pivot point would also move the
        # component that was inside, and the landing with it (by the law's sensitivity, ~e^(zeta T)/2).
        inward = edge - zmp
        norm = float(np.linalg.norm(inward))
        aim = edge + inward * (MODIFIED_ZMP_MARGIN / norm) if norm > 0.0 else edge
        if not region.contains(aim):
            aim = edge
        target = self._landing_for_zmp(step, ctx, ctx.remaining_ticks, aim)
        if not (math.isfinite(float(target[0])) and math.isfinite(float(target[1]))):
            return zmp, com_acc, region, outside  # e^(zeta dt N) overflows as the COM drops onto the sole: no aim
        if p.shorten_steps and self.phase is Phase.SINGLE_SUPPORT:  # before lift-off the DS keeps the swing time
            target = self._shorten_step(k, ctx, step, aim, target, yaw_pivot, p_swing)
        old = np.asarray(step.p_world, dtype=float)[:2]
        if math.isfinite(p.modify_landing_rate):
            move = target - old
            limit, dist = p.modify_landing_rate * p.dt, float(np.linalg.norm(move))
            self._landing_rate_limited = dist > limit
            if dist > limit:
                target = old + move * (limit / dist)
        target = landing.reachable_landing(target, ctx.p_pivot, step.side, p.sole, p.max_step_length,
                                           yaw_pivot=yaw_pivot)
        if self.ground is not None and hasattr(self.ground, "tread_bounds"):
            target[0] = landing.on_tread(target[0], float(step.p_world[0]), self.ground, p.sole,
                                         p.modify_landing_tread_margin)
        if float(np.linalg.norm(target - old)) < 1e-4:
            return zmp, com_acc, region, outside
        z = float(self.ground.height_at(target[0])) if self.ground is not None else float(step.p_world[2])
        new = Footstep(step.side, np.array([target[0], target[1], z]), step.yaw)
        self.steps[self.step_index] = new
        if p.shift_plan_with_landing:
            self._shift_plan(step.yaw, new.p_world[:2] - old)
        self.record_event(k, EventKind.LANDING_MODIFIED, foot=step.side.value, old=step.p_world.tolist(),
                          new=new.p_world.tolist())
        self._note_retimed(k)
        if self.tractor is not None:  # re-aim the swing at the new landing point
            self._retarget_swing = True
        ctx.p_landing = self._aim(new, ctx.zeta, ctx.p_pivot)
        zmp, com_acc = self.planner.desired(ctx)
        return zmp, com_acc, region, max(region.signed_distance(zmp), 0.0)

    def _shift_plan(self, yaw: float, delta: np.ndarray) -> None:
        """Move the steps after the current one by a landing's modification `delta` (x-y) [m]: its component
        across the heading yaw [rad] always; all of it on ground without edges (along the heading a tread's
        edges stay where they are). Heights are kept: the ground's height varies along x only."""
        c, s = math.cos(yaw), math.sin(yaw)
        if self._ground_has_edges:
            lateral = -s * float(delta[0]) + c * float(delta[1])
            shift = np.array([-s * lateral, c * lateral])
        else:
            shift = np.asarray(delta, dtype=float)
        for i in range(self.step_index + 1, len(self.steps)):
            step = self.steps[i]
            p_world = np.asarray(step.p_world, dtype=float).copy()
            p_world[:2] += shift
            self.steps[i] = Footstep(step.side, p_world, step.yaw)

    def _landing_for_zmp(self, step: Footstep, ctx, remaining_ticks: int, aim: np.ndarray) -> np.ndarray:
        """The landing point [m] (x-y) for which the law, with remaining_ticks left, asks for the ZMP aim [m]."""
        cp_aim = landing.landing_for_zmp(ctx.cp, ctx.zeta, remaining_ticks, self.params.dt, ctx.p_pivot, aim)
        return self._landing_for_cp_target(step, self._target_for_aim(cp_aim, ctx.zeta, ctx.p_pivot), ctx.zeta)

    def _shorten_step(self, k: int, ctx, step: Footstep, aim: np.ndarray, target: np.ndarray,
                      yaw_pivot: float, p_swing: np.ndarray) -> np.ndarray:
        """Step timing: if the landing `target` [m] that puts the law's ZMP on `aim` lies beyond the leg's reach
        (max_step_length from the pivot), land at the latest tick whose such landing is within it (bisection: the
        demand grows with the time left, as the capture point diverges), or after modify_landing_min_time if
        none is. Shortens the step (ctx and the walker's landing tick); returns the landing for the new time.
        A demand across the pivot foot is left to the clamp while the capture point is over the pivot sole: the law
        needs the time, to bring it back with the ZMP on the sole edge. Once it has left the sole no time does, and
        the step lands after modify_landing_min_time (`_beyond_one_step`). Either way no sooner than the swing
        foot, measured at p_swing [m], can get to its landing (`_swing_reach_ticks`)."""
        p = self.params

        def beyond_reach(point: np.ndarray) -> bool:
            distance = math.hypot(float(point[0] - ctx.p_pivot[0]), float(point[1] - ctx.p_pivot[1]))
            return not distance <= p.max_step_length + REACH_TOLERANCE  # NaN: beyond

        shortest, ticks = max(self._ticks(p.modify_landing_min_time), 1), ctx.remaining_ticks
        if ticks <= shortest:
            return target
        two_step = self._beyond_one_step(ctx, step, target, yaw_pivot)
        if not two_step and not beyond_reach(target):
            return target
        lo, hi = shortest, ticks  # the answer: the largest n in [lo, hi) within reach (lo if none is)
        if not two_step and not beyond_reach(self._landing_for_zmp(step, ctx, lo, aim)):
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if beyond_reach(self._landing_for_zmp(step, ctx, mid, aim)):
                    hi = mid
                else:
                    lo = mid
        new_ticks = self._swing_reach_ticks(ctx, step, aim, lo, ticks, yaw_pivot, p_swing)
        if new_ticks < ticks:  # held at its time by the swing's floor, the step is not news every tick
            self.record_event(k, EventKind.STEP_SHORTENED, old_remaining=ticks * p.dt,
                              new_remaining=new_ticks * p.dt, two_step=two_step)
        self._note_retimed(k)
        ctx.remaining_ticks = new_ticks
        self._landing_tick = k + new_ticks + self._lead_ticks
        return self._landing_for_zmp(step, ctx, new_ticks, aim)

    def _swing_reach_ticks(self, ctx, step: Footstep, aim: np.ndarray, n: int, ticks: int, yaw_pivot: float,
                           p_swing: np.ndarray) -> int:
        """The time [ticks] for a shortened step, at least n and at most ticks: the first count from n on at which
        the swing foot (at p_swing [m]) gets to the landing (within the leg's reach) at max_swing_speed, over its
        horizontal distance and its height above the landing. The landing moves with the time left, so the count
        is iterated (at most 8 times). Shortened to the reach alone, a swing slowed by the extensions before was
        put down 0.18-0.33 m short of its point (TALOS), where it catches nothing."""
        p = self.params
        if math.isinf(p.max_swing_speed):
            return n
        for _ in range(8):
            point = landing.reachable_landing(self._landing_for_zmp(step, ctx, n, aim), ctx.p_pivot, step.side,
                                              p.sole, p.max_step_length, yaw_pivot=yaw_pivot)
            distance = math.hypot(float(point[0] - p_swing[0]), float(point[1] - p_swing[1])) \
                + abs(float(p_swing[2] - step.p_world[2]))
            need = min(int(math.ceil(distance / (p.max_swing_speed * p.dt))), ticks)
            if not need > n:
                break
            n = need
        return n

    def _beyond_one_step(self, ctx, step: Footstep, target: np.ndarray, yaw_pivot: float) -> bool:
        """The capture point has left the pivot's sole across its outer edge (the side away from the swing foot's,
        within the sole's length), and the landing that would catch it (`target` [m]) is where the swing foot may
        not land, across the legs: with the ZMP on that edge no time brings the capture point back, so the step
        lands as soon as it may and the pivot foot steps out from the next double support (`saturated_lift_off`:
        without it that foot waits, and the step keeps its time). A capture point ahead of or behind the sole is
        the landing's to catch."""
        p = self.params
        if math.isinf(p.saturated_lift_off):
            return False
        forward, lateral = landing.pivot_frame(ctx.cp, ctx.p_pivot, yaw_pivot)
        if not -p.sole.heel_to_point <= forward <= p.sole.toe_from_point:
            return False
        # the real sole's edge, not the law's (zmp_margin inside it): between the two the COP still pulls it back
        outward = -step.side.lateral_sign * lateral - 0.5 * p.sole.width  # [m] beyond the outer edge
        return outward > 0.0 and landing.crosses_legs(target, ctx.p_pivot, step.side, p.sole, yaw_pivot=yaw_pivot)

    def _landing_for_cp_target(self, step: Footstep, cp_target: np.ndarray, zeta: float) -> np.ndarray:
        """The landing point [m] (x-y) whose `_cp_target` is cp_target: its inverse (identity without cp_offset).
        With M = R diag(1 / (e^(zeta T) - 1), 1 / (e^(zeta T) + 1)) R^T (R: the walk's heading), cp = x + M (n - x),
        n the next landing: x = (I - M)^-1 (cp - M n)."""
        following = self.step_index + 1
        if not self.params.cp_offset or following >= len(self.steps):
            return np.asarray(cp_target, dtype=float).copy()
        growth = math.exp(zeta * self.params.step_duration)
        rot = rotation_2d(mid_angle(step.yaw, self.steps[following].yaw))
        M = rot @ np.diag([1.0 / (growth - 1.0), 1.0 / (growth + 1.0)]) @ rot.T
        x_next = np.asarray(self.steps[following].p_world, dtype=float)[:2]
        return np.linalg.solve(np.eye(2) - M, np.asarray(cp_target, dtype=float) - M @ x_next)

    def _reaim_tractor(self, k: int) -> None:
        """Re-aim the swing at a moved landing point: a path from the takeoff point to the new landing, the
        tractor keeping its progress along it (a new path from the foot in mid-air climbs to the clearance again
        and restarts the tow: small modifications every tick then threw the foot off)."""
        state = self.tractor.state
        self._start_tractor(self._p_takeoff, k, self._yaw_takeoff, reaim=True)
        self.tractor.resume(state)

    def _swing_time_left(self, k: int) -> float:
        """[s] from tick k to the swing's landing tick (at least one tick)."""
        return max((self._landing_tick - k) * self.params.dt, self.params.dt)

    def _over_edges(self, p_from: np.ndarray, p_to: np.ndarray, heel: float, toe: float) -> bool:
        """Whether a swing from p_from to p_to [m] changes height or passes its sole (heel, toe [m]: its world-x
        extent behind and ahead of the foot point) over a terrain edge."""
        if abs(float(p_to[2]) - float(p_from[2])) > EDGE_HEIGHT_TOLERANCE:
            return True
        if not self._ground_has_edges:
            return False
        lo = min(float(p_from[0]), float(p_to[0])) - heel
        hi = max(float(p_from[0]), float(p_to[0])) + toe
        edges = self.ground.edges_x()
        return bool(np.any((edges > lo) & (edges < hi)))

    def _start_tractor(self, p_world_foot: np.ndarray, k: int, yaw_foot: float = 0.0, reaim: bool = False):
        """A tractor on a new path from the foot's current point and heading yaw_foot [rad] to the current step's
        landing point and heading (tick k). The ground under the sole is taken over the sole's world-x extent
        at every heading it passes through. Over terrain edges the path's top is raised until the predicted
        towed foot clears them (`clear_swing_path`); a re-aimed swing (reaim) keeps the height found at lift-off."""
        p = self.params
        yaw_end = yaw_foot + wrap_angle(self.current_step.yaw - yaw_foot)  # the short way round
        heel, toe = sole_x_envelope(p.sole, yaw_foot, yaw_end)
        p_end = np.asarray(self.current_step.p_world, dtype=float) - np.array([0.0, 0.0, p.touchdown_depth])
        over_edges = self._over_edges(p_world_foot, p_end, heel, toe)
        if not reaim:
            self._swing_over_edges = over_edges
        factor = p.swing_approach_factor
        if p.swing_approach_factor_over_edges is not None and over_edges:
            factor = p.swing_approach_factor_over_edges
        approach = {"approach_height": p.swing_approach_height, "approach_factor": factor}
        if reaim or self.ground is None or not p.swing_tow_clearance:
            path = swing_path(p_world_foot, p_end, self.ground, p.swing_clearance + self._swing_extra,
                              heel=heel, toe=toe, **approach)
        else:
            path, self._swing_extra = clear_swing_path(p_world_foot, p_end, self.ground, p.swing_clearance,
                                                       self._swing_time_left(k), heel, toe, p.tractor_mass,
                                                       p.tractor_alpha, **approach)
        self.tractor = VirtualTractor(path, p.tractor_mass, p.tractor_alpha, yaw_takeoff=float(yaw_foot),
                                      yaw_landing=float(yaw_end))
        self.tractor.start()
        self._retarget_swing = False
        return path

