"""A complementary filter on the measured COM position (plain numpy).

The foot-guided law runs on the measured COM state, and its gain grows as 1 / (2 zeta T) toward landing: white
noise on the measured COM position becomes centimetres of ZMP demand. The filter integrates the measured COM
velocity and corrects the integral toward the measured position at `rate`:

    p_hat' = v_meas + rate (p_meas - p_hat)

Position noise is low-passed at `rate` [1/s]; without noise p_hat follows p_meas to O(a dt / rate) (the
velocity is the position's derivative), so the nominal walk is not delayed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from controller.types import Estimate


class ComFilter:
    def __init__(self, rate: float, dt: float):
        if not rate > 0.0:
            raise ValueError(f"rate must be > 0 1/s (got {rate!r})")
        self.gain = min(rate * dt, 1.0)
        self.dt = dt
        self.p_hat: np.ndarray | None = None

    def __call__(self, est: Estimate) -> Estimate:
        p, v = est.p_world_com, est.v_world_com
        if self.p_hat is None:
            self.p_hat = p.copy()
        else:
            self.p_hat = self.p_hat + v * self.dt
            self.p_hat += self.gain * (p - self.p_hat)
        return dataclasses.replace(est, p_world_com=self.p_hat.copy())
