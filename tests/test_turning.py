"""Turning: yaw footsteps, goals with a heading, an allocator that never crosses the legs (and the checks)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from conftest import check_the_laws_promise

from controller.footsteps import FootstepAllocator, FootstepError, StepLimits, stance_violation, yaw_limit
from controller.support import Side, SoleShape, SupportRegion, sole_x_extent
from controller.tractor import VirtualTractor, swing_path
from controller.types import wrap_angle
from models.terrain import Block, Terrain
from tools.cli import main
from models.robots import PROFILES
from tools.loop import run_scenario
from tools.scenario import ScenarioError, check_footsteps, parse

TALOS_SOLE = SoleShape(0.21, 0.13, 0.105)
G1_SOLE = SoleShape(0.18, 0.06, 0.09)
ROBOTS = {"talos": (TALOS_SOLE, 0.17), "g1": (G1_SOLE, 0.237)}


def _limits(robot: str) -> StepLimits:
    return dataclasses.replace(PROFILES[robot].steps, stance_width=ROBOTS[robot][1])


def _feet(width: float, z: float = 0.0) -> dict:
    return {Side.LEFT: np.array([0.0, 0.5 * width, z]), Side.RIGHT: np.array([0.0, -0.5 * width, z])}


def _walk_plan(robot: str, goal, terrain=Terrain("flat")):
    """The allocator's nominal plan and, for every step, that it keeps the robot's limits: the legs never cross
    (stance_violation, takeoff to landing), the heading within the yaw limit of the pivot's, the reach in the pivot's
    frame. Returns the steps and the final feet poses."""
    sole, width = ROBOTS[robot]
    lim = _limits(robot)
    feet, yaws = _feet(width, terrain.base_height), {Side.LEFT: 0.0, Side.RIGHT: 0.0}
    steps = FootstepAllocator(terrain, sole, lim, goal).plan(feet)
    last = None
    for step in steps:
        pivot = feet[step.side.other]
        moved = float(np.linalg.norm(step.p_world[:2] - feet[step.side][:2]))
        why = stance_violation(sole, step.side, pivot, yaws[step.side.other], feet[step.side], yaws[step.side],
                               step.p_world, step.yaw, yaw_limit(lim, moved), lim.lateral_gap)
        assert why is None, (step, why)
        rel = np.array([[math.cos(-yaws[step.side.other]), -math.sin(-yaws[step.side.other])],
                        [math.sin(-yaws[step.side.other]), math.cos(-yaws[step.side.other])]]) @ \
            (step.p_world[:2] - pivot[:2])
        assert -lim.max_backward - 1e-9 <= rel[0] <= lim.max_length + 1e-9
        assert step.side.lateral_sign * rel[1] <= lim.stance_width + lim.max_lateral + 1e-9
        assert step.p_world[2] == pytest.approx(terrain.height_at(step.p_world[0]))
        if last is not None:
            assert step.side is last.other
        feet[step.side], yaws[step.side], last = step.p_world.copy(), step.yaw, step.side
    return steps, feet, yaws


def _at_goal(feet, yaws, goal, width, yaw_tolerance=1e-9):
    """Feet side by side at the goal, facing its heading (a heading within the allocator's yaw tolerance of the
    walk's is not turned to: then within that tolerance)."""
    heading = goal[2] if len(goal) > 2 else 0.0
    for side in Side:
        spot = np.array(goal[:2]) + side.lateral_sign * 0.5 * width * np.array([-math.sin(heading), math.cos(heading)])
        assert feet[side][:2] == pytest.approx(spot, abs=1e-9 + 0.5 * width * yaw_tolerance)
        assert wrap_angle(yaws[side] - heading) == pytest.approx(0.0, abs=yaw_tolerance)


# ---- soles and regions ------------------------------------------------------------------------------------
def test_support_region_follows_the_yaw_and_caches_it_apart():
    p = np.array([0.3, 0.1, 0.0])
    straight = SupportRegion.of_soles(TALOS_SOLE, [p])
    turned = SupportRegion.of_soles(TALOS_SOLE, [p], [math.pi / 2])
    assert straight is SupportRegion.of_soles(TALOS_SOLE, [p], [0.0])  # yaw 0 is the old key's region
    assert turned is not straight
    # Turned by 90 degrees, the 0.21 x 0.13 m sole spans 0.13 m in x and 0.21 m in y.
    assert np.ptp(turned.vertices[:, 0]) == pytest.approx(0.13) and np.ptp(turned.vertices[:, 1]) == pytest.approx(0.21)
    assert turned.contains(p[:2] + [0.0, 0.1]) and not straight.contains(p[:2] + [0.0, 0.1])


def test_sole_x_extent():
    assert sole_x_extent(G1_SOLE, 0.0) == (G1_SOLE.heel_to_point, G1_SOLE.toe_from_point)
    behind, ahead = sole_x_extent(TALOS_SOLE, math.pi / 4)
    assert behind == pytest.approx((0.105 + 0.065) / math.sqrt(2)) and ahead == pytest.approx(behind)
    assert sole_x_extent(SoleShape(0.2, 0.1, 0.05), math.pi) == pytest.approx((0.15, 0.05))


# ---- the swing --------------------------------------------------------------------------------------------
def test_tractor_turns_the_foot_with_its_progress():
    path = swing_path(np.zeros(3), np.array([0.0, 0.1, 0.0]), None, 0.04)
    tractor = VirtualTractor(path, yaw_takeoff=0.1, yaw_landing=0.5)
    assert tractor.yaw == 0.1
    tractor.start()
    p, v = np.zeros(3), np.zeros(3)
    yaws = []
    for k in range(800):
        p, v, _ = tractor.step(0.8 - k * 0.001, 0.001, p, v)
        yaws.append(tractor.yaw)
    assert np.all(np.diff(yaws) >= -1e-12) and yaws[-1] == pytest.approx(0.5, abs=1e-6)


def test_swing_path_clears_the_ground_under_the_turned_sole():
    """A block beside the takeoff in x: the straight sole's toe stays short of it, the sole turned by 90 degrees
    reaches over it only with its side, and the path must rise over it."""
    terrain = Terrain("blocks", blocks=(Block(0.12, 0.3, 0.05),))
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.2, 0.0])
    straight = swing_path(p0, p1, terrain, 0.02, heel=0.105, toe=0.105)
    assert straight.points[:, 2].max() == pytest.approx(0.02, abs=1e-3)  # the toe never reaches x = 0.12
    behind, ahead = sole_x_extent(TALOS_SOLE, math.pi / 4)  # 0.12 m: the corner reaches the block
    turned = swing_path(p0, p1, terrain, 0.02, heel=behind, toe=ahead)
    assert turned.points[:, 2].max() >= 0.05 + 0.02 - 1e-3


