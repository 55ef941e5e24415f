"""RUN/evaluate/: evaluation.parquet (one row per rollout), paths.parquet (the executed paths)
and criteria.parquet (which criterion predicts success), their schemas, readers and the
summary.md section report appends."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.correlation import markdown as markdown_correlation
from sas_pipe.artifacts.correlation import success_rates
from sas_pipe.errors import RunDirError

ROLES = ("chosen", "runner_up", "worst")
OTHER_ROLE = "other"      # an evaluated space that is neither chosen, runner-up nor worst

EVALUATE_DIR = "evaluate"


EVALUATION_FILE = "evaluation.parquet"


CRITERIA_FILE = "criteria.parquet"      # per segment and criterion: Spearman vs success


PATHS_FILE = "paths.parquet"


PATH_KEY = "_path"


PATHS_SCHEMA = {
    "demo_id": pl.String, "segment": pl.String, "role": pl.String, "abstraction": pl.String,
    "step": pl.Int64, "base_x": pl.Float64, "base_y": pl.Float64, "base_z": pl.Float64,
    "wrist_x": pl.Float64, "wrist_y": pl.Float64, "wrist_z": pl.Float64,
}


REPLAY_ROLE = "replay"


REPLAY_NAME = "demonstration"   # the replay's "abstraction": the logged commands themselves


SHOWN_ROLES = (*ROLES, REPLAY_ROLE)


ROLE_ORDER = (*ROLES, OTHER_ROLE, REPLAY_ROLE)


SCHEMA = {
    "demo_id": pl.String, "seed": pl.Int64, "heldout": pl.Boolean, "segment": pl.String,
    "segment_index": pl.Int32, "role": pl.String, "abstraction": pl.String,
    "motor": pl.String, "rank": pl.Int64, "success": pl.Boolean, "steps": pl.Int64,
    "demo_steps": pl.Int64, "max_steps": pl.Int64, "step_ratio": pl.Float64,
    "goal_residual": pl.Float64, "action_dist": pl.Float64, "off_support_frac": pl.Float64,
    "path_dist_base_m": pl.Float64,
    "path_dist_wrist_m": pl.Float64, "end_dist_base_m": pl.Float64,
    "end_dist_wrist_m": pl.Float64, "wall_s": pl.Float64, "rollout_log": pl.String,
    "handoff": pl.Boolean, "handoff_control": pl.Boolean,
}


def paths_frame(rows: list[dict]) -> pl.DataFrame:
    """paths.parquet: the executed base and wrist-marker positions (world, m) of every rollout,
    one row per state (step 0 = the segment's start state), for drawing beside the
    demonstration."""
    parts = []
    for r in rows:
        base = np.asarray(r[PATH_KEY]["base"], float).reshape(-1, 3)
        wrist = np.asarray(r[PATH_KEY]["wrist"], float).reshape(-1, 3)
        n = len(base)
        parts.append(pl.DataFrame({
            "demo_id": [r["demo_id"]] * n, "segment": [r["segment"]] * n,
            "role": [r["role"]] * n, "abstraction": [r["abstraction"]] * n,
            "step": np.arange(n, dtype=np.int64),
            "base_x": base[:, 0], "base_y": base[:, 1], "base_z": base[:, 2],
            "wrist_x": wrist[:, 0], "wrist_y": wrist[:, 1], "wrist_z": wrist[:, 2]},
            schema=PATHS_SCHEMA))
    return pl.concat(parts) if parts else pl.DataFrame(schema=PATHS_SCHEMA)


@dataclass
class EvaluateResult:
    table: pl.DataFrame
    path: Path
    failures: dict[str, str]
    correlation: pl.DataFrame | None = None    # correlate.correlations (criteria.parquet)

    def medians(self) -> dict[str, tuple[float, int]]:
        """segment -> (median successes over the evaluated spaces, how many spaces), where
        more than the chosen, runner-up and worst were evaluated (--spaces all)."""
        rates = success_rates(self.table)
        out = {}
        if not self.table.filter(pl.col("role") == OTHER_ROLE).height:
            return out
        for seg in dict.fromkeys(rates["segment"].to_list()):
            r = rates.filter(pl.col("segment") == seg)
            out[seg] = (float(r["successes"].median()), r.height)
        return out

    def success_table(self) -> pl.DataFrame:
        """Per segment and role: successes, rollouts, success rate, mean step ratio of the
        successful ones (held-out start states only when there are any)."""
        t = self.table
        if t.filter(pl.col("heldout")).height:
            t = t.filter(pl.col("heldout"))
        return (t.group_by("segment_index", "segment", "role", "abstraction")
                .agg(pl.col("success").sum().alias("successes"), pl.len().alias("rollouts"),
                     pl.col("success").mean().alias("rate"),
                     pl.col("step_ratio").filter(pl.col("success")).mean().alias("step_ratio"),
                     pl.col("action_dist").mean().alias("action_dist"),
                     pl.col("path_dist_base_m").mean().alias("path_dist_base_m"),
                     pl.col("path_dist_wrist_m").mean().alias("path_dist_wrist_m"))
                .with_columns(pl.col("role").replace_strict(
                    {r: i for i, r in enumerate(ROLE_ORDER)}, return_dtype=pl.Int32)
                    .alias("_r"))
                .sort("segment_index", "_r", "abstraction").drop("_r"))

    def markdown(self) -> str:
        """A summary.md section: success rate per segment, chosen vs runner-up vs worst."""
        st = self.success_table()
        held = self.table.filter(pl.col("heldout")).height > 0
        n_demos = self.table.filter(pl.col("heldout") == held)["demo_id"].n_unique()
        horizon = float((self.table["max_steps"] / self.table["demo_steps"]).max())
        intro = (f"Closed-loop rollouts from the segment start states of {n_demos} "
                 f"{'held-out' if held else 'in-fit'} demonstration(s) (`sas-pipe evaluate`); "
                 "success = the demonstrator's goal test within "
                 f"{horizon:.2g}x the demonstrated length.")
        med = self.medians()
        n_demo = self.table.filter(pl.col("heldout") == held)["demo_id"].n_unique()
        head = "| segment | chosen | runner-up | worst | "
        head += ("median eligible | demonstration replayed |" if med else
                 "demonstration replayed |")
        out = ["## Fitted policies in the simulator", "", intro, "", head,
               "| --- |" + " --- |" * (5 if med else 4)]
        for seg in dict.fromkeys(st["segment"].to_list()):
            rows = {r["role"]: r for r in st.filter(pl.col("segment") == seg).iter_rows(
                named=True)}
            cells = ["-" if (r := rows.get(role)) is None else
                     f"{r['abstraction']}: {r['successes']}/{r['rollouts']}"
                     for role in ROLES]
            if med:
                m = med.get(seg)
                cells.append("-" if m is None else f"{m[0]:g}/{n_demo} (of {m[1]} spaces)")
            r = rows.get(REPLAY_ROLE)
            cells.append("-" if r is None else f"{r['successes']}/{r['rollouts']}")
            out.append(f"| {seg} | " + " | ".join(cells) + " |")
        corr = markdown_correlation(self.correlation) if self.correlation is not None else []
        if corr:
            out += [""] + corr
        return "\n".join(out) + "\n"

    def lines(self) -> list[str]:
        """The printed table: one line per segment, chosen vs runner-up vs worst."""
        st = self.success_table()
        held = self.table.filter(pl.col("heldout")).height > 0
        kind = "held-out" if held else "in-fit"
        shown = self.table.filter(pl.col("heldout") == held)
        first = (f"evaluate: {shown.height} rollouts from {shown['demo_id'].n_unique()} "
                 f"{kind} demonstration(s) -> {self.path}")
        out = [first]
        head = f"{'segment':<11} " + " ".join(f"{r:<38}" for r in SHOWN_ROLES[:-1]) + \
            " replay"
        out.append(head.rstrip())
        for seg in dict.fromkeys(st["segment"].to_list()):
            rows = {r["role"]: r for r in st.filter(pl.col("segment") == seg).iter_rows(
                named=True)}
            cells = []
            for role in SHOWN_ROLES:
                r = rows.get(role)
                name = "" if role == REPLAY_ROLE or r is None else f"{r['abstraction']} "
                cells.append("-" if r is None else
                             f"{name}{r['successes']}/{r['rollouts']} "
                             f"({100 * r['rate']:.0f}%)")
            out.append(f"{seg:<11} " + " ".join(f"{c:<38}" for c in cells).rstrip())
        med = self.medians()
        if med:
            out.append("median successes over the evaluated eligible spaces: " + ", ".join(
                f"{seg} {m:g} of {k}" for seg, (m, k) in med.items()))
        if self.correlation is not None and self.correlation.height:
            out.append("Spearman(criterion ranking, success) per segment:")
            for seg in dict.fromkeys(self.correlation["segment"].to_list()):
                c = self.correlation.filter(pl.col("segment") == seg)
                out.append(f"  {seg:<11} " + "  ".join(
                    f"{r['criterion']} {r['spearman']:+.2f}" if math.isfinite(r["spearman"])
                    else f"{r['criterion']} n/a" for r in c.iter_rows(named=True)))
        out += self.handoff_lines()
        if self.failures:
            out.append(f"{len(self.failures)} rollout(s) failed to run (one line each on "
                       "stderr); the others are in evaluation.parquet")
        return out

    def handoff_lines(self) -> list[str]:
        """With --handoff: per segment, each space's handoffs (the next segment's controller
        reached its goal from the rollout's end; the last segment: its goal test) and the
        no-policy control (that controller from the segment's own start)."""
        t = self.table
        if "handoff" not in t.columns or t["handoff"].is_null().all():
            return []
        held = t.filter(pl.col("heldout")) if t["heldout"].any() else t
        out = [("handoff (next segment's controller from the rollout's end) | no-policy "
                "control (from the segment's start):")]
        for seg in dict.fromkeys(held["segment"].to_list()):
            rows = held.filter((pl.col("segment") == seg) & pl.col("handoff").is_not_null())
            cells = [f"{r['abstraction']} {r['handoffs']}/{r['n']}" for r in rows.group_by(
                "role", "abstraction").agg(pl.col("handoff").sum().alias("handoffs"),
                                           pl.len().alias("n"))
                .with_columns(pl.col("role").replace_strict(
                    {r: i for i, r in enumerate(ROLE_ORDER)}, return_dtype=pl.Int32)
                    .alias("_r")).sort("_r", "abstraction").iter_rows(named=True)]
            ctl = held.filter(pl.col("segment") == seg).unique("demo_id")["handoff_control"]
            ctl = ctl.drop_nulls()
            cells.append(f"control {int(ctl.sum())}/{ctl.len()}" if ctl.len() else
                         "control - (last segment: the handoff is its goal test)")
            out.append(f"  {seg:<11} " + ", ".join(cells))
        return out


def load_evaluation(run_dir: str | Path) -> EvaluateResult:
    """RUN/evaluate/evaluation.parquet as an EvaluateResult (for report and users)."""
    path = Path(run_dir) / EVALUATE_DIR / EVALUATION_FILE
    if not path.is_file():
        raise RunDirError(run_dir, f"no {EVALUATE_DIR}/{EVALUATION_FILE}",
                          "run `sas-pipe evaluate RUN_DIR` first")
    corr = path.parent / CRITERIA_FILE
    return EvaluateResult(pl.read_parquet(path), path, {},
                          pl.read_parquet(corr) if corr.is_file() else None)


def summary_section(run_dir: str | Path) -> str:
    """The markdown section report appends to summary.md: "" if the run was not evaluated."""
    if not (Path(run_dir) / EVALUATE_DIR / EVALUATION_FILE).is_file():
        return ""
    return "\n" + load_evaluation(run_dir).markdown()
