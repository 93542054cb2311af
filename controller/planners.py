"""ZMP planners behind one interface: the foot-guided law, Kajita's preview control and DCM tracking.

The walker (controller.gait) hands a planner a `StepContext` every tick and gets back the desired ZMP and
COM acceleration (x-y). Only the foot-guided planner can lengthen a step (`extends`): preview control
and DCM tracking follow a reference timed in advance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller import dcm, foot_guided
from controller.support import Side
from controller.types import Footstep


# DCM error convergence rate k_xi [1/s] (controller.dcm eq. D8), one value for every robot: 3 /s halves a DCM
# error in 0.23 s, well inside a step (0.8-1.2 s). The ZMP feedback gain 1 + k_xi / omega is then 1.5 (point
# mass, omega 5.7 /s) to 1.9 (TALOS, omega 3.4 /s); both numbers lie in the 1-3 range of the DCM gains
# lipm_walking_controller's stabilizer runs HRP-4 with.
DCM_GAIN = 3.0


@dataclass
class StepContext:
    tick: int
    dt: float  # [s]
    zeta: float  # [1/s]
    p_com: np.ndarray  # (2,) [m]
    v_com: np.ndarray  # (2,) [m/s]
    a_com: np.ndarray | None  # (2,) [m/s^2]
    p_pivot: np.ndarray  # (2,) [m]
    p_landing: np.ndarray  # (2,) [m]
    remaining_ticks: int  # N >= 1

    @property
    def cp(self) -> np.ndarray:
        return self.p_com + self.v_com / self.zeta


class FootGuidedPlanner:
    """The foot-guided law in its exact zero-order-hold form (controller.foot_guided, eq. 9)."""

    name = "foot_guided"
    extends = True

    def desired(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        zeta = ctx.zeta  # plain floats (this runs every tick): the arithmetic of ctx.cp and com_acceleration
        px, py = np.asarray(ctx.p_com, dtype=float).tolist()
        vx, vy = np.asarray(ctx.v_com, dtype=float).tolist()
        pivot_x, pivot_y = np.asarray(ctx.p_pivot, dtype=float).tolist()
        landing_x, landing_y = np.asarray(ctx.p_landing, dtype=float).tolist()
        zx, zy = foot_guided.desired_zmp_zoh_xy(px + vx / zeta, py + vy / zeta, zeta, ctx.remaining_ticks, ctx.dt,
                                                pivot_x, pivot_y, landing_x, landing_y)
        k = zeta * zeta
        return np.array([zx, zy]), np.array([k * (px - zx), k * (py - zy)])

    def may_lift_off(self, ctx: StepContext, pivot_sole) -> bool:
        """Lift-off needs only the desired ZMP inside the pivot sole (checked by the walker)."""
        return True

    def zmp_for_time(self, ctx: StepContext, remaining_time: float) -> np.ndarray:
        return foot_guided.zoh_zmp_for_time(ctx.cp, ctx.zeta, remaining_time, ctx.dt, ctx.p_pivot, ctx.p_landing)


def zmp_reference(start_feet: dict, steps: list[Footstep], step_ticks: int, ramp_ticks: int,
                  tail_ticks: int, first_step_extra_ticks: int = 0) -> np.ndarray:
    """(K, 2) ZMP reference [m] per tick for preview control: the pivot foot during each step, reached by a
    linear ramp over the step's first `ramp_ticks` from the previous support point; before the plan and after
    it, the midpoint of the feet. start_feet: {Side: p_world (3,)}. The first step and its ramp are
    `first_step_extra_ticks` longer, as the walker schedules it (WalkParams.first_step_extra)."""
    feet = {side: np.asarray(p, dtype=float)[:2].copy() for side, p in start_feet.items()}
    points = [0.5 * (feet[steps[0].side] + feet[steps[0].side.other]) if steps else
              0.5 * sum(feet.values())]
    for step in steps:
        points.append(feet[step.side.other].copy())
        feet[step.side] = np.asarray(step.p_world, dtype=float)[:2].copy()
    points.append(0.5 * sum(feet.values()))
    rows = []
    for i in range(1, len(points)):
        extra = first_step_extra_ticks if i == 1 else 0
        duration = step_ticks + extra if i < len(points) - 1 else tail_ticks
        ramp = min(ramp_ticks + extra, duration)
        w = np.minimum(np.arange(1, duration + 1) / ramp, 1.0)[:, None]
        rows.append(points[i - 1] + w * (points[i] - points[i - 1]))
    return np.concatenate(rows)


class StepClock:
    """Which step of a fixed plan the walker is in, and the tick it started, seen from the `StepContext` alone:
    a new step begins when the walker's landing tick (tick + remaining_ticks) jumps forward by more than half
    a step (a landing re-schedules the next one a full step ahead; the walker's other changes of the landing
    tick - a late touchdown, a delayed lift-off - move it by a tick at a time)."""

    def __init__(self, n_steps: int, step_ticks: int):
        self.n_steps = n_steps
        self.jump = max(step_ticks // 2, 1)
        self.index = -1
        self.start_tick = 0
        self._landing_tick = 0

    def follow(self, ctx: StepContext) -> bool:
        """Update from this tick's context; True on the first tick of a step (the first tick of the run too)."""
        landing_tick = ctx.tick + ctx.remaining_ticks
        new = self.index < 0 or landing_tick - self._landing_tick > self.jump
        if new:
            self.index = min(self.index + 1, self.n_steps - 1)
            self.start_tick = ctx.tick
        self._landing_tick = landing_tick
        return new


