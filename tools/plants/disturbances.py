"""The scenario's disturbances, tick by tick, for any plant (windows in whole ticks: `Disturbance.ticks`).

- `Sensors`: what the controller measures, between the plant and the walker: `sensor_noise` and `latency`,
      est_seen = sensors.measure(k, plant.read())
- `ZmpDisturbances`: `zmp_offset` and `zmp_noise`, a shift of the ZMP;
- `Pushes`: `push`, a force on a body for exactly its duration.

Noise is uniform in [-a, a] on each component, drawn every tick from a generator seeded by the disturbance's
`seed` (or the run's), whether or not the noise is active then: the same scenario and seed give the same run.
Latency hands the walker the (noisy) estimate of `ticks` ticks ago (the oldest one at the start).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from controller.types import Estimate


class Sensors:
    """disturbances: the scenario's (only `sensor_noise` and `latency` matter here); seed: the run's."""

    def __init__(self, disturbances, seed: int, dt: float):
        self.noise = next((d for d in disturbances if d.kind == "sensor_noise"), None)
        latency = next((d for d in disturbances if d.kind == "latency"), None)
        self.latency = latency.latency_ticks if latency is not None else 0
        self._window = self.noise.ticks(dt) if self.noise is not None else None
        self._rng = np.random.default_rng(self.noise.seed if self.noise is not None and self.noise.seed is not None
                                          else seed)
        self._past: collections.deque = collections.deque(maxlen=self.latency + 1)

    @property
    def active(self) -> bool:
        """False when the controller sees the plant's estimate as it is (no noise, no latency)."""
        return self.noise is not None or self.latency > 0

    def measure(self, k: int, est: Estimate) -> Estimate:
        if self.noise is not None:
            est = self._noisy(k, est)
        if self.latency == 0:
            return est
        self._past.append(est)
        return self._past[0]

    def _noisy(self, k: int, est: Estimate) -> Estimate:
        n = self.noise
        draw = self._rng.uniform(-1.0, 1.0, 8)  # drawn every tick: the stream does not depend on the window
        k0, k1 = self._window
        if not k0 <= k < k1:
            return est
        com = est.p_world_com.copy()
        vel = est.v_world_com.copy()
        com[:2] += n.com * draw[0:2]
        com[2] += n.com * draw[2]
        vel[:3] += n.com_velocity * draw[3:6]
        cop = est.p_world_cop
        if cop is not None:
            cop = cop.copy()
            cop[:2] += n.cop * draw[6:8]
        return dataclasses.replace(est, p_world_com=com, v_world_com=vel, p_world_cop=cop)


class ZmpDisturbances:
    """The scenario's `zmp_offset` and `zmp_noise`: a shift [m] (x-y) of the ZMP, per tick. On the point mass
    it moves the actual ZMP from the commanded one (the paper's Cases III and IV); on a full-body robot it moves
    the desired ZMP handed to the whole-body controller."""

    def __init__(self, disturbances, seed: int, dt: float):
        self.offsets = [(d.ticks(dt), np.asarray(d.offset, dtype=float)) for d in disturbances
                        if d.kind == "zmp_offset"]
        self.noises = [(d.ticks(dt), np.asarray(d.amplitude, dtype=float),
                        np.random.default_rng(d.seed if d.seed is not None else seed))
                       for d in disturbances if d.kind == "zmp_noise"]

    def __bool__(self) -> bool:
        return bool(self.offsets or self.noises)

    def at(self, k: int) -> np.ndarray:
        delta = np.zeros(2)
        for (k0, k1), offset in self.offsets:
            if k0 <= k < k1:
                delta += offset
        for (k0, k1), amplitude, rng in self.noises:
            draw = rng.uniform(-1.0, 1.0, 2)  # drawn every tick, used while active
            if k0 <= k < k1:
                delta += amplitude * draw
        return delta


class Pushes:
    """The scenario's pushes: the force [N] on each pushed body during tick k (exactly `duration` long)."""

    def __init__(self, disturbances, dt: float):
        self.pushes = [(d.ticks(dt), d.body, np.asarray(d.push_force, dtype=float)) for d in disturbances
                       if d.kind == "push"]

    @property
    def bodies(self) -> set:
        """The names of the pushed bodies (None: the robot's base)."""
        return {body for _, body, _ in self.pushes}

    def at(self, k: int) -> dict:
        """{body name or None: force (3,) [N]} of the pushes active during tick k."""
        out = {}
        for (k0, k1), body, force in self.pushes:
            if k0 <= k < k1:
                out[body] = out.get(body, 0.0) + force
        return out
