"""Step logic on the point mass: lift-off gating, landing at T, the duration extension in closed loop, pushes
at times read from a calm walk's events."""

import dataclasses
import math

import numpy as np
import pytest

from conftest import max_desired_zmp_outside, mid_single_support_tick, single_support_windows
from controller.support import Side, SoleShape, SupportRegion
from controller.gait import Walker
from controller.types import EventKind, Footstep, Phase, WalkParams
from models.terrain import Terrain
from tools.loop import run_scenario
from tools.scenario import parse

PUSH_DURATION = 0.1  # [s]
STEPS = [{"foot": "left", "at": [0.12, 0.05, 0.0]}, {"foot": "right", "at": [0.24, -0.05, 0.0]},
         {"foot": "left", "at": [0.36, 0.05, 0.0]}, {"foot": "right", "at": [0.36, -0.05, 0.0]}]


def _scenario(tmp_path, step_duration, steps, disturbances=()):
    data = {"robot": "point-mass", "walk": {"step_duration": step_duration, "steps": steps}}
    if disturbances:
        data["disturbances"] = list(disturbances)
    return parse(data, tmp_path / "case.toml")


@pytest.fixture(scope="module")
def calm(tmp_path_factory):
    """The 4-step walk without disturbance: its events time the pushes of the other tests."""
    return run_scenario(_scenario(tmp_path_factory.mktemp("calm"), 0.8, STEPS))


def _push(start_tick: int, dt: float, force_y: float) -> dict:
    return {"kind": "push", "start": start_tick * dt, "duration": PUSH_DURATION, "force": [0.0, force_y, 0.0]}


def _centred_push_tick(result, step: int) -> int:
    """The first tick of a PUSH_DURATION push centred on the middle of step `step`'s single support."""
    return mid_single_support_tick(result, step) - int(round(0.5 * PUSH_DURATION / result.trace.dt))


def test_the_foot_lifts_off_at_the_first_tick_the_desired_zmp_is_in_the_pivot_sole(calm):
    """Gating read from the trace: at each LIFT_OFF tick the desired ZMP is inside the pivot sole; at every
    double-support tick before it, it was outside (so the lift-off is not late either). A double support of no
    tick (the ZMP already in the new pivot sole at the landing) has the previous step's single support before."""
    tr, sole = calm.trace, calm.scenario.sole
    lifts = [e for e in calm.walker.events if e.kind is EventKind.LIFT_OFF]
    landings = [0] + [e.tick for e in calm.walker.events if e.kind is EventKind.LANDING]
    assert len(lifts) == 4
    for lift, ds_start in zip(lifts, landings):
        pivot = Side(lift.data["foot"]).other
        k = lift.tick

        def inside(tick):
            return SupportRegion.of_soles(sole, [tr.foot(pivot)[tick]]).contains(tr["zmp_desired"][tick])

        assert inside(k) and tr["phase"][k, 0] == Phase.SINGLE_SUPPORT.index
        for j in range(ds_start, k):
            assert tr["phase"][j, 0] == Phase.DOUBLE_SUPPORT.index and not inside(j), j
        if k == ds_start and k > 0:
            assert tr["phase"][k - 1, 0] == Phase.SINGLE_SUPPORT.index
    assert lifts[0].tick > 100  # from standing, the ZMP needs time to travel into the pivot sole (207 ticks)
    assert tr["left_foot"][lifts[0].tick + 50, 2] > 0.0  # and then the foot rises


def test_duration_extension_keeps_the_desired_zmp_inside(tmp_path):
    # A long, fast first step from a standing start: at T = 0.3 s the law needs the ZMP outside the soles.
    steps = [{"foot": "left", "at": [0.30, 0.10, 0.0]}, {"foot": "right", "at": [0.30, -0.05, 0.0]}]
    sc = _scenario(tmp_path, 0.3, steps)
    r = run_scenario(sc)
    assert any(e.kind is EventKind.EXTENSION for e in r.walker.events)
    assert max_desired_zmp_outside(r) <= 0.0
    assert r.walker.landings[0].step_duration > 0.3  # measured 0.475 s
    assert r.completed
    for landing in r.walker.landings:
        assert landing.cp_error < 1e-12  # measured <= 7e-17 m: the extended horizon is still landed exactly


def test_without_extension_the_same_case_leaves_the_support(tmp_path, monkeypatch):
    from controller.planners import FootGuidedPlanner

    monkeypatch.setattr(FootGuidedPlanner, "extends", False)
    steps = [{"foot": "left", "at": [0.30, 0.10, 0.0]}, {"foot": "right", "at": [0.30, -0.05, 0.0]}]
    r = run_scenario(_scenario(tmp_path, 0.3, steps))
    assert max_desired_zmp_outside(r) > 0.01
    assert r.walker.max_zmp_outside_support == pytest.approx(max_desired_zmp_outside(r), abs=1e-12)


def _with_params(monkeypatch, **changes):
    """Run the next scenarios with these WalkParams fields changed (as a robot profile would set them)."""
    import tools.loop as loop_module

    original = loop_module.walk_params
    monkeypatch.setattr(loop_module, "walk_params",
                        lambda sc, profile, sole: dataclasses.replace(original(sc, profile, sole), **changes))


