"""CI smoke on scripted terrains: TALOS walks each terrain kind briefly, headless, through the CLI.

Asserted: the plan completes (exit 0, no fall), no edge strike (no shin or toe/heel contact with the terrain),
every landing within 2 cm of its allocated point and its sole fully on one tread.
"""

import json

import pytest

from models.robots import load_robot
from tools.cli import main
from tools.scenario import load

SMOKE = ["smoke_flat", "smoke_stairs_up", "smoke_stairs_down", "smoke_blocks"]


@pytest.mark.parametrize("name", SMOKE)
def test_talos_walks_the_terrain(tmp_path, scenarios_dir, name):
    path = scenarios_dir / f"{name}.toml"
    out = tmp_path / name
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary["fall_reason"]
    assert summary["completed"] and not summary["fell"]
    assert summary["edge_contacts"] == 0
    sc = load(path)
    sole = load_robot(sc.robot).sole_shape
    assert summary["steps_landed"] == summary["steps_planned"] >= 3
    for landing in summary["landings"]:
        assert landing["error"] <= 0.02
        x = landing["actual"][0]
        lo, hi = sc.terrain.tread_bounds(landing["planned"][0])
        assert lo <= x - sole.heel_to_point and x + sole.toe_from_point <= hi  # the sole fully on its tread
    assert (out / "recording.rrd").stat().st_size > 0 and (out / "loci.png").stat().st_size > 0
