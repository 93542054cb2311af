"""The virtual tractor that tows the swing foot (paper sec. III, eqs. 28-32).

A virtual point of mass m_VT runs along a spatial path p_r(s), s in [0, 1]: a NURBS curve in the vertical
plane through takeoff and landing (eq. 28). It is driven by the minimum-effort input that delivers it to s = 1
with s' = 0 at landing (eqs. 30-31) and pulled back by the reaction of the traction it exerts on the foot
(eq. 29). The traction (eq. 32) is the minimum-effort acceleration that has the foot catch up with the
tractor in alpha T. Nothing is a timed trajectory: a foot knocked off the path is towed back smoothly.

Units and two choices the paper leaves open: s is the arc-length fraction along the path (|dp_r/ds| = L, the
path length [m]), so that coincident control points (a cusp of the NURBS parameter) cannot stall the
tractor; the traction f_VT [m/s^2] is an acceleration of the foot and its reaction on the tractor is the force
m_foot f_VT projected on the unit tangent, so that eq. 29 reads, dimensionally consistent,

    s'' = uA - (m_foot / m_VT) f_VT . t / |dp_r/ds|,   t = dp_r/ds / |dp_r/ds|.

Optionally the final approach (the last few cm above the landing) counts a factor k times its length in s
(`ArcLengthPath`): the tractor, whose s law ends at rest at T, crosses it k times slower, and the towed foot,
which otherwise catches the tractor up in the last ~10 ms and lands at ~0.4 m/s, touches down gently;
|dp_r/ds| is then L_s / k there and L_s elsewhere (L_s the weighted length).

A foot that turns (a footstep with a yaw) is turned along the way by the tractor's own progress: its heading
reference is linear in s from the takeoff heading to the landing heading. The path stays in the vertical plane
through takeoff and landing; the ground under the sole is taken over the sole's world-x extent at every heading
it passes through (the terrain varies with x only).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

DEGREE = 3
CORNER_WEIGHT = 3.0  # NURBS weight of PC1 and PC5: the path hugs the lift and descent corners


def _clamped_uniform_knots(n_points: int, degree: int) -> np.ndarray:
    inner = np.linspace(0.0, 1.0, n_points - degree + 1)
    return np.concatenate([np.zeros(degree), inner, np.ones(degree)])


class NurbsCurve:
    """A clamped NURBS curve of degree 3 over s in [0, 1] with control points (M, 3) and weights (M,)."""

    def __init__(self, control_points: np.ndarray, weights: np.ndarray):
        self.control_points = np.asarray(control_points, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        self.knots = _clamped_uniform_knots(len(self.control_points), DEGREE)
        # Homogeneous control points [w P, w].
        self._homogeneous = np.hstack([self.control_points * self.weights[:, None], self.weights[:, None]])

    def _span(self, s: float) -> int:
        n = len(self.control_points) - 1
        if s >= 1.0:
            return n
        return int(np.searchsorted(self.knots, s, side="right") - 1)

    def _basis_and_derivative(self, s: float, span: int) -> tuple[np.ndarray, np.ndarray]:
        """The DEGREE+1 non-zero basis functions at s and their first derivatives (de Boor / Cox recursion)."""
        k = self.knots
        p = DEGREE
        left = np.zeros(p + 1)
        right = np.zeros(p + 1)
        table = np.zeros((p + 1, p + 1))  # table[j][r]: basis of degree j; lower triangle keeps knot differences
        table[0, 0] = 1.0
        for j in range(1, p + 1):
            left[j] = s - k[span + 1 - j]
            right[j] = k[span + j] - s
            saved = 0.0
            for r in range(j):
                table[j, r] = right[r + 1] + left[j - r]
                temp = table[r, j - 1] / table[j, r]
                table[r, j] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            table[j, j] = saved
        basis = table[:, p].copy()
        deriv = np.zeros(p + 1)
        for r in range(p + 1):
            d = 0.0
            if r >= 1:
                d += table[r - 1, p - 1] / table[p, r - 1]
            if r <= p - 1:
                d -= table[r, p - 1] / table[p, r]
            deriv[r] = p * d
        return basis, deriv

    def evaluate(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(p_r(s), dp_r/ds) [m], [m per unit s] at s in [0, 1]."""
        s = min(max(s, 0.0), 1.0)
        span = min(self._span(s), len(self.control_points) - 1)
        span = max(span, DEGREE)
        basis, deriv = self._basis_and_derivative(s, span)
        rows = self._homogeneous[span - DEGREE: span + 1]
        a = basis @ rows
        da = deriv @ rows
        w, dw = a[3], da[3]
        point = a[:3] / w
        return point, (da[:3] - dw * point) / w

    def sample(self, count: int) -> np.ndarray:
        """(count, 3) points at s evenly spaced in [0, 1] (all basis functions at once: ~0.2 ms for 600)."""
        s = np.linspace(0.0, 1.0, count)
        basis = _basis_matrix(self.knots, DEGREE, s, len(self.control_points))
        weighted = basis * self.weights
        return (weighted @ self.control_points) / weighted.sum(axis=1, keepdims=True)


