"""Scenario files (TOML, SI units) loaded into frozen dataclasses; every error names the file, the key, the value.

The format is the core issue's contract (see README.md, "Scenario format"). Unknown keys, wrong types and
impossible values raise `ScenarioError` with one line: `FILE: KEY: what is wrong (got VALUE)`. Every size, duration
and coordinate is bounded here (the MAX_* constants) so that no accepted file makes a run allocate without
bound or never end; a goal run's step count is known only once its footsteps are allocated: the loop checks
it with `check_run_length`.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import stat
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.support import Side, SoleShape, SupportRegion
from controller.types import Footstep, WalkParams
from models.robots import PROFILES
from models.terrain import RANDOM_MIN_RISE, Block, Terrain, random_terrain

PLANNERS = ("foot_guided", "dcm", "preview")  # the foot-guided law and the two baselines
ROBOTS = tuple(sorted(PROFILES))  # every profile of models/: the point mass and the humanoids
FULL_BODY = tuple(name for name in ROBOTS if PROFILES[name].is_full_body)
DEFAULT_SOLE = SoleShape(0.09, 0.06, 0.04)
DEFAULT_MASS = 6.0  # [kg] point mass, only used to turn pushes into accelerations


def max_step_length(robot: str) -> float:
    """[m] the farthest a landing point may be from the pivot foot for this robot (its profile's reach)."""
    return PROFILES[robot].gait.reach


LANDING_HEIGHT_TOLERANCE = 1e-3  # [m] a landing point's z against the ground under it

# Bounds on what a scenario may ask, checked at load time so that no run allocates or loops without end.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")  # one path component under the output root
MAX_FILE_BYTES = 1 << 20  # a scenario file is text of a few kB
MAX_DURATION = 3600.0  # [s] simulated time of one run
MAX_TICKS = 3_600_000  # ticks of one run: the loop preallocates its trace (~300 B a tick)
POINT_MASS_DT = (1e-4, 0.01)  # [s] tick range of the point mass
FULL_BODY_DT = 0.001  # [s] the MuJoCo models step at this rate, one controller tick per step
RUN_TAIL = 3.0  # [s] the loop's capacity beyond the last planned step (settling, margin)
WORLD_EXTENT = 100.0  # [m] |x|, |y| of any point a scenario names (feet, steps, goal)
TERRAIN_EXTENT = 50.0  # [m] |x| of every terrain edge
MAX_WIDTH = 20.0  # [m] terrain width
MAX_STAIRS = 200  # risers of one flight
MAX_BLOCKS = 200
MAX_BLOCK_HEIGHT = 1.0  # [m]
MAX_STEPS = 2000  # footsteps of walk.steps
STEP_DURATION_RANGE = (0.1, 10.0)  # [s] walk.step_duration
MAX_SWING_CLEARANCE = 0.5  # [m]
MAX_TRACTOR_MASS = 1000.0  # [kg]
MAX_MASS = 10000.0  # [kg] point mass
MAX_COM_HEIGHT = 5.0  # [m] point-mass COM above its feet
MAX_SOLE = 1.0  # [m] sole length and width
MIN_SOLE = 0.01  # [m] sole length and width: no foot is smaller (a 5e-324 m sole halves to 0: the walker raises)
MIN_TERRAIN_SIZE = 0.001  # [m] stairs run and rise, block length and height, terrain width (MuJoCo takes a box
# thinner than ~1e-15 m for a size of 0 and refuses the model)
MAX_DISTURBANCES = 100
MAX_FORCE = 10000.0  # [N] each component of a push
MAX_IMPULSE = 1000.0  # [N s] each component of a push
MAX_ZMP_DISTURBANCE = 1.0  # [m] zmp_offset, zmp_noise amplitude
MAX_NOISE = {"com": 0.1, "com_velocity": 1.0, "cop": 0.1}  # [m], [m/s], [m] sensor_noise half-widths
MAX_LATENCY_TICKS = 100
MAX_SEED = 2**63 - 1
MASS_SCALE_RANGE = (0.5, 2.0)  # model.mass_scale in (lo, hi]
MAX_TRUNK_COM_OFFSET = 0.1  # [m] each component
MAX_FRICTION = 5.0
RANDOM_LENGTH_RANGE = (1.0, 20.0)  # [m] terrain.length of a random terrain
RANDOM_MAX_RISE = 0.3  # [m]
RANDOM_RUN_RANGE = (0.05, 2.0)  # [m] min_run, max_run
NO_END = 2**63 - 1  # the k1 of an open-ended disturbance window
MAX_VALUE_CHARS = 200  # a value longer than this is cut in an error message
OUTPUT_FILES = ("summary.json", "recording.rrd", "loci.png")  # what a run writes in its --out folder


class ScenarioError(ValueError):
    """Bad scenario input; str() is the one-line message (line breaks in it are escaped)."""

    def __init__(self, message: str):
        super().__init__(message.replace("\n", "\\n").replace("\r", "\\r"))


def _finite(v) -> bool:
    """A finite int or float (an integer too large for a float is not)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _shown(value) -> str:
    """repr of a value for an error message, cut to MAX_VALUE_CHARS."""
    text = repr(value)
    return text if len(text) <= MAX_VALUE_CHARS else text[:MAX_VALUE_CHARS] + "..."


DISTURBANCE_KINDS = ("push", "zmp_offset", "zmp_noise", "sensor_noise", "latency")


@dataclass(frozen=True)
class Disturbance:
    """One [[disturbances]] entry; which fields matter depends on `kind` (see the README's scenario format)."""

    kind: str  # one of DISTURBANCE_KINDS
    start: float = 0.0  # [s]
    duration: float = math.inf  # [s]
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [N] push (impulse / duration for an impulse)
    offset: tuple[float, float] = (0.0, 0.0)  # [m] zmp_offset
    amplitude: tuple[float, float] = (0.0, 0.0)  # [m] zmp_noise
    seed: int | None = None  # zmp_noise, sensor_noise; None: the run's --seed
    impulse: tuple[float, float, float] | None = None  # [N s] push given as an impulse over `duration`
    body: str | None = None  # push: the body pushed (checked by the plant); None: the robot's base
    com: float = 0.0  # [m] sensor_noise: half-width of the uniform noise on the measured COM position
    com_velocity: float = 0.0  # [m/s] sensor_noise: on the measured COM velocity
    cop: float = 0.0  # [m] sensor_noise: on the measured centre of pressure
    latency_ticks: int = 0  # latency: the controller sees the plant's state this many ticks late

    def ticks(self, dt: float) -> tuple[int, int]:
        """The tick window [k0, k1) at tick length dt [s]: k0 = round(start / dt), at least one tick long;
        k1 is NO_END when the disturbance never ends. Integer ticks: a 0.1 s push at 1 ms lasts 100 ticks."""
        k0 = int(round(self.start / dt))
        if math.isinf(self.duration):
            return k0, NO_END
        return k0, k0 + max(1, int(round(self.duration / dt)))

    @property
    def push_force(self) -> tuple[float, float, float]:
        """[N] the force of a push while it lasts: `force`, or `impulse` / duration."""
        if self.impulse is not None:
            return tuple(i / self.duration for i in self.impulse)
        return self.force


@dataclass(frozen=True)
class ModelMismatch:
    """[model]: how the simulated full-body robot differs from the controller's model (defaults: not at all)."""

    mass_scale: float = 1.0  # every link's mass and inertia times this
    trunk_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] the trunk's COM moved (trunk frame)
    friction: float | None = None  # sliding friction of soles and terrain; None: the model's own


@dataclass(frozen=True)
class Initial:
    com: tuple[float, float, float] | None = None  # [m]
    left_foot: tuple[float, float, float] | None = None  # [m]
    right_foot: tuple[float, float, float] | None = None  # [m]
    mass: float | None = None  # [kg]


@dataclass(frozen=True)
class Walk:
    step_duration: float  # [s]
    swing_clearance: float | None = None  # [m] None: the robot profile's
    steps: tuple[Footstep, ...] | None = None
    goal: tuple[float, ...] | None = None  # [x, y] [m] or [x, y, yaw] [m, m, rad]
    tractor_mass: float = 1.0  # [kg]
    tractor_alpha: float = 2.0 / 3.0
    step_length: float | None = None  # [m] goal walks: the allocator's step on level ground (None: the profile's)


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    robot: str
    dt: float
    duration: float | None
    initial: Initial
    sole: SoleShape | None
    walk: Walk
    terrain: Terrain
    disturbances: tuple[Disturbance, ...] = field(default_factory=tuple)
    notes: str = ""
    model: ModelMismatch = ModelMismatch()
    planner: str = "foot_guided"  # the ZMP planner (`--planner` overrides it)

    @property
    def is_point_mass(self) -> bool:
        return not PROFILES[self.robot].is_full_body


# ---- typed readers ------------------------------------------------------------------------------------
class _Reader:
    """Reads one TOML table, knowing its dotted key prefix, and rejects what it does not consume."""

    def __init__(self, path: Path, table, prefix: str):
        self.path, self.prefix = path, prefix
        if not isinstance(table, dict):
            self.fail("", "must be a table", table)
        self.table = table
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, problem: str, value) -> None:
        where = self.key(name) if name else (self.prefix or "(top level)")
        raise ScenarioError(f"{self.path}: {where}: {problem} (got {_shown(value)})")

    def has(self, name: str) -> bool:
        return name in self.table

    def raw(self, name: str, default=None):
        self.used.add(name)
        return self.table.get(name, default)

    def number(self, name: str, default=None, *, positive=False, nonnegative=False, required=False,
               minimum=None, maximum=None, unit=""):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
            self.fail(name, "must be a finite number", v)
        if positive and not v > 0:
            self.fail(name, "must be > 0", v)
        if nonnegative and not v >= 0:
            self.fail(name, "must be >= 0", v)
        if minimum is not None and v < minimum:
            self.fail(name, f"must be >= {minimum:g}{unit}", v)
        if maximum is not None and v > maximum:
            self.fail(name, f"must be <= {maximum:g}{unit}", v)
        return float(v)

    def integer(self, name: str, *, minimum: int, required=True, default=None, maximum=None):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(name, "must be an integer", v)
        if v < minimum:
            self.fail(name, f"must be >= {minimum}", v)
        if maximum is not None and v > maximum:
            self.fail(name, f"must be <= {maximum}", v)
        return v

    def boolean(self, name: str, default: bool) -> bool:
        if name not in self.table:
            return default
        v = self.raw(name)
        if not isinstance(v, bool):
            self.fail(name, "must be true or false", v)
        return v

    def within(self, name: str, value, bound: float, unit: str = " m") -> None:
        """A number, or each component of a vector, within +-bound."""
        if isinstance(value, tuple):
            if any(abs(v) > bound for v in value):
                self.fail(name, f"each component must be within +-{bound:g}{unit}", list(value))
        elif abs(value) > bound:
            self.fail(name, f"must be within +-{bound:g}{unit}", value)

    def vector(self, name: str, length: int, default=None, *, required=False, nonnegative=False):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if (not isinstance(v, list) or len(v) != length
                or any(isinstance(e, bool) or not isinstance(e, (int, float)) or not _finite(e) for e in v)):
            self.fail(name, f"must be a list of {length} finite numbers", v)
        if nonnegative and any(e < 0 for e in v):
            self.fail(name, "must be >= 0 component-wise", v)
        return tuple(float(e) for e in v)

    def string(self, name: str, choices=None, default=None, *, required=False):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if not isinstance(v, str):
            self.fail(name, "must be a string", v)
        if choices is not None and v not in choices:
            self.fail(name, f"must be one of {', '.join(choices)}", v)
        return v

    def finish(self) -> None:
        for name in self.table:
            if name not in self.used:
                self.fail(name, "unknown key", self.table[name])


