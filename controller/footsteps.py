"""Online footstep allocation from a goal and the ground profile (the paper's full-body run, sec. IV).

At the start of every step the allocator picks the next landing point from where the feet actually are:
each sole fully on one tread or block top with a margin from its edges, the step within the robot's reach,
feet alternating; after any change of ground height the other foot joins the stepping one on the same tread
(a step-to gait: both feet on each tread); the last step brings the feet together, side by side, at the goal.

A goal may carry a final heading. The route, decided from the feet first seen, has three legs: turn in place
toward the goal when it is not ahead (within `heading_tolerance`), walk along the line to it, turn in place to
the final heading; a leg with nothing to do is skipped. Turning in place alternates an opening step (the foot
on the turning side turns outward from the pivot foot's heading, by equal steps up to `max_yaw_in_place`, or
`max_yaw` for a step that also walks on) and a closing step (the other foot comes parallel), both feet kept
symmetric about the centre of the turn. Every step is clamped into the pivot foot's reach (forward, backward,
lateral, yaw) and kept on its own side of the pivot sole (`stance_violation`), widened where its swing would
sweep the other sole. The ground varies with world x only (models.terrain.Terrain): on a terrain with edges the
walk is straightened along +x (a lateral offset is walked as side steps within `max_lateral`) and the final turn
is made only where the turned soles fit on the goal's tread; otherwise the goal is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.support import Side, SoleShape, rotation_2d, sole_x_extent
from controller.types import Footstep, mid_angle, wrap_angle


YAW_TRUST = 0.05  # [rad] a measured heading this close to the decided one is planned from the decided one
KEEP_CLEAR_STEP = 0.005  # [m] lateral increment that widens a step whose swing would sweep the other sole
TURN_START_TOLERANCE = 0.01  # [m] a foot this close to its spot at the end of the walk may start the last turn
BACKWARD_TOLERANCE = 0.005  # [m] a landing may fall this far behind the feet (their measured points drift)


class FootstepError(ValueError):
    """No foothold within reach (the message says where)."""


@dataclass(frozen=True)
class StepLimits:
    nominal_length: float = 0.2  # [m] step length on level ground (pivot foot to landing point, along x)
    max_length: float = 0.25  # [m] the longest step, taken only to reach the next tread
    max_rise: float = 0.12  # [m] the most the ground may rise in one step
    max_drop: float | None = None  # [m] the most it may fall in one step (None: max_rise)
    stance_width: float = 0.2  # [m] lateral distance between the sole centres
    edge_margin: float = 0.02  # [m] sole edges kept this far from a tread's edges
    riser_margin: float = 0.0  # [m] at least this from a riser going up ahead (the swing toe must clear it)
    step_to_on_height_change: bool = True  # both feet on a tread after a riser
    goal_tolerance: float = 1e-6  # [m] a foot this close to its goal spot needs no further step
    max_backward: float = 0.10  # [m] the longest step backward (in the pivot foot's frame)
    max_lateral: float = 0.10  # [m] the most a step may widen or narrow the stance (in the pivot foot's frame)
    max_yaw: float = 0.3  # [rad] the most a landing may turn outward (toe-out) from the pivot foot's heading
    max_yaw_in: float = 0.0  # [rad] the most the allocator turns a landing inward (toe-in); a listed step may
    # turn inward up to max_yaw
    max_yaw_in_place: float = 0.3  # [rad] max_yaw for a step in place (the foot moves at most in_place_reach)
    in_place_reach: float = 0.2  # [m]
    lateral_gap: float = 0.01  # [m] in the pivot foot's frame the swing sole keeps this far outside its side
    heading_tolerance: float = 0.05  # [rad] a goal within this bearing of the heading is walked without turning
    yaw_tolerance: float = 0.01  # [rad] a foot this close to its heading needs no turn (measured feet: ~1e-4)

    @property
    def drop(self) -> float:
        """[m] the most the ground may fall in one step."""
        return self.max_rise if self.max_drop is None else self.max_drop

    def height_change_ok(self, dz: float) -> bool:
        """A step whose landing is dz [m] above its pivot foot (< 0: below) is within the limits."""
        return -self.drop - 1e-12 <= dz <= self.max_rise + 1e-12

    def height_excess(self, dz: float, owner: str = "") -> str:
        """How a landing dz [m] above its pivot foot (< 0: below) exceeds a limit, for a refusal: '0.130 m below
        the pivot foot, beyond the [owner ]drop limit of 0.120 m'."""
        which, kind, limit = ("above", "rise", self.max_rise) if dz > 0 else ("below", "drop", self.drop)
        return f"{abs(dz):.3f} m {which} the pivot foot, beyond the {owner + ' ' if owner else ''}{kind} limit of " \
               f"{limit:.3f} m"

    def height_limits_text(self) -> str:
        """The height limits as a refusal names them."""
        return f"a rise beyond {self.max_rise:.3f} m" if self.drop == self.max_rise else \
            f"a rise beyond {self.max_rise:.3f} m or a drop beyond {self.drop:.3f} m"


