"""Online footstep allocation from a goal and the ground profile; point-mass walks over every terrain kind."""

import numpy as np

from controller.types import EventKind
import pytest
from hypothesis import assume, given, settings, strategies as st

from controller.footsteps import FootstepAllocator, FootstepError, StepLimits
from controller.support import Side, SoleShape
from models.terrain import Block, Terrain
from tools.cli import main
from tools.loop import run_scenario
from tools.scenario import ScenarioError, parse

TALOS_SOLE = SoleShape(0.21, 0.13, 0.105)
TALOS_LIMITS = StepLimits(nominal_length=0.25, max_length=0.30, max_rise=0.12, stance_width=0.17, edge_margin=0.02)


def _feet(z=0.0, half=0.085):
    return {Side.LEFT: np.array([0.0, half, z]), Side.RIGHT: np.array([0.0, -half, z])}


def _check_plan(terrain, sole, limits, steps, start, goal):
    feet = {s: p.copy() for s, p in start.items()}
    last = None
    for step in steps:
        x = step.p_world[0]
        lo, hi = terrain.tread_bounds(x)
        assert x - sole.heel_to_point >= lo + limits.edge_margin - 1e-9  # the sole fully on one tread
        assert x + sole.toe_from_point <= hi - limits.edge_margin + 1e-9
        assert step.p_world[2] == pytest.approx(terrain.height_at(x))
        pivot = feet[step.side.other]
        assert x - pivot[0] <= limits.max_length + 1e-9
        assert abs(step.p_world[2] - pivot[2]) <= limits.max_rise + 1e-9
        if last is not None:
            assert step.side is last.other  # alternating
        feet[step.side] = step.p_world.copy()
        last = step.side
    for side in Side:  # feet together at the goal
        assert feet[side][0] == pytest.approx(goal[0])
        assert feet[side][1] == pytest.approx(goal[1] + side.lateral_sign * 0.5 * limits.stance_width)


@pytest.mark.parametrize("rise", [0.03, -0.03, 0.10])
def test_stairs_plan_keeps_soles_on_treads_and_both_feet_on_each(rise):
    count = 5
    terrain = Terrain("stairs", start=0.5, rise=rise, run=0.30, count=count)
    start = _feet(terrain.base_height)
    goal = (2.6, 0.0)
    steps = FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, goal).plan(start)
    _check_plan(terrain, TALOS_SOLE, TALOS_LIMITS, steps, start, goal)
    heights = sorted({round(float(s.p_world[2]), 6) for s in steps})
    assert len(heights) == count + 1 or len(heights) == count  # every tread is used
    for h in heights[1:-1] if rise > 0 else heights[:-1]:
        on_tread = {s.side for s in steps if round(float(s.p_world[2]), 6) == h}
        assert on_tread == {Side.LEFT, Side.RIGHT}  # step-to: both feet on each tread


@settings(max_examples=40, deadline=None)
@given(x0=st.floats(0.3, 0.6), width=st.floats(0.26, 0.6), height=st.floats(0.01, 0.1), goal=st.floats(1.3, 2.0))
def test_blocks_plan_property(x0, width, height, goal):
    terrain = Terrain("blocks", blocks=(Block(x0, x0 + width, height),))
    assume(FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (0.0, 0.0)).fits(goal))
    start = _feet()
    steps = FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (goal, 0.0)).plan(start)
    _check_plan(terrain, TALOS_SOLE, TALOS_LIMITS, steps, start, (goal, 0.0))


def test_goal_across_an_edge_is_an_error():
    terrain = Terrain("blocks", blocks=(Block(0.5, 0.8, 0.05),))
    with pytest.raises(FootstepError, match="the goal x = 0.850 m leaves no foothold"):
        FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (0.85, 0.0))


def test_tread_too_short_for_the_sole_is_an_error():
    terrain = Terrain("stairs", start=0.5, rise=0.03, run=0.20, count=3)  # 0.20 m treads, 0.21 m sole
    with pytest.raises(FootstepError, match="no foothold within 0.300 m ahead of the feet at x = 0.375 m"):
        FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (2.0, 0.0)).plan(_feet())


def test_online_allocation_uses_the_actual_feet():
    terrain = Terrain("flat")
    alloc = FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (1.0, 0.0))
    feet = _feet()
    first = alloc.next_step(feet, None)
    feet[Side.LEFT] = first.p_world + np.array([-0.02, 0.0, 0.0])  # landed 2 cm short
    second = alloc.next_step(feet, Side.LEFT)
    assert second.p_world[0] == pytest.approx(feet[Side.LEFT][0] + TALOS_LIMITS.nominal_length)
    assert alloc.decided == [first, second]


