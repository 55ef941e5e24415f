"""Static PNG figures of the report's plots (matplotlib, Agg: no display needed).

heldout_<segment>.png: the decision. Every eligible space's excess of the deciding criterion
(held-out value error by default) over the best space's, with its bootstrap interval; the
equivalent set shaded, the chosen space red.
learning_curve.png: per segment, the equivalent set's size and the selected space against the
number of demonstrations used (select's curve.parquet).
trends_<k>_<segment>.png: (a) every eligible space's in-sample e_value after every sample of
the segment, minus the lowest at that sample, (b) the last samples, the lowest-error spaces
only (the paper's Figs. 4 to 6).
policy_<k>_<segment>.png: the demonstrated action (thick) against the fitted policy's output, one
panel per action column of the chosen space (the paper's Figs. 7 and 8, which plot changes in
torque): with select's default motor programs the actions are a.<program>.*, the change of
each command level per control step; with `--actions absolute`, the levels m.<program>.*.
segments.png (report with segments="auto"): every demonstration's recorded segment boundaries
against the ones `sas-pipe segment` detected.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: figures are files, never windows

import math
from collections.abc import Callable
from dataclasses import dataclass

import matplotlib.colors
import matplotlib.lines
import matplotlib.patches
import matplotlib.pyplot as plt
import matplotlib.ticker
import matplotlib.transforms
import numpy as np
import polars as pl

from sas_pipe.artifacts.selection import core_passed_over
from sas_pipe.constants import ACTION_PREFIX
from sas_pipe.fsutil import atomic_output
from sas_pipe.report.boundaries import DemoBoundaries
from sas_pipe.report.model import (
    CHAIN_FIGURE,
    LearningCurve,
    PolicyTrace,
    ReportContent,
    SegmentSummary,
    Trend,
    with_excess,
)
from sas_pipe.report.summary import sig

BOUNDARIES_FILE = "segments.png"   # detected against recorded boundaries (segments="auto")
CURVE_FILE = "learning_curve.png"  # the decision on growing subsets of the demonstrations
REACHED_COLOUR, FAILED_COLOUR, NOT_RUN_COLOUR = "#2e8b57", "#d62728", "#c8c8c8"   # chain.png
SWITCHED_COLOUR = "#ff9f1c"   # chain.png: the learned switch handed over, the goal not holding
TAIL_SAMPLES = 50  # the paper's Fig. 4b: the last 50 samples of the segment
TAIL_SHOWN = 5  # ... and the five lowest-error spaces there
CHOSEN_COLOUR = "#e62828"
DPI = 110

# Units of the command levels m (DESIGN.md: the arm joints are velocity-commanded, the base by
# speed and turn, the gripper by its opening set-point); an a column is a change per step.
_UNITS = {"speed": "m/s", "turn": "rad/s", "gripper": "m"}


# tab20 without its two reds, so no other space can be mistaken for the chosen one.
_TAB20 = plt.get_cmap("tab20")
OTHER_COLOURS = [_TAB20(i) for i in range(20) if i not in (6, 7)]


def unit_of(column: str) -> str:
    """'m/s' for m.navigation.speed, 'm/s per step' for a.navigation.speed."""
    unit = _UNITS.get(column.rsplit(".", 1)[-1], "rad/s")
    return f"{unit} per step" if column.startswith(ACTION_PREFIX) else unit


def _save(fig, path: Path) -> Path:
    with atomic_output(path) as tmp:
        # No bbox_inches="tight": it draws the figure twice; constrained layout already makes
        # room for the labels and for the legend outside the axes.
        fig.savefig(tmp, format="png", dpi=DPI)
    plt.close(fig)
    return path


def _file_part(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def trend_figure(segment: str, trends: list[Trend], n_demos: int, path: Path) -> Path:
    """Save the error trends of one segment; the chosen space is thick, red and labelled."""
    return _save(trend_plot(segment, trends, n_demos), path)


def _trend_label(t: Trend) -> str:
    return f"{t.abstraction} (chosen)" if t.chosen else t.abstraction


def trend_plot(segment: str, trends: list[Trend], n_demos: int):
    """The trend figure (a matplotlib Figure with two axes, (a) and (b), and one legend for
    both, beside them).

    Both panels plot each eligible space's in-sample e_value minus the lowest eligible e_value
    at that sample: the errors themselves share an offset of about minus the sum of squared
    returns (some -1e8, with a cliff at the segment's last sample, where the +1000 reward
    comes in), under which their differences, the ranking, are invisible."""
    if any(t.excess is None for t in trends):
        trends = with_excess(trends)
    shown = [t for t in trends if t.eligible] or trends
    others = [t for t in shown if not t.chosen]
    fig, (ax_all, ax_tail) = plt.subplots(1, 2, figsize=(13.5, 4.8), layout="constrained",
                                          gridspec_kw={"width_ratios": [3, 2]})

    def style(t: Trend) -> dict:
        if t.chosen:
            return {"lw": 3.2, "color": CHOSEN_COLOUR, "zorder": 5}
        return {"lw": 1.1, "color": OTHER_COLOURS[others.index(t) % len(OTHER_COLOURS)]}

    for t in [*others, *(t for t in shown if t.chosen)]:
        ax_all.plot(t.step, t.excess, label=_trend_label(t), **style(t))
    # The excess spans from 0 (the lowest) to about 1e5 squared return units on 20
    # demonstrations: a symmetric log axis (linear below 10) keeps both the close rivals and
    # the far ones readable. A small range stays linear.
    top = max((float(np.nanmax(t.excess)) for t in shown if np.isfinite(t.excess).any()),
              default=0.0)
    if top > 1000.0:
        ax_all.set_yscale("symlog", linthresh=10.0)
    ax_all.set_ylim(bottom=0)
    ax_all.set_title(f"(a) {segment}: in-sample e_value over the lowest at each sample",
                     fontsize=10)
    ax_all.set_xlabel("sample in segment")
    ax_all.set_ylabel(f"e_value minus the lowest (squared return units,\n"
                      f"summed over {n_demos} demo{'s' * (n_demos != 1)}"
                      f"{'; symmetric log axis' if top > 1000.0 else ''})")
    ax_all.grid(alpha=0.3)

    # (b) the paper's Fig. 4b: the last samples, the spaces lowest at the segment's end (and
    # always the chosen one), on a linear axis.
    def last(t: Trend) -> float:
        f = t.error[np.isfinite(t.error)]
        return float(f[-1]) if f.size else np.inf

    best = sorted(shown, key=last)[:TAIL_SHOWN]
    best += [t for t in shown if t.chosen and t not in best]
    n_max = max((int(t.step.max()) + 1 for t in shown if len(t.step)), default=0)
    start = max(0, n_max - TAIL_SAMPLES)
    for t in sorted(best, key=last):
        keep = t.step >= start
        ax_tail.plot(t.step[keep], t.excess[keep], label=_trend_label(t), **style(t))
    ax_tail.set_title(f"(b) last {n_max - start} samples, the {len(best)} lowest at the end",
                      fontsize=10)
    ax_tail.set_xlabel("sample in segment")
    ax_tail.set_ylabel("e_value minus the lowest (squared return units)")
    ax_tail.grid(alpha=0.3)
    handles, labels = ax_all.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False,
               title="eligible spaces", title_fontsize=8)
    fig.suptitle(f"{segment}: the paper's criterion, in-sample, per sample (the choice is made "
                 "on held-out error: see heldout_" + _file_part(segment) + ".png)", fontsize=10)
    return fig


# --- the decision: held-out error over the best, with its bootstrap interval -------------------
EQUIVALENT_COLOUR = "#1f4e8c"
OUT_COLOUR = "#9a9a9a"
SET_SHADE = "#dbe8f6"


# Above this ratio of the largest to the smallest score ratio drawn, the decision's axis is
# logarithmic in score / best's (an outlier at +30,000% would squash every other interval).
LOG_SPAN = 4.0


def _percent(ratio: float, _pos=None) -> str:
    """A tick at `ratio` = score / best's, labelled as the excess over the best in %."""
    x = 100.0 * (ratio - 1.0)
    if abs(x) < 1e-9:
        return "0"
    return f"{x:+,.0f}%" if abs(x) >= 10 else f"{x:+.3g}%"


