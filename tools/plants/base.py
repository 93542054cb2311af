"""The plant interface: what the one tick loop (tools.loop) needs of anything it walks, in the manner of upkie's
backends. A plant is read, written and stepped once a tick, in this order:

    estimate = plant.read()        the measured state at the start of tick k
    plant.write(k, command, est)   the walker's command for the tick, computed from `est` (a full-body plant
                                   runs its whole-body controller here: IK, feed-forward, joint targets)
    plant.step(k)                  physics over [k dt, (k + 1) dt)
    plant.record(trace)            its own per-tick signals into the trace row (besides the common ones)
    plant.fell()                   a fall reason, or None

Before tick 0, `start()` brings it to its initial state.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from controller.types import Command, Estimate


class Plant(Protocol):
    dt: float  # [s] one tick
    trace_signals: dict[str, int]  # its own per-tick signals: name -> row width
    zmp_actual: np.ndarray  # (3,) [m] the actual ZMP (measured centre of pressure) of the last tick
    stage_ns: dict[str, int]  # its own breakdown of the last write [ns] (e.g. ik, feedforward)

    def start(self) -> None:
        """Bring the plant to its state at tick 0 (a full-body robot settles on its standing pose)."""

    def read(self) -> Estimate:
        """The measured state at the start of the tick."""

    def write(self, k: int, command: Command, est: Estimate) -> None:
        """The command of tick k, computed from the estimate `est` (what the controller saw); raises
        controller.types.ControllerError when it cannot be carried out."""

    def step(self, k: int) -> None:
        """Integrate the tick k."""

    def record(self, trace) -> None:
        """Write its `trace_signals` into the current trace row."""

    def observations(self) -> list[tuple]:
        """Events it saw since the last call: (controller.types.EventKind, data dict) pairs."""

    def fell(self) -> str | None:
        """A fall reason (plain text), or None."""

    def summary(self, trace) -> dict:
        """Its own entries of summary.json."""

    def close(self) -> None:
        """Release what it holds (viewer windows)."""
