"""Which criterion predicts closed-loop success: per segment, the Spearman rank correlation
between each criterion's ranking of the evaluated spaces and their success rates.

A criterion is lower-is-better, so the correlation is taken between minus its score and the
success rate: +1 means the criterion orders the spaces exactly as their success does. Ties in
success (common: many spaces at 0/10) get average ranks (scipy.stats.spearmanr). Undefined
(NaN) with fewer than 3 evaluated spaces or when every space has the same success rate.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import polars as pl

from sas_pipe.model.config import CRITERION_COLUMNS as SELECT_COLUMNS

# criterion name -> selection.parquet column (lower is better); e_policy and heldout_policy
# choose nothing, but whether the policy fit's own error predicts success is worth seeing.
# (select's default criterion first, the order of the printed and stored rows)
CRITERION_COLUMNS = {**{c: SELECT_COLUMNS[c] for c in ("heldout", "paper", "bic")},
                     "e_policy": "e_policy", "heldout_policy": "heldout_policy"}
SCHEMA = {"segment": pl.String, "segment_index": pl.Int32, "criterion": pl.String,
          "n_spaces": pl.Int64, "spearman": pl.Float64, "p_value": pl.Float64}


def success_rates(table: pl.DataFrame) -> pl.DataFrame:
    """(segment, abstraction, successes, rollouts, rate) of the policies (not the replays),
    from held-out starts when there are any."""
    t = table.filter(pl.col("role") != "replay")
    if t.filter(pl.col("heldout")).height:
        t = t.filter(pl.col("heldout"))
    return (t.group_by("segment_index", "segment", "abstraction")
            .agg(pl.col("success").sum().alias("successes"), pl.len().alias("rollouts"),
                 pl.col("success").mean().alias("rate"))
            .sort("segment_index", "abstraction"))


def spearman(score: np.ndarray, rate: np.ndarray) -> tuple[float, float]:
    """(rho, p) between -score and rate; NaN where undefined."""
    ok = np.isfinite(score) & np.isfinite(rate)
    if ok.sum() < 3 or np.ptp(rate[ok]) == 0 or np.ptp(score[ok]) == 0:
        return math.nan, math.nan
    # imported here: scipy.stats costs about a second of every import of this module, and
    # select, which reads no correlation, imports it through artifacts.selection
    from scipy.stats import spearmanr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = spearmanr(-score[ok], rate[ok])
    return float(res.statistic), float(res.pvalue)


def correlations(table: pl.DataFrame, selection: pl.DataFrame) -> pl.DataFrame:
    """One row per (segment, criterion) with the evaluated spaces' Spearman correlation."""
    rates = success_rates(table)
    rows = []
    for seg in dict.fromkeys(rates["segment"].to_list()):
        r = rates.filter(pl.col("segment") == seg)
        sel = selection.filter(pl.col("segment") == seg)
        joined = r.join(sel, on=["segment", "abstraction"], how="inner", suffix="_sel")
        for crit, col in CRITERION_COLUMNS.items():
            if col not in joined.columns:
                continue
            score = joined[col].cast(pl.Float64).fill_null(math.nan).to_numpy()
            rho, p = spearman(score, joined["rate"].to_numpy().astype(np.float64))
            rows.append({"segment": seg, "segment_index": int(r["segment_index"][0]),
                         "criterion": crit, "n_spaces": joined.height, "spearman": rho,
                         "p_value": p})
    return pl.DataFrame(rows, schema=SCHEMA) if rows else pl.DataFrame(schema=SCHEMA)


def markdown(corr: pl.DataFrame) -> list[str]:
    """A table: segments down, criteria across, rho (n spaces)."""
    if corr.height == 0:
        return []
    crits = list(dict.fromkeys(corr["criterion"].to_list()))
    out = [("Spearman rank correlation between each criterion's ranking of the evaluated "
            "spaces and their closed-loop success rate (+1: the criterion orders them as "
            "success does; n/a: fewer than 3 spaces, or all succeeded equally):"), "",
           "| segment | spaces | " + " | ".join(crits) + " |",
           "| --- | --- |" + " --- |" * len(crits)]
    for seg in dict.fromkeys(corr["segment"].to_list()):
        rows = {r["criterion"]: r for r in corr.filter(pl.col("segment") == seg).iter_rows(
            named=True)}
        n = max(r["n_spaces"] for r in rows.values())
        cells = ["n/a" if (r := rows.get(c)) is None or not math.isfinite(r["spearman"])
                 else f"{r['spearman']:+.2f}" for c in crits]
        out.append(f"| {seg} | {n} | " + " | ".join(cells) + " |")
    means = []
    for c in crits:
        v = corr.filter((pl.col("criterion") == c) & pl.col("spearman").is_not_nan())["spearman"]
        means.append(f"{v.mean():+.2f}" if len(v) else "n/a")
    out.append("| mean over segments | | " + " | ".join(means) + " |")
    return out