# ---- the loader ---------------------------------------------------------------------------------------
def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raises ScenarioError (one line) on any bad input."""
    path = Path(path)
    return parse(read_toml(path), path)


def read_toml(path: Path, what: str = "scenario") -> dict:
    """The tables of a TOML file (a scenario, or a sweep: `what`) of at most MAX_FILE_BYTES of UTF-8 text;
    raises ScenarioError with a line `PATH: problem (got ...)`."""
    try:
        info = path.stat()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read the file ({e.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ScenarioError(f"{path}: is a directory, not a {what} file (got {_shown(str(path))})")
    if not stat.S_ISREG(info.st_mode):  # a FIFO or a device could block or never end
        raise ScenarioError(f"{path}: is not a regular file (got {_shown(str(path))})")
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read the file ({e.strerror})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: is larger than {MAX_FILE_BYTES} bytes, too large for a {what} "
                            f"(got {info.st_size} bytes)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: is not UTF-8 text (a TOML file must be) "
                            f"(got byte 0x{raw[e.start]:02x} at offset {e.start})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark some editors write
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML (arrays or tables nested too deeply)") from None
    return data


def parse(data: dict, path: Path) -> Scenario:
    top = _Reader(path, data, "")
    name = top.string("name", default=path.stem)
    if not NAME_PATTERN.fullmatch(name):
        what = "name" if top.has("name") else "name (the file name, when no name is given)"
        top.fail(what, "must be one path component of letters, digits, '.', '_' and '-' starting with a letter "
                 "or digit, at most 64 characters", name)
    robot = top.string("robot", ROBOTS, required=True)
    point_mass = robot == "point-mass"
    dt = top.number("dt", FULL_BODY_DT if not point_mass else 0.001, positive=True)
    if point_mass and not POINT_MASS_DT[0] <= dt <= POINT_MASS_DT[1]:
        top.fail("dt", f"must be in [{POINT_MASS_DT[0]:g}, {POINT_MASS_DT[1]:g}] s on the point mass", dt)
    if not point_mass and dt != FULL_BODY_DT:
        top.fail("dt", f"must be {FULL_BODY_DT:g} s on a full-body robot (its MuJoCo model steps at "
                 f"{FULL_BODY_DT:g} s)", dt)
    duration = top.number("duration", None, positive=True, maximum=MAX_DURATION, unit=" s")
    if duration is not None and duration > run_length_limit(dt):
        top.fail("duration", f"must be <= {run_length_limit(dt):g} s at dt = {dt:g} s (at most {MAX_TICKS} "
                 f"ticks)", duration)
    notes = top.string("notes", default="")
    planner = top.string("planner", PLANNERS, default="foot_guided")
    model = _model(path, top.raw("model"), point_mass)

    initial = _initial(path, top.raw("initial", {}), point_mass)
    sole = _sole(path, top.raw("sole"), point_mass)
    terrain = _terrain(path, top.raw("terrain", {"kind": "flat"}))
    _check_step_count(path, top.table.get("walk"))
    walk = _walk(path, top.raw("walk"), robot)
    _check_walk(path, walk, top.table["walk"])
    _check_on_walkway(path, terrain, initial, walk)
    _check_feet_on_ground(path, terrain, initial)
    disturbances = _disturbances(path, top.raw("disturbances", []), point_mass, dt)
    top.finish()

    scenario = Scenario(path, name, robot, dt, duration, initial, sole, walk, terrain, disturbances, notes, model,
                        planner)
    if duration is None and walk.steps is not None:
        check_run_length(scenario, len(walk.steps))
    check_footsteps(scenario, scenario.sole)  # a full-body run repeats it with its model's sole
    return scenario


def run_length_limit(dt: float) -> float:
    """[s] the longest run at tick dt [s]: MAX_DURATION, and at most MAX_TICKS ticks."""
    return min(MAX_DURATION, MAX_TICKS * dt)


def check_run_length(sc: Scenario, n_steps: int) -> None:
    """A run without a duration lasts until its plan of n_steps is done; refuse a plan whose longest run (each
    step lengthened by the most the walker allows, as the loop preallocates) exceeds run_length_limit."""
    worst = n_steps * (sc.walk.step_duration + WalkParams.max_extension) + RUN_TAIL
    limit = run_length_limit(sc.dt)
    if worst > limit:
        key = "walk.steps" if sc.walk.steps is not None else "walk.goal"
        raise ScenarioError(f"{sc.path}: {key}: {n_steps} steps of {sc.walk.step_duration:g} s may last up to "
                            f"{worst:.0f} s (each step may be lengthened by {WalkParams.max_extension:g} s), "
                            f"more than the {limit:g} s a run may last at dt = {sc.dt:g} s "
                            f"(got {n_steps} steps)")


def path_arg(text: str) -> Path:
    """--out (an argparse type): a non-empty path (Path("") is the current folder, which nobody means)."""
    if not text:
        raise argparse.ArgumentTypeError("must not be empty (got '')")
    return Path(text)


def check_output_dir(out: Path, files: tuple[str, ...] = OUTPUT_FILES) -> None:
    """Create the output folder and make sure the run (or the sweep: its `files`) can write its files there;
    raises ScenarioError with a line `--out: problem (got PATH)`. Cheap: one mkdir, one stat per output file,
    one temporary file."""
    out = Path(out)
    shown = _shown(str(out))
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out: is a file, not a folder (got {shown})")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ScenarioError(f"--out: cannot create the folder: it exists and is not a folder (a dangling link?) "
                            f"(got {shown})") from None
    except OSError as e:
        raise ScenarioError(f"--out: cannot create the folder ({e.strerror}) (got {shown})") from None
    for name in files:
        target = out / name
        if target.is_dir():
            raise ScenarioError(f"--out: {name} there is a folder, the run cannot write that file (got {shown})")
        if target.exists() and not os.access(target, os.W_OK):
            raise ScenarioError(f"--out: {name} there cannot be overwritten (not writable) (got {shown})")
    try:
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as e:
        raise ScenarioError(f"--out: cannot write in the folder ({e.strerror}) (got {shown})") from None


def _check_step_count(path: Path, table) -> None:
    """Refuse a huge footstep list before it is read."""
    steps = table.get("steps") if isinstance(table, dict) else None
    if isinstance(steps, list) and len(steps) > MAX_STEPS:
        raise ScenarioError(f"{path}: walk.steps: must hold at most {MAX_STEPS} footsteps (got {len(steps)} footsteps)")


def _check_walk(path: Path, walk: Walk, table: dict) -> None:
    """Bounds on walk's numbers and points, so that no run becomes endless or leaves the world."""
    r = _Reader(path, table, "walk")
    lo, hi = STEP_DURATION_RANGE
    if not lo <= walk.step_duration <= hi:
        r.fail("step_duration", f"must be in [{lo:g}, {hi:g}] s", walk.step_duration)
    if walk.swing_clearance is not None and walk.swing_clearance > MAX_SWING_CLEARANCE:
        r.fail("swing_clearance", f"must be <= {MAX_SWING_CLEARANCE:g} m", walk.swing_clearance)
    if walk.tractor_mass > MAX_TRACTOR_MASS:
        r.fail("tractor_mass", f"must be <= {MAX_TRACTOR_MASS:g} kg", walk.tractor_mass)
    if walk.goal is not None:
        r.within("goal", walk.goal, WORLD_EXTENT)
    for i, step in enumerate(walk.steps or ()):
        xy = tuple(float(v) for v in step.p_world[:2])
        if any(abs(v) > WORLD_EXTENT for v in xy):
            raise ScenarioError(f"{path}: walk.steps[{i}].at: x and y must be within +-{WORLD_EXTENT:g} m "
                                f"(got {list(map(float, step.p_world))!r})")
        if abs(float(step.p_world[2])) > WORLD_EXTENT:
            raise ScenarioError(f"{path}: walk.steps[{i}].at: z must be within +-{WORLD_EXTENT:g} m "
                                f"(got {list(map(float, step.p_world))!r})")


