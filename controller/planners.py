"""ZMP planners behind one interface: the foot-guided law and Kajita's preview control.

The walker (controller.gait) hands a planner a `StepContext` every tick and gets back the desired ZMP and
COM acceleration (x-y). Only the foot-guided planner can lengthen a step (`extends`): preview control
follows a ZMP reference timed in advance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller import foot_guided
from controller.types import Footstep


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
                  tail_ticks: int) -> np.ndarray:
    """(K, 2) ZMP reference [m] per tick for preview control: the pivot foot during each step, reached by a
    linear ramp over the step's first `ramp_ticks` from the previous support point; before the plan and after
    it, the midpoint of the feet. start_feet: {Side: p_world (3,)}."""
    feet = {side: np.asarray(p, dtype=float)[:2].copy() for side, p in start_feet.items()}
    points = [0.5 * (feet[steps[0].side] + feet[steps[0].side.other]) if steps else
              0.5 * sum(feet.values())]
    for step in steps:
        points.append(feet[step.side.other].copy())
        feet[step.side] = np.asarray(step.p_world, dtype=float)[:2].copy()
    points.append(0.5 * sum(feet.values()))
    rows = []
    for i in range(1, len(points)):
        duration = step_ticks if i < len(points) - 1 else tail_ticks
        ramp = min(ramp_ticks, duration)
        w = np.minimum(np.arange(1, duration + 1) / ramp, 1.0)[:, None]
        rows.append(points[i - 1] + w * (points[i] - points[i - 1]))
    return np.concatenate(rows)


class PreviewPlanner:
    """Kajita et al. 2003 preview control tracking a ZMP reference timed from the plan (controller.preview).

    It needs the COM acceleration in the state: the plant's measured acceleration when it reports one, else
    the model's own from the previous tick."""

    name = "preview"
    extends = False

    def __init__(self, zeta: float, dt: float, reference_xy: np.ndarray, preview_time: float = 1.6):
        from controller.preview import PreviewControl  # the baseline is optional at import time

        self.control = PreviewControl(zeta, dt, preview_time)
        self.reference = reference_xy
        self._last_acc = np.zeros(2)

    def window(self, tick: int) -> np.ndarray:
        n = self.control.horizon + 1
        idx = np.minimum(np.arange(tick, tick + n), len(self.reference) - 1)
        return self.reference[idx]

    def desired(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        p, v = ctx.p_com, ctx.v_com
        a = ctx.a_com if ctx.a_com is not None else self._last_acc
        zmp, acc = self.control.step(p, v, a, self.window(ctx.tick))
        self._last_acc = acc
        return zmp, acc

    def may_lift_off(self, ctx: StepContext, pivot_sole) -> bool:
        """Preview control times the double support in its reference: lift off once the reference is on the
        pivot sole too (its ZMP gets there early, while the COM has not yet moved)."""
        return pivot_sole.contains(self.reference[min(ctx.tick, len(self.reference) - 1)])

    def zmp_for_time(self, ctx: StepContext, remaining_time: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError("preview control follows a timed ZMP reference; it does not extend steps")