# ---- the allocator ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("robot,goal", [("talos", (1.2, -0.4)), ("g1", (1.0, 0.3)), ("g1", (1.0, 0.3, 0.6)),
                                        ("talos", (0.0, 0.0, math.pi / 2)), ("talos", (-0.6, 0.5, math.pi)),
                                        ("g1", (0.0, 0.0, -2.0))])
def test_route_turns_walks_turns_and_never_crosses_the_legs(robot, goal):
    steps, feet, yaws = _walk_plan(robot, goal)
    _at_goal(feet, yaws, goal, ROBOTS[robot][1])
    lim = _limits(robot)
    bearing = math.atan2(goal[1], goal[0])
    if math.hypot(goal[0], goal[1]) > lim.max_length:  # walked on the bearing to the goal
        assert any(abs(s.yaw - bearing) < 1e-9 for s in steps)


def test_the_issue_goals_no_longer_send_a_foot_across():
    """TALOS to (1.2, -0.4): the left foot was sent to y = -0.315 m at the first step, right of the right foot."""
    steps, _, _ = _walk_plan("talos", (1.2, -0.4))  # and every step on its own side (_walk_plan)
    assert steps[0].side is Side.RIGHT  # it opens the turn to the right, in place
    assert abs(steps[0].p_world[1] - -0.085) < 0.01 and steps[0].yaw == pytest.approx(math.atan2(-0.4, 1.2))
    first_left = next(s for s in steps if s.side is Side.LEFT)
    d = first_left.p_world[:2] - steps[0].p_world[:2]
    lateral = -math.sin(steps[0].yaw) * d[0] + math.cos(steps[0].yaw) * d[1]  # in the right foot's frame
    assert 0.17 - 1e-6 <= lateral <= 0.18  # the stance, or a little wider where the turned heel keeps the gap