def test_a_push_changes_the_command_from_the_tick_after_it_starts(calm, tmp_path):
    """6 N for 0.1 s at the middle of step 1's single support: the commands are those of the calm walk up to the
    push's first tick (its force acts during that tick), differ on the next, and every step still lands."""
    k0 = _centred_push_tick(calm, 1)
    pushed = run_scenario(_scenario(tmp_path, 0.8, STEPS, [_push(k0, calm.trace.dt, 6.0)]))
    np.testing.assert_array_equal(pushed.trace["zmp_desired"][:k0 + 1], calm.trace["zmp_desired"][:k0 + 1])
    assert np.abs(pushed.trace["zmp_desired"][k0 + 1] - calm.trace["zmp_desired"][k0 + 1]).max() > 0.0
    k_end = k0 + int(round(PUSH_DURATION / calm.trace.dt))
    assert np.abs(pushed.trace["zmp_desired"][k_end] - calm.trace["zmp_desired"][k_end]).max() > 1e-3
    assert pushed.completed
    assert max(l.cp_error for l in pushed.walker.landings) < 1e-12  # the law still lands the CP exactly


def test_landing_modification_recovers_a_push_no_extension_can(calm, tmp_path, monkeypatch):
    # 2 N s sideways on 6 kg centred on the middle of step 2's single support, toward the swing foot's side.
    k0 = _centred_push_tick(calm, 2)
    lift, landing = single_support_windows(calm.walker.events)[1]
    assert lift < k0 and k0 + 100 < landing  # the whole push within the single support
    sc = _scenario(tmp_path, 0.8, STEPS, [_push(k0, calm.trace.dt, -20.0)])
    r = run_scenario(sc)
    kinds = [e.kind for e in r.walker.events]
    assert EventKind.EXTENSION_FAILED in kinds and EventKind.LANDING_MODIFIED in kinds
    assert r.completed
    moved = r.walker.landings[1]
    assert moved.planned[1] < -0.1  # the right foot stepped out to catch the push
    assert max(l.cp_error for l in r.walker.landings) < 1e-12

    _with_params(monkeypatch, modify_landing=False)
    r = run_scenario(sc)
    assert not r.completed and r.fall_reason is not None


def test_with_a_transfer_time_the_law_lands_the_capture_point_on_its_aim_short_of_the_target(tmp_path,
                                                                                               monkeypatch):
    """transfer_time tau: the law's aim is the target drawn toward the pivot point p, xi = p + (target - p)
    e^(-zeta tau), so that with the ZMP held at p for tau after touchdown the capture point reaches the target
    (xi' = zeta (xi - p), eqs. 1-2). On the point mass the law lands it on that aim exactly."""
    tau = 0.04
    _with_params(monkeypatch, transfer_time=tau)
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS))
    assert r.completed
    landings = [e for e in r.walker.events if e.kind is EventKind.LANDING]
    for event, step in zip(landings, STEPS):
        pivot = r.trace.foot(Side(step["foot"]).other)[event.tick][:2]  # where the pivot foot stands (measured)
        zeta = float(r.trace["zeta"][event.tick - 1, 0])
        target = np.array(step["at"][:2])
        aim = pivot + np.exp(-zeta * tau) * (target - pivot)
        assert np.allclose(event.data["cp_target"], aim, rtol=0.0, atol=1e-12)
        assert event.data["cp_target_error"] < 1e-12
        after = pivot + (np.array(event.data["cp_target"]) - pivot) * np.exp(zeta * tau)  # tau with ZMP at p
        assert np.allclose(after, target, rtol=0.0, atol=1e-12)
        assert np.linalg.norm(aim - target) > 0.01  # 8-16 mm short of the landing point


def test_a_modified_landing_puts_the_zmp_inside_with_a_transfer_time(calm, tmp_path, monkeypatch):
    """The landing-point modification inverts the law through the transfer aim: at every tick it moves the
    landing, the desired ZMP is on the support (a wrong inverse would leave it out by ~15 % of the demand)."""
    _with_params(monkeypatch, transfer_time=0.04)
    sc = _scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 2), calm.trace.dt, -20.0)])
    r = run_scenario(sc)
    assert r.completed
    modified = [e.tick for e in r.walker.events if e.kind is EventKind.LANDING_MODIFIED]
    assert modified
    tr, sole = r.trace, r.scenario.sole
    for k in modified:
        region = SupportRegion.of_soles(sole, [tr.foot(Side.LEFT)[k]])
        assert region.signed_distance(tr["zmp_desired"][k][:2]) <= 1e-9, k


def test_a_negative_transfer_time_is_refused():
    from controller.gait import Walker
    from controller.types import WalkParams

    with pytest.raises(ValueError, match=r"^transfer_time must be finite and >= 0 s \(got -0\.01\)$"):
        Walker([], WalkParams(transfer_time=-0.01))
    Walker([], WalkParams(transfer_time=0.0))


