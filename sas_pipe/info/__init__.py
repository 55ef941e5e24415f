"""`sas-pipe info RUN`: what a run directory holds, read from its files and manifest."""

from __future__ import annotations

from pathlib import Path

from sas_pipe import constants as C
from sas_pipe.errors import RunDirError, SasPipeError


def describe(run_dir: str | Path) -> list[str]:
    """Lines saying which stages are done, the demonstrations, configs and chosen spaces."""
    # polars and the stages' readers load when `info` runs, not for `sas-pipe info --help`
    from sas_pipe.api import Run

    run = Run(run_dir)
    if run.path.exists() and not run.path.is_dir():
        raise RunDirError(run.path, "is a file, not a run directory", "give a directory path")
    if not run.path.is_dir():
        raise RunDirError(run.path, "no such run directory", "give an existing run directory")
    stages = run.manifest.get("stages", {})   # one line (ManifestError) if it is damaged
    lines = [f"run: {run.path}"]
    rec = stages.get("record", {})
    logs = run.logs()
    lines.append(f"record: {len(logs)} log(s) in {C.LOGS_DIR}/" + (
        f"; seeds {min(rec['seeds'])}-{max(rec['seeds'])}, {len(rec.get('failed', {}))} failed"
        if rec.get("seeds") else ""))
    tables = run.feature_tables()
    if tables:
        from sas_pipe.artifacts.features import stale_tables

        try:
            steps = str(run.features().select("step").collect().height)
        except Exception:  # noqa: BLE001  (a damaged table: select names it; info goes on)
            steps = "?"
        stale = sorted(stale_tables(run.path, tables))
        lines.append(f"featurize: {len(tables)} table(s), {steps} control steps in "
                     f"{C.FEATURES_DIR}/" + _failed(stages.get("featurize", {}), "log")
                     + (f"; {len(stale)} out of date with their logs ({', '.join(stale[:3])}"
                        f"{', ...' if len(stale) > 3 else ''}): run `sas-pipe featurize "
                        f"{run.path}`" if stale else ""))
    else:
        lines.append("featurize: not run")
    try:
        summary = _selection_summary(run.path)
    except SasPipeError:
        lines.append("select: not run")
    else:
        left_out = summary.get("left_out") or {}
        lines.append(f"select: criterion {summary.get('criterion')}, "
                     f"{summary.get('n_demos')} demonstration(s)"
                     + (f", {len(left_out)} table(s) left out" if left_out else ""))
        verdicts = summary.get("verdicts") or {}
        for segment, name in run.chosen().items():   # in skill order, not selection.json's
            lines.append(f"  {segment}: {name or '(none eligible)'}"
                         + _verdict_suffix(verdicts.get(segment)))
    report = stages.get("report")
    lines.append(f"report: {run.path / C.REPORT_DIR / 'report.rrd'} (demo "
                 f"{report.get('demo_id')})" if report and (run.path / C.REPORT_DIR).is_dir()
                 else "report: not run")
    try:
        ev = run.evaluation()
    except SasPipeError:
        lines.append("evaluate: not run")
    else:
        lines.append(f"evaluate: {ev.height} rollout(s)"
                     + _failed(stages.get("evaluate", {}), "rollout"))
    return lines


def demonstration_lines(run_dir: str | Path) -> list[str]:
    """One line per demonstration (`info -v`): its log and whether its feature table exists."""
    from sas_pipe.api import Run
    from sas_pipe.logs.sources import logs_by_id

    run = Run(run_dir)
    tables = {p.stem for p in run.feature_tables()}
    return [f"  {demo_id}: log {log.name}, "
            + ("feature table" if demo_id in tables else "no feature table")
            for demo_id, log in sorted(logs_by_id(run.path / C.LOGS_DIR).items())]


def _verdict_suffix(verdict: dict | None) -> str:
    """" (clear)", " (equivalent: A, B)", " (undecided: ...)" from selection.json's `verdicts`
    entry of a segment ("" for a selection without verdicts)."""
    if not isinstance(verdict, dict) or not verdict.get("verdict"):
        return ""
    members = [m for m in verdict.get("equivalent") or [] if m]
    return (f" ({verdict['verdict']}" + (f": {', '.join(members)}" if len(members) > 1 else "")
            + ")")


def _failed(entry: dict, noun: str) -> str:
    """The suffix "; N noun(s) failed" from a stage's manifest entry (the batch policy's list)."""
    failed = entry.get("failed") or {}
    return f"; {len(failed)} {noun}(s) failed in the last run" if failed else ""


def _selection_summary(run_dir: Path) -> dict:
    from sas_pipe.artifacts.selection import load_summary  # as in describe

    return load_summary(run_dir)
