"""Scenario files (TOML, SI units) loaded into frozen dataclasses; every error names the file, the key, the value.

The format is the core issue's contract (see README.md, "Scenario format"). Unknown keys, wrong types and
impossible values raise `ScenarioError` with one line: `FILE: KEY: what is wrong (got VALUE)`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.support import Side, SoleShape, SupportRegion
from controller.types import Footstep
from models.robots import ROBOTS as ROBOT_SPECS
from models.terrain import Block, Terrain

FULL_BODY = tuple(ROBOT_SPECS)  # every robot of models.robots.ROBOTS
ROBOTS = ("point-mass",) + FULL_BODY
DEFAULT_SOLE = SoleShape(0.09, 0.06, 0.04)
DEFAULT_MASS = 6.0  # [kg] point mass, only used to turn pushes into accelerations
MAX_STEP_LENGTH = {"point-mass": 1.0, "talos": 0.45, "g1": 0.35}  # [m] pivot foot to landing point
DEFAULT_MAX_STEP_LENGTH = 0.4  # [m] for a robot not listed above


def max_step_length(robot: str) -> float:
    """[m] the farthest a landing point may be from the pivot foot for this robot kind."""
    return MAX_STEP_LENGTH.get(robot, DEFAULT_MAX_STEP_LENGTH)
LANDING_HEIGHT_TOLERANCE = 1e-3  # [m] a landing point's z against the ground under it


class ScenarioError(ValueError):
    """Bad scenario input; str() is the one-line message."""


@dataclass(frozen=True)
class Disturbance:
    kind: str  # "push" | "zmp_offset" | "zmp_noise"
    start: float = 0.0  # [s]
    duration: float = math.inf  # [s]
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [N] push
    offset: tuple[float, float] = (0.0, 0.0)  # [m] zmp_offset
    amplitude: tuple[float, float] = (0.0, 0.0)  # [m] zmp_noise
    seed: int | None = None  # zmp_noise; None: the run's --seed

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class Initial:
    com: tuple[float, float, float] | None = None  # [m]
    left_foot: tuple[float, float, float] | None = None  # [m]
    right_foot: tuple[float, float, float] | None = None  # [m]
    mass: float | None = None  # [kg]


@dataclass(frozen=True)
class Walk:
    step_duration: float  # [s]
    swing_clearance: float = 0.02  # [m]
    steps: tuple[Footstep, ...] | None = None
    goal: tuple[float, ...] | None = None  # [x, y] [m] or [x, y, yaw] [m, m, rad]
    tractor_mass: float = 1.0  # [kg]
    tractor_alpha: float = 2.0 / 3.0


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

    @property
    def is_point_mass(self) -> bool:
        return self.robot == "point-mass"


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
        raise ScenarioError(f"{self.path}: {where}: {problem} (got {value!r})")

    def has(self, name: str) -> bool:
        return name in self.table

    def raw(self, name: str, default=None):
        self.used.add(name)
        return self.table.get(name, default)

    def number(self, name: str, default=None, *, positive=False, nonnegative=False, required=False):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(name, "must be a finite number", v)
        if positive and not v > 0:
            self.fail(name, "must be > 0", v)
        if nonnegative and not v >= 0:
            self.fail(name, "must be >= 0", v)
        return float(v)

    def integer(self, name: str, *, minimum: int, required=True, default=None):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(name, "must be an integer", v)
        if v < minimum:
            self.fail(name, f"must be >= {minimum}", v)
        return v

    def vector(self, name: str, length: int, default=None, *, required=False, nonnegative=False):
        if name not in self.table:
            if required:
                self.fail(name, "is required", None)
            return default
        v = self.raw(name)
        if (not isinstance(v, list) or len(v) != length
                or any(isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e) for e in v)):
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
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read the file ({e.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    return parse(data, path)


def parse(data: dict, path: Path) -> Scenario:
    top = _Reader(path, data, "")
    name = top.string("name", default=path.stem)
    robot = top.string("robot", ROBOTS, required=True)
    dt = top.number("dt", 0.001, positive=True)
    if dt > 0.01:
        top.fail("dt", "must be <= 0.01 s (the controller is a 1 kHz-class loop)", dt)
    duration = top.number("duration", None, positive=True)
    notes = top.string("notes", default="")
    point_mass = robot == "point-mass"

    initial = _initial(path, top.raw("initial", {}), point_mass)
    sole = _sole(path, top.raw("sole"), point_mass)
    terrain = _terrain(path, top.raw("terrain", {"kind": "flat"}))
    walk = _walk(path, top.raw("walk"), robot)
    disturbances = _disturbances(path, top.raw("disturbances", []), point_mass)
    top.finish()

    scenario = Scenario(path, name, robot, dt, duration, initial, sole, walk, terrain, disturbances, notes)
    check_footsteps(scenario, scenario.sole)  # a full-body run repeats it with its model's sole
    return scenario


def _initial(path: Path, table, point_mass: bool) -> Initial:
    r = _Reader(path, table, "initial")
    com = r.vector("com", 3, (0.0, 0.0, 0.3) if point_mass else None)
    left = r.vector("left_foot", 3, (0.0, 0.05, 0.0) if point_mass else None)
    right = r.vector("right_foot", 3, (0.0, -0.05, 0.0) if point_mass else None)
    mass = r.number("mass", None, positive=True)
    if mass is not None and not point_mass:
        r.fail("mass", "is for the point mass only (a full-body robot takes its mass from its model)", mass)
    if not point_mass and com is not None:
        r.fail("com", "is for the point mass only (a full-body robot starts on its standing pose)", list(com))
    r.finish()
    if point_mass:
        ground = max(left[2], right[2])
        if not com[2] - ground > 0.0:
            r.fail("com", "must be above the feet", list(com))
    if left is not None and right is not None and not left[1] > right[1]:
        r.fail("left_foot", "must be to the left (larger y) of right_foot", list(left))
    return Initial(com, left, right, mass if mass is not None else (DEFAULT_MASS if point_mass else None))


def _sole(path: Path, table, point_mass: bool) -> SoleShape | None:
    if table is None:
        return DEFAULT_SOLE if point_mass else None
    r = _Reader(path, table, "sole")
    if not point_mass:
        r.fail("", "is for the point mass only (a full-body robot takes its soles from its model)", table)
    length = r.number("length", DEFAULT_SOLE.length, positive=True)
    width = r.number("width", DEFAULT_SOLE.width, positive=True)
    heel = r.number("heel_to_point", DEFAULT_SOLE.heel_to_point, nonnegative=True)
    if heel > length:
        r.fail("heel_to_point", f"must be within the sole length {length} m", heel)
    r.finish()
    return SoleShape(length, width, heel)


def _terrain(path: Path, table) -> Terrain:
    r = _Reader(path, table, "terrain")
    kind = r.string("kind", ("flat", "stairs", "blocks"), default="flat")
    width = r.number("width", 2.0, positive=True)
    if kind == "stairs":
        start = r.number("start", required=True)
        rise = r.number("rise", required=True)
        if rise == 0.0 or abs(rise) > 0.3:
            r.fail("rise", "must be non-zero and at most 0.3 m in size", rise)
        run = r.number("run", required=True, positive=True)
        count = r.integer("count", minimum=1)
        r.finish()
        return Terrain("stairs", start=start, rise=rise, run=run, count=count, width=width)
    if kind == "blocks":
        raw = r.raw("blocks")
        if not isinstance(raw, list) or not raw:
            r.fail("blocks", "must be a non-empty list of { x = [x0, x1], height = h }", raw)
        blocks = []
        for i, item in enumerate(raw):
            b = _Reader(path, item, f"terrain.blocks[{i}]")
            x0, x1 = b.vector("x", 2, required=True)
            if not x1 > x0:
                b.fail("x", "must be [x0, x1] with x1 > x0", [x0, x1])
            height = b.number("height", required=True, positive=True)
            b.finish()
            blocks.append(Block(x0, x1, height))
        r.finish()
        return Terrain("blocks", blocks=tuple(blocks), width=width)
    r.finish()
    return Terrain("flat", width=width)


def _walk(path: Path, table, robot: str) -> Walk:
    if table is None:
        raise ScenarioError(f"{path}: walk: is required (got None)")
    r = _Reader(path, table, "walk")
    step_duration = r.number("step_duration", required=True, positive=True)
    clearance = r.number("swing_clearance", 0.02, nonnegative=True)
    tractor_mass = r.number("tractor_mass", 1.0, positive=True)
    alpha = r.number("tractor_alpha", 2.0 / 3.0)
    if not 0.0 < alpha < 1.0:
        r.fail("tractor_alpha", "must be in (0, 1)", alpha)
    if r.has("steps") == r.has("goal"):
        r.fail("steps", "give exactly one of steps and goal", r.table.get("steps"))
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
    return Walk(step_duration, clearance, steps, goal, tractor_mass, alpha)


def _disturbances(path: Path, items, point_mass: bool) -> tuple[Disturbance, ...]:
    if not isinstance(items, list):
        raise ScenarioError(f"{path}: disturbances: must be an array of tables [[disturbances]] (got {items!r})")
    out = []
    for i, item in enumerate(items):
        r = _Reader(path, item, f"disturbances[{i}]")
        kind = r.string("kind", ("push", "zmp_offset", "zmp_noise"), required=True)
        if kind != "push" and not point_mass:
            r.fail("kind", "is for the point mass only (a full-body robot takes pushes)", kind)
        if kind == "zmp_noise":
            start = r.number("start", 0.0, nonnegative=True)
            duration = r.number("duration", math.inf, positive=True)
            amplitude = r.vector("amplitude", 2, required=True, nonnegative=True)
            seed = r.integer("seed", minimum=0, required=False)
            r.finish()
            out.append(Disturbance(kind, start, duration, amplitude=amplitude, seed=seed))
            continue
        start = r.number("start", required=True, nonnegative=True)
        duration = r.number("duration", required=True, positive=True)
        if kind == "push":
            force = r.vector("force", 3, required=True)
            r.finish()
            out.append(Disturbance(kind, start, duration, force=force))
        else:
            offset = r.vector("offset", 2, required=True)
            r.finish()
            out.append(Disturbance(kind, start, duration, offset=offset))
    return tuple(out)


def check_footsteps(sc: Scenario, sole: SoleShape | None, start_feet: dict | None = None,
                    start_yaws: dict | None = None) -> None:
    """Impossible footsteps: off the ground height, across a terrain edge (the sole turned by the step's yaw),
    beyond the robot's reach from the pivot foot, turned more than the robot's yaw limit from the pivot foot,
    landing on the other sole, or crossing to the wrong side of it (in the pivot foot's frame, at the landing
    or on the straight line from the takeoff). `start_feet` {Side: (3,)} and `start_yaws` {Side: rad} default
    to the scenario's initial feet, facing +x; a full-body run calls this again with its model's sole and
    standing feet."""
    if sc.walk.steps is None:
        return
    from controller.footsteps import StepLimits, stance_violation, yaw_limit
    from controller.support import sole_x_extent
    from controller.types import wrap_angle
    from tools.run import STEP_LIMITS  # here: tools.run imports this module

    limits = StepLimits(**STEP_LIMITS.get(sc.robot, {}))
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
