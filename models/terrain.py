"""Scenario terrain: a ground profile the planner and the tractor query, and its MuJoCo geometry.

The profile is plain numpy (the point-mass stack uses it without MuJoCo); `add_to_spec` builds the same
terrain into an `mujoco.MjSpec` (imported lazily). Ground height depends on x only: every kind spans the
walkway laterally (`width`, centred on y = 0).

Stairs: riser i (i = 0 .. count-1) stands at x = start + i * run; after it the ground is (i + 1) * rise higher
than before the first riser. A descending flight (rise < 0) starts from a walkway count * |rise| high and ends
at 0. The ground stays flat before the first and after the last riser.

Random ("random", `random_terrain`): a walkway of stair flights and blocks drawn from a seed, stored as a
piecewise-constant profile `segments` of (x0, x1, height) [m], contiguous in x; the ground is 0 before the
first segment and keeps the last segment's height after it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

WALKWAY_LENGTH = 20.0  # [m] extent of the flat walkway geometry in x (centred on the scene)
WALKWAY_MARGIN = 2.0  # [m] geometry kept past the last edge when the terrain reaches beyond the walkway
RANDOM_MIN_RISE = 0.01  # [m] smallest height change of a random terrain
RANDOM_FINAL_FLAT = 1.5  # [m] flat ground after a random terrain's last edge (room to stop on)
RANDOM_MAX_FLIGHT = 4  # the most risers in one random stair flight


@dataclass(frozen=True)
class Block:
    x0: float  # [m]
    x1: float  # [m]
    height: float  # [m] top height


@dataclass(frozen=True)
class Terrain:
    """kind: "flat" | "stairs" | "blocks" | "random"; see the module docstring for the parameters [m]."""

    kind: str = "flat"
    start: float = 0.0
    rise: float = 0.0
    run: float = 0.0
    count: int = 0
    width: float = 2.0
    blocks: tuple[Block, ...] = field(default_factory=tuple)
    segments: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)  # random: (x0, x1, h) [m]

    # ---- ground profile -----------------------------------------------------------------------------
    @property
    def base_height(self) -> float:
        """[m] ground height before the first riser (0 for flat, blocks and ascending stairs)."""
        if self.kind == "stairs" and self.rise < 0.0:
            return self.count * -self.rise
        return 0.0

    def height_at(self, x: float | np.ndarray, y: float | np.ndarray = 0.0) -> float | np.ndarray:
        """[m] ground height at world (x, y); y is ignored (the terrain spans the walkway)."""
        x = np.asarray(x, dtype=float)
        if self.kind == "stairs":
            passed = np.clip(np.floor((x - self.start) / self.run) + 1.0, 0.0, self.count)
            h = self.base_height + self.rise * passed
        elif self.kind == "blocks":
            h = np.zeros_like(x)
            for b in self.blocks:
                h = np.where((x >= b.x0) & (x < b.x1), np.maximum(h, b.height), h)
        elif self.kind == "random" and self.segments:
            x0s = np.array([seg[0] for seg in self.segments])
            hs = np.array([0.0] + [seg[2] for seg in self.segments])
            # segment i covers [x0_i, x0_{i+1}); the last one extends to +inf, nothing before the first
            h = hs[np.searchsorted(x0s, x, side="right")]
        else:
            h = np.zeros_like(x)
        return float(h) if h.ndim == 0 else h

    def edges_x(self) -> np.ndarray:
        """Sorted x positions [m] where the ground height jumps."""
        if self.kind == "stairs":
            return self.start + self.run * np.arange(self.count)
        if self.kind == "blocks":
            return np.unique([v for b in self.blocks for v in (b.x0, b.x1)])
        if self.kind == "random":
            heights = [0.0] + [seg[2] for seg in self.segments]
            return np.array([seg[0] for i, seg in enumerate(self.segments) if seg[2] != heights[i]])
        return np.zeros(0)

    def x_extent(self) -> tuple[float, float]:
        """[m] x range of every edge (0, 0 when there is none)."""
        edges = self.edges_x()
        return (float(edges.min()), float(edges.max())) if edges.size else (0.0, 0.0)

    def max_height_between(self, x_a: float, x_b: float, samples: int = 0) -> tuple[float, float]:
        """Highest ground point on [min, max] of x_a, x_b: (x [m], height [m]); the one closest to x_a if tied."""
        lo, hi = min(x_a, x_b), max(x_a, x_b)
        xs = [lo, hi] + [e for e in self.edges_x() if lo < e < hi]
        xs = np.array(sorted(set(xs)) if samples == 0 else np.linspace(lo, hi, samples))
        hs = np.atleast_1d(self.height_at(xs))
        top = hs.max()
        candidates = xs[hs >= top - 1e-12]
        best = candidates[np.argmin(np.abs(candidates - x_a))]
        return float(best), float(top)

    def tread_bounds(self, x: float) -> tuple[float, float]:
        """[m] x extent of the flat piece of ground that contains x (infinite ends are +-inf)."""
        edges = self.edges_x()
        lo = edges[edges <= x].max(initial=-np.inf)
        hi = edges[edges > x].min(initial=np.inf)
        return float(lo), float(hi)

    # ---- MuJoCo geometry ----------------------------------------------------------------------------
    def add_to_spec(self, spec, rgba=(0.55, 0.55, 0.6, 1.0)) -> None:
        """Add the terrain as static box geoms (named terrain_*) to `spec.worldbody`.

        A flat walkway at the base height, plus one box per tread or block. Contact is on (contype 1).
        """
        import mujoco

        world = spec.worldbody
        half_w = 0.5 * self.width

        def box(name, x0, x1, top, bottom):
            g = world.add_geom()
            g.name = name
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = [0.5 * (x1 - x0), half_w, 0.5 * (top - bottom)]
            g.pos = [0.5 * (x0 + x1), 0.0, 0.5 * (top + bottom)]
            g.rgba = list(rgba)

        lo, hi = self.x_extent()
        if self.segments:  # the last segment's tread, too
            hi = max(hi, self.segments[-1][1])
        far = max(0.5 * WALKWAY_LENGTH, abs(lo) + WALKWAY_MARGIN, abs(hi) + WALKWAY_MARGIN)  # [m]
        floor = world.add_geom()
        floor.name = "terrain_floor"
        floor.type = mujoco.mjtGeom.mjGEOM_PLANE
        floor.size = [far, max(half_w, 1.0), 0.05]
        floor.rgba = [0.35, 0.38, 0.42, 1.0]
        if self.kind in ("stairs", "random"):
            name = "tread" if self.kind == "stairs" else "segment"
            edges = list(self.edges_x())
            bounds = [-far] + edges + [far]
            for i, (x0, x1) in enumerate(zip(bounds[:-1], bounds[1:])):
                top = float(self.height_at(0.5 * (x0 + x1)))
                if top > 1e-9:
                    box(f"terrain_{name}_{i}", x0, x1, top, 0.0)
        elif self.kind == "blocks":
            for i, b in enumerate(self.blocks):
                box(f"terrain_block_{i}", b.x0, b.x1, b.height, 0.0)


def random_terrain(seed: int, length: float, start: float = 0.5, max_rise: float = 0.05, min_run: float = 0.25,
                   max_run: float = 0.40, up_down: bool = True, width: float = 2.0) -> Terrain:
    """A walkway of stair flights and blocks drawn with numpy's default_rng(seed); same arguments, same terrain.

    Risers start at x = `start` [m]; features (flights, blocks) follow one another while the next riser would
    stand within start + `length` [m] (a flight may end past it). Every height change is in [RANDOM_MIN_RISE,
    max_rise] in size and every tread between two risers in [min_run, max_run] [m]. up_down: flights up and
    down and blocks (up, one tread, down by as much), each riser down coming back to a level climbed before,
    so the ground is never below 0 and returns to exactly 0 at the end; otherwise flights up only. At least RANDOM_FINAL_FLAT [m] of flat ground follows the last riser (and
    the ground keeps that height beyond).
    """
    rng = np.random.default_rng(seed)
    end = start + length
    risers: list[float] = []  # x of each riser [m]
    heights: list[float] = []  # ground height after each riser [m]
    # Heights climbed so far, one per rise not yet come down: a riser down returns to the level below, so every
    # descent is the size of a rise made before (within the bounds) and the walkway returns exactly to 0.
    levels = [0.0]
    x = start

    def riser(up: bool) -> None:
        nonlocal x
        if up:
            levels.append(levels[-1] + float(rng.uniform(RANDOM_MIN_RISE, max_rise)))
        else:
            levels.pop()
        risers.append(x)
        heights.append(levels[-1])
        x += float(rng.uniform(min_run, max_run))

    while x <= end:
        choice = int(rng.integers(3)) if up_down else 0
        if choice == 1 and len(levels) == 1:
            choice = 0  # nothing to come down from
        if choice == 0:  # a flight up
            for _ in range(int(rng.integers(1, RANDOM_MAX_FLIGHT + 1))):
                riser(True)
        elif choice == 1:  # a flight down
            for _ in range(min(int(rng.integers(1, RANDOM_MAX_FLIGHT + 1)), len(levels) - 1)):
                riser(False)
        else:  # a block: up, one tread, down by as much
            riser(True)
            riser(False)
    while up_down and len(levels) > 1:
        riser(False)
    ends = risers[1:] + [max(x, risers[-1] + RANDOM_FINAL_FLAT)]
    segments = tuple((float(x0), float(x1), float(top)) for x0, x1, top in zip(risers, ends, heights))
    return Terrain("random", width=width, segments=segments)
