"""The paper's four COM-ZMP cases (sec. IV) and the preview-control baseline on the same harness."""

import numpy as np
import pytest

from tools.cli import lateral_sway
from tools.loop import run_scenario
from tools.scenario import load

CP_TOLERANCE = {1: 1e-3, 2: 1e-3, 3: 5e-3, 4: 5e-3}  # [m]


@pytest.fixture(scope="module")
def foot_guided_runs(scenarios_dir):
    return {c: run_scenario(load(scenarios_dir / f"paper_case_{c}.toml")) for c in (1, 2, 3, 4)}


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_every_step_lands_and_cp_meets_the_landing_point(foot_guided_runs, case):
    r = foot_guided_runs[case]
    assert r.completed and r.fall_reason is None
    assert len(r.walker.landings) == 4
    for landing in r.walker.landings:
        assert landing.cp_error <= CP_TOLERANCE[case]
        assert landing.error <= 2e-3
    assert r.walker.max_zmp_outside_support == 0.0


def test_case_3_disturbance_displaces_the_actual_zmp(foot_guided_runs):
    tr = foot_guided_runs[3].trace
    gap = tr["zmp_actual"][:300, :2] - tr["zmp_desired"][:300, :2]
    # inside the soles the offset is applied in full: 1 cm back, 1 cm left
    assert np.median(gap[:, 0]) == pytest.approx(-0.01, abs=1e-9)
    assert np.median(gap[:, 1]) == pytest.approx(0.01, abs=1e-9)
    assert np.abs(tr["zmp_actual"][400:, :2] - tr["zmp_desired"][400:, :2]).max() < 1e-12


def test_case_4_noise_barely_reaches_the_com(foot_guided_runs):
    noisy, clean = foot_guided_runs[4].trace, foot_guided_runs[1].trace
    n = min(noisy.n, clean.n)
    zmp_dev = np.abs(noisy["zmp_actual"][:n, :2] - noisy["zmp_desired"][:n, :2]).max()
    com_dev = np.abs(noisy["com"][:n, :2] - clean["com"][:n, :2]).max()
    assert zmp_dev > 9e-3 and com_dev < 0.2 * zmp_dev


def test_paper_observation_sway(foot_guided_runs):
    """Lateral COM sway larger in Case I than in Case II, ZMP sway smaller (the paper, Figs. 3-4)."""
    s1, s2 = lateral_sway(foot_guided_runs[1]), lateral_sway(foot_guided_runs[2])
    assert s1["com"] > s2["com"]
    assert s1["zmp"] < s2["zmp"]


@pytest.mark.parametrize("case", [1, 2])
def test_preview_control_completes_cases_1_and_2(scenarios_dir, case):
    r = run_scenario(load(scenarios_dir / f"paper_case_{case}.toml"), "preview")
    assert r.completed and len(r.walker.landings) == 4
