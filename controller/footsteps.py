"""Online footstep allocation from a goal and the ground profile (the paper's full-body run, sec. IV).

At the start of every step the allocator picks the next landing point from where the feet actually are:
each sole fully on one tread or block top with a margin from its edges, the step within the robot's reach,
feet alternating; after any change of ground height the other foot joins the stepping one on the same tread
(a step-to gait: both feet on each tread); the last step brings the feet together, side by side, at the goal.
The walk is along world x; the ground varies with x only (models.terrain.Terrain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.support import Side, SoleShape
from controller.types import Footstep


BACKWARD_TOLERANCE = 0.005  # [m] a landing may fall this far behind the feet (their measured points drift)


class FootstepError(ValueError):
    """No foothold within reach (the message says where)."""


@dataclass(frozen=True)
class StepLimits:
    nominal_length: float = 0.2  # [m] step length on level ground (pivot foot to landing point, along x)
    max_length: float = 0.25  # [m] the longest step, taken only to reach the next tread
    max_rise: float = 0.12  # [m] |ground height change| in one step
    stance_width: float = 0.2  # [m] lateral distance between the sole centres
    edge_margin: float = 0.02  # [m] sole edges kept this far from a tread's edges
    riser_margin: float = 0.0  # [m] at least this from a riser going up ahead (the swing toe must clear it)
    step_to_on_height_change: bool = True  # both feet on a tread after a riser
    goal_tolerance: float = 1e-6  # [m] a foot this close to its goal spot needs no further step


class FootstepAllocator:
    """Picks landing points (sole centres, world) one step at a time.

    terrain: `height_at(x)`, `tread_bounds(x)`; sole: the sole shape about the foot point; goal_xy [m].
    """

    def __init__(self, terrain, sole: SoleShape, limits: StepLimits, goal_xy, first_side: Side = Side.LEFT):
        self.terrain = terrain
        self.sole = sole
        self.limits = limits
        self.goal = np.asarray(goal_xy, dtype=float)
        self.first_side = first_side
        self.decided: list[Footstep] = []
        self._in_place = 0  # consecutive steps that did not move the foot: two of them mean no way forward
        if not self.fits(float(self.goal[0])):
            raise FootstepError(f"the goal x = {self.goal[0]:.3f} m leaves no foothold (the sole would cross "
                                f"an edge or come within {limits.edge_margin:.3f} m of one)")

    # ---- footholds ----------------------------------------------------------------------------------
    def fits(self, x: float) -> bool:
        """The sole centred (per `sole`) at x lies on one tread, `edge_margin` from both edges (and
        `riser_margin` from a riser going up ahead of it)."""
        lo, hi = self._usable_interval(x)
        return lo - 1e-12 <= x <= hi + 1e-12

    def _usable_interval(self, x: float) -> tuple[float, float]:
        """[x_min, x_max] of foot points whose sole fits on the tread containing x."""
        lo, hi = self.terrain.tread_bounds(x)
        m = self.limits.edge_margin
        front = m
        if np.isfinite(hi) and float(self.terrain.height_at(hi + 1e-9)) > float(self.terrain.height_at(x)) + 1e-9:
            front = max(m, self.limits.riser_margin)  # the toe of a trailing foot must not catch the riser
        return lo + m + self.sole.heel_to_point, hi - front - self.sole.toe_from_point

    def _at_goal(self, side: Side, p_foot: np.ndarray) -> bool:
        """The foot was sent to its goal spot (its last decided landing), or stands within tolerance of it."""
        spot = np.array([self.goal[0], self._lateral(side)])
        last = next((st for st in reversed(self.decided) if st.side is side), None)
        if last is not None and np.allclose(last.p_world[:2], spot, atol=1e-9):
            return True
        return float(np.abs(np.asarray(p_foot)[:2] - spot).max()) <= self.limits.goal_tolerance

    def _lateral(self, side: Side) -> float:
        return float(self.goal[1] + side.lateral_sign * 0.5 * self.limits.stance_width)

    def _landing(self, side: Side, x: float) -> Footstep:
        return Footstep(side, np.array([x, self._lateral(side), float(self.terrain.height_at(x))]))

    # ---- the online choice --------------------------------------------------------------------------
    def next_step(self, feet: dict[Side, np.ndarray], last_side: Side | None) -> Footstep | None:
        """The next landing given the current feet points (world) and which foot stepped last; None when the
        feet stand together at the goal."""
        lim = self.limits
        side = self.first_side if last_side is None else last_side.other
        pivot = np.asarray(feet[side.other], dtype=float)
        mine = np.asarray(feet[side], dtype=float)
        goal_x = float(self.goal[0])
        if all(self._at_goal(s, feet[s]) for s in Side):
            return None
        changed_height = abs(float(self.terrain.height_at(pivot[0])) - float(self.terrain.height_at(mine[0]))) > 1e-6
        lo, hi = self._usable_interval(float(pivot[0]))
        if lim.step_to_on_height_change and changed_height and pivot[0] > mine[0] and lo <= hi:
            # Join the pivot on its tread, beside where it was sent (its measured point drifts by millimetres).
            sent = next((st for st in reversed(self.decided) if st.side is side.other), None)
            x_join = float(sent.p_world[0]) if sent is not None else float(pivot[0])
            step = self._landing(side, float(np.clip(x_join, lo, hi)))
        else:
            step = self._landing(side, self._reach(pivot, mine, goal_x))
        moved = float(np.linalg.norm(step.p_world[:2] - mine[:2]))
        self._in_place = self._in_place + 1 if moved < 1e-6 else 0
        if self._in_place >= 2:
            raise FootstepError(f"no foothold within {lim.max_length:.3f} m ahead of the feet at "
                                f"x = {pivot[0]:.3f} m (treads too short for the sole, or a rise beyond "
                                f"{lim.max_rise:.3f} m)")
        self.decided.append(step)
        return step

    def _reach(self, pivot: np.ndarray, mine: np.ndarray, goal_x: float) -> float:
        """The next foothold toward the goal, never behind the pivot: the first usable tread beyond the next
        edge (its centre, or as far as `max_length` reaches into it) when within reach, else the farthest
        foothold on the pivot's own tread within `nominal_length`."""
        lim = self.limits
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
            if x >= floor and abs(float(self.terrain.height_at(x)) - h_pivot) <= lim.max_rise + 1e-12:
                return x
            break
        x = min(x_pivot + lim.nominal_length, goal_x, self._usable_interval(x_pivot)[1])
        if x >= floor and self.fits(x):
            return x
        raise FootstepError(f"no foothold within {lim.max_length:.3f} m ahead of the feet at "
                            f"x = {x_pivot:.3f} m (treads too short for the sole, or a rise beyond "
                            f"{lim.max_rise:.3f} m)")

    def plan(self, feet: dict[Side, np.ndarray], max_steps: int = 200) -> list[Footstep]:
        """The nominal plan: every step, assuming each foot lands where it is asked to (validation, figures)."""
        feet = {s: np.asarray(p, dtype=float).copy() for s, p in feet.items()}
        steps: list[Footstep] = []
        last = None
        saved = (list(self.decided), self._in_place)
        try:
            for _ in range(max_steps):
                step = self.next_step(feet, last)
                if step is None:
                    return steps
                steps.append(step)
                feet[step.side] = step.p_world.copy()
                last = step.side
        finally:
            self.decided, self._in_place = saved
        raise FootstepError(f"the goal {list(map(float, self.goal))} is not reached within {max_steps} steps")
