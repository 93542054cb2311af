"""Scenario input at load time: hostile files are refused with one exact line, the new keys are parsed into
frozen dataclasses, random terrain is reproducible and within its bounds, the output folder is checked."""

import copy
import datetime
import math
import os
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.types import Footstep
from controller.support import Side
from models.terrain import RANDOM_FINAL_FLAT, RANDOM_MIN_RISE, Terrain, random_terrain
from tools.scenario import (MAX_TICKS, NO_END, Disturbance, ModelMismatch, ScenarioError, check_output_dir,
                            check_run_length, load, parse)

REPO = Path(__file__).resolve().parent.parent

STEPS = textwrap.dedent("""\
    robot = "point-mass"
    [walk]
    step_duration = 0.8
    steps = [ { foot = "left", at = [0.12, 0.05, 0.0] } ]
    """)
GOAL = 'robot = "point-mass"\n[walk]\nstep_duration = 0.8\ngoal = [1.0, 0.0]\n'
G1 = 'robot = "g1"\n[walk]\nstep_duration = 0.8\ngoal = [1.0, 0.0]\n'
STAIRS = '[terrain]\nkind = "stairs"\nstart = 0.5\nrise = 0.03\nrun = 0.2\n'
PUSH = '[[disturbances]]\nkind = "push"\nstart = 1.0\nduration = 0.1\n'
NAME_RULE = ("must be one path component of letters, digits, '.', '_' and '-' starting with a letter or digit, "
             "at most 64 characters")


def _steps(n: int, step_duration: float = 0.8) -> str:
    items = ", ".join('{ foot = "%s", at = [%g, %g, 0.0] }' % (("left", 0.1 * (i + 1), 0.05) if i % 2 == 0
                                                              else ("right", 0.1 * (i + 1), -0.05))
                      for i in range(n))
    return f'robot = "point-mass"\n[walk]\nstep_duration = {step_duration}\nsteps = [{items}]\n'