@pytest.mark.parametrize("value, shown", [(-0.001, r"-0\.001"), (math.nan, "nan"), (math.inf, "inf")])
def test_a_lift_off_unloaded_time_that_is_not_a_finite_time_is_refused(value, shown):
    with pytest.raises(ValueError, match=rf"^lift_off_unloaded_time must be finite and >= 0 s \(got {shown}\)$"):
        Walker([], WalkParams(lift_off_unloaded_time=value))
    Walker([], WalkParams(lift_off_unloaded_time=0.0))


def test_a_saturated_lift_off_time_that_is_not_positive_is_refused():
    from controller.gait import Walker
    from controller.types import WalkParams

    for bad in (0.0, -0.01, math.nan):
        with pytest.raises(ValueError, match=rf"^saturated_lift_off must be > 0 s, inf for off \(got {bad!r}\)$"):
            Walker([], WalkParams(saturated_lift_off=bad))
    Walker([], WalkParams(saturated_lift_off=math.inf))


def _consecutive(windows):
    """(this step's window, the previous step's window) for every step after the first."""
    return zip(windows[1:], windows)


def test_lift_off_waits_at_most_lift_off_wait_for_the_leaving_foot_to_unload(calm, tmp_path, monkeypatch):
    """The point mass's kinematic feet carry their contact until they lift: every lift-off after a touchdown
    waits exactly the bound (without it, the calm walk lifts off on the touchdown tick or the next)."""
    wait_ticks = 40
    _with_params(monkeypatch, lift_off_wait=wait_ticks * calm.trace.dt)
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS))
    assert r.completed
    for (lift, _), (_, landing) in _consecutive(single_support_windows(r.walker.events)):
        assert lift - landing == wait_ticks
    for (lift, _), (_, landing) in _consecutive(single_support_windows(calm.walker.events)):
        assert lift - landing < wait_ticks


def test_the_law_keeps_the_desired_zmp_the_margin_inside_the_soles(tmp_path, monkeypatch):
    """The long fast step of the extension test puts the desired ZMP on the sole edge; with zmp_margin the law's
    soles are shrunk and the desired ZMP stays that far inside the real ones, at every tick."""
    steps = [{"foot": "left", "at": [0.30, 0.10, 0.0]}, {"foot": "right", "at": [0.30, -0.05, 0.0]}]
    plain = run_scenario(_scenario(tmp_path, 0.3, steps))
    assert max_desired_zmp_outside(plain, clip=False) > -1e-9  # on the edge
    margin = 0.01
    _with_params(monkeypatch, zmp_margin=margin)
    r = run_scenario(_scenario(tmp_path, 0.3, steps))
    assert r.completed
    assert max_desired_zmp_outside(r, clip=False) <= -margin + 1e-9
    assert r.walker.landings[0].step_duration > plain.walker.landings[0].step_duration  # a longer extension


def test_a_push_beyond_the_legs_reach_shortens_the_step(calm, tmp_path, monkeypatch):
    """2 N s sideways at mid single support of step 2, a 0.3 m reach: the landing that would catch the push is
    out of reach (0.46 m from the pivot), so the step lands sooner (the capture point diverges as e^(zeta t)),
    within reach; kept at its time, the clamped landing cannot catch it."""
    k0 = _centred_push_tick(calm, 2)
    sc = _scenario(tmp_path, 0.8, STEPS, [_push(k0, calm.trace.dt, -20.0)])
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True)
    r = run_scenario(sc)
    shortened = [e for e in r.walker.events if e.kind is EventKind.STEP_SHORTENED]
    assert shortened and all(e.data["new_remaining"] < e.data["old_remaining"] for e in shortened)
    assert shortened[0].text.startswith("step shortened: ")
    assert r.completed
    moved, pivot = r.walker.landings[1], r.walker.landings[0]
    assert np.linalg.norm(moved.planned[:2] - pivot.planned[:2]) <= 0.3 + 0.005  # measured 0.300 m
    assert moved.step_duration < calm.walker.landings[1].step_duration - 0.05  # measured 0.728 s against 0.8 s
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=False)
    assert not run_scenario(sc).completed


def _late_landing_moves(result, min_time: float) -> list:
    """The LANDING_MODIFIED events of step 2 (the pushed one) with less than min_time [s] (less one tick) left."""
    dt = result.trace.dt
    landing_tick = [e.tick for e in result.walker.events if e.kind is EventKind.LANDING][1]
    return [e for e in result.walker.events
            if e.kind is EventKind.LANDING_MODIFIED and 0 < (landing_tick - e.tick) * dt < min_time - dt]


def test_a_landing_move_cut_by_its_rate_goes_on_with_less_than_the_min_time_left(calm, tmp_path, monkeypatch):
    """The push of the step-timing test with modify_landing_min_time 0.3 s and modify_landing_rate 1 m/s: the step
    is shortened to 0.301 s left, so the landing that catches the push (0.11 m further out) cannot be reached
    within the rate before less than the minimum time is left. The move goes on at the rate after that: the
    capture point lands on its target (measured 3e-17 m) and the walk completes. Stopped there, the landing
    stayed 0.11 m short, the capture point 92 mm off, and the walk fell."""
    min_time, rate = 0.3, 1.0
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, modify_landing_min_time=min_time,
                 modify_landing_rate=rate)
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 2), calm.trace.dt, -20.0)]))
    assert r.completed
    dt = r.trace.dt
    late = _late_landing_moves(r, min_time)
    moved = abs(late[-1].data["new"][1] - late[0].data["old"][1]) if late else 0.0
    assert moved > 0.1  # measured 0.112 m, at most rate * dt per tick
    assert all(math.dist(e.data["old"], e.data["new"]) <= rate * dt + 1e-12 for e in late)
    assert r.walker.landings[1].cp_error < 1e-9


