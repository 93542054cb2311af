"""The foot-guided law (eq. 9): optimality, closed-loop landing, T -> 0, shapes, the duration extension."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller import foot_guided as fg
from controller.support import SoleShape, SupportRegion

ZETA = math.sqrt(9.8 / 0.3)


def brute_force_first_zmp(x0, v0, zeta, T, xp, xs, n=2000):
    """Minimise sum (xZ_k - xP)^2 dt subject to CP(t+T) = xS, ZMP piecewise constant over n intervals
    (exact integration of the COM-ZMP model): the minimum-norm solution of one linear constraint."""
    dt = T / n
    a = math.exp(zeta * dt)
    # CP relative to the pivot: xi_{k+1} = a xi_k - (a - 1) u_k
    xi0 = x0 + v0 / zeta - xp
    coeff = -(a - 1.0) * a ** np.arange(n - 1, -1, -1)  # xi_n = a^n xi0 + coeff . u
    target = (xs - xp) - a**n * xi0
    u = coeff * target / (coeff @ coeff)
    return xp + u[0], float(u @ u * dt)


@settings(max_examples=25, deadline=None)
@given(x0=st.floats(-0.1, 0.1), v0=st.floats(-0.5, 0.5), T=st.floats(0.2, 1.2), xp=st.floats(-0.1, 0.1),
       xs=st.floats(-0.3, 0.3))
def test_law_equals_brute_force_optimum(x0, v0, T, xp, xs):
    expected, _ = brute_force_first_zmp(x0, v0, ZETA, T, xp, xs)
    got = fg.desired_zmp(x0, v0, ZETA, T, xp, xs)
    assert got == pytest.approx(expected, abs=2e-3 * max(1.0, abs(expected - xp)))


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
def test_closed_loop_continuous_law_lands_cp_within_1mm(T):
    law = lambda x, v, n, dt, xp, xs: fg.desired_zmp(x, v, ZETA, n * dt, xp, xs)
    cp = _closed_loop(law, T)
    assert np.linalg.norm(cp - [0.12, 0.02]) < 1e-3


@pytest.mark.parametrize("T", [0.2, 0.5, 0.8, 1.2])
def test_closed_loop_zoh_law_lands_cp_exactly(T):
    law = lambda x, v, n, dt, xp, xs: fg.desired_zmp_zoh(x + v / ZETA, ZETA, n, dt, xp, xs)
    cp = _closed_loop(law, T)
    assert np.linalg.norm(cp - [0.12, 0.02]) < 1e-9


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
    assert xy.shape == (2,) and xy[0] == pytest.approx(x) and xy[1] == pytest.approx(y)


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
