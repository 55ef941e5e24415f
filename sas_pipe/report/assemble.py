"""Turn the stage outputs into what the report draws (`model.ReportContent`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import polars as pl

from sas_pipe.errors import InputFileError
from sas_pipe.report.features import FeatureTable
from sas_pipe.report.model import LearningCurve, PolicyTrace, ReportContent, Trend, with_excess
from sas_pipe.report.selection import SelectionOutputs
from sas_pipe.report.summary import summarise, summary_markdown
from sas_pipe.robot.registry import skills_naming


def segment_order(table: pl.DataFrame) -> tuple[str, ...]:
    """The robot's skill order first (the skills of the registered robot whose skills the
    table's labels are, else the default robot's: `skills_naming`), then any others in table
    order."""
    present = list(dict.fromkeys(table["segment"].to_list()))
    skills = skills_naming(present) or skills_naming(())
    return tuple([s for s in skills if s in present] + [s for s in present if s not in skills])


def segment_times(frame: pl.DataFrame, segment: str) -> np.ndarray:
    """Times (s) of the demonstration's samples in `segment`, in step order."""
    rows = frame.filter(pl.col("segment") == segment)
    if "step" in rows.columns:
        rows = rows.sort("step")
    return rows["t"].to_numpy().astype(np.float64)


def learning_curves(curve: pl.DataFrame, segments: tuple[str, ...]) -> list[LearningCurve]:
    """curve.parquet per segment (in `segments`' order), one point per rung: fewest
    demonstrations first."""
    out = []
    for seg in segments:
        rows = curve.filter(pl.col("segment") == seg) if curve.height else curve
        if rows.height == 0:
            continue
        rungs = rows.group_by("n_folds", maintain_order=True).agg(
            pl.col("n_demos").max(), pl.col("set_size").max(),
            pl.col("eligible").sum().alias("n_eligible"),
            pl.col("abstraction").filter(pl.col("selected")).first().alias("selected"),
            pl.col("verdict").drop_nulls().first()).sort("n_folds")
        out.append(LearningCurve(
            seg, rungs["n_demos"].to_numpy().astype(np.int64),
            rungs["n_folds"].to_numpy().astype(np.int64),
            rungs["set_size"].to_numpy().astype(np.int64),
            rungs["n_eligible"].to_numpy().astype(np.int64),
            tuple(rungs["selected"].to_list()), tuple(rungs["verdict"].to_list())))
    return out


def assemble(features: FeatureTable, sel: SelectionOutputs, *, demo_id: str, run_dir: str,
             blob_camera: str = "left") -> ReportContent:
    """What the report shows; its summary_markdown has no figure links yet (`with_summary`)."""
    table, frame = sel.table, features.frame
    segments = segment_order(table)
    summaries = summarise(table, segments, sel.deciding, sel.info.get("verdicts"))
    chosen = {s.segment: s.chosen for s in summaries}
    trends: list[Trend] = []
    policies: list[PolicyTrace] = []
    for seg in segments:
        t_seg = segment_times(frame, seg)
        seg_rows = table.filter(pl.col("segment") == seg)
        eligible = dict(zip(seg_rows["abstraction"].to_list(), seg_rows["eligible"].to_list()))
        seg_trends = sel.trends.filter(pl.col("segment") == seg)
        these: list[Trend] = []
        for (name,), g in seg_trends.group_by(["abstraction"], maintain_order=True):
            g = g.sort("step")
            step = g["step"].to_numpy().astype(np.int64)
            t = np.full(step.shape, np.nan)
            on = (step >= 0) & (step < len(t_seg))
            t[on] = t_seg[step[on]]
            these.append(Trend(seg, name, step, g["error"].to_numpy().astype(np.float64), t,
                               chosen=name == chosen.get(seg),
                               eligible=bool(eligible.get(name, True))))
        trends += with_excess(these)
        name = chosen.get(seg)
        if name is None or len(t_seg) == 0:
            continue
        rows = frame.filter(pl.col("segment") == seg)
        if "step" in rows.columns:
            rows = rows.sort("step")
        variables, fitted = sel.policy_outputs(seg, name, rows)
        missing = [v for v in variables if v not in rows.columns]
        if missing:
            raise InputFileError(f"feature table of {demo_id}",
                                 f"no column {missing[0]!r}, a motor variable of {name} in {seg}; "
                                 "featurize and select the same run")
        for j, var in enumerate(variables):
            demonstrated = rows[var].cast(pl.Float64).to_numpy()
            policies.append(PolicyTrace(seg, name, var, t_seg, demonstrated,
                                        np.asarray(fitted[:, j], dtype=np.float64)))
    content = ReportContent(demo_id, segments, trends, policies, summaries, "", blob_camera,
                            learning_curves(sel.curve, segments), sel.deciding)
    return with_summary(content, sel, run_dir)


def with_summary(content: ReportContent, sel: SelectionOutputs, run_dir: str,
                 figures: dict[str | None, list[str]] | None = None) -> ReportContent:
    """`content` with its summary.md, linking `figures` ({segment: paths relative to
    summary.md}, the run-wide ones under None)."""
    markdown = summary_markdown(content.summaries, sel.table, demo_id=content.demo_id,
                                run_dir=run_dir, deciding=sel.deciding, info=sel.info,
                                figures=figures)
    return replace(content, summary_markdown=markdown)