def _check_on_walkway(path: Path, terrain: Terrain, initial: Initial, walk: Walk) -> None:
    """Feet, footsteps and goal within the terrain's width: beside it the MuJoCo geometry is bare floor while
    the profile (a function of x only) says otherwise. Flat ground is the floor everywhere."""
    if terrain.kind == "flat":
        return
    half = 0.5 * terrain.width
    points = [("initial.left_foot", initial.left_foot), ("initial.right_foot", initial.right_foot),
              ("walk.goal", walk.goal)]
    points += [(f"walk.steps[{i}].at", tuple(map(float, s.p_world))) for i, s in enumerate(walk.steps or ())]
    for key, p in points:
        if p is not None and abs(p[1]) > half:
            raise ScenarioError(f"{path}: {key}: y must be within the terrain width, +-{half:g} m "
                                f"(got {list(p)!r})")


def _check_feet_on_ground(path: Path, terrain: Terrain, initial: Initial) -> None:
    """The initial feet on the ground under them, as a landing point must be (a foot in the air or under the
    ground has no support to start from)."""
    for key, p in (("initial.left_foot", initial.left_foot), ("initial.right_foot", initial.right_foot)):
        if p is None:
            continue
        ground = float(terrain.height_at(p[0]))
        if abs(p[2] - ground) > LANDING_HEIGHT_TOLERANCE:
            raise ScenarioError(f"{path}: {key}: z must be the ground height {ground:.3f} m there (got {list(p)!r})")


