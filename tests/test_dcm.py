"""DCM tracking baseline (controller.dcm, controller.planners.DcmPlanner) on the point mass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import dcm
from controller.planners import DCM_GAIN, DcmPlanner, StepContext, dcm_plan
from controller.support import Side
from controller.types import EventKind, Footstep
from tools.cli import main
from tools.loop import run_scenario
from tools.scenario import load

OMEGA = math.sqrt(9.8 / 0.3)  # [1/s] the paper's COM height
PAPER_STEPS = [Footstep(Side.LEFT, np.array([0.12, 0.02, 0.0])), Footstep(Side.RIGHT, np.array([0.15, -0.13, 0.0])),
               Footstep(Side.LEFT, np.array([0.30, -0.05, 0.0])), Footstep(Side.RIGHT, np.array([0.30, -0.15, 0.0]))]
PAPER_FEET = {Side.LEFT: np.array([0.0, 0.05, 0.0]), Side.RIGHT: np.array([0.0, -0.05, 0.0])}


def _walk_reference(planner: DcmPlanner, step_ticks: list[int], dt: float):
    """Drive the planner's reference as the walker would (landing tick = step start + step length), the COM
    resting at the origin at tick 0. Returns (ticks, xi_ref (K, 2), p_ref (K, 2), step index (K,))."""
    xi, p, idx = [], [], []
    k = 0
    for step, n in enumerate(step_ticks):
        pivot = planner.plan[step].p_pivot  # the feet where planned: no landing offset
        for j in range(n):
            ctx = StepContext(k, dt, OMEGA, np.zeros(2), np.zeros(2), None, pivot, np.zeros(2), n - j)
            x, z = planner.reference(ctx)
            xi.append(x.copy())
            p.append(z.copy())
            idx.append(planner.step_index)
            k += 1
    return np.arange(k), np.array(xi), np.array(p), np.array(idx)


def test_step_dcm_obeys_the_dcm_dynamics_and_ends_at_the_end_of_step_dcm():
    p_i, xi_eos, T, h = np.array([0.1, -0.05]), np.array([0.2, 0.03]), 0.8, 1e-6
    for t in (0.0, 0.3, 0.79):
        rate = (dcm.step_dcm(p_i, xi_eos, OMEGA, t + h, T) - dcm.step_dcm(p_i, xi_eos, OMEGA, t - h, T)) / (2 * h)
        np.testing.assert_allclose(rate, OMEGA * (dcm.step_dcm(p_i, xi_eos, OMEGA, t, T) - p_i), atol=1e-7)
    np.testing.assert_allclose(dcm.step_dcm(p_i, xi_eos, OMEGA, T, T), xi_eos, atol=1e-15)


def test_ramp_dcm_obeys_the_dcm_dynamics_under_its_moving_zmp():
    p_a, p_b, tau, xi_end, h = np.array([0.0, 0.05]), np.array([0.1, -0.05]), 0.28, np.array([0.12, 0.0]), 1e-6
    for t in (0.01, 0.14, 0.27):
        up, down = dcm.ramp_dcm(p_a, p_b, tau, xi_end, OMEGA, t + h)[0], dcm.ramp_dcm(p_a, p_b, tau, xi_end, OMEGA, t - h)[0]
        xi, p = dcm.ramp_dcm(p_a, p_b, tau, xi_end, OMEGA, t)
        np.testing.assert_allclose((up - down) / (2 * h), OMEGA * (xi - p), atol=1e-7)
    np.testing.assert_allclose(dcm.ramp_dcm(p_a, p_b, tau, xi_end, OMEGA, tau)[0], xi_end, atol=1e-15)


def test_backward_recursion_ends_at_rest_on_the_last_point():
    points = np.array([[0.0, 0.0], [0.0, -0.05], [0.12, 0.02], [0.15, -0.13], [0.3, -0.1]])
    xi = dcm.eos_dcm(points, OMEGA, 0.8)
    np.testing.assert_array_equal(xi[-1], points[-1])  # at rest there: xi' = omega (xi - p) = 0
    for i in range(len(points) - 1):  # each step's DCM, started at the previous end, reaches its own end
        start = points[i + 1] + (xi[i + 1] - points[i + 1]) * math.exp(-OMEGA * 0.8)
        np.testing.assert_allclose(start, xi[i], atol=1e-15)


def test_plan_is_continuous_at_step_boundaries_and_comes_to_rest_between_the_final_feet():
    plan, rest = dcm_plan(PAPER_FEET, PAPER_STEPS, OMEGA, 0.8, 0.28)
    np.testing.assert_allclose(rest, [0.30, -0.10], atol=1e-15)
    np.testing.assert_allclose(plan[-1].xi_eos, rest, atol=1e-15)
    for a, b in zip(plan[:-1], plan[1:]):  # DCM at the end of step i = DCM at the start of step i + 1
        start = dcm.step_dcm(b.p_pivot, b.xi_eos, OMEGA, 0.0, b.t_end)
        np.testing.assert_allclose(start, a.xi_eos, atol=1e-12)


def test_planner_reference_is_continuous_and_satisfies_the_dynamics_over_the_whole_plan():
    """Tick by tick, through the standing transfer and every step boundary: xi_ref' = omega (xi_ref - p_ref)
    (central differences) and no jump in xi_ref."""
    dt = 0.001
    planner = DcmPlanner(OMEGA, dt, PAPER_FEET, PAPER_STEPS, 0.8, 0.28)
    _, xi, p, idx = _walk_reference(planner, [800] * 4, dt)
    assert list(np.unique(idx)) == [0, 1, 2, 3]
    rate = (xi[2:] - xi[:-2]) / (2 * dt)
    residual = rate - OMEGA * (xi[1:-1] - p[1:-1])
    inside = np.ones(len(residual), dtype=bool)
    for boundary in (799, 800, 1599, 1600, 2399, 2400, 279, 280):  # one-sided there (p_ref jumps at a landing)
        inside[boundary - 1] = False
    assert np.abs(residual[inside]).max() < 2e-3  # [m/s]: O(dt^2) of the exponential, ~0.1 % of the rate
    assert np.abs(np.diff(xi, axis=0)).max() < 1e-3  # [m] per tick: no step in the reference
    # From rest where the COM stands, the transfer ends on the pivot with the backward-planned DCM.
    np.testing.assert_allclose(xi[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p[280], PAPER_FEET[Side.RIGHT][:2], atol=1e-12)


def test_dcm_error_decays_at_k_xi_on_the_exact_lipm():
    """e' = -k_xi e: the feedback of eq. D8 on the exact COM-ZMP model (ZMP held over each 1 ms tick)."""
    dt, xi_ref, p_ref = 0.001, np.array([0.01, 0.0]), np.array([0.01, 0.0])  # a reference at rest
    x, v = np.array([0.03, -0.02]), np.zeros(2)
    e0 = dcm.dcm(x, v, OMEGA) - xi_ref
    for _ in range(300):
        p = dcm.feedback_zmp(p_ref, dcm.dcm(x, v, OMEGA), xi_ref, OMEGA, DCM_GAIN)
        c, s = math.cosh(OMEGA * dt), math.sinh(OMEGA * dt)
        x, v = p + (x - p) * c + v * s / OMEGA, (x - p) * OMEGA * s + v * c
    # Per tick the error is scaled by e^(omega dt) - (e^(omega dt) - 1)(1 + k_xi/omega) = 1 - k_xi (e^(omega dt) - 1)/omega
    per_tick = 1.0 - DCM_GAIN * math.expm1(OMEGA * dt) / OMEGA
    np.testing.assert_allclose(dcm.dcm(x, v, OMEGA) - xi_ref, e0 * per_tick**300, rtol=1e-9)
    np.testing.assert_allclose(per_tick**300, math.exp(-DCM_GAIN * 0.3), rtol=5e-3)  # the continuous rate


