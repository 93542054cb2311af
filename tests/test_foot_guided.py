"""The foot-guided law (eq. 9): optimality, closed-loop landing, T -> 0, shapes, the duration extension."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import foot_guided as fg
from controller.support import SoleShape, SupportRegion

ZETA = math.sqrt(9.8 / 0.3)


def kkt_optimum(x0, v0, zeta, n, dt, xp, xs):
    """Brute force of the ZOH law: the ZMP sequence (n,) [m] minimising sum_k (xZ_k - xP)^2 subject to the
    capture point after n ticks equalling xs, the ZMP held over each tick of dt [s].

    Built without the capture-point recursion the law uses: the COM state (x, v) is propagated with the exact
    transition matrix of x'' = zeta^2 (x - xZ) over one tick (cosh / sinh), the final capture point is written
    as an affine function of the ZMP sequence, and the equality-constrained least squares is solved as its
    KKT system [[2 I, g], [g^T, 0]] [u; lambda] = [0; rhs] with numpy (u = xZ - xP)."""
    c, s = math.cosh(zeta * dt), math.sinh(zeta * dt)
    A = np.array([[c, s / zeta], [zeta * s, c]])  # (x, v)_{k+1} = A (x, v)_k + b xZ_k
    b = np.array([1.0 - c, -zeta * s])
    row = np.array([1.0, 1.0 / zeta])  # capture point = row . (x, v)
    rows = [row]  # row A^j, j = 0 .. n
    for _ in range(n):
        rows.append(rows[-1] @ A)
    g = np.array([rows[n - 1 - k] @ b for k in range(n)])  # d CP_n / d xZ_k
    cp_free = rows[n] @ np.array([x0, v0]) + g.sum() * xp  # CP_n with the ZMP held on the pivot
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = 2.0 * np.eye(n)
    kkt[:n, n] = kkt[n, :n] = g
    rhs = np.zeros(n + 1)
    rhs[n] = xs - cp_free
    return xp + np.linalg.solve(kkt, rhs)[:n]


def _exact_tick(x, v, zmp, zeta, dt):
    c, s = math.cosh(zeta * dt), math.sinh(zeta * dt)
    return zmp + (x - zmp) * c + v * s / zeta, (x - zmp) * zeta * s + v * c


# Measured over 300 random cases (N <= 1300, dt 1 ms): |law - KKT| <= 2e-14 m on the first ZMP and along the
# whole sequence (the KKT side loses ~N eps through the matrix powers); 1e-12 m leaves 50x.
ZOH_TOLERANCE = 1e-12  # [m]


@settings(max_examples=25, deadline=None)
@given(x0=st.floats(-0.1, 0.1), v0=st.floats(-0.5, 0.5), n=st.integers(1, 1300), xp=st.floats(-0.1, 0.1),
       xs=st.floats(-0.3, 0.3))
def test_zoh_law_equals_the_kkt_optimum_along_the_whole_step(x0, v0, n, xp, xs):
    dt = 1e-3
    optimum = kkt_optimum(x0, v0, ZETA, n, dt, xp, xs)
    # The law re-solved at every tick from the propagated state gives back the whole optimal sequence (the
    # principle of optimality), and its first ZMP is the optimum's.
    x, v = x0, v0
    for k in range(n):
        zmp = fg.desired_zmp_zoh(x + v / ZETA, ZETA, n - k, dt, xp, xs)
        assert abs(zmp - optimum[k]) <= ZOH_TOLERANCE, (k, zmp, optimum[k])
        x, v = _exact_tick(x, v, zmp, ZETA, dt)
    assert abs(x + v / ZETA - xs) <= ZOH_TOLERANCE


def test_zoh_law_for_a_time_equals_the_tick_law_at_whole_ticks():
    # The extension search's continuous-horizon form, one time or many: measured <= 1.7e-13 m apart (it takes
    # exp(-zeta T) where the tick law takes a^-N).
    rng = np.random.default_rng(0)
    for _ in range(50):
        cp, xp, xs = rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.3, 0.3, 2)
        ticks = rng.integers(1, 2000, 5)
        many = fg.zoh_zmp_for_time(cp, ZETA, ticks * 1e-3, 1e-3, xp, xs)
        assert many.shape == (5, 2)
        for row, n in zip(many, ticks):
            one = fg.desired_zmp_zoh(cp, ZETA, int(n), 1e-3, xp, xs)
            assert np.abs(row - one).max() <= 1e-12
            assert np.abs(fg.zoh_zmp_for_time(cp, ZETA, n * 1e-3, 1e-3, xp, xs) - one).max() <= 1e-12


@settings(max_examples=20, deadline=None)
@given(x0=st.floats(-0.1, 0.1), v0=st.floats(-0.5, 0.5), T=st.floats(0.2, 1.2), xp=st.floats(-0.1, 0.1),
       xs=st.floats(-0.3, 0.3))
def test_eq9_is_the_limit_of_the_discretised_optimum(x0, v0, T, xp, xs):
    """Eq. 9 against the brute-force optimum at n = 400 and 800 ticks over T: the ZOH optimum's first ZMP
    differs from eq. 9 by ~zeta dt / 2 |xZ - xP| (first order; measured ratio <= 0.4997), and Richardson's
    extrapolation 2 z_800 - z_400 cancels that term (measured <= 9.7e-6 m over 200 random cases)."""
    continuous = fg.desired_zmp(x0, v0, ZETA, T, xp, xs)
    z400 = kkt_optimum(x0, v0, ZETA, 400, T / 400, xp, xs)[0]
    z800 = kkt_optimum(x0, v0, ZETA, 800, T / 800, xp, xs)[0]
    assert abs(continuous - z800) <= 0.51 * ZETA * (T / 800) * abs(continuous - xp) + 1e-12
    assert abs(continuous - (2.0 * z800 - z400)) <= 2e-5


def test_law_sign_matches_paper_derivation_not_the_misprint():
    # CP ahead of the pivot, landing at the pivot: the ZMP must go ahead of the CP to pull it back.
    z = fg.desired_zmp(0.0, 0.2, ZETA, 0.5, 0.0, 0.0)
    assert z > 0.2 / ZETA


def _closed_loop(law, T=0.8, dt=1e-3, x0=(0.0, 0.0), v0=(0.0, 0.0), xp=(0.0, -0.05), xs=(0.12, 0.02)):
    x, v = np.array(x0), np.array(v0)
    xp, xs = np.array(xp), np.array(xs)
    n = int(round(T / dt))
    c, s = math.cosh(ZETA * dt), math.sinh(ZETA * dt)
    for k in range(n):
        zmp = law(x, v, (n - k), dt, xp, xs)
        dx = x - zmp
        x, v = zmp + dx * c + v * s / ZETA, dx * ZETA * s + v * c
    return x + v / ZETA


@pytest.mark.parametrize("T", [0.2, 0.5, 0.8, 1.2])
def test_closed_loop_continuous_law_lands_cp_within_1um(T):
    # Eq. 9 sampled every tick misses by O(dt) per tick, corrected as T shrinks: measured 5.4e-7 m (T 0.2 s)
    # down to 1.6e-9 m (T 1.2 s).
    law = lambda x, v, n, dt, xp, xs: fg.desired_zmp(x, v, ZETA, n * dt, xp, xs)
    cp = _closed_loop(law, T)
    assert np.linalg.norm(cp - [0.12, 0.02]) < 1e-6


@pytest.mark.parametrize("T", [0.2, 0.5, 0.8, 1.2])
def test_closed_loop_zoh_law_lands_cp_exactly(T):
    law = lambda x, v, n, dt, xp, xs: fg.desired_zmp_zoh(x + v / ZETA, ZETA, n, dt, xp, xs)
    cp = _closed_loop(law, T)
    assert np.linalg.norm(cp - [0.12, 0.02]) < 1e-14  # measured <= 2.8e-17 m: the last tick is dead-beat


def test_zoh_law_tends_to_eq9_as_dt_shrinks():
    cp, xp, xs, T = 0.03, -0.05, 0.12, 0.6
    cont = fg.desired_zmp(cp, 0.0, ZETA, T, xp, xs)
    errs = [abs(fg.desired_zmp_zoh(cp, ZETA, int(round(T / dt)), dt, xp, xs) - cont) for dt in (1e-2, 1e-3, 1e-4)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-4


def test_remaining_time_to_zero_is_finite_and_floored():
    # Below the floor (one tick) the command is the floor's; it is finite at T = 0.
    at_zero = fg.desired_zmp(0.01, 0.05, ZETA, 0.0, 0.0, 0.02)
    at_floor = fg.desired_zmp(0.01, 0.05, ZETA, fg.DEFAULT_MIN_REMAINING_TIME, 0.0, 0.02)
    assert np.isfinite(at_zero) and at_zero == at_floor
    # Above the floor the law is continuous in T.
    a = fg.desired_zmp(0.01, 0.05, ZETA, 2e-3, 0.0, 0.02)
    b = fg.desired_zmp(0.01, 0.05, ZETA, 2e-3 + 1e-9, 0.0, 0.02)
    assert abs(a - b) < 1e-5
    # The ZOH law with one tick left is the dead-beat command: CP exactly on target after the tick.
    cp, dt = 0.031, 1e-3
    z = fg.desired_zmp_zoh(cp, ZETA, 1, dt, 0.0, 0.03)
    assert (cp - z) * math.exp(ZETA * dt) + z == pytest.approx(0.03, abs=1e-12)


def test_bad_arguments_raise_with_the_value():
    with pytest.raises(ValueError, match="remaining_time must be >= 0 s, got -0.1"):
        fg.desired_zmp(0.0, 0.0, ZETA, -0.1, 0.0, 0.1)
    with pytest.raises(ValueError, match="p_com must be finite"):
        fg.desired_zmp(float("nan"), 0.0, ZETA, 0.5, 0.0, 0.1)
    with pytest.raises(ValueError, match="zeta must be > 0"):
        fg.desired_zmp(0.0, 0.0, 0.0, 0.5, 0.0, 0.1)
    with pytest.raises(ValueError, match="remaining_ticks must be >= 1"):
        fg.desired_zmp_zoh(0.0, ZETA, 0, 1e-3, 0.0, 0.1)


def test_floats_and_arrays_agree():
    args = dict(zeta=ZETA, remaining_time=0.7)
    xy = fg.desired_zmp(np.array([0.01, -0.02]), np.array([0.1, 0.2]), p_pivot=np.array([0.0, -0.05]),
                        p_landing=np.array([0.12, 0.02]), **args)
    x = fg.desired_zmp(0.01, 0.1, p_pivot=0.0, p_landing=0.12, **args)
    y = fg.desired_zmp(-0.02, 0.2, p_pivot=-0.05, p_landing=0.02, **args)
    assert xy.shape == (2,) and xy[0] == x and xy[1] == y  # the same operations, element-wise


def test_zeta_from_height():
    assert fg.zeta_from_height(0.3) == pytest.approx(ZETA)
    with pytest.raises(ValueError, match="must be > 0 m"):
        fg.zeta_from_height(0.0)


def test_duration_extension_finds_the_smallest_duration_that_fits():
    sole = SoleShape(0.09, 0.06, 0.04)
    pivot = np.array([0.0, -0.05])
    region = SupportRegion.of_soles(sole, [pivot])
    cp = np.array([0.02, -0.05])  # the CP already 2 cm ahead of the pivot point, a short step left
    landing = np.array([0.25, 0.05])
    zmp_of_T = lambda T: fg.desired_zmp(cp, 0.0, ZETA, T, pivot, landing)
    assert not region.contains(zmp_of_T(0.2))  # built to need an extension
    T_new = fg.extended_duration(zmp_of_T, region, 0.2)
    assert T_new is not None and T_new > 0.2
    assert region.contains(zmp_of_T(T_new))
    assert not region.contains(zmp_of_T(T_new - 2e-4))  # minimal to the bisection tolerance


def test_duration_extension_reports_when_nothing_fits():
    sole = SoleShape(0.09, 0.06, 0.04)
    region = SupportRegion.of_soles(sole, [np.zeros(2)])
    cp = np.array([0.2, 0.0])  # 2 xi stays far outside for every T
    zmp_of_T = lambda T: fg.desired_zmp(cp, 0.0, ZETA, T, np.zeros(2), np.array([0.3, 0.1]))
    assert fg.extended_duration(zmp_of_T, region, 0.3) is None


def test_float_form_of_the_zoh_law_is_bit_identical_to_the_array_form():
    """The walker's plain-float law (desired_zmp_zoh_xy) is the array law, bit for bit."""
    rng = np.random.default_rng(11)
    for _ in range(2000):
        cp, pivot, landing = rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.4, 0.4, 2)
        zeta, n, dt = float(rng.uniform(3.0, 8.0)), int(rng.integers(1, 3000)), float(rng.choice([1e-3, 5e-4]))
        expected = fg.desired_zmp_zoh(cp, zeta, n, dt, pivot, landing)
        got = fg.desired_zmp_zoh_xy(cp[0], cp[1], zeta, n, dt, pivot[0], pivot[1], landing[0], landing[1])
        assert got == tuple(expected.tolist())
    with pytest.raises(ValueError, match="remaining_ticks"):
        fg.desired_zmp_zoh_xy(0.0, 0.0, ZETA, 0, 1e-3, 0.0, 0.0, 0.1, 0.0)
