"""The decision per segment, as select wrote it, and summary.md: the answer first, then why.

Nothing of the decision is recomputed here: the chosen space is select's `selected` row (the
most compact space of the segment's equivalent set's core), the set its `equivalent` rows, the
verdict its `verdict`, the bootstrap's shares and intervals its `p_best`, `p_not_worse` and
`excess_lo/median/hi`, the winner under each criterion its `rank_<criterion>` 1. Every
criterion is lower-is-better (the paper's e_value, a BIC, a held-out error); they are shown
side by side so that a disagreement between them is said, not hidden.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import polars as pl

from sas_pipe.model.config import CRITERION_COLUMNS
from sas_pipe.report.model import SegmentSummary, SpaceScore

DECIDING = "heldout"
# The selection criteria select reports side by side (docs/select.md), by column: the paper's
# value error, a BIC of the value fit, the held-out error.
CRITERIA = tuple(CRITERION_COLUMNS.values())
RANK_COLUMNS = {col: f"rank_{crit}" for crit, col in CRITERION_COLUMNS.items()}
# What each criterion is, and its unit, as the summary names them.
LABELS = {"heldout": "held-out value error", "e_value": "the paper's in-sample e_value",
          "bic": "BIC"}
SHORT = {"heldout": "held-out error", "e_value": "e_value", "bic": "BIC"}
UNITS = {"heldout": "squared return units", "e_value": "squared return units",
         "bic": "dimensionless"}
# select's default (SelectConfig.verdict_min_folds): fewer folds and the verdict is undecided.
MIN_FOLDS = 5


def criteria_columns(table: pl.DataFrame, deciding: str = DECIDING,
                     names: tuple[str, ...] = CRITERIA) -> list[str]:
    """The criteria present in the table, the deciding one first."""
    present = [c for c in names if c in table.columns]
    return ([deciding] if deciding in table.columns else []) + [c for c in present
                                                                 if c != deciding]


def _f(row: Mapping | None, col: str) -> float:
    if row is None or row.get(col) is None:
        return math.nan
    return float(row[col])


def _i(row: Mapping, col: str) -> int | None:
    v = row.get(col)
    return None if v is None else int(v)


def _space(row: Mapping, best_score: float, crits: list[str]) -> SpaceScore:
    score = _f(row, "score")
    full = ((score - best_score) / abs(best_score)
            if math.isfinite(score) and math.isfinite(best_score) and best_score != 0
            else math.nan)
    kept = _i(row, "n_kept") if "n_kept" in row else None
    return SpaceScore(
        abstraction=row["abstraction"], motor=row.get("motor"), n_state=_i(row, "n_state"),
        edf=_f(row, "edf_value"), score=score, rank=_i(row, "rank"),
        p_best=_f(row, "p_best"), p_not_worse=_f(row, "p_not_worse"),
        excess=(_f(row, "excess_lo"), _f(row, "excess_median"), _f(row, "excess_hi")),
        excess_full=full, equivalent=bool(row.get("equivalent")),
        selected=bool(row.get("selected")), criteria={c: _f(row, c) for c in crits},
        rank_A=_i(row, "rank_A"), n_functions=kept if kept is not None else _i(row, "n_basis"),
        folds_worse=_i(row, "folds_worse"), folds_compared=_i(row, "folds_compared") or None)


def summarise(table: pl.DataFrame, segments: Iterable[str], deciding: str = DECIDING,
              verdicts: Mapping[str, Mapping] | None = None) -> list[SegmentSummary]:
    """One SegmentSummary per segment of `segments` found in the selection table; `verdicts`:
    selection.json's (n_folds and more_demos per segment)."""
    crits = criteria_columns(table, deciding)
    verdicts = verdicts or {}
    out = []
    for seg in segments:
        rows = table.filter(pl.col("segment") == seg)
        if rows.height == 0:
            continue
        eligible = rows.filter(pl.col("eligible") & pl.col("rank").is_not_null()).sort("rank")
        chosen = next(eligible.filter(pl.col("selected")).iter_rows(named=True), None)
        best = next(eligible.iter_rows(named=True), None)
        best_score = _f(best, "score")
        winners = {c: next(iter(eligible.filter(pl.col(RANK_COLUMNS[c]) == 1)["abstraction"]),
                           None) for c in crits}
        v = verdicts.get(seg) or {}
        verdict = next((x for x in rows["verdict"] if x is not None), None) \
            if "verdict" in rows.columns else v.get("verdict")
        n_demos = int(rows["n_demos"].max() or 0)
        out.append(SegmentSummary(
            segment=seg, verdict=verdict,
            chosen=chosen["abstraction"] if chosen else None,
            motor=chosen.get("motor") if chosen else None,
            best=best["abstraction"] if best else None,
            spaces=tuple(_space(r, best_score, crits) for r in eligible.iter_rows(named=True)),
            ineligible=tuple(rows.filter(~pl.col("eligible"))["abstraction"]),
            winners=winners, n_demos=n_demos,
            n_samples=int(rows["n_samples"].max() or 0),
            n_folds=_i(v, "n_folds") if v.get("n_folds") is not None else None,
            more_demos=_i(v, "more_demos") if v.get("more_demos") is not None else None,
        ))
    return out


