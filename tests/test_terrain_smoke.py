"""CI smoke on scripted terrains: TALOS walks each terrain kind briefly, headless, through the CLI.

Asserted (tests/conftest.py `walk_terrain`): the plan completes (exit 0, no fall), no edge strike (no shin or
toe/heel contact with the terrain), every landing within 0.5 mm of its allocated point and its sole fully on
one tread; the recording and the figure are written.
"""

import pytest

from conftest import walk_terrain

SMOKE = ["smoke_flat", "smoke_stairs_up", "smoke_stairs_down", "smoke_blocks"]


@pytest.mark.parametrize("name", SMOKE)
def test_talos_walks_the_terrain(tmp_path, scenarios_dir, name):
    out = tmp_path / name
    # measured: landings <= 8.5e-5 m off their allocated points (smoke_stairs_up)
    summary = walk_terrain(scenarios_dir / f"{name}.toml", out, max_landing_error=5e-4)
    assert summary["steps_landed"] >= 3
    assert (out / "recording.rrd").stat().st_size > 0 and (out / "loci.png").stat().st_size > 0
