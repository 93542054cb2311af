"""`footguided`: run a scenario, reproduce the paper's four cases, sweep, benchmark, export MJCF.

Exit codes: 0 the plan was completed and the robot is at rest, standing; 1 it fell or did not complete;
2 bad input (one line on stderr naming the file, the key and the value).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tools.scenario import ScenarioError, load

PLANNERS = ("foot_guided", "preview")
PROGRESS_AFTER = 2.0  # [s] of wall time before a run shows its progress bar
PAPER_CASES = ("paper_case_1", "paper_case_2", "paper_case_3", "paper_case_4")
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class BadInput(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints the usage too)
        print(f"footguided: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="footguided", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run one scenario headless: summary.json, recording.rrd, loci.png")
    r.add_argument("scenario", type=Path)
    r.add_argument("--out", type=Path, default=None, help="output folder (default runs/<scenario name>)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--duration", type=float, default=None, help="[s] override the run length")
    r.add_argument("--planner", choices=PLANNERS, default="foot_guided")
    r.add_argument("--no-recording", action="store_true")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--viewer", action="store_true", help="show the run live in MuJoCo's passive viewer")

    pp = sub.add_parser("paper", help="the paper's four COM-ZMP cases, their figures and recordings")
    pp.add_argument("--out", type=Path, default=Path("runs/paper"))
    pp.add_argument("--planner", choices=PLANNERS, default="foot_guided")
    pp.add_argument("--seed", type=int, default=0)
    pp.add_argument("--quiet", action="store_true")

    b = sub.add_parser("bench", help="cost of the law, of preview control and of a tick (medians)")
    b.add_argument("--repeat", type=int, default=20000)

    from tools.sweep import add_arguments as sweep_arguments

    sweep_arguments(sub.add_parser("sweep", help="run a scenario over a grid or random draws of its keys: "
                                                 "results.csv, report.md"))

    e = sub.add_parser("export-mjcf", help="write the MuJoCo model of a full-body scenario as XML")
    e.add_argument("scenario", type=Path)
    e.add_argument("--out", type=Path, required=True)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "paper":
            return cmd_paper(args)
        if args.command == "bench":
            from tools.bench import main as bench_main

            return bench_main(args.repeat)
        if args.command == "export-mjcf":
            return cmd_export(args)
        if args.command == "sweep":
            from tools.sweep import cmd_sweep

            return cmd_sweep(args)
    except (ScenarioError, BadInput) as e:
        print(f"footguided: error: {e}", file=sys.stderr)
        return 2
    return 2


def _progress(quiet: bool, label: str):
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


def execute(sc, out: Path, planner: str = "foot_guided", seed: int = 0, duration: float | None = None,
            recording: bool = True, quiet: bool = True, viewer: bool = False):
    """Run a scenario and write summary.json, loci.png and recording.rrd in `out`; returns (result, summary)."""
    from tools import figures, summary as summ
    from tools.run import run_scenario

    if duration is not None and not duration > 0:
        raise BadInput(f"--duration: must be > 0 s (got {duration!r})")
    if viewer and sc.is_point_mass:
        raise BadInput(f"--viewer: the point mass has no MuJoCo scene to show; open {out / 'recording.rrd'} "
                       f"with rerun instead (got robot {sc.robot!r})")
    if planner == "preview" and not sc.is_point_mass:
        raise BadInput(f"{sc.path}: robot: preview control runs on the point mass only; driving the full-body "
                       f"controller with its COM pattern is not implemented (got {sc.robot!r})")
    if planner == "preview" and sc.walk.steps is None:
        raise BadInput(f"{sc.path}: walk.goal: preview control needs a footstep list (got {list(sc.walk.goal)!r})")
    out.mkdir(parents=True, exist_ok=True)
    update, close = _progress(quiet, sc.name)
    try:
        result = run_scenario(sc, planner, seed, duration, update, viewer=viewer)
    finally:
        if close is not None:
            close()
    summary = summ.summarise(result)
    summ.write(summary, out / "summary.json")
    if result.scenario.terrain.kind == "flat":
        figures.loci_figure(result, out / "loci.png")
    else:
        figures.terrain_figure(result, out / "loci.png")
    if recording:
        from tools import recording as rec

        rec.write(result, out / "recording.rrd", sole=result.walker.params.sole,
                  extra_logger=result.extra_logger)
    return result, summary


def cmd_run(args) -> int:
    sc = load(args.scenario)
    out = args.out if args.out is not None else Path("runs") / sc.name
    result, summary = execute(sc, out, args.planner, args.seed, args.duration, not args.no_recording,
                              args.quiet, args.viewer)
    if not args.quiet:
        print(_one_line(summary), file=sys.stderr)
    return 0 if result.completed else 1


def _one_line(s: dict) -> str:
    state = "completed" if s["completed"] else ("FELL: " + str(s["fall_reason"]) if s["fell"] else "NOT completed")
    cp = s["max_cp_error"]
    cp_text = f"{cp * 1e3:.3f} mm" if cp is not None else "n/a"
    return (f"{s['scenario']} [{s['planner']}]: {state}; {s['steps_landed']}/{s['steps_planned']} steps; "
            f"max CP error {cp_text}; {s['sim_time']:.2f} s simulated at {s['realtime_factor']}x real time")


def lateral_sway(result) -> dict:
    """Peak-to-peak lateral excursion [m] of the COM and of the desired ZMP about the feet's midline, while
    walking (plan start to last landing): the paper's Case I / II comparison."""
    tr, w = result.trace, result.walker
    end = w.landings[-1].tick if w.landings else tr.n
    mid = 0.5 * (tr["left_foot"][:end, 1] + tr["right_foot"][:end, 1])
    com = tr["com"][:end, 1] - mid
    zmp = tr["zmp_desired"][:end, 1] - mid
    return {"com": round(float(np.ptp(com)), 5), "zmp": round(float(np.ptp(zmp)), 5)}


