"""The swing foot's IK target kept within the straight leg's length (`WbcParams.swing_reach_margin`,
controller.wbc.straight_leg_reach): a stretched swing leg with its ankle roll at the joint limit made the IK's
step diverge."""

import dataclasses
import math

import numpy as np
import pytest

from controller.support import Side
from controller.types import WbcParams
from controller.wbc import WholeBodyController, straight_leg_reach
from models.robots import load_robot
from models.terrain import Terrain


@pytest.mark.parametrize("robot,hip,length", [
    ("g1", "{side}_hip_pitch_joint", 0.69217),
    ("talos", "leg_{side}_1_joint", 0.815),
])
def test_the_straight_leg_reaches_from_the_hip_to_the_foot_frame(robot, hip, length):
    model = load_robot(robot).placo_robot().model
    for side in ("left", "right"):
        name, reach = straight_leg_reach(model, f"{side}_foot")
        assert name == hip.format(side=side)
        assert reach == pytest.approx(length, abs=1e-5)


@pytest.fixture(scope="module")
def g1_wbc():
    robot = load_robot("g1")
    params = dataclasses.replace(robot.profile.wbc, swing_reach_margin=0.015)
    wbc = WholeBodyController(robot, robot.standing_placo_q(Terrain("flat")), Terrain("flat"), 0.001, params)
    wbc._set_swing(Side.RIGHT, None)
    return wbc


@pytest.mark.parametrize("offset", [[0.0, 0.0, -1.0], [0.3, -0.2, -0.6], [-0.8, 0.0, 0.0]])
def test_a_swing_target_beyond_reach_is_drawn_toward_the_hip(g1_wbc, offset):
    hip, length = g1_wbc.hip_reach[Side.RIGHT]
    p_hip = g1_wbc.robot.get_T_world_frame(hip)[:3, 3]
    g1_wbc._p_swing[:] = p_hip + np.array(offset)
    g1_wbc._v_swing[:] = 0.0
    g1_wbc._swing_step(np.zeros(3))
    target = g1_wbc.foot_task[Side.RIGHT].T_world_frame[:3, 3]
    assert np.linalg.norm(target - p_hip) == pytest.approx(length - 0.015, abs=1e-12)
    direction = np.array(offset) / np.linalg.norm(offset)
    np.testing.assert_allclose((target - p_hip) / np.linalg.norm(target - p_hip), direction, atol=1e-12)
    np.testing.assert_array_equal(g1_wbc._p_swing, p_hip + np.array(offset))  # the tow's own state is not moved


def test_a_swing_target_within_reach_is_unchanged(g1_wbc):
    hip, length = g1_wbc.hip_reach[Side.RIGHT]
    p_hip = g1_wbc.robot.get_T_world_frame(hip)[:3, 3]
    g1_wbc._p_swing[:] = p_hip + np.array([0.1, -0.05, -(length - 0.04)])
    g1_wbc._v_swing[:] = 0.0
    g1_wbc._swing_step(np.zeros(3))
    np.testing.assert_array_equal(g1_wbc.foot_task[Side.RIGHT].T_world_frame[:3, 3], g1_wbc._p_swing)


@pytest.mark.parametrize("value", [-0.01, math.nan])
def test_a_reach_margin_that_is_no_length_is_refused(value):
    with pytest.raises(ValueError) as e:
        WbcParams(swing_reach_margin=value)
    assert str(e.value) == f"WbcParams.swing_reach_margin must be >= 0 m, inf for off (got {value!r})"
