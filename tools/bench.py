"""`footguided bench`: medians of the law, of one preview-control step, of a whole point-mass tick, and the
point-mass real-time factor. A benchmark, not a test: it asserts nothing."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from controller import foot_guided as fg
from controller.preview import PreviewControl

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _median_us(fn, repeat: int) -> float:
    samples = np.empty(repeat)
    clock = time.perf_counter_ns
    for i in range(repeat):
        t0 = clock()
        fn()
        samples[i] = clock() - t0
    return float(np.median(samples)) / 1e3


def main(repeat: int = 20000) -> int:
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

    from tools.run import run_point_mass
    from tools.scenario import load

    ticks, rtf = [], []
    for _ in range(5):
        r = run_point_mass(load(SCENARIOS / "paper_case_1.toml"))
        ticks.append(np.median(r.stage_ns["total"]) / 1e3)
        rtf.append(r.trace.n * r.scenario.dt / r.wall_time)
    rows.append(("point-mass tick, whole (paper case I)", float(np.median(ticks))))
    print(f"{'what':42s} {'median [us]':>12s}")
    for name, us in rows:
        print(f"{name:42s} {us:12.2f}")
    print(f"point-mass real-time factor (paper case I, median of 5 runs): {np.median(rtf):.1f}x")
    return 0
