"""Landing-point modification (controller.landing): the exact inverse of the ZOH law in the landing point, and
the limits a modified landing is held to (the reach disc, the stepping foot's own side)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import foot_guided as fg
from controller import landing as ld
from controller.support import Side, SoleShape

EPS = np.finfo(float).eps
G1_SOLE = SoleShape(0.18, 0.06, 0.09)  # models/g1.py: sole 0.18 x 0.06 m, reach 0.35 m
G1_REACH = 0.35  # [m]

xy = lambda lo, hi: st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(np.array)


@st.composite
def law_inputs(draw):
    """A capture point, pivot, zeta over a humanoid's range (COM 0.07 - 1.1 m over the sole), dt and a horizon
    of at most 1.5 s."""
    dt = draw(st.sampled_from([5e-4, 1e-3, 2e-3]))
    return dict(cp=draw(xy(-0.3, 0.3)), zeta=draw(st.floats(3.0, 12.0)),
                remaining_ticks=draw(st.integers(1, int(1.5 / dt))), dt=dt, p_pivot=draw(xy(-0.2, 0.2)))


@settings(max_examples=120, deadline=None)
@given(args=law_inputs(), zmp_target=xy(-0.3, 0.3))
def test_the_landing_for_a_zmp_makes_the_law_return_that_zmp(args, zmp_target):
    # Measured <= 5.2e-14 m over 50 000 random cases (worst at N = 1, where the law's gain is ~1 / (zeta dt)).
    landing = ld.landing_for_zmp(zmp_target=zmp_target, **args)
    zmp = fg.desired_zmp_zoh(p_landing=landing, **args)
    assert np.abs(zmp - zmp_target).max() <= 1e-12


@settings(max_examples=120, deadline=None)
@given(args=law_inputs(), p_landing=xy(-0.5, 0.5))
def test_the_law_inverted_gives_back_the_landing_point(args, p_landing):
    """The other way round the landing point comes back multiplied by a^N = exp(zeta N dt) (the law weighs it
    by a^-N), so does the ZMP's rounding: |error| <= 4 eps a^N [m] (measured <= 0.8 eps a^N; 1e-14 m for
    a^N < 20, 3e-9 m at a^N = 7e7)."""
    zmp = fg.desired_zmp_zoh(p_landing=p_landing, **args)
    back = ld.landing_for_zmp(zmp_target=zmp, **args)
    growth = math.exp(args["zeta"] * args["remaining_ticks"] * args["dt"])
    assert np.abs(back - p_landing).max() <= 4.0 * EPS * max(growth, 1.0)


def test_the_inverse_is_affine_in_the_zmp_with_the_laws_own_gain():
    # The two slopes, by central differences of each function, are reciprocal (both functions are affine).
    args = dict(cp=np.array([0.03, -0.02]), zeta=math.sqrt(9.8 / 0.8), remaining_ticks=300, dt=1e-3,
                p_pivot=np.array([0.0, -0.085]))
    z0, h = np.array([0.01, -0.08]), 1e-4
    slope_inverse = (ld.landing_for_zmp(zmp_target=z0 + [h, 0.0], **args)
                     - ld.landing_for_zmp(zmp_target=z0 - [h, 0.0], **args))[0] / (2 * h)
    l0 = ld.landing_for_zmp(zmp_target=z0, **args)
    slope_law = (fg.desired_zmp_zoh(p_landing=l0 + [h, 0.0], **args)
                 - fg.desired_zmp_zoh(p_landing=l0 - [h, 0.0], **args))[0] / (2 * h)
    assert slope_inverse * slope_law == pytest.approx(1.0, abs=1e-12)  # measured 1.6e-14 off
    assert slope_law < 0.0  # a landing point further ahead needs the ZMP further back (eq. 9's -exp(-zeta T))


# ---- reachable_landing ---------------------------------------------------------------------------------------
def _lateral_offset(p, pivot, side):
    return side.lateral_sign * (p[1] - pivot[1])


@settings(max_examples=300, deadline=None)
@given(demand=xy(-1.0, 1.0), pivot=xy(-0.2, 0.2), side=st.sampled_from(list(Side)),
       reach=st.floats(0.2, 1.0), gap=st.floats(0.0, 0.05))
def test_a_reachable_landing_is_in_the_disc_and_on_the_feet_own_side(demand, pivot, side, reach, gap):
    p = ld.reachable_landing(demand, pivot, side, G1_SOLE, reach, gap)
    assert np.linalg.norm(p - pivot) <= reach * (1.0 + 1e-12)
    assert _lateral_offset(p, pivot, side) > 0.0  # never crosses the pivot foot's line
    # a demand already satisfying both limits is left exactly where it is
    if np.linalg.norm(demand - pivot) <= reach and _lateral_offset(demand, pivot, side) >= G1_SOLE.width + gap:
        np.testing.assert_array_equal(p, demand)
    # inside the disc the lateral clearance holds
    if np.linalg.norm(demand - pivot) <= 0.5 * reach and reach >= 2.0 * (G1_SOLE.width + gap):
        assert _lateral_offset(p, pivot, side) >= G1_SOLE.width + gap - 1e-12


def test_a_demand_toward_the_pivots_line_is_moved_out_by_the_sole_width_and_gap():
    pivot = np.array([0.3, -0.1185])
    p = ld.reachable_landing(np.array([0.45, -0.15]), pivot, Side.LEFT, G1_SOLE, G1_REACH)
    np.testing.assert_allclose(p, [0.45, -0.1185 + 0.06 + 0.02], atol=1e-15)


def test_the_lateral_clearance_survives_the_reach_limit():
    pivot = np.array([0.3, -0.1185])
    p = ld.reachable_landing(np.array([0.7, -0.1185]), pivot, Side.LEFT, G1_SOLE, G1_REACH)
    assert np.linalg.norm(p - pivot) <= G1_REACH * (1.0 + 1e-12)
    assert _lateral_offset(p, pivot, Side.LEFT) >= G1_SOLE.width + 0.02 - 1e-12
    np.testing.assert_allclose(p, [0.3 + np.sqrt(0.35 ** 2 - 0.08 ** 2), -0.1185 + 0.08], atol=1e-15)


@settings(max_examples=300, deadline=None)
@given(demand=xy(-1.0, 1.0), pivot=xy(-0.2, 0.2), side=st.sampled_from(list(Side)),
       reach=st.floats(0.2, 1.0), gap=st.floats(0.0, 0.05), yaw=st.floats(-math.pi, math.pi))
def test_the_feet_own_side_is_taken_in_the_pivot_feet_frame(demand, pivot, side, reach, gap, yaw):
    """Turned by yaw, the same demand gives the same landing turned by yaw: walking the other way round the
    left foot's side is world -y (world-frame clamping crossed the legs at yaw pi)."""
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    p0 = ld.reachable_landing(demand, pivot, side, G1_SOLE, reach, gap)
    p = ld.reachable_landing(pivot + R @ (demand - pivot), pivot, side, G1_SOLE, reach, gap, yaw_pivot=yaw)
    np.testing.assert_allclose(p, pivot + R @ (p0 - pivot), atol=1e-12)
    lateral = side.lateral_sign * float(np.array([-math.sin(yaw), math.cos(yaw)]) @ (p - pivot))
    assert lateral > 0.0


