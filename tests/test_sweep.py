"""`footguided sweep`: sweep files, expansion, both backends, resume, Ctrl-C, crashing runs, the report.

The runs are the point mass of the paper's Case I pushed sideways (about half a second each): a 10 N push of
0.1 s at t = 1.0 s knocks it over, the same push at 0.5 s or to the other side does not.
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tools.cli import main
from tools.sweep import (_plan, check_path, expand, load_sweep, run_id, run_seed, set_path, split_key)
from tools.sweep_report import largest_survived, wilson

from conftest import ROOT, SCENARIOS

BASE = SCENARIOS / "sweeps" / "bases" / "paper_case_1_push.toml"
SMALL = """\
seed = 3
[[axes]]
key = "disturbances.0.force.1"
values = [-10.0, 20.0]
[[axes]]
key = "disturbances.0.start"
values = [0.5, 1.0]
"""
HEADER = ["run", "disturbances.0.force.1", "disturbances.0.start", "seed", "exit", "completed", "fell",
          "fall_reason", "steps_landed", "steps_planned", "max_cp_error", "cp_target_p95", "cp_target_scheduled_p95",
          "ss_zmp_mean", "ss_zmp_p95", "ss_zmp_feasible_p95", "zmp_saturated_share", "edge_contacts", "wall_time",
          "error"]


def write_sweep(tmp_path, body: str, base=BASE, name="s.toml"):
    p = tmp_path / name
    p.write_text((f'base = "{base}"\n' if base is not None else "") + body)
    return p


def read_csv(path, timings=False) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not timings:
        for r in rows:
            del r["wall_time"]
    return rows


# ---- sweep files ---------------------------------------------------------------------------------------
AXIS = '[[axes]]\nkey = "walk.step_duration"\nvalues = [0.8]\n'
ERRORS = [
    ("unknown_top", 'colour = "red"\n' + SMALL, "colour: unknown key (got 'red')"),
    ("bad_name", "name = 3\n" + AXIS, "name: must be a non-empty string (got 3)"),
    ("seed", "seed = -1\n" + AXIS, "seed: must be an integer >= 0 (got -1)"),
    ("samples", "samples = 1.5\n" + AXIS, "samples: must be an integer >= 0 (got 1.5)"),
    ("no_axes", "seed = 0\n", "axes: must be a non-empty array of tables [[axes]] (got None)"),
    ("axis_unknown", AXIS + "step = 2\n", "axes[0].step: unknown key (got 2)"),
    ("axis_no_key", "[[axes]]\nvalues = [0.8]\n", "axes[0].key: is required (got None)"),
    ("key_syntax", AXIS.replace("walk.step_duration", "walk..step_duration"),
     'axes[0].key: must be a dotted path like "walk.step_duration" or "disturbances.0.force.1" '
     "(got 'walk..step_duration')"),
    ("missing_table", AXIS.replace("walk.step_duration", "wlak.step_duration"),
     f"axes[0].key: not in the scenario {BASE}: wlak is not in the base scenario (got 'wlak.step_duration')"),
    ("index_past_list", AXIS.replace("walk.step_duration", "disturbances.1.start"),
     f"axes[0].key: not in the scenario {BASE}: disturbances has 1 item, no index 1 (got 'disturbances.1.start')"),
    ("index_past_vector", AXIS.replace("walk.step_duration", "disturbances.0.force.3"),
     f"axes[0].key: not in the scenario {BASE}: disturbances.0.force has 3 items, no index 3 "
     "(got 'disturbances.0.force.3')"),
    ("through_number", AXIS.replace("walk.step_duration", "walk.step_duration.x"),
     f"axes[0].key: not in the scenario {BASE}: walk.step_duration is a number, not a table or a list "
     "(got 'walk.step_duration.x')"),
    ("name_on_list", AXIS.replace("walk.step_duration", "disturbances.first.start"),
     f"axes[0].key: not in the scenario {BASE}: disturbances is a list: index it with a number, not 'first' "
     "(got 'disturbances.first.start')"),
    ("index_on_table", AXIS.replace("walk.step_duration", "walk.0"),
     f"axes[0].key: not in the scenario {BASE}: walk is a table: name a key, not the index 0 (got 'walk.0')"),
    ("two_kinds", AXIS + "range = [0.5, 1.0]\n",
     "axes[0]: give exactly one of values, range, choices (got ['key', 'range', 'values'])"),
    ("range_on_grid", '[[axes]]\nkey = "walk.step_duration"\nrange = [0.5, 1.0]\n',
     "axes[0].range: is for random draws (samples > 0); the grid (samples = 0) takes values (got [0.5, 1.0])"),
    ("values_on_samples", "samples = 2\n" + AXIS,
     "axes[0].values: is for the grid (samples = 0); with samples > 0 give range or choices (got [0.8])"),
    ("empty_values", AXIS.replace("[0.8]", "[]"), "axes[0].values: must be a non-empty list (got [])"),
    ("bad_range", 'samples = 2\n[[axes]]\nkey = "walk.step_duration"\nrange = [1.0, 0.5]\n',
     "axes[0].range: must be [lo, hi], finite numbers with lo < hi (got [1.0, 0.5])"),
    ("empty_choices", 'samples = 2\n[[axes]]\nkey = "walk.step_duration"\nchoices = []\n',
     "axes[0].choices: must be a non-empty list (got [])"),
    ("repeated_key", AXIS + AXIS.replace("0.8", "0.9"), "axes[1].key: repeats axes[0].key (got 'walk.step_duration')"),
    ("repeated_value", AXIS.replace("[0.8]", "[0.8, 0.7, 0.8]"), "axes[0].values: repeats 0.8 (got [0.8, 0.7, 0.8])"),
    ("rejected_value", '[[axes]]\nkey = "disturbances.0.start"\nvalues = [0.5, -1.0]\n',
     f"axes[0].values: disturbances.0.start = -1.0 is rejected: {BASE}: disturbances[0].start: must be >= 0 "
     "(got -1.0)"),
    ("rejected_range_end", 'samples = 3\n[[axes]]\nkey = "walk.step_duration"\nrange = [-0.1, 1.0]\n',
     f"axes[0].range: walk.step_duration = -0.1 is rejected: {BASE}: walk.step_duration: must be > 0 (got -0.1)"),
    ("omitted_key_typo", AXIS.replace("walk.step_duration", "walk.step_duraton"),
     f"axes[0].values: walk.step_duraton = 0.8 is rejected: {BASE}: walk.step_duraton: unknown key (got 0.8)"),
    ("rejected_combination",
     '[[axes]]\nkey = "sole.length"\nvalues = [0.05, 0.09]\n[[axes]]\nkey = "sole.heel_to_point"\nvalues = [0.04, 0.08]\n',
     f"run r0001 (sole.length = 0.05, sole.heel_to_point = 0.08) is rejected: {BASE}: sole.heel_to_point: "
     "must be within the sole length 0.05 m (got 0.08)"),
    ("samples_huge", 'samples = 1000000000000\n[[axes]]\nkey = "walk.step_duration"\nrange = [0.7, 0.8]\n',
     "samples: must be <= 100000 (the most runs of one sweep) (got 1000000000000)"),
    ("grid_huge", "".join(f'[[axes]]\nkey = "{k}"\nvalues = [{", ".join(str(0.5 + i / 1000) for i in range(50))}]\n'
                          for k in ("walk.step_duration", "walk.tractor_mass", "walk.tractor_alpha", "dt",
                                    "disturbances.0.start", "disturbances.0.duration")),
     "axes: the grid has 15625000000 runs (the product of the axes' numbers of values), more than the 100000 of "
     "one sweep (got [50, 50, 50, 50, 50, 50])"),
    ("overlapping_keys", '[[axes]]\nkey = "disturbances.0.force.1"\nvalues = [1.0]\n'
     '[[axes]]\nkey = "disturbances.0.force"\nvalues = [[0.0, 2.0, 0.0]]\n',
     "axes[1].key: overlaps axes[0].key = 'disturbances.0.force.1': one is a part of the other "
     "(got 'disturbances.0.force')"),
    ("key_into_replacement", '[[axes]]\nkey = "disturbances"\nvalues = [[]]\n'
     '[[axes]]\nkey = "disturbances.0.start"\nvalues = [0.5]\n',
     "axes[1].key: overlaps axes[0].key = 'disturbances': one is a part of the other (got 'disturbances.0.start')"),
    ("long_value_cut", AXIS.replace("[0.8]", f'["{"x" * 5000}"]'),
     f"axes[0].values: walk.step_duration = '{'x' * 199}... is rejected: {BASE}: walk.step_duration: must be a "
     f"finite number (got '{'x' * 199}...)"),
]


@pytest.mark.parametrize("name,body,message", ERRORS, ids=[c[0] for c in ERRORS])
def test_sweep_file_errors(tmp_path, capsys, name, body, message):
    p = write_sweep(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == f"footguided: error: {p}: {message}\n"
    assert not out.exists()  # nothing ran, nothing was written


def test_base_errors(tmp_path, capsys):
    cases = [(write_sweep(tmp_path, AXIS, base=None, name="a.toml"), "base: is required (got None)"),
             (write_sweep(tmp_path, AXIS, base="nope.toml", name="b.toml"),
              f"base: {tmp_path / 'nope.toml'}: cannot read the file (No such file or directory) (got 'nope.toml')"),
             (write_sweep(tmp_path, AXIS, base=SCENARIOS / "sweeps" / "talos_lateral_push.toml", name="c.toml"),
              f"base: the base scenario is rejected: {SCENARIOS / 'sweeps' / 'talos_lateral_push.toml'}: robot: "
              f"is required (got None) (got '{SCENARIOS / 'sweeps' / 'talos_lateral_push.toml'}')")]
    bad_toml = tmp_path / "d.toml"
    bad_toml.write_text("axes = [\n")
    for p, message in cases:
        assert main(["sweep", str(p), "--out", str(tmp_path / "out")]) == 2
        assert capsys.readouterr().err == f"footguided: error: {p}: {message}\n"
    assert main(["sweep", str(bad_toml), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.startswith(f"footguided: error: {bad_toml}: not valid TOML (")


def test_sweep_or_base_not_utf8(tmp_path, capsys):
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"seed = 0\n\xff\n")
    base = write_sweep(tmp_path, AXIS, base="binary.toml", name="b.toml")
    assert main(["sweep", str(binary), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"footguided: error: {binary}: is not UTF-8 text (a TOML file must be) "
                                       "(got byte 0xff at offset 9)\n")
    assert main(["sweep", str(base), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"footguided: error: {base}: base: {binary}: is not UTF-8 text (a TOML file "
                                       "must be) (got byte 0xff at offset 9) (got 'binary.toml')\n")


def test_sweep_nested_too_deeply(tmp_path, capsys):
    p = write_sweep(tmp_path, "seed = " + "[" * 5000 + "]" * 5000 + "\n" + AXIS)
    assert main(["sweep", str(p), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"footguided: error: {p}: not valid TOML (arrays or tables nested too "
                                       "deeply)\n")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_sweep_or_base_fifo_is_not_read(tmp_path, capsys):
    # a FIFO blocks the reader until something writes to it
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    base = write_sweep(tmp_path, AXIS, base="fifo.toml", name="b.toml")
    assert main(["sweep", str(fifo), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == f"footguided: error: {fifo}: is not a regular file (got '{fifo}')\n"
    assert main(["sweep", str(base), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"footguided: error: {base}: base: {fifo}: is not a regular file "
                                       f"(got '{fifo}') (got 'fifo.toml')\n")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_sweep_or_base_device_is_not_read(tmp_path, capsys):
    # /dev/zero never ends: reading it would hang and fill the memory
    base = write_sweep(tmp_path, AXIS, base="/dev/zero")
    assert main(["sweep", "/dev/zero", "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == "footguided: error: /dev/zero: is not a regular file (got '/dev/zero')\n"
    assert main(["sweep", str(base), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"footguided: error: {base}: base: /dev/zero: is not a regular file "
                                       "(got '/dev/zero') (got '/dev/zero')\n")


def test_sweep_out_is_checked_before_anything_is_written(tmp_path, capsys):
    p = write_sweep(tmp_path, AXIS)
    file = tmp_path / "file"
    file.write_text("")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    for out, message in [(file, f"--out: is a file, not a folder (got '{file}')"),
                         (dangling, "--out: cannot create the folder: it exists and is not a folder (a dangling "
                                    f"link?) (got '{dangling}')")]:
        assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 2
        assert capsys.readouterr().err == f"footguided: error: {message}\n"
    assert file.read_text() == "" and not (tmp_path / "nowhere").exists()
    with pytest.raises(SystemExit) as e:
        main(["sweep", str(p), "--out", ""])  # Path("") would be the current folder
    assert e.value.code == 2
    assert capsys.readouterr().err == "footguided: error: argument --out: must not be empty (got '')\n"


def test_workers_bounded_before_anything_is_written(tmp_path, capsys):
    p = write_sweep(tmp_path, AXIS)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--workers", "2147483647"]) == 2
    assert capsys.readouterr().err == "footguided: error: --workers: must be <= 1024 (got 2147483647)\n"
    assert not (tmp_path / "o").exists()


RUN = "runs/r0000/run.json"
RESUME_ERRORS = [
    ("plan_not_a_table", "sweep.json", b"[]",
     "--resume: OUT holds a different sweep (its sweep.json does not match SWEEP) (got 'OUT')"),
    ("plan_not_utf8", "sweep.json", b"\xff\xfe",
     "--out: OUT/sweep.json is unreadable ('utf-8' codec can't decode byte 0xff in position 0: invalid start "
     "byte) (got 'OUT')"),
    ("run_without_axes", RUN, b'{"run": "r0000"}',
     f"--resume: OUT/{RUN}: axes: must be the values sweep.json plans for r0000, {{'walk.step_duration': 0.8}} "
     "(got None)"),
    ("run_not_a_table", RUN, b"[1, 2]", f"--resume: OUT/{RUN}: is not a run record {{run, seed, axes, row}} (got [1, 2])"),
    ("run_empty_axes", RUN, b'{"run": "r0000", "axes": {}, "row": {"exit": 0}}',
     f"--resume: OUT/{RUN}: axes: must be the values sweep.json plans for r0000, {{'walk.step_duration': 0.8}} "
     "(got {})"),
    ("run_bad_row", RUN, b'{"run": "r0000", "axes": {"walk.step_duration": 0.8}, "row": {"exit": "0"}}',
     f"--resume: OUT/{RUN}: row: must be a results row as the sweep writes it (exit 0, 1 or 2, error, each column "
     "of its type) (got {'exit': '0'})"),
]


@pytest.mark.parametrize("name,file,content,message", RESUME_ERRORS, ids=[c[0] for c in RESUME_ERRORS])
def test_resume_refuses_damaged_files(tmp_path, capsys, name, file, content, message):
    p = write_sweep(tmp_path, AXIS)
    sweep = load_sweep(p)
    out = tmp_path / "out"
    (out / "runs" / "r0000").mkdir(parents=True)  # as an interrupted sweep leaves it, but for the damage
    (out / "sweep.json").write_text(json.dumps(_plan(sweep, expand(sweep))))
    (out / file).write_bytes(content)
    assert main(["sweep", str(p), "--out", str(out), "--resume", "--quiet"]) == 2
    assert capsys.readouterr().err == "footguided: error: " + message.replace("OUT", str(out)).replace(
        "SWEEP", str(p)) + "\n"
    assert sorted(f.name for f in out.iterdir()) == ["runs", "sweep.json"]  # nothing run, nothing written


def test_unreachable_ray_address_is_refused_at_once(tmp_path, capsys):
    # nothing listens on port 1: ray.init would retry it for minutes
    p = write_sweep(tmp_path, AXIS)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--ray", "127.0.0.1:1"]) == 2
    assert capsys.readouterr().err == ("footguided: error: --ray: nothing accepts a connection at 127.0.0.1:1 "
                                       "(Connection refused) (got '127.0.0.1:1')\n")
    assert not (tmp_path / "o").exists()


def test_argument_errors(tmp_path, capsys, monkeypatch):
    p = write_sweep(tmp_path, SMALL)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert capsys.readouterr().err == "footguided: error: --workers: must be >= 1 (got 0)\n"
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` meets when the extra is not installed
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--ray", "local"]) == 2
    assert capsys.readouterr().err == ("footguided: error: --ray: ray is not installed; pip install -e '.[ray]' "
                                       "(got 'local')\n")
    assert not (tmp_path / "o").exists()


def test_shipped_sweeps_are_valid():
    counts = {p.stem: len(expand(load_sweep(p))) for p in sorted((SCENARIOS / "sweeps").glob("*.toml"))}
    impulses = {f"{robot}_{direction}_impulse{planner}": 32 for robot in ("talos", "g1")
                for direction in ("lateral", "sagittal") for planner in ("", "_dcm", "_preview")}
    assert counts == {"g1_lateral_push": 18, "point_mass_push_samples": 40, "talos_forward_push": 18,
                      "talos_lateral_push": 18, "talos_step_length": 16, "talos_step_timing": 20,
                      "talos_random_terrain": 100, "g1_random_terrain": 100, "talos_mismatch": 30,
                      "talos_flat_family": 80, "g1_flat_family": 64, "talos_random_family": 100,
                      "g1_random_family": 100, "talos_random_push": 96, "g1_random_push": 96,
                      "talos_random_push_dcm": 96, "g1_random_push_dcm": 96, "talos_double_support_impulse": 24,
                      "g1_double_support_impulse": 24, "talos_double_support_impulse_baselines": 48,
                      "g1_double_support_impulse_baselines": 48, "g1_mismatch": 30, "g1_lateral_impulse_large": 72,
                      "g1_sagittal_impulse_large": 48, "talos_lateral_impulse_large": 48,
                      "talos_sagittal_impulse_large": 48, "talos_impulse_ratio": 56,
                      "g1_impulse_ratio": 56, "talos_impulse_preview_large": 32, "talos_random_terrain_limits": 100,
                      "g1_random_terrain_limits": 100, "talos_random_climbs": 100, "g1_random_climbs": 100,
                      "talos_stair_limits": 12, "g1_stair_limits": 18, "talos_random_family_oos": 50,
                      "g1_random_family_oos": 50, "talos_random_push_oos": 48, "g1_random_push_oos": 48,
                      "talos_random_terrain_oos": 30, "g1_random_terrain_oos": 30,
                      "talos_walking_double_support_impulse": 64, "g1_walking_double_support_impulse": 64,
                      **impulses}


# ---- paths and expansion -------------------------------------------------------------------------------
def test_dotted_paths():
    assert split_key("disturbances.0.force.1") == ("disturbances", 0, "force", 1)
    assert split_key("walk.step_duration") == ("walk", "step_duration")
    for bad in ("", "walk.", ".walk", "walk..x", "walk.-1", "walk.step duration"):
        with pytest.raises(ValueError):
            split_key(bad)
    data = {"walk": {"steps": [{"at": [0.1, 0.2, 0.0]}]}, "dt": 0.001}
    assert check_path(data, ("walk", "steps", 0, "at", 2)) is None
    assert check_path(data, ("walk", "goal")) is None  # a key the base omits: the scenario loader decides
    assert check_path(data, ("walk", "steps", 1, "at")) == "walk.steps has 1 item, no index 1"
    assert check_path(data, ("dt", "x")) == "dt is a number, not a table or a list"
    assert check_path(data, ("walk", "plan", "x")) == "walk.plan is not in the base scenario"
    set_path(data, ("walk", "steps", 0, "at", 1), -0.3)
    assert data["walk"]["steps"][0]["at"] == [0.1, -0.3, 0.0]


def test_grid_expansion(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, SMALL))
    runs = expand(sweep)
    assert [r.id for r in runs] == ["r0000", "r0001", "r0002", "r0003"]
    assert [r.values for r in runs] == [(-10.0, 0.5), (-10.0, 1.0), (20.0, 0.5), (20.0, 1.0)]  # last axis fastest
    for r in runs:
        push = r.data["disturbances"][0]
        assert push["force"] == [0.0, r.values[0], 0.0] and push["start"] == r.values[1]
        assert r.seed == int(np.random.SeedSequence(3, spawn_key=(1, r.index)).generate_state(1, np.uint32)[0])
    assert sweep.base["disturbances"][0]["force"] == [0.0, 0.0, 0.0]  # the base is left as it was
    assert len({r.seed for r in runs}) == 4 and runs[0].seed == run_seed(3, 0) != run_seed(4, 0)
    assert sweep.name == "s"
    assert run_id(7, 10) == "r0007" and run_id(10000, 10001) == "r10000"


def test_omitted_key_is_set(tmp_path):
    runs = expand(load_sweep(write_sweep(tmp_path, '[[axes]]\nkey = "duration"\nvalues = [3.0, 4.0]\n')))
    assert [r.data["duration"] for r in runs] == [3.0, 4.0]


def test_samples_expansion(tmp_path):
    body = ('samples = 200\nseed = {seed}\n[[axes]]\nkey = "disturbances.0.force.1"\nrange = [-20.0, 20.0]\n'
            '[[axes]]\nkey = "walk.step_duration"\nchoices = [0.7, 0.8, 0.9]\n')
    a = expand(load_sweep(write_sweep(tmp_path, body.format(seed=5), name="a.toml")))
    b = expand(load_sweep(write_sweep(tmp_path, body.format(seed=5), name="b.toml")))
    c = expand(load_sweep(write_sweep(tmp_path, body.format(seed=6), name="c.toml")))
    assert len(a) == 200 and a[-1].id == "r0199"
    assert [r.values for r in a] == [r.values for r in b] and [r.seed for r in a] == [r.seed for r in b]
    assert [r.values for r in a] != [r.values for r in c]
    forces = np.array([r.values[0] for r in a])
    assert forces.min() >= -20.0 and forces.max() < 20.0 and forces.min() < -18 and forces.max() > 18
    assert {r.values[1] for r in a} == {0.7, 0.8, 0.9}
    assert all(r.data["walk"]["step_duration"] == r.values[1] for r in a)


def test_wilson_and_largest_survived(tmp_path):
    assert np.allclose(wilson(0, 10), (0.0, 0.27753), atol=1e-5)
    assert np.allclose(wilson(5, 10), (0.23659, 0.76341), atol=1e-5)
    assert np.allclose(wilson(10, 10), (0.72247, 1.0), atol=1e-5)
    assert all(wilson(k, n)[0] <= k / n <= wilson(k, n)[1] for n in range(1, 200) for k in range(n + 1))
    axis = load_sweep(write_sweep(tmp_path, SMALL.replace("[-10.0, 20.0]", "[-20.0, -10.0, 10.0, 20.0, 30.0]"))).axes[0]
    ok = {-20.0: [0], -10.0: [0, 0], 10.0: [0, 0], 20.0: [0, 1], 30.0: [0, 0]}  # 20 fails once, 30 never
    rows = [{"axes": [v], "row": {"exit": e}} for v, exits in ok.items() for e in exits]
    assert largest_survived(axis, 0, rows) == {
        "positive": {"largest_survived": 30.0, "smallest_failed": 20.0},
        "negative": {"largest_survived": -20.0, "smallest_failed": None}}


# ---- running ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small sweep run once on one local worker: (sweep file, output folder, exit code)."""
    tmp = tmp_path_factory.mktemp("sweep_ref")
    p = write_sweep(tmp, SMALL)
    out = tmp / "w1"
    code = main(["sweep", str(p), "--out", str(out), "--workers", "1", "--quiet"])
    return p, out, code


