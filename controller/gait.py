"""The walker: step phases around a ZMP planner and the virtual tractor (paper secs. II-A, II-C, III).

A step starts with both feet down. The planner's desired ZMP travels into the pivot sole; only once it is
inside may the stepping foot lift off (t + T_L), and from then on the tractor tows it to the landing point.
The step lands at T (its end is counted in ticks; a duration extension moves it later). After the last step
the walker brings the capture point to the middle of the final support region and the robot to rest.

Plant-agnostic: it reads an `Estimate` and returns a `Command` each tick; it never integrates the plant.
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller import foot_guided, landing
from controller.planners import FootGuidedPlanner, StepContext
from controller.support import Side, SupportRegion
from controller.tractor import VirtualTractor, clear_swing_path, swing_path
from controller.types import Command, Estimate, Event, Footstep, Landing, WalkParams

TOUCHDOWN_MIN_PROGRESS = 0.5  # tractor path fraction before which a swing-foot contact is not a touchdown
TOUCHDOWN_GRACE = 0.2  # [s] a swing foot still in the air this long after T is put down where it is
MODIFIED_ZMP_MARGIN = 0.003  # [m] a modified landing aims the ZMP this far inside the support edge
STEP_UP_MIN = 0.005  # [m] a landing this much higher than the takeoff is a step up (`tow_clearance_up`)

DOUBLE = "double_support"
SINGLE = "single_support"
SETTLE = "settle"


class Walker:
    """Runs a footstep plan. `tick(k, estimate)` once per control tick k (t = k dt from the plan start)."""

    def __init__(self, steps: list[Footstep], params: WalkParams, planner=None, ground=None,
                 gravity: float = foot_guided.GRAVITY, allocator=None):
        """steps: the footstep plan; or none and an `allocator` (controller.footsteps) that decides each next
        landing online, from where the feet are when the step starts."""
        self.steps = list(steps)
        self.allocator = allocator
        self.params = params
        self.planner = planner if planner is not None else FootGuidedPlanner()
        self.ground = ground
        self.gravity = gravity
        self.events: list[Event] = []
        self.landings: list[Landing] = []
        self.step_index = 0
        self.phase = DOUBLE if (self.steps or allocator is not None) else SETTLE
        self._step_start_tick = 0
        self._landing_tick = self._ticks(params.step_duration + params.first_step_extra)
        self.tractor: VirtualTractor | None = None
        self._extension_failed_reported = False
        self.max_zmp_outside_support = 0.0  # [m], of the desired ZMP before any clipping
        self.rest_goal: np.ndarray | None = None
        self._retarget_swing = False
        self.extension_count = 0  # duration extensions over the run
        self._step_extension_ticks = 0  # ticks added to the current step by extensions
        self.tick_ns = {"law": 0, "swing": 0}  # wall time of the last tick's law and swing stages [ns]
        self._lead_ticks = self._ticks(params.touchdown_lead)  # the law's horizon ends this early

    # ---- helpers ----------------------------------------------------------------------------------
    def _ticks(self, duration: float) -> int:
        return int(round(duration / self.params.dt))

    def record_event(self, tick: int, kind: str, text: str, **data) -> None:
        """Add a step event (also for what a plant observes: edge contacts, a fall) to the run's events."""
        self.events.append(Event(tick, kind, text, data))

    @property
    def done(self) -> bool:
        return self.step_index >= len(self.steps)

    @property
    def current_step(self) -> Footstep | None:
        return None if self.done else self.steps[self.step_index]

    def support_region(self, est: Estimate, single_side: Side | None) -> SupportRegion:
        sole = self.params.sole
        if single_side is not None:
            return SupportRegion.of_soles(sole, [est.p_world_foot[single_side]])
        return SupportRegion.of_soles(sole, [est.p_world_foot[Side.LEFT], est.p_world_foot[Side.RIGHT]])

    def _zeta(self, p_com: np.ndarray, ground_height: float) -> float:
        """zeta recomputed from the current COM height over the pivot sole (eq. 3)."""
        return foot_guided.zeta_from_height(p_com[2] - ground_height, self.gravity)

    # ---- the tick ---------------------------------------------------------------------------------
    def _allocate(self, k: int, est: Estimate) -> None:
        """Online allocation: decide the next landing from the measured feet (nothing left: the walk is done)."""
        if self.allocator is None or self.step_index < len(self.steps):
            return
        last = self.steps[-1].side if self.steps else None
        step = self.allocator.next_step(est.p_world_foot, last)
        if step is None:
            self.phase = SETTLE
            return
        self.steps.append(step)
        self.record_event(k, "footstep", f"next foothold: {step.side.value} at "
                    f"({step.p_world[0]:.3f}, {step.p_world[1]:.3f}, {step.p_world[2]:.3f}) m",
                    foot=step.side.value, at=step.p_world.tolist())

    def tick(self, k: int, est: Estimate) -> Command:
        if k == 0:
            self._allocate(k, est)
        if not self.done and self._landed(k, est):
            self._land(k, est)
        if self.done:
            return self._settle(k, est)
        return self._step(k, est)

    def _landed(self, k: int, est: Estimate) -> bool:
        if self.phase != SINGLE:
            return False
        if self.params.landing_by_contact:
            swing = self.current_step.side
            lifted_for = k - self._lift_tick
            # A contact early in the swing (a toe scraping the tread it leaves) is not a touchdown.
            late_in_swing = self.tractor is not None and self.tractor.state.s >= TOUCHDOWN_MIN_PROGRESS
            touched = (est.foot_contact[swing] and late_in_swing
                       and lifted_for >= self._ticks(0.5 * self.params.min_swing_duration))
            return touched or k >= self._landing_tick + self._ticks(TOUCHDOWN_GRACE)
        return k >= self._landing_tick

    def _land(self, k: int, est: Estimate) -> None:
        step = self.current_step
        p_com, v_com = est.p_world_com, est.v_world_com
        pivot_z = est.p_world_foot[step.side.other][2]
        cp = p_com[:2] + v_com[:2] / self._zeta(p_com, pivot_z)
        landing = Landing(step.side, k, (k - self._step_start_tick) * self.params.dt,
                          np.asarray(step.p_world, dtype=float), est.p_world_foot[step.side].copy(), cp)
        self.landings.append(landing)
        extended = self._step_extension_ticks * self.params.dt
        # The law aims at its own target (cp_offset: ahead of the landing point), at the scheduled landing tick.
        cp_target = self._cp_target(step, self._zeta(p_com, pivot_z))
        self.record_event(k, "landing", f"{step.side.value} foot landed: error {landing.error * 1e3:.2f} mm, "
                    f"capture-point error {landing.cp_error * 1e3:.2f} mm"
                    + (f", step extended by {extended * 1e3:.0f} ms in all" if extended > 0 else ""),
                    foot=step.side.value, error=landing.error, cp_error=landing.cp_error, extended=extended,
                    cp_target=cp_target.tolist(), cp_target_error=float(np.linalg.norm(cp - cp_target)),
                    scheduled_tick=self._landing_tick - self._lead_ticks)
        self._step_extension_ticks = 0
        self.step_index += 1
        self.tractor = None
        self._extension_failed_reported = False
        self._step_start_tick = k
        self._landing_tick = k + self._ticks(self.params.step_duration)
        self._allocate(k, est)
        self.phase = DOUBLE if not self.done else SETTLE

    def _step(self, k: int, est: Estimate) -> Command:
        p = self.params
        step = self.current_step
        swing, pivot = step.side, step.side.other
        p_pivot = est.p_world_foot[pivot]
        zeta = self._zeta(est.p_world_com, p_pivot[2])
        remaining = max(self._landing_tick - k - self._lead_ticks, 1)
        ctx = StepContext(k, p.dt, zeta, est.p_world_com[:2], est.v_world_com[:2],
                          None if est.a_world_com is None else est.a_world_com[:2],
                          p_pivot[:2], self._cp_target(step, zeta), remaining)
        pivot_sole = self.support_region(est, pivot)
        region = pivot_sole if self.phase == SINGLE else self.support_region(est, None)
        t_law = time.perf_counter_ns()
        zmp, com_acc = self.planner.desired(ctx)

        outside = region.signed_distance(zmp)
        if outside > 0.0 and self.planner.extends:
            zmp, com_acc, region, outside = self._extend(k, ctx, zmp, com_acc, region, outside)
        self.max_zmp_outside_support = max(self.max_zmp_outside_support, outside)

        if self.phase == DOUBLE and pivot_sole.contains(zmp) and self.planner.may_lift_off(ctx, pivot_sole):
            self._lift_off(k, est, swing)
            region = pivot_sole
        elif self.phase == DOUBLE and self._landing_tick - k <= self._ticks(p.min_swing_duration):
            # The ZMP has not reached the pivot sole in time: keep a minimum swing by delaying the landing.
            self._landing_tick = k + self._ticks(p.min_swing_duration) + 1

        command = Command(np.array([zmp[0], zmp[1], p_pivot[2]]), np.array([com_acc[0], com_acc[1], 0.0]),
                          zeta, self.phase, region, swing_side=swing,
                          landing_target=np.asarray(step.p_world, dtype=float),
                          remaining_time=(self._landing_tick - k) * p.dt)
        t_swing = time.perf_counter_ns()
        self.tick_ns["law"] = t_swing - t_law
        if self.phase == SINGLE and self._retarget_swing:
            self._reaim_tractor(k)
        if self.phase == SINGLE:
            p_ref, v_ref, a_ref = self.tractor.step((self._landing_tick - k) * p.dt, p.dt,
                                                    est.p_world_foot[swing], est.v_world_foot[swing])
            command.swing_p_ref, command.swing_v_ref, command.swing_a_ref = p_ref, v_ref, a_ref
            command.tractor_point = self.tractor.position.copy()
        else:
            command.swing_p_ref = est.p_world_foot[swing].copy()
            command.swing_v_ref = np.zeros(3)
            command.swing_a_ref = np.zeros(3)
        self.tick_ns["swing"] = time.perf_counter_ns() - t_swing
        return command

    def _cp_target(self, step: Footstep, zeta: float) -> np.ndarray:
        """The law's capture-point target dxS [m]: the landing point, or with `cp_offset` the capture point a
        periodic LIPM gait (ZMP on the pivot) starts the next step with: ahead of the landing point by
        L / (e^(zeta T) - 1) and toward the next landing by W / (e^(zeta T) + 1), (L, W) the next step's x, y
        from this landing point (walks along x). Without the offset a narrow-soled robot begins every step
        with the ZMP demand near the outer sole edge."""
        target = np.asarray(step.p_world, dtype=float)[:2]
        following = self.step_index + 1
        if not self.params.cp_offset or following >= len(self.steps):
            return target
        rel = np.asarray(self.steps[following].p_world, dtype=float)[:2] - target
        growth = math.exp(zeta * self.params.step_duration)
        return target + np.array([rel[0] / (growth - 1.0), rel[1] / (growth + 1.0)])

    def _extend(self, k, ctx, zmp, com_acc, region, outside):
        """Sec. II-C: lengthen the remaining time until the desired ZMP lies inside the region."""
        p = self.params
        T = ctx.remaining_ticks * p.dt
        max_ext = p.max_extension - (self._landing_tick - self._step_start_tick) * p.dt + p.step_duration
        T_new = None
        if max_ext > 0.0:
            T_new = foot_guided.extended_duration(lambda t: self.planner.zmp_for_time(ctx, t), region, T,
                                                  max_extension=max_ext)
        if T_new is None:
            if not self._extension_failed_reported:
                self.record_event(k, "extension_failed",
                            f"no step duration puts the desired ZMP inside the support ({outside * 1e3:.1f} mm out)",
                            outside=outside)
                self._extension_failed_reported = True
            if self.planner.extends and self._may_modify(ctx, outside):
                return self._modify_landing(k, ctx, zmp, com_acc, region, outside)
            return zmp, com_acc, region, outside
        ticks = max(int(math.ceil(T_new / p.dt - 1e-9)), ctx.remaining_ticks)
        self._landing_tick = k + ticks + self._lead_ticks
        ctx.remaining_ticks = ticks
        zmp, com_acc = self.planner.desired(ctx)
        self.extension_count += 1
        if self._step_extension_ticks == 0:  # the first of this step: later ones are summed at the landing
            self.record_event(k, "extension", f"step extended by {(ticks * p.dt - T) * 1e3:.0f} ms "
                        f"(ZMP was {outside * 1e3:.1f} mm outside)", old_remaining=T, new_remaining=ticks * p.dt)
        self._step_extension_ticks += ticks - int(round(T / p.dt))
        return zmp, com_acc, region, max(region.signed_distance(zmp), 0.0)

    def _may_modify(self, ctx, outside: float) -> bool:
        """Landing-point modification is on, the ZMP is out by more than the dead band, and time is left."""
        p = self.params
        return (p.modify_landing and outside > p.modify_landing_deadband
                and ctx.remaining_ticks * p.dt >= p.modify_landing_min_time)

    def _modify_landing(self, k, ctx, zmp, com_acc, region, outside):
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
        cp_target = landing.landing_for_zmp(ctx.cp, ctx.zeta, ctx.remaining_ticks, p.dt, ctx.p_pivot, aim)
        target = self._landing_for_cp_target(cp_target, ctx.zeta)
        old = np.asarray(step.p_world, dtype=float)[:2]
        if math.isfinite(p.modify_landing_rate):
            move = target - old
            limit, dist = p.modify_landing_rate * p.dt, float(np.linalg.norm(move))
            if dist > limit:
                target = old + move * (limit / dist)
        target = landing.reachable_landing(target, ctx.p_pivot, step.side, p.sole, p.max_step_length)
        if self.ground is not None and hasattr(self.ground, "tread_bounds"):
            target[0] = landing.on_tread(target[0], float(step.p_world[0]), self.ground, p.sole,
                                         p.modify_landing_tread_margin)
        if float(np.linalg.norm(target - old)) < 1e-4:
            return zmp, com_acc, region, outside
        z = float(self.ground.height_at(target[0])) if self.ground is not None else float(step.p_world[2])
        new = Footstep(step.side, np.array([target[0], target[1], z]))
        self.steps[self.step_index] = new
        self.record_event(k, "landing_modified", f"{step.side.value} landing moved from ({step.p_world[0]:.3f}, "
                    f"{step.p_world[1]:.3f}) to ({target[0]:.3f}, {target[1]:.3f}) m", old=step.p_world.tolist(),
                    new=new.p_world.tolist())
        self._extension_failed_reported = False  # a later failure in this step is news again
        if self.tractor is not None:  # re-aim the swing at the new landing point from where the foot is
            self._retarget_swing = True
        ctx.p_landing = self._cp_target(new, ctx.zeta)
        zmp, com_acc = self.planner.desired(ctx)
        return zmp, com_acc, region, max(region.signed_distance(zmp), 0.0)

    def _landing_for_cp_target(self, cp_target: np.ndarray, zeta: float) -> np.ndarray:
        """The landing point [m] (x-y) whose `_cp_target` is cp_target: its inverse (identity without cp_offset).
        Per axis cp = x + (x_next - x) / d, d = e^(zeta T) - 1 (x) or + 1 (y)."""
        following = self.step_index + 1
        if not self.params.cp_offset or following >= len(self.steps):
            return np.asarray(cp_target, dtype=float).copy()
        growth = math.exp(zeta * self.params.step_duration)
        d = np.array([growth - 1.0, growth + 1.0])
        x_next = np.asarray(self.steps[following].p_world, dtype=float)[:2]
        return (np.asarray(cp_target, dtype=float) - x_next / d) / (1.0 - 1.0 / d)

    def _lift_off(self, k: int, est: Estimate, swing: Side) -> None:
        p = self.params
        step = self.current_step
        self._p_takeoff = np.asarray(est.p_world_foot[swing], dtype=float).copy()
        path = self._start_tractor(self._p_takeoff, k)
        self.phase = SINGLE
        self._lift_tick = k
        self.record_event(k, "lift_off", f"{swing.value} foot lifted off", foot=swing.value, path=path.sample(48))

    def _reaim_tractor(self, k: int) -> None:
        """Re-aim the swing at a moved landing point: a path from the takeoff point to the new landing, the
        tractor keeping its progress along it (a new path from the foot in mid-air climbs to the clearance again
        and restarts the tow: small modifications every tick then threw the foot off)."""
        state = self.tractor.state
        self._start_tractor(self._p_takeoff, k)
        self.tractor.state = state
        self.tractor.position, self.tractor._tangent = self.tractor.path.evaluate(state.s)

    def _start_tractor(self, p_world_foot: np.ndarray, k: int):
        """A tractor on a new path from the foot's current point to the current step's landing point (tick k)."""
        p = self.params
        remaining = (self._landing_tick - k) * p.dt
        p_end = np.asarray(self.current_step.p_world, dtype=float) - np.array([0.0, 0.0, p.touchdown_depth])
        step_up = p_end[2] + p.touchdown_depth > p_world_foot[2] + STEP_UP_MIN
        if p.tow_clearance or (p.tow_clearance_up and step_up):
            path, raised = clear_swing_path(p_world_foot, p_end, self.ground, p.swing_clearance, remaining,
                                            heel=p.sole.heel_to_point, toe=p.sole.toe_from_point,
                                            mass=p.tractor_mass, alpha=p.tractor_alpha)
            if raised > 0.0:
                self.record_event(k, "swing_raised", f"swing path top raised by {raised * 1e3:.1f} mm "
                            f"(the towed foot would pass an edge lower than the clearance)", raised=raised)
        else:
            path = swing_path(p_world_foot, p_end, self.ground, p.swing_clearance,
                              heel=p.sole.heel_to_point, toe=p.sole.toe_from_point)
        self.tractor = VirtualTractor(path, p.tractor_mass, p.tractor_alpha)
        self.tractor.start()
        self._retarget_swing = False
        return path

    def _settle(self, k: int, est: Estimate) -> Command:
        """After the last step: drive the capture point to the middle of both soles and hold it (at rest)."""
        t_law = time.perf_counter_ns()
        region = self.support_region(est, None)
        ground_z = 0.5 * (est.p_world_foot[Side.LEFT][2] + est.p_world_foot[Side.RIGHT][2])
        if self.rest_goal is None:
            self.rest_goal = 0.5 * (est.p_world_foot[Side.LEFT][:2] + est.p_world_foot[Side.RIGHT][:2])
        zeta = self._zeta(est.p_world_com, ground_z)
        cp = est.p_world_com[:2] + est.v_world_com[:2] / zeta
        # xi' = zeta (xi - zmp) = -rate (xi - goal)  <=>  zmp = xi + rate / zeta (xi - goal)
        zmp = cp + self.params.settle_rate / zeta * (cp - self.rest_goal)
        zmp = region.closest_point(zmp)
        com_acc = foot_guided.com_acceleration(est.p_world_com[:2], zmp, zeta)
        self.tick_ns["law"], self.tick_ns["swing"] = time.perf_counter_ns() - t_law, 0
        return Command(np.array([zmp[0], zmp[1], ground_z]), np.array([com_acc[0], com_acc[1], 0.0]), zeta,
                       SETTLE, region)
