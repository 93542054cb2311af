"""`footguided sweep`: one scenario run over a grid (or random draws) of its keys, on a process pool or on Ray.

A sweep file (TOML) names a base scenario and axes over its keys:

    name = "talos-lateral-push"       # optional; default: the file's stem
    base = "../talos_flat.toml"      # scenario file, relative to the sweep file
    seed = 0                          # optional; the per-run seeds derive from it
    samples = 0                       # 0: the full grid of the `values` axes; N > 0: N random draws
    [[axes]]
    key = "disturbances.0.force.1"    # dotted path into the scenario; numbers index lists
    values = [-30.0, 30.0]            # grid; with samples > 0: range = [lo, hi] (uniform) | choices = [...]

Key paths: every segment but the last must exist in the base file (a table key, or a list index within the
list); the last may name a key the base omits (say `duration`), and the scenario loader then decides whether
it is a scenario key. Every run's scenario is built and validated before the first run starts.

Determinism: the grid is expanded in axis order, the last axis varying fastest; random draws come from
`SeedSequence(seed, spawn_key=(0,))`, run i's seed from `SeedSequence(seed, spawn_key=(1, i))`. Run ids are
`r0000`, `r0001`, ... in that order, and results.csv is sorted by run id: the same sweep and seed give the same
file (the wall_time column aside) whatever the backend, the worker count or the order runs finish in.

Outputs in --out DIR: results.csv (one row per finished run), runs/<run>/{run.json, summary.json} (plus
recording.rrd and loci.png with --recordings), sweep.json (the expanded plan, checked by --resume), report.md
and its figures. Exit codes: 0 every run has a row, 1 some run raised (its row has `error`), 2 bad input,
130 interrupted (Ctrl-C / SIGTERM: pending runs are cancelled, finished rows kept; --resume finishes, and
also reruns the runs lost to a worker process that died).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import itertools
import json
import math
import os
import re
import shlex
import signal
import socket
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tools.scenario import MAX_VALUE_CHARS, ScenarioError, _shown, check_output_dir, parse, path_arg, read_toml

SWEEP_KEYS = ("name", "base", "seed", "samples", "axes")
AXIS_KEYS = ("key", "values", "range", "choices")
RESULT_COLUMNS = ("seed", "exit", "completed", "fell", "fall_reason", "steps_landed", "steps_planned",
                  "max_cp_error", "cp_target_p95", "cp_target_scheduled_p95", "ss_zmp_mean", "ss_zmp_p95",
                  "ss_zmp_feasible_p95", "zmp_saturated_share", "edge_contacts", "wall_time", "error")
TIMING_COLUMNS = ("wall_time",)
_SEGMENT = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*|[0-9]+")
# Bounds checked before any run is built (the shipped sweeps: at most 5 axes, 100 values, 100 runs).
MAX_RUNS = 100_000  # runs of one sweep: each is validated (~1 ms) and held in memory before the first starts
MAX_AXES = 32
MAX_AXIS_VALUES = 1000  # values or choices of one axis (the repeat check compares every pair)
MAX_WORKERS = 1024  # --workers (a process pool's semaphore overflows near 2**31)
OUTPUT_FILES = ("sweep.json", "results.csv", "report.md", "success_rate.png", "survival_map.png")  # in DIR, runs/ aside
RAY_PROBE_TIMEOUT = 5.0  # [s] to open a TCP connection to a --ray cluster address (ray.init retries for minutes)


class SweepError(ScenarioError):
    """Bad sweep input; str() is the one-line message (a ScenarioError, so the CLI prints it and exits 2)."""


@dataclass(frozen=True)
class Axis:
    key: str  # as written, e.g. "disturbances.0.force.1"
    path: tuple  # str (table key) and int (list index) segments
    values: tuple | None = None  # grid
    range: tuple[float, float] | None = None  # uniform draws
    choices: tuple | None = None  # uniform choice

    @property
    def kind(self) -> str:
        return "values" if self.values is not None else ("range" if self.range is not None else "choices")

    @property
    def numeric(self) -> bool:
        """True when every value the axis can take is a number (not a bool)."""
        if self.range is not None:
            return True
        vals = self.values if self.values is not None else self.choices
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    base_path: Path
    base: dict  # the base scenario's TOML tables
    seed: int
    samples: int
    axes: tuple[Axis, ...]


@dataclass(frozen=True)
class Run:
    id: str  # "r0007"
    index: int
    seed: int
    values: tuple  # one per axis
    data: dict  # the scenario's tables with the axis values set


# ---- reading a sweep file -----------------------------------------------------------------------------
def _fail(path: Path, key: str, problem: str, value) -> None:
    raise SweepError(f"{path}: {key}: {problem} (got {_shown(value)})")


def split_key(key: str) -> tuple:
    """'disturbances.0.force.1' -> ('disturbances', 0, 'force', 1); ValueError when it is no dotted path."""
    parts = key.split(".")
    if not key or any(_SEGMENT.fullmatch(p) is None for p in parts):
        raise ValueError(key)
    return tuple(int(p) if p.isdigit() else p for p in parts)


def _dotted(path: tuple) -> str:
    return ".".join(str(p) for p in path)


def _describe(v) -> str:
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    return type(v).__name__


def check_path(base: dict, path: tuple) -> str | None:
    """Why `path` is not a settable place in `base` (None when it is): every segment but the last must
    exist; the last is a list index within its list or any key of a table."""
    node = base
    for depth, seg in enumerate(path):
        here = _dotted(path[:depth]) or "(top level)"
        last = depth == len(path) - 1
        if isinstance(node, dict):
            if isinstance(seg, int):
                return f"{here} is a table: name a key, not the index {seg}"
            if seg not in node:
                return None if last else f"{_dotted(path[:depth + 1])} is not in the base scenario"
            node = node[seg]
        elif isinstance(node, list):
            if not isinstance(seg, int):
                return f"{here} is a list: index it with a number, not {seg!r}"
            if seg >= len(node):
                return f"{here} has {len(node)} item{'s' if len(node) != 1 else ''}, no index {seg}"
            node = node[seg]
        else:
            return f"{here} is {_describe(node)}, not a table or a list"
    return None


def set_path(data: dict, path: tuple, value) -> None:
    """Set data[path] = value in place (the path was checked with check_path)."""
    node = data
    for seg in path[:-1]:
        node = node[seg]
    node[path[-1]] = copy.deepcopy(value)


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file and its base scenario; raises SweepError (one line)."""
    path = Path(path)
    try:
        data = read_toml(path, "sweep")
    except ScenarioError as e:
        raise SweepError(str(e)) from None
    for k in data:
        if k not in SWEEP_KEYS:
            _fail(path, k, "unknown key", data[k])
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        _fail(path, "name", "must be a non-empty string", name)
    if "base" not in data:
        _fail(path, "base", "is required", None)
    base_rel = data["base"]
    if not isinstance(base_rel, str):
        _fail(path, "base", "must be a string (a scenario file relative to the sweep file)", base_rel)
    if "\0" in base_rel:  # no file name holds one (the file system call would raise)
        _fail(path, "base", "must be a file name without NUL characters", base_rel)
    base_path = path.parent / base_rel
    try:
        base = read_toml(base_path)
    except ScenarioError as e:
        _fail(path, "base", str(e), base_rel)
    try:
        parse(copy.deepcopy(base), base_path)
    except ScenarioError as e:
        _fail(path, "base", f"the base scenario is rejected: {e}", base_rel)
    seed, samples = data.get("seed", 0), data.get("samples", 0)
    for k, v in (("seed", seed), ("samples", samples)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            _fail(path, k, "must be an integer >= 0", v)
    if samples > MAX_RUNS:
        _fail(path, "samples", f"must be <= {MAX_RUNS} (the most runs of one sweep)", samples)
    raw_axes = data.get("axes")
    if not isinstance(raw_axes, list) or not raw_axes or not all(isinstance(a, dict) for a in raw_axes):
        _fail(path, "axes", "must be a non-empty array of tables [[axes]]", raw_axes)
    if len(raw_axes) > MAX_AXES:
        raise SweepError(f"{path}: axes: must hold at most {MAX_AXES} axes (got {len(raw_axes)} axes)")
    axes = tuple(_axis(path, i, a, base, base_path, samples) for i, a in enumerate(raw_axes))
    for i, a in enumerate(axes):
        for j in range(i):
            if axes[j].path == a.path:
                _fail(path, f"axes[{i}].key", f"repeats axes[{j}].key", a.key)
            short, long = sorted((axes[j].path, a.path), key=len)
            if long[:len(short)] == short:  # setting the longer would reach into the shorter's replacement
                _fail(path, f"axes[{i}].key", f"overlaps axes[{j}].key = {axes[j].key!r}: one is a part of the "
                      f"other", a.key)
    runs = samples if samples > 0 else math.prod(len(a.values) for a in axes)
    if runs > MAX_RUNS:
        _fail(path, "axes", f"the grid has {runs} runs (the product of the axes' numbers of values), more than "
              f"the {MAX_RUNS} of one sweep", [len(a.values) for a in axes])
    sweep = Sweep(path, name, base_path, base, seed, samples, axes)
    _check_axis_values(sweep)
    return sweep


def _axis(path: Path, i: int, table: dict, base: dict, base_path: Path, samples: int) -> Axis:
    where = f"axes[{i}]"
    for k in table:
        if k not in AXIS_KEYS:
            _fail(path, f"{where}.{k}", "unknown key", table[k])
    if "key" not in table:
        _fail(path, f"{where}.key", "is required", None)
    key = table["key"]
    try:
        if not isinstance(key, str):
            raise ValueError(key)
        segments = split_key(key)
    except ValueError:
        _fail(path, f"{where}.key", 'must be a dotted path like "walk.step_duration" or "disturbances.0.force.1"',
              key)
    if len(key) > MAX_VALUE_CHARS:  # no scenario key is this long, and the messages quote it whole
        _fail(path, f"{where}.key", f"must be at most {MAX_VALUE_CHARS} characters", key)
    why = check_path(base, segments)
    if why is not None:
        _fail(path, f"{where}.key", f"not in the scenario {base_path}: {why}", key)
    given = [k for k in ("values", "range", "choices") if k in table]
    if len(given) != 1:
        _fail(path, where, "give exactly one of values, range, choices", sorted(table))
    kind = given[0]
    raw = table[kind]
    if samples == 0 and kind != "values":
        _fail(path, f"{where}.{kind}", "is for random draws (samples > 0); the grid (samples = 0) takes values",
              raw)
    if samples > 0 and kind == "values":
        _fail(path, f"{where}.values", "is for the grid (samples = 0); with samples > 0 give range or choices",
              raw)
    if kind == "range":
        if (not isinstance(raw, list) or len(raw) != 2
                or any(isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e) for e in raw)
                or not raw[0] < raw[1]):
            _fail(path, f"{where}.range", "must be [lo, hi], finite numbers with lo < hi", raw)
        return Axis(key, segments, range=(float(raw[0]), float(raw[1])))
    if not isinstance(raw, list) or not raw:
        _fail(path, f"{where}.{kind}", "must be a non-empty list", raw)
    if len(raw) > MAX_AXIS_VALUES:
        raise SweepError(f"{path}: {where}.{kind}: must hold at most {MAX_AXIS_VALUES} values (got {len(raw)} values)")
    for j, v in enumerate(raw):
        if any(type(u) is type(v) and u == v for u in raw[:j]):
            _fail(path, f"{where}.{kind}", f"repeats {_shown(v)}", raw)
    return Axis(key, segments, **{kind: tuple(raw)})