def test_a_foot_that_landed_past_the_goal_steps_back_onto_it():
    """The last level step fell 0.4 mm short of the goal and the foot landed 7 mm past it (a full-body landing):
    the other foot joins the goal, then this one steps back the 7 mm to its goal spot, and the walk is done (it
    used to raise: the goal lay behind the stepping foot)."""
    alloc = FootstepAllocator(Terrain("flat"), TALOS_SOLE, TALOS_LIMITS, (2.0, 0.0))
    feet = {Side.LEFT: np.array([1.7496, 0.085, 0.0]), Side.RIGHT: np.array([1.55, -0.085, 0.0])}
    right = alloc.next_step(feet, Side.LEFT)
    assert right.p_world[0] == pytest.approx(1.7496 + TALOS_LIMITS.nominal_length)  # 0.4 mm short of the goal
    feet[Side.RIGHT] = np.array([2.007, -0.085, 0.0])
    left = alloc.next_step(feet, Side.RIGHT)
    np.testing.assert_allclose(left.p_world, [2.0, 0.085, 0.0])
    feet[Side.LEFT] = np.array([1.9998, 0.085, 0.0])
    back = alloc.next_step(feet, Side.LEFT)
    np.testing.assert_allclose(back.p_world, [2.0, -0.085, 0.0])
    feet[Side.RIGHT] = back.p_world.copy()
    assert alloc.next_step(feet, Side.RIGHT) is None


def _pm_goal(tmp_path, terrain, goal, z0=0.0, T=0.6):
    data = {"robot": "point-mass", "initial": {"com": [0.0, 0.0, 0.3 + z0], "left_foot": [0.0, 0.05, z0],
                                               "right_foot": [0.0, -0.05, z0]},
            "walk": {"step_duration": T, "goal": goal}, "terrain": terrain}
    return parse(data, tmp_path / "goal.toml")


@pytest.mark.parametrize("terrain,z0", [
    ({"kind": "stairs", "start": 0.2, "rise": 0.03, "run": 0.1, "count": 3}, 0.0),
    ({"kind": "stairs", "start": 0.2, "rise": -0.03, "run": 0.1, "count": 3}, 0.09),
    ({"kind": "blocks", "blocks": [{"x": [0.2, 0.32], "height": 0.03}]}, 0.0),
    ({"kind": "flat"}, 0.0),
])
def test_point_mass_walks_every_terrain_kind_to_the_goal(tmp_path, terrain, z0):
    r = run_scenario(_pm_goal(tmp_path, terrain, [0.75, 0.0], z0))
    assert r.completed
    for landing in r.walker.landings:
        # measured: CP <= 1.3e-7 m (zeta changes with the COM height within a tick; 1e-16 m on flat), feet 1.3e-5 m
        assert landing.cp_error < 1e-6 and landing.error < 5e-5
    assert r.walker.landings[-1].planned[0] == pytest.approx(0.75)
    assert sum(e.kind is EventKind.FOOTSTEP for e in r.walker.events) == len(r.walker.landings)


def test_unreachable_goal_exits_2(tmp_path, capsys):
    path = tmp_path / "bad_goal.toml"
    path.write_text('robot = "point-mass"\n[walk]\nstep_duration = 0.6\ngoal = [1.0, 0.0]\n'
                    '[terrain]\nkind = "stairs"\nstart = 0.2\nrise = 0.03\nrun = 0.05\ncount = 3\n')
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"footguided: error: {path}: walk.goal: no foothold within 0.150 m ahead of the feet at "
                   f"x = 0.145 m (treads too short for the sole, or a rise beyond 0.050 m) (got [1.0, 0.0])")


def test_max_drop_limits_steps_down_only():
    """A robot that descends less than it climbs: the same 0.10 m flight is planned up and refused down, with the
    message naming the drop and the limit it exceeds."""
    limits = StepLimits(nominal_length=0.25, max_length=0.32, max_rise=0.12, max_drop=0.08, stance_width=0.17,
                        edge_margin=0.02)
    up = Terrain("stairs", start=0.5, rise=0.10, run=0.30, count=3)
    steps = FootstepAllocator(up, TALOS_SOLE, limits, (1.7, 0.0)).plan(_feet(up.base_height))
    assert max(float(s.p_world[2]) for s in steps) == pytest.approx(0.30)
    down = Terrain("stairs", start=0.5, rise=-0.10, run=0.30, count=3)
    with pytest.raises(FootstepError) as e:
        FootstepAllocator(down, TALOS_SOLE, limits, (1.7, 0.0)).plan(_feet(down.base_height))
    assert str(e.value) == ("no foothold within 0.320 m ahead of the feet at x = 0.375 m (the next tread is 0.100 m "
                            "below the pivot foot, beyond the drop limit of 0.080 m)")
    assert StepLimits(max_rise=0.12).drop == 0.12  # unset: as max_rise


@pytest.mark.parametrize("robot,rise,allowed", [("talos", 0.16, True), ("talos", 0.17, False), ("talos", -0.12, True),
                                              ("talos", -0.13, False), ("g1", 0.10, True), ("g1", 0.11, False),
                                              ("g1", -0.10, True), ("g1", -0.11, False)])