# --- numbers as a reader wants them --------------------------------------------------------
def sig(x: float | None, digits: int = 4) -> str:
    """`x` to `digits` significant digits: 27,300; 0.0314; -3.843e8 (outside 1e-3..1e6)."""
    if x is None or not math.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    mant, exp = f"{x:.{digits - 1}e}".split("e")   # rounded first: 999999 is 1.000e6
    mag = int(exp)
    if not -3 <= mag < 6:
        return f"{mant}e{mag}"
    decimals = digits - 1 - mag
    return f"{round(float(f'{mant}e{mag}'), decimals):,.{max(decimals, 0)}f}"


def pct(share: float | None) -> str:
    """A share of resamples: 51%, <1%, 0%, n/a."""
    if share is None or not math.isfinite(share):
        return "n/a"
    if 0 < share < 0.005:
        return "<1%"
    return f"{100 * share:.0f}%"


def signed_pct(x: float | None) -> str:
    """A relative excess: +11.1%, -2.05%, 0%."""
    if x is None or not math.isfinite(x):
        return "n/a"
    if x == 0:
        return "0%"
    return f"{'+' if x > 0 else '-'}{sig(100 * abs(x), 3)}%"


def excess_cell(s: SpaceScore) -> str:
    lo, mid, hi = s.excess
    if math.isfinite(mid):
        return f"{signed_pct(mid)} ({signed_pct(lo)} to {signed_pct(hi)})"
    return f"{signed_pct(s.excess_full)} (no bootstrap)"


def _names(names: Sequence[str]) -> str:
    return ", ".join(names) if names else "none"