# (id, file text, expected message after "FILE: ")
BAD = [
    # names that would leave the output root
    ("name_parent", 'name = "../x"\n' + STEPS, f"name: {NAME_RULE} (got '../x')"),
    ("name_subdir", 'name = "a/b"\n' + STEPS, f"name: {NAME_RULE} (got 'a/b')"),
    ("name_dot", 'name = "."\n' + STEPS, f"name: {NAME_RULE} (got '.')"),
    ("name_empty", 'name = ""\n' + STEPS, f"name: {NAME_RULE} (got '')"),
    ("name_hidden", 'name = ".x"\n' + STEPS, f"name: {NAME_RULE} (got '.x')"),
    ("name_long", f'name = "{"a" * 65}"\n' + STEPS, f"name: {NAME_RULE} (got '{'a' * 65}')"),
    ("name_newline", 'name = "a\\nb"\n' + STEPS, f"name: {NAME_RULE} (got 'a\\nb')"),
    # ticks and durations
    ("dt_tiny", "dt = 1e-9\n" + STEPS, "dt: must be in [0.0001, 0.01] s on the point mass (got 1e-09)"),
    ("dt_large", "dt = 0.05\n" + STEPS, "dt: must be in [0.0001, 0.01] s on the point mass (got 0.05)"),
    ("dt_full_body", "dt = 0.002\n" + G1,
     "dt: must be 0.001 s on a full-body robot (its MuJoCo model steps at 0.001 s) (got 0.002)"),
    ("duration_huge", "duration = 1e308\n" + STEPS, "duration: must be <= 3600 s (got 1e+308)"),
    ("duration_bigint", "duration = 999999999999999999999999999999\n" + STEPS,
     "duration: must be <= 3600 s (got 999999999999999999999999999999)"),
    ("duration_ticks", "dt = 0.0001\nduration = 3000\n" + STEPS,
     f"duration: must be <= 360 s at dt = 0.0001 s (at most {MAX_TICKS} ticks) (got 3000.0)"),
    ("duration_nan_string", 'duration = "nan"\n' + STEPS, "duration: must be a finite number (got 'nan')"),
    ("duration_inf", "duration = inf\n" + STEPS, "duration: must be a finite number (got inf)"),
    ("duration_date", "duration = 1979-05-27\n" + STEPS,
     "duration: must be a finite number (got datetime.date(1979, 5, 27))"),
    ("step_duration_huge", GOAL.replace("0.8", "1e300"), "walk.step_duration: must be in [0.1, 10] s (got 1e+300)"),
    ("step_duration_tiny", GOAL.replace("0.8", "1e-300"), "walk.step_duration: must be in [0.1, 10] s (got 1e-300)"),
    ("too_many_steps", _steps(2001), "walk.steps: must hold at most 2000 footsteps (got 2001 footsteps)"),
    ("plan_too_long", _steps(400, 8.0),
     "walk.steps: 400 steps of 8 s may last up to 4003 s (each step may be lengthened by 2 s), more than the "
     "3600 s a run may last at dt = 0.001 s (got 400 steps)"),
    # points
    ("step_far", STEPS.replace("[0.12, 0.05, 0.0]", "[1e300, 0.05, 0.0]"),
     "walk.steps[0].at: x and y must be within +-100 m (got [1e+300, 0.05, 0.0])"),
    ("step_deep", STEPS.replace("[0.12, 0.05, 0.0]", "[0.12, 0.05, -1e9]"),
     "walk.steps[0].at: z must be within +-100 m (got [0.12, 0.05, -1000000000.0])"),
    ("step_nested", STEPS.replace("[0.12, 0.05, 0.0]", "[[0.12], 0.05, 0.0]"),
     "walk.steps[0].at: must be a list of 3 finite numbers (got [[0.12], 0.05, 0.0])"),
    ("goal_far", GOAL.replace("[1.0, 0.0]", "[1e6, 0.0]"),
     "walk.goal: each component must be within +-100 m (got [1000000.0, 0.0])"),
    ("clearance_huge", GOAL.replace("step_duration = 0.8", "step_duration = 0.8\nswing_clearance = 2.0"),
     "walk.swing_clearance: must be <= 0.5 m (got 2.0)"),
    ("tractor_mass_huge", GOAL.replace("step_duration = 0.8", "step_duration = 0.8\ntractor_mass = 1e300"),
     "walk.tractor_mass: must be <= 1000 kg (got 1e+300)"),
    ("initial_far", GOAL + "[initial]\nleft_foot = [0.0, 1e9, 0.0]\n",
     "initial.left_foot: each component must be within +-100 m (got [0.0, 1000000000.0, 0.0])"),
    ("com_high", GOAL + "[initial]\ncom = [0.0, 0.0, 50.0]\n",
     "initial.com: must be at most 5 m above the feet (got [0.0, 0.0, 50.0])"),
    ("mass_huge", GOAL + "[initial]\nmass = 1e300\n", "initial.mass: must be <= 10000 kg (got 1e+300)"),
    ("sole_huge", GOAL + "[sole]\nlength = 1e300\n", "sole.length: must be <= 1 m (got 1e+300)"),
    # wrong table types
    ("walk_not_table", 'robot = "point-mass"\nwalk = 3\n', "walk: must be a table (got 3)"),
    ("walk_array_of_tables", 'robot = "point-mass"\n[[walk]]\nstep_duration = 0.8\n',
     "walk: must be a table (got [{'step_duration': 0.8}])"),
    ("terrain_string", 'terrain = "flat"\n' + STEPS, "terrain: must be a table (got 'flat')"),
    ("disturbances_table", STEPS + '[disturbances]\nkind = "push"\n',
     "disturbances: must be an array of tables [[disturbances]] (got {'kind': 'push'})"),
    ("disturbance_not_table", "disturbances = [1]\n" + STEPS, "disturbances[0]: must be a table (got 1)"),
    ("steps_of_arrays", 'robot = "point-mass"\n[walk]\nstep_duration = 0.8\nsteps = [[[1]]]\n',
     "walk.steps[0]: must be a table (got [[1]])"),
    ("key_with_newline", '"a\\nb" = 1\n' + STEPS, "a\\nb: unknown key (got 1)"),
    # terrain sizes
    ("stairs_count_huge", GOAL + STAIRS + "count = " + "9" * 30 + "\n",
     "terrain.count: must be <= 200 (got 999999999999999999999999999999)"),
    ("stairs_too_long", GOAL + STAIRS.replace("run = 0.2", "run = 0.9") + "count = 100\n",
     "terrain.count: 100 treads of 0.9 m from x = 0.5 m put the last riser at x = 89.6 m, beyond the terrain "
     "bound of +-50 m (got 100)"),
    ("stairs_far", GOAL + STAIRS.replace("start = 0.5", "start = 1e9") + "count = 3\n",
     "terrain.start: must be within +-50 m (got 1000000000.0)"),
    ("width_huge", GOAL + "[terrain]\nwidth = 1e300\n", "terrain.width: must be <= 20 m (got 1e+300)"),
    ("blocks_many", GOAL + '[terrain]\nkind = "blocks"\nblocks = ['
     + ", ".join(f"{{ x = [{i}.0, {i}.5], height = 0.05 }}" for i in range(-100, 101)) + "]\n",
     "terrain.blocks: must hold at most 200 blocks (got 201 blocks)"),
    ("block_far", GOAL + '[terrain]\nkind = "blocks"\nblocks = [ { x = [0.5, 1e9], height = 0.05 } ]\n',
     "terrain.blocks[0].x: each component must be within +-50 m (got [0.5, 1000000000.0])"),
    ("block_high", GOAL + '[terrain]\nkind = "blocks"\nblocks = [ { x = [0.5, 1.0], height = 1e9 } ]\n',
     "terrain.blocks[0].height: must be <= 1 m (got 1000000000.0)"),
    ("goal_beside_terrain", GOAL.replace("[1.0, 0.0]", "[1.0, 0.8]") + STAIRS + "count = 2\nwidth = 1.0\n",
     "walk.goal: y must be within the terrain width, +-0.5 m (got [1.0, 0.8])"),
    ("step_beside_terrain", STEPS + '[terrain]\nkind = "blocks"\nwidth = 0.05\n'
     "blocks = [ { x = [0.5, 0.8], height = 0.05 } ]\n",
     "initial.left_foot: y must be within the terrain width, +-0.025 m (got [0.0, 0.05, 0.0])"),
    # random terrain
    ("random_length", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 100\n',
     "terrain.length: must be in [1, 20] m (got 100.0)"),
    ("random_seed", GOAL + '[terrain]\nkind = "random"\nseed = -1\nlength = 5\n', "terrain.seed: must be >= 0 (got -1)"),
    ("random_no_seed", GOAL + '[terrain]\nkind = "random"\nlength = 5\n', "terrain.seed: is required (got None)"),
    ("random_rise", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 5\nmax_rise = 0.5\n',
     "terrain.max_rise: must be in [0.01, 0.3] m (got 0.5)"),
    ("random_runs", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 5\nmin_run = 0.5\nmax_run = 0.3\n',
     "terrain.min_run: must be <= max_run = 0.3 m (got 0.5)"),
    ("random_up_down", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 5\nup_down = "yes"\n',
     "terrain.up_down: must be true or false (got 'yes')"),
    ("random_far", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 20\nstart = 40\n',
     "terrain.length: the walkway from x = 40 m ends at x = 64.845 m, beyond the terrain bound of +-50 m "
     "(got 20.0)"),
    ("random_start", GOAL + '[terrain]\nkind = "random"\nseed = 1\nlength = 5\nstart = -80\n',
     "terrain.start: must be within +-50 m (got -80.0)"),
    # disturbances
    ("push_start", STEPS + PUSH.replace("start = 1.0", "start = 1e300") + "force = [1, 0, 0]\n",
     "disturbances[0].start: must be <= 3600 s (got 1e+300)"),
    ("push_duration", STEPS + PUSH.replace("duration = 0.1", "duration = 1e300") + "force = [1, 0, 0]\n",
     "disturbances[0].duration: must be <= 3600 s (got 1e+300)"),
    ("push_force_huge", STEPS + PUSH + "force = [1e300, 0, 0]\n",
     "disturbances[0].force: each component must be within +-10000 N (got [1e+300, 0.0, 0.0])"),
    ("push_force_and_impulse", STEPS + PUSH + "force = [1, 0, 0]\nimpulse = [1, 0, 0]\n",
     "disturbances[0].force: give exactly one of force [N] and impulse [N s] (got [1, 0, 0])"),
    ("push_impulse_part_tick", STEPS + PUSH.replace("duration = 0.1", "duration = 0.0015") + "impulse = [1, 0, 0]\n",
     "disturbances[0].duration: an impulse is delivered over whole ticks: must be a multiple of dt = 0.001 s "
     "(got 0.0015)"),
    ("push_body_empty", STEPS + PUSH + 'force = [1, 0, 0]\nbody = ""\n',
     "disturbances[0].body: must be a non-empty body name (got '')"),
    ("push_body_number", STEPS + PUSH + "force = [1, 0, 0]\nbody = 3\n",
     "disturbances[0].body: must be a string (got 3)"),
    ("latency_large", STEPS + '[[disturbances]]\nkind = "latency"\nticks = 1000\n',
     "disturbances[0].ticks: must be <= 100 (got 1000)"),
    ("latency_float", STEPS + '[[disturbances]]\nkind = "latency"\nticks = 1.5\n',
     "disturbances[0].ticks: must be an integer (got 1.5)"),
    ("latency_window", STEPS + '[[disturbances]]\nkind = "latency"\nticks = 1\nstart = 1.0\n',
     "disturbances[0].start: unknown key (got 1.0)"),
    ("latency_twice", STEPS + '[[disturbances]]\nkind = "latency"\nticks = 1\n[[disturbances]]\nkind = "latency"\n'
     'ticks = 2\n', "disturbances[1].kind: at most one latency disturbance (got 'latency')"),
    ("sensor_noise_empty", STEPS + '[[disturbances]]\nkind = "sensor_noise"\n',
     "disturbances[0]: give a noise half-width > 0 in at least one of com, com_velocity, cop "
     "(got {'kind': 'sensor_noise'})"),
    ("sensor_noise_negative", STEPS + '[[disturbances]]\nkind = "sensor_noise"\ncop = -0.01\n',
     "disturbances[0].cop: must be >= 0 (got -0.01)"),
    ("sensor_noise_huge", STEPS + '[[disturbances]]\nkind = "sensor_noise"\ncom_velocity = 5.0\n',
     "disturbances[0].com_velocity: must be <= 1 m/s (got 5.0)"),
    ("sensor_noise_twice", STEPS + '[[disturbances]]\nkind = "sensor_noise"\ncom = 0.001\n'
     '[[disturbances]]\nkind = "sensor_noise"\ncop = 0.001\n',
     "disturbances[1].kind: at most one sensor_noise disturbance (got 'sensor_noise')"),
    ("zmp_noise_seed_huge", STEPS + '[[disturbances]]\nkind = "zmp_noise"\namplitude = [0.01, 0.01]\nseed = '
     + "9" * 30 + "\n", "disturbances[0].seed: must be <= 9223372036854775807 (got 999999999999999999999999999999)"),
    ("zmp_offset_huge", STEPS + '[[disturbances]]\nkind = "zmp_offset"\nstart = 0.5\nduration = 0.5\n'
     "offset = [5.0, 0.0]\n", "disturbances[0].offset: each component must be within +-1 m (got [5.0, 0.0])"),
    ("too_many_disturbances", STEPS + '[[disturbances]]\nkind = "zmp_noise"\namplitude = [0.01, 0.01]\n' * 101,
     "disturbances: must hold at most 100 entries (got 101 entries)"),
    # model mismatch
    ("model_point_mass", STEPS + "[model]\nmass_scale = 1.1\n",
     "model: is for full-body robots only (the point mass is its own model) (got {'mass_scale': 1.1})"),
    ("model_mass_scale", G1 + "[model]\nmass_scale = 0.5\n", "model.mass_scale: must be in (0.5, 2] (got 0.5)"),
    ("model_com_offset", G1 + "[model]\ntrunk_com_offset = [0.2, 0.0, 0.0]\n",
     "model.trunk_com_offset: each component must be within +-0.1 m (got [0.2, 0.0, 0.0])"),
    ("model_friction", G1 + "[model]\nfriction = 0\n", "model.friction: must be > 0 (got 0)"),
    ("model_friction_huge", G1 + "[model]\nfriction = 10\n", "model.friction: must be <= 5 (got 10)"),
    ("model_unknown", G1 + "[model]\ngravity = 1.0\n", "model.gravity: unknown key (got 1.0)"),
    # files that are not TOML text
    ("deep_arrays", "a = " + "[" * 5000 + "]" * 5000 + "\n", "not valid TOML (arrays or tables nested too deeply)"),
    ("empty", "", "robot: is required (got None)"),
]


