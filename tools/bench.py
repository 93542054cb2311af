"""`footguided bench`: medians of the law, of one preview-control step, of a whole point-mass tick (per stage
too), the point-mass real-time factor, and per robot a full-body 10-step walk (recording on): per-stage medians
and p99 and the ratio of the tick to a bare mj_step of the same standing model, measured in the same run.
Real-time factors are given on the wall clock and on the process's CPU time (what one core spends: on a loaded
machine the wall clock also counts the time other processes had the core). A benchmark, not a test; the load
average is printed first, since every figure depends on it."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from controller import foot_guided as fg
from controller.preview import PreviewControl
from tools.execute import BadInput

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
MAX_REPEAT = 1_000_000  # --repeat: timings per figure (each kept, 8 bytes; the default 20000 takes seconds)


def _median_us(fn, repeat: int) -> float:
    samples = np.empty(repeat)
    clock = time.perf_counter_ns
    for i in range(repeat):
        t0 = clock()
        fn()
        samples[i] = clock() - t0
    return float(np.median(samples)) / 1e3


def main(repeat: int = 20000, robots=("talos", "g1")) -> int:
    if not 1 <= repeat <= MAX_REPEAT:
        raise BadInput(f"--repeat: must be an integer in [1, {MAX_REPEAT}] (got {repeat})")
    zeta = math.sqrt(9.8 / 0.3)
    p, v = np.array([0.01, -0.02]), np.array([0.1, 0.2])
    pivot, landing = np.array([0.0, -0.05]), np.array([0.12, 0.02])
    rows = [
        ("law eq. 9, x-y arrays", _median_us(lambda: fg.desired_zmp(p, v, zeta, 0.5, pivot, landing), repeat)),
        ("law eq. 9, one axis, floats", _median_us(lambda: fg.desired_zmp(0.01, 0.1, zeta, 0.5, 0.0, 0.12), repeat)),
        ("law ZOH form (the loop's), x-y", _median_us(
            lambda: fg.desired_zmp_zoh(p + v / zeta, zeta, 500, 1e-3, pivot, landing), repeat)),
    ]
    pc = PreviewControl(zeta, 1e-3)
    window = np.zeros((pc.horizon + 1, 2))
    rows.append(("preview control step (1.6 s preview)", _median_us(
        lambda: pc.step(p, v, np.zeros(2), window), repeat)))

    from tools.loop import run_scenario
    from tools.scenario import load

    ticks, rtf, cpu_rtf, stages = [], [], [], []
    for _ in range(5):
        c0 = time.process_time()
        r = run_scenario(load(SCENARIOS / "paper_case_1.toml"))
        cpu = time.process_time() - c0
        ticks.append(np.median(r.stage_ns["total"]) / 1e3)
        rtf.append(r.trace.n * r.scenario.dt / r.wall_time)
        cpu_rtf.append(r.trace.n * r.scenario.dt / cpu)
        stages.append({name: np.median(ns) / 1e3 for name, ns in r.stage_ns.items()})
    rows.append(("point-mass tick, whole (paper case I)", float(np.median(ticks))))
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print(f"{'what':42s} {'median [us]':>12s}")
    for name, us in rows:
        print(f"{name:42s} {us:12.2f}")
    print("point-mass tick per stage (median of 5 runs' medians) [us]: " +
          ", ".join(f"{name} {np.median([st[name] for st in stages]):.1f}" for name in stages[0]))
    print(f"point-mass real-time factor (paper case I, median of 5 runs): {np.median(rtf):.1f}x wall clock, "
          f"{np.median(cpu_rtf):.1f}x CPU time (targets: tick <= {POINT_MASS_TICK_TARGET_US:.0f} us, "
          f">= {POINT_MASS_RTF_TARGET:.0f}x)")
    for robot in robots:
        full_body(SCENARIOS / f"{robot}_flat.toml")
    return 0


POINT_MASS_TICK_TARGET_US = 20.0
POINT_MASS_RTF_TARGET = 50.0
FULL_BODY_RATIO_TARGET = 3.5  # tick / bare mj_step
FULL_BODY_RTF_TARGET = 8.0


def bare_step_us(model, data, repeat: int = 3000) -> float:
    """Median [us] of one bare mj_step of `model` from the state in `data` (copied; the actuators hold their
    targets): the physics floor a tick is measured against."""
    import mujoco

    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:], d.ctrl[:] = data.qpos, data.qvel, data.ctrl
    mujoco.mj_forward(model, d)
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    clock = time.perf_counter_ns
    samples = np.empty(repeat)
    for i in range(repeat):
        if i % 500 == 0:  # stay near the standing state
            d.qpos[:], d.qvel[:] = qpos, qvel
        t0 = clock()
        mujoco.mj_step(model, d)
        samples[i] = clock() - t0
    return float(np.median(samples)) / 1e3


def _copy_state(model, data):
    """A fresh MjData holding data's qpos, qvel and ctrl (the standing state, kept for the floor)."""
    import mujoco

    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:], d.ctrl[:] = data.qpos, data.qvel, data.ctrl
    return d


def full_body(path: Path) -> None:
    """A full-body walk with its recording written (to a temporary file): per-stage median and p99 of the tick,
    and the ratio of the tick to a bare mj_step of the same standing model, measured in the same process."""
    import tempfile

    import rerun as rr

    from tools.full_body_recording import RobotEntities
    from tools.loop import build, run
    from tools.recording import Recording
    from tools.scenario import load

    sc = load(path)
    setup = build(sc)
    standing = _copy_state(setup.plant.model, setup.plant.mj.data)
    floor_before = bare_step_us(setup.plant.model, standing)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recording([rr.FileSink(str(Path(tmp) / "bench.rrd"))], "bench", sc.terrain, setup.walker.params.sole,
                        RobotEntities(setup.plant.model, setup.plant.bodies))
        c0 = time.process_time()
        result = run(setup, observer=rec)
        rec.close(result)
        cpu = time.process_time() - c0
    setup.plant.close()
    # The load of a shared machine drifts over a run: the floor is sampled before and after the walk.
    floor_after = bare_step_us(setup.plant.model, standing)
    floor = 0.5 * (floor_before + floor_after)
    print(f"\n{sc.name}: {len(result.walker.landings)} steps, completed {result.completed}, "
          f"{result.trace.n} ticks, recording on")
    print(f"{'stage':14s} {'median [us]':>12s} {'p99 [us]':>10s}")
    for name, ns in result.stage_ns.items():
        print(f"{name:14s} {np.median(ns) / 1e3:12.2f} {np.percentile(ns, 99) / 1e3:10.2f}")
    tick = float(np.median(result.stage_ns["total"])) / 1e3
    simulated = result.trace.n * sc.dt
    print(f"bare mj_step of the standing model: {floor:.2f} us (before the walk {floor_before:.2f}, after "
          f"{floor_after:.2f}); tick / mj_step = {tick / floor:.2f} "
          f"(target <= {FULL_BODY_RATIO_TARGET}); real-time factor of the loop {simulated / result.wall_time:.1f}x "
          f"wall clock, {simulated / cpu:.1f}x CPU time, recording included (target >= {FULL_BODY_RTF_TARGET:.0f}x)")
