"""Bad input: exit code 2 and one exact line on stderr naming the file, the key and the value."""

import textwrap

import pytest

from tools.cli import main

GOOD = textwrap.dedent("""\
    robot = "point-mass"
    [walk]
    step_duration = 0.8
    steps = [ { foot = "left", at = [0.12, 0.05, 0.0] } ]
    """)

STAIRS = '[terrain]\nkind = "stairs"\nstart = 0.1\nrise = {rise}\nrun = 0.3\ncount = 1\n'  # one tread at x 0.1-0.4 m

CASES = [
    ("unknown_top", 'colour = "red"\n' + GOOD, "colour: unknown key (got 'red')"),
    ("bad_robot", GOOD.replace('"point-mass"', '"atlas"'), "robot: must be one of g1, point-mass, talos (got 'atlas')"),
    ("neg_duration", GOOD.replace("0.8", "-0.8"), "walk.step_duration: must be > 0 (got -0.8)"),
    ("wrong_type", GOOD.replace("0.8", '"fast"'), "walk.step_duration: must be a finite number (got 'fast')"),
    ("nan", GOOD.replace("0.8", "nan"), "walk.step_duration: must be a finite number (got nan)"),
    ("bad_foot", GOOD.replace('"left"', '"middle"'), "walk.steps[0].foot: must be one of left, right (got 'middle')"),
    ("short_vec", GOOD.replace("[0.12, 0.05, 0.0]", "[0.12, 0.05]"),
     "walk.steps[0].at: must be a list of 3 finite numbers (got [0.12, 0.05])"),
    ("off_terrain", GOOD.replace("[0.12, 0.05, 0.0]", "[0.12, 0.05, 0.2]"),
     "walk.steps[0].at: z must be the ground height 0.000 m there (got [0.12, 0.05, 0.2])"),
    ("too_far", GOOD.replace("[0.12, 0.05, 0.0]", "[2.0, 0.05, 0.0]"),
     "walk.steps[0].at: 2.002 m from the pivot foot, beyond the point-mass limit of 1.0 m (got [2.0, 0.05, 0.0])"),
    ("too_high", GOOD.replace("[0.12, 0.05, 0.0]", "[0.25, 0.05, 0.1]") + STAIRS.format(rise=0.1),
     "walk.steps[0].at: 0.100 m above the pivot foot, beyond the point-mass rise limit of 0.050 m "
     "(got [0.25, 0.05, 0.1])"),
    ("too_low", GOOD.replace("[0.12, 0.05, 0.0]", "[0.25, 0.05, 0.0]") + STAIRS.format(rise=-0.1)
     + "[initial]\ncom = [0.0, 0.0, 0.4]\nleft_foot = [0.0, 0.05, 0.1]\nright_foot = [0.0, -0.05, 0.1]\n",
     "walk.steps[0].at: 0.100 m below the pivot foot, beyond the point-mass drop limit of 0.050 m "
     "(got [0.25, 0.05, 0.0])"),
    ("overlap", GOOD.replace("[0.12, 0.05, 0.0]", "[0.01, -0.04, 0.0]"),
     "walk.steps[0].at: the sole would overlap the other foot's sole (got [0.01, -0.04, 0.0])"),
    ("unknown_walk", GOOD.replace("step_duration = 0.8", "step_duration = 0.8\nspeed = 2"),
     "walk.speed: unknown key (got 2)"),
    ("both", GOOD.replace("step_duration = 0.8", "step_duration = 0.8\ngoal = [1.0, 0.0]"),
     "walk.steps: give exactly one of steps and goal (got [{'foot': 'left', 'at': [0.12, 0.05, 0.0]}])"),
    ("disturbance_kind", GOOD + '[[disturbances]]\nkind = "earthquake"\n',
     "disturbances[0].kind: must be one of push, zmp_offset, zmp_noise, sensor_noise, latency (got 'earthquake')"),
    ("push_no_force", GOOD + '[[disturbances]]\nkind = "push"\nstart = 1.0\nduration = 0.1\n',
     "disturbances[0].force: give exactly one of force [N] and impulse [N s] (got None)"),
    ("stairs_count", GOOD + '[terrain]\nkind = "stairs"\nstart = 0.5\nrise = 0.03\nrun = 0.2\ncount = 0\n',
     "terrain.count: must be >= 1 (got 0)"),
    ("sole_full_body", 'robot = "g1"\n[sole]\nlength = 0.1\n[walk]\nstep_duration = 1.0\ngoal = [1.0, 0.0]\n',
     "sole: is for the point mass only (a full-body robot takes its soles from its model) (got {'length': 0.1})"),
    ("not_toml", "robot = \n", None),
    # accepted once, then a MuJoCo or controller traceback
    ("stairs_run_tiny", GOOD + STAIRS.format(rise=0.03).replace("run = 0.3", "run = 1e-300"),
     "terrain.run: must be >= 0.001 m (got 1e-300)"),
    ("sole_width_tiny", GOOD + "[sole]\nwidth = 5e-324\n", "sole.width: must be >= 0.01 m (got 5e-324)"),
    ("com_far", GOOD + "[initial]\ncom = [100.0, 0.0, 0.3]\n",
     "initial.com: must be at most its height above the feet (0.3 m) from a foot horizontally (farther, it leans "
     "past 45 deg: a fall) (got [100.0, 0.0, 0.3])"),
    ("foot_under_ground", GOOD + "[initial]\nright_foot = [0.0, -0.05, -0.5]\n",
     "initial.right_foot: z must be the ground height 0.000 m there (got [0.0, -0.05, -0.5])"),
]