class FootstepAllocator:
    """Picks landing points (sole centres, world) one step at a time.

    terrain: `height_at(x)`, `tread_bounds(x)`, `edges_x()`; sole: the sole shape about the foot point;
    goal: [x, y] [m] (the final heading is the feet's first heading) or [x, y, yaw] [m, m, rad]; first_side:
    the first foot to step (None: the opening foot of a first turn, else the left).
    """

    def __init__(self, terrain, sole: SoleShape, limits: StepLimits, goal, first_side: Side | None = None):
        self.terrain = terrain
        self.sole = sole
        self.limits = limits
        goal = np.asarray(goal, dtype=float)
        self.goal = goal[:2]
        self.goal_yaw: float | None = float(goal[2]) if len(goal) > 2 else None
        self.first_side = first_side
        self.decided: list[Footstep] = []
        self._in_place = 0  # consecutive steps that did not move the foot: two of them mean no way forward
        self._beyond_height: float | None = None  # [m] height change of the last tread refused for it
        self._route: _Route | None = None  # decided from the first feet seen
        self._leg = TRAVEL
        self._edges = len(terrain.edges_x()) > 0
        if not self.fits(float(self.goal[0])):
            raise FootstepError(f"the goal x = {self.goal[0]:.3f} m leaves no foothold (the sole would cross "
                                f"an edge or come within {limits.edge_margin:.3f} m of one)")

    # ---- footholds ----------------------------------------------------------------------------------
    def fits(self, x: float, yaw: float = 0.0) -> bool:
        """The sole centred (per `sole`) at x and turned by yaw [rad] lies on one tread, `edge_margin` from both
        edges (and `riser_margin` from a riser going up ahead of it)."""
        lo, hi = self._usable_interval(x, yaw)
        return lo - 1e-12 <= x <= hi + 1e-12

    def _usable_interval(self, x: float, yaw: float = 0.0) -> tuple[float, float]:
        """[x_min, x_max] of foot points whose sole (turned by yaw) fits on the tread containing x."""
        lo, hi = self.terrain.tread_bounds(x)
        m = self.limits.edge_margin
        front = m
        if np.isfinite(hi) and float(self.terrain.height_at(hi + 1e-9)) > float(self.terrain.height_at(x)) + 1e-9:
            front = max(m, self.limits.riser_margin)  # the toe of a trailing foot must not catch the riser
        if yaw == 0.0:
            return lo + m + self.sole.heel_to_point, hi - front - self.sole.toe_from_point
        behind, ahead = sole_x_extent(self.sole, yaw)
        return lo + m + behind, hi - front - ahead

    # ---- the route ----------------------------------------------------------------------------------
    def _plan_route(self, feet: dict[Side, np.ndarray], yaws: dict[Side, float]) -> "_Route":
        """The walk's heading and the legs to walk, from the feet first seen."""
        lim = self.limits
        center = 0.5 * (np.asarray(feet[Side.LEFT], float)[:2] + np.asarray(feet[Side.RIGHT], float)[:2])
        heading = mid_angle(float(yaws[Side.RIGHT]), float(yaws[Side.LEFT]))
        final = heading if self.goal_yaw is None else float(self.goal_yaw)
        to_goal = self.goal - center
        bearing = math.atan2(to_goal[1], to_goal[0])
        if self._edges:
            travel = 0.0  # the ground varies along x: walk straight across the edges
        elif float(np.linalg.norm(to_goal)) <= lim.max_length or abs(wrap_angle(bearing - heading)) <= \
                lim.heading_tolerance:
            travel = heading  # near, or ahead: no turn toward it
        else:
            travel = bearing
        travel = heading + wrap_angle(travel - heading)
        final = travel + wrap_angle(final - travel)
        if self._edges and abs(final) > lim.yaw_tolerance:
            self._check_turn_fits(final)
        turn_in = any(abs(wrap_angle(float(yaws[s]) - travel)) > lim.yaw_tolerance for s in Side)
        # The first foot to step opens the first turn: toward the goal, or (a goal within a step) to the final
        # heading; left when there is no turn.
        first_turn = travel - heading if turn_in else (
            final - travel if float(np.linalg.norm(to_goal)) <= lim.max_length else 0.0)
        opening = Side.RIGHT if first_turn < -lim.yaw_tolerance else Side.LEFT
        return _Route(center, travel, final, turn_in, opening)

    def _check_turn_fits(self, final: float) -> None:
        """Turning in place at the goal on a terrain with edges: every heading on the way must fit the tread."""
        half = 0.5 * self.limits.stance_width
        for yaw in np.linspace(0.0, final, 33):
            for side in Side:
                p = self.goal + rotation_2d(yaw) @ np.array([0.0, side.lateral_sign * half])
                if not self.fits(float(p[0]), float(yaw)) or self.terrain.tread_bounds(p[0]) != \
                        self.terrain.tread_bounds(self.goal[0]):
                    raise FootstepError(f"the tread at the goal x = {self.goal[0]:.3f} m is too short to turn "
                                        f"the feet to {final:.3f} rad on it")

    def _spot(self, side: Side, center: np.ndarray, yaw: float) -> np.ndarray:
        """(2,) the foot point of `side` with the feet side by side about `center`, facing yaw [rad]."""
        return center + rotation_2d(yaw) @ np.array([0.0, side.lateral_sign * 0.5 * self.limits.stance_width])

    def _to_track(self, p) -> np.ndarray:
        """(3,) a world point in the walk's frame (x along the travel heading), z kept."""
        p = np.asarray(p, dtype=float)
        theta = self._route.travel
        if theta == 0.0:
            return p
        return np.concatenate([rotation_2d(theta).T @ p[:2], p[2:]])

    def _from_track(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        theta = self._route.travel
        if theta == 0.0:
            return p
        return np.concatenate([rotation_2d(theta) @ p[:2], p[2:]])

    # ---- the straight walk (in the walk's frame) ---------------------------------------------------------
    def _at_goal(self, side: Side, p_foot: np.ndarray) -> bool:
        """The foot was sent to its goal spot (its last decided landing), or stands within tolerance of it."""
        spot = np.array([self._goal_t[0], self._lateral(side)])
        last = next((st for st in reversed(self.decided) if st.side is side), None)
        if last is not None and np.allclose(self._to_track(last.p_world)[:2], spot, atol=1e-9):
            return True
        return float(np.abs(self._to_track(p_foot)[:2] - spot).max()) <= self.limits.goal_tolerance

    def _lateral(self, side: Side) -> float:
        return float(self._goal_t[1] + side.lateral_sign * 0.5 * self.limits.stance_width)

    def _landing(self, side: Side, x: float) -> Footstep:
        p = self._from_track(np.array([x, self._lateral(side), 0.0]))
        p[2] = float(self.terrain.height_at(p[0]))
        return Footstep(side, p, self._route.travel)

    @property
    def _goal_t(self) -> np.ndarray:
        return self._to_track(np.array([self.goal[0], self.goal[1], 0.0]))

    # ---- the online choice --------------------------------------------------------------------------
    def next_step(self, feet: dict[Side, np.ndarray], last_side: Side | None,
                  yaws: dict[Side, float] | None = None) -> Footstep | None:
        """The next landing given the current feet points (world), their headings [rad] (None: all 0) and which
        foot stepped last; None when the feet stand together at the goal."""
        yaws = {Side.LEFT: 0.0, Side.RIGHT: 0.0} if yaws is None else self._planning_yaws(yaws)
        if self._route is None:
            self._route = self._plan_route(feet, yaws)
            self._leg = TURN_IN if self._route.turn_in else TRAVEL
        route = self._route
        side = (self.first_side or route.opening) if last_side is None else last_side.other
        lim = self.limits
        pivot_side = side.other
        if self._leg == TURN_IN and abs(wrap_angle(float(yaws[pivot_side]) - route.travel)) <= lim.yaw_tolerance:
            self._leg = TRAVEL
        if self._leg == TRAVEL and self._turn_out_due(side, feet):
            self._leg = TURN_OUT
        if self._leg == TURN_IN:
            step = self._turn_step(side, feet, yaws, route.start, route.travel)
        elif self._leg == TURN_OUT:
            if all(self._at_final(s, feet[s], yaws[s]) for s in Side):
                return None
            step = self._turn_step(side, feet, yaws, self.goal, route.final)
        else:
            if all(self._at_goal(s, feet[s]) for s in Side):
                return None
            step = self._travel_step(side, feet)
            step = self._clamped(step, feet[pivot_side], float(yaws[pivot_side]))
        step = self._keep_clear(step, feet[side], float(yaws[side]), feet[pivot_side], float(yaws[pivot_side]))
        mine = np.asarray(feet[side], dtype=float)
        moved = float(np.linalg.norm(step.p_world[:2] - mine[:2])) + abs(wrap_angle(step.yaw - float(yaws[side])))
        self._in_place = self._in_place + 1 if moved < 1e-6 else 0
        if self._in_place >= 2:
            raise FootstepError(f"no foothold within {lim.max_length:.3f} m ahead of the feet at "
                                f"x = {float(feet[pivot_side][0]):.3f} m ({self._why_no_foothold()})")
        self.decided.append(step)
        return step

    def _planning_yaws(self, yaws: dict[Side, float]) -> dict[Side, float]:
        """The headings to plan from: a foot's last decided heading while the measured one is within
        YAW_TRUST of it (a landing misses its heading by ~0.01 rad on the full body: planning from the measured
        heading would chase that error with extra steps), else the measured heading."""
        out = {}
        for side in Side:
            yaw = float(yaws[side])
            last = next((st for st in reversed(self.decided) if st.side is side), None)
            out[side] = last.yaw if last is not None and abs(wrap_angle(yaw - last.yaw)) <= YAW_TRUST else yaw
        return out

    def _turn_out_due(self, side: Side, feet) -> bool:
        """The last leg starts once the pivot foot stands at its spot at the end of the walk, with the stepping
        foot on the turning side (or already at its spot too): no step is wasted on a foot that cannot turn."""
        r = self._route
        turn = r.final - r.travel
        if abs(turn) <= self.limits.yaw_tolerance or not self._near_goal(side.other, feet[side.other]):
            return False
        return (turn > 0.0) == (side is Side.LEFT) or self._near_goal(side, feet[side])

    def _near_goal(self, side: Side, p_foot) -> bool:
        """At its goal spot of the walk (sent there, or standing within TURN_START_TOLERANCE of it)."""
        spot = np.array([self._goal_t[0], self._lateral(side)])
        return self._at_goal(side, p_foot) or \
            float(np.abs(self._to_track(p_foot)[:2] - spot).max()) <= TURN_START_TOLERANCE

    def _at_final(self, side: Side, p_foot, yaw: float) -> bool:
        spot = self._spot(side, self.goal, self._route.final)
        last = next((st for st in reversed(self.decided) if st.side is side), None)
        if last is not None and np.allclose(last.p_world[:2], spot, atol=1e-9) and \
                abs(wrap_angle(last.yaw - self._route.final)) <= 1e-9:
            return True
        return float(np.abs(np.asarray(p_foot)[:2] - spot).max()) <= self.limits.goal_tolerance and \
            abs(wrap_angle(yaw - self._route.final)) <= 1e-9

    def _turn_step(self, side: Side, feet, yaws, center: np.ndarray, target_yaw: float) -> Footstep:
        """A step of a turn in place about `center` toward target_yaw [rad]: the heading first (opening or
        closing, within the yaw limits from the pivot's), the foot on its side of the centre at that heading."""
        lim = self.limits
        yaw_pivot = float(yaws[side.other])
        p_from = np.asarray(feet[side], dtype=float)
        for limit in (yaw_limit(lim, 0.0), lim.max_yaw):  # in place first; a step that moves on: the curve limit
            rel = wrap_angle(target_yaw - yaw_pivot) * side.lateral_sign  # > 0: the foot turns outward
            if rel > limit:  # the turn left, in equal opening steps within the limit
                rel = rel / math.ceil(rel / limit - 1e-9)
            rel = max(rel, -_toe_in(rel, lim))
            yaw = yaw_pivot + rel * side.lateral_sign
            if abs(wrap_angle(target_yaw - yaw)) <= 1e-9:
                yaw = target_yaw
            p = self._spot(side, np.asarray(center, dtype=float), yaw)
            if float(np.linalg.norm(p - p_from[:2])) <= lim.in_place_reach:
                break
        step = Footstep(side, np.array([p[0], p[1], float(self.terrain.height_at(p[0]))]), float(yaw))
        return self._clamped(step, feet[side.other], yaw_pivot, p_from)

    def _travel_step(self, side: Side, feet) -> Footstep:
        """The straight walk to the goal, along the walk's heading (computed in its frame)."""
        lim = self.limits
        pivot = self._to_track(feet[side.other])
        mine = self._to_track(feet[side])
        goal_x = float(self._goal_t[0])
        changed_height = abs(float(self.terrain.height_at(pivot[0])) - float(self.terrain.height_at(mine[0]))) > 1e-6
        lo, hi = self._usable_interval(float(pivot[0]))
        if lim.step_to_on_height_change and changed_height and pivot[0] > mine[0] and lo <= hi:
            # Join the pivot on its tread, beside where it was sent (its measured point drifts by millimetres).
            sent = next((st for st in reversed(self.decided) if st.side is side.other), None)
            x_join = float(self._to_track(sent.p_world)[0]) if sent is not None else float(pivot[0])
            return self._landing(side, float(np.clip(x_join, lo, hi)))
        return self._landing(side, self._reach(pivot, mine, goal_x))

    def _keep_clear(self, step: Footstep, p_from, yaw_from: float, p_pivot, yaw_pivot: float) -> Footstep:
        """The step widened (in the pivot's frame, 5 mm at a time, up to `max_lateral`) until its sole keeps
        `lateral_gap` outside the pivot sole's side on the straight line from the takeoff too (a large turn
        sweeps the heel inward on the way). Unchanged when already clear."""
        lim = self.limits

        def violation(st: Footstep):
            return stance_violation(self.sole, st.side, p_pivot, yaw_pivot, p_from, yaw_from, st.p_world, st.yaw,
                                    math.inf, lim.lateral_gap)

        if violation(step) is None:
            return step
        p_pivot = np.asarray(p_pivot, dtype=float)
        rot = rotation_2d(yaw_pivot)
        rel = rot.T @ (step.p_world[:2] - p_pivot[:2])
        sign = step.side.lateral_sign
        for k in range(1, int(lim.max_lateral / KEEP_CLEAR_STEP) + 1):
            p = p_pivot[:2] + rot @ np.array([rel[0], rel[1] + sign * KEEP_CLEAR_STEP * k])
            wider = Footstep(step.side, np.array([p[0], p[1], float(self.terrain.height_at(p[0]))]), step.yaw)
            if violation(wider) is None:
                return wider
        return step

    def _clamped(self, step: Footstep, p_pivot, yaw_pivot: float, p_from=None) -> Footstep:
        """The step moved into the pivot foot's reach: forward, backward, lateral and yaw limits in the pivot's
        frame (`yaw_limit` of the move from p_from; None: max_yaw), and its sole on its own side of the pivot
        sole (`lateral_gap`). Unchanged when within them."""
        lim = self.limits
        s = step.side.lateral_sign
        p_pivot = np.asarray(p_pivot, dtype=float)
        rot = rotation_2d(yaw_pivot)
        rel = rot.T @ (step.p_world[:2] - p_pivot[:2])
        d_yaw = wrap_angle(step.yaw - yaw_pivot)
        x = min(max(rel[0], -lim.max_backward), lim.max_length)
        wide = min(max(s * rel[1], lim.stance_width - lim.max_lateral), lim.stance_width + lim.max_lateral)
        moved = math.inf if p_from is None else float(np.linalg.norm(step.p_world[:2] - np.asarray(p_from)[:2]))
        turn = min(max(s * d_yaw, -_toe_in(s * d_yaw, lim)), yaw_limit(lim, moved))
        wide = max(wide, _min_width(self.sole, s * turn, lim.lateral_gap))
        if x == rel[0] and wide == s * rel[1] and turn == s * d_yaw:
            return step
        p = p_pivot[:2] + rot @ np.array([x, s * wide])
        yaw = yaw_pivot + s * turn
        z = float(self.terrain.height_at(p[0]))
        return Footstep(step.side, np.array([p[0], p[1], z]), float(yaw))

    def _reach(self, pivot: np.ndarray, mine: np.ndarray, goal_x: float) -> float:
        """The next foothold toward the goal, never behind the pivot: the first usable tread beyond the next
        edge (its centre, or as far as `max_length` reaches into it) when within reach, else the farthest
        foothold on the pivot's own tread within `nominal_length`."""
        lim = self.limits
        self._beyond_height = None
        x_pivot = float(pivot[0])
        h_pivot = float(self.terrain.height_at(x_pivot))
        if goal_x <= x_pivot + 1e-9:
            return goal_x
        floor = max(x_pivot, float(mine[0])) - BACKWARD_TOLERANCE
        x_max = min(x_pivot + lim.max_length, goal_x)
        for edge in (e for e in self.terrain.edges_x() if x_pivot < e <= x_max):
            lo, hi = self._usable_interval(edge + 1e-9)
            if lo > hi:
                continue  # too short to stand on (a narrow block): step over it
            if lo > x_max:
                break
            x = min(max(0.5 * (lo + hi), lo), hi, x_max)
            dz = float(self.terrain.height_at(x)) - h_pivot
            within = lim.height_change_ok(dz)
            if x >= floor and within:
                return x
            if not within:
                self._beyond_height = dz
            break
        x = min(x_pivot + lim.nominal_length, goal_x, self._usable_interval(x_pivot)[1])
        # The goal spot itself is taken even behind the stepping foot: a landing a few mm past it steps back.
        if (x >= floor or x == goal_x) and self.fits(x):
            return x
        raise FootstepError(f"no foothold within {lim.max_length:.3f} m ahead of the feet at "
                            f"x = {x_pivot:.3f} m ({self._why_no_foothold()})")

    def _why_no_foothold(self) -> str:
        """The reason a refusal gives: the next tread's height change when that was beyond a limit."""
        lim, dz = self.limits, self._beyond_height
        if dz is None:
            return f"treads too short for the sole, or {lim.height_limits_text()}"
        return f"the next tread is {lim.height_excess(dz)}"

    def plan(self, feet: dict[Side, np.ndarray], max_steps: int = 200,
             yaws: dict[Side, float] | None = None) -> list[Footstep]:
        """The nominal plan: every step, assuming each foot lands where it is asked to (validation, figures)."""
        feet = {s: np.asarray(p, dtype=float).copy() for s, p in feet.items()}
        yaws = {Side.LEFT: 0.0, Side.RIGHT: 0.0} if yaws is None else dict(yaws)
        steps: list[Footstep] = []
        last = None
        saved = (list(self.decided), self._in_place, self._leg, self._route)
        try:
            for _ in range(max_steps):
                step = self.next_step(feet, last, yaws)
                if step is None:
                    return steps
                steps.append(step)
                feet[step.side] = step.p_world.copy()
                yaws[step.side] = step.yaw
                last = step.side
        finally:
            self.decided, self._in_place, self._leg, self._route = saved
        raise FootstepError(f"the goal {list(map(float, self.goal))} is not reached within {max_steps} steps")


TURN_IN, TRAVEL, TURN_OUT = "turn_in", "travel", "turn_out"


@dataclass(frozen=True)
class _Route:
    start: np.ndarray  # (2,) [m] the feet's centre when the route was decided
    travel: float  # [rad] heading of the walk to the goal
    final: float  # [rad] heading at the goal
    turn_in: bool  # the feet first turn toward `travel`
    opening: Side  # the first foot to step when none is imposed


def yaw_limit(lim: StepLimits, moved: float) -> float:
    """[rad] the most a landing may turn from the pivot foot's heading when the swing foot moves `moved` [m]:
    `max_yaw_in_place` for a step in place (within `in_place_reach`), else `max_yaw` (steps that walk on)."""
    return max(lim.max_yaw, lim.max_yaw_in_place) if moved <= lim.in_place_reach else lim.max_yaw


def _toe_in(turn_out: float, lim: StepLimits) -> float:
    """[rad] the inward turn allowed for a landing asked to turn outward by turn_out [rad]: max_yaw_in, or the
    yaw tolerance for a heading that close to the pivot's (measured headings carry ~0.01 rad)."""
    return max(lim.max_yaw_in, lim.yaw_tolerance) if turn_out >= -lim.yaw_tolerance else lim.max_yaw_in


def _min_width(sole: SoleShape, turn_out: float, gap: float) -> float:
    """[m] the smallest lateral distance from the pivot's foot point to the swing's that keeps every swing sole
    corner `gap` outside the pivot sole's side, the swing turned outward by turn_out [rad] (pivot frame)."""
    half = 0.5 * sole.width
    c, s = math.cos(turn_out), math.sin(turn_out)
    # Corners (u, v) in the swing frame, v toward the pivot < 0; lateral offset after turning: u sin + v cos, with
    # the outward turn moving the toe away from the pivot and the heel toward it.
    inward = max(-(u * s) + half * c for u in (-sole.heel_to_point, sole.toe_from_point))
    return half + gap + inward


def stance_violation(sole: SoleShape, side: Side, p_pivot, yaw_pivot: float, p_from, yaw_from: float, p_to,
                     yaw_to: float, max_yaw: float, gap: float, samples: int = 9) -> str | None:
    """Why a step of `side` from (p_from, yaw_from) to (p_to, yaw_to) beside the pivot foot at (p_pivot,
    yaw_pivot) is not allowed [m, rad], or None. In the pivot foot's frame:
    - the landing turned more than max_yaw from the pivot's heading;
    - the landed sole not `gap` outside the pivot sole's side, every corner on its own side (overlapping soles,
      crossed legs, a turned heel or toe sweeping in);
    - on the straight line from the takeoff, the foot point passing alongside the pivot sole (within a sole
      length of it lengthwise) nearer than a sole width plus `gap`: the swing would cross the stance leg."""
    turn = wrap_angle(yaw_to - yaw_pivot)
    if abs(turn) > max_yaw + 1e-9:
        return f"turns {turn:.3f} rad from the pivot foot, beyond the limit of {max_yaw:.3f} rad"
    rot_t = rotation_2d(yaw_pivot).T
    p_pivot, p_from, p_to = (np.asarray(p, dtype=float)[:2] for p in (p_pivot, p_from, p_to))
    sign = side.lateral_sign
    limit = 0.5 * sole.width + gap
    corners = (sole.corners_xy(p_to, yaw_to) - p_pivot) @ rot_t.T
    inner = float((sign * corners[:, 1]).min())
    if inner < limit - 1e-9:
        return (f"the sole comes within {inner - 0.5 * sole.width:.3f} m of the other foot's side at the landing "
                f"(it must stay {gap:.3f} m outside it, on its own side: the legs would cross or the soles overlap)")
    f = np.linspace(0.0, 1.0, samples)[1:-1, None]
    points = (p_from + f * (p_to - p_from) - p_pivot) @ rot_t.T
    alongside = np.abs(points[:, 0]) <= sole.length
    if alongside.any():
        lateral = float((sign * points[alongside, 1]).min())
        if lateral < sole.width + gap - 1e-9:
            return (f"the swing passes {lateral:.3f} m beside the other foot on the way (at least a sole width "
                    f"plus {gap:.3f} m: the legs would cross)")
    return None