def test_a_landing_still_owed_moves_again_after_the_zmp_was_back_in_the_dead_band(calm, tmp_path, monkeypatch):
    """The walk of the test above with a second push of 20 N for 0.05 s, 30 ms after its late moves have
    brought the desired ZMP back within the dead band (0.16 s before the landing, under modify_landing_min_time
    left). The first move's last tick was cut by the rate, so the landing is still owed: the moves resume
    (measured 110 consecutive ticks, a 34-tick gap, then 149 more) and the walk completes, the capture point
    29 mm from its target at the touchdown. Forgetting the rate cut once the ZMP was back (tried: no move then
    starts late) left the step to the extension alone, and the walk fell."""
    min_time, rate = 0.3, 1.0
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, modify_landing_min_time=min_time,
                 modify_landing_rate=rate)
    dt = calm.trace.dt
    first = [_push(_centred_push_tick(calm, 2), dt, -20.0)]

    def late_moves(result):
        return [e.tick for e in _late_landing_moves(result, min_time)]

    before = late_moves(run_scenario(_scenario(tmp_path, 0.8, STEPS, first)))
    assert before == list(range(before[0], before[-1] + 1))  # one run of consecutive ticks
    second_tick = before[-1] + 30
    second = {"kind": "push", "start": second_tick * dt, "duration": 0.05, "force": [0.0, -20.0, 0.0]}
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS, first + [second]))
    assert r.completed
    resumed = [t for t in late_moves(r) if t > second_tick]
    assert len(resumed) > 100, resumed  # measured 149
    assert r.walker.landings[1].cp_error < 0.035  # measured 0.029 m


def _horizon_end_before_touchdown(result) -> list[int]:
    """[ticks] for each landing, how long after the law's horizon ended (its scheduled tick) the touchdown came."""
    return [e.tick - e.data["scheduled_tick"] for e in result.walker.events if e.kind is EventKind.LANDING]


def test_the_touchdown_lead_learns_the_touchdowns_timing_error(tmp_path, monkeypatch):
    """touchdown_lead 20 ms on the point mass, whose step ends on the clock: every touchdown comes the whole
    lead after the law's horizon ended. With touchdown_lead_window 3 the lead is corrected by the median of the
    errors of the last three steps, from the first: after one touchdown the horizon ends at the touchdown.
    Without the window, 20 ticks early every step. (The landing moves of the law's last 20 ticks, run on its
    last tick once its horizon ended, do not count as a re-timed step.)"""
    _with_params(monkeypatch, touchdown_lead=0.02)
    sc = _scenario(tmp_path, 0.8, STEPS)
    assert _horizon_end_before_touchdown(run_scenario(sc)) == [20, 20, 20, 20]
    _with_params(monkeypatch, touchdown_lead=0.02, touchdown_lead_window=3)
    r = run_scenario(sc)
    assert r.completed
    assert _horizon_end_before_touchdown(r) == [20, 0, 0, 0]


def test_a_pushed_step_teaches_the_touchdown_lead_nothing(calm, tmp_path, monkeypatch):
    """The walk above with a push in the first step's single support, which moves its landing while the law's
    horizon is open: that step's timing error is the push's, so the second step keeps the predicted lead (20
    ticks early); the second, unpushed, teaches the third."""
    _with_params(monkeypatch, touchdown_lead=0.02, touchdown_lead_window=3)
    dt = calm.trace.dt
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 1), dt, -20.0)]))
    assert r.completed
    first_landing = [e.tick for e in r.walker.events if e.kind is EventKind.LANDING][0]
    scheduled = [e.data["scheduled_tick"] for e in r.walker.events if e.kind is EventKind.LANDING][0]
    assert any(e.kind is EventKind.LANDING_MODIFIED and e.tick < scheduled for e in r.walker.events
               if e.tick < first_landing)
    assert _horizon_end_before_touchdown(r) == [20, 20, 0, 0]


def test_the_touchdown_lead_is_learnt_and_corrected_on_level_swings_only(tmp_path, monkeypatch):
    """The walk of the test above up a 0.03 m step: the two swings onto it keep the predicted lead and teach
    nothing (over an edge a foot lands otherwise than on the level: TALOS's stair-limit walks on 0.25 m treads
    fell when they did); the level swings are corrected by what the level swings before them taught."""
    _with_params(monkeypatch, touchdown_lead=0.02, touchdown_lead_window=3)
    steps = [{"foot": "left", "at": [0.12, 0.05, 0.0]}, {"foot": "right", "at": [0.24, -0.05, 0.0]},
             {"foot": "left", "at": [0.42, 0.05, 0.03]}, {"foot": "right", "at": [0.42, -0.05, 0.03]},
             {"foot": "left", "at": [0.50, 0.05, 0.03]}, {"foot": "right", "at": [0.50, -0.05, 0.03]}]
    data = {"robot": "point-mass", "walk": {"step_duration": 0.8, "steps": steps},
            "terrain": {"kind": "stairs", "start": 0.3, "rise": 0.03, "run": 0.3, "count": 1}}
    r = run_scenario(parse(data, tmp_path / "up.toml"))
    assert r.completed
    assert _horizon_end_before_touchdown(r) == [20, 0, 20, 20, 0, 0]


