"""The foot-guided ZMP law (Sugihara & Yamamoto, IROS 2017, eqs. 8-11) and its duration extension (sec. II-C).

With T the time left to landing, the law is the ZMP minimising the integral of (xZ - xP)^2 over the step
subject to the capture point at landing equalling the landing point (eq. 8). Closed form (eq. 9, with the
sign the seed misprints corrected; see shared/design/equations.md):

    xZ = xP + 2 (xCP - exp(-zeta T) dxSP) / (1 - exp(-2 zeta T))

xCP = x + x'/zeta - xP (eq. 10), dxSP = dxS - xP (eq. 11). Everything here works on one axis (floats) or on
x-y arrays of matching shape. The law needs the COM position and velocity only, no acceleration.

Singularity at T -> 0: the gain 2 / (1 - exp(-2 zeta T)) grows like 1 / (zeta T). `desired_zmp` floors T at
`min_remaining_time` (default 1 ms, one control tick), so the command stays finite, continuous in T above the
floor, and equal to the last-tick dead-beat command below it. The loop itself uses `desired_zmp_zoh`, the
exact law for a ZMP held constant over each tick: it lands the capture point exactly (no disturbance) and is
finite for every remaining tick count >= 1.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.8  # [m/s^2] the paper's value
DEFAULT_MIN_REMAINING_TIME = 1e-3  # [s]


def zeta_from_height(com_height_over_zmp: float, gravity: float = GRAVITY) -> float:
    """zeta = sqrt(g / (z - zZ)) [1/s] (eq. 3) for the COM height over the ZMP plane [m]."""
    if not com_height_over_zmp > 0.0:
        raise ValueError(f"COM height over the ZMP plane must be > 0 m, got {com_height_over_zmp!r}")
    return math.sqrt(gravity / com_height_over_zmp)


def _check_finite(**values) -> None:
    for name, value in values.items():
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")


def desired_zmp(p_com, v_com, zeta, remaining_time, p_pivot, p_landing,
                min_remaining_time: float = DEFAULT_MIN_REMAINING_TIME):
    """Desired ZMP [m] of the foot-guided law (eq. 9, sign corrected).

    p_com [m], v_com [m/s]: COM position and velocity; zeta [1/s] (eq. 3); remaining_time [s] >= 0: T, time
    left to landing (floored at `min_remaining_time`); p_pivot [m]: nominal pivot-foot point xP; p_landing [m]:
    desired landing point dxS. Floats or arrays of matching shape (one axis, or x-y).
    """
    if not zeta > 0.0:
        raise ValueError(f"zeta must be > 0 1/s, got {zeta!r}")
    if not remaining_time >= 0.0:
        _check_finite(remaining_time=remaining_time)
        raise ValueError(f"remaining_time must be >= 0 s, got {remaining_time!r}")
    T = max(remaining_time, min_remaining_time)
    cp_rel = p_com + v_com / zeta - p_pivot  # eq. 10
    landing_rel = p_landing - p_pivot  # eq. 11
    decay = math.exp(-zeta * T)
    zmp = p_pivot + 2.0 * (cp_rel - decay * landing_rel) / (1.0 - decay * decay)  # eq. 9
    if not np.all(np.isfinite(zmp)):  # name the culprit only when something is wrong (keeps the law ~5 us)
        _check_finite(p_com=p_com, v_com=v_com, zeta=zeta, remaining_time=remaining_time,
                      p_pivot=p_pivot, p_landing=p_landing)
    return zmp


def com_acceleration(p_com, zmp, zeta):
    """COM acceleration [m/s^2] of the COM-ZMP model, x'' = zeta^2 (x - xZ) (eqs. 1-2)."""
    return zeta * zeta * (np.asarray(p_com, dtype=float) - zmp)


def desired_zmp_zoh(cp, zeta, remaining_ticks: int, dt: float, p_pivot, p_landing):
    """Desired ZMP [m] for the next tick when the ZMP is held constant over each tick of `dt` [s].

    The discrete twin of eq. 9: minimise sum_k (xZ_k - xP)^2 dt over the `remaining_ticks` (N >= 1) ticks
    left, subject to the capture point after N ticks equalling p_landing. With a = exp(zeta dt) and
    xi = cp - xP the capture point relative to the pivot, xi_{k+1} = a xi_k - (a - 1) u_k (u = xZ - xP); the
    minimum-norm u_k is proportional to a^(N-1-k), giving

        xZ = xP + a^(N-1) (a + 1) (a^N xi - dxSP) / (a^(2N) - 1).

    Its limit as dt -> 0 at fixed N dt = T is eq. 9. cp [m]: capture point x + x'/zeta.
    """
    if remaining_ticks < 1:
        raise ValueError(f"remaining_ticks must be >= 1, got {remaining_ticks!r}")
    a = math.exp(zeta * dt)
    # Divide through by a^(2N-1) to stay finite for long horizons: a^(N-1)/(a^(2N)-1) = a^(-N) / (a - a^(1-2N)).
    a_minus_n = a ** (-remaining_ticks)
    xi = cp - p_pivot
    landing_rel = p_landing - p_pivot
    return p_pivot + (a + 1.0) * (xi - a_minus_n * landing_rel) / (a - a_minus_n * a_minus_n * a)


def desired_zmp_zoh_xy(cp_x: float, cp_y: float, zeta: float, remaining_ticks: int, dt: float,
                       pivot_x: float, pivot_y: float, landing_x: float, landing_y: float) -> tuple[float, float]:
    """`desired_zmp_zoh` on x-y plain floats (the walker's every tick): the same arithmetic in the same order,
    so bit for bit the same result, without numpy's per-call cost on 2-vectors."""
    if remaining_ticks < 1:
        raise ValueError(f"remaining_ticks must be >= 1, got {remaining_ticks!r}")
    a = math.exp(zeta * dt)
    a_minus_n = a ** (-remaining_ticks)
    den = a - a_minus_n * a_minus_n * a
    return (pivot_x + (a + 1.0) * ((cp_x - pivot_x) - a_minus_n * (landing_x - pivot_x)) / den,
            pivot_y + (a + 1.0) * ((cp_y - pivot_y) - a_minus_n * (landing_y - pivot_y)) / den)


def zoh_zmp_for_time(cp, zeta, remaining_time: float, dt: float, p_pivot, p_landing):
    """`desired_zmp_zoh` for a remaining time [s] that need not be a whole number of ticks (used when
    searching extensions: the horizon is continuous there, N = T/dt). remaining_time may be an array (n,):
    the result is then (n, 2), one row per time."""
    a = math.exp(zeta * dt)
    a_minus_n = np.exp(-zeta * np.asarray(remaining_time, dtype=float))
    if a_minus_n.ndim:  # many horizons at once: one row per remaining time
        a_minus_n = a_minus_n.reshape(-1, 1)
    return p_pivot + (a + 1.0) * (cp - p_pivot - a_minus_n * (p_landing - p_pivot)) / (a - a_minus_n ** 2 * a)


def extended_duration(zmp_of_time, region, remaining_time: float, max_extension: float = 2.0,
                      scan_step: float = 0.01, tolerance: float = 1e-4, margin: float = 0.0):
    """Smallest T' >= remaining_time [s] whose desired ZMP lies inside `region` (sec. II-C's duration extension).

    zmp_of_time(T) -> desired ZMP (x-y) for a remaining time T [s]; region: a `SupportRegion`. Scans T in
    steps of `scan_step` [s] up to remaining_time + max_extension [s], then bisects the first crossing to
    `tolerance` [s]. Returns None when no T in that range puts the ZMP inside (the caller records it).
    """
    if region.contains(zmp_of_time(remaining_time), margin):
        return remaining_time
    n = int(math.ceil(max_extension / scan_step))
    times = remaining_time + scan_step * np.arange(1, n + 1)
    try:  # one vectorised scan when zmp_of_time takes an array of times
        inside = region.contains_many(np.atleast_2d(zmp_of_time(times)), margin)
    except (TypeError, ValueError):
        inside = np.array([region.contains(zmp_of_time(T), margin) for T in times])
    hits = np.flatnonzero(inside)
    if len(hits) == 0:
        return None
    i = int(hits[0])
    lo, hi = (times[i - 1] if i > 0 else remaining_time), float(times[i])
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        if region.contains(zmp_of_time(mid), margin):
            hi = mid
        else:
            lo = mid
    return hi
