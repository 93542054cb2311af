"""The run's rerun recording: written to a .rrd file, streamed live to a viewer, or both, while the run goes on.

`Recording` is the loop's observer: every `tools.loop.CHUNK` ticks it sends the new trace rows as columns
(`rr.send_columns`, ~2 us a tick), never one `rr.log` per entity per tick (~58 us a call). Static data (the
terrain, the robot's meshes) goes out once at the start, the whole loci at the end. Timeline `sim_time` [s]
counts from the plan start. Sinks: a `rr.FileSink` (the .rrd), a `rr.GrpcSink` (a running viewer: `--connect`,
`--spawn`), a `rr.GrpcServerSink` (`--serve-web`).

Entities: world/terrain (static), world/com, world/capture_point, world/zmp/desired, world/zmp/actual,
world/feet/{left,right} (sole boxes, turned by the feet's headings), world/support (polygon, at phase changes), world/tractor/path (at each
lift-off), world/tractor/point, world/swing_ref, world/loci/* (whole paths, static, at the end),
world/plan/footholds (online allocation: the footholds decided so far), events (text log),
plots/{x,y}/* and plots/remaining_time (time series); a full-body plant adds its own
(tools.full_body_recording).
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from controller.support import Side, SupportRegion
from controller.types import EventKind, Phase

TIMELINE = "sim_time"
APPLICATION_ID = "footguided"
COLORS = {"com": [230, 80, 60], "capture_point": [240, 180, 30], "zmp_desired": [40, 120, 230],
          "zmp_actual": [40, 200, 120], "left": [200, 60, 200], "right": [60, 200, 200],
          "tractor": [250, 130, 0], "support": [120, 120, 255], "swing_ref": [250, 220, 120]}
EVENT_LEVELS = {EventKind.EXTENSION: "WARN", EventKind.EXTENSION_FAILED: "ERROR", EventKind.FALL: "ERROR",
                EventKind.EDGE_CONTACT: "WARN", EventKind.LANDING_MODIFIED: "WARN", EventKind.INTERRUPTED: "WARN",
                EventKind.LIFT_OFF_OVERDUE: "WARN", EventKind.LIFT_OFF_SATURATED: "WARN",
                EventKind.DOUBLE_SUPPORT_HELD: "WARN"}
# name, trace signal, colour, radius [m]
POINTS = (("world/com", "com", "com", 0.01), ("world/capture_point", None, "capture_point", 0.006),
          ("world/zmp/desired", "zmp_desired", "zmp_desired", 0.006),
          ("world/zmp/actual", "zmp_actual", "zmp_actual", 0.004),
          ("world/tractor/point", "tractor", "tractor", 0.008), ("world/swing_ref", "swing_ref", "swing_ref", 0.004))
SERIES = (("com", "com", "COM"), ("capture_point", "cp", "CP"), ("zmp_desired", "zmp_desired", "desired ZMP"),
          ("zmp_actual", "zmp_actual", "actual ZMP"))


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


def _polygon(xy: np.ndarray, z: float) -> np.ndarray:
    closed = np.vstack([xy, xy[:1]])
    return np.column_stack([closed, np.full(len(closed), z + 1e-3)])


class Recording:
    """A recording of one run. sinks: rerun sinks (rr.FileSink(path), rr.GrpcSink(url), ...); sole: the
    SoleShape drawn as the feet; robot: a tools.full_body_recording.RobotEntities or None."""

    def __init__(self, sinks: list, recording_id: str, terrain, sole, robot=None):
        self.stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        self.stream.set_sinks(*sinks, default_blueprint=blueprint())
        self.sole = sole
        self.robot = robot
        self._rows = 0  # trace rows sent
        self._events = 0  # walker events sent
        self._footholds: list = []
        self._support_key = None
        rec = self.stream
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _terrain(rec, terrain)
        for path, _, color, radius in POINTS:
            rec.log(path, rr.Points3D.from_fields(colors=[COLORS[color]], radii=[radius]), static=True)
        for side in Side:
            rec.log(f"world/feet/{side.value}", rr.Boxes3D.from_fields(
                half_sizes=[[0.5 * sole.length, 0.5 * sole.width, 0.002]], colors=[COLORS[side.value]]),
                static=True)
        for axis in ("x", "y"):
            for name, _, label in SERIES:
                rec.log(f"plots/{axis}/{name}", rr.SeriesLines(names=[f"{label} {axis}"], colors=[COLORS[name]]),
                        static=True)
        rec.log("plots/remaining_time", rr.SeriesLines(names=["T"], colors=[COLORS["tractor"]]), static=True)
        if robot is not None:
            robot.begin(rec)

    def __call__(self, trace, walker) -> None:
        """The loop's observer: send what is new since the last call."""
        self._send_rows(trace)
        self._send_events(walker, trace.dt)

    def close(self, result) -> None:
        """The last rows and events, the whole loci (static); then the file footer / the stream's end."""
        tr, rec = result.trace, self.stream
        self._send_rows(tr)
        self._send_events(result.walker, tr.dt)
        for name, signal, color in (("com", "com", "com"), ("zmp_desired", "zmp_desired", "zmp_desired"),
                                    ("zmp_actual", "zmp_actual", "zmp_actual"),
                                    ("left_foot", "left_foot", "left"), ("right_foot", "right_foot", "right")):
            if tr.n:
                rec.log(f"world/loci/{name}", rr.LineStrips3D([tr[signal]], colors=[COLORS[color]], radii=[0.002]),
                       static=True)
        self.stream.flush()
        self.stream.disconnect()

    # ---- per-tick columns -------------------------------------------------------------------------
    def _send_rows(self, trace) -> None:
        a, b = self._rows, trace.n
        if b <= a:
            return
        d, rec = trace.data, self.stream
        t = np.arange(a, b) * trace.dt
        for path, signal, _, _ in POINTS:
            xyz = d[signal][a:b] if signal is not None else np.column_stack([d["cp"][a:b], d["zmp_desired"][a:b, 2]])
            _points(rec, path, t, xyz)
        offset = 0.5 * (self.sole.toe_from_point - self.sole.heel_to_point)  # box centre ahead of the foot point
        for i, side in enumerate(Side):
            yaw = np.nan_to_num(d["foot_yaw"][a:b, i])
            center = d[f"{side.value}_foot"][a:b].copy()
            center[:, 0] += offset * np.cos(yaw)
            center[:, 1] += offset * np.sin(yaw)
            center[:, 2] += 0.002
            quat_xyzw = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(0.5 * yaw), np.cos(0.5 * yaw)])
            rec.send_columns(f"world/feet/{side.value}", indexes=_index(t),
                             columns=rr.Boxes3D.columns(centers=center, quaternions=quat_xyzw))
        for axis, i in (("x", 0), ("y", 1)):
            for name, signal, _ in SERIES:
                rec.send_columns(f"plots/{axis}/{name}", indexes=_index(t),
                                columns=rr.Scalars.columns(scalars=d[signal][a:b, i]))
        rec.send_columns("plots/remaining_time", indexes=_index(t),
                        columns=rr.Scalars.columns(scalars=d["remaining_time"][a:b, 0]))
        self._support_changes(trace, a, b)
        if self.robot is not None:
            self.robot.send(trace, a, b)
        self._rows = b

    def _support_changes(self, trace, a: int, b: int) -> None:
        """The support polygon, logged whenever the phase or the swing foot changes (a handful of rr.log calls)."""
        d, rec = trace.data, self.stream
        single = Phase.SINGLE_SUPPORT.index
        key = d["phase"][a:b, 0] * 3.0 + d["swing"][a:b, 0]
        previous = np.concatenate([[self._support_key if self._support_key is not None else -10.0], key[:-1]])
        for i in np.flatnonzero(key != previous):
            k = a + int(i)
            feet = {Side.LEFT: d["left_foot"][k], Side.RIGHT: d["right_foot"][k]}
            yaw = {Side.LEFT: float(np.nan_to_num(d["foot_yaw"][k, 0])), Side.RIGHT: float(np.nan_to_num(d["foot_yaw"][k, 1]))}
            swing = int(d["swing"][k, 0])
            down = [s for j, s in enumerate((Side.LEFT, Side.RIGHT)) if not (d["phase"][k, 0] == single and swing == j)]
            region = SupportRegion.of_soles(self.sole, [feet[s] for s in down], [yaw[s] for s in down])
            z = float(np.mean([feet[s][2] for s in down]))
            rec.set_time(TIMELINE, duration=k * trace.dt)
            rec.log("world/support", rr.LineStrips3D([_polygon(region.vertices, z)], colors=[COLORS["support"]],
                                                    radii=[0.002]))
        self._support_key = float(key[-1])

    def _send_events(self, walker, dt: float) -> None:
        events, rec = walker.events[self._events:], self.stream
        for e in events:
            rec.set_time(TIMELINE, duration=e.tick * dt)
            rec.log("events", rr.TextLog(e.text, level=EVENT_LEVELS.get(e.kind, "INFO")))
            if e.kind is EventKind.LIFT_OFF and e.data.get("path") is not None:
                rec.log("world/tractor/path", rr.LineStrips3D([e.data["path"]], colors=[COLORS["tractor"]],
                                                             radii=[0.002]))
            elif e.kind is EventKind.LANDING:
                rec.log("world/tractor/path", rr.Clear(recursive=False))
            elif e.kind is EventKind.FOOTSTEP:  # online allocation: the footholds decided so far
                self._footholds.append(e.data["at"])
                rec.log("world/plan/footholds", rr.Points3D(self._footholds, colors=[COLORS["support"]], radii=[0.012]))
        self._events += len(events)