class PreviewPlanner:
    """Kajita et al. 2003 preview control tracking a ZMP reference timed from the plan (controller.preview).

    With `measured_state` (the point mass) the servo is closed on the measured COM: position, velocity and the
    plant's measured acceleration when it reports one, else the model's own from the previous tick. Without
    it (full-body robots) preview control is the pattern generator it is in Kajita 2003, tracked by DCM
    feedback (controller.dcm eq. D8, gain `k_xi`): the servo runs on its own model state, warm-started by
    running it over one preview horizon of the reference's first point before tick 0 (from rest there, its
    ZMP then stays within 2 mm of the reference instead of kicking metres off it in the first 20 ms: the
    reference moves from tick 0 on and the servo anticipates), and the measured DCM is fed back against the
    pattern's. Closed on a measured full-body COM the servo diverges: its ZMP gain on the COM velocity is ~13 s,
    and the whole body does not do within a tick what the model does."""

    name = "preview"
    extends = False

    def __init__(self, zeta: float, dt: float, reference_xy: np.ndarray, preview_time: float = 1.6,
                 measured_state: bool = True, k_xi: float | None = None):
        """k_xi [1/s]: the pattern-tracking DCM gain without `measured_state` (default DCM_GAIN)."""
        from controller.preview import PreviewControl  # the baseline is optional at import time

        self.control = PreviewControl(zeta, dt, preview_time)
        self.reference = reference_xy
        self.measured_state = measured_state
        self.k_xi = DCM_GAIN if k_xi is None else float(k_xi)
        self._last_acc = np.zeros(2)
        self._started = False

    def window(self, tick: int) -> np.ndarray:
        n = self.control.horizon + 1
        idx = np.minimum(np.arange(tick, tick + n), len(self.reference) - 1)
        return self.reference[idx]

    def _warm_start(self, p_com: np.ndarray) -> None:
        """Run the model from rest at p_com over one horizon before tick 0, the reference there held at its
        first point; what the COM differs from that point at tick 0 is left to the DCM feedback."""
        c = self.control
        c.reset(p_com, np.zeros(2), np.zeros(2), p_com)
        n = c.horizon
        for k in range(-n, 0):
            x = c.state
            c.step(x[0], x[1], x[2], self.reference[np.clip(np.arange(k, k + n + 1), 0, len(self.reference) - 1)])

    def desired(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        if self.measured_state:
            p, v = ctx.p_com, ctx.v_com
            a = ctx.a_com if ctx.a_com is not None else self._last_acc
            zmp, acc = self.control.step(p, v, a, self.window(ctx.tick))
            self._last_acc = acc
            return zmp, acc
        if not self._started:
            self._warm_start(np.asarray(ctx.p_com, dtype=float))
            self._started = True
        x = self.control.state
        xi_pattern = dcm.dcm(x[0], x[1], self.control.zeta)
        zmp_pattern, _ = self.control.step(x[0], x[1], x[2], self.window(ctx.tick))
        zmp = dcm.feedback_zmp(zmp_pattern, ctx.cp, xi_pattern, ctx.zeta, self.k_xi)
        return zmp, foot_guided.com_acceleration(ctx.p_com, zmp, ctx.zeta)

    def may_lift_off(self, ctx: StepContext, pivot_sole) -> bool:
        """Preview control times the double support in its reference: lift off once the reference is on the
        pivot sole too (its ZMP gets there early, while the COM has not yet moved)."""
        return pivot_sole.contains(self.reference[min(ctx.tick, len(self.reference) - 1)])

    def zmp_for_time(self, ctx: StepContext, remaining_time: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError("preview control follows a timed ZMP reference; it does not extend steps")



@dataclass(frozen=True)
class DcmStep:
    """One step of the DCM reference, in step-local time t [s] from its actual start (controller.dcm).

    ZMP reference: from `p_from` to `p_pivot` over the double support `t_ds` (linear, eq. D5; step 0 from
    standing: the cubic DCM transfer, eq. D6), then on `p_pivot` until `t_end` (eq. D4); t_ds = 0: on the
    pivot from the start. `xi_ds_end` [m] is the
    DCM at t_ds, `xi_eos` [m] at t_end."""

    p_from: np.ndarray  # (2,) [m]
    p_pivot: np.ndarray  # (2,) [m]
    t_ds: float  # [s]
    t_end: float  # [s]
    xi_ds_end: np.ndarray  # (2,) [m]
    xi_eos: np.ndarray  # (2,) [m]


def dcm_plan(start_feet: dict, steps: list[Footstep], omega: float, step_duration: float,
             transfer_duration: float, ds_duration: float = 0.0,
             first_step_extra: float = 0.0) -> tuple[list[DcmStep], np.ndarray]:
    """The DCM reference of a fixed footstep plan, planned backward from rest (eqs. D3-D5).

    ZMP reference points as preview control's (`zmp_reference`): each step's pivot foot; before the plan and
    after it, the midpoint of the feet (the rest point). Step 0 lasts step_duration + first_step_extra [s] (the
    walker's first-step schedule) and begins with the standing transfer, transfer_duration + first_step_extra
    [s] long. Later steps, and the stop after the last landing, move the ZMP reference linearly over
    ds_duration [s]; 0 (the default) is the plain eq. D3-D4 scheme: the reference ZMP jumps to the new pivot at
    each landing and xi_eos of the last step is the rest point. Returns (steps, rest point (2,) [m])."""
    if not 0.0 <= ds_duration < step_duration or not 0.0 < transfer_duration < step_duration:
        raise ValueError(f"need 0 <= ds_duration < step_duration and 0 < transfer_duration < step_duration, got "
                         f"{ds_duration!r}, {transfer_duration!r}, {step_duration!r}")
    feet = {side: np.asarray(p, dtype=float)[:2].copy() for side, p in start_feet.items()}
    previous = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT])
    geometry = []  # (p_from, p_pivot, t_ds, t_end)
    for i, step in enumerate(steps):
        pivot = feet[step.side.other].copy()
        t_ds = transfer_duration + first_step_extra if i == 0 else ds_duration
        geometry.append((previous, pivot, t_ds, step_duration + (first_step_extra if i == 0 else 0.0)))
        feet[step.side] = np.asarray(step.p_world, dtype=float)[:2].copy()
        previous = pivot
    rest = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT])
    xi_next = dcm.ramp_start_dcm(previous, rest, ds_duration, rest, omega)  # at rest on `rest` afterwards
    out = []
    for p_from, pivot, t_ds, t_end in reversed(geometry):
        xi_ds_end = dcm.step_dcm(pivot, xi_next, omega, t_ds, t_end)
        out.append(DcmStep(p_from, pivot, t_ds, t_end, xi_ds_end, xi_next))
        xi_next = dcm.ramp_start_dcm(p_from, pivot, t_ds, xi_ds_end, omega)
    return out[::-1], rest


