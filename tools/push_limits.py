"""`footguided push-limits`: how large a push toward the stance side the step under way can still catch.

The scenario is walked without its pushes (other disturbances kept). At each onset the capture point's distance
to the stance sole's outer edge (in that foot's frame) gives, through `controller.landing.outward_impulse_limit`,
the largest push of `--push-duration` toward the stance side after which a landing of the swing foot can still
catch the capture point without crossing the legs. Above it only a second step (the stance foot stepping out
once the swing foot is down, the capture point diverging outward all the while), a crossover step or angular
momentum can: a survival map's cells above it are beyond a one-step catch, whatever the controller. In double
support the step checked is the one to come: its swing foot lifts and the other foot, the last to land, is its
stance. The walker keeps that order; lifting the stance foot instead would need the ZMP under the other foot,
which drives the capture point outward faster still. No limit is given once the plan is done (settling) or for a
push that outlasts the single support (the support changes under it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.landing import outward_impulse_limit
from controller.types import PHASES, Phase
from tools.execute import BadInput, Signals

MAX_ONSET = 3600.0  # [s] the longest scenario run
MAX_PUSH_DURATION = 2.0  # [s]


def parse_onsets(text: str) -> list[float]:
    """'1.25,1.55' -> [1.25, 1.55] [s]: each finite, in [0, MAX_ONSET] (BadInput naming --onsets otherwise)."""
    items = text.split(",")
    try:
        onsets = [float(v) for v in items]
    except ValueError:
        onsets = []
    if not onsets or not all(math.isfinite(t) and 0.0 <= t <= MAX_ONSET for t in onsets):
        raise BadInput(f"--onsets: must be comma-separated times in [0, {MAX_ONSET:g}] s (got {text!r})")
    return onsets


def walk_mass(result) -> float:
    """[kg] the walking model's mass."""
    sc = result.scenario
    return sc.initial.mass if sc.is_point_mass else float(np.sum(result.plant.model.body_mass))


def limits(result, onsets: list[float], push_duration: float) -> list[dict]:
    """One row per onset [s] of a run's trace: phase, stance side, zeta [1/s], margin [m] of the capture point
    inside the stance sole's outer edge, the largest stance-side impulse [N s] the step under way (in double
    support: the step to come) can catch, and why there is none (`why`: settling, no step following, the push
    outlasting the single support, past the run)."""
    sc, tr = result.scenario, result.trace
    mass = walk_mass(result)
    half_width = 0.5 * result.walker.params.sole.width
    single = tr["phase"][:tr.n, 0] == Phase.SINGLE_SUPPORT.index
    rows = []
    for t in onsets:
        k = int(round(t / sc.dt))
        row = {"onset": t, "phase": None, "stance": None, "zeta": None, "margin": None, "impulse": None, "why": None}
        rows.append(row)
        if k >= tr.n:
            row["why"] = "after the fall" if result.fall_reason is not None else "after the run"
            continue
        phase = PHASES[int(tr["phase"][k, 0])]
        row["phase"] = phase.value
        if phase is Phase.SETTLE:
            row["why"] = "settling"
            continue
        swing = tr["swing"][k:tr.n, 0]
        # in double support the step to come: its swing foot lifts, the other one (the last to land) pivots
        start = 0 if phase is Phase.SINGLE_SUPPORT else _first(single[k:])
        if start is None or swing[start] != swing[0]:
            row["why"] = "no step follows"
            continue
        ends = _first(~single[k + start:] | (swing[start:] != swing[0]))  # a landing, or the next swing (no DS)
        end = tr.n if ends is None else k + start + ends
        if k + int(round(push_duration / sc.dt)) > end:
            row["why"] = "the push outlasts the single support"
            continue
        stance_left = int(tr["swing"][k, 0]) == 1  # the swing foot is the right one
        foot = tr["left_foot"][k] if stance_left else tr["right_foot"][k]
        yaw = float(tr["foot_yaw"][k, 0 if stance_left else 1])
        d = tr["cp"][k] - foot[:2]
        lateral = -math.sin(yaw) * float(d[0]) + math.cos(yaw) * float(d[1])  # in the stance foot's frame
        margin = half_width - (lateral if stance_left else -lateral)
        zeta = float(tr["zeta"][k, 0])
        row.update(stance="left" if stance_left else "right", zeta=zeta, margin=margin,
                   impulse=outward_impulse_limit(margin, zeta, mass, push_duration))
    return rows


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if len(hits) else None


_OUTCOME = {"completed": "completed", "fell": "fell", "interrupted": "was interrupted",
            "duration": "ran out of time", "not_completed": "did not complete"}


def cmd_push_limits(args) -> int:
    """Walk the scenario without its pushes and print the rows of `limits`; exit 0 if the walk completed, 1 if
    not, 130 if interrupted."""
    from tools.loop import StopRequest, run_scenario
    from tools.scenario import load

    onsets = parse_onsets(args.onsets)
    d = args.push_duration
    if not (math.isfinite(d) and 0.0 < d <= MAX_PUSH_DURATION):
        raise BadInput(f"--push-duration: must be a number of seconds in (0, {MAX_PUSH_DURATION:g}] (got {d})")
    sc = load(args.scenario)
    sc = dataclasses.replace(sc, disturbances=tuple(x for x in sc.disturbances if x.kind != "push"))
    stop = StopRequest()
    with Signals(stop):
        result = run_scenario(sc, planner=sc.planner, seed=args.seed, stop=stop)
    outcome = _OUTCOME.get(result.stop_reason, result.stop_reason)
    if result.fall_reason is not None:
        outcome += f" ({result.fall_reason})"
    print(f"{sc.name} [{sc.planner}], robot mass {walk_mass(result):.1f} kg, pushes of {d:g} s toward the stance "
          f"foot's side; the walk without pushes {outcome}")
    print(f"{'onset [s]':>9s}  {'phase':14s}  {'toward':6s}  {'zeta [1/s]':>10s}  {'CP to outer edge [mm]':>21s}  "
          f"{'largest impulse [N s]':>21s}")
    for r in limits(result, onsets, d):
        if r["impulse"] is None:
            print(f"{r['onset']:9.3f}  {r['phase'] or '-':14s}  {'-':6s}  {'-':>10s}  {'-':>21s}  {'-':>21s}  "
                  f"({r['why']})")
        else:
            print(f"{r['onset']:9.3f}  {r['phase']:14s}  {r['stance']:6s}  {r['zeta']:10.3f}  "
                  f"{1e3 * r['margin']:21.1f}  {r['impulse']:21.1f}")
    if result.stop_reason == "interrupted":
        return 130
    return 0 if result.completed else 1
