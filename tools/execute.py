"""Running one scenario to its output files, shared by the command line (`footguided run`, `paper`) and the
sweep's workers: summary.json, loci.png and recording.rrd, written also after a fall or an interruption."""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import time
from pathlib import Path

from tools.scenario import check_output_dir, run_length_limit

PROGRESS_AFTER = 2.0  # [s] of wall time before a run shows its progress bar


class BadInput(Exception):
    """Bad input found after the scenario file was read (an argument): its message is the one stderr line."""


def progress(quiet: bool, label: str):
    """(update(k, capacity), close()) of a tqdm bar on stderr that appears once a run has taken a few seconds;
    (None, None) with --quiet or when stderr is no tty."""
    if quiet or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    started = time.monotonic()
    state = {"bar": None}

    def update(k: int, capacity: int) -> None:
        bar = state["bar"]
        if bar is None:
            if time.monotonic() - started < PROGRESS_AFTER:
                return
            bar = state["bar"] = tqdm(total=capacity, initial=k, desc=label, unit="tick", file=sys.stderr,
                                      leave=False, dynamic_ncols=True)
        bar.total = capacity
        bar.update(k - bar.n)

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    return update, close


class Signals:
    """SIGINT / SIGTERM set the stop request (the loop stops at the current tick) instead of raising."""

    def __init__(self, stop):
        self.stop = stop
        self.saved = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.saved[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.stop.reason = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, handler in self.saved.items():
            signal.signal(sig, handler)
        return False


def execute(sc, out: Path, planner: str | None = None, seed: int = 0, duration: float | None = None,
            recording: bool = True, quiet: bool = True, viewer: bool = False, live=None, stop=None,
            signals: bool = True):
    """Run a scenario and write summary.json, loci.png and recording.rrd in `out` (also after a fall or an
    interruption); returns (result, summary). live: extra rerun sinks (a viewer to stream to); signals: SIGINT
    and SIGTERM stop the run at the current tick (off in a sweep's workers: the sweep decides)."""
    from tools import figures, summary as summ
    from tools.loop import StopRequest, build, run

    planner = planner if planner is not None else sc.planner
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise BadInput(f"--duration: must be a finite number of seconds > 0 (got {duration!r})")
    if duration is not None and duration > run_length_limit(sc.dt):
        raise BadInput(f"--duration: must be <= {run_length_limit(sc.dt):g} s at dt = {sc.dt:g} s (got {duration!r})")
    check_output_dir(out)
    setup = build(sc, planner, seed, duration, viewer)
    rec = None
    sinks = []
    if recording or live:
        from tools import recording as rec_module

        sinks = ([rec_module.rr.FileSink(str(out / "recording.rrd"))] if recording else []) + list(live or [])
        robot = None
        if not sc.is_point_mass:
            from tools.full_body_recording import RobotEntities

            robot = RobotEntities(setup.plant.model, setup.plant.bodies)
        rec = rec_module.Recording(sinks, f"{sc.name}-{planner}-{seed}", sc.terrain, setup.walker.params.sole, robot)
    update, close = progress(quiet, sc.name)
    stop = stop if stop is not None else StopRequest()
    try:
        with Signals(stop) if signals else contextlib.nullcontext():
            result = run(setup, update, rec, stop)
    finally:
        setup.plant.close()
        if close is not None:
            close()
    summary = summ.summarise(result)
    summ.write(summary, out / "summary.json")
    if result.scenario.terrain.kind == "flat":
        figures.loci_figure(result, out / "loci.png")
    else:
        figures.terrain_figure(result, out / "loci.png")
    if rec is not None:
        rec.close(result)
    return result, summary