class DcmPlanner:
    """DCM tracking (controller.dcm, eq. D8) of a reference planned backward from rest over fixed footsteps.

    Standing start: step 0's double support is a cubic DCM transfer (eq. D6) from the DCM measured at the
    first tick (at rest) to the backward-planned DCM where single support begins. Later steps have the ZMP
    reference on the pivot from the landing on (eqs. D3-D4; a linear double-support transfer, eq. D5, is
    available through ds_duration). The reference is indexed by the walker's
    tick and anchored at each step's actual start (`StepClock`). At that anchor the step's reference is
    shifted by the measured pivot's offset from its planned point (a few mm of landing error on the full
    body), so the ZMP reference sits on the real foot; no footstep or step time ever moves. Lift-off follows
    the reference (its ZMP on the pivot sole), like PreviewPlanner. The command is not clipped."""

    name = "dcm"
    extends = False

    def __init__(self, omega: float, dt: float, start_feet: dict, steps: list[Footstep], step_duration: float,
                 transfer_duration: float, ds_duration: float = 0.0, first_step_extra: float = 0.0,
                 k_xi: float = DCM_GAIN):
        """omega [1/s] of the reference; dt [s]; start_feet {Side: (3,) [m]}; step_duration, first_step_extra
        [s] as the walker schedules steps; transfer_duration, ds_duration [s] as in `dcm_plan`; k_xi [1/s]."""
        for name, value in (("omega", omega), ("dt", dt), ("step_duration", step_duration), ("k_xi", k_xi)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not steps:
            raise ValueError("DCM tracking needs a footstep plan")
        self.omega, self.dt, self.k_xi = float(omega), float(dt), float(k_xi)
        self.plan, self.rest = dcm_plan(start_feet, steps, self.omega, step_duration, transfer_duration, ds_duration,
                                        first_step_extra)
        self.clock = StepClock(len(self.plan), int(round(step_duration / dt)))
        self._offset = np.zeros(2)  # measured pivot - planned pivot at the step's start [m]
        self._xi_start = np.zeros(2)  # DCM measured at the first tick [m]
        self._cache_tick = -1
        self._ref = (np.zeros(2), np.zeros(2))

    def _follow(self, ctx: StepContext) -> None:
        if self.clock.follow(ctx):
            if self.clock.index == 0:
                self._xi_start = np.array(ctx.cp, dtype=float)
            self._offset = np.asarray(ctx.p_pivot, dtype=float) - self.plan[self.clock.index].p_pivot

    @property
    def step_index(self) -> int:
        return self.clock.index

    def reference(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        """(xi_ref (2,), p_ref (2,)) [m] at the context's tick."""
        if ctx.tick == self._cache_tick:
            return self._ref
        self._follow(ctx)
        s = self.plan[self.step_index]
        t = (ctx.tick - self.clock.start_tick) * self.dt
        w = self.omega
        if t >= s.t_ds:
            xi, p = dcm.step_dcm(s.p_pivot, s.xi_eos, w, t, s.t_end), s.p_pivot
        elif self.step_index == 0:
            xi_ss = s.xi_ds_end + self._offset
            xi, dxi = dcm.hermite_dcm(self._xi_start, np.zeros(2), xi_ss, w * (xi_ss - s.p_pivot - self._offset),
                                      s.t_ds, t)
            self._ref = (xi, dcm.zmp_of_dcm(xi, dxi, w))
            self._cache_tick = ctx.tick
            return self._ref
        else:
            xi, p = dcm.ramp_dcm(s.p_from, s.p_pivot, s.t_ds, s.xi_ds_end, w, t)
        self._ref = (xi + self._offset, p + self._offset)
        self._cache_tick = ctx.tick
        return self._ref

    def desired(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        xi_ref, p_ref = self.reference(ctx)
        zmp = dcm.feedback_zmp(p_ref, ctx.cp, xi_ref, ctx.zeta, self.k_xi)
        return zmp, foot_guided.com_acceleration(ctx.p_com, zmp, ctx.zeta)

    def may_lift_off(self, ctx: StepContext, pivot_sole) -> bool:
        """Lift off once the reference ZMP is on the pivot sole (the reference times the double support)."""
        return pivot_sole.contains(self.reference(ctx)[1])

    def zmp_for_time(self, ctx: StepContext, remaining_time: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError("DCM tracking follows a timed reference; it does not extend steps")
