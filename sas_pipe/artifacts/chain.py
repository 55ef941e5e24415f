"""RUN/evaluate/chain.parquet: the task chained from the learned policies (`evaluate --chain`),
one row per episode and skill; its schema, reader, writer and printed summary."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import polars as pl

from sas_pipe.artifacts.evaluation import EVALUATE_DIR, EVALUATION_FILE
from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import atomic_output

CHAIN_FILE = "chain.parquet"
# the chained episodes' executed paths beside their demonstrations' (evaluation's PATHS_SCHEMA:
# segment "chain", role "chosen" for the chained policies, "replay" for the demonstration's
# logged path over the same skills), for the report's recording
CHAIN_PATHS_FILE = "chain_paths.parquet"
CHAIN_SEGMENT = "chain"

CHAIN_SCHEMA = {
    "demo_id": pl.String, "seed": pl.Int64, "heldout": pl.Boolean, "skill_index": pl.Int32,
    "skill": pl.String, "space": pl.String, "start_step": pl.Int64, "end_step": pl.Int64,
    "max_steps": pl.Int64, "reached": pl.Boolean, "end_reason": pl.String,
    "goal_residual": pl.Float64, "off_support_frac": pl.Float64, "task_success": pl.Boolean,
    "wall_s": pl.Float64,
}


def chain_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / EVALUATE_DIR / CHAIN_FILE


def chain_paths_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / EVALUATE_DIR / CHAIN_PATHS_FILE


def write_chain(table: pl.DataFrame, path: Path) -> None:
    """Written atomically: a complete table or none."""
    with atomic_output(path) as tmp:
        table.write_parquet(tmp)


def load_chain(run_dir: str | Path) -> pl.DataFrame:
    """RUN/evaluate/chain.parquet; a one-line error if `evaluate --chain` has not run."""
    path = chain_path(run_dir)
    if not path.is_file():
        raise RunDirError(run_dir, f"no {EVALUATE_DIR}/{CHAIN_FILE}",
                          "run `sas-pipe evaluate RUN_DIR --chain` first")
    return pl.read_parquet(path)


def skill_rates(evaluation: pl.DataFrame, demos: list[str], skills: list[str],
                spaces: dict[str, str]) -> dict[str, tuple[int, int]] | None:
    """skill -> (successes, rollouts) of each skill's chained space in evaluate's own
    per-segment rollouts (evaluation.parquet) from the same starts; None unless every skill
    has a rollout from every one of them."""
    out = {}
    for skill in skills:
        rows = evaluation.filter((pl.col("segment") == skill)
                                 & (pl.col("abstraction") == spaces[skill])
                                 & (pl.col("role") != "replay")
                                 & pl.col("demo_id").is_in(demos)).unique("demo_id")
        if rows.height != len(demos):
            return None
        out[skill] = (int(rows["success"].sum()), rows.height)
    return out


@dataclass
class ChainResult:
    """What `evaluate --chain` made: the table, where it is, the per-skill rates of the same
    spaces from the same starts in evaluation.parquet (None when it lacks them), and the
    episodes that failed to run (name -> cause)."""

    table: pl.DataFrame
    path: Path
    rates: dict[str, tuple[int, int]] | None
    failures: dict[str, str]

    @property
    def bound(self) -> float | None:
        """The product of the per-skill success rates: what the chain would reach if each
        skill's success were independent of the others' (NaN-free; None without rates)."""
        if self.rates is None:
            return None
        return math.prod(s / n for s, n in self.rates.values())

    def lines(self) -> list[str]:
        t = self.table
        episodes = t.group_by("demo_id", maintain_order=True).agg(
            pl.col("task_success").first(), pl.col("reached").sum().alias("n_reached"),
            pl.len().alias("n_skills"),
            pl.col("skill").filter(pl.col("end_reason") == "horizon").first().alias("failed"))
        n = episodes.height
        ok = int(episodes["task_success"].sum())
        out = [f"evaluate --chain: {n} episode(s) -> {self.path}"]
        for r in episodes.iter_rows(named=True):
            what = ("task done" if r["task_success"] else
                    f"failed in {r['failed']}" if r["failed"] else "not done")
            out.append(f"  {r['demo_id']}: {r['n_reached']}/{r['n_skills']} skills, {what}")
        skills = per_skill(t)
        out.append("reached per skill (of the episodes that got to it): " + ", ".join(
            f"{r['skill']} {r['space']} {r['reached']}/{r['ran']}"
            for r in skills.iter_rows(named=True)))
        if int(skills["switched"].sum()):
            out.append("learned switch, handovers with the skill's goal test holding there: "
                       + ", ".join(f"{r['skill']} {r['goal_held']}/{r['switched']}"
                                   for r in skills.iter_rows(named=True) if r["switched"]))
        line = f"task success: {ok}/{n} ({100 * ok / n:.0f}%)" if n else "task success: -"
        if self.rates is not None:
            line += (f"; bound, the product of the per-skill rates from the same starts in "
                     f"{EVALUATION_FILE}: {100 * self.bound:.0f}% (" + ", ".join(
                         f"{s} {k}/{m}" for s, (k, m) in self.rates.items()) + ")")
        else:
            line += (f"; no bound: {EVALUATION_FILE} lacks these spaces' rollouts from these "
                     "starts (run evaluate without --chain on the same starts)")
        out.append(line)
        if self.failures:
            out.append(f"{len(self.failures)} episode(s) failed to run (one line each on "
                       "stderr); the others are in chain.parquet")
        return out


def per_skill(table: pl.DataFrame) -> pl.DataFrame:
    """skill_index, skill, space, reached (episodes whose skill reached its goal, or with the
    learned switch handed over), ran (the episodes that got to it), switched (handed over by
    the learned switch) and goal_held (of those, where its goal test held), in skill order."""
    switched = pl.col("end_reason") == "switch"
    return table.group_by("skill_index", "skill", "space").agg(
        pl.col("reached").sum().alias("reached"),
        (pl.col("end_reason") != "not_run").sum().alias("ran"),
        switched.sum().alias("switched"),
        (switched & (pl.col("goal_residual") == 0)).sum().alias("goal_held")
    ).sort("skill_index")


def read_chain(run_dir: str | Path) -> pl.DataFrame | None:
    """RUN/evaluate/chain.parquet, or None where `evaluate --chain` has not run (report)."""
    path = chain_path(run_dir)
    return pl.read_parquet(path) if path.is_file() else None


def chain_section(run_dir: str | Path, figure: str | None = None) -> str:
    """The markdown section report appends to summary.md: "" if `evaluate --chain` has not
    run. Per skill in order: the space, how often it reached its goal of the episodes that got
    to it; then the task's success with the bound from evaluation.parquet where it has one, and
    a link to `figure` (relative to summary.md) where one was drawn."""
    t = read_chain(run_dir)
    if t is None:
        return ""
    episodes = t.group_by("demo_id").agg(pl.col("task_success").first())
    ok, n = int(episodes["task_success"].sum()), episodes.height
    skills = per_skill(t)
    learned = bool(int(skills["switched"].sum()))
    how = ("the learned switch (a classifier of the robot's features) handing over to the next "
           "skill" if learned else "the next skill taking over when the current one's goal "
           "test holds")
    intro = (f"From {n} held-out start(s), the chosen space's policy of every skill in order, "
             f"{how}, an episode failing at a skill's horizon.")
    lines = ["", "## The task, chained (`evaluate --chain`)", "", intro, "",
             "| skill | space | reached | of the episodes that got to it |"
             + (" handed over with its goal test holding |" if learned else ""),
             "| --- | --- | --- | --- |" + (" --- |" if learned else "")]
    lines += [f"| {r['skill']} | {r['space']} | {r['reached']} | {r['ran']} |"
              + (f" {r['goal_held']} of {r['switched']} |" if learned else "")
              for r in skills.iter_rows(named=True)]
    line = f"\n**Task success: {ok} of {n}.**"
    evaluation = Path(run_dir) / EVALUATE_DIR / EVALUATION_FILE
    if evaluation.is_file():
        spaces = dict(zip(skills["skill"], skills["space"]))
        rates = skill_rates(pl.read_parquet(evaluation), sorted(episodes["demo_id"]),
                            list(skills["skill"]), spaces)
        bound = ChainResult(t, chain_path(run_dir), rates, {}).bound
        if bound is not None:
            line += (f" Its bound, the product of the skills' own success rates from the same "
                     f"starts: {100 * bound:.0f} %.")
    lines.append(line)
    if figure is not None:
        lines.append(f"\nFigure: [{Path(figure).name}]({figure})")
    return "\n".join(lines) + "\n"