def _join(words: Sequence[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


# --- the markdown ----------------------------------------------------------------------------
def answer_table(summaries: Sequence[SegmentSummary]) -> list[str]:
    """The first table: one line per segment (in the order given: skill order)."""
    lines = ["| segment | verdict | chosen space | equivalent set | p_best | demonstrations |",
             "| --- | --- | --- | --- | --- | --- |"]
    for s in summaries:
        verdict = s.verdict or "none eligible"
        if s.more_demos and s.verdict != "clear":
            verdict += f" (~{s.more_demos} demos to separate)"
        lines.append(f"| {s.segment} | {verdict} | {s.chosen or 'none'} "
                     f"| {_names(s.equivalent)} | {pct(s.p_best)} | {s.n_demos} |")
    return lines


def rule_text(deciding: str, n_draws: int | None, alpha: float,
              draws: str | None = None, test: str | None = None,
              choose_from: str | None = None, best_by: str | None = None) -> str:
    """The choice rule, in words; `draws`: select's `equivalence_draws` (folds, refit);
    `test`: its `equivalence_test` (signed_rank, sign, bootstrap; None: a selection made
    before the option, by the bootstrap); `choose_from`: its `choose_from` (set, core; None:
    before the option, the set); `best_by`: its `best_by` (sum, majority, majority_core;
    None: before the option, sum)."""
    crit = LABELS.get(deciding, deciding)
    resamples = f"{n_draws} bootstrap resamples" if n_draws else "bootstrap resamples"
    if deciding == "heldout":
        scored = ("Each eligible space (its motor program active in the segment) is scored by "
                  "its held-out value error: fitted on all folds of demonstrations but one, "
                  "its squared return errors summed over the fold left out, over every fold "
                  "(squared return units, lower is better).")
    else:
        scored = f"Each eligible space is scored by {crit} (lower is better)."
    if deciding == "heldout" and test in ("signed_rank", "sign"):
        how = ("Wilcoxon's exact signed-rank test on the log of the ratio of its held-out "
               "error to the best space's, fold by fold (each fold votes with the rank of its "
               "ratio: one catastrophic demonstration counts, but no more than the largest "
               "rank)" if test == "signed_rank" else
               "the exact sign test on the held-out folds (out when its error is above the "
               "best space's on too many folds; one vote a fold)")
        first = (f" A space that scores best in at least {pct(alpha)} of the {resamples} of "
                 "the folds (`p_best`) is in regardless." if n_draws else "")
        equivalence = (f"A space is in the segment's *equivalent set* unless {how} finds it "
                       f"worse than the best space at {pct(alpha)} (one-sided; its p-value is "
                       f"`p_not_worse`).{first} The space with the best score is always in.")
    elif n_draws == 0:
        equivalence = ("Without a bootstrap (`--bootstrap 0`), a space is in the segment's "
                       "*equivalent set* when its score is within select's near-tie margin of "
                       "the best space's; the space with the best score is always in.")
    else:
        how = {"folds": ", each scoring the full fit's held-out error on the folds drawn, "
                        "paired across spaces",
               "refit": ", each fit again on the folds drawn and scored on the ones left "
                        "out"}.get(draws or "", "") if deciding == "heldout" else ""
        equivalence = (f"The folds are drawn again with replacement ({resamples}{how}): a "
                       "space is in the segment's *equivalent set* when its score is at most "
                       f"the best space's in at least {pct(alpha)} of the resamples "
                       "(`p_not_worse`); the space with the best score is always in.")
    cored = choose_from == "core" and deciding == "heldout" and test in ("signed_rank", "sign")
    among = ("member of the set's core (the best space and the members worse than it on at "
             "most half of the folds the test compared)" if cored else "member of the set")
    if cored and best_by == "majority_core":
        among = ("member of the set around the fold majority's best (the space lower than "
                 "each other space on more of the folds, counted over the pairs of spaces; "
                 "ties by the summed error): it and the members worse than it on at most half "
                 "of the folds")
    if best_by == "majority" and deciding == "heldout":
        equivalence += (" The *best space* here is the fold majority's: the one lower than "
                        "each other space on more of the folds, counted over the pairs of "
                        "spaces (ties by the summed error), not necessarily the best score; "
                        "`p_best` is the share of resamples in which a space is that best.")
        equivalence = equivalence.replace("The space with the best score is always in.",
                                          "The best space is always in.")
    return (f"**How the space is chosen.** {scored} {equivalence} The chosen space is "
            f"the most compact {among}: the fewest state variables, then the fewest "
            "effective degrees of freedom of its value fit, then the highest `p_best` (the "
            "share of resamples in which it scores best). It is never a space outside the "
            "set, and it need not be the space with the best score. *clear*: the set is one "
            "space; *equivalent*: several, which the demonstrations do not tell apart (any of "
            "them will do); *undecided*: the set holds most eligible spaces, or the "
            "demonstrations are too few to separate any.")


def warnings(summaries: Sequence[SegmentSummary], info: Mapping) -> list[str]:
    """Warnings for the top of the summary: too few demonstrations for the folds, a
    single demonstration (no held-out error), rank-deficient fits."""
    out = []
    n_demos = int(info.get("n_demos") or max((s.n_demos for s in summaries), default=0))
    folds = info.get("heldout_folds")
    min_folds = int((info.get("config") or {}).get("verdict_min_folds") or MIN_FOLDS)
    if folds is not None and int(folds) < 2:
        out.append(f"> **Warning: {n_demos} demonstration(s), so no held-out error.** The "
                   "paper's in-sample e_value decided, which cannot tell modelling the skill "
                   "from telling the demonstrations apart; record more demonstrations "
                   "(`sas-pipe record RUN --demos 20`).")
    elif folds is not None and int(folds) < min_folds:
        out.append(f"> **Warning: only {n_demos} demonstrations, {folds} held-out folds.** "
                   f"With fewer than {min_folds} folds the bootstrap has too few distinct "
                   "resamples to separate spaces: every verdict is undecided. Record more "
                   "demonstrations (`sas-pipe record RUN --demos 20`).")
    short = [(s.segment, x) for s in summaries for x in s.spaces if x.rank_short]
    total = sum(s.n_eligible for s in summaries)
    if short:
        out.append(f"> **{len(short)} of {total} eligible value fits are rank-deficient** "
                   "(the rank of A is below the number of basis functions it was solved in): "
                   "their weights rest on the ridge. Each segment below names them.")
    return out


def _disagreement(s: SegmentSummary, deciding: str) -> str | None:
    """A sentence where another criterion's best space is not the deciding one's."""
    if s.best is None:
        return None
    others: dict[str, list[str]] = {}
    for col, name in s.winners.items():
        if col != deciding and name is not None and name != s.best:
            others.setdefault(name, []).append(LABELS.get(col, col))
    if not others:
        return None
    parts = []
    for name, labels in others.items():
        x = s.space(name)
        where = ("in the equivalent set" if x is not None and x.equivalent
                 else "outside the equivalent set")
        how = f", {signed_pct(x.excess_full)} over the best by {SHORT.get(deciding, deciding)}" \
            if x is not None else ""
        parts.append(f"{_join(labels)} rank{'s' * (len(labels) == 1)} {name} first "
                     f"({where}{how})")
    return (f"The criteria disagree: {'; '.join(parts)}; {LABELS.get(deciding, deciding)} "
            f"ranks {s.best} first.")


def segment_section(k: int, s: SegmentSummary, deciding: str, crits: Sequence[str],
                    figures: Sequence[str], min_folds: int = MIN_FOLDS) -> list[str]:
    head = f"### {k}. {s.segment}: "
    if s.chosen is None:
        lines = [head + "no eligible space", "",
                 f"No space's motor program was active in {s.segment}: nothing to choose."]
        if s.ineligible:
            lines += ["", f"Not eligible (motor program idle): {_names(s.ineligible)}."]
        return lines + [""]
    lines = [head + f"{s.verdict}, chosen {s.chosen}", ""]
    why = None
    if s.verdict != "clear" and s.more_demos:
        why = (f"About {s.more_demos} demonstrations would likely separate the set (select's "
               f"extrapolation of its learning curve; {s.n_demos} used).")
    elif s.verdict == "undecided" and s.n_folds is not None and s.n_folds < min_folds:
        why = (f"Too few demonstrations to separate spaces ({s.n_folds} folds; the warning "
               "above).")
    elif s.verdict == "undecided" and s.n_eligible > 1:
        why = ("select gives no estimate of how many demonstrations would separate the set "
               "(its learning curve is not shrinking as demonstrations are added, or there is "
               "no curve).")
    if why:
        lines += [why, ""]
    others = [c for c in crits if c != deciding]
    head_cells = (["rank", "space", "state vars", "edf", f"{SHORT.get(deciding, deciding)}",
                   "excess over best: median (5% to 95%)", "p_best", "p_not_worse", "set"]
                  + [SHORT.get(c, c) for c in others] + ["fit rank"])
    lines += ["| " + " | ".join(head_cells) + " |", "|" + " --- |" * len(head_cells)]
    for x in s.spaces:
        name = x.abstraction
        if x.selected:
            name = f"**{name}** (chosen)"
        if x.abstraction == s.best and not x.selected:
            name += " (best score)"
        fit_rank = (f"{x.rank_A} of {x.n_functions}" if x.rank_short
                    else "full" if x.rank_A is not None else "n/a")
        cells = ([str(x.rank) if x.rank is not None else "-", name,
                  str(x.n_state) if x.n_state is not None else "n/a", sig(x.edf, 3),
                  sig(x.score), excess_cell(x), pct(x.p_best), pct(x.p_not_worse),
                  "in" if x.equivalent else "out"]
                 + [sig(x.criteria.get(c, math.nan)) for c in others] + [fit_rank])
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if s.ineligible:
        lines += [f"Not eligible (motor program idle in {s.segment}): {_names(s.ineligible)}.",
                  ""]
    said = _disagreement(s, deciding)
    if said:
        lines += [said, ""]
    short = [x for x in s.spaces if x.rank_short]
    if short:
        lines += [f"Rank-deficient value fits ({len(short)} of {s.n_eligible}; the solve rests "
                  "on the ridge): " + ", ".join(f"{x.abstraction} {x.rank_A} of "
                                                f"{x.n_functions}" for x in short) + ".", ""]
    if figures:
        lines += ["Figures: " + ", ".join(f"[{f.rsplit('/', 1)[-1]}]({f})" for f in figures), ""]
    return lines


def summary_markdown(summaries: list[SegmentSummary], table: pl.DataFrame, *, demo_id: str,
                     run_dir: str, deciding: str = DECIDING, info: Mapping | None = None,
                     figures: Mapping[str | None, Sequence[str]] | None = None) -> str:
    """summary.md: the answer table, the rule, warnings, the figures, then each segment's spaces.

    info: selection.json (n_demos, heldout_folds, config); figures: {segment: its figures'
    paths relative to summary.md}, the run-wide ones under None."""
    info = info or {}
    figures = figures or {}
    crits = criteria_columns(table, deciding)
    config = info.get("config") or {}
    n_demos = int(info.get("n_demos") or max((s.n_demos for s in summaries), default=0))
    folds = info.get("heldout_folds")
    crit = LABELS.get(deciding, deciding)
    lines = [
        "# sas-pipe: the state space for each skill",
        "",
        (f"Run `{run_dir}`: {n_demos} demonstration{'s' * (n_demos != 1)}"
         + (f", {folds} held-out folds" if folds is not None else "")
         + f"; decided by {crit} ({UNITS.get(deciding, '')}, lower is better). The "
         f"recording's timeline shows `{demo_id}`."),
        "",
        *answer_table(summaries),
        "",
    ]
    for w in warnings(summaries, info):
        lines += [w, ""]
    lines += [rule_text(deciding, config.get("bootstrap_draws"),
                        float(config.get("equivalence_alpha") or 0.05),
                        config.get("equivalence_draws"), config.get("equivalence_test"),
                        config.get("choose_from"), config.get("best_by")), ""]
    lines += [("**Units.** Errors are in squared return units (the return: the discounted sum "
               "of rewards, by default -1 a step and +1000 at the segment's end). The paper's in-sample e_value, "
               "w'Aw - 2 w.b, leaves out the sum of squared returns, so it is large and "
               "negative and only its differences between spaces mean anything; BIC is "
               "dimensionless. `excess` is relative: (score - best's) / |best's|. "
               "`state vars`: the space's state variables; `edf`: its value fit's effective "
               "degrees of freedom; `fit rank`: the rank of A where it is short of the "
               "basis functions the fit was solved in (those its training data reach, "
               "select's `n_kept`, where select drops the others)."), ""]
    run_wide = list(figures.get(None, ()))
    if run_wide:
        lines += ["**Figures.** " + ", ".join(f"[{f.rsplit('/', 1)[-1]}]({f})"
                                              for f in run_wide)
                  + "; each segment's below.", ""]
    lines += ["## Each segment", ""]
    for k, s in enumerate(summaries, start=1):
        lines += segment_section(k, s, deciding, crits, figures.get(s.segment, ()),
                                 int(config.get("verdict_min_folds") or MIN_FOLDS))
    return "\n".join(lines).rstrip() + "\n"
