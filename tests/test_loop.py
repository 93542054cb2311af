"""The one tick loop: plants behind one interface, disturbances in whole ticks, sensors, interruption, live
streaming, the exported model's standing keyframe."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from controller.types import Estimate, Phase
from controller.support import Side
from tools.cli import main
from tools.loop import STAGES, build, run, run_scenario
from tools.plants.disturbances import Pushes, Sensors, ZmpDisturbances
from tools.scenario import Disturbance, load, parse

ROOT = Path(__file__).resolve().parent.parent


def _estimate(x: float) -> Estimate:
    feet = {s: np.array([0.0, s.lateral_sign * 0.1, 0.0]) for s in Side}
    return Estimate(np.array([x, 0.0, 0.8]), np.zeros(3), feet, {s: np.zeros(3) for s in Side},
                    {s: True for s in Side}, p_world_cop=np.array([x, 0.0, 0.0]))


def test_latency_hands_the_walker_the_estimate_of_n_ticks_ago():
    sensors = Sensors([Disturbance("latency", latency_ticks=3)], seed=0, dt=0.001)
    seen = [sensors.measure(k, _estimate(float(k))).p_world_com[0] for k in range(8)]
    assert seen == [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]


def test_sensor_noise_is_bounded_seeded_and_only_inside_its_window():
    noise = Disturbance("sensor_noise", start=0.002, duration=0.003, com=0.002, com_velocity=0.01, cop=0.005)
    runs = []
    for _ in range(2):
        sensors = Sensors([noise], seed=7, dt=0.001)
        runs.append([sensors.measure(k, _estimate(0.0)) for k in range(8)])
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a.p_world_com, b.p_world_com)
    for k, est in enumerate(runs[0]):
        inside = 2 <= k < 5
        assert (np.abs(est.p_world_com[:2]).max() > 0) == inside
        assert np.abs(est.p_world_com - [0.0, 0.0, 0.8]).max() <= 0.002 and np.abs(est.v_world_com).max() <= 0.01
        assert np.abs(est.p_world_cop[:2]).max() <= 0.005
    other = Sensors([noise], seed=8, dt=0.001)
    assert not np.array_equal([other.measure(k, _estimate(0.0)).p_world_com for k in range(8)][3],
                              runs[0][3].p_world_com)


def test_a_push_lasts_exactly_its_duration_in_ticks():
    push = Disturbance("push", start=1.1, duration=0.1, force=(0.0, 120.0, 0.0))
    pushes = Pushes([push], dt=0.001)
    active = [k for k in range(3000) if pushes.at(k)]
    assert active[0] == 1100 and len(active) == 100 and active[-1] == 1199
    impulse = Disturbance("push", start=1.1, duration=0.1, impulse=(0.0, 12.0, 0.0))
    assert sum(Pushes([impulse], 0.001).at(k).get(None, np.zeros(3))[1] * 0.001 for k in range(3000)) \
        == pytest.approx(12.0, abs=1e-9)


def test_zmp_offset_window_and_noise_stream():
    d = ZmpDisturbances([Disturbance("zmp_offset", start=0.0, duration=0.3, offset=(-0.01, 0.01))], 0, 0.001)
    assert np.array_equal(d.at(299), [-0.01, 0.01]) and np.array_equal(d.at(300), [0.0, 0.0])


def _talos(tmp_path, extra: str, name="t") -> Path:
    text = (ROOT / "scenarios" / "talos_smoke.toml").read_text() + textwrap.dedent(extra)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_full_body_push_on_a_named_body_in_whole_ticks_and_model_mismatch(tmp_path):
    path = _talos(tmp_path, """
        [model]
        mass_scale = 1.05
        trunk_com_offset = [0.01, 0.0, 0.0]
        friction = 0.6
        [[disturbances]]
        kind = "push"
        start = 1.5
        duration = 0.1
        impulse = [0.0, 3.0, 0.0]
        body = "torso_2_link"
        """)
    setup = build(load(path), duration=1.8)
    plant = setup.plant
    robot_mass = sum(plant.model.body_mass[1:])  # world body 0 has none; the stairs are static
    assert robot_mass == pytest.approx(1.05 * plant.robot.total_mass, rel=1e-9)
    sole = plant.model.geom("left_sole").id
    assert plant.model.geom_friction[sole, 0] == 0.6
    result = run(setup)
    pushed = np.flatnonzero(np.abs(result.trace["push"][:, 1]) > 0)
    assert len(pushed) == 100 and pushed[0] == 1500
    assert result.trace["push"][pushed[0], 1] == pytest.approx(30.0)


def test_a_pushed_body_the_robot_lacks_is_bad_input(tmp_path, capsys):
    path = _talos(tmp_path, """
        [[disturbances]]
        kind = "push"
        start = 1.5
        duration = 0.1
        force = [0.0, 30.0, 0.0]
        body = "nose"
        """)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"footguided: error: {path}: disturbances[0].body: talos has no body named that (e.g. 'base_link', "
        f"'torso_2_link') (got 'nose')")


def test_the_point_mass_and_the_robot_run_through_the_same_loop_and_stages(scenarios_dir):
    pm = run_scenario(load(scenarios_dir / "paper_case_1.toml"), duration=0.5)
    fb = run_scenario(load(scenarios_dir / "talos_smoke.toml"), duration=0.5)
    assert set(STAGES) <= set(pm.stage_ns) and set(STAGES) <= set(fb.stage_ns)
    assert set(fb.stage_ns) - set(STAGES) == {"ik", "feedforward"}
    for r in (pm, fb):
        assert r.trace.n == 500 and r.stop_reason == "duration" and not r.completed
        assert r.trace["phase"][0, 0] == Phase.DOUBLE_SUPPORT.index


def test_preview_control_runs_on_the_full_body(tmp_path, scenarios_dir):
    """Refused by nothing but physics: it runs through the same loop (it may fall)."""
    out = tmp_path / "preview"
    code = main(["run", str(scenarios_dir / "talos_smoke.toml"), "--planner", "preview", "--out", str(out),
                 "--quiet", "--no-recording", "--duration", "1.0"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 1 and summary["planner"] == "preview" and summary["sim_time"] > 0.0


def test_sigint_stops_the_run_and_keeps_every_output(tmp_path, scenarios_dir):
    out = tmp_path / "interrupted"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "run", str(scenarios_dir / "stairs_3cm.toml"),
                             "--out", str(out), "--quiet"], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0
    # The recording file opens once the robot is built and settled, just before tick 0.
    while not (out / "recording.rrd").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(3.0)  # some ticks into the walk
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted" and summary["completed"] is False
    assert summary["sim_time"] > 0.0 and summary["events"][-1]["kind"] == "interrupted"
    assert (out / "loci.png").stat().st_size > 10_000
    rows = sum(c.num_rows for c in RrdReader(str(out / "recording.rrd")).store().stream()
               if c.entity_path == "/world/com" and not c.is_static)
    assert rows == round(summary["sim_time"] / summary["dt"])


def test_exported_model_stands_on_its_standing_keyframe(tmp_path, scenarios_dir):
    path = tmp_path / "talos.xml"
    assert main(["export-mjcf", str(scenarios_dir / "stairs_3cm.toml"), "--out", str(path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    key = model.key("standing").id
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    z0 = data.qpos[2]
    for _ in range(2000):  # 2 s holding the keyframe's actuator targets
        mujoco.mj_step(model, data)
    assert abs(data.qpos[2] - z0) < 0.005 and np.linalg.norm(data.qvel[:3]) < 0.01


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(shutil.which("rerun", path=str(Path(sys.executable).parent)) is None,
                    reason="the rerun viewer executable of rerun-sdk is not installed")
def test_connect_streams_the_run_live_to_a_rerun_server_and_still_writes_the_file(tmp_path, scenarios_dir):
    port = _free_port()
    received = tmp_path / "received.rrd"
    rerun = str(Path(sys.executable).parent / "rerun")
    server = subprocess.Popen([rerun, "--port", str(port), "--save", str(received)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)
        out = tmp_path / "live"
        code = main(["run", str(scenarios_dir / "paper_case_1.toml"), "--out", str(out), "--quiet",
                     "--connect", f"rerun+http://127.0.0.1:{port}/proxy"])
        assert code == 0
        time.sleep(2.0)
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=30)
    ticks = round(json.loads((out / "summary.json").read_text())["sim_time"] / 0.001)
    for path in (received, out / "recording.rrd"):
        reader = RrdReader(str(path))  # the server's file has no footer: read it eagerly
        store = reader.store() if path != received else reader.stream().collect()
        rows = sum(c.num_rows for c in store.stream() if c.entity_path == "/world/com" and not c.is_static)
        assert rows == ticks, path


def test_a_stance_the_robot_cannot_stand_in_is_bad_input(tmp_path, capsys):
    path = tmp_path / "wide.toml"
    path.write_text('robot = "talos"\n[initial]\nleft_foot = [0.0, 0.6, 0.0]\nright_foot = [0.0, -0.6, 0.0]\n'
                    '[walk]\nstep_duration = 1.2\ngoal = [0.3, 0.0]\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith(
        f"footguided: error: {path}: initial: talos cannot stand with its soles there (standing IK: ")
    assert err.strip().endswith("(got left_foot [0.0, 0.6, 0.0], right_foot [0.0, -0.6, 0.0])")


def test_the_com_filter_follows_a_noise_free_motion_and_attenuates_position_noise():
    """p_hat' = v + rate (p - p_hat): on an exact motion (v the derivative of p) it stays within a (dt / rate)
    of it; on white position noise its deviation is ~sqrt(rate dt / 2) of the noise (rate 50 /s: 0.16)."""
    from controller.estimator import ComFilter

    dt, rate = 0.001, 50.0
    t = np.arange(3000) * dt
    p = np.column_stack([0.3 * t + 0.05 * np.sin(3.0 * t), 0.04 * np.sin(2.0 * t), np.full_like(t, 0.8)])
    v = np.column_stack([0.3 + 0.15 * np.cos(3.0 * t), 0.08 * np.cos(2.0 * t), np.zeros_like(t)])
    f = ComFilter(rate, dt)
    err = [np.abs(f(_est(p[k], v[k])).p_world_com - p[k]).max() for k in range(len(t))]
    assert max(err) < 1e-5  # measured 4.3e-6 m: the Euler step of v, corrected at rate
    rng = np.random.default_rng(0)
    noise = rng.uniform(-0.002, 0.002, (len(t), 3))
    f = ComFilter(rate, dt)
    seen = np.array([f(_est(p[k] + noise[k], v[k])).p_world_com - p[k] for k in range(len(t))])[500:]
    assert np.std(seen[:, 0]) < 0.25 * np.std(noise[:, 0])  # measured 0.16


def _est(p, v) -> Estimate:
    est = _estimate(0.0)
    return Estimate(np.array(p, dtype=float), np.array(v, dtype=float), est.p_world_foot, est.v_world_foot,
                    est.foot_contact, p_world_cop=est.p_world_cop)


def test_pushes_on_the_same_body_by_two_names_add_up(tmp_path):
    path = _talos(tmp_path, """
        [[disturbances]]
        kind = "push"
        start = 1.5
        duration = 0.1
        force = [0.0, 20.0, 0.0]
        [[disturbances]]
        kind = "push"
        start = 1.5
        duration = 0.1
        force = [0.0, 10.0, 0.0]
        body = "base_link"
        """)
    result = run(build(load(path), duration=1.7))
    assert result.trace["push"][1550, 1] == pytest.approx(30.0)
    assert result.trace["push"][1499, 1] == 0.0 and result.trace["push"][1600, 1] == 0.0


def _point_mass_push(tmp_path: Path, start: float | None) -> Path:
    """paper_case_1_push with a 0.1 s push of 0.3 N s forward at `start` [s] (None: no push)."""
    text = (ROOT / "scenarios/sweeps/bases/paper_case_1_push.toml").read_text()
    text = text.replace("force = [0.0, 0.0, 0.0]", "force = [3.0, 0.0, 0.0]")
    if start is None:
        text = text[:text.index("[[disturbances]]")]
    else:
        text = text.replace("start = 1.0 ", f"start = {start} ")
    path = tmp_path / "push.toml"
    path.write_text(text)
    return path


def test_a_push_after_the_plan_is_given_the_settle_time_and_one_inside_it_changes_nothing(tmp_path):
    from tools.loop import SETTLE_DURATION

    quiet = run_scenario(load(_point_mass_push(tmp_path, None)))
    settle = round(SETTLE_DURATION / 0.001)
    done = len(quiet.trace["com"]) - settle - 1  # the tick the plan was done; the run's last is done + settle
    assert quiet.completed and 2500 < done < 4500
    early = run_scenario(load(_point_mass_push(tmp_path, 1.0)))
    assert early.completed and len(early.trace["com"]) - len(quiet.trace["com"]) < 500  # its own plan's end
    late_start = (done + 500) * 0.001  # [s] half a second after the plan is done
    late = run_scenario(load(_point_mass_push(tmp_path, late_start)))
    pushed = late.trace["com_vel"][done + 600, 0] - quiet.trace["com_vel"][done + 600, 0]
    assert late.completed and 0.02 < pushed < 0.05  # 0.3 N s on 6 kg, less what the settling ZMP took (0.033)
    assert len(late.trace["com"]) == done + 600 + settle + 1  # the tick after the push, then the settle time


def test_a_push_too_late_to_settle_within_the_longest_run_is_refused_naming_it(tmp_path, capsys):
    path = _point_mass_push(tmp_path, 3599.0)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"footguided: error: {path}: disturbances: the last ends at 3599.1 s, and with 2 s to settle the run would "
        "be 3601101 ticks of 0.001 s, more than 3600000 (got an end at 3599.1 s)\n")