@pytest.mark.parametrize("window", [-1, 2.0, True])
def test_a_touchdown_lead_window_that_is_not_a_count_of_steps_is_refused(window):
    with pytest.raises(ValueError, match=rf"^touchdown_lead_window must be a whole number of steps >= 0 "
                                         rf"\(got {window!r}\)$"):
        Walker([], WalkParams(touchdown_lead_window=window))
    Walker([], WalkParams(touchdown_lead_window=0))


def test_a_zmp_margin_that_leaves_no_sole_is_refused():
    from controller.gait import Walker
    from controller.types import WalkParams

    with pytest.raises(ValueError, match=r"^zmp_margin must be in \[0, half the sole's width\) \(got 0\.03 for a "
                                         r"0\.09 x 0\.06 m sole\)$"):
        Walker([], WalkParams(zmp_margin=0.03))
    Walker([], WalkParams(zmp_margin=0.029))


def test_a_late_lift_off_keeps_the_swing_under_max_swing_speed(tmp_path, monkeypatch):
    """Lift-off held 0.65 s into 0.8 s steps (lift_off_wait; the point mass never unloads a foot): the landing
    is delayed to min_swing_duration after the lift-off, or with max_swing_speed to (swing distance +
    2 clearance) / max_swing_speed, to the tick."""
    sc = _scenario(tmp_path, 0.8, STEPS[:3])
    _with_params(monkeypatch, lift_off_wait=0.65)
    short = single_support_windows(run_scenario(sc).walker.events)
    assert [b - a for a, b in short] == [200] * 3  # min_swing_duration 0.2 s
    _with_params(monkeypatch, lift_off_wait=0.65, max_swing_speed=0.5)
    r = run_scenario(sc)
    assert r.completed
    for (lift, land), step in zip(single_support_windows(r.walker.events), STEPS):
        start = r.trace.foot(Side(step["foot"]))[lift]
        length = math.hypot(step["at"][0] - start[0], step["at"][1] - start[1]) + 2 * r.walker.params.swing_clearance
        assert land - lift == math.ceil(length / (0.5 * sc.dt)), (lift, land)


def test_max_swing_speed_must_be_positive():
    with pytest.raises(ValueError, match=r"^max_swing_speed must be > 0 m/s, inf for off \(got 0\.0\)$"):
        Walker([], WalkParams(max_swing_speed=0.0))
    with pytest.raises(ValueError, match=r"^max_swing_speed must be > 0 m/s, inf for off \(got nan\)$"):
        Walker([], WalkParams(max_swing_speed=math.nan))


def test_a_lift_off_that_never_comes_is_made_when_overdue(tmp_path, monkeypatch):
    """A planner that never allows the lift-off (a step whose target holds the law's ZMP off the pivot sole,
    measured on a G1 turning walk): past T plus max_extension in double support (counted from T -
    min_swing_duration, where the landing starts being delayed) the foot lifts off anyway, with a
    LIFT_OFF_OVERDUE event, and the walk completes."""
    import tools.loop as loop_module
    from controller.planners import FootGuidedPlanner

    class NeverLifts(FootGuidedPlanner):
        def may_lift_off(self, ctx, pivot_sole) -> bool:
            return False

    monkeypatch.setattr(loop_module, "make_planner", lambda *args: NeverLifts())
    _with_params(monkeypatch, max_extension=0.5)
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS[:2]))
    overdue = [e for e in r.walker.events if e.kind is EventKind.LIFT_OFF_OVERDUE]
    assert len(overdue) == 2
    for e in overdue:
        assert e.data["waited"] == pytest.approx(0.8 + 0.5 - 0.2, abs=2e-3)
    assert overdue[0].text == "lift-off overdue after 1.10 s in double support: lifting without the desired ZMP " \
                              "in the pivot sole"
    assert r.completed


