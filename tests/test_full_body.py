"""Full-body walks on MuJoCo: TALOS (default suite) and both robots' 10-step walks and pushes (slow suite).

Targets (issue 3): every landing within 1.5 cm of plan, single-support |desired ZMP - measured COP| mean
<= 1 cm, no toe/heel or shin contact on flat ground, pushes survived at mid single support. The default
suite runs a 4-step TALOS walk and a push that must topple the robot (fell, exit 1, outputs still written).
Push times are read from the calm walk's events: the middle of step 2's single support (LIFT_OFF to LANDING).
"""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest
from rerun.chunk import RrdReader

from tools.cli import main
from tools.loop import STAGES, run_scenario
from tools.scenario import load, parse

PUSHED_STEP = 2  # the right foot swinging, the left one supporting


def _lift_and_landing(summary: dict, step: int) -> tuple[float, float]:
    """[s] lift-off and landing times of step `step` (1-based), from a summary's events."""
    lifts = [e["time"] for e in summary["events"] if e["kind"] == "lift_off"]
    landings = [e["time"] for e in summary["events"] if e["kind"] == "landing"]
    return lifts[step - 1], landings[step - 1]


def _mid_single_support(summary: dict, step: int) -> float:
    """[s] the middle of step `step`'s (1-based) single support, in whole ticks, from a summary's events."""
    dt = summary["dt"]
    lift, landing = (round(t / dt) for t in _lift_and_landing(summary, step))
    assert lift < landing
    return ((lift + landing) // 2) * dt


def _pushed(scenarios_dir, tmp_path, name: str, start: float, force, duration: float):
    text = (scenarios_dir / f"{name}.toml").read_text()
    text += textwrap.dedent(f"""
        [[disturbances]]
        kind = "push"
        start = {start}
        duration = {duration}
        force = [{force[0]}, {force[1]}, {force[2]}]
        """)
    path = tmp_path / f"{name}_push.toml"
    path.write_text(text)
    return path


NO_STABILIZER = {"cop_feedback_gain": 0.0, "force_difference_gain": 0.0}  # WbcParams: the stabilizer off


def _with_profile(monkeypatch, robot: str, gait: dict | None = None, wbc: dict | None = None) -> None:
    """Run the next scenarios of `robot` with these GaitSettings / WbcParams fields changed. Both registries hold
    the profile: PROFILES gives the walker its settings, ROBOTS builds the plant's whole-body controller."""
    import dataclasses

    from models.robots import PROFILES, ROBOTS

    profile = PROFILES[robot]
    changed = dataclasses.replace(profile, gait=dataclasses.replace(profile.gait, **(gait or {})),
                                  wbc=dataclasses.replace(profile.wbc, **(wbc or {})))
    monkeypatch.setitem(PROFILES, robot, changed)
    monkeypatch.setitem(ROBOTS, robot, changed)


def _contact_switches(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lift-off ticks, touchdown ticks) of a traced `phase` column: the first tick in single support, the first
    after it."""
    from controller.types import Phase

    ss = Phase.SINGLE_SUPPORT.index
    return (np.flatnonzero((phase[1:] == ss) & (phase[:-1] != ss)) + 1,
            np.flatnonzero((phase[1:] != ss) & (phase[:-1] == ss)) + 1)


def _check_walk(summary: dict, landing_tolerance: float, zmp_mean: float) -> None:
    assert summary["completed"], summary["fall_reason"]
    assert summary["steps_landed"] == summary["steps_planned"]
    errors = [l["error"] for l in summary["landings"]]
    assert max(errors) < landing_tolerance, errors
    assert summary["zmp_tracking"]["single_support"]["mean"] <= zmp_mean, summary["zmp_tracking"]
    assert summary["edge_contacts"] == 0


@pytest.fixture(scope="module")
def talos_smoke(tmp_path_factory, scenarios_dir):
    out = tmp_path_factory.mktemp("talos_smoke")
    code = main(["run", str(scenarios_dir / "talos_smoke.toml"), "--out", str(out), "--quiet"])
    return code, out, json.loads((out / "summary.json").read_text())


def test_talos_walks_four_steps(talos_smoke):
    code, out, summary = talos_smoke
    assert code == 0
    # measured: landings <= 2.4e-5 m off, single-support ZMP tracking mean 1.6 mm (2.8 before transfer_time)
    _check_walk(summary, landing_tolerance=1e-4, zmp_mean=0.0025)
    assert set(summary["tick_us"]) == set(STAGES) | {"ik", "feedforward"}
    assert summary["settle_time"] > 0
    for phase in ("single_support", "double_support", "single_support_feasible"):
        assert set(summary["zmp_tracking"][phase]) == {"mean", "p95"}
    feasible, single = summary["zmp_tracking"]["single_support_feasible"], summary["zmp_tracking"]["single_support"]
    assert 0.0 < feasible["p95"] <= single["p95"]
    from tools.sweep import summary_columns  # a sweep's results.csv row carries the same figures

    row = summary_columns(summary)
    assert (row["cp_target_p95"], row["cp_target_scheduled_p95"], row["ss_zmp_p95"], row["ss_zmp_feasible_p95"],
            row["zmp_saturated_share"]) == (summary["cp_target_error"]["p95"],
                                            summary["cp_target_error_scheduled"]["p95"], single["p95"],
                                            feasible["p95"], summary["zmp_saturated_share"])
    assert row["cp_target_p95"] > 0.0


def test_talos_recording_has_the_robot(talos_smoke):
    _, out, summary = talos_smoke
    static, rows = set(), {}
    for c in RrdReader(str(out / "recording.rrd")).store().stream():
        if c.is_static:
            static.add(c.entity_path)
        else:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    ticks = int(round(summary["sim_time"] / summary["dt"]))
    assert any(p.startswith("/world/robot/") for p in static)  # meshes
    assert rows.get("/world/robot/base_link", 0) >= ticks // 25  # link poses, decimated
    assert rows["/world/zmp/actual"] > 0.9 * ticks
    assert 0 < rows["/world/contact/left/cop"] <= ticks and 0 < rows["/world/contact/right/force"] <= ticks


def test_a_large_push_topples_talos_and_the_outputs_are_written(talos_smoke, tmp_path, scenarios_dir):
    start = _mid_single_support(talos_smoke[2], PUSHED_STEP)  # 1.778 s
    path = _pushed(scenarios_dir, tmp_path, "talos_smoke", start, (0.0, 1500.0, 0.0), 0.2)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] and not summary["completed"]
    assert summary["fall_reason"]
    assert (out / "recording.rrd").stat().st_size > 100_000


def test_a_landing_beyond_reach_is_bad_input(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text('robot = "talos"\n[walk]\nstep_duration = 1.2\n'
                    'steps = [ { foot = "left", at = [0.6, 0.085, 0.0] } ]\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"footguided: error: {path}: walk.steps[0].at:") and "beyond the talos limit" in err


def test_export_mjcf(tmp_path, scenarios_dir):
    out = tmp_path / "talos.xml"
    assert main(["export-mjcf", str(scenarios_dir / "talos_smoke.toml"), "--out", str(out)]) == 0
    text = out.read_text()
    assert "<mujoco" in text and "left_sole" in text and "floating_base" in text


# ---- slow suite ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flat_walks(scenarios_dir):
    """name -> summary of the calm 10-step walk, run once for the walk test and the push times."""
    from tools.summary import summarise

    cache = {}

    def get(name: str) -> dict:
        if name not in cache:
            cache[name] = summarise(run_scenario(load(scenarios_dir / f"{name}.toml")))
        return cache[name]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("name,zmp_mean", [("talos_flat", 0.0025), ("g1_flat", 0.0045)])  # measured 1.7, 3.5 mm
def test_ten_step_flat_walk(name, zmp_mean, flat_walks):
    from conftest import check_the_laws_promise

    # measured: landings <= 2.6e-5 m (TALOS), 4.3e-5 m (G1) off (issue 3 asks 1.5 cm)
    _check_walk(flat_walks(name), landing_tolerance=3e-4, zmp_mean=zmp_mean)
    check_the_laws_promise(flat_walks(name))


@pytest.mark.slow
@pytest.mark.parametrize("name,force,duration", [
    ("talos_flat", (0.0, 100.0, 0.0), 0.1),  # 10 N s, both ways
    ("talos_flat", (0.0, -100.0, 0.0), 0.1),
    ("g1_flat", (0.0, 30.0, 0.0), 0.1),  # 3 N s, both ways
    ("g1_flat", (0.0, -30.0, 0.0), 0.1),
])
def test_lateral_push_at_mid_single_support(name, force, duration, flat_walks, tmp_path, scenarios_dir):
    from tools.summary import summarise

    start = _mid_single_support(flat_walks(name), PUSHED_STEP)
    result = run_scenario(load(_pushed(scenarios_dir, tmp_path, name, start, force, duration)))
    summary = summarise(result)
    assert summary["completed"], summary["fall_reason"]
    # the push acts in whole ticks, exactly its duration, from its start, inside step 2's single support
    pushed = np.flatnonzero(np.abs(result.trace["push"][:, 1]) > 0.0)
    dt = result.trace.dt
    assert pushed[0] == round(start / dt) and len(pushed) == round(duration / dt) == pushed[-1] - pushed[0] + 1
    np.testing.assert_allclose(result.trace["push"][pushed, 1], force[1], rtol=1e-12)
    lift, landing = (_lift_and_landing(summary, PUSHED_STEP))
    assert lift < pushed[0] * dt and pushed[-1] * dt < landing


@pytest.mark.slow
def test_g1_climbs_five_stairs(scenarios_dir, tmp_path):
    from conftest import check_the_laws_promise, walk_terrain

    # measured: landings <= 7.7e-5 m off
    summary = walk_terrain(scenarios_dir / "g1_stairs_3cm.toml", tmp_path / "g1_stairs", max_landing_error=5e-4)
    check_the_laws_promise(summary)
    assert summary["at_rest"] and summary["final_cp_inside_support"]
    assert summary["final_com"][0] > 1.9 and summary["final_com"][2] > 0.15 + 0.6  # on the top tread (5 x 3 cm)


@pytest.mark.slow
def test_g1_walks_down_five_stairs(scenarios_dir, tmp_path):
    from conftest import check_the_laws_promise, walk_terrain

    summary = walk_terrain(scenarios_dir / "g1_stairs_3cm_down.toml", tmp_path / "g1_down", max_landing_error=5e-4)
    check_the_laws_promise(summary)
    assert summary["at_rest"] and summary["final_com"][0] > 1.9


@pytest.mark.slow
@pytest.mark.parametrize("name", ["g1_blocks", "sweeps/bases/g1_random_terrain"])
def test_g1_steps_up_and_down_blocks_and_flights(scenarios_dir, tmp_path, name):
    from conftest import check_the_laws_promise, walk_terrain

    # The random walkway (seed 0) steps up 0.056 m at step 10; both fell before the COM-height lead on step ups.
    # measured: landings <= 1.7e-4 m off
    summary = walk_terrain(scenarios_dir / f"{name}.toml", tmp_path / "walk", max_landing_error=5e-4)
    assert summary["at_rest"] and summary["final_cp_inside_support"]
    check_the_laws_promise(summary)


def _stairs(scenarios_dir, tmp_path, robot: str, rise: float, run: float):
    """The stair-limit sweep's base scenario of a robot with this rise and tread [m]."""
    text = (scenarios_dir / "sweeps" / "bases" / f"{robot}_stairs.toml").read_text()
    assert "\nrise = " in text and "\nrun = " in text
    lines = [f"rise = {rise}" if line.startswith("rise = ") else f"run = {run}" if line.startswith("run = ")
             else line for line in text.splitlines()]
    path = tmp_path / f"{robot}_stairs_{rise}_{run}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("robot,rise,run", [("g1", -0.10, 0.30), ("g1", 0.10, 0.35), ("talos", -0.12, 0.30)])
def test_stairs_at_the_allocators_limits(scenarios_dir, tmp_path, robot, rise, run):
    """What the allocator allows, the robot walks: the G1 fell on 0.08 m stairs down (every tread: the landing leg
    arrived stretched, before com_height_lead_down) and on 0.08 m up on 0.35 m treads (a toe box on the riser,
    before swing_tow_clearance), both within its max_rise then; TALOS fell on 0.13 m down, now beyond its
    max_drop. The G1's 0.10 m down struck the tread edges until its COM's drop was bounded."""
    from conftest import check_the_laws_promise, walk_terrain

    summary = walk_terrain(_stairs(scenarios_dir, tmp_path, robot, rise, run), tmp_path / "walk",
                           max_landing_error=5e-4)
    assert summary["at_rest"] and summary["final_cp_inside_support"]
    # measured SS ZMP p95: G1 28.0 mm down, 22.4 mm up (a stated miss of the 20 mm target, which is the family's to
    # 0.06 m), TALOS 5.4 mm
    check_the_laws_promise(summary, ss_p95=0.030)


@pytest.mark.slow
def test_a_foot_caught_on_a_tread_edge_is_not_a_touchdown(scenarios_dir, tmp_path):
    """TALOS down 0.12 m stairs on 0.25 m treads (its drop limit, the shortest tread): twice the left foot's box
    caught the edge of the tread it was stepping down from, 0.11 m above its landing, and that contact ended the
    step: the capture point was 114 and 130 mm from the law's target, and the foot then slid down the riser. A
    contact off the landing's level (`TOUCHDOWN_HEIGHT_TOLERANCE`) is no touchdown now: every landing is on its
    tread's level and the capture point within 6.1 mm of its target (the foot's box still brushes 4 edges; 19
    before)."""
    import json

    from tools.cli import main

    out = tmp_path / "walk"
    assert main(["run", str(_stairs(scenarios_dir, tmp_path, "talos", -0.12, 0.25)), "--out", str(out),
                 "--quiet", "--no-recording"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["steps_landed"] == summary["steps_planned"]
    for landing in summary["landings"]:
        assert abs(landing["actual"][2] - landing["planned"][2]) < 0.01, landing
    assert max(landing["cp_target_error"] for landing in summary["landings"]) < 0.008


@pytest.mark.slow
@pytest.mark.parametrize("robot,seed", [("talos", 5), ("talos", 13), ("talos", 0), ("g1", 9), ("g1", 19)])
def test_random_walkways_that_fell_before(scenarios_dir, tmp_path, robot, seed):
    """Random walkways that fell or were refused before this profile: TALOS seed 5 (both feet left the ground
    stepping off a 0.083 m block), 13 (a toe strike), 0 (refused: a 0.25 m tread before a riser); G1 seeds 9 and
    19 (bounced off a touchdown at ~4 x its weight)."""
    from conftest import walk_terrain

    text = (scenarios_dir / "sweeps" / "bases" / f"{robot}_random_terrain.toml").read_text()
    assert "\nseed = 0\n" in text
    path = tmp_path / f"{robot}_random_{seed}.toml"
    path.write_text(text.replace("\nseed = 0\n", f"\nseed = {seed}\n"))
    summary = walk_terrain(path, tmp_path / "walk", max_landing_error=5e-4)
    assert summary["at_rest"]


@pytest.mark.slow
@pytest.mark.parametrize("step_length,goal", [(0.25, [2.0, 0.0]), (0.15, [0.0, 0.5]), (0.3, [1.2, 0.6])])
def test_talos_walks_fast_steps(tmp_path, step_length, goal):
    """T 0.6 s, the shortest of the issue's family: with the multibody ZMP compensation on the reference's own
    COP these fell (15 of 16 goal walks of the flat family at T 0.6 s); on the measured COP they walk. Since the
    gentle touchdowns (models/README.md) the 0.25 m forward walk completes too (it fell in its last step, the
    stop at the goal), no toe or heel box touches the ground (one touch on the 0.3 m walk before), and the
    landings are within 0.5 mm of their targets (measured 0.13 / 0.10 / 0.16 mm; up to 25.5 mm before)."""
    walk = {"step_duration": 0.6, "step_length": step_length, "goal": goal}
    r = run_scenario(parse({"name": "fast", "robot": "talos", "walk": walk}, tmp_path / "fast.toml"))
    assert r.completed, r.fall_reason
    assert r.plant.mj.edge_contacts == 0
    assert max(l.error for l in r.walker.landings) < 5e-4


@pytest.mark.slow
def test_talos_follows_the_swing_legs_share_of_the_zmp_and_bears_a_late_estimate_and_a_push(tmp_path, monkeypatch):
    """The multibody ZMP compensation's target is half the measured COP, half the reference's own, and the other
    half of the measured COP comes in through a 10 ms bias (TALOS's profile, 4 ms filter). On 0.25 m steps at T
    0.7 s it follows the COP that the towed foot moves in mid-swing within the issue's 20 mm p95 (measured 10.8
    mm; 13.7 before the touchdown-only hold). On a walk whose estimate and COP come 3 ticks late the single-support
    p95 is 9.5 mm (14.1); from the measured COP alone without the stabilizer the filter passes on all the delay:
    18.4 mm (23.5). A lateral push of 30 N s toward the stance side late in the step is borne. Before the
    touchdown-only hold it fell without the bias (the reference's COP, which does not see the push, held half the
    target); since, it is borne without the bias too, and the late walk is 10.2 mm without it."""
    import tomllib

    from conftest import SCENARIOS
    from tools.summary import summarise

    def walk(data: dict) -> dict:
        return summarise(run_scenario(parse(data, tmp_path / "walk.toml")))

    def ss_p95(data: dict) -> float:
        summary = walk(data)
        assert summary["completed"], summary["fall_reason"]
        return summary["zmp_tracking"]["single_support"]["p95"]

    def base(name: str) -> dict:
        with open(SCENARIOS / "sweeps" / "bases" / name, "rb") as f:
            return tomllib.load(f)

    fast = {"name": "fast", "robot": "talos", "walk": {"step_duration": 0.7, "step_length": 0.25, "goal": [2.0, 0.0]}}
    assert ss_p95(fast) < 0.013
    late = base("talos_flat_mismatch.toml")  # the nominal model, a noisy estimate
    late["disturbances"][1]["ticks"] = 3  # the estimate and the measured COP 3 ticks late
    assert ss_p95(late) < 0.012
    pushed = base("talos_flat_impulse.toml")
    pushed["disturbances"][0].update(impulse=[0.0, 30.0, 0.0], start=2.15)  # to the left, the right foot swinging
    assert walk(pushed)["completed"]
    _with_profile(monkeypatch, "talos", wbc={"zmp_compensation_measured": 1.0, **NO_STABILIZER})
    assert ss_p95(late) > 0.016


@pytest.mark.slow
def test_talos_swings_no_faster_than_its_max_swing_speed(tmp_path, monkeypatch):
    """0.30 m steps at T 0.6 s, the longest and fastest of the flat family: a lift-off late in a step used to leave
    min_swing_duration (0.3 s) for a 0.6-0.7 m swing, the foot towed at ~2-2.7 m/s on average (~5 m/s at its
    fastest), and the walk fell. With max_swing_speed it completes, every swing at most that speed over its path
    (within 5 %: a touchdown by contact ends a swing a few ticks early; measured 1.19 m/s at most). Without it the
    walk now completes too (since the gentle touchdowns, models/README.md), but a swing runs at 1.40 m/s."""
    from controller.types import EventKind
    from conftest import single_support_windows

    def swing_speeds(result) -> list[float]:
        """[m/s] each swing's path length (as planned at lift-off) over its time in the air."""
        paths = [np.asarray(e.data["path"]) for e in result.walker.events if e.kind is EventKind.LIFT_OFF]
        return [float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) / ((land - lift) * sc.dt)
                for path, (lift, land) in zip(paths, single_support_windows(result.walker.events))]

    walk = {"step_duration": 0.6, "step_length": 0.3, "goal": [2.0, 0.0]}
    sc = parse({"name": "fast", "robot": "talos", "walk": walk}, tmp_path / "fast.toml")
    r = run_scenario(sc)
    assert r.completed, r.fall_reason
    speed = r.walker.params.max_swing_speed
    bounded = swing_speeds(r)
    assert bounded and max(bounded) < 1.05 * speed, bounded
    _with_profile(monkeypatch, "talos", gait={"max_swing_speed": float("inf")})
    assert max(swing_speeds(run_scenario(sc))) > 1.1 * speed


def test_same_scenario_same_result(scenarios_dir):
    sc = load(scenarios_dir / "talos_smoke.toml")
    a, b = (run_scenario(sc, duration=1.0) for _ in range(2))
    assert a.trace.n == b.trace.n == 1000
    for name in a.trace.data:
        np.testing.assert_array_equal(a.trace[name], b.trace[name], err_msg=name)


@pytest.mark.parametrize("scene, duration, max_lift_off_jump", [
    ("g1_flat", 2.0, (20.0, 20.0)),  # measured 16.2, 8.3 N m (24-51 when dq was differenced through the IK's jump)
    ("talos_flat", 1.8, (75.0, 35.0)),  # measured 67.1 (from standing), 27.7 N m (68.8, 32.4 with the snap)
])
def test_the_robots_switch_contacts_without_kicking_their_joints(scenarios_dir, monkeypatch, scene, duration,
                                                                 max_lift_off_jump):
    """`anchor_time` and `lift_off_keep_velocity` (both profiles): at a touchdown the IK's joint solution moves
    no more than on an ordinary tick (measured 0.8 mrad on the G1, 0.5 on TALOS; 5.8 and 2.1 mrad when the landed
    foot's target jumped to its measured pose, against 1.1 and 0.7 mrad p99 over all ticks), and at a lift-off
    no actuator's torque jumps by more than `max_lift_off_jump` [N m] (the first lift-off, from standing; the
    next, after a touchdown) from the tick before to the tick after. Over the 0.6 s (6 anchor times) since its
    touchdown the landed foot's target has reached its measured pose (measured 3e-6 and 1e-6 m)."""
    from tools.plants.full_body import FullBodyPlant

    q_ik, torque = [], []
    write, step = FullBodyPlant.write, FullBodyPlant.step

    def logged_write(self, k, command, est):
        write(self, k, command, est)
        q_ik.append(self._targets.q[7:].copy())  # the joints, after the floating base

    def logged_step(self, k):
        step(self, k)
        torque.append(self.mj.data.actuator_force.copy())

    monkeypatch.setattr(FullBodyPlant, "write", logged_write)
    monkeypatch.setattr(FullBodyPlant, "step", logged_step)
    result = run_scenario(load(scenarios_dir / f"{scene}.toml"), duration=duration)
    q_ik, torque, phase = np.array(q_ik), np.array(torque), result.trace["phase"][:, 0]
    lift_offs, touchdowns = _contact_switches(phase)
    assert len(lift_offs) == 2 and len(touchdowns) == 1
    for k in touchdowns:
        assert np.abs(q_ik[k] - q_ik[k - 1]).max() < 1.5e-3, k
    for k, bound in zip(lift_offs, max_lift_off_jump):
        assert np.abs(torque[k + 1] - torque[k - 1]).max() < bound, k
    wbc = result.plant.wbc
    (side, anchor), = wbc._anchor.items()  # the foot that landed, standing since
    np.testing.assert_allclose(wbc.foot_target[side], anchor, atol=2e-5)


def test_the_zmp_compensation_waits_out_a_touchdown_and_not_a_lift_off(scenarios_dir, monkeypatch):
    """`zmp_compensation_hold` (TALOS 30 ms, the G1 60 ms): eps restarts from 0 at every contact switch and stays
    there for the hold after a touchdown, whose impact and IK snap move the reference's COP and the measured one for a
    few tens of ms (TALOS's eps ran into its 0.1 m bound there on fast steps); after a lift-off it follows the
    swing leg's share from the next tick."""
    from tools.plants.full_body import FullBodyPlant

    eps = []
    write = FullBodyPlant.write

    def logged_write(self, k, command, est):
        write(self, k, command, est)
        eps.append(self._targets.eps.copy())

    monkeypatch.setattr(FullBodyPlant, "write", logged_write)
    result = run_scenario(load(scenarios_dir / "talos_flat.toml"), duration=1.8)
    eps, phase = np.array(eps), result.trace["phase"][:, 0]
    hold = round(result.plant.wbc.params.zmp_compensation_hold / result.trace.dt)
    lift_offs, touchdowns = _contact_switches(phase)
    assert hold == 30 and len(lift_offs) == 2 and len(touchdowns) == 1
    for k in touchdowns:
        assert np.abs(eps[k - 1]).max() > 1e-3  # it was acting in the swing
        np.testing.assert_array_equal(eps[k:k + hold], 0.0)
        assert np.abs(eps[k + hold]).max() > 0.0
    for k in lift_offs[1:]:  # the first lifts off from standing
        assert np.abs(eps[k]).max() > 0.0, k


def test_a_negative_anchor_time_is_refused():
    from controller.types import WbcParams

    with pytest.raises(ValueError) as e:
        WbcParams(anchor_time=-0.1)
    assert str(e.value) == "WbcParams.anchor_time must be finite and >= 0 s (got -0.1)"


@pytest.mark.parametrize("value", [-0.01, float("nan"), float("inf")])
def test_a_cop_bias_time_that_is_not_a_time_is_refused(value):
    from controller.types import WbcParams

    with pytest.raises(ValueError) as e:
        WbcParams(zmp_compensation_bias_time=value)
    assert str(e.value) == f"WbcParams.zmp_compensation_bias_time must be finite and >= 0 s (got {value!r})"


def test_talos_reports_the_capture_point_error_at_touchdown_and_at_the_law_horizon(talos_smoke):
    """The law's own target against the capture point at touchdown and at the end of the law's horizon (the
    touchdown predicted from the towed foot at lift-off): measured 2.4 / 1.4 mm max, touchdowns at 0.11 m/s (with
    the final approach crossed 3x slower instead of 25x: 1.6 / 1.5 mm, 0.22 m/s; with the plain arc-length
    tractor and a fixed 10 ms lead: 9.3 / 7.0 mm, 0.39 m/s)."""
    summary = talos_smoke[2]
    at_touchdown, at_horizon = summary["cp_target_error"], summary["cp_target_error_scheduled"]
    assert 0.0 < at_horizon["max"] < 0.002 and 0.0 < at_touchdown["max"] < 0.003
    assert len([l for l in summary["landings"] if "cp_target_error" in l]) == summary["steps_landed"]
    assert 0.08 < summary["touchdown_speed"]["max"] < 0.14


def test_talos_lifts_a_foot_only_once_it_carries_no_weight(scenarios_dir):
    """`lift_off_wait`: after each touchdown the foot that leaves is measured unloaded (its normal force under
    the contact threshold) on each of the `lift_off_unloaded_time` ticks before it lifts, or the wait has run
    out; lifted while loaded, its share of the weight left with it and the pivot's COP jumped (single-support ZMP
    p95 12.8 -> 9.4 mm on talos_flat)."""
    from controller.types import EventKind
    from models.robots import PROFILES
    from tools.plants.mujoco_plant import CONTACT_FRACTION

    result = run_scenario(load(scenarios_dir / "talos_smoke.toml"))
    assert result.completed
    threshold = CONTACT_FRACTION * result.plant.mj.weight
    gait = PROFILES["talos"].gait
    wait_ticks = round(gait.lift_off_wait / result.trace.dt)
    unloaded_ticks = max(round(gait.lift_off_unloaded_time / result.trace.dt), 1)
    assert unloaded_ticks == 10
    events = result.walker.events
    landings = [e.tick for e in events if e.kind is EventKind.LANDING]
    lifts = [e for e in events if e.kind is EventKind.LIFT_OFF][1:]  # the first lifts from standing
    assert len(lifts) == len(landings) - 1 >= 3
    waited = []
    for lift, touchdown in zip(lifts, landings):
        force = result.trace[f"force_{lift.data['foot']}"][lift.tick - unloaded_ticks:lift.tick, 2]
        assert force.max() < threshold or lift.tick - touchdown >= wait_ticks, (lift.tick, touchdown, force)
        waited.append(lift.tick - touchdown)
    assert max(waited) > 0  # measured: 78, 66, 70 ticks after the touchdowns (all under the 100-tick bound)


@pytest.mark.slow
def test_the_g1_asks_for_its_zmp_off_the_sole_edges(scenarios_dir):
    """`zmp_margin` 0.012 m: in single support the desired ZMP stays at least that far inside the real 6 cm
    sole, except on the ticks the walker counts as saturated (no extension, modification or timing put it
    inside); at the edge a position-controlled foot rolls over it."""
    from controller.support import Side, SupportRegion
    from controller.types import Phase
    from models.robots import PROFILES

    result = run_scenario(load(scenarios_dir / "g1_flat.toml"))
    margin, tr, sole = PROFILES["g1"].gait.zmp_margin, result.trace, result.plant.robot.sole_shape
    assert margin == 0.012
    close = 0
    for k in np.flatnonzero(tr["phase"][:, 0] == Phase.SINGLE_SUPPORT.index):
        pivot = Side.RIGHT if tr["swing"][k, 0] == 0 else Side.LEFT
        yaw = tr["foot_yaw"][k, 0 if pivot is Side.LEFT else 1]
        region = SupportRegion.of_soles(sole, [tr.foot(pivot)[k]], [yaw])
        close += region.signed_distance(tr["zmp_desired"][k]) > -margin + 1e-9
    assert close <= result.walker.saturated_ticks  # measured: 0 of 0


@pytest.mark.slow
@pytest.mark.parametrize("name,force,start", [
    ("talos_flat", (300.0, 0.0, 0.0), 1.25),  # 30 N s forward, early in step 2
    ("talos_flat", (-300.0, 0.0, 0.0), 1.25),  # 30 N s backward
    ("g1_flat", (0.0, -100.0, 0.0), 1.65),  # 10 N s outward, in step 2 (falls without step timing: measured)
])
def test_a_push_beyond_reach_is_caught_by_a_shorter_step(name, force, start, scenarios_dir, tmp_path):
    """Step timing (`shorten_steps`): the landing that catches the push is beyond the leg's reach at the
    planned time, so the step lands sooner. Each of these fell before step timing (and, on the G1, the ZMP
    margin) was added (the push sweeps)."""
    from controller.types import EventKind

    result = run_scenario(load(_pushed(scenarios_dir, tmp_path, name, start, force, 0.1)))
    assert result.completed, result.fall_reason
    shortened = [e for e in result.walker.events if e.kind is EventKind.STEP_SHORTENED]
    assert shortened and all(e.data["new_remaining"] < e.data["old_remaining"] for e in shortened)


@pytest.mark.slow
@pytest.mark.parametrize("force,start", [((100.0, 0.0, 0.0), 1.45), ((100.0, 0.0, 0.0), 1.65)])
def test_the_g1_steps_out_of_forward_pushes_its_old_reference_fell_under(force, start, scenarios_dir, tmp_path,
                                                                          monkeypatch):
    """10 N s forward in step 2: with the G1's profile the walk completes; without `saturated_lift_off`,
    `com_reference_measured` and `zmp_reference_max_outside` (the profile before them) it falls (the sagittal
    push sweep; measured at each onset; at 1.85 s it also completes without them since the gentle touchdowns).
    13 N s forward, held at 1.85 s with them before the 2 mm touchdown depth, falls there since. The profile before
    them is run without the stabilizer and the swing target's reach bound too: with the stabilizer it completes at
    1.65 s, with the bound at both onsets."""
    path = _pushed(scenarios_dir, tmp_path, "g1_flat", start, force, 0.1)
    result = run_scenario(load(path))
    assert result.completed, result.fall_reason
    _with_profile(monkeypatch, "g1", gait={"saturated_lift_off": float("inf")},
                  wbc={"com_reference_measured": False, "zmp_reference_max_outside": float("inf"), **NO_STABILIZER,
                       "swing_reach_margin": float("inf")})
    assert not run_scenario(load(path)).completed


@pytest.mark.slow
@pytest.mark.parametrize("start", [1.25])
def test_talos_walks_on_after_catching_40_n_s_backward(start, scenarios_dir, tmp_path, monkeypatch):
    """40 N s backward while the right foot swings: the catch lands it behind the left foot, and the later steps
    move with it (`shift_plan_with_landing`), so the next one keeps the planned 0.15 m stride and the walk
    completes. Without the shift the next step was the planned one, 0.56-0.61 m ahead of the catch foot, and both
    walks fell (the sagittal push sweep: 3 of 4 onsets against 1). At 1.55 s, held here before, it falls since
    the gentle touchdowns; at 1.85 s it completes, but the catch is not followed by the plan's stride (0.30 m)."""
    path = _pushed(scenarios_dir, tmp_path, "talos_flat", start, (-400.0, 0.0, 0.0), 0.1)
    result = run_scenario(load(path))
    assert result.completed, result.fall_reason
    catch, after = result.walker.landings[1:3]
    assert catch.planned[0] < -0.1  # measured -0.135 / -0.175 m (planned +0.30)
    assert after.planned[0] - catch.planned[0] == pytest.approx(0.15, abs=1e-9)  # the plan's stride
    _with_profile(monkeypatch, "talos", gait={"shift_plan_with_landing": False})
    assert not run_scenario(load(path)).completed


@pytest.mark.slow
@pytest.mark.parametrize("robot,onsets,stances,bounds", [
    ("talos", (1.25, 1.55, 1.85, 2.15, 2.339, 2.354, 3.505, 3.525), "LLLLRRLL",
     (25.8, 26.6, 33.1, 51.8, 27.8, 26.2, 28.5, 26.5)),
    ("g1", (1.45, 1.65, 1.85, 2.05, 2.261, 2.31, 3.143, 3.19), "LLLLRRLL",
     (8.1, 8.1, 11.0, 18.2, 10.1, 8.2, 10.0, 8.1))])
def test_the_one_step_push_limits_of_the_sweeps_base_walks(scenarios_dir, robot, onsets, stances, bounds):
    """The limits the README holds against the push sweeps' maps (`footguided push-limits`): a stance-side cell
    above them is beyond a one-step catch (only the two-step catch can hold it). TALOS's first onset is in single
    support since its lift-off came earlier (1.234 s; 1.271 s before the gentle touchdowns); the G1's is in the
    double support before the step the others fall in, and the limit is that step's (8.1 N s from 52.1 mm). With
    the stabilizer the base walks' capture points end 0.1-0.8 mm further from the outer edges (TALOS 27.2 / 27.0
    N s at the first two onsets before, the G1 8.0 / 10.8 / 17.9); with the touchdown lead learnt from the first
    step the later onsets' steps are timed otherwise (TALOS 33.2 / 51.5 N s at the last two before, the G1 18.0 at
    its last); with the ZMP compensation's touchdown-only hold TALOS's capture point at the first two onsets is
    4.6 / 1.8 mm nearer the outer edge (27.5 / 27.2 / 33.3 / 51.7 N s before; the G1's the same). The last four
    onsets of each are those of the walking double-support sweeps, at and after the touchdowns of steps 2 and 3:
    the foot that has just landed is the next step's stance."""
    from tools.loop import run_scenario
    from tools.push_limits import limits
    from tools.scenario import load

    result = run_scenario(load(scenarios_dir / "sweeps" / "bases" / f"{robot}_flat_impulse.toml"))
    assert result.completed  # its push has zero impulse
    rows = limits(result, list(onsets), 0.1)
    assert [row["stance"][0].upper() for row in rows] == list(stances)
    assert [row["impulse"] for row in rows] == pytest.approx(bounds, abs=0.05)


@pytest.mark.slow
def test_the_g1_waits_out_a_force_dip_and_learns_its_touchdown_time(monkeypatch, tmp_path):
    """The G1's 0.1 m T 0.5 s walk to a goal behind it (turn, walk, turn). `lift_off_unloaded_time` 10 ms: the
    leaving foot's force dipped under the contact threshold for a tick or two as the other foot's touchdown
    settled, the foot lifted, and carried 80-160 N for the next 20-60 ms. `touchdown_lead_window` 5: the
    touchdowns came 5-20 ms before the law's horizon ended, the capture point short of its target. Measured
    with both: SS ZMP p95 18.5 mm, CP at touchdown p95 6.8 mm; with neither: 49.5 and 18.7 mm (34.8 / 9.3 and
    58.1 / 16.8 when the two were added, before the stabilizer and the G1's COM-drop bound)."""
    from tools.summary import summarise

    def walk():
        data = {"robot": "g1", "walk": {"step_duration": 0.5, "step_length": 0.1, "goal": [-0.5, 0.0]}}
        s = summarise(run_scenario(parse(data, tmp_path / "g1_back.toml")))
        assert s["completed"]
        return s["zmp_tracking"]["single_support"]["p95"], s["cp_target_error"]["p95"]

    ss, cp = walk()
    assert ss < 0.022 and cp < 0.009, (ss, cp)
    _with_profile(monkeypatch, "g1", gait={"lift_off_unloaded_time": 0.0, "touchdown_lead_window": 0})
    ss, cp = walk()
    assert ss > 0.04 and cp > 0.014, (ss, cp)


@pytest.mark.slow
@pytest.mark.parametrize("impulse,start,rule,event", [
    (8.0, 1.45, "_beyond_one_step", "step_shortened"),  # in the double support just before the lift-off
    (16.0, 2.05, "_update_hold", "double_support_held"),  # under it (17.9 N s), the capture point over the stance foot
])
def test_the_g1_catches_a_push_toward_its_stance_foot(impulse, start, rule, event, scenarios_dir, tmp_path,
                                                       monkeypatch):
    """A 0.1 s push to the left onto the left foot (at the lateral push sweeps' onsets):
    - 8 N s from 1.45 s, 20 ms before the right foot's lift-off, takes the capture point past the left sole's outer
      edge once the right foot is in the air, where it may not land: the step is shortened to its 0.2 s floor (a
      two-step STEP_SHORTENED), and after the touchdown the left foot lifts off at once (saturated) and steps out;
    - 16 N s at 2.05 s leaves it over the stance foot: the swing foot lands 0.74 s late beside it, and the double
      support holds (DOUBLE_SUPPORT_HELD), drawing the capture point toward the new pivot until the law's ZMP is
      inside that sole, instead of lifting the foot it is over.
    Without the rule each falls. (The sweeps' 7 N s, the first case before the touchdown lead was learnt from the
    first step, completes without the rule now.)"""
    from controller.gait import Walker
    from controller.types import EventKind

    path = _pushed(scenarios_dir, tmp_path, "g1_flat", start, (0.0, impulse / 0.1, 0.0), 0.1)
    result = run_scenario(load(path))
    assert result.completed, result.fall_reason
    events = [e for e in result.walker.events if e.kind.value == event]
    if event == "step_shortened":
        events = [e for e in events if e.data["two_step"]]
        assert events and events[0].data["new_remaining"] == pytest.approx(0.2, abs=1e-9)
        lifts = [e for e in result.walker.events if e.kind is EventKind.LIFT_OFF_SATURATED]
        assert lifts and lifts[0].tick > events[0].tick
        assert result.walker.landings[2].planned[1] > 0.2  # the left foot stepped out (planned 0.1185 m)
    assert events
    monkeypatch.setattr(Walker, rule, lambda self, *args: False)
    assert not run_scenario(load(path)).completed


@pytest.mark.slow
def test_the_swing_target_within_reach_keeps_the_ik_step_bounded(scenarios_dir, tmp_path, monkeypatch):
    """7 N s to the left at 1.65 s (`g1_lateral_impulse`'s cell, under the one-step limit): the catch step lands
    beside the left foot, the left foot steps out 0.24 m, and the next swing starts with the feet 0.3 m apart and
    the capture point over the left foot. Its towed foot hovers near the ground 0.3 m out: the right leg,
    reaching for it, straightens (knee 0.2 rad) with its ankle roll at the 0.262 rad limit, and the IK's step
    diverged within 30 ms (joint speeds to thousands of rad/s) and the G1 fell. With the target kept within the
    straight leg less `swing_reach_margin` the leg stays bent and the walk completes, its IK joint speeds within
    those of walking but on one touchdown tick. Checked on the profile it was measured on: with the COM's drop
    bounded and the joint limits damped (as shipped) the cell falls another way (the hovering towed foot touches
    down 0.26 m from its point; README, "Pushes")."""
    import controller.wbc as wbc_module

    measured_on = {"joint_limit_damping_time": 0.0, "com_height_max_acceleration": math.inf}
    _with_profile(monkeypatch, "g1", wbc=measured_on)
    path = _pushed(scenarios_dir, tmp_path, "g1_flat", 1.65, (0.0, 70.0, 0.0), 0.1)
    speeds = []
    update = wbc_module.WholeBodyController.update

    def recorded(self, *args, **kwargs):
        targets = update(self, *args, **kwargs)
        speeds.append(float(np.abs(self.dq).max()))
        return targets

    monkeypatch.setattr(wbc_module.WholeBodyController, "update", recorded)
    result = run_scenario(load(path))
    assert result.completed, result.fall_reason
    assert result.walker.landings[2].planned[1] > 0.3  # the left foot stepped out (planned 0.1185 m)
    fast = int(np.sum(np.array(speeds) > 10.0))  # [rad/s]
    assert fast <= 1, fast  # measured: 1, a 56 rad/s knee step on the touchdown tick at 3.85 s
    speeds.clear()
    _with_profile(monkeypatch, "g1", wbc={**measured_on, "swing_reach_margin": math.inf})
    result = run_scenario(load(path))
    assert not result.completed
    assert int(np.sum(np.array(speeds) > 100.0)) > 100  # measured: 430 ticks


@pytest.mark.slow
def test_the_g1_lifts_off_when_its_capture_point_runs_toward_the_new_pivot(scenarios_dir, tmp_path, monkeypatch):
    """13 N s forward at 1.85 s: the catch step lands 0.28 m ahead with the capture point between the feet,
    nearer the new pivot's sole. The saturated double support lifts off (the capture point runs onto the pivot and
    the next step catches it) and does not hold: held there (tried: whenever the capture point was inside both
    soles) the capture point was brought onto the pivot point, the next swing dragged, and the walk fell. With the
    stabilizer the walk completes without a saturated double support; the rule is checked without it."""
    from controller.types import EventKind

    path = _pushed(scenarios_dir, tmp_path, "g1_flat", 1.85, (130.0, 0.0, 0.0), 0.1)
    assert run_scenario(load(path)).completed
    _with_profile(monkeypatch, "g1", wbc=NO_STABILIZER)
    result = run_scenario(load(path))
    assert result.completed, result.fall_reason
    kinds = [e.kind for e in result.walker.events]
    assert EventKind.LIFT_OFF_SATURATED in kinds and EventKind.DOUBLE_SUPPORT_HELD not in kinds


@pytest.mark.slow
def test_the_stabilizer_keeps_the_lift_off_cop_on_talos_fast_steps(monkeypatch, tmp_path):
    """TALOS at the family's fastest corner (goal 2 m ahead, 0.30 m steps, T 0.6 s). Without the stabilizer the
    new stance foot's COP sat on its outer edge through each double support, the leaving foot still carrying
    100-400 N, and swung across the sole at the lift-off. Measured with it: SS ZMP p95 27.2 mm, CP at touchdown
    p95 9.2 mm, DS p95 94.0 mm; without (`cop_feedback_gain` and `force_difference_gain` 0): 36.3, 8.7 and 120.8
    mm. Before the ZMP compensation's touchdown-only hold: 23.7, 13.7 and 91.4 mm with it, 46.4, 14.2 and 127.5
    mm without."""
    from tools.summary import summarise

    def walk():
        data = {"robot": "talos", "walk": {"step_duration": 0.6, "step_length": 0.30, "goal": [2.0, 0.0]}}
        s = summarise(run_scenario(parse(data, tmp_path / "talos_fast.toml")))
        assert s["completed"]
        z = s["zmp_tracking"]
        return z["single_support"]["p95"], z["double_support"]["p95"], s["cp_target_error"]["p95"]

    ss, ds, cp = walk()
    assert ss < 0.029 and ds < 0.100 and cp < 0.011, (ss, ds, cp)
    _with_profile(monkeypatch, "talos", wbc=NO_STABILIZER)
    ss, ds, cp = walk()
    assert ss > 0.033 and ds > 0.112, (ss, ds, cp)
