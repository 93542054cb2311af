"""Slow suite: the project's terrain scenes end to end on TALOS (stairs up and down, two blocks, 0.10 m stairs).

Asserted (tests/conftest.py `walk_terrain`): completed (no fall, at rest), every landing within 1 mm of its
allocated point, each sole fully on its tread, no edge strike (toe/heel box or shin contact with the terrain).
The 0.10 m stairs complete since the COM-height lead on step ups (WbcParams.com_height_lead_up), with no strike
since a trailing foot keeps `riser_margin` from a riser going up (its toe box used to brush the first riser)."""

import pytest

from conftest import check_the_laws_promise, walk_terrain


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stairs_3cm", "stairs_3cm_down", "blocks", "stairs_10cm"])
def test_talos_walks_the_terrain_scene(tmp_path, scenarios_dir, name):
    # measured: landings <= 1.3e-4 m off their allocated points (stairs_10cm), <= 8e-5 m on the others
    summary = walk_terrain(scenarios_dir / f"{name}.toml", tmp_path / name, max_landing_error=1e-3)
    check_the_laws_promise(summary)