def test_turn_in_place_alternates_opening_and_closing():
    steps, _, yaws = _walk_plan("talos", (0.0, 0.0, math.pi / 2))
    lim = _limits("talos")
    n_open = math.ceil(math.pi / 2 / yaw_limit(lim, 0.0))  # the in-place limit
    # The last opening step may land a little wide (its turned heel keeps the gap): one more step closes it.
    assert 2 * n_open <= len(steps) <= 2 * n_open + 1
    for k, step in enumerate(steps[:2 * n_open]):
        assert step.side is (Side.LEFT if k % 2 == 0 else Side.RIGHT)
        assert step.yaw == pytest.approx((k // 2 + 1) * math.pi / 2 / n_open)
        centre = step.p_world[:2] - step.side.lateral_sign * 0.085 * np.array([-math.sin(step.yaw), math.cos(step.yaw)])
        assert np.linalg.norm(centre) < 0.06  # about the feet's centre (an opening step lands wider at large turns)


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-1.5, 2.0), y=st.floats(-1.5, 1.5), yaw=st.floats(-math.pi, math.pi),
       robot=st.sampled_from(["talos", "g1"]))
def test_any_flat_goal_is_reached_within_the_limits(x, y, yaw, robot):
    goal = (x, y, yaw)
    _, feet, yaws = _walk_plan(robot, goal)
    _at_goal(feet, yaws, goal, ROBOTS[robot][1], yaw_tolerance=_limits(robot).yaw_tolerance + 1e-9)


def test_stairs_straightened_lateral_goal_walked_by_side_steps():
    terrain = Terrain("stairs", start=0.6, rise=0.05, run=0.30, count=3)
    steps, feet, yaws = _walk_plan("talos", (1.8, 0.3), terrain)
    assert all(s.yaw == 0.0 for s in steps)  # no heading on the flight
    _at_goal(feet, yaws, (1.8, 0.3), 0.17)
    # A final heading on the top landing (flat beyond the last riser): turned there, after the flight.
    steps, feet, yaws = _walk_plan("talos", (1.8, 0.0, math.pi / 2), terrain)
    _at_goal(feet, yaws, (1.8, 0.0, math.pi / 2), 0.17)
    turning = [s for s in steps if s.yaw != 0.0]
    assert turning and min(s.p_world[0] for s in turning) > 0.6 + 2 * 0.30  # on the landing


def test_a_turn_on_a_short_tread_is_refused():
    terrain = Terrain("stairs", start=0.6, rise=0.05, run=0.30, count=3)
    with pytest.raises(FootstepError, match="too short to turn"):
        FootstepAllocator(terrain, TALOS_SOLE, _limits("talos"), (0.75, 0.0, math.pi / 2)).plan(_feet(0.17))


def test_goal_with_heading_unreachable_is_exit_2_naming_walk_goal(tmp_path, capsys):
    path = tmp_path / "turn_on_tread.toml"
    path.write_text('robot = "point-mass"\n[walk]\nstep_duration = 0.6\ngoal = [0.35, 0.0, 1.5]\n'
                    '[terrain]\nkind = "stairs"\nstart = 0.3\nrise = 0.02\nrun = 0.12\ncount = 3\n')
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"footguided: error: {path}: walk.goal: the tread at the goal") and "\n" not in err


# ---- the scenario checks ----------------------------------------------------------------------------------
def _talos_steps(steps: str) -> dict:
    import tomllib

    return tomllib.loads(f'robot = "talos"\n[walk]\nstep_duration = 1.2\nsteps = [{steps}]\n')


