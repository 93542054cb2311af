"""A sweep's report.md and figures: success rate per axis value (Wilson 95% interval), the largest value
survived per numeric axis, and a survival map over the first two numeric axes.

Success is exit 0 (`footguided run`'s "completed": the plan done, at rest, standing). Rows whose run raised
(`error` set) are left out of every rate and listed on their own.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

Z95 = 1.959963984540054  # two-sided 95% normal quantile
RANGE_BINS = 5  # a sampled `range` axis is tabulated in this many equal bins


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (0 <= k <= n, n > 0)."""
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at k = 0 (k = n) the end is 0 (1) exactly; rounding would leave it a hair off and outside k / n
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _groups(axis, idx: int, rows: list[dict]) -> list[tuple[str, float | None, list[dict]]]:
    """(label, numeric position or None, the rows there) per axis value (per bin for a range axis)."""
    if axis.range is not None:
        lo, hi = axis.range
        edges = np.linspace(lo, hi, RANGE_BINS + 1)
        out = []
        for b in range(RANGE_BINS):
            inside = [r for r in rows if edges[b] <= r["axes"][idx] < edges[b + 1]
                      or (b == RANGE_BINS - 1 and r["axes"][idx] == hi)]
            out.append((f"[{edges[b]:.4g}, {edges[b + 1]:.4g})", 0.5 * (edges[b] + edges[b + 1]), inside))
        return out
    values = axis.values if axis.values is not None else axis.choices
    out = []
    for k, v in enumerate(values):
        same = [r for r in rows if type(r["axes"][idx]) is type(v) and r["axes"][idx] == v
                or (axis.numeric and isinstance(r["axes"][idx], (int, float)) and r["axes"][idx] == v)]
        out.append((_fmt(v) if _scalar(v) else f"#{k + 1}", float(v) if axis.numeric else None, same))
    return out


def _scalar(v) -> bool:
    return not isinstance(v, (list, dict))


def largest_survived(axis, idx: int, rows: list[dict]) -> dict | None:
    """For a numeric grid (or choices) axis, per sign: the largest |value| at which every run completed and
    the smallest |value| at which some run did not. None when the axis is sampled from a range."""
    if axis.range is not None or not axis.numeric:
        return None
    values = axis.values if axis.values is not None else axis.choices
    out = {}
    for sign, name in ((1, "positive"), (-1, "negative")):
        vs = sorted({float(v) for v in values if v * sign > 0 or v == 0}, key=abs)
        if not any(v * sign > 0 for v in vs):
            continue
        ok, first_fail = None, None
        for v in vs:
            at = [r["row"]["exit"] == 0 for r in rows if float(r["axes"][idx]) == v]
            if not at:
                continue
            if all(at):
                ok = v
            elif first_fail is None:
                first_fail = v
        out[name] = {"largest_survived": ok, "smallest_failed": first_fail}
    return out


def _mean_mm(rows: list[dict], column: str) -> str:
    """The mean of a [m] result column over the runs that have it, in mm ('-' when none has it)."""
    v = [r["row"][column] for r in rows if r["row"].get(column) is not None]
    return f"{np.mean(v) * 1e3:.1f}" if v else "-"


TRACKING = (("cp_target_p95", "capture point at touchdown, distance from the law's target, p95 [mm]", 1e3),
            ("cp_target_scheduled_p95", "the same at the law's horizon end, p95 [mm]", 1e3),
            ("ss_zmp_p95", "single-support |desired ZMP - measured COP|, p95 [mm]", 1e3),
            ("ss_zmp_feasible_p95", "the same over the ticks the desired ZMP is in the support, p95 [mm]", 1e3),
            ("zmp_saturated_share", "share of ticks the desired ZMP saturates [%]", 1e2))


