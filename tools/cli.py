"""`footguided`: run a scenario, reproduce the paper's four cases, sweep, benchmark, bound pushes, export MJCF.

Exit codes: 0 the plan was completed and the robot is at rest, standing; 1 it fell or did not complete;
2 bad input (one line on stderr naming the file, the key and the value); 130 interrupted (SIGINT / SIGTERM:
the outputs are still written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tools.execute import BadInput, execute
from tools.scenario import MAX_SEED, PLANNERS, ScenarioError, _shown, check_output_dir, load, path_arg

PAPER_CASES = ("paper_case_1", "paper_case_2", "paper_case_3", "paper_case_4")
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def seed_arg(text: str) -> int:
    """--seed: an integer in [0, MAX_SEED] (numpy's generators refuse a negative seed)."""
    try:
        seed = int(text)
    except ValueError:
        seed = -1
    if not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, {MAX_SEED}] (got {_shown(text)})")
    return seed


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints the usage too)
        print(f"footguided: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="footguided", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run one scenario headless: summary.json, recording.rrd, loci.png")
    r.add_argument("scenario", type=Path)
    r.add_argument("--out", type=path_arg, default=None, help="output folder (default runs/<scenario name>)")
    r.add_argument("--seed", type=seed_arg, default=0)
    r.add_argument("--duration", type=float, default=None, help="[s] override the run length")
    r.add_argument("--planner", choices=PLANNERS, default=None, help="default: the scenario's (foot_guided)")
    r.add_argument("--no-recording", action="store_true")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--viewer", action="store_true", help="show the run live in MuJoCo's passive viewer")
    r.add_argument("--connect", nargs="?", const="", default=None, metavar="URL",
                   help="stream the recording live to a running rerun viewer (default URL: rerun's own)")
    r.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream the run to it")
    r.add_argument("--serve-web", action="store_true", help="serve a rerun web viewer and stream the run to it")

    pp = sub.add_parser("paper", help="the paper's four COM-ZMP cases, their figures and recordings")
    pp.add_argument("--out", type=path_arg, default=Path("runs/paper"))
    pp.add_argument("--planner", choices=PLANNERS, default="foot_guided")
    pp.add_argument("--seed", type=seed_arg, default=0)
    pp.add_argument("--quiet", action="store_true")

    b = sub.add_parser("bench", help="cost of the law, of preview control and of a tick (medians)")
    b.add_argument("--repeat", type=int, default=20000)
    b.add_argument("--robots", default="talos,g1", help="full-body walks to time (comma-separated; '' for none)")

    from tools.sweep import add_arguments as sweep_arguments

    sweep_arguments(sub.add_parser("sweep", help="run a scenario over a grid or random draws of its keys: "
                                                 "results.csv, report.md"))

    pl = sub.add_parser("push-limits", help="the largest push toward the stance side that the step under way "
                                            "(in double support: the coming one) can catch, at given onsets of "
                                            "the walk without its pushes")
    pl.add_argument("scenario", type=Path)
    pl.add_argument("--onsets", required=True, help="[s] comma-separated push onsets, e.g. 1.55,1.85")
    pl.add_argument("--push-duration", type=float, default=0.1, help="[s] (default 0.1)")
    pl.add_argument("--seed", type=seed_arg, default=0, help="the walk's seed (sensor noise)")

    e = sub.add_parser("export-mjcf", help="write the MuJoCo model of a full-body scenario as XML")
    e.add_argument("scenario", type=Path)
    e.add_argument("--out", type=path_arg, required=True)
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

            return bench_main(args.repeat, _robot_list(args.robots))
        if args.command == "export-mjcf":
            return cmd_export(args)
        if args.command == "push-limits":
            from tools.push_limits import cmd_push_limits

            return cmd_push_limits(args)
        if args.command == "sweep":
            from tools.sweep import cmd_sweep

            return cmd_sweep(args)
    except (ScenarioError, BadInput) as e:
        print(f"footguided: error: {e}", file=sys.stderr)
        return 2
    return 2


def _robot_list(text: str) -> tuple[str, ...]:
    from models.robots import ROBOTS

    names = tuple(n for n in text.split(",") if n)
    for n in names:
        if n not in ROBOTS:
            raise BadInput(f"--robots: unknown robot {n!r} (valid: {', '.join(sorted(ROBOTS))}) (got {text!r})")
    return names


def cmd_run(args) -> int:
    sc = load(args.scenario)
    out = args.out if args.out is not None else Path("runs") / sc.name
    live = _live_sinks(args)
    result, summary = execute(sc, out, args.planner, args.seed, args.duration, not args.no_recording,
                              args.quiet, args.viewer, live)
    if not args.quiet:
        print(_one_line(summary), file=sys.stderr)
    if result.stop_reason == "interrupted":
        return 130
    return 0 if result.completed else 1


def _live_sinks(args) -> list:
    """Rerun sinks for live streaming (--connect [URL], --spawn, --serve-web); [] when headless."""
    if args.connect is None and not args.spawn and not args.serve_web:
        return []
    from tools.recording import sinks

    try:
        return sinks(connect=args.connect, spawn=args.spawn, serve_web=args.serve_web)
    except Exception as e:  # rerun raises its own errors for a missing viewer executable or a bad URL
        raise BadInput(f"--connect/--spawn/--serve-web: {type(e).__name__}: {e}") from None


def _one_line(s: dict) -> str:
    state = "completed" if s["completed"] else ("FELL: " + str(s["fall_reason"]) if s["fell"] else "NOT completed")
    cp = s["max_cp_error"]
    cp_text = f"{cp * 1e3:.3f} mm" if cp is not None else "n/a"
    # the law aims short of the landing point when it allows for the load transfer (transfer_time): say both
    target = (s.get("cp_target_error") or {}).get("p95")
    target_text = f", {target * 1e3:.1f} mm p95 from the law's target" if target is not None else ""
    return (f"{s['scenario']} [{s['planner']}]: {state}; {s['steps_landed']}/{s['steps_planned']} steps; "
            f"max CP error {cp_text} from the landing points{target_text}; {s['sim_time']:.2f} s simulated at "
            f"{s['realtime_factor']}x real time")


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
    if args.out.is_dir():
        raise BadInput(f"--out: is a folder; give the XML file to write (got {_shown(str(args.out))})")
    check_output_dir(args.out.parent, (args.out.name,))
    from tools.plants.full_body import export_mjcf

    export_mjcf(sc, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