def _model(path: Path, table, point_mass: bool) -> ModelMismatch:
    if table is None:
        return ModelMismatch()
    r = _Reader(path, table, "model")
    if point_mass:
        r.fail("", "is for full-body robots only (the point mass is its own model)", table)
    scale = r.number("mass_scale", 1.0)
    lo, hi = MASS_SCALE_RANGE
    if not lo < scale <= hi:
        r.fail("mass_scale", f"must be in ({lo:g}, {hi:g}]", scale)
    offset = r.vector("trunk_com_offset", 3, (0.0, 0.0, 0.0))
    r.within("trunk_com_offset", offset, MAX_TRUNK_COM_OFFSET)
    friction = r.number("friction", None, positive=True, maximum=MAX_FRICTION)
    r.finish()
    return ModelMismatch(scale, offset, friction)


def _initial(path: Path, table, point_mass: bool) -> Initial:
    r = _Reader(path, table, "initial")
    com = r.vector("com", 3, (0.0, 0.0, 0.3) if point_mass else None)
    left = r.vector("left_foot", 3, (0.0, 0.05, 0.0) if point_mass else None)
    right = r.vector("right_foot", 3, (0.0, -0.05, 0.0) if point_mass else None)
    for key, p in (("com", com), ("left_foot", left), ("right_foot", right)):
        if p is not None:
            r.within(key, p, WORLD_EXTENT)
    mass = r.number("mass", None, positive=True, maximum=MAX_MASS, unit=" kg")
    if mass is not None and not point_mass:
        r.fail("mass", "is for the point mass only (a full-body robot takes its mass from its model)", mass)
    if not point_mass and com is not None:
        r.fail("com", "is for the point mass only (a full-body robot starts on its standing pose)", list(com))
    r.finish()
    if point_mass:
        ground = max(left[2], right[2])
        if not com[2] - ground > 0.0:
            r.fail("com", "must be above the feet", list(com))
        if com[2] - ground > MAX_COM_HEIGHT:
            r.fail("com", f"must be at most {MAX_COM_HEIGHT:g} m above the feet", list(com))
        lean = min(math.hypot(com[0] - f[0], com[1] - f[1]) for f in (left, right))
        if lean > com[2] - ground:  # the plant's fall: leaning past 45 deg, at tick 0
            r.fail("com", f"must be at most its height above the feet ({com[2] - ground:g} m) from a foot "
                   f"horizontally (farther, it leans past 45 deg: a fall)", list(com))
    if left is not None and right is not None and not left[1] > right[1]:
        r.fail("left_foot", "must be to the left (larger y) of right_foot", list(left))
    return Initial(com, left, right, mass if mass is not None else (DEFAULT_MASS if point_mass else None))


