"""Recordings read back with rerun's RrdReader; same scenario and seed give identical results."""

import json

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from tools.cli import main

PER_TICK = ["/world/com", "/world/capture_point", "/world/zmp/desired", "/world/zmp/actual",
            "/world/feet/left", "/world/feet/right", "/plots/x/com", "/plots/y/zmp_desired",
            "/plots/remaining_time"]


def _chunks(path):
    return list(RrdReader(str(path)).store().stream())


def _run(tmp_path, name, scenarios_dir, seed=0, case="paper_case_4"):
    out = tmp_path / name
    code = main(["run", str(scenarios_dir / f"{case}.toml"), "--out", str(out), "--seed", str(seed), "--quiet"])
    return code, out


@pytest.fixture(scope="module")
def case4(tmp_path_factory, scenarios_dir):
    tmp = tmp_path_factory.mktemp("rec")
    return _run(tmp, "a", scenarios_dir), _run(tmp, "b", scenarios_dir)


def test_recording_holds_the_expected_entities_and_rows(case4):
    (code, out), _ = case4
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    ticks = int(round(summary["sim_time"] / summary["dt"]))
    rows = {}
    static = set()
    for c in _chunks(out / "recording.rrd"):
        if c.is_static:
            static.add(c.entity_path)
        else:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    for entity in PER_TICK:
        assert rows.get(entity) == ticks, entity
    assert rows["/world/support"] >= summary["steps_planned"] + 1  # each pivot, then the final stance
    assert rows["/events"] == len(summary["events"])
    assert rows["/world/tractor/path"] == 2 * summary["steps_planned"]  # drawn at lift-off, cleared at landing
    assert 0 < rows["/world/tractor/point"] < ticks
    assert {"/world/loci/com", "/world/loci/zmp_desired", "/world"} <= static
    assert (out / "loci.png").stat().st_size > 10_000


def _payload(path):
    """Every entity's data, less what carries wall-clock time (row ids, log_time, the recording start), its
    chunks concatenated in time order (how rerun's batcher splits them into chunks depends on the wall clock)."""
    tables = {}
    for c in _chunks(path):
        if c.entity_path == "/__properties":  # recording start time: wall clock
            continue
        batch = c.to_record_batch()
        wall_clock = ("RowId", "row_id", "log_time", "log_tick")
        keep = [i for i, f in enumerate(batch.schema) if not any(w in f.name for w in wall_clock)]
        table = pa.Table.from_batches([batch]).select(keep)
        for column in table.column_names:  # one table per component: chunks may hold different sets
            part = table.select([n for n in table.column_names if n == column or n == "sim_time"])
            tables.setdefault((c.entity_path, c.is_static, column), []).append(part)
    out = []
    for key, parts in sorted(tables.items()):
        merged = pa.concat_tables(parts, promote_options="permissive")
        if "sim_time" in merged.column_names:
            merged = merged.sort_by("sim_time")
        out.append((key, merged))
    return out


def test_same_scenario_and_seed_same_result(case4):
    (_, a), (_, b) = case4
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for s in (sa, sb):
        for key in ("wall_time", "realtime_factor", "tick_us"):
            s.pop(key)
    assert sa == sb
    pa_, pb_ = _payload(a / "recording.rrd"), _payload(b / "recording.rrd")
    assert len(pa_) == len(pb_)
    for (ka, ta), (kb, tb) in zip(pa_, pb_):
        assert ka == kb
        assert ta.equals(tb), ka


def test_another_seed_changes_the_noise(tmp_path, scenarios_dir):
    # Case IV's noise has its own seed in the file; a scenario without one follows --seed.
    text = (scenarios_dir / "paper_case_4.toml").read_text().replace("seed = 0\n", "")
    path = tmp_path / "noise.toml"
    path.write_text(text)
    outs = []
    for seed in (0, 1):
        out = tmp_path / f"s{seed}"
        assert main(["run", str(path), "--out", str(out), "--seed", str(seed), "--quiet", "--no-recording"]) == 0
        outs.append(json.loads((out / "summary.json").read_text()))
    assert outs[0]["final_com"] != outs[1]["final_com"]
    assert outs[0]["seed"] == 0 and outs[1]["seed"] == 1