def _check_axis_values(sweep: Sweep) -> None:
    """Each axis value alone on the base scenario (range: its two ends), so that an error names the axis."""
    for i, a in enumerate(sweep.axes):
        for v in (a.values or a.choices or a.range):
            data = copy.deepcopy(sweep.base)
            set_path(data, a.path, v)
            try:
                parse(data, sweep.base_path)
            except ScenarioError as e:
                raise SweepError(f"{sweep.path}: axes[{i}].{a.kind}: {a.key} = {_shown(v)} is rejected: {e}") from None


# ---- expansion ----------------------------------------------------------------------------------------
def run_seed(sweep_seed: int, index: int) -> int:
    """The seed of run `index`: 32 bits of SeedSequence(sweep_seed, spawn_key=(1, index))."""
    return int(np.random.SeedSequence(sweep_seed, spawn_key=(1, index)).generate_state(1, np.uint32)[0])


def axis_points(sweep: Sweep) -> list[tuple]:
    """The axis values of every run, in run order."""
    if sweep.samples == 0:
        return list(itertools.product(*(a.values for a in sweep.axes)))
    rng = np.random.default_rng(np.random.SeedSequence(sweep.seed, spawn_key=(0,)))
    points = []
    for _ in range(sweep.samples):
        point = []
        for a in sweep.axes:
            if a.range is not None:
                point.append(float(rng.uniform(*a.range)))
            else:
                point.append(a.choices[int(rng.integers(len(a.choices)))])
        points.append(tuple(point))
    return points


