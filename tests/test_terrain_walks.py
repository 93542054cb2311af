"""Slow suite: the project's terrain scenes end to end on TALOS (stairs up, stairs down, two blocks, 0.10 m stairs).

Asserted: completed (no fall, at rest), every landing within 2 cm of its allocated point, each sole fully on
its tread, no edge strike (toe/heel box or shin contact with the terrain)."""

import json

import pytest

from models.robots import load_robot
from tools.cli import main
from tools.scenario import load


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stairs_3cm", "stairs_3cm_down", "blocks"])
def test_talos_walks_the_terrain_scene(tmp_path, scenarios_dir, name):
    path = scenarios_dir / f"{name}.toml"
    out = tmp_path / name
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["completed"] and not summary["fell"], summary["fall_reason"]
    assert summary["edge_contacts"] == 0
    assert summary["steps_landed"] == summary["steps_planned"]
    sc = load(path)
    sole = load_robot(sc.robot).sole_shape
    for landing in summary["landings"]:
        assert landing["error"] <= 0.02
        x = landing["actual"][0]
        lo, hi = sc.terrain.tread_bounds(landing["planned"][0])
        assert lo <= x - sole.heel_to_point and x + sole.toe_from_point <= hi


@pytest.mark.slow
def test_talos_climbs_the_10cm_stairs(tmp_path, scenarios_dir):
    """The stress scene: 5 x 0.10 m rises. Completes since the COM-height lead on step ups
    (WbcParams.com_height_lead_up), with no edge strike since the trailing foot keeps `riser_margin` from a
    riser going up (its toe box used to brush the first riser)."""
    path = scenarios_dir / "stairs_10cm.toml"
    out = tmp_path / "stairs_10cm"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["completed"] and not summary["fell"], summary["fall_reason"]
    assert summary["steps_landed"] == summary["steps_planned"]
    assert summary["edge_contacts"] == 0
    sc = load(path)
    sole = load_robot(sc.robot).sole_shape
    for landing in summary["landings"]:
        assert landing["error"] <= 0.02
        x = landing["actual"][0]
        lo, hi = sc.terrain.tread_bounds(landing["planned"][0])
        assert lo <= x - sole.heel_to_point and x + sole.toe_from_point <= hi