def _sole(path: Path, table, point_mass: bool) -> SoleShape | None:
    if table is None:
        return DEFAULT_SOLE if point_mass else None
    r = _Reader(path, table, "sole")
    if not point_mass:
        r.fail("", "is for the point mass only (a full-body robot takes its soles from its model)", table)
    length = r.number("length", DEFAULT_SOLE.length, positive=True, minimum=MIN_SOLE, maximum=MAX_SOLE, unit=" m")
    width = r.number("width", DEFAULT_SOLE.width, positive=True, minimum=MIN_SOLE, maximum=MAX_SOLE, unit=" m")
    heel = r.number("heel_to_point", DEFAULT_SOLE.heel_to_point, nonnegative=True)
    if heel > length:
        r.fail("heel_to_point", f"must be within the sole length {length} m", heel)
    r.finish()
    return SoleShape(length, width, heel)


def _terrain(path: Path, table) -> Terrain:
    r = _Reader(path, table, "terrain")
    kind = r.string("kind", ("flat", "stairs", "blocks", "random"), default="flat")
    width = r.number("width", 2.0, positive=True, minimum=MIN_TERRAIN_SIZE, maximum=MAX_WIDTH, unit=" m")
    if kind == "stairs":
        start = r.number("start", required=True)
        r.within("start", start, TERRAIN_EXTENT)
        rise = r.number("rise", required=True)
        if not MIN_TERRAIN_SIZE <= abs(rise) <= 0.3:
            r.fail("rise", f"must be at least {MIN_TERRAIN_SIZE:g} m and at most 0.3 m in size", rise)
        run = r.number("run", required=True, positive=True, minimum=MIN_TERRAIN_SIZE, maximum=2 * TERRAIN_EXTENT,
                       unit=" m")
        count = r.integer("count", minimum=1, maximum=MAX_STAIRS)
        end = start + (count - 1) * run  # the last riser
        if abs(end) > TERRAIN_EXTENT:
            r.fail("count", f"{count} treads of {run:g} m from x = {start:g} m put the last riser at x = "
                   f"{end:g} m, beyond the terrain bound of +-{TERRAIN_EXTENT:g} m", count)
        r.finish()
        return Terrain("stairs", start=start, rise=rise, run=run, count=count, width=width)
    if kind == "blocks":
        raw = r.raw("blocks")
        if not isinstance(raw, list) or not raw:
            r.fail("blocks", "must be a non-empty list of { x = [x0, x1], height = h }", raw)
        if len(raw) > MAX_BLOCKS:
            raise ScenarioError(f"{path}: terrain.blocks: must hold at most {MAX_BLOCKS} blocks (got {len(raw)} blocks)")
        blocks = []
        for i, item in enumerate(raw):
            b = _Reader(path, item, f"terrain.blocks[{i}]")
            x0, x1 = b.vector("x", 2, required=True)
            if not x1 - x0 >= MIN_TERRAIN_SIZE - 1e-12:  # [0.5, 0.501] is 1 mm, though 0.501 - 0.5 < 0.001
                b.fail("x", f"must be [x0, x1] with x1 >= x0 + {MIN_TERRAIN_SIZE:g} m", [x0, x1])
            b.within("x", (x0, x1), TERRAIN_EXTENT)
            height = b.number("height", required=True, positive=True, minimum=MIN_TERRAIN_SIZE,
                              maximum=MAX_BLOCK_HEIGHT, unit=" m")
            b.finish()
            blocks.append(Block(x0, x1, height))
        r.finish()
        return Terrain("blocks", blocks=tuple(blocks), width=width)
    if kind == "random":
        seed = r.integer("seed", minimum=0, maximum=MAX_SEED)
        length = r.number("length", required=True)
        if not RANDOM_LENGTH_RANGE[0] <= length <= RANDOM_LENGTH_RANGE[1]:
            r.fail("length", f"must be in [{RANDOM_LENGTH_RANGE[0]:g}, {RANDOM_LENGTH_RANGE[1]:g}] m", length)
        start = r.number("start", 0.5)
        max_rise = r.number("max_rise", 0.05)
        if not RANDOM_MIN_RISE <= max_rise <= RANDOM_MAX_RISE:
            r.fail("max_rise", f"must be in [{RANDOM_MIN_RISE:g}, {RANDOM_MAX_RISE:g}] m", max_rise)
        min_run = r.number("min_run", 0.25)
        max_run = r.number("max_run", 0.40)
        for key, v in (("min_run", min_run), ("max_run", max_run)):
            if not RANDOM_RUN_RANGE[0] <= v <= RANDOM_RUN_RANGE[1]:
                r.fail(key, f"must be in [{RANDOM_RUN_RANGE[0]:g}, {RANDOM_RUN_RANGE[1]:g}] m", v)
        if min_run > max_run:
            r.fail("min_run", f"must be <= max_run = {max_run:g} m", min_run)
        up_down = r.boolean("up_down", True)
        r.finish()
        r.within("start", start, TERRAIN_EXTENT)
        terrain = random_terrain(seed, length, start, max_rise, min_run, max_run, up_down, width)
        end = terrain.segments[-1][1]
        if end > TERRAIN_EXTENT:
            r.fail("length", f"the walkway from x = {start:g} m ends at x = {end:.3f} m, beyond the terrain bound "
                   f"of +-{TERRAIN_EXTENT:g} m", length)
        return terrain
    r.finish()
    return Terrain("flat", width=width)


