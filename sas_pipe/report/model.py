"""What the report draws, as plain arrays: the same objects feed the Rerun recording and the PNGs.

Building these from the stage outputs (`assemble.py`) is kept apart from drawing them
(`recording.py`, `figures.py`), so each drawing can be tested on small exact inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

# the task chained from the learned policies (evaluate --chain), one of the figures
CHAIN_FIGURE = "chain.png"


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
class SpaceScore:
    """One eligible space of a segment under select's decision, as selection.parquet has it.

    score: the deciding criterion (held-out value error by default, squared return units;
    lower is better). excess: (5th, 50th, 95th percentile) over the bootstrap resamples of the
    paired relative excess (score - best's) / |best's| (0 for the best; NaN without a
    bootstrap); excess_full: the same on the full data, from the scores. criteria: {criterion
    column: value} for every criterion of the table. rank_A: the value fit's numerical rank,
    of n_functions (the basis functions the fit kept, `n_kept`, else `n_basis`).
    """

    abstraction: str
    motor: str | None
    n_state: int | None
    edf: float
    score: float
    rank: int | None
    p_best: float
    p_not_worse: float
    excess: tuple[float, float, float]
    excess_full: float
    equivalent: bool
    selected: bool
    criteria: dict[str, float] = field(default_factory=dict)
    rank_A: int | None = None
    n_functions: int | None = None
    # the fold test's evidence (select's folds_worse of folds_compared; None without one)
    folds_worse: int | None = None
    folds_compared: int | None = None

    @property
    def rank_short(self) -> bool:
        """The value fit's A has a lower rank than the functions it was solved in: the solve
        rests on the ridge."""
        return (self.rank_A is not None and self.n_functions is not None
                and self.rank_A < self.n_functions)


@dataclass(frozen=True)
class SegmentSummary:
    """The decision for one segment, all as select wrote it (report recomputes none of it).

    verdict: "clear" (the equivalent set is one space), "equivalent" (several), "undecided"
    (most eligible spaces, or too few demonstrations); None where no space is eligible.
    chosen: select's `selected` space, the most compact of the equivalent set's core; best: rank 1
    by the deciding criterion on the full data (may differ from chosen). spaces: the eligible
    spaces in rank order; ineligible: the others (their motor program idle in the segment),
    in library order. winners: {criterion column: the space it ranks first}. n_folds: the
    held-out folds; more_demos: select's estimate of the demonstrations that would likely
    separate the set (None: not estimated, or the set is one space).
    """

    segment: str
    verdict: str | None
    chosen: str | None
    motor: str | None
    best: str | None
    spaces: tuple[SpaceScore, ...] = ()
    ineligible: tuple[str, ...] = ()
    winners: dict[str, str | None] = field(default_factory=dict)
    n_demos: int = 0
    n_samples: int = 0
    n_folds: int | None = None
    more_demos: int | None = None

    @property
    def equivalent(self) -> tuple[str, ...]:
        """The equivalent set, in rank order."""
        return tuple(s.abstraction for s in self.spaces if s.equivalent)

    @property
    def n_eligible(self) -> int:
        return len(self.spaces)

    def space(self, name: str | None) -> SpaceScore | None:
        return next((s for s in self.spaces if s.abstraction == name), None)

    @property
    def p_best(self) -> float:
        """The chosen space's share of resamples in which it scores best (NaN: no bootstrap)."""
        chosen = self.space(self.chosen)
        return chosen.p_best if chosen is not None else float("nan")


@dataclass(frozen=True)
class LearningCurve:
    """One segment's decision on growing subsets of the demonstrations (select's curve.parquet).

    n_demos, n_folds, set_size, n_eligible: (k,) per rung, fewest demonstrations first;
    selected, verdict: the rung's selected space and verdict (None where none is eligible).
    """

    segment: str
    n_demos: np.ndarray
    n_folds: np.ndarray
    set_size: np.ndarray
    n_eligible: np.ndarray
    selected: tuple[str | None, ...]
    verdict: tuple[str | None, ...]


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
    curves: list[LearningCurve] = field(default_factory=list)
    deciding: str = "heldout"     # the criterion column that decided

    def summary_of(self, segment: str) -> SegmentSummary | None:
        return next((s for s in self.summaries if s.segment == segment), None)

    def trends_of(self, segment: str) -> list[Trend]:
        return [t for t in self.trends if t.segment == segment]

    def policies_of(self, segment: str) -> list[PolicyTrace]:
        return [p for p in self.policies if p.segment == segment]
