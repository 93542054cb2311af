"""The whole-body controller's reference COM after a push: its acceleration at the measured COM
(`com_reference_measured`) and the desired ZMP that drives it drawn back toward the soles
(`zmp_reference_max_outside`, controller.wbc.zmp_within)."""

import math

import numpy as np
import pytest

from controller.support import SoleShape, SupportRegion
from controller.types import WbcParams
from controller.wbc import ComReference, zmp_within

DT = 0.001
ZETA = math.sqrt(9.81 / 0.66)  # [1/s] the G1's COM height
SOLE = SoleShape(0.18, 0.06, 0.09)
REGION = SupportRegion.of_soles(SOLE, [np.array([0.0, 0.0, 0.0])], [0.0])


@pytest.mark.parametrize("zmp", [[0.0, 0.25], [0.3, -0.2], [-0.4, 0.0], [0.1, 0.031]])
def test_a_zmp_far_outside_is_drawn_back_to_the_bound_along_its_offset(zmp):
    zmp = np.array(zmp)
    edge = REGION.closest_point(zmp)
    p = zmp_within(zmp, REGION, 0.02)
    assert REGION.signed_distance(p) == pytest.approx(min(0.02, REGION.signed_distance(zmp)), abs=1e-12)
    offset, drawn = zmp - edge, p - edge
    assert abs(offset[0] * drawn[1] - offset[1] * drawn[0]) < 1e-15  # the same direction from the same edge point
    assert float(offset @ drawn) >= 0.0


def test_a_zmp_inside_or_within_the_bound_is_unchanged():
    for zmp in (np.array([0.02, 0.01]), np.array([0.0, 0.045]), np.array([0.0, 5.0])):
        bound = 0.02 if zmp[1] < 1.0 else math.inf
        assert zmp_within(zmp, REGION, bound) is zmp
    assert zmp_within(np.array([0.0, 5.0]), None, 0.0)[1] == 5.0  # no region: nothing to draw back to


def test_a_zero_bound_is_the_closest_point_of_the_region():
    zmp = np.array([0.3, 0.2])
    np.testing.assert_array_equal(zmp_within(zmp, REGION, 0.0), REGION.closest_point(zmp))


def _offset_after_push(step, seconds: float, pull: float = 5.0) -> float:
    """[m] |reference - measured| `seconds` after a push: a robot on the COM-ZMP model (eq. 1, exact), its ZMP held
    still, whose velocity jumped 0.3 m/s (10 N s on the G1) while the reference's did not; the reference driven by
    the same ZMP and pulled toward the robot at `pull` [1/s], as the WBC pulls it."""
    robot, ref = ComReference(np.array([0.0, 0.0, 0.66])), ComReference(np.array([0.0, 0.0, 0.66]))
    robot.v[0] = 0.3
    zmp = np.array([0.01, 0.0])
    for _ in range(int(round(seconds / DT))):
        step(ref, zmp, robot.p)
        robot.step(zmp, ZETA, DT)
        ref.p[:2] += pull * DT * (robot.p[:2] - ref.p[:2])
        ref.v[:2] += pull * DT * (robot.v[:2] - ref.v[:2])
    return float(np.linalg.norm(ref.p[:2] - robot.p[:2]))


def test_a_reference_accelerated_at_the_measured_com_rejoins_the_robot_sooner():
    """On its own pendulum the reference's offset from the pushed robot grows as e^(zeta t) against the pulls:
    12.2 mm a second after the push; accelerated at the measured COM, 2.6 mm (measured)."""
    own = _offset_after_push(lambda ref, zmp, p_robot: ref.step(zmp, ZETA, DT), 1.0)
    measured = _offset_after_push(lambda ref, zmp, p_robot: ref.step_measured(zmp, ZETA, DT, p_robot), 1.0)
    assert own > 0.011
    assert measured < 0.003


def test_the_measured_reference_step_is_the_model_acceleration_at_the_measured_com():
    """One tick from rest at the measured COM: displacement a dt^2 / 2 and velocity a dt, a = zeta^2 (x - zmp)
    (finite difference of the state against eq. 1)."""
    ref = ComReference(np.array([0.1, -0.05, 0.66]))
    p_measured, zmp = np.array([0.12, -0.02, 0.66]), np.array([0.03, 0.01])
    ref.step_measured(zmp, ZETA, DT, p_measured)
    a = ZETA ** 2 * (p_measured[:2] - zmp)
    np.testing.assert_allclose(ref.v[:2] / DT, a, rtol=1e-12)
    np.testing.assert_allclose((ref.p[:2] - [0.1, -0.05]) * 2.0 / DT ** 2, a, rtol=1e-9)
    assert ref.p[2] == 0.66 and ref.v[2] == 0.0


@pytest.mark.parametrize("bad", [-0.01, math.nan])
def test_a_negative_reference_zmp_bound_is_refused(bad):
    with pytest.raises(ValueError) as e:
        WbcParams(zmp_reference_max_outside=bad)
    assert str(e.value) == f"WbcParams.zmp_reference_max_outside must be >= 0 m, inf for off (got {bad!r})"
