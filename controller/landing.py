"""Landing-point modification for pushes the duration extension cannot absorb (the paper's conclusion: "in such
cases, the desired landing position should be modified").

The foot-guided law (ZOH form of eq. 9) is affine in the landing point, so the landing point that makes the
desired ZMP equal a chosen feasible ZMP (the support region's point closest to the law's demand) comes in
closed form. It is then limited to what the leg can reach.
"""

from __future__ import annotations

import math

import numpy as np

from controller.support import Side, SoleShape


def landing_for_zmp(cp, zeta: float, remaining_ticks: int, dt: float, p_pivot, zmp_target) -> np.ndarray:
    """The landing point [m] (x-y) for which `desired_zmp_zoh` returns `zmp_target`: its inverse in dxS.

    With a = exp(zeta dt), N ticks left, xi = cp - xP:  dxS - xP = a^N (xi - (xZ - xP) (a - a^(1-2N)) / (a + 1)).
    """
    a = math.exp(zeta * dt)
    a_minus_n = a ** (-remaining_ticks)
    xi = np.asarray(cp, dtype=float) - p_pivot
    u = np.asarray(zmp_target, dtype=float) - p_pivot
    return p_pivot + (xi - u * (a - a_minus_n * a_minus_n * a) / (a + 1.0)) / a_minus_n


def pivot_frame(p_landing, p_pivot, yaw_pivot: float) -> tuple[float, float]:
    """A landing point (x-y) [m] in the pivot foot's frame (forward, lateral) [m], heading yaw_pivot [rad]."""
    c, s = math.cos(yaw_pivot), math.sin(yaw_pivot)
    wx, wy = float(p_landing[0]) - float(p_pivot[0]), float(p_landing[1]) - float(p_pivot[1])
    return c * wx + s * wy, -s * wx + c * wy


def crosses_legs(p_landing, p_pivot, side: Side, sole: SoleShape, lateral_gap: float = 0.02,
                 yaw_pivot: float = 0.0) -> bool:
    """Whether the stepping foot's sole, landing at p_landing (x-y) [m], would come within `lateral_gap` [m] of the
    pivot sole's side or beyond it (`reachable_landing` moves such a landing back out)."""
    return side.lateral_sign * pivot_frame(p_landing, p_pivot, yaw_pivot)[1] < sole.width + lateral_gap


def reachable_landing(p_landing, p_pivot, side: Side, sole: SoleShape, max_step_length: float,
                      lateral_gap: float = 0.02, yaw_pivot: float = 0.0) -> np.ndarray:
    """Limit a landing point (x-y) [m] to a disc of `max_step_length` [m] about the pivot and to the stepping
    foot's own side, its sole at least `lateral_gap` [m] clear of the pivot sole (the legs must not cross).
    "Side" is lateral in the pivot foot's frame, heading yaw_pivot [rad]: walking the other way round (yaw pi)
    the left foot's side is world -y."""
    pivot = np.asarray(p_pivot, dtype=float)
    c, s = math.cos(yaw_pivot), math.sin(yaw_pivot)
    fx, fy = pivot_frame(p_landing, pivot, yaw_pivot)  # the demand in the pivot foot's frame
    min_offset = sole.width + lateral_gap
    dist = math.hypot(fx, fy)
    if side.lateral_sign * fy >= min_offset and dist <= max_step_length:
        return np.array(p_landing, dtype=float)[:2]  # within both limits: exactly where it was
    if side.lateral_sign * fy < min_offset:
        fy = side.lateral_sign * min_offset
    dist = math.hypot(fx, fy)
    if dist > max_step_length:
        fx, fy = fx * (max_step_length / dist), fy * (max_step_length / dist)
        if side.lateral_sign * fy < min_offset:  # the disc clamp must not undo the lateral clearance
            lateral = min(min_offset, max_step_length)
            fx, fy = math.copysign(math.sqrt(max_step_length ** 2 - lateral ** 2), fx), side.lateral_sign * lateral
    return np.array([pivot[0] + c * fx - s * fy, pivot[1] + s * fx + c * fy])


def on_tread(x_landing: float, x_planned: float, ground, sole: SoleShape, margin: float) -> float:
    """Keep a modified landing's x [m] on the tread of the planned landing x_planned [m]: its sole (heel and toe
    extents) at least `margin` [m] inside that tread's edges (`ground.tread_bounds`)."""
    lo, hi = ground.tread_bounds(x_planned)
    lo += sole.heel_to_point + margin
    hi -= sole.toe_from_point + margin
    if lo > hi:
        return x_planned
    return min(max(x_landing, min(lo, x_planned)), max(hi, x_planned))


def outward_impulse_limit(margin: float, zeta: float, mass: float, duration: float) -> float:
    """[N s] The largest impulse of a push lasting `duration` [s] toward the stance side, in single support,
    after which the capture point is still inside the stance sole's outer edge, from `margin` [m] inside it at the
    onset, the ZMP held on that edge all along (eqs. 1-2 with the push force F = I / duration on the mass [kg]).

    Beyond it no landing of the swing foot catches the capture point: that foot may not cross to the far side of
    the stance foot, so its landing adds support only inside that edge, and the capture point diverges outward
    until the stance foot itself steps out (a second step), unless the legs cross or angular momentum is used.
    With x = cp - edge, x' = zeta x + F / (mass zeta), so x(d) = (x0 + F / (mass zeta^2)) e^(zeta d) -
    F / (mass zeta^2); x(d) <= 0 from x0 = -margin gives  I <= mass zeta^2 d margin / (1 - e^(-zeta d))
    (mass zeta margin as d -> 0: the impulse's own jump of the capture point, I / (mass zeta))."""
    if margin <= 0.0:
        return 0.0
    return mass * zeta * zeta * duration * margin / -math.expm1(-zeta * duration)