@pytest.mark.parametrize("name,text,message", BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_one_exact_line(tmp_path, name, text, message):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert str(e.value) == f"{path}: {message}"


def test_binary_file(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b'robot = "g1"\n\xff\xfe\x00')
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert str(e.value) == f"{path}: is not UTF-8 text (a TOML file must be) (got byte 0xff at offset 13)"


def test_directory(tmp_path):
    with pytest.raises(ScenarioError) as e:
        load(tmp_path)
    assert str(e.value) == f"{tmp_path}: is a directory, not a scenario file (got {str(tmp_path)!r})"


def test_device_is_not_read(tmp_path):
    # /dev/zero never ends: reading it would hang and fill the memory
    with pytest.raises(ScenarioError) as e:
        load("/dev/zero")
    assert str(e.value) == "/dev/zero: is not a regular file (got '/dev/zero')"


def test_file_too_large(tmp_path):
    path = tmp_path / "large.toml"
    path.write_text(STEPS + "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert str(e.value) == (f"{path}: is larger than 1048576 bytes, too large for a scenario "
                            f"(got {path.stat().st_size} bytes)")


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + STEPS.encode())
    assert load(path).robot == "point-mass"


def test_long_value_is_cut_in_the_message(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(f'name = "{"x" * 5000}"\n' + STEPS)
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert str(e.value) == f"{path}: name: {NAME_RULE} (got '{'x' * 199}...)"


def test_default_name_is_the_file_name_and_must_fit_the_rule(tmp_path):
    assert load(_write(tmp_path / "my-walk_2.toml", STEPS)).name == "my-walk_2"
    path = _write(tmp_path / "my walk.toml", STEPS)
    with pytest.raises(ScenarioError) as e:
        load(path)
    assert str(e.value) == f"{path}: name (the file name, when no name is given): {NAME_RULE} (got 'my walk')"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ---- any damage to a good scenario: a result or one ScenarioError line, nothing else -----------------------
_LEAF = st.one_of(st.integers(-2**70, 2**70), st.floats(), st.text(max_size=5), st.booleans(),
                  st.just(datetime.date(2020, 1, 1)),
                  st.sampled_from([0, 1, -1, 0.0, 1e308, "left", "stairs", "random", "push", "latency", "g1"]))
_VALUE = st.recursive(_LEAF, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(["kind", "x", "at", "foot", "height", "start", "ticks"]), inner, max_size=3)),
    max_leaves=8)
