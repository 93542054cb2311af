"""The paper's COM-ZMP model as a plant (sec. IV): exact integration per tick, kinematic feet.

x'' = zeta^2 (x - xZ) + F / m on each horizontal axis, integrated in closed form over each tick with the
actual ZMP held constant (a push F enters as a ZMP shift of -F / (m zeta^2)). The actual ZMP is the
commanded one plus the scenario's ZMP disturbances, confined to the support polygon of the feet on the
ground (no real contact can put it outside). The COM height keeps its initial height over the ground
under the support feet (critically damped, 0.08 s). Feet are kinematic: the swing foot is set to the tractor's reference each tick and
put down on the ground when the walker lands it.
"""

from __future__ import annotations

import math

import numpy as np

from controller.support import Side, SupportRegion
from controller.types import Command, Estimate, Phase
from tools.plants.disturbances import Pushes, ZmpDisturbances


HEIGHT_TIME_CONSTANT = 0.08  # [s]


class PointMassPlant:
    """The COM-ZMP model behind the plant interface (tools.plants.base.Plant)."""

    trace_signals: dict[str, int] = {}

    def __init__(self, p_com, p_left, p_right, mass: float, sole, dt: float, terrain, disturbances=(),
                 seed: int = 0, gravity: float = 9.8):
        self.dt = dt
        self.mass = mass
        self.sole = sole
        self.terrain = terrain
        self.gravity = gravity
        self.p_com = np.array(p_com, dtype=float)
        self.v_com = np.zeros(3)
        self.a_com = np.zeros(3)
        self.p_foot = {Side.LEFT: np.array(p_left, dtype=float), Side.RIGHT: np.array(p_right, dtype=float)}
        self.v_foot = {Side.LEFT: np.zeros(3), Side.RIGHT: np.zeros(3)}
        self.yaw_foot = {Side.LEFT: 0.0, Side.RIGHT: 0.0}  # [rad] the swing foot follows the tractor's heading
        self.contact = {Side.LEFT: True, Side.RIGHT: True}
        self.com_height = self.p_com[2] - max(p_left[2], p_right[2])  # [m] over the support ground
        self.zmp_disturbances = ZmpDisturbances(disturbances, seed, dt)
        self.pushes = Pushes(disturbances, dt)
        if self.pushes.bodies - {None}:
            raise ValueError(f"the point mass has no bodies to push: {sorted(self.pushes.bodies - {None})}")
        self.zmp_actual = np.array([self.p_com[0], self.p_com[1], 0.0])
        self.force = np.zeros(3)
        self.stage_ns: dict[str, int] = {}
        self._command: Command | None = None
        self._point_on_sole = 0.0 <= sole.heel_to_point <= sole.length  # the foot point lies in its sole

    def start(self) -> None:
        """The scenario's initial state is the state at tick 0: nothing to settle."""

    def read(self) -> Estimate:
        return Estimate(self.p_com.copy(), self.v_com.copy(),
                        {s: p.copy() for s, p in self.p_foot.items()},
                        {s: v.copy() for s, v in self.v_foot.items()},
                        dict(self.contact), a_world_com=self.a_com.copy(), p_world_cop=self.zmp_actual.copy(),
                        yaw_world_foot=dict(self.yaw_foot))

    def support(self) -> SupportRegion:
        down = [s for s in self.p_foot if self.contact[s]]
        return SupportRegion.of_soles(self.sole, [self.p_foot[s] for s in down], [self.yaw_foot[s] for s in down])

    def write(self, k: int, command: Command, est: Estimate) -> None:
        self._command = command

    def step(self, k: int) -> None:
        """Advance one tick [k dt, (k+1) dt) under the last command (plain floats on the x-y state: the same
        arithmetic as on 2-vectors, without numpy's per-call cost)."""
        command = self._command
        self._move_feet(command)
        support = self.support()
        dx, dy = self.zmp_disturbances.at(k).tolist() if self.zmp_disturbances else (0.0, 0.0)
        zmp = support.closest_point(np.array([float(command.zmp[0]) + dx, float(command.zmp[1]) + dy]))
        zx, zy = zmp.tolist()
        left, right = self.p_foot[Side.LEFT], self.p_foot[Side.RIGHT]
        if self.contact[Side.LEFT] and self.contact[Side.RIGHT]:
            ground = max(float(left[2]), float(right[2]))
        else:
            ground = float(left[2]) if self.contact[Side.LEFT] else float(right[2])
        px, py, pz = self.p_com.tolist()
        vx, vy, vz = self.v_com.tolist()
        zeta = math.sqrt(self.gravity / (pz - ground))  # eq. 3, over the support ground
        if self.pushes.pushes:
            self.force = self.pushes.at(k).get(None, np.zeros(3))
            fx, fy = float(self.force[0]), float(self.force[1])
        else:
            fx = fy = 0.0
        shift = self.mass * zeta * zeta
        ex, ey = zx - fx / shift, zy - fy / shift  # the effective ZMP of COM-ZMP dynamics plus the push
        c, s = math.cosh(zeta * self.dt), math.sinh(zeta * self.dt)
        k_v, k_p = s / zeta, zeta * s
        dx, dy = px - ex, py - ey
        px, py = ex + dx * c + vx * k_v, ey + dy * c + vy * k_v
        self.p_com[0], self.p_com[1] = px, py
        self.v_com[0], self.v_com[1] = dx * k_p + vx * c, dy * k_p + vy * c
        zz = zeta * zeta
        self.a_com[0], self.a_com[1] = zz * (px - ex), zz * (py - ey)
        # The COM height follows the ground under the support feet, critically damped (time constant
        # HEIGHT_TIME_CONSTANT), so that zeta changes smoothly on stairs.
        w = 1.0 / HEIGHT_TIME_CONSTANT
        e = pz - (ground + self.com_height)
        e_rate = vz
        decay = math.exp(-w * self.dt)
        self.p_com[2] = ground + self.com_height + (e + (e_rate + w * e) * self.dt) * decay
        self.v_com[2] = (e_rate - w * (e_rate + w * e) * self.dt) * decay
        self.zmp_actual = np.array([zx, zy, ground])

    def _move_feet(self, command: Command) -> None:
        swing = command.swing_side if command.phase is Phase.SINGLE_SUPPORT else None
        for side in (Side.LEFT, Side.RIGHT):
            if side is swing:
                self.contact[side] = False
                self.p_foot[side] = np.array(command.swing_p_ref, dtype=float)
                self.v_foot[side] = np.array(command.swing_v_ref, dtype=float)
                if command.swing_yaw_ref is not None:
                    self.yaw_foot[side] = float(command.swing_yaw_ref)
            elif not self.contact[side]:  # put down where it is
                p = self.p_foot[side]
                p[2] = float(self.terrain.height_at(p[0]))
                self.v_foot[side] = np.zeros(3)
                self.contact[side] = True

    def fell(self) -> str | None:
        """A fall reason, or None: a non-finite state, or the COM leaning past 45 deg off its support."""
        if not math.isfinite(float(self.p_com.sum()) + float(self.v_com.sum())):
            return "non-finite state"
        # The support polygon holds every support foot point: the COM within com_height of one cannot lean
        # further than that (the exact distance is needed only beyond).
        px, py = float(self.p_com[0]), float(self.p_com[1])
        for side in (Side.LEFT, Side.RIGHT) if self._point_on_sole else ():
            foot = self.p_foot[side]
            if self.contact[side] and math.hypot(px - float(foot[0]), py - float(foot[1])) <= self.com_height:
                return None
        lean = self.support().signed_distance(self.p_com[:2])
        if lean > self.com_height:
            return f"COM {lean:.2f} m outside the support region (more than its height)"
        return None

    def record(self, trace) -> None:
        """No signals besides the common ones."""

    def observations(self) -> list[tuple]:
        return []

    def summary(self, trace) -> dict:
        return {}

    def close(self) -> None:
        pass