def run_id(index: int, count: int) -> str:
    return f"r{index:0{max(4, len(str(count - 1)))}d}"


def expand(sweep: Sweep) -> list[Run]:
    """Every run of the sweep, each scenario validated; SweepError names the run and its values."""
    points = axis_points(sweep)
    runs = []
    for index, values in enumerate(points):
        data = copy.deepcopy(sweep.base)
        for a, v in zip(sweep.axes, values):
            set_path(data, a.path, v)
        rid = run_id(index, len(points))
        try:
            parse(data, sweep.base_path)
        except ScenarioError as e:
            settings = ", ".join(f"{a.key} = {_shown(v)}" for a, v in zip(sweep.axes, values))
            raise SweepError(f"{sweep.path}: run {rid} ({settings}) is rejected: {e}") from None
        runs.append(Run(rid, index, run_seed(sweep.seed, index), values, data))
    return runs


# ---- one run (in a worker) ----------------------------------------------------------------------------
def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: the driver alone decides what to cancel.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("MPLBACKEND", "Agg")


def run_one(task: dict) -> dict:
    """Run one scenario; returns {"row": result columns, "summary": summary.json or None}. Never raises:
    bad input becomes exit 2, any other exception exit 1, both with `error` set."""
    import tempfile

    os.environ.setdefault("MPLBACKEND", "Agg")
    from tools.execute import BadInput, execute

    wall0 = time.perf_counter()
    row = {"seed": task["seed"], "exit": None, "error": None}
    summary = None
    try:
        sc = parse(task["data"], Path(task["base"]))
        if task["out"] is not None:
            _, summary = execute(sc, Path(task["out"]), seed=task["seed"], recording=True, quiet=True, signals=False)
        else:
            with tempfile.TemporaryDirectory(prefix="footguided-sweep-") as tmp:
                _, summary = execute(sc, Path(tmp), seed=task["seed"], recording=False, quiet=True, signals=False)
        row.update(summary_columns(summary))
        row["exit"] = 0 if summary["completed"] else 1
    except (ScenarioError, BadInput) as e:
        row.update(exit=2, error=str(e))
    except (Exception, SystemExit) as e:  # a crashing run is a row, never a lost sweep
        row.update(exit=1, error=f"{type(e).__name__}: {e}".splitlines()[0])
    row["wall_time"] = round(time.perf_counter() - wall0, 3)
    return {"row": row, "summary": summary}


