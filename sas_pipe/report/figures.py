"""Static PNG figures of the report's plots (matplotlib, Agg: no display needed).

trends_<k>_<segment>.png: (a) the value error after every sample of the segment for every
eligible space, (b) the last samples, the lowest-error spaces only (the paper's Figs. 4 to 6).
segments.png (report with segments="auto"): every demonstration's recorded segment boundaries
against the ones `sas-pipe segment` detected.
policy_<k>_<segment>.png: the demonstrated action (thick) against the fitted policy's output, one
panel per action column of the chosen space (the paper's Figs. 7 and 8, which plot changes in
torque): with select's default motor programs the actions are a.<program>.*, the change of
each command level per control step; with `--actions absolute`, the levels m.<program>.*.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: figures are files, never windows

import matplotlib.pyplot as plt
import numpy as np

from sas_pipe.constants import ACTION_PREFIX
from sas_pipe.fsutil import atomic_output
from sas_pipe.report.boundaries import DemoBoundaries
from sas_pipe.report.model import PolicyTrace, ReportContent, Trend, with_excess

BOUNDARIES_FILE = "segments.png"   # detected against recorded boundaries (segments="auto")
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


def trend_plot(segment: str, trends: list[Trend], n_demos: int):
    """The trend figure (a matplotlib Figure with two axes, (a) and (b))."""
    if any(t.excess is None for t in trends):
        trends = with_excess(trends)
    shown = [t for t in trends if t.eligible] or trends
    chosen = [t for t in shown if t.chosen]
    others = [t for t in shown if not t.chosen]
    fig, (ax_all, ax_tail) = plt.subplots(1, 2, figsize=(13.5, 4.8), layout="constrained",
                                          gridspec_kw={"width_ratios": [3, 2]})

    def colour(t: Trend):
        return OTHER_COLOURS[others.index(t) % len(OTHER_COLOURS)]

    for t in others:
        ax_all.plot(t.step, t.error, lw=1.0, color=colour(t), label=t.abstraction)
    for t in chosen:
        ax_all.plot(t.step, t.error, lw=3.2, color=CHOSEN_COLOUR, label=f"{t.abstraction} (chosen)",
                    zorder=5)
    # The segment's last step adds its +1000 reward, which moves every error by orders of
    # magnitude; a symmetric log axis keeps the steps before it readable.
    ax_all.set_yscale("symlog", linthresh=1.0)
    ax_all.set_title(f"(a) {segment}: value error after each sample (symmetric log axis)")
    ax_all.set_xlabel("sample in segment")
    ax_all.set_ylabel(f"value error e_value (summed over {n_demos} demo{'s' * (n_demos != 1)})")
    ax_all.grid(alpha=0.3)
    ax_all.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)

    # (b) the paper's Fig. 4b: the last samples, the spaces lowest at the segment's end (and
    # always the chosen one). The errors share a large negative offset (the dropped R^2 term),
    # so this panel plots each one's excess over the lowest eligible error at that step.
    def last(t: Trend) -> float:
        f = t.error[np.isfinite(t.error)]
        return float(f[-1]) if f.size else np.inf

    best = sorted(shown, key=last)[:TAIL_SHOWN]
    best += [t for t in chosen if t not in best]
    n_max = max((int(t.step.max()) + 1 for t in shown if len(t.step)), default=0)
    start = max(0, n_max - TAIL_SAMPLES)
    for t in sorted(best, key=last):
        style = ({"lw": 3.2, "color": CHOSEN_COLOUR, "zorder": 5} if t.chosen
                 else {"lw": 1.2, "color": colour(t)})
        keep = t.step >= start
        ax_tail.plot(t.step[keep], t.excess[keep],
                     label=f"{t.abstraction}{' (chosen)' if t.chosen else ''}", **style)
    ax_tail.set_title(f"(b) last {n_max - start} samples, {len(best)} lowest at the end")
    ax_tail.set_xlabel("sample in segment")
    ax_tail.set_ylabel("e_value minus the lowest e_value at that sample")
    ax_tail.grid(alpha=0.3)
    ax_tail.legend(fontsize=7, loc="best")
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
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel(f"simulation time (s), demonstration {demo_id}")
    fig.suptitle(f"{segment}: sample and policy fit in the chosen space {traces[0].abstraction}")
    return fig


def write_figures(content: ReportContent, out_dir: str | Path, n_demos: int,
                  boundaries: list[DemoBoundaries] | None = None) -> list[Path]:
    """All figures of the report into `out_dir`; returns their paths in segment order (then
    segments.png, when `boundaries` are given: report with segments="auto")."""
    out_dir = Path(out_dir)
    paths = []
    for k, seg in enumerate(content.segments, start=1):
        trends = content.trends_of(seg)
        if trends:
            paths.append(trend_figure(seg, trends, n_demos,
                                      out_dir / f"trends_{k}_{_file_part(seg)}.png"))
        traces = content.policies_of(seg)
        if traces:
            paths.append(policy_figure(seg, traces, content.demo_id,
                                       out_dir / f"policy_{k}_{_file_part(seg)}.png"))
    # A figure of an earlier report that this one did not redraw (a segment no longer in the
    # selection) would pass for a current one: remove it.
    if boundaries:
        paths.append(boundaries_figure(boundaries, out_dir / BOUNDARIES_FILE, content.demo_id))
    for old in [*out_dir.glob("trends_*.png"), *out_dir.glob("policy_*.png"),
                out_dir / BOUNDARIES_FILE]:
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