def test_a_double_support_whose_law_stays_saturated_lifts_off(calm, tmp_path, monkeypatch):
    """Held in double support (lift_off_wait 0.3 s), a 10 N s sideways push toward the pivot right after the first
    landing takes the law's ZMP outside both soles: the lift-off comes on the tick the saturation has lasted
    saturated_lift_off, with a LIFT_OFF_SATURATED event, not after the wait (read from the trace's zmp_outside).
    The capture point is nearer the pivot sole than the leaving one, so the double support does not hold."""
    landing = calm.walker.landings[0].tick
    push = {"kind": "push", "start": (landing + 1) * calm.trace.dt, "duration": PUSH_DURATION,
            "force": [0.0, 10.0, 0.0]}
    sc = _scenario(tmp_path, 0.8, STEPS, [push])
    _with_params(monkeypatch, lift_off_wait=0.3, saturated_lift_off=0.01)
    r = run_scenario(sc)
    assert r.completed
    (event,) = [e for e in r.walker.events if e.kind is EventKind.LIFT_OFF_SATURATED]
    assert not [e for e in r.walker.events if e.kind is EventKind.DOUBLE_SUPPORT_HELD]
    outside = r.trace["zmp_outside"][:, 0]
    assert np.all(outside[event.tick - 9:event.tick + 1] > 0.0)  # 10 ticks: 0.01 s
    assert not outside[event.tick - 10] > 0.0
    assert event.tick - landing < 0.3 / calm.trace.dt  # measured 75 ms
    assert event.text == "lift-off after 0.07 s in double support: the desired ZMP stayed outside both soles"
    _with_params(monkeypatch, saturated_lift_off=math.inf)  # off: the double support waits
    held = run_scenario(sc)
    assert not [e for e in held.walker.events if e.kind is EventKind.LIFT_OFF_SATURATED]
    assert single_support_windows(held.walker.events)[1][0] - landing == round(0.3 / calm.trace.dt)


def _standing(cp_y: float) -> "Estimate":
    """Feet at y = +-0.1 m, the COM 0.66 m up at rest over (0, cp_y) [m]: its capture point there."""
    from controller.types import Estimate

    feet = {Side.LEFT: np.array([0.0, 0.1, 0.0]), Side.RIGHT: np.array([0.0, -0.1, 0.0])}
    return Estimate(np.array([0.0, cp_y, 0.66]), np.zeros(3), feet, {s: np.zeros(3) for s in Side},
                    {s: True for s in Side})


def test_a_double_support_holds_a_capture_point_over_the_leaving_foot_until_the_law_can_lift_it():
    """The right foot is to step, the capture point at rest over it (y -0.09 m, inside both soles): the law over
    the left pivot asks for its ZMP 59 mm outside both soles. Held, the ZMP is the capture-point regulator's,
    cp + settle_rate / zeta (cp - pivot), clipped to both soles (on their right edge), the landing stays where
    the first saturated tick left it, and the foot stays down while the capture point is there and midway
    between the feet (the law's ZMP still outside the pivot sole); 0.04 m from the pivot it lifts."""
    walker = Walker([Footstep(Side.RIGHT, np.array([0.15, -0.1, 0.0]))],
                    WalkParams(saturated_lift_off=0.01, sole=SoleShape(0.18, 0.06, 0.05)))
    for k in range(50):  # 50 ms: five times saturated_lift_off
        command = walker.tick(k, _standing(-0.09))
        assert walker.phase is Phase.DOUBLE_SUPPORT
        assert -0.09 + walker.params.settle_rate / command.zeta * (-0.09 - 0.1) < -0.13  # the demand, clipped
        np.testing.assert_allclose(command.zmp[:2], [0.0, -0.13], atol=1e-12)
    (held,) = [e for e in walker.events if e.kind is EventKind.DOUBLE_SUPPORT_HELD]
    assert held.tick == 0 and held.data["outside"] > 0.05  # measured 58.7 mm
    landing = walker.steps[0].p_world.copy()
    for k in range(50, 100):
        walker.tick(k, _standing(0.0))
        assert walker.phase is Phase.DOUBLE_SUPPORT
    assert not [e for e in walker.events if e.kind is EventKind.LANDING_MODIFIED and e.tick > 0]
    np.testing.assert_array_equal(walker.steps[0].p_world, landing)
    assert not [e for e in walker.events if e.kind is EventKind.LIFT_OFF_SATURATED]
    walker.tick(100, _standing(0.06))
    assert walker.phase is Phase.SINGLE_SUPPORT


def _standing_at(cp_x: float) -> "Estimate":
    """_standing(0) with the COM, at rest, over (cp_x, 0) [m]: its capture point there."""
    est = _standing(0.0)
    est.p_world_com[0] = cp_x
    return est


def test_a_double_support_keeps_its_landing_while_both_soles_hold_the_capture_point():
    """Standing before a right step to (0.15, -0.1) m, the capture point at rest behind the ankles: the law over
    the left pivot asks for its ZMP behind the heels (x -0.05 m), 25 mm and 55 mm outside both soles with the
    capture point at x -0.03 and -0.045 m (inside them). A double support that waits for the law (no
    saturated_lift_off) brings it back without a step, so the landing stays (the modification had moved it 0.29 m
    and 0.62 m back, behind the feet); 30 mm past the heels it moves back."""
    for cp_x, outside in ((-0.03, 0.0248), (-0.045, 0.0548)):
        walker = Walker([Footstep(Side.RIGHT, np.array([0.15, -0.1, 0.0]))],
                        WalkParams(modify_landing=True, sole=SoleShape(0.18, 0.06, 0.05)))
        for k in range(20):
            walker.tick(k, _standing_at(cp_x))
        assert walker.phase is Phase.DOUBLE_SUPPORT
        assert walker.max_zmp_outside_support == pytest.approx(outside, abs=1e-4)
        assert not [e for e in walker.events if e.kind is EventKind.LANDING_MODIFIED]
        np.testing.assert_array_equal(walker.steps[0].p_world, [0.15, -0.1, 0.0])
    walker = Walker([Footstep(Side.RIGHT, np.array([0.15, -0.1, 0.0]))],
                    WalkParams(modify_landing=True, sole=SoleShape(0.18, 0.06, 0.05)))
    walker.tick(0, _standing_at(-0.08))
    (moved,) = [e for e in walker.events if e.kind is EventKind.LANDING_MODIFIED]
    assert moved.data["new"][0] < -0.5