def test_outputs(reference):
    p, out, code = reference
    assert code == 0
    with open(out / "results.csv", newline="") as f:
        assert next(csv.reader(f)) == HEADER
    rows = read_csv(out / "results.csv")
    assert [(r["run"], r["exit"], r["completed"], r["fell"]) for r in rows] == [
        ("r0000", "0", "True", "False"), ("r0001", "0", "True", "False"),
        ("r0002", "0", "True", "False"), ("r0003", "1", "False", "True")]
    assert rows[3]["fall_reason"].startswith("COM") and rows[3]["steps_landed"] == "1"
    assert all(r["steps_planned"] == "4" and r["error"] == "" and r["ss_zmp_mean"] == "" for r in rows)
    rec = json.loads((out / "runs" / "r0003" / "run.json").read_text())
    assert rec["axes"] == {"disturbances.0.force.1": 20.0, "disturbances.0.start": 1.0}
    assert rec["scenario"]["disturbances"][0]["force"] == [0.0, 20.0, 0.0]
    summary = json.loads((out / "runs" / "r0003" / "summary.json").read_text())
    assert summary["fell"] and summary["seed"] == rec["seed"] == int(rows[3]["seed"])
    assert sorted(x.name for x in (out / "runs" / "r0000").iterdir()) == ["run.json", "summary.json"]
    report = (out / "report.md").read_text()
    assert f"Made by `footguided sweep {p} --out {out} --workers 1 --quiet`" in report
    assert "| 20 | 2 | 1 | 0.50 | 0.09 - 0.91 | - | 0.0 |" in report
    # the tracking figures over the 3 completed runs; the point mass has no measured COP, so no ZMP row
    assert "| capture point at touchdown, distance from the law's target, p95 [mm] | 3 | 0.0 | 0.0 |" in report
    assert "| share of ticks the desired ZMP saturates [%] | 3 | 0.0 | 0.0 |" in report
    assert "measured COP|, p95" not in report
    assert all(float(r["cp_target_p95"]) < 1e-9 and r["ss_zmp_feasible_p95"] == "" for r in rows)
    assert "| 0.5 | 2 | 2 | 1.00 | 0.34 - 1.00 | - | 0.0 |" in report
    assert ("- positive values: largest |value| at which every run completed: none; smallest |value| with a "
            "failure: 20") in report
    assert (out / "success_rate.png").stat().st_size > 1000 and (out / "survival_map.png").stat().st_size > 1000


