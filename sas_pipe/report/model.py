"""What the report draws, as plain arrays: the same objects feed the Rerun recording and the PNGs.

Building these from the stage outputs (`assemble.py`) is kept apart from drawing them
(`recording.py`, `figures.py`), so each drawing can be tested on small exact inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class Trend:
    """One abstraction's error after every sample of one segment (the paper's Figs. 4 to 6).

    step: (n,) int, sample index within the segment, from 0. error: (n,) the value error after
    that sample. t_s: (n,) s, the shown demonstration's time of that sample where it has one
    (NaN past the end of its segment), so the trend lines up with the demonstration's timeline.
    """

    segment: str
    abstraction: str
    step: np.ndarray
    error: np.ndarray
    t_s: np.ndarray
    chosen: bool
    eligible: bool
    excess: np.ndarray | None = None  # (n,) error minus the lowest eligible error at that step


def with_excess(trends: list[Trend]) -> list[Trend]:
    """The same trends, each with its excess over the lowest eligible error at every step.

    The errors of one segment share a large offset (e_value omits the sum of squared returns),
    so their differences, the ranking, are invisible on the raw scale; the excess shows them.
    """
    if not trends:
        return []
    n = max(int(t.step.max()) + 1 if len(t.step) else 0 for t in trends)
    grid = np.full((len(trends), n), np.nan)
    for i, t in enumerate(trends):
        grid[i, t.step] = t.error
    pool = [i for i, t in enumerate(trends) if t.eligible] or list(range(len(trends)))
    floor = np.fmin.reduce(grid[pool], axis=0)  # fmin skips steps a space has no value for
    return [replace(t, excess=t.error - floor[t.step]) for t in trends]


@dataclass(frozen=True)
class PolicyTrace:
    """One action column of a segment's chosen space: the demonstration against the fitted policy.

    variable: the column (a.<program>.<v>, the change of command level v per control step, or
    m.<program>.<v> for an absolute-command fit); t_s: (n,) s, the steps of the shown
    demonstration inside the segment; demonstrated and fitted: (n,) in the column's units
    (figures.unit_of: m/s, rad/s, m for the gripper's set-point; "per step" for a columns).
    """

    segment: str
    abstraction: str
    variable: str
    t_s: np.ndarray
    demonstrated: np.ndarray
    fitted: np.ndarray


@dataclass(frozen=True)
class SegmentSummary:
    """The decision for one segment and the numbers behind it, all as select wrote them.

    error, runner_up_error: the deciding criterion's score of the chosen space and of the
    runner-up (select's rank 2); margin, relative_margin: select's `margin` and `margin_rel` of
    the chosen row (runner-up minus chosen; relative to the scale select judges near-ties on);
    criteria: {criterion column: value of the chosen space}; winners: {criterion column:
    abstraction select ranks first by it}; near_ties: abstractions select flagged as near-ties
    of the chosen one (by their bootstrap win rate, or the margin without a bootstrap).
    """

    segment: str
    chosen: str | None
    motor: str | None
    error: float
    runner_up: str | None
    runner_up_error: float
    margin: float = float("nan")
    relative_margin: float = float("nan")
    criteria: dict[str, float] = field(default_factory=dict)
    winners: dict[str, str | None] = field(default_factory=dict)
    near_ties: tuple[str, ...] = ()
    n_eligible: int = 0
    n_demos: int = 0
    n_samples: int = 0
    win_rate: float = float("nan")   # share of bootstrap resamples the chosen space wins


@dataclass(frozen=True)
class ReportContent:
    """Everything one report shows, for one demonstration."""

    demo_id: str
    segments: tuple[str, ...]
    trends: list[Trend]
    policies: list[PolicyTrace]
    summaries: list[SegmentSummary]
    summary_markdown: str
    blob_camera: str

    def trends_of(self, segment: str) -> list[Trend]:
        return [t for t in self.trends if t.segment == segment]

    def policies_of(self, segment: str) -> list[PolicyTrace]:
        return [p for p in self.policies if p.segment == segment]
