"""Step logic on the point mass: lift-off gating, landing at T, the duration extension in closed loop."""

import numpy as np

from controller.types import EventKind
import pytest

from tools.loop import run_scenario
from tools.scenario import parse


def _scenario(tmp_path, step_duration, steps, disturbances=()):
    data = {"robot": "point-mass", "walk": {"step_duration": step_duration, "steps": steps}}
    if disturbances:
        data["disturbances"] = list(disturbances)
    return parse(data, tmp_path / "case.toml")


def test_foot_lifts_only_once_the_desired_zmp_is_in_the_pivot_sole(tmp_path):
    sc = _scenario(tmp_path, 0.8, [{"foot": "left", "at": [0.12, 0.05, 0.0]}])
    r = run_scenario(sc)
    lift = next(e.tick for e in r.walker.events if e.kind is EventKind.LIFT_OFF)
    tr = r.trace
    assert lift > 0
    # before lift-off the left foot is down, and the ZMP is outside the right (pivot) sole
    assert np.all(tr["left_foot"][:lift, 2] == 0.0)
    assert np.all(tr["phase"][:lift, 0] == 0)
    assert tr["left_foot"][lift + 50, 2] > 0.0


def test_duration_extension_keeps_the_desired_zmp_inside(tmp_path):
    # A long, fast first step from a standing start: at T = 0.3 s the law needs the ZMP outside the soles.
    steps = [{"foot": "left", "at": [0.30, 0.10, 0.0]}, {"foot": "right", "at": [0.30, -0.05, 0.0]}]
    sc = _scenario(tmp_path, 0.3, steps)
    r = run_scenario(sc)
    assert any(e.kind is EventKind.EXTENSION for e in r.walker.events)
    assert r.walker.max_zmp_outside_support == 0.0
    assert r.walker.landings[0].step_duration > 0.3
    assert r.completed
    for landing in r.walker.landings:
        assert landing.cp_error < 1e-3


def test_without_extension_the_same_case_leaves_the_support(tmp_path, monkeypatch):
    from controller.planners import FootGuidedPlanner

    monkeypatch.setattr(FootGuidedPlanner, "extends", False)
    steps = [{"foot": "left", "at": [0.30, 0.10, 0.0]}, {"foot": "right", "at": [0.30, -0.05, 0.0]}]
    r = run_scenario(_scenario(tmp_path, 0.3, steps))
    assert r.walker.max_zmp_outside_support > 0.01


def test_push_changes_what_the_controller_does(tmp_path):
    steps = [{"foot": "left", "at": [0.12, 0.05, 0.0]}, {"foot": "right", "at": [0.24, -0.05, 0.0]}]
    push = {"kind": "push", "start": 0.5, "duration": 0.1, "force": [0.0, 6.0, 0.0]}
    calm = run_scenario(_scenario(tmp_path, 0.8, steps))
    pushed = run_scenario(_scenario(tmp_path, 0.8, steps, [push]))
    k = 700
    assert np.abs(pushed.trace["zmp_desired"][k] - calm.trace["zmp_desired"][k]).max() > 1e-3
    assert pushed.completed
    assert max(l.cp_error for l in pushed.walker.landings) < 1e-3


def _push_scenario(tmp_path, force_y):
    steps = [{"foot": "left", "at": [0.12, 0.05, 0.0]}, {"foot": "right", "at": [0.24, -0.05, 0.0]},
             {"foot": "left", "at": [0.36, 0.05, 0.0]}, {"foot": "right", "at": [0.36, -0.05, 0.0]}]
    push = {"kind": "push", "start": 1.1, "duration": 0.1, "force": [0.0, force_y, 0.0]}
    return _scenario(tmp_path, 0.8, steps, [push])


def test_landing_modification_recovers_a_push_no_extension_can(tmp_path, monkeypatch):
    # 2 N s sideways on 6 kg at mid single support, toward the swing foot's side.
    r = run_scenario(_push_scenario(tmp_path, -20.0))
    kinds = [e.kind for e in r.walker.events]
    assert EventKind.EXTENSION_FAILED in kinds and EventKind.LANDING_MODIFIED in kinds
    assert r.completed
    moved = r.walker.landings[1]
    assert moved.planned[1] < -0.1  # the right foot stepped out to catch the push
    assert max(l.cp_error for l in r.walker.landings) < 1e-3

    import dataclasses

    import tools.loop as loop_module

    original = loop_module.walk_params
    monkeypatch.setattr(loop_module, "walk_params",
                        lambda sc, profile, sole: dataclasses.replace(original(sc, profile, sole), modify_landing=False))
    r = run_scenario(_push_scenario(tmp_path, -20.0))
    assert not r.completed and r.fall_reason is not None
