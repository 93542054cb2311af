"""Scenario terrain: a ground profile the planner and the tractor query, and its MuJoCo geometry.

The profile is plain numpy (the point-mass stack uses it without MuJoCo); `add_to_spec` builds the same
terrain into an `mujoco.MjSpec` (imported lazily). Ground height depends on x only: every kind spans the
walkway laterally (`width`, centred on y = 0).

Stairs: riser i (i = 0 .. count-1) stands at x = start + i * run; after it the ground is (i + 1) * rise higher
than before the first riser. A descending flight (rise < 0) starts from a walkway count * |rise| high and ends
at 0. The ground stays flat before the first and after the last riser.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

WALKWAY_LENGTH = 20.0  # [m] extent of the flat walkway geometry in x (centred on the scene)


@dataclass(frozen=True)
class Block:
    x0: float  # [m]
    x1: float  # [m]
    height: float  # [m] top height


@dataclass(frozen=True)
class Terrain:
    """kind: "flat" | "stairs" | "blocks"; see the module docstring for the stairs parameters [m]."""

    kind: str = "flat"
    start: float = 0.0
    rise: float = 0.0
    run: float = 0.0
    count: int = 0
    width: float = 2.0
    blocks: tuple[Block, ...] = field(default_factory=tuple)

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
        else:
            h = np.zeros_like(x)
        return float(h) if h.ndim == 0 else h

    def edges_x(self) -> np.ndarray:
        """Sorted x positions [m] where the ground height jumps."""
        if self.kind == "stairs":
            return self.start + self.run * np.arange(self.count)
        if self.kind == "blocks":
            return np.unique([v for b in self.blocks for v in (b.x0, b.x1)])
        return np.zeros(0)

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

        floor = world.add_geom()
        floor.name = "terrain_floor"
        floor.type = mujoco.mjtGeom.mjGEOM_PLANE
        floor.size = [0.5 * WALKWAY_LENGTH, max(half_w, 1.0), 0.05]
        floor.rgba = [0.35, 0.38, 0.42, 1.0]
        if self.kind == "stairs":
            edges = list(self.edges_x())
            bounds = [-0.5 * WALKWAY_LENGTH] + edges + [0.5 * WALKWAY_LENGTH]
            for i, (x0, x1) in enumerate(zip(bounds[:-1], bounds[1:])):
                top = float(self.height_at(0.5 * (x0 + x1)))
                if top > 1e-9:
                    box(f"terrain_tread_{i}", x0, x1, top, 0.0)
        elif self.kind == "blocks":
            for i, b in enumerate(self.blocks):
                box(f"terrain_block_{i}", b.x0, b.x1, b.height, 0.0)
