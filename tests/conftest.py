import math
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS


def walk_terrain(path: Path, out: Path, max_landing_error: float = 0.02) -> dict:
    """Run a full-body terrain scenario through the CLI and check what every terrain walk must do: complete
    (exit 0, no fall), land every step within `max_landing_error` [m] of its allocated point with the sole
    fully on one tread, and strike no edge. Returns the summary."""
    import json

    from models.robots import load_robot
    from tools.cli import main
    from tools.scenario import load

    code = main(["run", str(path), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["completed"] and not summary["fell"], summary["fall_reason"]
    assert summary["steps_landed"] == summary["steps_planned"]
    assert summary["edge_contacts"] == 0
    sc = load(path)
    sole = load_robot(sc.robot).sole_shape
    for landing in summary["landings"]:
        assert landing["error"] <= max_landing_error
        x = landing["actual"][0]
        lo, hi = sc.terrain.tread_bounds(landing["planned"][0])
        assert lo <= x - sole.heel_to_point and x + sole.toe_from_point <= hi  # the sole fully on its tread
    return summary


def check_the_laws_promise(summary: dict, ss_p95: float = 0.020) -> None:
    """Issue 9's tracking targets on a full-body walk's summary: the capture point at touchdown within 10 mm of
    the law's own target (p95 over the landings) and the single-support |desired ZMP - measured COP| p95 within
    ss_p95 [m] (20 mm)."""
    assert summary["cp_target_error"]["p95"] <= 0.010, summary["cp_target_error"]
    assert summary["zmp_tracking"]["single_support"]["p95"] <= ss_p95, summary["zmp_tracking"]


def single_support_windows(events) -> list[tuple[int, int]]:
    """(lift-off tick, landing tick) of every step of a run, read from its events (LIFT_OFF, then LANDING)."""
    from controller.types import EventKind

    windows, lift = [], None
    for e in events:
        if e.kind is EventKind.LIFT_OFF:
            lift = e.tick
        elif e.kind is EventKind.LANDING and lift is not None:
            windows.append((lift, e.tick))
            lift = None
    return windows


def mid_single_support_tick(result, step: int) -> int:
    """The tick in the middle of step `step`'s (1-based) single support in a run, from its events."""
    lift, landing = single_support_windows(result.walker.events)[step - 1]
    return (lift + landing) // 2


def max_desired_zmp_outside(result, clip: bool = True) -> float:
    """[m] how far the traced desired ZMP got outside the soles on the ground (the pivot sole in single support,
    the hull of both otherwise), from the trace's feet and phases, not from the walker's own counter; clip=False:
    the largest signed distance (negative: it stayed that far inside)."""
    from controller.support import Side, SupportRegion
    from controller.types import Phase

    tr, sole, worst = result.trace, result.scenario.sole, 0.0 if clip else -math.inf
    for k in range(tr.n):
        if tr["phase"][k, 0] == Phase.SINGLE_SUPPORT.index:
            feet = [tr.foot(Side.RIGHT if tr["swing"][k, 0] == 0 else Side.LEFT)[k]]
        else:
            feet = [tr.foot(Side.LEFT)[k], tr.foot(Side.RIGHT)[k]]
        worst = max(worst, SupportRegion.of_soles(sole, feet).signed_distance(tr["zmp_desired"][k]))
    return worst