def _walk(path: Path, table, robot: str) -> Walk:
    if table is None:
        raise ScenarioError(f"{path}: walk: is required (got None)")
    r = _Reader(path, table, "walk")
    step_duration = r.number("step_duration", required=True, positive=True)
    clearance = r.number("swing_clearance", None, nonnegative=True)
    tractor_mass = r.number("tractor_mass", 1.0, positive=True)
    alpha = r.number("tractor_alpha", 2.0 / 3.0)
    if not 0.0 < alpha < 1.0:
        r.fail("tractor_alpha", "must be in (0, 1)", alpha)
    if r.has("steps") == r.has("goal"):
        r.fail("steps", "give exactly one of steps and goal", r.table.get("steps"))
    step_length = r.number("step_length", None, positive=True)
    if step_length is not None:
        longest = PROFILES[robot].steps.max_length
        if not r.has("goal"):
            r.fail("step_length", "is the online allocator's step: give walk.goal, not walk.steps", step_length)
        if step_length > longest:
            r.fail("step_length", f"must be <= {longest:g} m, the longest step of {robot} (models/{robot}.py)",
                   step_length)
    steps = goal = None
    if r.has("steps"):
        raw = r.raw("steps")
        if not isinstance(raw, list) or not raw:
            r.fail("steps", "must be a non-empty list of { foot = \"left\"|\"right\", at = [x, y, z], "
                            "yaw = rad (optional) }", raw)
        parsed = []
        for i, item in enumerate(raw):
            s = _Reader(path, item, f"walk.steps[{i}]")
            foot = s.string("foot", ("left", "right"), required=True)
            at = s.vector("at", 3, required=True)
            yaw = s.number("yaw", 0.0)
            if abs(yaw) > math.pi:
                s.fail("yaw", "must be within [-pi, pi] rad", yaw)
            s.finish()
            parsed.append(Footstep(Side(foot), np.array(at), yaw))
        steps = tuple(parsed)
    else:
        raw = r.table.get("goal")
        if isinstance(raw, list) and len(raw) not in (2, 3):
            r.fail("goal", "must be [x, y] or [x, y, yaw] (finite numbers; [m], [rad])", raw)
        goal = r.vector("goal", 3 if isinstance(raw, list) and len(raw) == 3 else 2, required=True)
        if len(goal) == 3 and abs(goal[2]) > math.pi:
            r.fail("goal", "the heading (third element) must be within [-pi, pi] rad", list(goal))
    r.finish()
    return Walk(step_duration, clearance, steps, goal, tractor_mass, alpha, step_length)