def test_two_workers_same_results(reference, tmp_path):
    p, out, _ = reference
    assert main(["sweep", str(p), "--out", str(tmp_path / "w2"), "--workers", "2", "--quiet"]) == 0
    assert read_csv(tmp_path / "w2" / "results.csv") == read_csv(out / "results.csv")


def test_ray_local_same_results(reference, tmp_path):
    pytest.importorskip("ray", reason="ray is an optional extra (pip install -e '.[ray]'); CI installs it")
    p, out, _ = reference
    assert main(["sweep", str(p), "--out", str(tmp_path / "ray"), "--ray", "local", "--workers", "2",
                 "--quiet"]) == 0
    assert read_csv(tmp_path / "ray" / "results.csv") == read_csv(out / "results.csv")
    assert "on Ray local, 2 CPUs" in (tmp_path / "ray" / "report.md").read_text()


def test_out_folder_checks(reference, tmp_path, capsys):
    p, out, _ = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert main(["sweep", str(p), "--out", str(copy)]) == 2
    assert capsys.readouterr().err == (f"footguided: error: --out: {copy} already holds a sweep (sweep.json); pass "
                                       f"--resume to finish it or choose another folder (got '{copy}')\n")
    other = write_sweep(tmp_path, SMALL.replace("seed = 3", "seed = 4"))
    assert main(["sweep", str(other), "--out", str(copy), "--resume"]) == 2
    assert capsys.readouterr().err == (f"footguided: error: --resume: {copy} holds a different sweep (its "
                                       f"sweep.json does not match {other}) (got '{copy}')\n")
    before = (copy / "results.csv").read_text()
    assert main(["sweep", str(p), "--out", str(copy), "--resume", "--quiet"]) == 0  # nothing left to run
    assert (copy / "results.csv").read_text() == before


