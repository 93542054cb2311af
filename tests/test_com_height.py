"""The reference COM height (controller.wbc.com_height_step): a first-order lag whose vertical acceleration is
bounded, and on the full body a step down off a block that keeps the feet loaded."""

import math

import numpy as np
import pytest

from controller.wbc import com_height_step

DT = 0.001


def _run(z0: float, target: float, alpha: float, a_max: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    z, vz, zs, vs = z0, 0.0, [], []
    for _ in range(int(round(seconds / DT))):
        z, vz = com_height_step(z, vz, target, alpha, a_max, DT)
        zs.append(z)
        vs.append(vz)
    return np.array(zs), np.array(vs)


def test_unbounded_is_the_first_order_lag_bit_for_bit():
    alpha = DT / (0.2 + DT)
    z, expected = 0.95, 0.95
    for _ in range(500):
        z, _ = com_height_step(z, 0.0, 0.87, alpha, math.inf, DT)
        expected += alpha * (0.87 - expected)
        assert z == expected


@pytest.mark.parametrize("drop", [-0.10, -0.03, 0.05])
def test_bounded_acceleration_reaches_the_target_without_overshoot(drop):
    a_max, alpha = 2.0, DT / (0.2 + DT)
    z, v = _run(0.9, 0.9 + drop, alpha, a_max, 3.0)
    a = np.diff(np.concatenate([[0.0], v])) / DT
    assert np.abs(a).max() <= a_max * (1 + 1e-9)
    overshoot = (z - (0.9 + drop)) * math.copysign(1.0, drop)
    assert overshoot.max() <= 1e-6  # never past the target
    assert abs(z[-1] - (0.9 + drop)) < 1e-4
    # the bound costs time: 0.1 m takes ~0.5 s more than the 0.2 s lag's ~1 s to come within 1 mm
    settle = np.argmax(np.abs(z - (0.9 + drop)) < 1e-3) * DT
    assert settle < 1.6


def test_the_plain_lag_jumps_the_vertical_velocity():
    """What the bound is for: the unbounded lag moves 0.41 mm in its first tick toward a 0.083 m lower
    support (0.41 m/s from rest), the bounded one 2 um (2 mm/s)."""
    alpha = DT / (0.2 + DT)
    z_lag, _ = com_height_step(0.95, 0.0, 0.95 - 0.083, alpha, math.inf, DT)
    z_bounded, v = com_height_step(0.95, 0.0, 0.95 - 0.083, alpha, 2.0, DT)
    assert (0.95 - z_lag) / DT == pytest.approx(0.413, abs=1e-3)
    assert v == pytest.approx(-2.0 * DT)


STEP_DOWN = """
name = "step-down-8cm"
robot = "talos"
[walk]
step_duration = 1.2
goal = [0.75, 0.0]
[terrain]
kind = "stairs"
start = 0.35
rise = -0.08
run = 0.30
count = 1
"""


@pytest.mark.parametrize("robot,most", [("talos", 0), ("g1", 2)])
def test_a_robot_steps_down_8cm_with_a_foot_loaded(tmp_path, robot, most):
    """Off a 0.08 m step the COM reference comes down at <= 2 m/s^2 (both profiles' bound), so the robot keeps a
    centre of pressure: measured TALOS 0 ticks without one (52 with the plain lag, after the step onto the upper
    tread), the G1 2 (0 off 0.06 m; 51 with the plain lag, 29 off 0.06 m: the touchdown before the lower landing
    started the COM's drop at 0.3 m/s within a tick, and both feet unloaded)."""
    from tools.loop import run_scenario
    from tools.scenario import load

    path = tmp_path / "step_down.toml"
    path.write_text(STEP_DOWN.replace('robot = "talos"', f'robot = "{robot}"'))
    r = run_scenario(load(path))
    assert r.completed, r.fall_reason
    assert int(np.isnan(r.trace["zmp_actual"][:, 0]).sum()) <= most