_BASES = [tomllib.loads(p.read_text()) for p in sorted((REPO / "scenarios").glob("*.toml"))] + [
    tomllib.loads(GOAL + '[terrain]\nkind = "random"\nseed = 4\nlength = 6\n')]


def _paths(node, prefix=()):
    yield prefix
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in children:
        yield from _paths(child, prefix + (key,))


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_damaged_scenarios_give_one_line_or_load(data):
    doc = copy.deepcopy(data.draw(st.sampled_from(_BASES + [tomllib.loads(NEW_KEYS)])))  # NEW_KEYS: below
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.sampled_from([p for p in _paths(doc) if p]))
        node = doc
        for key in where[:-1]:
            node = node[key]
        if isinstance(node, dict) and data.draw(st.booleans()):
            del node[where[-1]]
        else:
            node[where[-1]] = data.draw(_VALUE)
    try:
        parse(doc, Path("f.toml"))
    except ScenarioError as e:
        assert str(e).startswith("f.toml: ") and "\n" not in str(e) and len(str(e)) < 1000


# ---- through the CLI: exit 2, one line, no traceback ---------------------------------------------------
CLI_CASES = [
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00", "is not UTF-8 text (a TOML file must be) (got byte 0x89 at offset 0)"),
    ("parent_name", ('name = "../escape"\n' + STEPS).encode(), f"name: {NAME_RULE} (got '../escape')"),
    ("deep", ("a = " + "[" * 5000 + "]" * 5000 + "\n").encode(), "not valid TOML (arrays or tables nested too deeply)"),
    ("endless_tick", ("dt = 1e-12\nduration = 3600\n" + STEPS).encode(),
     "dt: must be in [0.0001, 0.01] s on the point mass (got 1e-12)"),
    ("huge_stairs", (GOAL + STAIRS + "count = 1000000000000\n").encode(), "terrain.count: must be <= 200 (got 1000000000000)"),
]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tools.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("name,data,message", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_exits_2_with_one_line(tmp_path, name, data, message):
    path = tmp_path / f"{name}.toml"
    path.write_bytes(data)
    done = _cli("run", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert done.stderr.splitlines() == [f"footguided: error: {path}: {message}"]
    assert not (tmp_path / "out").exists()


def test_cli_directory_as_scenario(tmp_path):
    done = _cli("run", str(tmp_path), "--quiet")
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"footguided: error: {tmp_path}: is a directory, not a scenario file (got {str(tmp_path)!r})"]


# ---- the output folder ----------------------------------------------------------------------------------
def test_output_dir_is_created_and_left_clean(tmp_path):
    out = tmp_path / "a" / "b"
    check_output_dir(out)
    assert out.is_dir() and list(out.iterdir()) == []
    check_output_dir(out)  # an existing folder is fine


def test_output_dir_under_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "run"
    with pytest.raises(ScenarioError) as e:
        check_output_dir(out)
    assert str(e.value) == f"--out: cannot create the folder (Not a directory) (got {str(out)!r})"


def test_output_dir_is_a_file(tmp_path):
    out = tmp_path / "file"
    out.write_text("x")
    with pytest.raises(ScenarioError) as e:
        check_output_dir(out)
    assert str(e.value) == f"--out: is a file, not a folder (got {str(out)!r})"


def test_output_dir_is_a_dangling_link(tmp_path):
    out = tmp_path / "link"
    out.symlink_to(tmp_path / "nowhere")
    with pytest.raises(ScenarioError) as e:
        check_output_dir(out)
    assert str(e.value) == (f"--out: cannot create the folder: it exists and is not a folder (a dangling link?) "
                            f"(got {str(out)!r})")


@pytest.mark.parametrize("name", ["summary.json", "recording.rrd", "loci.png"])
def test_output_file_is_a_folder(tmp_path, name):
    (tmp_path / name).mkdir()
    with pytest.raises(ScenarioError) as e:
        check_output_dir(tmp_path)
    assert str(e.value) == f"--out: {name} there is a folder, the run cannot write that file (got {str(tmp_path)!r})"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_output_dir_not_writable(tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        with pytest.raises(ScenarioError) as e:
            check_output_dir(out)
        assert str(e.value) == f"--out: cannot write in the folder (Permission denied) (got {str(out)!r})"
        with pytest.raises(ScenarioError) as e:
            check_output_dir(out / "sub")
        assert str(e.value) == f"--out: cannot create the folder (Permission denied) (got {str(out / 'sub')!r})"
    finally:
        out.chmod(0o700)


# ---- new keys ---------------------------------------------------------------------------------------------
NEW_KEYS = textwrap.dedent("""\
    robot = "talos"
    [walk]
    step_duration = 1.2
    goal = [1.0, 0.0]
    [model]
    mass_scale = 1.05
    trunk_com_offset = [0.01, 0.0, 0.0]
    friction = 0.6
    [[disturbances]]
    kind = "push"
    start = 1.7
    duration = 0.1
    force = [0, 120, 0]
    [[disturbances]]
    kind = "push"
    start = 3.0
    duration = 0.1
    impulse = [0, 12, 0]
    body = "torso"
    [[disturbances]]
    kind = "sensor_noise"
    com = 0.002
    com_velocity = 0.01
    cop = 0.005
    seed = 7
    start = 0.5
    [[disturbances]]
    kind = "latency"
    ticks = 2
    [[disturbances]]
    kind = "zmp_offset"
    start = 0.5
    duration = 0.2
    offset = [0.01, 0.0]
    [[disturbances]]
    kind = "zmp_noise"
    amplitude = [0.002, 0.002]
    """)


def test_new_keys_are_parsed(tmp_path):
    sc = load(_write(tmp_path / "new.toml", NEW_KEYS))
    assert sc.model == ModelMismatch(1.05, (0.01, 0.0, 0.0), 0.6)
    push, impulse, noise, latency, offset, zmp_noise = sc.disturbances
    assert isinstance(sc.disturbances, tuple)
    assert push.kind == "push" and push.push_force == (0.0, 120.0, 0.0) and push.body is None
    assert impulse.impulse == (0.0, 12.0, 0.0) and impulse.body == "torso"
    assert impulse.push_force == pytest.approx((0.0, 120.0, 0.0), abs=1e-12)
    assert impulse.force == impulse.push_force  # a plant that reads `force` pushes as hard
    assert (noise.com, noise.com_velocity, noise.cop, noise.seed) == (0.002, 0.01, 0.005, 7)
    assert (noise.start, noise.duration) == (0.5, math.inf)
    assert latency.kind == "latency" and latency.latency_ticks == 2
    assert offset.offset == (0.01, 0.0)  # zmp disturbances are accepted on full-body robots now
    assert zmp_noise.amplitude == (0.002, 0.002) and zmp_noise.seed is None
    with pytest.raises(AttributeError):
        push.start = 0.0  # frozen


def test_defaults_without_the_new_keys(tmp_path):
    sc = load(_write(tmp_path / "plain.toml", G1))
    assert sc.model == ModelMismatch() and sc.model.friction is None and sc.model.mass_scale == 1.0
    assert sc.disturbances == () and sc.dt == 0.001


@pytest.mark.parametrize("start,duration,dt,window", [
    (1.7, 0.1, 0.001, (1700, 1800)),  # exactly 100 ticks although 1.7 + 0.1 is 1.8000000000000003
    (0.3, 0.1, 0.001, (300, 400)),
    (1.0, 0.0001, 0.001, (1000, 1001)),  # shorter than a tick: still one tick
    (0.25, 0.05, 0.0005, (500, 600)),
    (2.0, math.inf, 0.001, (2000, NO_END)),
])
def test_tick_window(start, duration, dt, window):
    d = Disturbance("push", start, duration, force=(1.0, 0.0, 0.0))
    assert d.ticks(dt) == window
    k0, k1 = d.ticks(dt)
    assert isinstance(k0, int) and isinstance(k1, int)


def test_check_run_length_for_an_allocated_plan(tmp_path):
    sc = load(_write(tmp_path / "goal.toml", GOAL))
    check_run_length(sc, 1000)  # 1000 * 2.8 + 3 s
    with pytest.raises(ScenarioError) as e:
        check_run_length(sc, 1300)
    assert str(e.value) == (f"{sc.path}: walk.goal: 1300 steps of 0.8 s may last up to 3643 s (each step may be "
                            f"lengthened by 2 s), more than the 3600 s a run may last at dt = 0.001 s "
                            f"(got 1300 steps)")


def test_footstep_yaw_defaults_to_zero():
    assert Footstep(Side.LEFT, np.zeros(3)).yaw == 0.0


def test_existing_scenarios_still_load():
    for path in sorted((REPO / "scenarios").glob("*.toml")):
        load(path)


# ---- random terrain ---------------------------------------------------------------------------------------
RANDOM = GOAL + '[terrain]\nkind = "random"\nseed = 4\nlength = 6\n'


def test_random_terrain_from_the_file(tmp_path):
    sc = load(_write(tmp_path / "random.toml", RANDOM))
    assert sc.terrain.kind == "random"
    assert sc.terrain == random_terrain(4, 6.0, 0.5, 0.05, 0.25, 0.40, True, 2.0)
    assert sc.terrain.segments[0][0] == 0.5 and sc.terrain.height_at(0.49) == 0.0


def test_random_terrain_is_reproducible():
    a, b = random_terrain(11, 8.0), random_terrain(11, 8.0)
    assert a == b and len(a.segments) > 5
    assert random_terrain(12, 8.0) != a


def _check_bounds(t: Terrain, start, length, max_rise, min_run, max_run, up_down):
    segs = t.segments
    xs = [s[0] for s in segs]
    heights = [0.0] + [s[2] for s in segs]
    assert xs[0] == start
    for a, b in zip(segs[:-1], segs[1:]):
        assert a[1] == b[0]  # contiguous
        assert min_run - 1e-9 <= a[1] - a[0] <= max_run + 1e-9  # x is a running sum of the treads
    assert segs[-1][1] - segs[-1][0] >= RANDOM_FINAL_FLAT - 1e-9  # room to stop after the last riser
    rises = np.diff(heights)
    assert np.all(np.abs(rises) >= RANDOM_MIN_RISE - 1e-12) and np.all(np.abs(rises) <= max_rise + 1e-12)
    assert min(heights) >= 0.0
    assert xs[-1] + max_run > start + length  # obstacles fill the walkway length
    if up_down:
        assert heights[-1] == 0.0
        assert t.height_at(segs[-1][1] + 5.0) == 0.0
    else:
        assert np.all(rises > 0.0)
    # edges are exactly the risers, and every tread reads its own height
    assert np.array_equal(t.edges_x(), np.array(xs))
    for i, (x0, x1, h) in enumerate(segs):
        assert t.height_at(0.5 * (x0 + x1)) == h
        assert t.tread_bounds(0.5 * (x0 + x1)) == (x0, x1 if i < len(segs) - 1 else math.inf)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), length=st.floats(1.0, 20.0), start=st.floats(-5.0, 5.0),
       max_rise=st.floats(0.01, 0.3), runs=st.tuples(st.floats(0.05, 2.0), st.floats(0.05, 2.0)),
       up_down=st.booleans())
