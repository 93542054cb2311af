"""The virtual tractor (eqs. 28-32): NURBS path, arrival at landing, catch-up, clearance over the ground."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from controller.tractor import NurbsCurve, VirtualTractor, predict_tow, predicted_touchdown, swing_path
from models.terrain import Block, Terrain

HEEL, TOE = 0.04, 0.05


def _swing(path, T, dt=1e-3, p0=None, kick=None):
    tractor = VirtualTractor(path)
    tractor.start()
    p = path.evaluate(0.0)[0].copy() if p0 is None else np.array(p0, dtype=float)
    v = np.zeros(3)
    n = int(round(T / dt))
    history = []
    for k in range(n):
        if kick is not None and k == n // 3:
            v = v + kick
        p, v, _ = tractor.step((n - k) * dt, dt, p, v)
        history.append(tractor.state.s)
    return tractor, p, v, np.array(history)


def test_nurbs_derivative_matches_finite_differences():
    rng = np.random.default_rng(3)
    curve = NurbsCurve(rng.normal(size=(7, 3)), np.array([1.0, 3.0, 1.0, 0.7, 1.0, 3.0, 1.0]))
    for s in (0.05, 0.2, 0.26, 0.5, 0.74, 0.9):
        _, d = curve.evaluate(s)
        e = 1e-6
        fd = (curve.evaluate(s + e)[0] - curve.evaluate(s - e)[0]) / (2 * e)
        assert np.allclose(d, fd, rtol=0.0, atol=1e-8)  # measured <= 2.2e-9
    assert np.allclose(curve.evaluate(0.0)[0], curve.control_points[0])
    assert np.allclose(curve.evaluate(1.0)[0], curve.control_points[-1])


@pytest.mark.parametrize("T", [0.3, 0.5, 0.8, 1.4])
def test_tractor_arrives_at_landing_and_the_foot_catches_up(T):
    landing = np.array([0.25, 0.05, 0.0])
    path = swing_path(np.array([0.0, 0.05, 0.0]), landing, None, 0.02, HEEL, TOE)
    tractor, p, v, s = _swing(path, T)
    assert tractor.state.s == pytest.approx(1.0, abs=1e-9) and tractor.state.s_rate == pytest.approx(0.0, abs=1e-9)
    assert s[int(0.9 * len(s))] < 1.0  # delivered on time, not early
    assert np.all(np.diff(s) >= -1e-9)  # never runs backwards on an undisturbed swing
    assert np.linalg.norm(p - landing) < 2e-3  # measured 1.9e-3 m at T 0.3 s down to 4.5e-5 m at 1.4 s


def test_a_knocked_foot_is_towed_back():
    landing = np.array([0.25, 0.05, 0.0])
    path = swing_path(np.array([0.0, 0.05, 0.0]), landing, None, 0.03, HEEL, TOE)
    _, p, _, _ = _swing(path, 0.8, kick=np.array([0.0, 0.5, 0.3]))  # 0.5 m/s sideways, 0.3 up
    assert np.linalg.norm(p - landing) < 1e-3  # measured 3.0e-4 m (undisturbed at T 0.8 s: 2.5e-4 m)


def test_flat_ground_still_lifts_the_foot():
    path = swing_path(np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.0, 0.0]), Terrain("flat"), 0.02, HEEL, TOE)
    assert path.points[:, 2].max() == pytest.approx(0.02, abs=1e-6)


def _ground_profiles():
    step_up = st.builds(lambda x, h: Terrain("stairs", start=x, rise=h, run=1.0, count=1),
                        st.floats(0.10, 0.20), st.floats(0.01, 0.10))
    step_down = st.builds(lambda x, h: Terrain("stairs", start=x, rise=-h, run=1.0, count=1),
                          st.floats(0.10, 0.20), st.floats(0.01, 0.10))
    block = st.builds(lambda x0, w, h: Terrain("blocks", blocks=(Block(x0, x0 + w, h),)),
                      st.floats(0.08, 0.15), st.floats(0.02, 0.08), st.floats(0.01, 0.08))
    return st.one_of(step_up, step_down, block, st.just(Terrain("flat")))


def _under_sole(terrain, x):
    return max(terrain.max_height_between(x - HEEL, x + TOE)[1], 0.0)


@settings(max_examples=60, deadline=None)
@given(terrain=_ground_profiles(), x_land=st.floats(0.28, 0.45), y0=st.floats(-0.1, 0.1),
       dy=st.floats(-0.05, 0.05), h=st.floats(0.01, 0.05))
def test_path_clears_the_ground_by_h(terrain, x_land, y0, dy, h):
    x0 = 0.0
    assume(terrain.tread_bounds(x0)[1] >= x0 + TOE and terrain.tread_bounds(x_land)[0] <= x_land - HEEL)
    assume(terrain.tread_bounds(x_land)[1] >= x_land + TOE)
    p0 = np.array([x0, y0, terrain.height_at(x0)])
    p6 = np.array([x_land, y0 + dy, terrain.height_at(x_land)])
    path = swing_path(p0, p6, terrain, h, HEEL, TOE)
    pts = path.points
    x_h, z_h = terrain.max_height_between(x0 - HEEL, x_land + TOE)
    # 1. the path clears the highest ground point by h ...
    above = [p[2] for p in pts if abs(p[0] - np.clip(x_h, x0, x_land)) < 2e-3]
    assert max(above) >= z_h + h - 1e-6
    # 2. ... and everywhere between the soles' footprints its sole is above the ground under it, by h where
    # the ground is at its highest (the sole plane away from takeoff and landing)
    for p in pts:
        ground = _under_sole(terrain, p[0])
        assert p[2] >= ground - 1e-6
        if ground >= z_h - 1e-9 and x0 + 0.01 < p[0] < x_land - 0.01 and p[2] < ground + h - 1e-6:
            # near the landing tread's own height, the descent onto it is allowed
            assert abs(ground - p6[2]) < 1e-9 or abs(ground - p0[2]) < 1e-9


def test_vectorised_sampling_equals_pointwise_evaluation():
    rng = np.random.default_rng(1)
    curve = NurbsCurve(rng.normal(size=(7, 3)), np.array([1.0, 3.0, 1.0, 0.7, 1.0, 3.0, 1.0]))
    pointwise = np.array([curve.evaluate(s)[0] for s in np.linspace(0.0, 1.0, 101)])
    assert np.allclose(curve.sample(101), pointwise, atol=1e-12)


def test_tractor_step_is_the_numpy_form_of_eqs_29_32():
    """The float form of the tractor's step and of the arc-length lookup equal the array expressions of eqs.
    29-32 and the linear interpolation of the tabulated path, bit for bit, over a whole towed swing."""
    path = swing_path(np.array([0.0, 0.1, 0.0]), np.array([0.25, 0.12, 0.0]), None, 0.05)
    tractor = VirtualTractor(path, 1.0, 2.0 / 3.0)
    tractor.start()
    p, v = np.array([0.0, 0.1, 0.0]), np.zeros(3)
    s, s_rate, position, tangent = 0.0, 0.0, path.points[0].copy(), path._tangents[0]
    dt, T = 1e-3, 0.6
    for k in range(600):
        remaining = T - k * dt
        Tc = max(remaining, tractor.min_time)
        aT = max(tractor.alpha * Tc, tractor.min_time)
        f_vt = 6.0 / aT * ((position - p) / aT - 2.0 * v / 3.0)
        u_a = 6.0 / Tc * ((1.0 - s) / Tc - 2.0 * s_rate / 3.0)
        s_acc = u_a - tractor.foot_mass / tractor.mass * float(f_vt @ tangent) / path.length
        s, s_rate = s + (s_rate * dt + 0.5 * s_acc * dt * dt), s_rate + s_acc * dt
        s, s_rate = (1.0, min(s_rate, 0.0)) if s >= 1.0 else ((0.0, max(s_rate, 0.0)) if s < 0.0 else (s, s_rate))
        d = s * path.length
        i = max(min(int(np.searchsorted(path.cumulative, d, side="right")) - 1, len(path._tangents) - 1), 0)
        seg = path.cumulative[i + 1] - path.cumulative[i]
        w = (d - path.cumulative[i]) / seg if seg > 1e-12 else 0.0
        position, tangent = path.points[i] + w * (path.points[i + 1] - path.points[i]), path._tangents[i]
        p_ref, v_ref, a_ref = tractor.step(remaining, dt, p, v)
        assert p_ref.tolist() == (p + v * dt + 0.5 * f_vt * dt * dt).tolist()
        assert v_ref.tolist() == (v + f_vt * dt).tolist() and a_ref.tolist() == f_vt.tolist()
        assert tractor.position.tolist() == position.tolist() and tractor.state.s == s
        p, v = p_ref, v_ref


def _final_approach_speed(path, duration: float) -> float:
    """[m/s] vertical speed of the predicted towed foot when it first comes within 2 mm of the path's end height
    after the top (the touchdown of a path ending `touchdown_depth` ~ 2-5 mm below the ground)."""
    towed = predict_tow(path, duration, dt=1e-3)
    z = towed[:, 2] - towed[-1, 2]
    top = int(np.argmax(z))
    i = top + int(np.argmax(z[top:] < 2e-3))
    return float((towed[i, 2] - towed[i - 1, 2]) / 1e-3)


def test_weighted_approach_keeps_the_geometry_and_slows_the_touchdown():
    p0, p1 = np.array([0.0, 0.1, 0.0]), np.array([0.25, 0.1, -0.005])
    plain = swing_path(p0, p1, None, 0.04)
    slowed = swing_path(p0, p1, None, 0.04, approach_height=0.02, approach_factor=4.0)
    assert np.array_equal(plain.points, slowed.points) and plain.length == slowed.length
    # s is still a monotone parameter from takeoff to landing; the final approach takes a larger share of s, so
    # the arc share runs ahead of s before it
    s = np.linspace(0.0, 1.0, 201)
    share = np.array([slowed.arc_fraction(x) for x in s])
    assert share[0] == 0.0 and share[-1] == pytest.approx(1.0, abs=1e-12) and np.all(np.diff(share) >= 0.0)
    assert slowed.arc_fraction(0.9) > 0.9 and plain.arc_fraction(0.9) == 0.9
    # |dp/ds| reported per segment = the finite difference of the position along s
    for x in (0.3, 0.95, 0.99):
        h = 1e-7
        fd = np.linalg.norm(slowed.evaluate(x + h)[0] - slowed.evaluate(x - h)[0]) / (2 * h)
        assert slowed.evaluate_with_speed(x)[2] == pytest.approx(fd, rel=1e-5)
    # measured: 0.35 -> 0.18 m/s 2 mm above the path's end (T 0.96 s, 0.25 m step, 0.04 m clearance)
    v_plain, v_slowed = _final_approach_speed(plain, 0.96), _final_approach_speed(slowed, 0.96)
    assert v_plain < -0.33 and -0.2 < v_slowed < 0.0


def test_plain_arc_length_is_unchanged_by_the_weighting_code():
    """approach_factor 1 (the default) gives the plain arc-length parameter: s is the arc share, |dp/ds| = L."""
    path = swing_path(np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.1, 0.1]), None, 0.04, approach_height=0.02)
    for x in (0.0, 0.37, 1.0):
        assert path.arc_fraction(x) == x
        assert path.evaluate_with_speed(x)[2] == path.length


def test_predicted_touchdown_is_where_the_towed_foot_reaches_the_ground():
    """A path ending `depth` below the landing point: the predicted towed foot is above the ground one sample
    before the predicted touchdown and on it then; the slowed approach moves the touchdown earlier (measured leads
    before T: 15 ms plain, 29 ms with the final 3 cm counted 3x)."""
    p0, depth, T = np.array([0.0, 0.1, 0.0]), 0.005, 0.96
    p1 = np.array([0.25, 0.1, -depth])
    leads = []
    for kwargs in ({}, {"approach_height": 0.03, "approach_factor": 3.0}):
        path = swing_path(p0, p1, None, 0.04, **kwargs)
        t = predicted_touchdown(path, T, depth, dt=1e-3)
        towed = predict_tow(path, T, dt=1e-3)
        i = int(round(t / 1e-3))
        assert towed[i, 2] <= 0.0 < towed[i - 1, 2]
        leads.append(T - t)
    assert 0.005 < leads[0] < 0.025 and leads[1] > leads[0] + 0.01