def _tracking_table(rows: list[dict]) -> list[str]:
    """report.md's per-run tracking figures over the completed runs: median and largest of each (full body)."""
    lines = []
    for column, label, scale in TRACKING:
        v = [r[column] * scale for r in rows if r.get(column) is not None]
        if v:
            lines.append(f"| {label} | {len(v)} | {np.median(v):.1f} | {max(v):.1f} |")
    if not lines:
        return []
    return ["## Tracking over the completed runs", "", "Each run's figure from its summary.json; over the runs: "
            "median and largest.", "", "| figure | runs | median | largest |", "|---|---|---|---|", *lines, ""]


def _success_figure(sweep, rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(sweep.axes)
    fig, axs = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
    for i, (axis, ax) in enumerate(zip(sweep.axes, axs[0])):
        groups = [(label, x, [r["row"]["exit"] == 0 for r in there]) for label, x, there in _groups(axis, i, rows)
                  if there]
        xs = [g[1] if g[1] is not None else j for j, g in enumerate(groups)]
        rate = [sum(g[2]) / len(g[2]) for g in groups]
        lo_hi = [wilson(sum(g[2]), len(g[2])) for g in groups]
        err = np.array([[r - lo for r, (lo, _) in zip(rate, lo_hi)], [hi - r for r, (_, hi) in zip(rate, lo_hi)]])
        err = np.clip(err, 0.0, None)  # the interval holds its rate; rounding can put an end a hair inside
        ax.errorbar(xs, rate, yerr=err if len(groups) else None, fmt="o-", capsize=3)
        if groups and groups[0][1] is None:
            ax.set_xticks(xs, [g[0] for g in groups], rotation=30, fontsize=7)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(axis.key)
        ax.set_ylabel("success rate (95% Wilson)")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{sweep.name}: success rate per axis value")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _map_figure(sweep, rows, i: int, j: int, path: Path) -> None:
    """Survival over axes i (x) and j (y): the fraction of completed runs at each point; one panel per sign of
    axis i (x as |value|) when axis i spans both signs, e.g. pushes to the left and to the right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ai, aj = sweep.axes[i], sweep.axes[j]
    grid = ai.range is None and aj.range is None
    xs = [float(r["axes"][i]) for r in rows]
    both = min(xs, default=0) < 0 < max(xs, default=0)
    panels = [("< 0", -1), ("> 0", 1)] if both else [("", 1)]
    fig, axs = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 4.0), squeeze=False, sharey=True)
    for (label, sign), ax in zip(panels, axs[0]):
        cells: dict[tuple[float, float], list[bool]] = {}
        for r in rows:
            x = float(r["axes"][i])
            if both and not (x * sign > 0 or x == 0):
                continue
            cells.setdefault((abs(x) if both else x, float(r["axes"][j])), []).append(r["row"]["exit"] == 0)
        pts = sorted(cells)
        frac = [sum(cells[p]) / len(cells[p]) for p in pts]
        sc = ax.scatter([p[0] for p in pts], [p[1] for p in pts], c=frac, cmap="RdYlGn", vmin=0, vmax=1,
                        s=140 if grid else 40, marker="s" if grid else "o", edgecolors="k")
        if len(pts) <= 60 and any(len(v) > 1 for v in cells.values()):  # label cells that pool several runs
            for (x, y), f in zip(pts, frac):
                ax.annotate(f"{sum(cells[(x, y)])}/{len(cells[(x, y)])}", (x, y), textcoords="offset points",
                            xytext=(0, 9), ha="center", fontsize=7)
        ax.set_xlabel(f"|{ai.key}|" if both else ai.key)
        ax.set_title(f"{ai.key} {label}".strip() if both else "")
        ax.grid(alpha=0.3)
    axs[0][0].set_ylabel(aj.key)
    fig.colorbar(sc, ax=axs[0].tolist(), label="fraction completed")
    fig.suptitle(f"{sweep.name}: survival map")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(out: Path, sweep, records: dict[str, dict], meta: dict) -> None:
    """report.md, success_rate.png and (two numeric axes or more) survival_map.png in `out`."""
    all_rows = [records[k] for k in sorted(records)]
    rows = [r for r in all_rows if not r["row"]["error"]]
    raised = [(k, records[k]["row"]) for k in sorted(records) if records[k]["row"]["error"]]
    ok = sum(r["row"]["exit"] == 0 for r in rows)
    fell = sum(bool(r["row"]["fell"]) for r in rows)
    lines = [f"# Sweep {sweep.name}", "",
             f"Made by `{meta['command']}`" if meta.get("command") else "", "",
             f"Base scenario `{sweep.base_path}`, sweep seed {sweep.seed}, "
             + ("full grid" if sweep.samples == 0 else f"{sweep.samples} random draws") + f", {len(all_rows)} runs: "
             f"{ok} completed, {fell} fell, {len(rows) - ok - fell} neither completed nor fell, "
             f"{len(raised)} raised (left out of the rates).", ""]
    if meta.get("ran"):
        rate = meta["ran"] / meta["elapsed"] * 3600 if meta["elapsed"] > 0 else float("nan")
        lines += [f"This invocation ran {meta['ran']} runs on {meta['backend']} in {meta['elapsed']:.1f} s "
                  f"of wall time: {rate:.0f} runs per hour"
                  + (f" (backend start-up {meta['startup']:.1f} s included)" if meta.get("startup", 0) >= 0.05 else "") + ".",
                  ""]
    lines += ["Success: exit 0 (plan completed, at rest, standing); 95% Wilson score intervals. The error columns "
              "are means over the runs of that value, fallen ones included (single-support |desired ZMP - "
              "measured COP| on the full body; the capture point's largest miss at a landing).", ""]
    lines += _tracking_table([r["row"] for r in rows if r["row"]["exit"] == 0])
    for i, axis in enumerate(sweep.axes):
        lines += [f"## {axis.key}", "",
                  "| value | runs | completed | rate | 95% interval | SS ZMP error, mean [mm] | max CP error [mm] |",
                  "|---|---|---|---|---|---|---|"]
        for label, _, there in _groups(axis, i, rows):
            succ = [r["row"]["exit"] == 0 for r in there]
            if not succ:
                lines.append(f"| {label} | 0 | 0 | - | - | - | - |")
                continue
            lo, hi = wilson(sum(succ), len(succ))
            lines.append(f"| {label} | {len(succ)} | {sum(succ)} | {sum(succ) / len(succ):.2f} | "
                         f"{lo:.2f} - {hi:.2f} | {_mean_mm(there, 'ss_zmp_mean')} | {_mean_mm(there, 'max_cp_error')} |")
        best = largest_survived(axis, i, rows)
        lines.append("")
        listed = axis.values if axis.values is not None else axis.choices
        if listed is not None and not all(_scalar(v) for v in listed):
            lines += [f"- #{k + 1}: `{json.dumps(v)}`" for k, v in enumerate(listed)] + [""]
        if best:
            for sign, b in best.items():
                lines.append(f"- {sign} values: largest |value| at which every run completed: "
                             f"{_fmt(b['largest_survived']) if b['largest_survived'] is not None else 'none'}; "
                             f"smallest |value| with a failure: "
                             f"{_fmt(b['smallest_failed']) if b['smallest_failed'] is not None else 'none'}")
            lines.append("")
    _success_figure(sweep, rows, out / "success_rate.png")
    lines += ["![success rate per axis value](success_rate.png)", ""]
    numeric = [i for i, a in enumerate(sweep.axes) if a.numeric]
    if len(numeric) >= 2 and rows:
        i, j = numeric[:2]
        _map_figure(sweep, rows, i, j, out / "survival_map.png")
        lines += ["## Survival map", "",
                  f"x: `{sweep.axes[i].key}`, y: `{sweep.axes[j].key}`; colour: the fraction of runs completed "
                  f"there (one panel per sign of x when it spans both).", "",
                  "![survival map](survival_map.png)", ""]
    if raised:
        lines += ["## Runs that raised", "", "| run | exit | error |", "|---|---|---|"]
        lines += [f"| {k} | {r['exit']} | {str(r['error']).replace('|', '/')} |" for k, r in raised]
        lines.append("")
    (out / "report.md").write_text("\n".join(lines).replace("\n\n\n", "\n\n") + "\n")