def heldout_figure(summary: SegmentSummary, deciding: str, path: Path,
                   n_draws: int | None = None) -> Path:
    """Save the decision of one segment (`heldout_plot`)."""
    return _save(heldout_plot(summary, deciding, n_draws), path)


def heldout_plot(summary: SegmentSummary, deciding: str, n_draws: int | None = None):
    """Every eligible space's excess of the deciding criterion over the best space's: the
    bootstrap's median (dot) and 5%-95% interval (bar) of the paired relative excess, a zero
    line, the equivalent set shaded, the chosen space red; in select's rank order, top down.

    The axis is the score's ratio to the best's, 1 + excess, so a relative excess of +100%
    and one of -50% lie equally far from the best's line; it is logarithmic where the ratios
    span more than LOG_SPAN (held-out errors are positive, so every ratio is), and labelled as
    the excess in %."""
    spaces = sorted(summary.spaces, key=lambda x: (x.rank is None, x.rank or 0))
    n = len(spaces)
    booted = any(math.isfinite(x.excess[1]) for x in spaces)
    fig, ax = plt.subplots(figsize=(9.5, 1.6 + 0.36 * max(n, 2)), layout="constrained")
    y = np.arange(n)[::-1]
    lo = np.array([1.0 + x.excess[0] for x in spaces])
    mid = np.array([1.0 + (x.excess[1] if booted else x.excess_full) for x in spaces])
    hi = np.array([1.0 + x.excess[2] for x in spaces])
    for yi, x in zip(y, spaces):
        if x.equivalent:
            ax.axhspan(yi - 0.5, yi + 0.5, color=SET_SHADE, zorder=0, lw=0)
    colours = [CHOSEN_COLOUR if x.selected else EQUIVALENT_COLOUR if x.equivalent
               else OUT_COLOUR for x in spaces]
    for yi, l, m, h, c, x in zip(y, lo, mid, hi, colours, spaces):
        if np.isfinite(l) and np.isfinite(h):
            ax.plot([l, h], [yi, yi], color=c, lw=3.0 if x.selected else 2.0,
                    solid_capstyle="butt", zorder=3)
        ax.plot([m], [yi], "o", color=c, ms=8 if x.selected else 6, zorder=4,
                mec="white", mew=0.8)
    ax.axvline(1.0, color="black", lw=1.0, zorder=2)
    drawn = np.concatenate([lo, mid, hi])
    drawn = drawn[np.isfinite(drawn)]
    logarithmic = bool(drawn.size and drawn.min() > 0
                       and drawn.max() / drawn.min() > LOG_SPAN)
    if logarithmic:
        ax.set_xscale("log")
        span = drawn.max() / drawn.min()   # fewer ticks a decade over many decades
        subs = (1.0, 2.0, 5.0) if span <= 50 else (1.0, 3.0) if span <= 5000 else (1.0,)
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=subs))
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_percent))
    ax.set_yticks(y)
    labels = []
    for x in spaces:
        tag = " (chosen)" if x.selected else ""
        tag += " (best score)" if x.abstraction == summary.best and not x.selected else ""
        vars_ = f", {x.n_state} vars" if x.n_state is not None else ""
        labels.append(f"{x.abstraction}{tag}{vars_}")
    ax.set_yticklabels(labels, fontsize=8)
    for label, x in zip(ax.get_yticklabels(), spaces):
        if x.selected:
            label.set_color(CHOSEN_COLOUR)
            label.set_fontweight("bold")
    ax.set_ylim(-0.6, n - 0.4)
    # p_best beside each row, outside the data (axes x in [0, 1], data y)
    trans = matplotlib.transforms.blended_transform_factory(ax.transAxes, ax.transData)
    ax.text(1.01, n - 0.45, "p_best", transform=trans, fontsize=8, va="bottom",
            fontweight="bold")
    for yi, x in zip(y, spaces):
        ax.text(1.01, yi, f"{100 * x.p_best:.0f}%" if math.isfinite(x.p_best) else "n/a",
                transform=trans, fontsize=8, va="center")
    # a fold test decided the set (select's --equivalence-test sign or signed_rank): the folds
    # on which each space is worse than the best, the test's evidence, beside p_best
    tested = any(x.folds_compared for x in spaces)
    if tested:
        ax.text(1.085, n - 0.45, "worse", transform=trans, fontsize=8, va="bottom",
                fontweight="bold")
        for yi, x in zip(y, spaces):
            if x.folds_compared:
                ax.text(1.085, yi, f"{x.folds_worse}/{x.folds_compared}", transform=trans,
                        fontsize=8, va="center")
    crit = {"heldout": "held-out value error", "e_value": "in-sample e_value",
            "bic": "BIC"}.get(deciding, deciding)
    best = summary.space(summary.best)
    ax.set_xlabel(f"{crit}: excess over the best space, (score - best) / |best|"
                  + (" (log axis of score / best)" if logarithmic else ""))
    ax.grid(axis="x", alpha=0.3)
    how = (f"median and 5%-95% interval over {n_draws or 'the'} bootstrap resamples of the "
           f"{summary.n_folds or summary.n_demos} folds" if booted
           else "no bootstrap: the full data's excess only")
    if tested:
        how += ("\nin the set: not worse than the best by the fold test (worse on k of n "
                "folds; one-sided, 5%), or p_best >= 5%")
    unit = " squared return units" if deciding in ("heldout", "e_value") else ""
    ax.set_title(f"{summary.segment}: {summary.verdict}, chosen {summary.chosen}; best score "
                 f"{summary.best} ({sig(best.score if best else math.nan)}{unit})\n{how}",
                 fontsize=10)
    pick = summary.space(summary.chosen)
    passed = pick is not None and pick.n_state is not None and core_passed_over(
        (pick.n_state, pick.edf),
        [(x.n_state, x.edf) for x in spaces if x.equivalent and x.n_state is not None])
    handles = [
        matplotlib.patches.Patch(color=SET_SHADE, label="equivalent set"),
        matplotlib.lines.Line2D([], [], color=CHOSEN_COLOUR, lw=3, marker="o",
                                label="chosen (most compact of the set's core: worse on at "
                                      "most half the folds)" if passed
                                else "chosen (most compact in the set)"),
        matplotlib.lines.Line2D([], [], color=EQUIVALENT_COLOUR, lw=2, marker="o",
                                label="in the set"),
        matplotlib.lines.Line2D([], [], color=OUT_COLOUR, lw=2, marker="o",
                                label="not in the set"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    return fig


# --- the learning curve: the decision on growing subsets of the demonstrations ----------------
def curve_figure(curves: list[LearningCurve], path: Path) -> Path:
    """Save the learning curve of every segment (`curve_plot`)."""
    return _save(curve_plot(curves), path)


def curve_plot(curves: list[LearningCurve]):
    """One panel per segment: the equivalent set's size against the demonstrations used (the
    eligible spaces dashed), each rung labelled with the space it selected; red where that is
    the final choice, grey where it is another."""
    n = len(curves)
    cols = min(3, max(n, 1))
    rows = math.ceil(max(n, 1) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.3 * rows + 0.6),
                             layout="constrained", squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, c in zip(axes.ravel(), curves):
        final = c.selected[-1] if c.selected else None
        ax.plot(c.n_demos, c.n_eligible, ls="--", color=OUT_COLOUR, lw=1.0)
        ax.plot(c.n_demos, c.set_size, color=EQUIVALENT_COLOUR, lw=1.5, zorder=2)
        same = np.array([s == final and s is not None for s in c.selected])
        ax.scatter(c.n_demos[same], c.set_size[same], color=CHOSEN_COLOUR, s=40, zorder=3)
        ax.scatter(c.n_demos[~same], c.set_size[~same], facecolor="white",
                   edgecolor=OUT_COLOUR, s=40, zorder=3, linewidths=1.5)
        for xd, ys, name in zip(c.n_demos, c.set_size, c.selected):
            ax.annotate(name or "none", (xd, ys), xytext=(0, 7), textcoords="offset points",
                        fontsize=6.5, ha="center", rotation=20,
                        color=CHOSEN_COLOUR if name == final and name else "#505050")
        ax.set_xscale("log")
        ax.set_xticks(c.n_demos)
        ax.set_xticklabels([f"{d}\n{f} folds" for d, f in zip(c.n_demos, c.n_folds)],
                           fontsize=8)
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        top = int(max(c.n_eligible.max(initial=1), c.set_size.max(initial=1)))
        ax.set_ylim(0, top + 1.5)
        ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        ax.set_xlim(c.n_demos.min() / 1.25, c.n_demos.max() * 1.25)
        ax.set_title(f"{c.segment}: {c.verdict[-1] or 'none eligible'}, {final or 'none'}",
                     fontsize=9)
        ax.set_xlabel("demonstrations used")
        ax.set_ylabel("spaces in the equivalent set")
        ax.grid(alpha=0.3)
    handles = [
        matplotlib.lines.Line2D([], [], color=EQUIVALENT_COLOUR, lw=1.5,
                                label="equivalent set's size"),
        matplotlib.lines.Line2D([], [], color=OUT_COLOUR, ls="--", label="eligible spaces"),
        matplotlib.lines.Line2D([], [], color=CHOSEN_COLOUR, marker="o", ls="",
                                label="selects the final choice"),
        matplotlib.lines.Line2D([], [], color=OUT_COLOUR, marker="o", ls="", mfc="white",
                                label="selects another space (named)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    fig.suptitle("The decision on the first demonstrations: where the answer stops changing",
                 fontsize=10)
    return fig


def chain_figure(chain: pl.DataFrame, path: Path) -> Path:
    """Save the chained task's episodes (`chain_plot`)."""
    return _save(chain_plot(chain), path)


def chain_plot(chain: pl.DataFrame):
    """One row per episode of `evaluate --chain`, one column per skill in order: green where the
    skill reached its goal, orange where the learned switch handed over with its goal not
    holding, red where the episode failed at its horizon, grey where it never ran; each cell
    labelled with the steps the skill took."""
    skills = chain.select("skill_index", "skill", "space").unique().sort("skill_index")
    demos = sorted(chain["demo_id"].unique())
    code = {"reached": 3, "switched": 2, "failed": 1, "not_run": 0}
    grid = np.zeros((len(demos), skills.height))
    steps = np.full(grid.shape, -1)
    col = {k: j for j, k in enumerate(skills["skill_index"])}
    for r in chain.iter_rows(named=True):
        i, j = demos.index(r["demo_id"]), col[r["skill_index"]]
        state = ("switched" if r["end_reason"] == "switch" and r["goal_residual"] != 0 else
                 "reached" if r["reached"] else
                 "not_run" if r["end_reason"] == "not_run" else "failed")
        grid[i, j] = code[state]
        if state != "not_run":
            steps[i, j] = r["end_step"] - r["start_step"] + 1
    colours = matplotlib.colors.ListedColormap([NOT_RUN_COLOUR, FAILED_COLOUR, SWITCHED_COLOUR,
                                                REACHED_COLOUR])
    fig, ax = plt.subplots(figsize=(1.2 * skills.height + 2.5, 0.32 * len(demos) + 1.8),
                           layout="constrained")
    ax.imshow(grid, cmap=colours, vmin=0, vmax=3, aspect="auto")
    for (i, j), n in np.ndenumerate(steps):
        if n >= 0:
            ax.text(j, i, str(n), ha="center", va="center", fontsize=7, color="white")
    ax.set_xticks(np.arange(-0.5, skills.height), minor=True)
    ax.set_yticks(np.arange(-0.5, len(demos)), minor=True)
    ax.grid(which="minor", color="white", lw=1.5)
    ax.tick_params(which="minor", length=0)
    ax.set_xticks(range(skills.height))
    ax.set_xticklabels([f"{k}\n{s}" for k, s in zip(skills["skill"], skills["space"])],
                       fontsize=7)
    ax.set_yticks(range(len(demos)))
    ax.set_yticklabels(demos, fontsize=7)
    done = chain.group_by("demo_id").agg(pl.col("task_success").first())["task_success"]
    ax.set_title(f"The task chained from the learned policies: {int(done.sum())} of "
                 f"{len(demos)} episodes done (cells: steps the skill took)", fontsize=9)
    handles = [matplotlib.patches.Patch(color=REACHED_COLOUR, label="goal reached"),
               matplotlib.patches.Patch(color=FAILED_COLOUR, label="failed at its horizon"),
               matplotlib.patches.Patch(color=NOT_RUN_COLOUR, label="not run")]
    if (grid == code["switched"]).any():
        handles.insert(1, matplotlib.patches.Patch(
            color=SWITCHED_COLOUR, label="learned switch, goal not held"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8,
               frameon=False)
    return fig


def policy_figure(segment: str, traces: list[PolicyTrace], demo_id: str, path: Path) -> Path:
    """Save the sample against the policy fit, one panel per motor variable."""
    return _save(policy_plot(segment, traces, demo_id), path)


def policy_plot(segment: str, traces: list[PolicyTrace], demo_id: str):
    """The policy figure (a matplotlib Figure, one axis per motor variable)."""
    n = len(traces)
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 1.9 * n + 0.8), sharex=True, squeeze=False,
                             layout="constrained")
    for ax, tr in zip(axes[:, 0], traces):
        ax.plot(tr.t_s, tr.demonstrated, lw=3.0, color="#202020", label="demonstrated (sample)")
        ax.plot(tr.t_s, tr.fitted, lw=1.4, color=CHOSEN_COLOUR, label="policy fit")
        ax.set_ylabel(f"{tr.variable}\n({unit_of(tr.variable)})", fontsize=8)
        ax.grid(alpha=0.3)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel(f"simulation time (s), demonstration {demo_id}")
    fig.suptitle(f"{segment}: sample and policy fit in the chosen space {traces[0].abstraction}")
    return fig


@dataclass(frozen=True)
class FigureJob:
    """One figure to draw: its file name, the segment it belongs to (None: the run's), and its
    drawing into a directory (returns the file's path there)."""

    name: str
    segment: str | None
    draw: Callable[[Path], Path]


def figure_jobs(content: ReportContent, n_demos: int,
                boundaries: list[DemoBoundaries] | None = None,
                n_draws: int | None = None,
                chain: pl.DataFrame | None = None) -> list[FigureJob]:
    """Every figure of the report, not drawn yet: per segment (in skill order) the decision
    (heldout_<segment>.png, where a space is eligible), the trends and the policy fit; then
    learning_curve.png (when select made a learning curve) and segments.png (`boundaries`:
    report with segments="auto"). n_draws: the bootstrap's resamples (for the titles)."""
    jobs = []
    for k, seg in enumerate(content.segments, start=1):
        summary = content.summary_of(seg)
        if summary is not None and summary.spaces:
            name = f"heldout_{_file_part(seg)}.png"
            jobs.append(FigureJob(name, seg, lambda d, s=summary, n=name: heldout_figure(
                s, content.deciding, d / n, n_draws)))
        trends = content.trends_of(seg)
        if trends:
            name = f"trends_{k}_{_file_part(seg)}.png"
            jobs.append(FigureJob(name, seg, lambda d, t=trends, s=seg, n=name: trend_figure(
                s, t, n_demos, d / n)))
        traces = content.policies_of(seg)
        if traces:
            name = f"policy_{k}_{_file_part(seg)}.png"
            jobs.append(FigureJob(name, seg, lambda d, t=traces, s=seg, n=name: policy_figure(
                s, t, content.demo_id, d / n)))
    if content.curves:
        jobs.append(FigureJob(CURVE_FILE, None,
                              lambda d: curve_figure(content.curves, d / CURVE_FILE)))
    if boundaries:
        jobs.append(FigureJob(BOUNDARIES_FILE, None, lambda d: boundaries_figure(
            boundaries, d / BOUNDARIES_FILE, content.demo_id)))
    if chain is not None and chain.height:
        jobs.append(FigureJob(CHAIN_FIGURE, None, lambda d: chain_figure(chain, d / CHAIN_FIGURE)))
    return jobs


def write_figures(content: ReportContent, out_dir: str | Path, n_demos: int,
                  boundaries: list[DemoBoundaries] | None = None, n_draws: int | None = None,
                  done: Callable[[Path], None] = lambda path: None) -> list[Path]:
    """Draw every figure of `figure_jobs` into `out_dir`; `done(path)` after each (progress).
    Returns their paths, in the jobs' order."""
    out_dir = Path(out_dir)
    paths = []
    for job in figure_jobs(content, n_demos, boundaries, n_draws):
        paths.append(job.draw(out_dir))
        done(paths[-1])
    # A figure of an earlier report that this one did not redraw (a segment no longer in the
    # selection) would pass for a current one: remove it.
    for old in [*out_dir.glob("trends_*.png"), *out_dir.glob("policy_*.png"),
                *out_dir.glob("heldout_*.png"), out_dir / CURVE_FILE, out_dir / BOUNDARIES_FILE,
                out_dir / CHAIN_FIGURE]:
        if old not in paths:
            old.unlink(missing_ok=True)
    return paths


def boundaries_figure(demos: list[DemoBoundaries], path: str | Path,
                      shown: str | None = None) -> Path:
    """One row per demonstration: the recorded boundaries (black, upper half) against the
    detected ones (red, lower half), over the control step; the shown demonstration bold."""
    n = max(1, len(demos))
    fig, ax = plt.subplots(figsize=(11, 1.0 + 0.32 * n))
    for i, d in enumerate(demos):
        y = n - 1 - i
        ax.vlines(d.recorded_starts, y, y + 0.45, colors="black", linewidth=2.0)
        ax.vlines(d.detected_starts, y - 0.45, y, colors="#e62828", linewidth=1.2)
        last = d.detected[-1].end if d.detected else d.first_step
        ax.hlines(y, d.first_step, last, colors="0.8", linewidth=0.6)
    ax.set_yticks([n - 1 - i for i in range(len(demos))])
    ax.set_yticklabels([d.demo_id for d in demos], fontsize=7)
    for label, d in zip(ax.get_yticklabels(), demos):
        if d.demo_id == shown:
            label.set_fontweight("bold")
    ax.set_xlabel("control step")
    n_rec = sum(len(d.recorded_starts) for d in demos)
    n_det = sum(len(d.detected_starts) for d in demos)
    ax.set_title(f"segment boundaries: recorded (black, {n_rec}) against detected by "
                 f"`sas-pipe segment` (red, {n_det})", fontsize=10)
    ax.set_ylim(-0.7, n - 0.3)
    fig.tight_layout()
    return _save(fig, path)