def test_random_terrain_bounds(seed, length, start, max_rise, runs, up_down):
    min_run, max_run = min(runs), max(runs)
    t = random_terrain(seed, length, start, max_rise, min_run, max_run, up_down)
    _check_bounds(t, start, length, max_rise, min_run, max_run, up_down)


@pytest.mark.parametrize("seed,up_down", [(0, True), (1, True), (2, False), (3, True)])
def test_random_terrain_geoms_match_the_heights(seed, up_down):
    t = random_terrain(seed, 6.0, up_down=up_down)
    spec = mujoco.MjSpec()
    spec.compiler.fusestatic = False
    t.add_to_spec(spec)
    model = spec.compile()
    boxes = []
    for i in range(model.ngeom):
        if model.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX:
            (cx, _, cz), (hx, _, hz) = model.geom_pos[i], model.geom_size[i]
            assert abs(cz - hz) < 1e-12  # every box stands on z = 0
            boxes.append((cx - hx, cx + hx, cz + hz))
    assert boxes
    # away from the edges, the highest box over x is the profile's height there
    edges = t.edges_x()
    for x in np.linspace(-2.0, t.segments[-1][1] + 1.9, 2001):
        if np.min(np.abs(edges - x)) < 1e-6:
            continue
        top = max((h for x0, x1, h in boxes if x0 <= x < x1), default=0.0)
        assert top == pytest.approx(float(t.height_at(x)), abs=1e-9)


def test_stairs_beyond_the_walkway_compile():
    """The walkway geometry grows with the terrain: a flight ending at x = 30 m used to give negative boxes."""
    t = Terrain("stairs", start=20.0, rise=0.05, run=0.5, count=20)
    spec = mujoco.MjSpec()
    spec.compiler.fusestatic = False
    t.add_to_spec(spec)
    model = spec.compile()
    sizes = model.geom_size[model.geom_type == mujoco.mjtGeom.mjGEOM_BOX]
    assert len(sizes) == 20 and np.all(sizes > 0)