def _basis_matrix(knots: np.ndarray, degree: int, s: np.ndarray, n_points: int) -> np.ndarray:
    """(len(s), n_points) B-spline basis values by the Cox-de Boor recursion, vectorised over s in [0, 1]."""
    k = knots
    spans = len(k) - 1
    basis = ((k[:-1] <= s[:, None]) & (s[:, None] < k[1:])).astype(float)  # degree 0, (len(s), spans)
    last = np.flatnonzero(k[1:] > k[:-1])[-1]  # s = 1 belongs to the last non-empty span
    basis[s >= k[-1], last] = 1.0
    for p in range(1, degree + 1):
        n = spans - p
        nxt = np.zeros((len(s), n))
        for i in range(n):
            d0, d1 = k[i + p] - k[i], k[i + p + 1] - k[i + 1]
            if d0 > 0.0:
                nxt[:, i] += (s - k[i]) / d0 * basis[:, i]
            if d1 > 0.0:
                nxt[:, i] += (k[i + p + 1] - s) / d1 * basis[:, i + 1]
        basis = nxt
    return basis[:, :n_points]


class ArcLengthPath:
    """A curve re-parameterised by arc-length fraction s in [0, 1], tabulated on `samples` points.

    approach_height [m], approach_factor: the final approach (the samples after the path's top that lie within
    approach_height of the end point's height) counts approach_factor times its length in s, so that a tractor
    whose s law ends at rest crosses it approach_factor times slower and the towed foot touches down gently
    (1: plain arc length)."""

    def __init__(self, curve: NurbsCurve, samples: int = 600, approach_height: float = 0.0,
                 approach_factor: float = 1.0):
        self.curve = curve
        self.points = curve.sample(samples)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(arc[-1])  # [m] geometric length
        weight = np.ones(len(seg))
        if approach_factor != 1.0 and approach_height > 0.0:
            top = int(np.argmax(self.points[:, 2]))
            above_end = np.maximum(self.points[:-1, 2], self.points[1:, 2]) - self.points[-1, 2]
            weight[(np.arange(len(seg)) >= top) & (above_end < approach_height)] = approach_factor
        self._weighted = bool((weight != 1.0).any())
        self.cumulative = np.concatenate([[0.0], np.cumsum(weight * seg)]) if self._weighted else arc
        s_length = float(self.cumulative[-1])  # [m] the weighted length s is the fraction of
        chords = np.diff(self.points, axis=0)
        norms = np.where(seg > 1e-12, seg, 1.0)[:, None]
        self._tangents = np.where(seg[:, None] > 1e-12, chords / norms, 0.0)
        self._speeds = (s_length / weight).tolist()  # |dp_r/ds| [m] on each segment
        self._cumulative_list = self.cumulative.tolist()
        self._arc_list = arc.tolist()
        self._point_list = self.points.tolist()

    def _locate(self, s: float) -> tuple[int, float]:
        """(segment index, fraction along it) of s (clipped to [0, 1])."""
        cumulative = self._cumulative_list  # bisect on a list: np.searchsorted costs ~1 us a call
        d = min(max(s, 0.0), 1.0) * cumulative[-1]
        i = max(min(bisect.bisect_right(cumulative, d) - 1, len(self._tangents) - 1), 0)
        seg = cumulative[i + 1] - cumulative[i]
        return i, ((d - cumulative[i]) / seg if seg > 1e-12 else 0.0)

    def evaluate(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(p_r(s) [m], unit tangent) at s (clipped to [0, 1])."""
        point, tangent, _ = self.evaluate_with_speed(s)
        return point, tangent

    def evaluate_with_speed(self, s: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(p_r(s) [m], unit tangent, |dp_r/ds| [m]) at s (clipped to [0, 1])."""
        if self.length <= 1e-12:
            return self.points[0].copy(), np.zeros(3), 0.0
        i, w = self._locate(s)
        (ax, ay, az), (bx, by, bz) = self._point_list[i], self._point_list[i + 1]
        return (np.array([ax + w * (bx - ax), ay + w * (by - ay), az + w * (bz - az)]), self._tangents[i],
                self._speeds[i])

    def arc_fraction(self, s: float) -> float:
        """The share [0, 1] of the path's length travelled at s (s itself unless the approach is weighted)."""
        if not self._weighted or self.length <= 1e-12:
            return s
        i, w = self._locate(s)
        return (self._arc_list[i] + w * (self._arc_list[i + 1] - self._arc_list[i])) / self.length

    def sample(self, count: int) -> np.ndarray:
        return np.array([self.evaluate(s)[0] for s in np.linspace(0.0, 1.0, count)])


def swing_path(p_takeoff: np.ndarray, p_landing: np.ndarray, ground, clearance: float,
               heel: float = 0.0, toe: float = 0.0, approach_height: float = 0.0,
               approach_factor: float = 1.0) -> "ArcLengthPath":
    """The tractor's path (eq. 28, Fig. 2): 7 control points in the vertical plane through takeoff and landing.

    p_takeoff, p_landing: foot points [m] (world); ground: an object with `height_at(x)` and
    `max_height_between(x_a, x_b)` (models.terrain.Terrain) or None for flat ground at the takeoff height;
    clearance h [m]; heel, toe [m]: the sole's extent behind and ahead of the foot point in world x, so that the
    ground "under the foot" at a path point is the highest ground under the whole sole there (a foot that turns
    over the swing: the largest extent over its headings, `controller.support.sole_x_envelope`).

    PC0 = takeoff, PC6 = landing; PC1 and PC5 straight above them, PC3 above the highest ground point PH (the
    closest to PC0 if tied), all at the top height zH + h; PC2 and PC4 halfway between PC1-PC3 and PC3-PC5, so
    that PC3 coincides with PC2 (or PC4) when PH coincides with PC0 (or PC6). PC4 also reaches at least the
    far end of the highest plateau, so that the top section covers all of it (a descending tread's edge).
    """
    p0 = np.asarray(p_takeoff, dtype=float)
    p6 = np.asarray(p_landing, dtype=float)
    delta = p6[:2] - p0[:2]
    length = float(np.linalg.norm(delta))
    direction = delta / length if length > 1e-9 else np.array([1.0, 0.0])
    u_h, z_h, u_plateau_end = 0.0, max(p0[2], p6[2]), 0.0
    if ground is not None:
        u_h, z_h, u_plateau_end = _highest_point(p0, direction, length, ground, heel, toe)
        z_h = max(z_h, p0[2], p6[2])
    z_top = z_h + clearance

    def at(u: float, z: float) -> np.ndarray:
        return np.array([p0[0] + u * direction[0], p0[1] + u * direction[1], z])

    u_h = min(max(u_h, 0.0), length)
    u4 = min(max(0.5 * (u_h + length), u_plateau_end), length)
    weights = np.array([1.0, CORNER_WEIGHT, 1.0, 1.0, 1.0, CORNER_WEIGHT, 1.0])
    for _ in range(4):  # where the curve starts its descent over the plateau's far edge, lift the top a little
        control = np.array([p0, at(0.0, z_top), at(0.5 * u_h, z_top), at(u_h, z_top), at(u4, z_top),
                            at(length, z_top), p6])
        path = ArcLengthPath(NurbsCurve(control, weights), approach_height=approach_height,
                             approach_factor=approach_factor)
        if ground is None:
            return path
        deficit = _plateau_clearance_deficit(path.points, ground, z_h, clearance, float(ground.height_at(p0[0])),
                                             float(ground.height_at(p6[0])), heel, toe)
        if deficit <= 1e-9:
            return path
        z_top += deficit + 1e-6
    return path


def _plateau_clearance_deficit(points, ground, z_high, clearance, z_takeoff, z_landing, heel, toe):
    """[m] how far the path's sole passes below z_high + clearance over ground at the highest height z_high (the
    ground under the whole sole), where that height is neither the takeoff tread's nor the landing tread's
    (there the path must come down to the tread)."""
    if abs(z_high - z_takeoff) < 1e-9 or abs(z_high - z_landing) < 1e-9:
        return 0.0
    xs = points[:, 0]
    lo, hi = xs - heel, xs + toe  # the sole's world-x extent (see _height_under_sole)
    under = np.maximum(ground.height_at(lo), ground.height_at(hi))
    for e in ground.edges_x():
        across = (lo < e) & (e < hi)
        if across.any():
            under = np.where(across, np.maximum(under, max(ground.height_at(e - 1e-9), ground.height_at(e + 1e-9))),
                             under)
    on_top = under >= z_high - 1e-9
    if not on_top.any():
        return 0.0
    return float(max((z_high + clearance - points[on_top, 2]).max(), 0.0))


def _highest_point(p0, direction, length, ground, heel, toe) -> tuple[float, float, float]:
    """Along the swing line: (u of PH [m], its height [m], u where the highest plateau ends [m]).

    The ground under the sole at path abscissa u is the highest ground over [x - heel, x + toe], x the foot
    point's world x there (heel, toe: the sole's world-x extent over the swing; the terrain varies with x only)."""
    dx = direction[0]
    # Candidate abscissae: the ends and every terrain edge shifted by the sole extent.
    candidates = {0.0, length}
    if abs(dx) > 1e-9:
        for e in ground.edges_x():
            for shift in (-toe, heel):
                u = (e + shift - p0[0]) / dx  # the foot point where the sole's toe or heel meets the edge
                for eps in (-1e-6, 1e-6):
                    if 0.0 <= u + eps <= length:
                        candidates.add(u + eps)
    us = np.array(sorted(candidates))
    heights = np.array([_height_under_sole(p0, direction, u, ground, heel, toe) for u in us])
    top = heights.max()
    on_top = us[heights >= top - 1e-9]
    return float(on_top.min()), float(top), float(on_top.max())


def _height_under_sole(p0, direction, u, ground, heel, toe) -> float:
    """[m] the highest ground under the sole with its foot point at path abscissa u (the sole spans
    [x - heel, x + toe] in world x whatever the swing direction)."""
    x = p0[0] + u * direction[0]
    x_at, h = ground.max_height_between(x - heel, x + toe)
    return h


@dataclass
class TractorState:
    s: float = 0.0  # path parameter
    s_rate: float = 0.0  # [1/s]
    driving: bool = False  # uA and f_VT active (the desired ZMP has entered the pivot sole)


class VirtualTractor:
    """Eqs. 29-32 integrated per tick. One instance per swing.

    mass [kg]: m_VT; alpha: catch-up fraction (0, 1); foot_mass [kg]: mass of the towed foot (reaction on the
    tractor); min_time [s]: floor of the remaining time in the gains (they are singular at T = 0).
    """

    def __init__(self, path: ArcLengthPath, mass: float = 1.0, alpha: float = 2.0 / 3.0,
                 foot_mass: float = 1.0, min_time: float = 0.01, yaw_takeoff: float = 0.0,
                 yaw_landing: float = 0.0):
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"tractor alpha must be in (0, 1), got {alpha!r}")
        self.path = path
        self.mass = mass
        self.alpha = alpha
        self.foot_mass = foot_mass
        self.min_time = min_time
        self.state = TractorState()
        self.position, self._tangent, self._speed = path.evaluate_with_speed(0.0)
        self.yaw_takeoff = yaw_takeoff  # [rad] the foot's heading is interpolated by s between these
        self.yaw_landing = yaw_landing

    @property
    def yaw(self) -> float:
        """[rad] the swing foot's heading reference: linear in the path parameter s (takeoff at 0, landing at 1)."""
        return self.yaw_takeoff + self.state.s * (self.yaw_landing - self.yaw_takeoff)

    def resume(self, state: TractorState) -> None:
        """Continue from another tractor's state (its progress s along a path like this one)."""
        self.state = state
        self.position, self._tangent, self._speed = self.path.evaluate_with_speed(state.s)

    def start(self) -> None:
        """Activate the driving input and the traction (time t + T_L, eqs. 31-32)."""
        self.state.driving = True

    def step(self, remaining_time: float, dt: float, p_foot: np.ndarray, v_foot: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one tick of dt [s] with T = remaining_time [s] to landing and the measured foot p, v [m, m/s].

        Returns (p_ref, v_ref, a_ref): the swing-foot reference for the end of the tick [m, m/s] and the traction
        acceleration f_VT used over it [m/s^2]. Before `start`, the reference is the foot held where it is.
        """
        st = self.state
        if not st.driving:
            return np.array(p_foot, dtype=float), np.zeros(3), np.zeros(3)
        # Plain floats on the 3-vectors (the same elementwise arithmetic as numpy, ~3x cheaper at this size).
        px, py, pz = np.asarray(p_foot, dtype=float).tolist()
        vx, vy, vz = np.asarray(v_foot, dtype=float).tolist()
        T = max(remaining_time, self.min_time)
        aT = max(self.alpha * T, self.min_time)
        gain = 6.0 / aT
        tx, ty, tz = self.position.tolist()
        f_vt = np.array([gain * ((tx - px) / aT - 2.0 * vx / 3.0), gain * ((ty - py) / aT - 2.0 * vy / 3.0),
                         gain * ((tz - pz) / aT - 2.0 * vz / 3.0)])  # eq. 32
        u_a = 6.0 / T * ((1.0 - st.s) / T - 2.0 * st.s_rate / 3.0)  # eq. 31
        reaction = 0.0
        if self.path.length > 1e-9:
            reaction = self.foot_mass / self.mass * float(f_vt @ self._tangent) / self._speed
        s_acc = u_a - reaction  # eq. 29
        st.s += st.s_rate * dt + 0.5 * s_acc * dt * dt
        st.s_rate += s_acc * dt
        if st.s >= 1.0:
            st.s, st.s_rate = 1.0, min(st.s_rate, 0.0)
        elif st.s < 0.0:
            st.s, st.s_rate = 0.0, max(st.s_rate, 0.0)
        self.position, self._tangent, self._speed = self.path.evaluate_with_speed(st.s)  # eq. 28
        fx, fy, fz = f_vt.tolist()
        p_ref = np.array([px + vx * dt + 0.5 * fx * dt * dt, py + vy * dt + 0.5 * fy * dt * dt,
                          pz + vz * dt + 0.5 * fz * dt * dt])
        v_ref = np.array([vx + fx * dt, vy + fy * dt, vz + fz * dt])
        return p_ref, v_ref, f_vt


# ---- clearance of the towed foot ----------------------------------------------------------------------------
# The foot is towed, not placed on the path: early in a swing (T large, gains of eq. 32 ~ 1 / (alpha T)^2) it
# lags the tractor by up to ~0.1 m and cuts the lift-off corner, so a riser just ahead of the takeoff (step
# up) or just behind the landing (step down) is passed far lower than the path's clearance (TALOS, blocks:
# 1.8 mm instead of 40 mm). `tow_clearance` predicts the towed foot and `clear_swing_path` raises the path's
# top until the predicted foot clears every edge by the clearance.

PREDICTION_DT = 0.01  # [s] step of the towed-foot prediction


def predict_tow(path: ArcLengthPath, duration: float, mass: float = 1.0, alpha: float = 2.0 / 3.0,
                dt: float = PREDICTION_DT) -> np.ndarray:
    """(n, 3) points [m] of a foot that starts at rest at the path's start and moves exactly as towed
    (p'' = f_VT, eq. 32) by a tractor driven over `duration` [s] (the remaining time falling at 1 s/s)."""
    tractor = VirtualTractor(path, mass, alpha)
    tractor.start()
    p, v = path.evaluate(0.0)[0].copy(), np.zeros(3)
    n = max(int(math.ceil(duration / dt)), 1)
    out = np.empty((n + 1, 3))
    out[0] = p
    for i in range(n):
        p, v, _ = tractor.step(duration - i * dt, dt, p, v)
        out[i + 1] = p
    return out


def predicted_touchdown(path: ArcLengthPath, duration: float, depth: float, mass: float = 1.0,
                        alpha: float = 2.0 / 3.0, dt: float = 0.002) -> float:
    """[s] after the start of a tow over `duration` [s] when the predicted towed foot (`predict_tow`) first comes
    within `depth` [m] of the path's end height after the path's top: the touchdown of a path that ends `depth`
    below the ground (`duration` if it never does)."""
    towed = predict_tow(path, duration, mass, alpha, dt)
    z = towed[:, 2] - (float(path.points[-1, 2]) + depth)
    top = int(np.argmax(towed[:, 2]))
    below = np.flatnonzero(z[top:] <= 0.0)
    return duration if len(below) == 0 else min((top + int(below[0])) * dt, duration)


def edge_clearance(points: np.ndarray, ground, heel: float, toe: float) -> float:
    """Smallest height [m] of the sole plane over the higher side of a terrain edge it passes, where the foot
    could strike it (inf when none): a riser ahead of the foot (ground rising in the direction of travel)
    over the whole time the sole [x - heel, x + toe] spans it; a riser behind (a step down) only while the
    foot comes down with its heel still over the upper side (lifting off the upper tread is no strike)."""
    if ground is None or len(points) < 2:
        return math.inf
    x, z = points[:, 0], points[:, 2]
    forward = 1.0 if points[-1, 0] >= points[0, 0] else -1.0
    descending = np.concatenate([[False], np.diff(z) < 0.0])
    gap = math.inf
    for e in ground.edges_x():
        over = (x - heel <= e) & (x + toe >= e)
        if not over.any():
            continue
        behind = float(ground.height_at(e - forward * 1e-9))
        ahead = float(ground.height_at(e + forward * 1e-9))
        if ahead < behind:
            over &= descending
            if not over.any():
                continue
        gap = min(gap, float(z[over].min()) - max(ahead, behind))
    return gap


def clear_swing_path(p_takeoff, p_landing, ground, clearance: float, duration: float, heel: float = 0.0,
                     toe: float = 0.0, mass: float = 1.0, alpha: float = 2.0 / 3.0, iterations: int = 4,
                     tolerance: float = 1e-3, approach_height: float = 0.0,
                     approach_factor: float = 1.0) -> tuple[ArcLengthPath, float]:
    """`swing_path` with its top raised until the predicted towed foot (`predict_tow` over `duration`)
    clears every edge by `clearance` (within `tolerance` [m]). Returns (path, the height added [m])."""
    extra = 0.0
    path = swing_path(p_takeoff, p_landing, ground, clearance, heel, toe, approach_height, approach_factor)
    for _ in range(iterations):
        gap = edge_clearance(predict_tow(path, duration, mass, alpha), ground, heel, toe)
        if gap >= clearance - tolerance:
            break
        extra += clearance - gap
        path = swing_path(p_takeoff, p_landing, ground, clearance + extra, heel, toe, approach_height,
                          approach_factor)
    return path, extra