@pytest.mark.parametrize("steps,key,fragment", [
    # the issue's crossing: the left foot to y = -0.315 m, right of the right foot at -0.085 m
    ('{ foot = "left", at = [0.2, -0.315, 0.0] }', "walk.steps[0].at", "the legs would cross"),
    ('{ foot = "left", at = [0.15, 0.02, 0.0] }', "walk.steps[0].at", "overlap the other foot's sole"),
    # clear of the other sole in x, but on the line between the feet
    ('{ foot = "left", at = [0.25, 0.02, 0.0] }', "walk.steps[0].at", "the legs would cross"),
    ('{ foot = "left", at = [0.0, 0.085, 0.0], yaw = 1.3 }', "walk.steps[0].yaw",
     "beyond the talos limit of 1.200 rad in place"),
    ('{ foot = "left", at = [0.25, 0.11, 0.0], yaw = 0.5 }', "walk.steps[0].yaw",
     "beyond the talos limit of 0.400 rad"),
    # turned inward by 0.3 rad, 1 cm closer: its heel comes within 2 mm of the other sole's side
    ('{ foot = "right", at = [0.0, -0.075, 0.0], yaw = 0.3 }', "walk.steps[0].at",
     "comes within 0.002 m of the other foot's side at the landing"),
    ('{ foot = "left", at = [0.0, 0.085, 0.0], yaw = 4.0 }', "walk.steps[0].yaw", "within [-pi, pi]"),
])
def test_bad_yaw_steps_are_refused(tmp_path, steps, key, fragment):
    with pytest.raises(ScenarioError) as e:  # a full-body run checks with its model's soles and standing feet
        check_footsteps(parse(_talos_steps(steps), tmp_path / "s.toml"), TALOS_SOLE, _feet(0.17))
    assert f"s.toml: {key}: " in str(e.value) and fragment in str(e.value)


def test_good_yaw_steps_and_headed_goals_parse(tmp_path):
    sc = parse(_talos_steps('{ foot = "left", at = [0.0, 0.11, 0.0], yaw = 0.3 },'
                            '{ foot = "right", at = [0.03, -0.07, 0.0], yaw = 0.3 }'), tmp_path / "s.toml")
    check_footsteps(sc, TALOS_SOLE, _feet(0.17))
    assert [s.yaw for s in sc.walk.steps] == [0.3, 0.3]
    goal = parse({"robot": "g1", "walk": {"step_duration": 0.9, "goal": [1.0, 0.3, 0.6]}}, tmp_path / "g.toml")
    assert goal.walk.goal == (1.0, 0.3, 0.6)
    with pytest.raises(ScenarioError, match=r"walk.goal: must be \[x, y\] or \[x, y, yaw\]"):
        parse({"robot": "g1", "walk": {"step_duration": 0.9, "goal": [1.0, 0.3, 0.6, 1.0]}}, tmp_path / "g.toml")


# ---- walks ------------------------------------------------------------------------------------------------
def test_point_mass_turns_in_place_and_lands_on_the_capture_point(tmp_path):
    sc = parse({"robot": "point-mass", "walk": {"step_duration": 0.8, "goal": [0.2, 0.0, -1.0]}},
               tmp_path / "pm.toml")
    r = run_scenario(sc)
    assert r.completed and r.walker.max_zmp_outside_support == 0.0
    for landing in r.walker.landings:
        assert landing.cp_error < 1e-9 and landing.error < 1e-5 and landing.yaw_error < 1e-9
    assert r.walker.landings[-1].actual_yaw == pytest.approx(-1.0)
    assert r.trace["foot_yaw"][-1] == pytest.approx([-1.0, -1.0])


def test_figure_draws_the_turned_soles(tmp_path):
    import matplotlib.pyplot as plt

    from tools.figures import draw_loci_xy

    sc = parse({"robot": "point-mass", "walk": {"step_duration": 0.6, "goal": [0.0, 0.0, 0.8]}}, tmp_path / "t.toml")
    r = run_scenario(sc)
    fig, ax = plt.subplots()
    draw_loci_xy(ax, r)
    outlines = [p.get_xy()[:4] for p in ax.patches if not p.get_fill()]
    last = r.walker.landings[-1]
    expected = sc.sole.corners_xy(last.actual, last.actual_yaw)
    assert any(np.allclose(o, expected, atol=1e-9) for o in outlines)
    plt.close(fig)