def test_a_step_that_ends_early_re_anchors_the_reference():
    dt = 0.001
    planner = DcmPlanner(OMEGA, dt, PAPER_FEET, PAPER_STEPS, 0.8, 0.28)
    _, xi, _, idx = _walk_reference(planner, [790, 800, 800, 800], dt)  # the first touchdown 10 ms early
    assert idx[789] == 0 and idx[790] == 1
    expected = dcm.step_dcm(planner.plan[1].p_pivot, planner.plan[1].xi_eos, OMEGA, 0.0, 0.8)
    np.testing.assert_allclose(xi[790], expected, atol=1e-12)  # step 1 starts at its own start


@pytest.mark.parametrize("case", ["paper_case_1", "paper_case_2", "paper_case_3", "paper_case_4"])
def test_paper_cases_complete_with_dcm(case, scenarios_dir):
    r = run_scenario(load(scenarios_dir / f"{case}.toml"), "dcm")
    assert r.completed and len(r.walker.landings) == 4
    assert r.walker.extension_count == 0
    assert not any(e.kind is EventKind.LANDING_MODIFIED for e in r.walker.events)


def _pushed(tmp_path, scenarios_dir, force_y: float):
    text = (scenarios_dir / "paper_case_1.toml").read_text()
    path = tmp_path / f"push_{force_y}.toml"
    # 0.1 s at mid single support of step 1 (t 0.8-1.6 s for DCM, which lifts off at the landing), toward the
    # swinging right foot.
    path.write_text(text + f'\n[[disturbances]]\nkind = "push"\nstart = 1.2\nduration = 0.1\n'
                           f'force = [0.0, {force_y}, 0.0]\n')
    return load(path)