def test_a_shortened_step_leaves_the_swing_foot_the_time_to_get_to_its_landing(calm, tmp_path, monkeypatch):
    """The two-step catch below with max_swing_speed 2 m/s: the step is shortened not to one tick but to the time
    the swing foot needs to get to its landing at that speed, over its distance and its height (measured 0.058 s
    for 0.114 m), and lands then. The point mass sets its foot down on the landing point wherever the swing foot
    is, so here the floor only costs time; a real foot put down early lands where it is."""
    speed = 2.0
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, saturated_lift_off=0.01,
                 max_swing_speed=speed)
    r = run_scenario(_scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 2), calm.trace.dt, 25.0)]))
    assert r.completed
    dt = r.trace.dt
    first = next(e for e in r.walker.events if e.kind is EventKind.STEP_SHORTENED and e.data["two_step"])
    landing = r.walker.landings[1]
    foot = r.trace.foot(landing.foot)[first.tick]
    distance = math.hypot(*(landing.planned[:2] - foot[:2])) + abs(float(foot[2] - landing.planned[2]))
    assert first.data["new_remaining"] == pytest.approx(distance / speed, abs=2 * dt)  # 0.058 s against 0.057
    assert first.data["new_remaining"] > 50 * dt
    assert abs(landing.tick - first.tick - first.data["new_remaining"] / dt) <= 1
    # held at its time by the floor, the step is no news: the log has real shortenings and one failure a step
    shortened = [e for e in r.walker.events if e.kind is EventKind.STEP_SHORTENED]
    assert all(e.data["new_remaining"] < e.data["old_remaining"] for e in shortened)
    failed = [e.tick for e in r.walker.events if e.kind is EventKind.EXTENSION_FAILED]
    bounds = [0] + [l.tick for l in r.walker.landings]
    assert failed and all(sum(a <= t < b for t in failed) <= 1 for a, b in zip(bounds, bounds[1:]))
    monkeypatch.setattr(Walker, "_swing_reach_ticks", lambda self, ctx, step, aim, n, *args: n)
    unbounded = run_scenario(_scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 2), dt, 25.0)]))
    first = next(e for e in unbounded.walker.events if e.kind is EventKind.STEP_SHORTENED and e.data["two_step"])
    assert first.data["new_remaining"] == pytest.approx(dt)  # modify_landing_min_time 0: one tick


def test_a_push_that_takes_the_capture_point_past_the_pivot_sole_is_caught_in_two_steps(calm, tmp_path,
                                                                                         monkeypatch):
    """25 N for 0.1 s toward the stance side at mid single support of step 2: the capture point leaves the pivot
    sole outward, where the swing foot may not land. No duration brings it back, so the step is shortened to
    modify_landing_min_time (the point mass's 0: one tick), the pivot foot lifts off after saturated_lift_off and
    steps out, and the walk completes. Kept at its time, the swing lands too late and the walk falls. Without
    saturated_lift_off the pivot foot would not step out, and the step is not shortened."""
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, saturated_lift_off=0.01)
    sc = _scenario(tmp_path, 0.8, STEPS, [_push(_centred_push_tick(calm, 2), calm.trace.dt, 25.0)])
    r = run_scenario(sc)
    assert r.completed
    two_step = [e for e in r.walker.events if e.kind is EventKind.STEP_SHORTENED and e.data["two_step"]]
    assert two_step and two_step[0].data["new_remaining"] == pytest.approx(calm.trace.dt)
    assert two_step[0].text.endswith("ms (the capture point left the pivot sole outward: a two-step catch)")
    landing = r.walker.landings[1]
    assert landing.tick - two_step[0].tick <= 2
    saturated = [e for e in r.walker.events if e.kind is EventKind.LIFT_OFF_SATURATED]
    assert saturated and saturated[0].tick > landing.tick
    assert r.walker.landings[2].planned[1] > calm.walker.landings[2].planned[1] + 0.05  # the left foot stepped out
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, saturated_lift_off=math.inf)
    waits = run_scenario(sc)  # the pivot foot would not step out: the step keeps its time
    assert not [e for e in waits.walker.events if e.kind is EventKind.STEP_SHORTENED and e.data["two_step"]]
    _with_params(monkeypatch, max_step_length=0.3, shorten_steps=True, saturated_lift_off=0.01)
    monkeypatch.setattr(Walker, "_beyond_one_step", lambda self, *args: False)
    assert not run_scenario(sc).completed