def summary_columns(s: dict) -> dict:
    """The results.csv columns taken from a summary.json (full-body-only entries are None on the point mass)."""
    tracking = s.get("zmp_tracking") or {}
    ss = tracking.get("single_support") or {}
    return {"completed": s["completed"], "fell": s["fell"], "fall_reason": s["fall_reason"],
            "steps_landed": s["steps_landed"], "steps_planned": s["steps_planned"],
            "max_cp_error": s["max_cp_error"],
            "cp_target_p95": (s.get("cp_target_error") or {}).get("p95"),
            "cp_target_scheduled_p95": (s.get("cp_target_error_scheduled") or {}).get("p95"),
            "ss_zmp_mean": ss.get("mean"), "ss_zmp_p95": ss.get("p95"),
            "ss_zmp_feasible_p95": (tracking.get("single_support_feasible") or {}).get("p95"),
            "zmp_saturated_share": s.get("zmp_saturated_share"), "edge_contacts": s.get("edge_contacts")}


def _lost_row(seed: int, e: BaseException) -> dict:
    """The row of a run whose worker died or whose result never came back. A worker killed by a crash in
    native code breaks the whole pool, so every run still pending gets such a row: `lost` marks them for
    --resume to run again."""
    row = {c: None for c in RESULT_COLUMNS}
    row.update(seed=seed, exit=1, error=f"{type(e).__name__}: {e}".splitlines()[0] or type(e).__name__,
               lost=True)
    return row


