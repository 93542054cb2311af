"""The paper's four COM-ZMP cases (sec. IV) and the preview-control baseline on the same harness."""

import math

import numpy as np
import pytest

from conftest import max_desired_zmp_outside
from controller.types import EventKind
from tools.cli import lateral_sway
from tools.loop import run_scenario
from tools.scenario import load

# Cases I-III: the ZOH law's last tick is dead-beat, so the capture point meets the landing point to rounding
# (measured <= 6.2e-17 m); the issue asks <= 1e-8 m, 1e-12 m is asserted.
CP_TOLERANCE = 1e-12  # [m]
# The kinematic foot follows the tractor; measured <= 2.2e-5 m (Case II, T 0.5 s), <= 2.0e-6 m at T 0.8 s.
LANDING_TOLERANCE = {1: 5e-6, 2: 5e-5, 3: 5e-6, 4: 5e-6}  # [m]
STEP_DURATION = {1: 0.8, 2: 0.5, 3: 0.8, 4: 0.8}  # [s] the scenarios' T


@pytest.fixture(scope="module")
def foot_guided_runs(scenarios_dir):
    return {c: run_scenario(load(scenarios_dir / f"paper_case_{c}.toml")) for c in (1, 2, 3, 4)}


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_every_step_lands_on_time_on_its_point(foot_guided_runs, case):
    r = foot_guided_runs[case]
    assert r.completed and r.fall_reason is None
    assert len(r.walker.landings) == 4
    for landing in r.walker.landings:
        assert landing.error <= LANDING_TOLERANCE[case]
        assert landing.step_duration == pytest.approx(STEP_DURATION[case], abs=1e-12)  # no extension needed
    assert max_desired_zmp_outside(r) <= 0.0  # from the trace: the desired ZMP never left the soles
    assert not {e.kind for e in r.walker.events} & {EventKind.EXTENSION, EventKind.EXTENSION_FAILED}


@pytest.mark.parametrize("case", [1, 2, 3])
def test_cases_1_to_3_land_the_capture_point_exactly(foot_guided_runs, case):
    errors = [landing.cp_error for landing in foot_guided_runs[case].walker.landings]
    assert max(errors) <= CP_TOLERANCE, errors


@pytest.mark.parametrize("case", [1, 2, 3])
def test_cases_1_to_3_law_horizon_is_the_touchdown(foot_guided_runs, case):
    """On the point mass the step lands by the clock: the capture point at the end of the law's horizon is the one
    at touchdown, on target."""
    from controller.types import EventKind

    for e in (e for e in foot_guided_runs[case].walker.events if e.kind is EventKind.LANDING):
        assert e.data["cp_target_error_scheduled"] == e.data["cp_target_error"] <= CP_TOLERANCE


def test_case_4_capture_point_error_is_the_last_ticks_noise(foot_guided_runs):
    """With the ZMP noisy every tick, the law still corrects everything but the last tick's noise: the CP
    misses by (exp(zeta dt) - 1) |ZMP noise of that tick| (measured equal to 3e-17 m; 4.1e-5 - 4.9e-5 m)."""
    r = foot_guided_runs[4]
    tr = r.trace
    for landing in r.walker.landings:
        k = landing.tick - 1
        gain = math.exp(float(tr["zeta"][k, 0]) * tr.dt) - 1.0
        noise = np.linalg.norm(tr["zmp_actual"][k, :2] - tr["zmp_desired"][k, :2])
        assert noise > 1e-3  # the noise is there at that tick
        assert landing.cp_error == pytest.approx(gain * noise, abs=1e-15)


def test_case_3_disturbance_displaces_the_actual_zmp(foot_guided_runs):
    tr = foot_guided_runs[3].trace
    gap = tr["zmp_actual"][:300, :2] - tr["zmp_desired"][:300, :2]
    # inside the soles the offset is applied in full: 1 cm back, 1 cm left
    assert np.median(gap[:, 0]) == pytest.approx(-0.01, abs=1e-9)
    assert np.median(gap[:, 1]) == pytest.approx(0.01, abs=1e-9)
    # once the disturbance is over (0.3 s) the desired ZMP stays inside the soles: the actual one is it exactly
    assert np.abs(tr["zmp_actual"][300:, :2] - tr["zmp_desired"][300:, :2]).max() == 0.0


def test_case_4_noise_barely_reaches_the_com(foot_guided_runs):
    noisy, clean = foot_guided_runs[4].trace, foot_guided_runs[1].trace
    n = min(noisy.n, clean.n)
    zmp_dev = np.abs(noisy["zmp_actual"][:n, :2] - noisy["zmp_desired"][:n, :2]).max()
    com_dev = np.abs(noisy["com"][:n, :2] - clean["com"][:n, :2]).max()
    assert zmp_dev > 9e-3 and com_dev < 0.1 * zmp_dev  # measured 1.0e-2 m and 7.4e-4 m


def test_paper_observation_sway(foot_guided_runs):
    """Lateral COM sway larger in Case I than in Case II, ZMP sway smaller (the paper, Figs. 3-4)."""
    s1, s2 = lateral_sway(foot_guided_runs[1]), lateral_sway(foot_guided_runs[2])
    assert s1["com"] > s2["com"]
    assert s1["zmp"] < s2["zmp"]


@pytest.mark.parametrize("case", [1, 2])
def test_preview_control_completes_cases_1_and_2(scenarios_dir, case):
    r = run_scenario(load(scenarios_dir / f"paper_case_{case}.toml"), "preview")
    assert r.completed and len(r.walker.landings) == 4
