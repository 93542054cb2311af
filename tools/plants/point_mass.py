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
        """Advance one tick [k dt, (k+1) dt) under the last command."""
        command = self._command
        self._move_feet(command)
        support = self.support()
        zmp = support.closest_point(command.zmp[:2] + self.zmp_disturbances.at(k))
        ground = max(p[2] for s, p in self.p_foot.items() if self.contact[s])
        zeta = math.sqrt(self.gravity / (self.p_com[2] - ground))  # eq. 3, over the support ground
        self.force = self.pushes.at(k).get(None, np.zeros(3))
        zmp_effective = zmp - self.force[:2] / (self.mass * zeta * zeta)
        c, s = math.cosh(zeta * self.dt), math.sinh(zeta * self.dt)
        dx = self.p_com[:2] - zmp_effective
        v = self.v_com[:2]
        self.p_com[:2] = zmp_effective + dx * c + v * (s / zeta)
        self.v_com[:2] = dx * (zeta * s) + v * c
        self.a_com[:2] = zeta * zeta * (self.p_com[:2] - zmp_effective)
        # The COM height follows the ground under the support feet, critically damped (time constant
        # HEIGHT_TIME_CONSTANT), so that zeta changes smoothly on stairs.
        w = 1.0 / HEIGHT_TIME_CONSTANT
        e = self.p_com[2] - (ground + self.com_height)
        e_rate = self.v_com[2]
        decay = math.exp(-w * self.dt)
        self.p_com[2] = ground + self.com_height + (e + (e_rate + w * e) * self.dt) * decay
        self.v_com[2] = (e_rate - w * (e_rate + w * e) * self.dt) * decay
        self.zmp_actual = np.array([zmp[0], zmp[1], ground])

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
        if not (np.all(np.isfinite(self.p_com)) and np.all(np.isfinite(self.v_com))):
            return "non-finite state"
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