def test_the_profiles_stair_limits(robot, rise, allowed):
    """The shipped profiles' rise and drop limits, as the stair-limit sweeps measured them walkable."""
    from models.robots import PROFILES, load_robot

    limits = PROFILES[robot].steps
    terrain = Terrain("stairs", start=0.6, rise=rise, run=0.30, count=3)
    feet = _feet(terrain.base_height, 0.5 * limits.stance_width)
    allocator = FootstepAllocator(terrain, load_robot(robot).sole_shape, limits, (2.0, 0.0))
    if allowed:
        assert abs(allocator.plan(feet)[-1].p_world[2] - terrain.height_at(2.0)) < 1e-9
    else:
        kind, limit = ("rise", limits.max_rise) if rise > 0 else ("drop", limits.drop)
        with pytest.raises(FootstepError, match=f"the next tread is {abs(rise):.3f} m (above|below) the pivot foot, "
                                                f"beyond the {kind} limit of {limit:.3f} m"):
            allocator.plan(feet)


def test_a_foot_before_a_riser_up_keeps_the_riser_margin():
    limits = StepLimits(nominal_length=0.25, max_length=0.32, max_rise=0.12, stance_width=0.17, edge_margin=0.02,
                        riser_margin=0.045)
    up = Terrain("stairs", start=0.6, rise=0.10, run=0.30, count=3)
    alloc = FootstepAllocator(up, TALOS_SOLE, limits, (1.8, 0.0))
    assert not alloc.fits(0.6 - 0.02 - TALOS_SOLE.toe_from_point)  # edge margin alone: too close to the riser
    assert alloc.fits(0.6 - 0.045 - TALOS_SOLE.toe_from_point)
    before_riser = [s for s in alloc.plan(_feet()) if s.p_world[0] < 0.6]
    assert max(s.p_world[0] + TALOS_SOLE.toe_from_point for s in before_riser) <= 0.6 - 0.045 + 1e-9
    down = Terrain("stairs", start=0.6, rise=-0.10, run=0.30, count=3)  # a riser going down needs no more
    assert FootstepAllocator(down, TALOS_SOLE, limits, (1.8, 0.0)).fits(0.6 - 0.02 - TALOS_SOLE.toe_from_point)


def test_a_step_the_allocator_cannot_take_from_the_measured_feet_stops_the_walker():
    """The plan is checked from the planned feet before a run; a foot that landed elsewhere (a push, a modified
    landing) can leave no foothold within reach: the walker stops with ControllerError (the loop's fall), not a
    traceback."""
    from controller.gait import Walker
    from controller.types import ControllerError, Estimate, WalkParams

    terrain = Terrain("stairs", start=0.5, rise=0.03, run=0.20, count=3)  # 0.20 m treads, 0.21 m sole
    alloc = FootstepAllocator(terrain, TALOS_SOLE, TALOS_LIMITS, (2.0, 0.0))
    feet = {Side.LEFT: np.array([0.375, 0.085, 0.0]), Side.RIGHT: np.array([0.375, -0.085, 0.0])}
    alloc.next_step(feet, None)  # toes at the tread's edge margin: a step in place, the second one is an error
    walker = Walker([], WalkParams(sole=TALOS_SOLE), ground=terrain, allocator=alloc)
    est = Estimate(np.array([0.0, 0.0, 0.87]), np.zeros(3), feet, {s: np.zeros(3) for s in Side},
                   {s: True for s in Side})
    with pytest.raises(ControllerError, match=r"^no next footstep from where the feet are \(no foothold within"):
        walker.tick(0, est)


def test_step_length_key_sets_the_allocators_level_step(tmp_path):
    """walk.step_length: the goal walk's steps on level ground are that long (the last one as far as the goal)."""
    data = {"robot": "talos", "walk": {"step_duration": 1.2, "goal": [1.0, 0.0], "step_length": 0.3}}
    sc = parse(data, tmp_path / "long.toml")
    assert sc.walk.step_length == 0.3
    from models.robots import PROFILES
    from tools.loop import make_allocator

    feet = _feet()
    _, plan = make_allocator(sc, PROFILES["talos"], TALOS_SOLE, feet)
    xs = [round(float(s.p_world[0]), 6) for s in plan]
    assert xs[:3] == [0.3, 0.6, 0.9] and xs[-1] == 1.0


@pytest.mark.parametrize("walk,message", [
    ({"step_duration": 1.2, "goal": [1.0, 0.0], "step_length": 0.5},
     "walk.step_length: must be <= 0.32 m, the longest step of talos (models/talos.py) (got 0.5)"),
    ({"step_duration": 1.2, "goal": [1.0, 0.0], "step_length": -0.1},
     "walk.step_length: must be > 0"),
    ({"step_duration": 1.2, "steps": [{"foot": "left", "at": [0.2, 0.085, 0.0]}], "step_length": 0.2},
     "walk.step_length: is the online allocator's step: give walk.goal, not walk.steps (got 0.2)"),
])
def test_step_length_key_errors(tmp_path, walk, message):
    with pytest.raises(ScenarioError) as e:
        parse({"robot": "talos", "walk": walk}, tmp_path / "bad.toml")
    assert message in str(e.value) and str(e.value).startswith(str(tmp_path / "bad.toml"))