def test_a_modified_landing_moves_the_rest_of_the_plan_with_it(calm, tmp_path, monkeypatch):
    """The push above with shift_plan_with_landing: every later planned landing is its plan moved by the
    modification (flat ground: all of it), so the walk keeps its stance width, and it completes."""
    k0 = _centred_push_tick(calm, 2)
    sc = _scenario(tmp_path, 0.8, STEPS, [_push(k0, calm.trace.dt, -20.0)])
    _with_params(monkeypatch, shift_plan_with_landing=True)
    r = run_scenario(sc)
    assert r.completed
    move = r.walker.landings[1].planned[:2] - np.array(STEPS[1]["at"][:2])
    assert move[1] < -0.05
    for landing, step in zip(r.walker.landings[2:], STEPS[2:]):
        np.testing.assert_allclose(landing.planned[:2], np.array(step["at"][:2]) + move, rtol=0, atol=1e-12)


@pytest.mark.parametrize("yaw, moved", [(0.0, [0.0, -0.1]), (0.5 * math.pi, [0.05, 0.0])])
def test_on_ground_with_edges_the_plan_moves_only_across_the_heading(yaw, moved):
    """Stairs: a tread's edges stay where they are, so only the modification's component across the step's
    heading yaw [rad] moves the later steps (heights kept); the step being modified is not touched."""
    steps = [Footstep(Side.LEFT, np.array([0.1, 0.1, 0.0]), yaw), Footstep(Side.RIGHT, np.array([0.4, -0.1, 0.1]), yaw),
             Footstep(Side.LEFT, np.array([0.7, 0.1, 0.2]), yaw)]
    stairs = Terrain(kind="stairs", start=0.25, rise=0.1, run=0.3, count=2)
    walker = Walker(steps, WalkParams(shift_plan_with_landing=True), ground=stairs)
    walker._shift_plan(yaw, np.array([0.05, -0.1]))
    np.testing.assert_array_equal(walker.steps[0].p_world, steps[0].p_world)
    for before, after in zip(steps[1:], walker.steps[1:]):
        np.testing.assert_allclose(after.p_world, before.p_world + np.array(moved + [0.0]), rtol=0, atol=1e-15)
        assert (after.side, after.yaw) == (before.side, before.yaw)
    flat = Walker(steps, WalkParams(shift_plan_with_landing=True), ground=Terrain("flat"))
    flat._shift_plan(yaw, np.array([0.05, -0.1]))
    np.testing.assert_allclose(flat.steps[2].p_world, steps[2].p_world + np.array([0.05, -0.1, 0.0]), rtol=0,
                               atol=1e-15)


def test_a_swing_over_an_edge_or_onto_another_level_takes_the_over_edges_approach_factor():
    """`swing_approach_factor_over_edges`: a swing whose sole (its world-x extent behind and ahead of the foot
    point) passes over a terrain edge, or that lands more than EDGE_HEIGHT_TOLERANCE above or below its takeoff,
    is towed with that approach factor; a level swing on one tread with the plain one."""
    from controller.gait import EDGE_HEIGHT_TOLERANCE

    terrain = Terrain("stairs", start=0.6, rise=0.10, run=0.30, count=2)  # edges at x = 0.6 and 0.9 m
    params = WalkParams(swing_approach_height=0.03, swing_approach_factor=25.0,
                        swing_approach_factor_over_edges=3.0)
    walker = Walker([Footstep(Side.LEFT, np.array([0.3, 0.1, 0.0]))], params, ground=terrain)
    heel, toe = params.sole.heel_to_point, params.sole.toe_from_point
    on_tread = (np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.1, 0.0]))
    assert not walker._over_edges(*on_tread, heel, toe)
    assert walker._over_edges(np.array([0.3, 0.1, 0.0]), np.array([0.7, 0.1, 0.1]), heel, toe)  # onto the stair
    toe_at_edge = 0.6 - toe  # the toe reaches the edge at this foot point
    assert not walker._over_edges(np.array([0.2, 0.1, 0.0]), np.array([toe_at_edge - 1e-6, 0.1, 0.0]), heel, toe)
    assert walker._over_edges(np.array([0.2, 0.1, 0.0]), np.array([toe_at_edge + 1e-6, 0.1, 0.0]), heel, toe)
    level = Walker([], params, ground=None)
    assert not level._over_edges(np.zeros(3), np.array([0.3, 0.0, EDGE_HEIGHT_TOLERANCE]), heel, toe)
    assert level._over_edges(np.zeros(3), np.array([0.3, 0.0, 1.01 * EDGE_HEIGHT_TOLERANCE]), heel, toe)
    # the factor reaches the tractor's path: its final approach is crossed 25x / 3x slower than its length
    for p_from, p_end, factor in (*on_tread, 25.0), (np.array([0.3, 0.1, 0.0]), np.array([0.7, 0.1, 0.1]), 3.0):
        walker.steps = [Footstep(Side.LEFT, p_end)]
        walker.step_index, walker._landing_tick = 0, 800
        path = walker._start_tractor(p_from, 0)
        speeds = np.array(path._speeds)
        assert speeds.max() / speeds.min() == pytest.approx(factor, rel=1e-12)
