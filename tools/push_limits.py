"""`footguided push-limits`: where stepping stops being able to catch a push toward the stance side.

The scenario is walked as given (the push sweeps' base files push with zero impulse). At each onset the
capture point's distance to the stance sole's outer edge (in that foot's frame) gives, through
`controller.landing.outward_impulse_limit`, the largest push of `--push-duration` toward the stance side (in
double support: the side of the foot that stays down next) that any stepping controller without leg crossing
or angular momentum can survive: a survival map's cells above it are beyond what the walk allows, whatever
the controller.
"""

from __future__ import annotations

import math

import numpy as np

from controller.landing import outward_impulse_limit
from controller.types import PHASES, Phase
from tools.execute import BadInput


def parse_onsets(text: str) -> list[float]:
    """'1.25,1.55' -> [1.25, 1.55] [s]: finite, >= 0 (BadInput naming --onsets otherwise)."""
    try:
        onsets = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        onsets = []
    if not onsets or not all(math.isfinite(t) and t >= 0.0 for t in onsets):
        raise BadInput(f"--onsets: must be comma-separated times >= 0 s (got {text!r})")
    return onsets


def limits(result, onsets: list[float], push_duration: float) -> list[dict]:
    """One row per onset [s] of a run's trace: phase, stance side (in double support: of the single support
    that follows), zeta [1/s], margin [m] of the capture point inside the stance sole's outer edge, and the
    largest stance-side impulse [N s] (None once the walk is settling or past the run)."""
    sc, tr = result.scenario, result.trace
    mass = sc.initial.mass if sc.is_point_mass else float(np.sum(result.plant.model.body_mass))
    half_width = 0.5 * result.walker.params.sole.width
    rows = []
    for t in onsets:
        k = int(round(t / sc.dt))
        row = {"onset": t, "phase": None, "stance": None, "zeta": None, "margin": None, "impulse": None}
        rows.append(row)
        if k >= tr.n:
            row["phase"] = "after the run"
            continue
        phase = PHASES[int(tr["phase"][k, 0])]
        row["phase"] = phase.value
        single = np.flatnonzero(tr["phase"][k:tr.n, 0] == Phase.SINGLE_SUPPORT.index)
        if phase is Phase.SETTLE or len(single) == 0:
            continue
        # in double support: the foot about to be the stance foot (the other one's support lies inside it)
        stance_left = int(tr["swing"][k + int(single[0]), 0]) == 1  # the swing foot is the right one
        foot = tr["left_foot"][k] if stance_left else tr["right_foot"][k]
        yaw = float(tr["foot_yaw"][k, 0 if stance_left else 1])
        d = tr["cp"][k] - foot[:2]
        lateral = -math.sin(yaw) * float(d[0]) + math.cos(yaw) * float(d[1])  # in the stance foot's frame
        margin = half_width - (lateral if stance_left else -lateral)
        zeta = float(tr["zeta"][k, 0])
        row.update(stance="left" if stance_left else "right", zeta=zeta, margin=margin,
                   impulse=outward_impulse_limit(margin, zeta, mass, push_duration))
    return rows


def cmd_push_limits(args) -> int:
    from tools.loop import run_scenario
    from tools.scenario import load

    onsets = parse_onsets(args.onsets)
    if not (math.isfinite(args.push_duration) and args.push_duration > 0.0):
        raise BadInput(f"--push-duration: must be a finite number of seconds > 0 (got {args.push_duration})")
    sc = load(args.scenario)
    result = run_scenario(sc, seed=args.seed)
    mass = sc.initial.mass if sc.is_point_mass else float(np.sum(result.plant.model.body_mass))
    print(f"{sc.name}: pushes of {args.push_duration:g} s toward the stance side ({mass:.1f} kg); the walk "
          f"{result.stop_reason}")
    print(f"{'onset [s]':>9s}  {'phase':14s}  {'stance':6s}  {'zeta [1/s]':>10s}  {'CP to outer edge [mm]':>21s}  "
          f"{'largest impulse [N s]':>21s}")
    for r in limits(result, onsets, args.push_duration):
        if r["impulse"] is None:
            print(f"{r['onset']:9.3f}  {r['phase']:14s}  {'-':6s}  {'-':>10s}  {'-':>21s}  {'-':>21s}")
        else:
            print(f"{r['onset']:9.3f}  {r['phase']:14s}  {r['stance']:6s}  {r['zeta']:10.3f}  "
                  f"{1e3 * r['margin']:21.1f}  {r['impulse']:21.1f}")
    return 0
