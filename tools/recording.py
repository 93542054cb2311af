"""The run's rerun recording (.rrd), written headless with a default blueprint.

Per-tick signals go out as columns (`rr.send_columns`, ~2 us a tick) from the run's `Trace`, not as one
`rr.log` per entity per tick (~58 us a call). Timeline `sim_time` [s] counts from the plan start.

Entities: world/terrain (static), world/com, world/capture_point, world/zmp/desired, world/zmp/actual,
world/feet/{left,right} (sole boxes, turned by the feet's headings), world/support (polygon, at phase changes),
world/tractor/path (at each lift-off), world/tractor/point, world/swing_ref, world/loci/* (whole paths, static),
world/plan/footholds (online allocation: the footholds decided so far), events (text log),
plots/{x,y}/* and plots/remaining_time (time series). Plants may add their own entities (`extra_logger`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from controller.support import Side, SupportRegion
from tools.run import RunResult

TIMELINE = "sim_time"
COLORS = {"com": [230, 80, 60], "capture_point": [240, 180, 30], "zmp_desired": [40, 120, 230],
          "zmp_actual": [40, 200, 120], "left": [200, 60, 200], "right": [60, 200, 200],
          "tractor": [250, 130, 0], "support": [120, 120, 255], "swing_ref": [250, 220, 120]}


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="World", origin="world"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="x [m]", origin="plots/x"),
                rrb.TimeSeriesView(name="y [m]", origin="plots/y"),
                rrb.TimeSeriesView(name="T remaining [s]", origin="plots/remaining_time"),
                rrb.TextLogView(name="Events", origin="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _index(times: np.ndarray) -> list:
    return [rr.TimeColumn(TIMELINE, duration=times)]


def _points(path: str, times: np.ndarray, xyz: np.ndarray, color, radius: float = 0.006) -> None:
    valid = np.all(np.isfinite(xyz), axis=1)
    if not valid.any():
        return
    rr.log(path, rr.Points3D.from_fields(colors=[color], radii=[radius]), static=True)
    rr.send_columns(path, indexes=_index(times[valid]), columns=rr.Points3D.columns(positions=xyz[valid]))


def _scalars(path: str, times: np.ndarray, values: np.ndarray, name: str, color) -> None:
    rr.log(path, rr.SeriesLines(names=[name], colors=[color]), static=True)
    rr.send_columns(path, indexes=_index(times), columns=rr.Scalars.columns(scalars=values))


def _polygon(xy: np.ndarray, z: float) -> np.ndarray:
    closed = np.vstack([xy, xy[:1]])
    return np.column_stack([closed, np.full(len(closed), z + 1e-3)])


def write(result: RunResult, path: Path, sole=None, extra_logger=None, application_id: str = "footguided") -> None:
    """Write the recording of `result` to `path`; sole: SoleShape for the sole boxes (point mass)."""
    rec = rr.RecordingStream(application_id, recording_id=f"{result.scenario.name}-{result.planner}-{result.seed}")
    rec.save(str(path), default_blueprint=blueprint())
    with rec:
        _write(result, sole, extra_logger)
    rec.flush()
    rec.disconnect()


def _write(result: RunResult, sole, extra_logger) -> None:
    sc, tr, w = result.scenario, result.trace, result.walker
    t = tr.time
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _terrain(sc.terrain)
    if tr.n == 0:
        return
    _points("world/com", t, tr["com"], COLORS["com"], 0.01)
    cp = np.column_stack([tr["cp"], tr["zmp_desired"][:, 2]])
    _points("world/capture_point", t, cp, COLORS["capture_point"])
    _points("world/zmp/desired", t, tr["zmp_desired"], COLORS["zmp_desired"])
    _points("world/zmp/actual", t, tr["zmp_actual"], COLORS["zmp_actual"], 0.004)
    _points("world/tractor/point", t, tr["tractor"], COLORS["tractor"], 0.008)
    _points("world/swing_ref", t, tr["swing_ref"], COLORS["swing_ref"], 0.004)
    for name, xyz, color in (("com", tr["com"], "com"), ("zmp_desired", tr["zmp_desired"], "zmp_desired"),
                             ("zmp_actual", tr["zmp_actual"], "zmp_actual"),
                             ("left_foot", tr["left_foot"], "left"), ("right_foot", tr["right_foot"], "right")):
        rr.log(f"world/loci/{name}", rr.LineStrips3D([xyz], colors=[COLORS[color]], radii=[0.002]), static=True)
    if sole is not None:
        for i, side in enumerate(Side):
            _soles(f"world/feet/{side.value}", t, tr.foot(side), _foot_yaw(tr, i), sole, COLORS[side.value])
    for axis, i in (("x", 0), ("y", 1)):
        _scalars(f"plots/{axis}/com", t, tr["com"][:, i], f"COM {axis}", COLORS["com"])
        _scalars(f"plots/{axis}/capture_point", t, tr["cp"][:, i], f"CP {axis}", COLORS["capture_point"])
        _scalars(f"plots/{axis}/zmp_desired", t, tr["zmp_desired"][:, i], f"desired ZMP {axis}", COLORS["zmp_desired"])
        _scalars(f"plots/{axis}/zmp_actual", t, tr["zmp_actual"][:, i], f"actual ZMP {axis}", COLORS["zmp_actual"])
    _scalars("plots/remaining_time", t, tr["remaining_time"][:, 0], "T", COLORS["tractor"])
    _support_changes(result)
    _events(result)
    if extra_logger is not None:
        extra_logger(result)


def _terrain(terrain) -> None:
    edges = list(terrain.edges_x())
    if terrain.kind == "flat" or not edges:
        return
    xs = [edges[0] - 1.0] + edges + [edges[-1] + 1.0]
    centers, halves = [], []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        h = float(terrain.height_at(0.5 * (x0 + x1)))
        if h > 1e-9:
            centers.append([0.5 * (x0 + x1), 0.0, 0.5 * h])
            halves.append([0.5 * (x1 - x0), 0.5 * terrain.width, 0.5 * h])
    if centers:
        rr.log("world/terrain", rr.Boxes3D(centers=centers, half_sizes=halves, colors=[[150, 150, 160]],
                                           fill_mode="solid"), static=True)


def _foot_yaw(tr, i: int) -> np.ndarray:
    """(n,) [rad] heading of foot i (0 left, 1 right); 0 where the trace has none."""
    if "foot_yaw" not in tr.data:
        return np.zeros(tr.n)
    return np.nan_to_num(tr["foot_yaw"][:, i])


def _soles(path: str, t: np.ndarray, foot: np.ndarray, yaw: np.ndarray, sole, color) -> None:
    """The sole boxes, turned about z by the foot's heading yaw (n,) [rad]."""
    center = foot.copy()
    offset = 0.5 * (sole.toe_from_point - sole.heel_to_point)  # box centre ahead of the foot point, foot frame
    center[:, 0] += offset * np.cos(yaw)
    center[:, 1] += offset * np.sin(yaw)
    center[:, 2] += 0.002
    quat_xyzw = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(0.5 * yaw), np.cos(0.5 * yaw)])
    rr.log(path, rr.Boxes3D.from_fields(half_sizes=[[0.5 * sole.length, 0.5 * sole.width, 0.002]],
                                        colors=[color]), static=True)
    rr.send_columns(path, indexes=_index(t), columns=rr.Boxes3D.columns(centers=center, quaternions=quat_xyzw))