def test_dcm_survives_a_small_lateral_push_but_falls_where_the_foot_guided_law_steps_out(tmp_path, scenarios_dir):
    """Measured thresholds (6 kg point mass, 0.1 s push toward the swing side): DCM tracking 11.1-11.3 N,
    the foot-guided law (landing modification) 31.8-32.0 N."""
    assert run_scenario(_pushed(tmp_path, scenarios_dir, -10.0), "dcm").completed
    fell = run_scenario(_pushed(tmp_path, scenarios_dir, -13.0), "dcm")
    assert fell.fall_reason is not None
    for force in (-13.0, -30.0):
        r = run_scenario(_pushed(tmp_path, scenarios_dir, force), "foot_guided")
        assert r.completed
        assert any(e.kind is EventKind.LANDING_MODIFIED for e in r.walker.events)


def test_dcm_with_online_allocation_is_refused(capsys, scenarios_dir):
    path = scenarios_dir / "smoke_flat.toml"
    assert main(["run", str(path), "--planner", "dcm", "--quiet", "--no-recording"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"footguided: error: {path}: walk.goal: DCM tracking needs a footstep list")


# ---- slow suite: full body --------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name,ss_mean", [("talos_flat", 0.0021), ("g1_flat", 0.0064)])
def test_full_body_ten_step_walk_with_dcm(name, ss_mean, scenarios_dir):
    """Measured single-support |desired ZMP - COP| means: TALOS 2.1 mm, G1 6.4 mm (foot-guided 3.4, 5.3)."""
    r = run_scenario(load(scenarios_dir / f"{name}.toml"), "dcm")
    assert r.completed, r.fall_reason
    assert len(r.walker.landings) == 10
    assert max(landing.error for landing in r.walker.landings) < 0.005
    assert r.extra["zmp_tracking"]["single_support"]["mean"] < 1.2 * ss_mean


@pytest.mark.slow
@pytest.mark.parametrize("planner,force,survives", [("dcm", 175.0, True), ("dcm", 180.0, False),
                                                    ("foot_guided", 300.0, True), ("foot_guided", 310.0, False)])
def test_talos_lateral_push_dcm_vs_foot_guided(planner, force, survives, tmp_path, scenarios_dir):
    """0.1 s on the base at mid single support (t = 1.75 s), toward the pivot's outside: DCM tracking survives
    150-175 N and falls at 180, 190, 210 N; the foot-guided law (landing-point modification) survives 300 N and
    falls at 310 N (measured with the ZMP compensation's touchdown-only hold: 1.71x). With the stabilizer before
    that hold DCM 180 / 185 N and the law 300 / 310 N, falling at 320, 330, 380 N too. Before the stabilizer DCM
    175 / 180 N and the law 285 N, falling at 290 N, surviving 295 N and falling from 300 N; before TALOS's 4 ms
    multibody ZMP compensation 170 / 290 N, before the gentle touchdowns 160 / 270 N, with the 5 mm touchdown
    depth 165 / 265 N, with the compensation on the reference's own COP 110 / 185 N."""
    text = (scenarios_dir / "talos_flat.toml").read_text()
    path = tmp_path / "talos_push.toml"
    path.write_text(text + f'\n[[disturbances]]\nkind = "push"\nstart = 1.75\nduration = 0.1\n'
                           f'force = [0.0, {force}, 0.0]\n')
    r = run_scenario(load(path), planner)
    assert r.completed is survives, r.fall_reason
