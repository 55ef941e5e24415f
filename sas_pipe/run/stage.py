"""`run`: record, featurize, select and report on the built-in default, one stage after another.

Every stage skips what is already complete, so `run` stopped at any point (Ctrl-C, a killed
process) and run again finishes only what is missing and ends with the same results.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from sas_pipe.engine import EngineConfig
from sas_pipe.errors import BatchError
from sas_pipe.run.config import RunConfig
from sas_pipe.runlock import locks_run

DEFAULT_RUN_DIR = Path("runs/default")


@dataclass
class RunResult:
    lines: list[str] = field(default_factory=list)
    chosen: dict[str, str | None] = field(default_factory=dict)
    recording: Path | None = None


@locks_run("run")
def run(run_dir: str | Path = DEFAULT_RUN_DIR, cfg: RunConfig | None = None,
        engine: EngineConfig | None = None,
        echo: Callable[[str], None] = lambda line: None,
        echo_items: Callable[[list[str]], None] = lambda lines: None) -> RunResult:
    """All four stages over `run_dir`; `echo` receives each stage's summary line as it ends,
    `echo_items` its lines per item (demonstration, table, space: `sas-pipe run -v`).

    Items that fail in a stage (sas_pipe.batch) do not stop the job: the later stages run on
    what was written, and BatchError names every failed item at the end (exit 4)."""
    # imported when the command runs, so that `sas-pipe --help` imports no stage
    from sas_pipe.featurize.stage import featurize
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.record.stage import record
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report
    from sas_pipe.select.choices import choice_lines, space_lines
    from sas_pipe.select.stage import select

    cfg = cfg or RunConfig()
    engine = engine or EngineConfig(progress=False)
    run_dir = Path(run_dir)
    result = RunResult()

    def say(line: str) -> None:
        result.lines.append(line)
        echo(line)

    failures: dict[str, str] = {}

    def partial(stage, *args, **kwargs):
        """The batch policy across stages: a stage's failed items are kept for the end and
        the next stage runs on what the stage wrote; a stage that wrote nothing stops run."""
        try:
            return stage(*args, **kwargs)
        except BatchError as exc:
            if exc.result is None:
                raise BatchError("run", {**failures, **exc.failures}) from None
            failures.update(exc.failures)
            return exc.result

    rec = partial(record, run_dir, None, engine, demos=cfg.demos, seed=cfg.seed,
                  keep_failed=cfg.keep_failed)
    echo_items(rec.item_lines())
    say(rec.line())
    feat = partial(featurize, run_dir, None, engine)
    echo_items(feat.item_lines())
    say(feat.line())
    select_cfg = SelectConfig()
    sel = partial(select, run_dir, select_cfg, engine)
    result.chosen = dict(sel.chosen)
    echo_items(space_lines(sel.selection))
    for line in choice_lines(sel.selection, select_cfg.criterion, select_cfg.best_by):
        say(line)
    if sel.up_to_date:
        say(f"select: up to date ({sel.out_dir})")
    rep = report(run_dir, ReportConfig(), progress=engine.progress)
    result.recording = rep.recording
    if rep.up_to_date:
        say(f"report: up to date ({rep.recording.parent})")
    echo_items([f"  {path}" for path in rep.figures])
    say(f"summary: {rep.summary}")
    say(f"recording: {rep.recording}")
    if failures:
        raise BatchError("run", failures, result)
    return result