# ---- backends: each yields (task, result) as runs finish ----------------------------------------------
class Backend:
    label = ""
    startup = 0.0  # [s] wall time to bring the backend up (Ray), 0 when not measured separately

    def start(self) -> None:
        pass

    def results(self, tasks: list[dict]):
        raise NotImplementedError

    def stop(self) -> None:
        pass


class PoolBackend(Backend):
    """A local ProcessPoolExecutor with the spawn context: MuJoCo and placo are not fork-safe once imported,
    and a driver may have imported them (the test suite runs full-body walks in-process); a spawned worker
    imports them afresh."""

    def __init__(self, workers: int):
        self.workers = workers
        self.label = f"process pool, {workers} worker{'s' if workers != 1 else ''}"

    def results(self, tasks):
        import multiprocessing

        ex = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_worker_init)
        futures = {}
        finished = False
        try:
            futures = {ex.submit(run_one, t): t for t in tasks}
            for f in as_completed(futures):
                t = futures.pop(f)  # a finished run's result is not kept past its row
                try:
                    res = f.result()
                except Exception as e:  # the worker died (a crash in native code): the run is still a row
                    res = {"row": _lost_row(t["seed"], e), "summary": None}
                yield t, res
            finished = True
        finally:
            if finished:
                ex.shutdown(wait=True)
            else:  # interrupted: cancel what is pending, stop the workers we started
                procs = list((ex._processes or {}).values())
                ex.shutdown(wait=False, cancel_futures=True)
                for p in procs:
                    if p.is_alive():
                        p.terminate()
                for p in procs:
                    p.join(5.0)


def _probe(address: str) -> None:
    """Refuse a cluster address `HOST:PORT` (or `ray://HOST:PORT`) where nothing accepts a TCP connection:
    ray.init would retry it for minutes. 'local', 'auto' and other forms are left to Ray."""
    m = re.fullmatch(r"(?:ray://)?(\[[0-9A-Fa-f:.]+\]|[^:/\[\]]+):([0-9]{1,5})", address)
    if m is None:
        return
    host, port = m.group(1).strip("[]"), int(m.group(2))
    try:
        socket.create_connection((host, port), timeout=RAY_PROBE_TIMEOUT).close()
    except (OSError, OverflowError) as e:  # OverflowError: a port above 65535
        why = getattr(e, "strerror", None) or str(e) or type(e).__name__
        raise SweepError(f"--ray: nothing accepts a connection at {host}:{port} ({why}) (got {address!r})") from None


class RayBackend(Backend):
    """Ray tasks of one CPU each: `local` starts a local instance (--workers CPUs), anything else is the
    address of a running cluster (`ray start --head` there; its nodes need this package installed, and
    --recordings needs DIR on a shared file system: summaries come back to the driver, recordings do not)."""

    def __init__(self, address: str, workers: int | None, quiet: bool = True):
        _probe(address)  # before importing ray (half a second): a refused address fails at once
        try:
            import ray  # noqa: F401  (optional extra)
        except ImportError:
            raise SweepError(f"--ray: ray is not installed; pip install -e '.[ray]' (got {address!r})") from None
        self.address, self.workers, self.quiet = address, workers, quiet
        self.label = f"Ray local, {workers} CPUs" if address == "local" else f"Ray cluster at {address}"

    def start(self) -> None:
        import ray

        wall0 = time.perf_counter()
        import logging

        # Ray's own start-up lines (INFO) only without --quiet; its token-authentication notice is a warning.
        kwargs = {"include_dashboard": False, "log_to_driver": False,
                  "logging_level": logging.ERROR if self.quiet else logging.INFO}
        try:
            if self.address == "local":
                ray.init(num_cpus=self.workers, **kwargs)
            else:
                ray.init(address=self.address, **kwargs)
        except Exception as e:
            # Ray 2.60 starts local instances with token authentication; a driver joining one sends its token
            # (~/.ray/auth_token) only with RAY_AUTH_MODE=token, else the join fails as a connection error.
            hint = ("; a cluster with token authentication needs RAY_AUTH_MODE=token here"
                    if self.address != "local" and os.environ.get("RAY_AUTH_MODE") != "token" else "")
            raise SweepError(f"--ray: cannot start or join Ray ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else ''}{hint}) (got {self.address!r})") from None
        self.startup = time.perf_counter() - wall0

    def results(self, tasks):
        import ray

        remote = ray.remote(num_cpus=1, max_retries=0)(run_one)
        pending = []
        try:
            refs = {}
            for t in tasks:
                refs[remote.remote(t)] = t
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                t = refs.pop(ready[0])
                try:
                    res = ray.get(ready[0])
                except Exception as e:  # the worker died: the run is still a row
                    res = {"row": _lost_row(t["seed"], e), "summary": None}
                yield t, res
        finally:
            for r in pending:
                ray.cancel(r, force=True)

    def stop(self) -> None:
        import ray

        if ray.is_initialized():
            ray.shutdown()


