"""The stabilizer's pieces (controller.stabilizer): the sole's closest point, the double-support split of the
desired ZMP, the COP feedback's ankle torque, force difference control, and the ankle torque map checked
against pinocchio's frame Jacobian (the finite differences it is built from)."""

import math

import numpy as np
import pinocchio as pin
import pytest

from controller.stabilizer import (ankle_torque_map, cop_feedback_torque, distribute_zmp, force_difference_step,
                                   sole_point)
from controller.support import Side
from controller.types import WbcParams
from controller.wbc import WholeBodyController
from models.robots import load_robot
from models.terrain import Terrain

HALF = (0.1, 0.06)  # [m] half length and width


def _foot(x: float, y: float, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = x, y
    return T


def _in_sole(T, p, tol=1e-12) -> bool:
    d = T[:3, :3].T @ (np.append(p, 0.0) - T[:3, 3])
    return abs(d[0]) <= HALF[0] + tol and abs(d[1]) <= HALF[1] + tol


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_the_sole_point_is_the_point_itself_inside_and_on_the_edge_outside(yaw):
    T = _foot(0.3, -0.1, yaw)
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = T[:2, 3] + rng.uniform(-0.3, 0.3, 2)
        q = np.array(sole_point(T, HALF, p))
        assert _in_sole(T, q)
        if _in_sole(T, p):
            np.testing.assert_allclose(q, p, atol=1e-15)
        else:  # the closest point: no point of the sole (sampled on its edges) is closer
            corners = [T[:2, :2] @ np.array([sx * HALF[0], sy * HALF[1]]) + T[:2, 3] for sx in (-1, 1) for sy in (-1, 1)]
            edges = [a + t * (b - a) for a, b in zip(corners, corners[1:] + corners[:1]) for t in np.linspace(0, 1, 51)]
            edges += [corners[0] + t * (corners[3] - corners[0]) for t in np.linspace(0, 1, 51)]
            assert np.linalg.norm(q - p) <= min(np.linalg.norm(e - p) for e in edges) + 1e-12


def test_a_zmp_in_one_sole_puts_the_whole_load_on_that_foot():
    left, right = _foot(0.0, 0.1), _foot(0.2, -0.1, 0.3)
    for zmp, share in (([0.03, 0.12], 0.0), ([0.22, -0.08], 1.0)):
        r, cl, cr = distribute_zmp(np.array(zmp), left, right, HALF)
        assert r == share
        np.testing.assert_allclose(cl if share == 0.0 else cr, zmp, atol=1e-15)


@pytest.mark.parametrize("yaw_right", [0.0, 0.4])
def test_a_zmp_between_the_soles_is_the_weighted_mean_of_their_cops(yaw_right):
    left, right = _foot(0.0, 0.12), _foot(0.25, -0.12, yaw_right)
    for t in np.linspace(0.0, 1.0, 11):
        cl, cr = np.array(sole_point(left, HALF, right[:2, 3])), np.array(sole_point(right, HALF, left[:2, 3]))
        zmp = cl + t * (cr - cl)  # on the segment between the soles' facing points
        r, dl, dr = distribute_zmp(zmp, left, right, HALF)
        dl, dr = np.array(dl), np.array(dr)
        assert 0.0 <= r <= 1.0 and _in_sole(left, dl) and _in_sole(right, dr)
        mean = (1.0 - r) * dl + r * dr
        if yaw_right == 0.0:  # facing edges parallel: the soles' closest points to the ZMP bracket it
            np.testing.assert_allclose(mean, zmp, atol=1e-12)
        else:  # the point of the segment between the two COPs closest to the ZMP
            along = np.linspace(0.0, 1.0, 1001)
            assert np.linalg.norm(mean - zmp) <= min(np.linalg.norm(dl + a * (dr - dl) - zmp) for a in along) + 1e-12


def test_the_split_share_grows_as_the_zmp_moves_toward_the_right_foot():
    left, right = _foot(0.0, 0.1), _foot(0.3, -0.1)
    shares = [distribute_zmp(np.array([x, 0.1 - 0.2 * x / 0.3]), left, right, HALF)[0] for x in np.linspace(-0.1, 0.4, 26)]
    assert shares[0] == 0.0 and shares[-1] == 1.0
    assert all(b >= a for a, b in zip(shares, shares[1:]))


@pytest.mark.parametrize("yaw", [0.0, 1.1])
def test_the_cop_feedback_torque_moves_a_flat_foots_cop_by_the_error_times_the_gain(yaw):
    """A torque (tau_x, tau_y) on a flat foot under the normal force F_z moves its COP by (tau_y, -tau_x) / F_z
    in its level frame: the ground's moment about the ankle balances it."""
    T, load, gain = _foot(0.1, 0.2, yaw), 700.0, 0.4
    measured, desired = np.array([0.12, 0.19, 0.0]), np.array([0.08, 0.23])
    tx, ty = cop_feedback_torque(T, desired, measured, load, gain)
    shift_level = np.array([ty, -tx]) / load
    shift_world = T[:2, :2] @ shift_level
    np.testing.assert_allclose(shift_world, gain * (desired - measured[:2]), atol=1e-15)


def test_force_difference_control_shares_the_load_up_to_its_leak():
    """Against a linear pair of legs (df = df0 + K dz: the left foot held lower carries more), the loop settles where A (df_desired - df) = dz / T_leak:
    the error left is 1 / (1 + A K T_leak) of the initial one."""
    gain, leak, stiffness, dt = 1e-4, 0.1, 2e5, 0.001
    df0, df_desired, dz = 300.0, -200.0, 0.0
    for _ in range(3000):
        dz = force_difference_step(dz, df_desired, df0 + stiffness * dz, gain, leak, dt)
    error = df_desired - (df0 + stiffness * dz)
    assert error == pytest.approx((df_desired - df0) / (1.0 + gain * stiffness * leak), rel=1e-9)
    for _ in range(3000):  # unloaded (single support): dz leaks away
        dz = force_difference_step(dz, 0.0, 0.0, 0.0, leak, dt)
    assert abs(dz) < 1e-15


@pytest.fixture(scope="module", params=["talos", "g1"])
def robot(request):
    return load_robot(request.param)


@pytest.mark.parametrize("side", list(Side))
def test_the_ankle_torque_map_inverts_the_ankle_axes_of_pinocchios_frame_jacobian(robot, side):
    """The map's axes come from finite differences of the foot's orientation; the frame Jacobian's angular rows
    (foot frame) at the ankle joints' columns are the same axes: the joint torques the map gives for a foot
    torque (tau_x, tau_y) produce it."""
    model = robot.placo_robot().model
    q0 = robot.standing_placo_q(Terrain("flat"))
    wbc = WholeBodyController(robot, q0, Terrain("flat"), 0.001, robot.profile.wbc)
    actuators = wbc.ankle_actuators[side]
    assert len(actuators) == 2
    M = ankle_torque_map(model, q0, f"{side.value}_foot", robot.actuator_q_index, actuators)
    data = model.createData()
    fid = model.getFrameId(f"{side.value}_foot")
    J = pin.computeFrameJacobian(model, data, q0, fid, pin.LOCAL)[3:]  # angular, foot frame
    axes = J[:, robot.actuator_v_index[actuators]]  # (3, 2)
    for tau in ([1.0, 0.0], [0.0, 1.0], [3.0, -2.0]):
        np.testing.assert_allclose(axes[:2] @ (M @ np.array(tau)), tau, atol=1e-5)


@pytest.mark.parametrize("name, value, message", [
    ("cop_feedback_gain", -0.1, "WbcParams.cop_feedback_gain must be finite and >= 0 (got -0.1)"),
    ("cop_feedback_margin", math.nan, "WbcParams.cop_feedback_margin must be finite and >= 0 (got nan)"),
    ("force_difference_gain", math.inf, "WbcParams.force_difference_gain must be finite and >= 0 (got inf)"),
    ("force_difference_leak_time", 0.0, "WbcParams.force_difference_leak_time must be finite and > 0 s (got 0.0)"),
])
def test_bad_stabilizer_settings_are_refused(name, value, message):
    with pytest.raises(ValueError) as e:
        WbcParams(**{name: value})
    assert str(e.value) == message
