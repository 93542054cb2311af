"""Feet, soles and support regions in the horizontal plane (plain numpy).

A sole is a rectangle attached to a foot's nominal point (the point the footstep plan places). The support
region in force is the pivot sole in single support and the convex hull of both soles in double support.
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass

import numpy as np


class Side(enum.Enum):
    LEFT = "left"
    RIGHT = "right"

    __hash__ = object.__hash__  # members are singletons; Enum's Python-level hash costs ~0.3 us a dict lookup

    @property
    def other(self) -> "Side":
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def lateral_sign(self) -> float:
        """+1 for the left foot (world +y), -1 for the right."""
        return 1.0 if self is Side.LEFT else -1.0


@dataclass(frozen=True)
class SoleShape:
    """A rectangular sole in the foot frame (x forward, y left).

    length, width [m]; heel_to_point [m]: the nominal foot point measured forward from the heel, centred laterally.
    """

    length: float
    width: float
    heel_to_point: float

    @property
    def toe_from_point(self) -> float:
        """[m] distance from the nominal point forward to the toe."""
        return self.length - self.heel_to_point

    def corners_xy(self, p_world_point: np.ndarray, yaw: float = 0.0) -> np.ndarray:
        """(4, 2) sole corners in world x-y [m], counter-clockwise, for the nominal point at p_world_point."""
        back, front = -self.heel_to_point, self.toe_from_point
        half = 0.5 * self.width
        local = np.array([[back, -half], [front, -half], [front, half], [back, half]])
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.asarray(p_world_point, dtype=float)[:2]


def convex_hull(points_xy: np.ndarray) -> np.ndarray:
    """(M, 2) convex hull, counter-clockwise, of (N, 2) points (Andrew's monotone chain)."""
    pts = np.unique(np.asarray(points_xy, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


class SupportRegion:
    """A convex polygon in world x-y, counter-clockwise vertices (M, 2) [m]."""

    __slots__ = ("vertices", "_normals", "_offsets")

    def __init__(self, vertices_xy: np.ndarray):
        self.vertices = np.asarray(vertices_xy, dtype=float)
        edges = np.roll(self.vertices, -1, axis=0) - self.vertices
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward for CCW
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self._normals = normals
        self._offsets = np.einsum("ij,ij->i", normals, self.vertices)

    @classmethod
    def of_soles(cls, sole: SoleShape, points_world: list[np.ndarray]) -> "SupportRegion":
        """The convex hull of the soles at these nominal points (cached: feet on the ground do not move)."""
        return _hull_of_soles(sole, tuple((float(p[0]), float(p[1])) for p in points_world))

    def signed_distance(self, p_xy: np.ndarray) -> float:
        """[m] > 0 outside (Euclidean distance to the polygon), <= 0 inside (minus the depth to the nearest edge)."""
        p = np.asarray(p_xy, dtype=float)[:2]
        worst = float((self._normals @ p - self._offsets).max())
        if worst <= 0.0:
            return worst
        return float(np.linalg.norm(p - self.closest_point(p)))

    def contains(self, p_xy: np.ndarray, margin: float = 0.0) -> bool:
        """True when p lies inside, at least `margin` [m] from every edge."""
        p = np.asarray(p_xy, dtype=float)[:2]
        return bool(np.all(self._normals @ p - self._offsets <= -margin))

    def contains_many(self, points_xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(n,) bool: which of the (n, 2) points lie inside, at least `margin` [m] from every edge."""
        pts = np.asarray(points_xy, dtype=float)[:, :2]
        return np.all(pts @ self._normals.T - self._offsets <= -margin, axis=1)

    def closest_point(self, p_xy: np.ndarray) -> np.ndarray:
        """The point of the polygon (boundary included) nearest to p [m]."""
        p = np.asarray(p_xy, dtype=float)[:2]
        if np.all(self._normals @ p - self._offsets <= 0.0):
            return p.copy()
        a = self.vertices
        b = np.roll(a, -1, axis=0)
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        candidates = a + t[:, None] * ab
        return candidates[np.argmin(np.linalg.norm(candidates - p, axis=1))].copy()


@functools.lru_cache(maxsize=256)
def _hull_of_soles(sole: SoleShape, points_xy: tuple[tuple[float, float], ...]) -> SupportRegion:
    corners = np.concatenate([sole.corners_xy(np.array(p)) for p in points_xy])
    return SupportRegion(convex_hull(corners))