def _disturbances(path: Path, items, point_mass: bool, dt: float) -> tuple[Disturbance, ...]:
    if not isinstance(items, list):
        raise ScenarioError(f"{path}: disturbances: must be an array of tables [[disturbances]] (got {_shown(items)})")
    if len(items) > MAX_DISTURBANCES:
        raise ScenarioError(f"{path}: disturbances: must hold at most {MAX_DISTURBANCES} entries "
                            f"(got {len(items)} entries)")
    out, seen = [], set()
    for i, item in enumerate(items):
        r = _Reader(path, item, f"disturbances[{i}]")
        kind = r.string("kind", DISTURBANCE_KINDS, required=True)
        if kind in ("sensor_noise", "latency") and kind in seen:
            r.fail("kind", f"at most one {kind} disturbance", kind)
        seen.add(kind)
        out.append(_DISTURBANCE_READERS[kind](r, dt))
        r.finish()
    return tuple(out)


def _window(r: _Reader, required: bool) -> tuple[float, float]:
    """start, duration [s] of a disturbance; optional ones default to the whole run."""
    start = r.number("start", None if required else 0.0, required=required, nonnegative=True,
                     maximum=MAX_DURATION, unit=" s")
    duration = r.number("duration", None if required else math.inf, required=required, positive=True,
                        maximum=MAX_DURATION, unit=" s")
    return start, duration


def _push(r: _Reader, dt: float) -> Disturbance:
    start, duration = _window(r, required=True)
    if r.has("force") == r.has("impulse"):
        r.fail("force", "give exactly one of force [N] and impulse [N s]", r.table.get("force"))
    body = r.string("body", default=None)
    if body is not None and not body.strip():
        r.fail("body", "must be a non-empty body name", body)
    if r.has("force"):
        force = r.vector("force", 3, required=True)
        r.within("force", force, MAX_FORCE, " N")
        return Disturbance("push", start, duration, force=force, body=body)
    impulse = r.vector("impulse", 3, required=True)
    r.within("impulse", impulse, MAX_IMPULSE, " N s")
    ticks = duration / dt
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:  # else the delivered impulse is not the one given
        r.fail("duration", f"an impulse is delivered over whole ticks: must be a multiple of dt = {dt:g} s", duration)
    return Disturbance("push", start, duration, force=tuple(v / duration for v in impulse), impulse=impulse,
                       body=body)


def _zmp_offset(r: _Reader, dt: float) -> Disturbance:
    start, duration = _window(r, required=True)
    offset = r.vector("offset", 2, required=True)
    r.within("offset", offset, MAX_ZMP_DISTURBANCE)
    return Disturbance("zmp_offset", start, duration, offset=offset)


def _zmp_noise(r: _Reader, dt: float) -> Disturbance:
    start, duration = _window(r, required=False)
    amplitude = r.vector("amplitude", 2, required=True, nonnegative=True)
    r.within("amplitude", amplitude, MAX_ZMP_DISTURBANCE)
    seed = r.integer("seed", minimum=0, maximum=MAX_SEED, required=False)
    return Disturbance("zmp_noise", start, duration, amplitude=amplitude, seed=seed)


def _sensor_noise(r: _Reader, dt: float) -> Disturbance:
    start, duration = _window(r, required=False)
    units = {"com": " m", "com_velocity": " m/s", "cop": " m"}
    noise = {key: r.number(key, 0.0, nonnegative=True, maximum=MAX_NOISE[key], unit=units[key]) for key in units}
    if not any(noise.values()):
        r.fail("", "give a noise half-width > 0 in at least one of com, com_velocity, cop", r.table)
    seed = r.integer("seed", minimum=0, maximum=MAX_SEED, required=False)
    return Disturbance("sensor_noise", start, duration, seed=seed, **noise)


