"""The IK's joint limits as a velocity damper (`WbcParams.joint_limit_damping_time`,
controller.wbc.damped_joint_limits): a joint stopped on its limit within one tick jumped the other joints' speeds."""

import dataclasses
import math

import numpy as np
import pytest

from controller.types import WbcParams
from controller.wbc import WholeBodyController, damped_joint_limits
from models.robots import load_robot
from models.terrain import Terrain


def test_a_joint_near_its_limit_closes_a_fraction_of_its_gap():
    q = np.array([0.05, 0.5, -0.95, 0.98])
    lower, upper = np.array([0.0, 0.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    damped_lower, damped_upper = damped_joint_limits(q, lower, upper, 0.1, 0.1)
    np.testing.assert_allclose(damped_lower, [0.045, 0.0, -0.955, -1.0], atol=1e-15)  # the middle ones: far
    np.testing.assert_allclose(damped_upper, [1.0, 1.0, 1.0, 0.982], atol=1e-15)


def test_a_joint_past_its_limit_keeps_the_limit():
    """Past it (placo's q + dq within the limits) the step back is the solver's: no damped bound beyond q."""
    q = np.array([-0.01, 1.02])
    damped_lower, damped_upper = damped_joint_limits(q, np.array([0.0, 0.0]), np.array([1.0, 1.0]), 0.1, 0.1)
    np.testing.assert_array_equal(damped_lower, [0.0, 0.0])
    np.testing.assert_array_equal(damped_upper, [1.0, 1.0])


def test_the_fastest_approach_comes_to_rest_on_the_limit_exponentially():
    q, lower, upper = np.array([0.05]), np.array([0.0]), np.array([1.0])
    gaps = []
    for _ in range(100):
        q = damped_joint_limits(q, lower, upper, 0.05, 0.1)[0]  # the joint moves as fast as its bound lets it
        gaps.append(float(q[0]))
    np.testing.assert_allclose(gaps, 0.05 * 0.95 ** np.arange(1, 101), rtol=1e-12)


def _squat(damping_time: float):
    """The G1 standing, its reference COM lowered at 0.4 m/s for 0.9 s: the stance ankles' pitch runs into the
    -0.873 rad limit. Returns (the left ankle pitch [rad] per tick, its lower limit, the largest joint
    acceleration [rad/s^2] of the IK's steps)."""
    robot = load_robot("g1")
    params = dataclasses.replace(robot.profile.wbc, joint_limit_damping_time=damping_time)
    wbc = WholeBodyController(robot, robot.standing_placo_q(Terrain("flat")), Terrain("flat"), 0.001, params)
    i = wbc.model.joints[wbc.model.getJointId("left_ankle_pitch_joint")].idx_q
    target, qs = wbc.com.p.copy(), []
    for _ in range(900):
        target[2] -= 0.0004
        wbc.com_task.target_world = target
        wbc._ik_step()
        qs.append(wbc.robot.state.q[7:].copy())
    qs = np.array(qs)
    acceleration = np.diff(qs, n=2, axis=0) / 0.001 ** 2
    return qs[:, i - 7], wbc.model.lowerPositionLimit[i], float(np.abs(acceleration).max())


def test_the_ik_brings_a_joint_to_rest_on_its_limit_smoothly():
    """Measured: with 0.03 s the largest joint acceleration 329 rad/s^2, without 7363 (the ankle's 1.2 rad/s
    stopped within two ticks)."""
    ankle, lower, fastest = _squat(0.03)
    assert ankle.min() >= lower - 1e-12
    assert ankle[-1] - lower < 1e-3  # it does reach the limit
    speed = np.diff(ankle) / 0.001  # [rad/s], < 0 toward the limit
    gap = ankle[:-1] - lower
    near = gap < 0.1
    assert np.all(-speed[near] <= gap[near] / 0.03 + 1e-6)  # the damper's bound (QP tolerance ~1e-12 rad a tick)
    assert fastest < 400.0, fastest
    _, _, undamped = _squat(0.0)
    assert undamped > 5000.0, undamped


@pytest.mark.parametrize("name,value,message", [
    ("joint_limit_damping_time", -0.01, "must be finite and >= 0 s, 0 for off"),
    ("joint_limit_damping_time", math.inf, "must be finite and >= 0 s, 0 for off"),
    ("joint_limit_damping_distance", 0.0, "must be finite and > 0 rad"),
    ("joint_limit_damping_distance", math.nan, "must be finite and > 0 rad"),
])
def test_a_damping_that_is_no_time_or_angle_is_refused(name, value, message):
    with pytest.raises(ValueError) as e:
        WbcParams(**{name: value})
    assert str(e.value) == f"WbcParams.{name} {message} (got {value!r})"