# ---- the driver ---------------------------------------------------------------------------------------
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return str(v)


def csv_text(sweep: Sweep, rows: dict[str, dict]) -> str:
    """results.csv: run, one column per axis (named by its key), then RESULT_COLUMNS; sorted by run id."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run", *(a.key for a in sweep.axes), *RESULT_COLUMNS])
    for rid in sorted(rows):
        r = rows[rid]
        w.writerow([rid, *(_cell(v) for v in r["axes"]), *(_cell(r["row"].get(c)) for c in RESULT_COLUMNS)])
    return buf.getvalue()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _plan(sweep: Sweep, runs: list[Run]) -> dict:
    return json.loads(json.dumps({
        "name": sweep.name, "sweep": str(sweep.path), "base": str(sweep.base_path), "seed": sweep.seed,
        "samples": sweep.samples, "axes": [a.key for a in sweep.axes],
        "runs": [{"run": r.id, "seed": r.seed, "values": list(r.values)} for r in runs]}))


def _finished(out: Path, sweep: Sweep, runs: list[Run], resume: bool) -> dict[str, dict]:
    """Check DIR against the plan (writing nothing); returns the finished runs {run id: {axes, row}}."""
    plan = _plan(sweep, runs)
    plan_file = out / "sweep.json"
    done = {}
    if (out / "runs").exists() and not (out / "runs").is_dir():
        raise SweepError(f"--out: runs there is not a folder, the sweep cannot write its runs in it "
                         f"(got {str(out)!r})")
    if plan_file.exists():
        if not resume:
            raise SweepError(f"--out: {out} already holds a sweep (sweep.json); pass --resume to finish it or "
                             f"choose another folder (got {str(out)!r})")
        try:
            old = _read_json(plan_file)
        except ValueError as e:
            raise SweepError(f"--out: {plan_file} is unreadable ({e}) (got {str(out)!r})") from None
        if not isinstance(old, dict) or ({k: v for k, v in old.items() if k != "sweep"}
                                         != {k: v for k, v in plan.items() if k != "sweep"}):
            raise SweepError(f"--resume: {out} holds a different sweep (its sweep.json does not match "
                             f"{sweep.path}) (got {str(out)!r})")
        planned = {r["run"]: r["values"] for r in plan["runs"]}
        keys = [a.key for a in sweep.axes]
        for f in sorted((out / "runs").glob("*/run.json")):
            try:
                rec = _read_json(f)
            except ValueError:
                continue  # a run cut off while writing: it runs again
            if not isinstance(rec, dict) or not isinstance(rec.get("run"), str):
                raise SweepError(f"--resume: {f}: is not a run record {{run, seed, axes, row}} (got {_shown(rec)})")
            rid, axes, row = rec["run"], rec.get("axes"), rec.get("row")
            if rid not in planned:
                continue
            if not isinstance(axes, dict) or [axes.get(k) for k in keys] != planned[rid]:
                raise SweepError(f"--resume: {f}: axes: must be the values sweep.json plans for {rid}, "
                                 f"{_shown(dict(zip(keys, planned[rid])))} (got {_shown(axes)})")
            if not _row_ok(row):
                raise SweepError(f"--resume: {f}: row: must be a results row as the sweep writes it (exit 0, 1 "
                                 f"or 2, error, each column of its type) (got {_shown(row)})")
            if not row.get("lost"):
                done[rid] = {"axes": planned[rid], "row": row}
    elif (out / "runs").is_dir() and any((out / "runs").iterdir()):
        raise SweepError(f"--out: {out}/runs is not empty but there is no sweep.json (got {str(out)!r})")
    return done


def _read_json(path: Path):
    """A JSON file of DIR; ValueError (its message says why) when it cannot be read or is no JSON."""
    if not path.is_file():  # a FIFO or a device could block or never end
        raise ValueError("not a regular file")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except OSError as e:
        raise ValueError(e.strerror) from None
    except RecursionError:
        raise ValueError("arrays or objects nested too deeply") from None


def _row_ok(row) -> bool:
    """A results row as run_one writes it, as far as results.csv and the report read it: exit 0, 1 or 2, error,
    fell when there is no error, and each column None or of its type."""
    if not isinstance(row, dict) or type(row.get("exit")) is not int or row["exit"] not in (0, 1, 2):
        return False
    if "error" not in row or (not row["error"] and "fell" not in row):
        return False
    for c in RESULT_COLUMNS:
        v = row.get(c)
        if v is None:
            continue
        if c in ("fall_reason", "error"):
            ok = isinstance(v, str)
        elif c in ("completed", "fell"):
            ok = isinstance(v, bool)
        else:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        if not ok:
            return False
    return True


class _Progress:
    """A tqdm bar over runs (done / failed / ETA) on a terminal, one line per run otherwise; nothing if quiet."""

    def __init__(self, total: int, initial: int, failed: int, label: str, quiet: bool):
        self.total, self.n, self.failed, self.quiet = total, initial, failed, quiet
        self.t0, self.n0 = time.monotonic(), initial
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=label, unit="run", file=sys.stderr,
                            dynamic_ncols=True)
            self.bar.set_postfix(failed=failed)

    def update(self, rid: str, row: dict) -> None:
        self.n += 1
        self.failed += row["exit"] != 0
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, refresh=False)
            self.bar.update(1)
        elif not self.quiet:
            rate = (self.n - self.n0) / max(time.monotonic() - self.t0, 1e-9)
            eta = (self.total - self.n) / rate if rate > 0 else float("nan")
            what = ("completed" if row["exit"] == 0 else
                    f"error: {row['error']}" if row["error"] else f"fell: {row['fall_reason']}" if row["fell"]
                    else "not completed")
            print(f"{rid}: {what} [{self.n}/{self.total} done, {self.failed} failed, ETA {eta:.0f} s]",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Interrupts:
    """SIGINT / SIGTERM as KeyboardInterrupt, held back while a finished run's files and its results.csv row
    are written (so that the row and runs/<run>/run.json always agree)."""

    def __init__(self):
        self.critical = self.pending = False
        self.previous = {}

    def _handler(self, signum, frame):
        if self.critical:
            self.pending = True
        else:
            raise KeyboardInterrupt

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, h in self.previous.items():
            signal.signal(sig, h)

    @contextlib.contextmanager
    def held(self):
        self.critical = True
        try:
            yield
        finally:
            self.critical = False
            if self.pending:
                self.pending = False
                raise KeyboardInterrupt


def run_sweep(sweep: Sweep, runs: list[Run], out: Path, backend: Backend, *, resume: bool = False,
              recordings: bool = False, quiet: bool = True, command: str = "") -> int:
    """Run what is not yet in `out`, writing each run's folder and results.csv as runs finish; then the
    report. Returns the exit code (0, 1 when some run raised, 130 when interrupted)."""
    check_output_dir(out, OUTPUT_FILES)
    records = _finished(out, sweep, runs, resume)
    try:
        backend.start()  # before anything is written: a backend that cannot start is bad input
        return _run(sweep, runs, out, backend, records, recordings, quiet, command)
    except KeyboardInterrupt:  # while the backend was starting
        print("footguided sweep: interrupted before any run started", file=sys.stderr)
        return 130
    finally:
        backend.stop()


def _keep(out: Path, sweep: Sweep, r: Run, res: dict, records: dict) -> None:
    """Write a finished run's folder, add its row and rewrite results.csv."""
    run_dir = out / "runs" / r.id
    run_dir.mkdir(parents=True, exist_ok=True)
    if res["summary"] is not None:
        _write_atomic(run_dir / "summary.json", json.dumps(res["summary"], indent=2) + "\n")
    rec = {"run": r.id, "seed": r.seed, "axes": dict(zip((a.key for a in sweep.axes), r.values)),
           "row": res["row"], "scenario": r.data}
    _write_atomic(run_dir / "run.json", json.dumps(rec, indent=1) + "\n")  # the run is done once this exists
    records[r.id] = {"axes": list(r.values), "row": res["row"]}
    _write_atomic(out / "results.csv", csv_text(sweep, records))


