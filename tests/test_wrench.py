"""cop_on_plane (controller.wrench): the centre of pressure of a contact wrench given about any point."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controller.wrench import cop_on_plane

real = lambda lo, hi: st.floats(lo, hi, allow_subnormal=False)
vec = lambda lo, hi: st.tuples(real(lo, hi), real(lo, hi), real(lo, hi)).map(np.array)


def _point_forces(rng, h, n):
    """n point forces [N] pushing up at points [m] of the plane z = h: (points (n, 3), forces (n, 3))."""
    points = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.2, 0.2, n), np.full(n, h)])
    forces = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(1.0, 400.0, n)])
    return points, forces


def test_the_cop_of_point_forces_on_the_plane_is_their_pressure_weighted_mean():
    """Forces applied at points of the plane: their wrench about an arbitrary point c (off the plane), and the
    COP is sum(f_z p) / sum(f_z), whatever their tangential parts (measured <= 1.5e-15 m off over 20 000)."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        h = rng.uniform(-0.1, 0.3)
        points, forces = _point_forces(rng, h, int(rng.integers(1, 6)))
        c = rng.uniform(-1.0, 1.0, 3)
        F = forces.sum(axis=0)
        M = np.cross(points - c, forces).sum(axis=0)
        expected = (forces[:, 2:3] * points).sum(axis=0) / forces[:, 2].sum()
        cop = cop_on_plane(c, F, M, h)
        assert cop[2] == h
        assert np.abs(cop[:2] - expected[:2]).max() <= 1e-14


@settings(max_examples=200, deadline=None)
@given(c=vec(-1.0, 1.0), F=st.tuples(real(-300, 300), real(-300, 300), real(1.0, 1500.0)),
       M=vec(-200.0, 200.0), h=real(-0.2, 0.5))
def test_the_moment_about_the_cop_has_no_horizontal_part(c, F, M, h):
    """For any wrench pushing on the plane, moving its moment from c to the COP leaves only a vertical moment:
    M - (p - c) x F has zero x and y (relative to |M| + |F| max(|p|, |c|): measured <= 7.5e-16)."""
    F = np.array(F)
    cop = cop_on_plane(c, F, M, h)
    M_cop = M - np.cross(cop - c, F)
    scale = np.abs(M).max() + np.abs(F).max() * max(np.abs(cop).max(), np.abs(c).max())  # rounding of p, c
    assert np.abs(M_cop[:2]).max() <= 1e-14 * scale + 1e-300  # (a floor for wrenches of ~1e-300)


@pytest.mark.parametrize("Fz", [0.0, -10.0, 1e-12])
def test_a_wrench_that_does_not_push_on_the_plane_has_no_cop(Fz):
    assert np.all(np.isnan(cop_on_plane(np.zeros(3), np.array([1.0, 0.0, Fz]), np.zeros(3), 0.0)))