def cmd_paper(args) -> int:
    from tools import figures

    results, rows = [], []
    for case in PAPER_CASES:
        sc = load(SCENARIO_DIR / f"{case}.toml")
        out = args.out / (sc.name if args.planner == "foot_guided" else f"{sc.name}-{args.planner}")
        result, summary = execute(sc, out, args.planner, args.seed, quiet=args.quiet)
        sway = lateral_sway(result)
        summary["lateral_sway"] = sway
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        results.append(result)
        rows.append((sc.name, summary, sway))
    figures.combined_figure(results, args.out / f"paper_cases_{args.planner}.png",
                            f"Sugihara & Yamamoto 2017, Figs. 3-6 reproduced [{args.planner}]")
    print(f"{'case':14s} {'done':5s} {'steps':5s} {'max CP err [mm]':>15s} {'ZMP out [mm]':>12s} "
          f"{'COM sway [mm]':>13s} {'ZMP sway [mm]':>13s} {'RTF':>6s}")
    for name, s, sway in rows:
        cp = s["max_cp_error"]
        print(f"{name:14s} {str(s['completed']):5s} {s['steps_landed']}/{s['steps_planned']:<3d} "
              f"{(cp or float('nan')) * 1e3:15.4f} {s['max_zmp_outside_support'] * 1e3:12.3f} "
              f"{sway['com'] * 1e3:13.1f} {sway['zmp'] * 1e3:13.1f} {s['realtime_factor']:6.1f}")
    s1, s2 = rows[0][2], rows[1][2]
    print(f"paper: lateral COM sway Case I > Case II: {s1['com'] > s2['com']} "
          f"({s1['com'] * 1e3:.1f} vs {s2['com'] * 1e3:.1f} mm); "
          f"ZMP sway Case I < Case II: {s1['zmp'] < s2['zmp']} ({s1['zmp'] * 1e3:.1f} vs {s2['zmp'] * 1e3:.1f} mm)")
    print(f"figures and recordings in {args.out}/")
    return 0 if all(r.completed for r in results) else 1


def cmd_export(args) -> int:
    sc = load(args.scenario)
    if sc.is_point_mass:
        raise BadInput(f"{sc.path}: robot: export-mjcf needs a full-body robot (got {sc.robot!r})")
    from tools.plants.mujoco_plant import export_mjcf

    export_mjcf(sc, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
