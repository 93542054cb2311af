"""Per-tick signals of a run, kept in preallocated arrays (for the recording, the figures and the summary).

All signals share one (capacity, width) table, one row a tick: `data[name]` is a column block of it (a view),
so that a plant writes a whole row of its signals at once (`row_slice`) instead of one write a signal.
"""

from __future__ import annotations

import numpy as np

from controller.support import Side

# name -> width of the per-tick row (tools.loop.trace_tick writes them in this order)
SIGNALS = {
    "com": 3, "com_vel": 3, "cp": 2, "zmp_desired": 3, "zmp_actual": 3, "com_acc_desired": 3,
    "left_foot": 3, "right_foot": 3, "swing_ref": 3, "tractor": 3, "zeta": 1, "remaining_time": 1,
    "zmp_outside": 1, "phase": 1, "swing": 1, "foot_yaw": 2,  # [rad] left, right
}


class Trace:
    """Rows 0 .. n-1 are ticks 0 .. n-1; `extra` holds plant-specific signals (full body: COP per foot...)."""

    def __init__(self, capacity: int, dt: float, extra: dict[str, int] | None = None):
        self.dt = dt
        self.n = 0
        self.widths = dict(SIGNALS, **(extra or {}))
        self.table = np.full((capacity, sum(self.widths.values())), np.nan)
        self.columns: dict[str, tuple[int, int]] = {}
        start = 0
        for name, w in self.widths.items():
            self.columns[name] = (start, start + w)
            start += w
        self.data = {name: self.table[:, a:b] for name, (a, b) in self.columns.items()}
        self.regions: list = []  # support regions of the rows whose zmp_outside is still to be filled

    def row_slice(self, first: str, last: str) -> slice:
        """The table columns from signal `first` to signal `last` (both included, in `widths` order)."""
        return slice(self.columns[first][0], self.columns[last][1])

    def row(self, name: str) -> np.ndarray:
        return self.data[name][self.n]

    def put(self, name: str, value) -> None:
        self.data[name][self.n] = value

    def advance(self) -> None:
        self.n += 1

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name][: self.n]

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.n) * self.dt

    def foot(self, side: Side) -> np.ndarray:
        return self[f"{side.value}_foot"]