def _run(sweep, runs, out, backend, records, recordings, quiet, command) -> int:
    (out / "runs").mkdir(parents=True, exist_ok=True)
    _write_atomic(out / "sweep.json", json.dumps(_plan(sweep, runs), indent=1) + "\n")
    by_id = {r.id: r for r in runs}
    pending = [r for r in runs if r.id not in records]
    tasks = [{"run": r.id, "data": r.data, "base": str(sweep.base_path), "seed": r.seed,
              "out": str(out / "runs" / r.id) if recordings else None} for r in pending]
    _write_atomic(out / "results.csv", csv_text(sweep, records))
    failed = sum(rec["row"]["exit"] != 0 for rec in records.values())
    progress = _Progress(len(runs), len(records), failed, sweep.name, quiet)
    wall0 = time.perf_counter()
    interrupted = False
    gen = backend.results(tasks) if tasks else iter(())
    with _Interrupts() as interrupts:
        try:
            for task, res in gen:
                with interrupts.held():
                    _keep(out, sweep, by_id[task["run"]], res, records)
                progress.update(task["run"], res["row"])
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if hasattr(gen, "close"):
                gen.close()
            progress.close()
    elapsed = time.perf_counter() - wall0
    _write_atomic(out / "results.csv", csv_text(sweep, records))
    if interrupted:
        print(f"footguided sweep: interrupted: {len(records)} of {len(runs)} runs done, kept in "
              f"{out / 'results.csv'}; --resume finishes the sweep", file=sys.stderr)
        return 130
    from tools.sweep_report import write_report

    elapsed += backend.startup
    meta = {"command": command, "backend": backend.label, "ran": len(tasks), "elapsed": elapsed,
            "startup": backend.startup}
    write_report(out, sweep, records, meta)
    rows = [rec["row"] for rec in records.values()]
    errors = sum(bool(r["error"]) for r in rows)
    if not quiet:
        done = sum(r["exit"] == 0 for r in rows)
        fell = sum(bool(r.get("fell")) for r in rows)
        rate = f"; {len(tasks) / elapsed * 3600:.0f} runs/hour ({backend.label})" if tasks and elapsed > 0 else ""
        print(f"{sweep.name}: {len(rows)} runs, {done} completed, {fell} fell, {errors} raised{rate}; "
              f"{out / 'results.csv'}, {out / 'report.md'}")
    return 1 if errors else 0


