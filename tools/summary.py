"""summary.json of a run (the core issue's contract; keys are kept exactly, more may be added)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from controller.types import EventKind
from tools.loop import RunResult

TIMING_KEYS = ("wall_time", "realtime_factor", "tick_us")


def _stats_us(ns: np.ndarray) -> dict:
    if len(ns) == 0:
        return {"median": None, "p99": None}
    us = ns / 1e3
    return {"median": round(float(np.median(us)), 2), "p99": round(float(np.percentile(us, 99)), 2)}


def _percentiles(values) -> dict:
    """p95 and max of a list of non-negative figures (None for an empty list)."""
    if not values:
        return {"p95": None, "max": None}
    return {"p95": float(f"{np.percentile(values, 95):.3e}"), "max": float(f"{max(values):.3e}")}


def _touchdown_speed(tr, foot, tick: int, window: int = 5) -> float:
    """[m/s] the landing foot's speed over the `window` ticks before its touchdown tick (traced foot points)."""
    if tick < window or tick >= tr.n:
        return 0.0
    p = tr.foot(foot)
    return float(np.linalg.norm(p[tick] - p[tick - window]) / (window * tr.dt))


def _vec(v) -> list[float]:
    return [round(float(x), 6) for x in v]


def summarise(r: RunResult) -> dict:
    sc, w, tr = r.scenario, r.walker, r.trace
    sim_time = tr.n * sc.dt
    landings = [{
        "foot": l.foot.value, "time": round(l.tick * sc.dt, 6), "step_duration": round(l.step_duration, 6),
        "planned": _vec(l.planned), "actual": _vec(l.actual),
        "error": float(f"{l.error:.3e}"), "cp_error": float(f"{l.cp_error:.3e}"),
    } for l in w.landings]
    # the law's own target (the landing point, or the periodic-gait capture point) vs the capture point at touchdown
    landing_events = [e for e in w.events if e.kind is EventKind.LANDING]
    cp_target = [e.data["cp_target_error"] for e in landing_events]
    # and at the end of the law's horizon (the scheduled landing tick; after the touchdown when it came first)
    cp_scheduled = [e.data["cp_target_error_scheduled"] for e in landing_events
                    if e.data["cp_target_error_scheduled"] is not None]
    for landing, err in zip(landings, cp_target):
        landing["cp_target_error"] = float(f"{err:.3e}")
    speeds = [_touchdown_speed(tr, l.foot, l.tick) for l in w.landings]
    events = [{"time": round(e.tick * sc.dt, 6), "kind": e.kind.value, "text": e.text} for e in w.events]
    final_com = tr["com"][-1] if tr.n else np.full(3, np.nan)
    zmp_err = np.linalg.norm(tr["zmp_desired"][:, :2] - tr["zmp_actual"][:, :2], axis=1) if tr.n else np.zeros(0)
    out = {
        "scenario": sc.name, "robot": sc.robot, "planner": r.planner, "seed": r.seed, "dt": sc.dt,
        "sim_time": round(sim_time, 6), "wall_time": round(r.wall_time, 3),
        "realtime_factor": round(sim_time / r.wall_time, 2) if r.wall_time > 0 else None,
        "completed": r.completed, "stop_reason": r.stop_reason,
        "fell": r.fall_reason is not None, "fall_reason": r.fall_reason,
        "steps_planned": len(w.steps), "steps_landed": len(w.landings),
        "landings": landings,
        "max_zmp_outside_support": float(f"{w.max_zmp_outside_support:.3e}"),
        "max_cp_error": max((l["cp_error"] for l in landings), default=None),
        "cp_target_error": _percentiles(cp_target),
        "cp_target_error_scheduled": _percentiles(cp_scheduled),
        "touchdown_speed": _percentiles(speeds),
        "final_com": _vec(final_com),
        "at_rest": r.at_rest, "final_cp_inside_support": r.final_cp_inside,
        "extensions": w.extension_count,
        "zmp_saturated_share": round(w.saturated_ticks / tr.n, 6) if tr.n else None,
        "landing_modifications": sum(e.kind is EventKind.LANDING_MODIFIED for e in w.events),
        "extension_failures": sum(e.kind is EventKind.EXTENSION_FAILED for e in w.events),  # steps: one event each
        "zmp_actual_vs_desired": {"mean": float(f"{zmp_err.mean():.3e}") if len(zmp_err) else None,
                                  "max": float(f"{zmp_err.max():.3e}") if len(zmp_err) else None},
        "events": events,
        "tick_us": {name: _stats_us(ns) for name, ns in r.stage_ns.items()},
    }
    out.update(r.extra)
    return out


def write(summary: dict, path: Path) -> None:
    path.write_text(json.dumps(summary, indent=2) + "\n")


def without_timings(summary: dict) -> dict:
    """The summary less wall-clock figures: identical for the same scenario and seed."""
    return {k: v for k, v in summary.items() if k not in TIMING_KEYS}
