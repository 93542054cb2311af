"""Riser edges and the swing foot: the path's clearance with TALOS's real sole and foot box (up and down), the
towed foot's corner cutting (eq. 32 lags the tractor), and edge strikes reported by MuJoCo.

A strike is a toe/heel box or shin contact with the terrain (tools.plants.mujoco_plant: `edge_contacts`)."""

import json

import numpy as np
import pytest

from controller.tractor import clear_swing_path, edge_clearance, predict_tow, swing_path
from models.robots import FOOT_BOX_CLEARANCE, load_robot
from models.terrain import Block, Terrain
from tools.cli import main

BLOCK = Terrain(kind="blocks", blocks=(Block(1.30, 1.60, 0.05),))
RISERS = Terrain(kind="stairs", start=0.6, rise=0.10, run=0.30, count=2)
CLEARANCE = 0.04


def _talos_extent():
    """(heel, toe) [m] behind / ahead of the foot point of everything under the ankle: sole and foot box."""
    spec = load_robot("talos").profile
    sole = load_robot("talos").sole_shape
    x_heel, x_toe = spec.foot_box[0], spec.foot_box[1]
    return max(sole.heel_to_point, -x_heel - spec.sole_offset_x), max(sole.toe_from_point, x_toe - spec.sole_offset_x)


def _lowest_over_edges(points, terrain, heel, toe):
    """Smallest height of the sole plane above the higher side of any edge under [x - heel, x + toe]."""
    gap = np.inf
    for e in terrain.edges_x():
        over = (points[:, 0] - heel <= e) & (points[:, 0] + toe >= e)
        if over.any():
            top = max(terrain.height_at(e - 1e-9), terrain.height_at(e + 1e-9))
            gap = min(gap, points[over, 2].min() - top)
    return gap


@pytest.mark.parametrize("p0, p1, terrain", [
    ((1.175, 0.085, 0.0), (1.45, 0.085, 0.05), BLOCK),  # up: the toe 2 cm from the riser at takeoff
    ((1.45, 0.085, 0.05), (1.77, 0.085, 0.0), BLOCK),  # down: the heel 6 cm past the edge at landing
    ((0.45, 0.0, 0.0), (0.75, 0.0, 0.10), RISERS),  # 0.10 m riser up
    ((0.75, 0.0, 0.10), (1.05, 0.0, 0.20), RISERS),
])
def test_path_with_the_real_sole_and_foot_box_clears_riser_edges(p0, p1, terrain):
    sole = load_robot("talos").sole_shape
    path = swing_path(np.array(p0), np.array(p1), terrain, CLEARANCE, sole.heel_to_point, sole.toe_from_point)
    pts = path.sample(2000)
    # The sole (its own extent) passes every edge at least the clearance above it (to the sampling).
    assert _lowest_over_edges(pts, terrain, sole.heel_to_point, sole.toe_from_point) >= CLEARANCE - 1e-3
    # The foot box reaches 11 mm further back than the sole but its bottom is FOOT_BOX_CLEARANCE higher.
    heel, toe = _talos_extent()
    assert _lowest_over_edges(pts, terrain, heel, toe) + FOOT_BOX_CLEARANCE >= CLEARANCE - 1e-3 - 0.011


def test_the_towed_foot_cuts_the_lift_off_corner_and_the_raised_path_restores_the_clearance():
    sole = load_robot("talos").sole_shape
    p0, p1, T = np.array([1.175, 0.085, 0.0]), np.array([1.45, 0.085, 0.045]), 1.16
    path = swing_path(p0, p1, BLOCK, CLEARANCE, sole.heel_to_point, sole.toe_from_point)
    towed = predict_tow(path, T)
    assert np.linalg.norm(towed[-1] - p1) < 5e-3  # it still arrives (10 ms prediction steps)
    # The path clears by 4 cm; the foot the tractor tows (alpha = 2/3) passes the riser only a few mm above.
    assert edge_clearance(path.points, BLOCK, sole.heel_to_point, sole.toe_from_point) >= CLEARANCE - 1e-6
    assert edge_clearance(towed, BLOCK, sole.heel_to_point, sole.toe_from_point) < 0.01
    raised, extra = clear_swing_path(p0, p1, BLOCK, CLEARANCE, T, sole.heel_to_point, sole.toe_from_point)
    assert extra > 0.0
    assert edge_clearance(predict_tow(raised, T), BLOCK, sole.heel_to_point, sole.toe_from_point) >= CLEARANCE - 2e-3


def _block_scene(tmp_path, clearance: float, height: float = 0.05):
    path = tmp_path / f"block_{clearance}_{height}.toml"
    path.write_text(f"""name = "edge-strike"
robot = "talos"
[walk]
step_duration = 1.2
swing_clearance = {clearance}
goal = [1.0, 0.0]
[terrain]
kind = "blocks"
blocks = [{{ x = [0.35, 0.65], height = {height} }}]
""")
    return path


def test_a_too_small_clearance_strikes_the_riser_and_is_reported(tmp_path):
    """1 mm over a 0.07 m block: the toe and heel boxes hit the edges (the run may then fall; the strikes are
    what counts). Over the 0.05 m block of the test below it struck too until a contact off the landing's level
    stopped counting as a touchdown (2026-12-25): stepping down, the sole caught the block's edge, that ended the
    step 66 mm from its point, and the strikes followed; now that walk completes with none."""
    out = tmp_path / "low"
    main(["run", str(_block_scene(tmp_path, 0.001, 0.07)), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["edge_contacts"] > 0


@pytest.mark.slow
def test_a_1mm_clearance_steps_off_a_5cm_block_without_a_strike(tmp_path):
    """The sole that caught the block's edge stepping down is no touchdown (`Walker._landed`): the foot goes on
    down to the floor (measured: 7 steps, every landing within 1.5 mm of its point, no strike)."""
    out = tmp_path / "low"
    code = main(["run", str(_block_scene(tmp_path, 0.001)), "--out", str(out), "--quiet", "--no-recording"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["completed"], summary["fall_reason"]
    assert summary["edge_contacts"] == 0
    assert max(landing["error"] for landing in summary["landings"]) < 0.005


@pytest.mark.slow
def test_the_default_clearance_steps_on_and_off_a_5cm_block_without_a_strike(tmp_path):
    out = tmp_path / "default"
    code = main(["run", str(_block_scene(tmp_path, CLEARANCE)), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["completed"], summary["fall_reason"]
    assert summary["edge_contacts"] == 0