# ---- command line -------------------------------------------------------------------------------------
def add_arguments(p) -> None:
    p.add_argument("sweep", type=Path, help="sweep file (TOML)")
    p.add_argument("--out", type=path_arg, required=True, help="output folder")
    p.add_argument("--workers", type=int, default=None, help="local worker processes; with --ray local, its CPUs (default: the cores)")
    p.add_argument("--ray", metavar="ADDRESS|local", default=None,
                   help="run on Ray: 'local' starts a local instance, else the address of a running cluster")
    p.add_argument("--resume", action="store_true", help="skip the runs already in --out")
    p.add_argument("--recordings", action="store_true", help="keep each run's recording.rrd and loci.png")
    p.add_argument("--quiet", action="store_true")


def _command(args) -> str:
    parts = ["footguided", "sweep", str(args.sweep), "--out", str(args.out)]
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    if args.ray is not None:
        parts += ["--ray", args.ray]
    parts += [f for f, on in (("--resume", args.resume), ("--recordings", args.recordings),
                              ("--quiet", args.quiet)) if on]
    return shlex.join(parts)


def cmd_sweep(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers: must be >= 1 (got {args.workers})")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise SweepError(f"--workers: must be <= {MAX_WORKERS} (got {args.workers})")
    if args.ray is not None and not args.ray:
        raise SweepError("--ray: give 'local' or the address of a running cluster (got '')")
    try:
        sweep = load_sweep(args.sweep)
        runs = expand(sweep)
    except KeyboardInterrupt:
        print("footguided sweep: interrupted before any run started", file=sys.stderr)
        return 130
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    backend = RayBackend(args.ray, workers, args.quiet) if args.ray is not None else PoolBackend(workers)
    return run_sweep(sweep, runs, args.out, backend, resume=args.resume, recordings=args.recordings,
                     quiet=args.quiet, command=_command(args))