def _support_changes(result: RunResult) -> None:
    """The support polygon, logged whenever the phase or a foot changes (a handful of rr.log calls)."""
    tr, w = result.trace, result.walker
    phase = tr["phase"][:, 0]
    key = phase * 3.0 + tr["swing"][:, 0]  # the support changes with the phase or the swing foot
    changes = np.flatnonzero(np.diff(key, prepend=-10.0) != 0.0)
    sole = w.params.sole
    for k in changes:
        feet = {Side.LEFT: tr["left_foot"][k], Side.RIGHT: tr["right_foot"][k]}
        yaw = {Side.LEFT: _foot_yaw(tr, 0)[k], Side.RIGHT: _foot_yaw(tr, 1)[k]}
        swing = int(tr["swing"][k, 0])
        down = [s for i, s in enumerate((Side.LEFT, Side.RIGHT)) if not (phase[k] == 1 and swing == i)]
        region = SupportRegion.of_soles(sole, [feet[s] for s in down], [yaw[s] for s in down])
        down = [feet[s] for s in down]
        z = float(np.mean([p[2] for p in down]))
        rr.set_time(TIMELINE, duration=k * tr.dt)
        rr.log("world/support", rr.LineStrips3D([_polygon(region.vertices, z)], colors=[COLORS["support"]],
                                                radii=[0.002]))


def _events(result: RunResult) -> None:
    dt = result.trace.dt
    levels = {"landing": "INFO", "lift_off": "INFO", "extension": "WARN", "extension_failed": "ERROR",
              "fall": "ERROR", "touchdown": "INFO", "edge_contact": "WARN"}
    paths = []
    for e in result.walker.events:
        rr.set_time(TIMELINE, duration=e.tick * dt)
        rr.log("events", rr.TextLog(e.text, level=levels.get(e.kind, "INFO")))
        if e.kind == "lift_off" and e.data.get("path") is not None:
            paths.append(e)
        elif e.kind == "landing":
            paths.append(e)
    decided = []  # online allocation: the footholds decided so far, shown as they are decided
    for e in result.walker.events:
        if e.kind == "footstep":
            decided.append(e.data["at"])
            rr.set_time(TIMELINE, duration=e.tick * dt)
            rr.log("world/plan/footholds", rr.Points3D(decided, colors=[COLORS["support"]], radii=[0.012]))
    for e in paths:  # the tractor's path from each lift-off to its landing
        rr.set_time(TIMELINE, duration=e.tick * dt)
        if e.kind == "landing":
            rr.log("world/tractor/path", rr.Clear(recursive=False))
        else:
            rr.log("world/tractor/path", rr.LineStrips3D([e.data["path"]], colors=[COLORS["tractor"]],
                                                         radii=[0.002]))
    if result.fall_reason is not None:
        rr.set_time(TIMELINE, duration=max(result.trace.n - 1, 0) * dt)
        rr.log("events", rr.TextLog(f"fell: {result.fall_reason}", level="ERROR"))