def _index(times: np.ndarray) -> list:
    return [rr.TimeColumn(TIMELINE, duration=times)]


def _points(rec, path: str, times: np.ndarray, xyz: np.ndarray) -> None:
    valid = np.all(np.isfinite(xyz), axis=1)
    if valid.any():
        rec.send_columns(path, indexes=_index(times[valid]), columns=rr.Points3D.columns(positions=xyz[valid]))


def _terrain(rec, terrain) -> None:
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
        rec.log("world/terrain", rr.Boxes3D(centers=centers, half_sizes=halves, colors=[[150, 150, 160]],
                                           fill_mode="solid"), static=True)


def sinks(path=None, connect: str | None = None, spawn: bool = False, serve_web: bool = False) -> list:
    """The rerun sinks of a run: the .rrd file (path), a running viewer (connect: its URL, "" for rerun's
    default), a viewer started now (spawn), a web viewer served from this process (serve_web)."""
    out = []
    if path is not None:
        out.append(rr.FileSink(str(path)))
    if spawn:
        rr.spawn(connect=False)  # a viewer process listening on rerun's default port
        out.append(rr.GrpcSink())
    if connect is not None:
        out.append(rr.GrpcSink(connect or None))
    if serve_web:
        server = rr.GrpcServerSink()
        out.append(server)
        rr.serve_web_viewer(connect_to=server.get_uri() if hasattr(server, "get_uri") else None)
    return out