def test_interrupt_keeps_rows_and_resume_finishes(reference, tmp_path):
    p, out, _ = reference
    dest = tmp_path / "int"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "sweep", str(p), "--out", str(dest),
                             "--workers", "1", "--quiet"], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(dest.glob("runs/*/run.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = read_csv(dest / "results.csv", timings=True)
    assert 1 <= len(kept) < 4 and len(kept) == len(list(dest.glob("runs/*/run.json")))
    assert err.strip().startswith(f"footguided sweep: interrupted: {len(kept)} of 4 runs done")
    assert not (dest / "report.md").exists()
    assert main(["sweep", str(p), "--out", str(dest), "--resume", "--workers", "1", "--quiet"]) == 0
    assert read_csv(dest / "results.csv") == read_csv(out / "results.csv")
    after = {r["run"]: r["wall_time"] for r in read_csv(dest / "results.csv", timings=True)}
    assert all(after[r["run"]] == r["wall_time"] for r in kept)  # the kept rows were not run again


def test_crashing_run_is_a_row(tmp_path, monkeypatch):
    """A run that raises (a bug, not bad input) becomes a row with its error, exit 1; bad input found only at
    run time becomes exit 2. run_one is what every worker runs; execute is replaced in this process."""
    import tools.execute
    from tools.sweep import run_one

    task = {"data": {"robot": "point-mass", "walk": {"step_duration": 0.8, "steps": [
        {"foot": "left", "at": [0.12, 0.05, 0.0]}]}}, "base": str(tmp_path / "base.toml"), "seed": 3, "out": None}

    def boom(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(tools.execute, "execute", boom)
    row = run_one(task)["row"]
    assert row["exit"] == 1 and row["error"] == "RuntimeError: boom" and row["seed"] == 3

    def bad(*args, **kwargs):
        raise tools.execute.BadInput("walk.goal: unreachable (got [9.0, 0.0])")

    monkeypatch.setattr(tools.execute, "execute", bad)
    row = run_one(task)["row"]
    assert row["exit"] == 2 and row["error"] == "walk.goal: unreachable (got [9.0, 0.0])"


def _spawned_workers(pid: int) -> list[int]:
    """Pids of the pool workers (multiprocessing spawn children) of process `pid`."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = open(f"/proc/{d}/stat").read()
            cmd = open(f"/proc/{d}/cmdline", "rb").read()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid and b"spawn_main" in cmd:
            out.append(int(d))
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the pool's workers through /proc")
def test_dead_worker_rows_are_rerun_by_resume(reference, tmp_path):
    # A worker killed outright (as by a crash in native code) breaks the pool: the runs it took down are rows
    # marked lost, the sweep ends with exit 1, and --resume runs them again.
    p, out, _ = reference
    dest = tmp_path / "dead"
    proc = subprocess.Popen([sys.executable, "-m", "tools.cli", "sweep", str(p), "--out", str(dest),
                             "--workers", "1", "--quiet"], cwd=ROOT, env=dict(os.environ, MPLBACKEND="Agg"),
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(dest.glob("runs/*/run.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    workers = _spawned_workers(proc.pid)
    assert len(workers) == 1
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    rows = read_csv(dest / "results.csv")
    assert len(rows) == 4 and rows[0]["error"] == ""
    assert any(r["error"].startswith("BrokenProcessPool") for r in rows)
    assert main(["sweep", str(p), "--out", str(dest), "--resume", "--workers", "1", "--quiet"]) == 0
    assert read_csv(dest / "results.csv") == read_csv(out / "results.csv")