def test_walking_the_other_way_round_a_right_landing_stays_on_world_plus_y():
    """TALOS walking toward -x (yaw pi), a landing demand a few mm inward is kept on the right foot's side, not
    thrown 0.3 m across the left foot (measured before: (-0.511, 0.085) -> (-0.512, -0.234))."""
    pivot = np.array([-0.361, -0.085])
    p = ld.reachable_landing(np.array([-0.512, 0.080]), pivot, Side.RIGHT, G1_SOLE, 0.45, yaw_pivot=math.pi)
    np.testing.assert_allclose(p, [-0.512, 0.080], atol=1e-12)
    p = ld.reachable_landing(np.array([-0.512, -0.070]), pivot, Side.RIGHT, G1_SOLE, 0.45, yaw_pivot=math.pi)
    np.testing.assert_allclose(p, [-0.512, -0.085 + 0.06 + 0.02], atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(demand=xy(-1.0, 1.0), pivot=xy(-0.2, 0.2), side=st.sampled_from(list(Side)),
       gap=st.floats(0.0, 0.05), yaw=st.floats(-math.pi, math.pi))
def test_a_landing_crosses_the_legs_exactly_where_the_reach_clamp_moves_it_out(demand, pivot, side, gap, yaw):
    """`crosses_legs` is the clamp's own lateral test: a demand it accepts inside an unlimited reach is left
    where it is, one it rejects is moved (to the sole width and gap from the pivot's side)."""
    crosses = ld.crosses_legs(demand, pivot, side, G1_SOLE, gap, yaw_pivot=yaw)
    p = ld.reachable_landing(demand, pivot, side, G1_SOLE, 10.0, gap, yaw_pivot=yaw)
    assert crosses == (not np.array_equal(p, np.asarray(demand)[:2]))
    if crosses:
        assert side.lateral_sign * ld.pivot_frame(p, pivot, yaw)[1] == pytest.approx(G1_SOLE.width + gap, abs=1e-12)


def test_the_pivot_frame_is_forward_and_lateral_of_the_pivot_foot():
    forward, lateral = ld.pivot_frame(np.array([1.0, 2.5]), np.array([1.0, 0.5]), 0.5 * math.pi)
    assert (forward, lateral) == pytest.approx((2.0, 0.0), abs=1e-15)  # heading +y: 2 m straight ahead
    assert ld.pivot_frame([0.3, -0.2], [0.1, 0.1], 0.0) == pytest.approx((0.2, -0.3), abs=1e-15)


def _capture_point_after_push(margin, zeta, mass, duration, impulse, dt=1e-5):
    """x = cp - edge [m] at the push's end, the LIPM integrated with the ZMP on the edge (semi-implicit Euler)."""
    x, v, force = -margin, 0.0, impulse / duration  # the COM starts at rest, its capture point at -margin
    for _ in range(int(round(duration / dt))):
        a = zeta * zeta * x + force / mass  # x as the COM's offset from the edge (eq. 1, the ZMP on the edge)
        v += a * dt
        x += v * dt
    return x + v / zeta


@pytest.mark.parametrize("margin,zeta,mass,duration", [(0.077, 3.356, 90.3, 0.1), (0.05, 3.853, 33.3, 0.1),
                                                      (0.02, 3.0, 60.0, 0.3)])
def test_the_outward_impulse_limit_leaves_the_capture_point_on_the_edge(margin, zeta, mass, duration):
    limit = ld.outward_impulse_limit(margin, zeta, mass, duration)
    assert _capture_point_after_push(margin, zeta, mass, duration, limit) == pytest.approx(0.0, abs=2e-6)
    assert _capture_point_after_push(margin, zeta, mass, duration, 1.01 * limit) > 0.0  # beyond: outside
    assert _capture_point_after_push(margin, zeta, mass, duration, 0.99 * limit) < 0.0


def test_the_outward_impulse_limit_of_a_short_push_is_the_capture_points_jump():
    # d -> 0: I / (m zeta) = margin; the talos figures: 27.5 N s from 77.0 mm at its walk's zeta
    assert ld.outward_impulse_limit(0.05, 3.0, 60.0, 1e-7) == pytest.approx(60.0 * 3.0 * 0.05, rel=1e-6)
    assert ld.outward_impulse_limit(0.077, 3.356, 90.3, 0.1) == pytest.approx(27.5, abs=0.05)
    assert ld.outward_impulse_limit(-0.01, 3.0, 60.0, 0.1) == 0.0  # already outside: nothing survives


def test_push_limits_rows(scenarios_dir, capsys):
    """The point mass of the paper's Case I: one row per onset, from the walk's own capture point (in the double
    support before the first lift-off, for the first step: the left foot swings, the right one is its stance);
    none for a push that outlasts the single support, or past the run."""
    from tools.cli import main

    assert main(["push-limits", str(scenarios_dir / "paper_case_1.toml"), "--onsets", "0.1,1.0,1.55,99"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == ("paper-case-1 [foot_guided], robot mass 6.0 kg, pushes of 0.1 s toward the stance foot's "
                        "side; the walk without pushes completed")
    for line, expected in zip(lines[2:4], (("0.100", "double_support", "right"), ("1.000", "single_support", "left"))):
        onset, phase, stance, zeta, margin, impulse = line.split()
        assert (onset, phase, stance) == expected
        assert float(impulse) == pytest.approx(ld.outward_impulse_limit(float(margin) / 1e3, float(zeta), 6.0, 0.1),
                                               abs=0.06)
    assert lines[4].endswith("(the push outlasts the single support)")
    assert lines[5].split()[:2] == ["99.000", "-"] and lines[5].endswith("(after the run)")
    assert main(["push-limits", str(scenarios_dir / "paper_case_1.toml"), "--onsets", "3.4"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[2].split() == ["3.400", "settle", "-", "-", "-", "-",
                                                                       "(settling)"]