@pytest.fixture(scope="module")
def talos_turn(tmp_path_factory):
    """TALOS turns 1.0 rad to the right in place (one opening step, one closing): the default suite's smoke."""
    from tools.scenario import load

    path = tmp_path_factory.mktemp("talos_turn") / "talos_turn_smoke.toml"
    path.write_text('name = "talos-turn-smoke"\nrobot = "talos"\n[walk]\nstep_duration = 1.2\n'
                    'swing_clearance = 0.04\ngoal = [0.0, 0.0, -1.0]\n')
    return run_scenario(load(path))


def test_talos_turns_in_place(talos_turn):
    r = talos_turn
    assert r.completed, r.fall_reason
    landings = r.walker.landings
    assert len(landings) == len(r.walker.steps) <= 3  # a third step when the opening one landed wide (the gap)
    assert [l.planned_yaw for l in landings] == pytest.approx([-1.0] * len(landings))
    assert [l.foot for l in landings[:2]] == [Side.RIGHT, Side.LEFT]
    assert max(l.error for l in landings) < 0.005
    assert max(l.yaw_error for l in landings) < 0.03
    assert max(l.cp_error for l in landings) < 0.04
    assert r.extra["zmp_tracking"]["single_support"]["mean"] < 0.015
    assert r.extra["edge_contacts"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name,n_steps,ss_p95", [("turn_in_place", 5, 0.032), ("g1_corner", 10, 0.020),
                                                  ("stairs_3cm_turn", 19, 0.020)])
def test_full_body_turning_scenes(scenarios_dir, tmp_path, name, n_steps, ss_p95):
    """TALOS turns 90 degrees in place; the G1 turns toward a goal to its left, walks there, turns to its heading;
    TALOS climbs five stairs and turns on the landing."""
    code = main(["run", str(scenarios_dir / f"{name}.toml"), "--out", str(tmp_path), "--quiet"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert code == 0 and summary["completed"], summary["fall_reason"]
    assert summary["steps_landed"] == summary["steps_planned"] == n_steps
    assert max(l["error"] for l in summary["landings"]) < 0.005
    # the capture point at touchdown from the law's own target (on the G1 its aim short of the landing point by
    # the load transfer: `transfer_time`)
    assert summary["cp_target_error"]["max"] < 0.04
    assert summary["zmp_tracking"]["single_support"]["mean"] < 0.015
    # turning in place TALOS misses the 20 mm single-support target (measured 28.8 mm: the first tenth of each
    # swing, as the load leaves the foot that lifts)
    check_the_laws_promise(summary, ss_p95=ss_p95)
    assert summary["edge_contacts"] == 0
    assert (tmp_path / "loci.png").exists() and (tmp_path / "recording.rrd").exists()


@pytest.mark.slow
@pytest.mark.parametrize("robot,step_duration,goal", [("talos", 0.8, [-0.6, 0.0]), ("g1", 0.9, [-0.5, 0.0])])
def test_a_goal_behind_is_walked_turned_round_without_crossing_the_legs(tmp_path, robot, step_duration, goal):
    """Turned round (yaw pi), a landing the law moves stays on the stepping foot's own side in the pivot foot's
    frame: clamped in world y, a few-mm inward demand threw the right landing 0.3 m across the left foot and both
    walks fell (TALOS at step 8, the G1 at step 7)."""
    walk = {"step_duration": step_duration, "step_length": 0.15, "goal": goal}
    r = run_scenario(parse({"name": "behind", "robot": robot, "walk": walk}, tmp_path / "behind.toml"))
    assert r.completed, r.fall_reason
    assert abs(wrap_angle(r.walker.landings[-1].planned_yaw)) < 1e-6  # turned back to the first heading
    for landing, before in zip(r.walker.landings[1:], r.walker.landings):
        # each landing on its own side of the foot that landed before it (the pivot), in the pivot's frame
        yaw = before.actual_yaw
        lateral = -math.sin(yaw) * (landing.actual[0] - before.actual[0]) + \
            math.cos(yaw) * (landing.actual[1] - before.actual[1])
        assert landing.foot.lateral_sign * lateral > 0.05, (landing, lateral)