@pytest.mark.parametrize("name,text,message", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_exits_2_with_one_line(tmp_path, capsys, name, text, message):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    if message is not None:
        assert lines[0] == f"footguided: error: {path}: {message}"
    else:
        assert lines[0].startswith(f"footguided: error: {path}: not valid TOML")


def test_missing_file(tmp_path, capsys):
    path = tmp_path / "nope.toml"
    assert main(["run", str(path), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"footguided: error: {path}: cannot read the file (No such file or directory)"


@pytest.mark.parametrize("value,shown", [("-1", "-1.0"), ("inf", "inf"), ("nan", "nan"), ("0", "0.0")])
def test_bad_duration_option(tmp_path, capsys, value, shown):
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    assert main(["run", str(path), "--duration", value, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"footguided: error: --duration: must be a finite number of seconds > 0 (got {shown})")


def test_bad_option_is_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run"])
    assert e.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_viewer_on_the_point_mass_is_refused(tmp_path, capsys, scenarios_dir):
    path = scenarios_dir / "paper_case_1.toml"
    out = tmp_path / "o"
    assert main(["run", str(path), "--viewer", "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == (
        "footguided: error: --viewer: the point mass has no MuJoCo scene to show; open the recording with rerun "
        "instead (got robot 'point-mass')")


ONSETS = "--onsets: must be comma-separated times in [0, 3600] s"
DURATION = "--push-duration: must be a number of seconds in (0, 2]"


@pytest.mark.parametrize("args,message", [
    (["--onsets", "1.0,x"], f"{ONSETS} (got '1.0,x')"),
    (["--onsets", "-1"], f"{ONSETS} (got '-1')"),
    (["--onsets", "1,,2"], f"{ONSETS} (got '1,,2')"),
    (["--onsets", "1e300"], f"{ONSETS} (got '1e300')"),
    (["--onsets", "1.0", "--push-duration", "nan"], f"{DURATION} (got nan)"),
    (["--onsets", "1.0", "--push-duration", "0"], f"{DURATION} (got 0.0)"),
    (["--onsets", "1.0", "--push-duration", "300"], f"{DURATION} (got 300.0)"),
])
def test_bad_push_limits_option(tmp_path, capsys, args, message):
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    assert main(["push-limits", str(path), *args]) == 2
    assert capsys.readouterr().err.strip() == f"footguided: error: {message}"


@pytest.mark.parametrize("command", [["run", "SCENARIO", "--out", "OUT"], ["paper", "--out", "OUT"],
                                     ["push-limits", "SCENARIO", "--onsets", "1.0"]], ids=["run", "paper", "push-limits"])
def test_negative_seed_is_refused_at_parsing(tmp_path, capsys, command):
    # numpy refuses a negative seed, once the output folder was made
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    argv = [{"SCENARIO": str(path), "OUT": str(tmp_path / "o")}.get(a, a) for a in command]
    with pytest.raises(SystemExit) as e:
        main(argv + ["--seed", "-1"])
    assert e.value.code == 2
    assert capsys.readouterr().err == (
        "footguided: error: argument --seed: must be an integer in [0, 9223372036854775807] (got '-1')\n")
    assert not (tmp_path / "o").exists()


def test_empty_out_is_refused(tmp_path, capsys):
    # Path("") is the current folder
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    with pytest.raises(SystemExit) as e:
        main(["run", str(path), "--out", "", "--quiet"])
    assert e.value.code == 2
    assert capsys.readouterr().err == "footguided: error: argument --out: must not be empty (got '')\n"


def test_export_mjcf_to_a_folder_is_refused(tmp_path, capsys, scenarios_dir):
    assert main(["export-mjcf", str(scenarios_dir / "g1_flat.toml"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (
        f"footguided: error: --out: is a folder; give the XML file to write (got '{tmp_path}')\n")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("repeat", ["-1", "0", "1000000000000"])
def test_bench_repeat_is_bounded(capsys, repeat):
    assert main(["bench", "--repeat", repeat, "--robots", ""]) == 2
    assert capsys.readouterr().err == f"footguided: error: --repeat: must be an integer in [1, 1000000] (got {repeat})\n"