def _latency(r: _Reader, dt: float) -> Disturbance:
    ticks = r.integer("ticks", minimum=0, maximum=MAX_LATENCY_TICKS)
    return Disturbance("latency", latency_ticks=ticks)


_DISTURBANCE_READERS = {"push": _push, "zmp_offset": _zmp_offset, "zmp_noise": _zmp_noise,
                        "sensor_noise": _sensor_noise, "latency": _latency}


def check_footsteps(sc: Scenario, sole: SoleShape | None, start_feet: dict | None = None,
                    start_yaws: dict | None = None) -> None:
    """Impossible footsteps: off the ground height, across a terrain edge (the sole turned by the step's yaw),
    beyond the robot's reach from the pivot foot, above or below it by more than the robot's rise / drop limit,
    turned more than the robot's yaw limit from the pivot foot, landing on the other sole, or crossing to the
    wrong side of it (in the pivot foot's frame, at the landing or on the straight line from the takeoff).
    `start_feet` {Side: (3,)} and `start_yaws` {Side: rad} default to the scenario's initial feet, facing +x; a
    full-body run calls this again with its model's sole and standing feet."""
    if sc.walk.steps is None:
        return
    from controller.footsteps import stance_violation, yaw_limit
    from controller.support import sole_x_extent
    from controller.types import wrap_angle
    limits = PROFILES[sc.robot].steps
    feet = dict(start_feet) if start_feet is not None else {Side.LEFT: sc.initial.left_foot,
                                                            Side.RIGHT: sc.initial.right_foot}
    yaws = dict(start_yaws) if start_yaws is not None else {Side.LEFT: 0.0, Side.RIGHT: 0.0}
    max_len = max_step_length(sc.robot)
    for i, step in enumerate(sc.walk.steps):
        key = f"walk.steps[{i}].at"
        at = step.p_world
        got = f"(got {list(map(float, at))!r}" + (f", yaw {step.yaw!r})" if step.yaw != 0.0 else ")")
        ground = float(sc.terrain.height_at(at[0]))
        if abs(at[2] - ground) > LANDING_HEIGHT_TOLERANCE:
            raise ScenarioError(f"{sc.path}: {key}: z must be the ground height {ground:.3f} m there {got}")
        if sole is not None:
            lo, hi = sc.terrain.tread_bounds(at[0])
            behind, ahead = sole_x_extent(sole, step.yaw)
            if at[0] - behind < lo or at[0] + ahead > hi:
                raise ScenarioError(f"{sc.path}: {key}: the sole crosses a terrain edge "
                                    f"(tread spans x {lo:.3f} .. {hi:.3f} m) {got}")
        pivot = feet[step.side.other]
        if pivot is not None:
            dist = float(np.linalg.norm(at[:2] - np.asarray(pivot)[:2]))
            if dist > max_len:
                raise ScenarioError(f"{sc.path}: {key}: {dist:.3f} m from the pivot foot, beyond the "
                                    f"{sc.robot} limit of {max_len} m {got}")
            dz = ground - float(sc.terrain.height_at(pivot[0]))  # the ground's, as the allocator counts it
            if not limits.height_change_ok(dz):
                raise ScenarioError(f"{sc.path}: {key}: {limits.height_excess(dz, sc.robot)} {got}")
            yaw_pivot = yaws[step.side.other]
            turn = wrap_angle(step.yaw - yaw_pivot)
            mine_from = feet[step.side]
            moved = math.inf if mine_from is None else float(np.linalg.norm(at[:2] - np.asarray(mine_from)[:2]))
            max_yaw = yaw_limit(limits, moved)
            if abs(turn) > max_yaw + 1e-9:
                in_place = " in place" if max_yaw != limits.max_yaw else ""
                raise ScenarioError(f"{sc.path}: walk.steps[{i}].yaw: turns {turn:.3f} rad from the pivot foot, "
                                    f"beyond the {sc.robot} limit of {max_yaw:.3f} rad{in_place} {got}")
            if sole is not None:
                other = SupportRegion.of_soles(sole, [np.asarray(pivot)], [yaw_pivot])
                mine = SupportRegion.of_soles(sole, [at], [step.yaw])
                if any(other.contains(c, margin=1e-6) for c in sole.corners_xy(at, step.yaw)) or any(
                        mine.contains(c, margin=1e-6) for c in sole.corners_xy(np.asarray(pivot), yaw_pivot)):
                    raise ScenarioError(f"{sc.path}: {key}: the sole would overlap the other foot's sole {got}")
                why = stance_violation(sole, step.side, np.asarray(pivot), yaw_pivot,
                                       np.asarray(mine_from if mine_from is not None else at), yaws[step.side],
                                       at, step.yaw, max_yaw, limits.lateral_gap)
                if why is not None:
                    raise ScenarioError(f"{sc.path}: {key}: {why} {got}")
        feet[step.side] = tuple(at)
        yaws[step.side] = step.yaw
