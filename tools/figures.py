"""Figures in the manner of the paper: x-y loci of COM, desired and actual ZMP, soles (Figs. 3-6), and x-y plus
x-z for walks over terrain (Fig. 7); soles are drawn turned by their headings. Headless (Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
import numpy as np  # noqa: E402

from controller.support import Side, SupportRegion  # noqa: E402
from tools.loop import RunResult  # noqa: E402

STYLE = {"com": dict(color="tab:red", lw=1.6, label="COM"),
         "zmp_desired": dict(color="tab:blue", lw=0.9, label="desired ZMP"),
         "zmp_actual": dict(color="tab:green", lw=0.6, alpha=0.8, label="actual ZMP"),
         "cp": dict(color="tab:orange", lw=0.8, ls="--", label="capture point")}


def _sole_patch(sole, p, yaw: float = 0.0, **kw) -> Polygon:
    """The sole at foot point p, turned by yaw [rad] about z."""
    return Polygon(sole.corners_xy(np.asarray(p), float(yaw)), closed=True, **kw)


def draw_loci_xy(ax, result: RunResult, title: str | None = None, show_cp: bool = False) -> None:
    tr, w = result.trace, result.walker
    sole = w.params.sole
    # Soles: start places (grey) and landing places (coloured), the support regions of each step (faint).
    starts = {Side.LEFT: tr["left_foot"][0], Side.RIGHT: tr["right_foot"][0]} if tr.n else {}
    yaw0 = tr["foot_yaw"][0] if tr.n and "foot_yaw" in tr.data else np.zeros(2)
    yaws = {Side.LEFT: float(np.nan_to_num(yaw0[0])), Side.RIGHT: float(np.nan_to_num(yaw0[1]))}
    for side, p in starts.items():
        ax.add_patch(_sole_patch(sole, p, yaws[side], fill=False, ec="0.5", lw=0.8))
    feet = dict(starts)
    for landing in w.landings:
        other = landing.foot.other
        region = SupportRegion.of_soles(sole, [feet[other]], [yaws[other]])
        ax.add_patch(Polygon(region.vertices, closed=True, fc="tab:purple", alpha=0.06, ec="none"))
        color = "tab:purple" if landing.foot is Side.LEFT else "tab:cyan"
        ax.add_patch(_sole_patch(sole, landing.actual, landing.actual_yaw, fill=False, ec=color, lw=1.0))
        ax.plot(*landing.planned[:2], marker="+", color="k", ms=7, mew=1.0)
        feet[landing.foot] = landing.actual
        yaws[landing.foot] = landing.actual_yaw
    if tr.n:
        ax.plot(tr["zmp_actual"][:, 0], tr["zmp_actual"][:, 1], **STYLE["zmp_actual"])
        ax.plot(tr["zmp_desired"][:, 0], tr["zmp_desired"][:, 1], **STYLE["zmp_desired"])
        if show_cp:
            ax.plot(tr["cp"][:, 0], tr["cp"][:, 1], **STYLE["cp"])
        ax.plot(tr["com"][:, 0], tr["com"][:, 1], **STYLE["com"])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)


def loci_figure(result: RunResult, path: Path, title: str | None = None) -> None:
    fig, ax = plt.subplots(figsize=(6.0, 5.0), constrained_layout=True)
    draw_loci_xy(ax, result, title or _title(result), show_cp=True)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _title(r: RunResult) -> str:
    cp = max((l.cp_error for l in r.walker.landings), default=float("nan"))
    return f"{r.scenario.name} [{r.planner}]  max CP error at landing {cp * 1e3:.2f} mm"


def combined_figure(results: list[RunResult], path: Path, suptitle: str) -> None:
    cols = 2
    rows = (len(results) + 1) // 2
    fig, axes = plt.subplots(rows, cols, figsize=(11.0, 4.6 * rows), constrained_layout=True)
    for ax, r in zip(np.ravel(axes), results):
        draw_loci_xy(ax, r, _title(r))
    for ax in np.ravel(axes)[len(results):]:
        ax.set_visible(False)
    np.ravel(axes)[0].legend(loc="best", fontsize=8)
    fig.suptitle(suptitle)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def terrain_figure(result: RunResult, path: Path) -> None:
    """Fig. 7: loci in x-y and x-z over the ground profile."""
    tr = result.trace
    fig, (ax_xy, ax_xz) = plt.subplots(2, 1, figsize=(9.0, 7.5), constrained_layout=True,
                                       gridspec_kw={"height_ratios": [1.2, 1.0]})
    draw_loci_xy(ax_xy, result, _title(result))
    ax_xy.set_aspect("auto")
    ax_xy.legend(loc="best", fontsize=8)
    if tr.n:
        x = tr["com"][:, 0]
        lo, hi = min(x.min(), tr["left_foot"][:, 0].min()) - 0.2, max(x.max(), tr["left_foot"][:, 0].max()) + 0.2
        xs = np.linspace(lo, hi, 2000)
        ax_xz.fill_between(xs, result.scenario.terrain.height_at(xs), -0.02, color="0.8", step="post")
        ax_xz.plot(tr["com"][:, 0], tr["com"][:, 2], **STYLE["com"])
        ax_xz.plot(tr["zmp_desired"][:, 0], tr["zmp_desired"][:, 2], **STYLE["zmp_desired"])
        for side, color in ((Side.LEFT, "tab:purple"), (Side.RIGHT, "tab:cyan")):
            f = tr.foot(side)
            ax_xz.plot(f[:, 0], f[:, 2], color=color, lw=0.9, label=f"{side.value} foot")
        planned = np.array([l.planned for l in result.walker.landings]).reshape(-1, 3)
        ax_xz.plot(planned[:, 0], planned[:, 2], "k+", ms=6, label="allocated footholds")
        # True scale (equal aspect), z from just under the ground to just over the COM: the stairs, the feet
        # and the COM height are all readable in one panel, as in the paper's Fig. 7.
        ax_xz.set_xlim(lo, hi)
        ax_xz.set_ylim(-0.05, float(np.nanmax(tr["com"][:, 2])) + 0.1)
        ax_xz.set_aspect("equal", adjustable="box")
    ax_xz.set_xlabel("x [m]")
    ax_xz.set_ylabel("z [m]")
    ax_xz.grid(alpha=0.3)
    ax_xz.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
