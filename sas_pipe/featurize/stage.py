"""The featurize stage: every log of a run through the abstraction programs, one table per log.

`featurize(run_dir, cfg, engine, logs=...)` is the stage; `featurize_log(...)` does one log (the
engine's work item) and `featurize_stream(...)` is the core, a log replayed into column lists
without writing a table (tests and evaluate use it).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from sas_pipe import __version__
from sas_pipe.artifacts.feature_table import (
    PROVENANCE_METADATA_KEY,
    build_frame,
    n_rows,
    read_metadata,
    write_table,
)
from sas_pipe.artifacts.run_robot import recorded_robot, robot_topics, with_robot_library
from sas_pipe.batch import Batch
from sas_pipe.constants import (
    ACTION_PREFIX,
    FEATURES_DIR,
    KEY_COLUMNS,
    LOGS_DIR,
    MOTOR_PREFIX,
    RANGES_METADATA_KEY,
)
from sas_pipe.digests import file_digest
from sas_pipe.engine import EngineConfig, run_tasks
from sas_pipe.errors import InputFileError, SasPipeError
from sas_pipe.featurize.config import (
    AUTO_CLOCK_ROLES,
    CLOCK_AUTO,
    DEFAULT_TOPICS,
    RATE_CLOCK_PREFIX,
    FeaturizeConfig,
)
from sas_pipe.fsutil import (
    atomic_output,
    ensure_writable_dir,
    remove_stale_temps,
    stage_entry,
    update_manifest,
)
from sas_pipe.logs.integrity import log_damage
from sas_pipe.logs.sources import LogSource, run_logs
from sas_pipe.programs.blob_detect import opencv_single_threaded
from sas_pipe.programs.choose import programs_for
from sas_pipe.programs.library import Library, load_library
from sas_pipe.programs.logfile import LogInfo, LogStream, absent_note, check_inputs
from sas_pipe.programs.program import ROLE_SEGMENT, Program, ProgramInputError
from sas_pipe.programs.registry import MOTORS, SENSORS
from sas_pipe.programs.step import StepFeaturizer
from sas_pipe.robot.registry import DEFAULT_ROBOT
from sas_pipe.runlock import locks_run

# kind, name, binding, parameters (the library's table): picklable, rebuilt in workers
ProgramSpec = tuple[str, str, str | None, dict[str, Any]]


def program_specs(programs: Sequence[Program]) -> list[ProgramSpec]:
    return [(p.kind, p.name, p.binding, p.params) for p in programs]


def build_programs(specs: Sequence[ProgramSpec]) -> list[Program]:
    return [(SENSORS if kind == "sensor" else MOTORS)[name](binding, params)
            for kind, name, binding, params in specs]


@dataclass
class StreamResult:
    """Column lists of one log's table, plus what the log said about itself."""

    columns: dict[str, list[Any]]
    feature_columns: list[str]
    info: LogInfo


def rate_of(clock: str) -> float | None:
    """The rate (Hz) of a fixed-rate clock (`rate:<Hz>`); None for a topic's clock."""
    return float(clock[len(RATE_CLOCK_PREFIX):]) if clock.startswith(RATE_CLOCK_PREFIX) else None


def clock_roles(clock: str) -> tuple[str, ...]:
    """The roles that may be the step clock, in order: `--clock auto`'s candidates, the one
    role given, or none (a fixed rate)."""
    if rate_of(clock) is not None:
        return ()
    return AUTO_CLOCK_ROLES if clock == CLOCK_AUTO else (clock,)


def stream_inputs(featurizer: StepFeaturizer, clock: str) -> dict[str, str]:
    """topic -> role of what a replay reads: the programs' inputs, the segment topic (the
    labels) and the clock's topic (each candidate's, with auto)."""
    inputs = dict(featurizer.input_topics)
    for role in clock_roles(clock):
        inputs.setdefault(featurizer.topics[role], role)
    return inputs


def open_stream(path: Path | LogSource, featurizer: StepFeaturizer, clock: str) -> LogStream:
    """The log opened for a replay with `clock` as the step clock (auto: the segment topic
    where the log has messages on it, else the joint states); the segment topic (the labels)
    may be absent unless it is the clock, and so may the programs' other inputs where the log
    has its clock (`programs_fed` then drops the programs that read them)."""
    clocks = [featurizer.topics[r] for r in clock_roles(clock)]
    return LogStream(path if isinstance(path, LogSource) else Path(path),
                     stream_inputs(featurizer, clock), clocks,
                     optional=[featurizer.topics[ROLE_SEGMENT]],
                     droppable=[t for t in featurizer.input_topics if t not in clocks])


def programs_fed(stream: LogStream, topics: dict[str, str], specs: Sequence[ProgramSpec]
             ) -> tuple[list[ProgramSpec], dict[str, str]]:
    """The programs the log can feed, and {program: why} for those it cannot (an input role's
    topic has no channel or no messages in the log). None left: the log's one error naming
    every missing input."""
    absent = {t for t in stream.absent if t != topics[ROLE_SEGMENT]}
    if not absent:
        return list(specs), {}
    role_of = {t: r for r, t in topics.items()}
    kept, dropped = [], {}
    for spec, program in zip(specs, build_programs(specs)):
        missing = [absent_note(stream.log, topics[r], r, topics.values())
                   for r in program.roles if topics[r] in absent]
        if missing:
            dropped[program.column_stem] = "; ".join(missing)
        else:
            kept.append(spec)
    if not kept:
        check_inputs(stream.log, {t: role_of[t] for t in absent})
    return kept, dropped


def clock_of(stream: LogStream, topics: dict[str, str], clock: str) -> str:
    """The role an opened stream's clock is (auto resolved for this log), or the rate clock."""
    if rate_of(clock) is not None:
        return clock
    return next(r for r in clock_roles(clock) if topics[r] == stream.clock_topic)


def featurize_stream(path: Path | LogSource, featurizer: StepFeaturizer,
                     clock: str = ROLE_SEGMENT) -> StreamResult:
    """Replay one log (a .mcap or a rosbag2 directory) through `featurizer`, one row per
    message on the `clock` role's topic (default: the segment topic); t is the time since the
    log's start. Without messages on the segment topic the label columns are null.

    All messages with the same log time are applied before that step's row is taken, whatever
    their order in the file; slower topics (the cameras) keep their latest message.
    """
    with open_stream(path, featurizer, clock) as log:
        return _replay(log, featurizer, rate_of(clock))


def _replay(log: LogStream, featurizer: StepFeaturizer,
            rate_hz: float | None = None) -> StreamResult:
    with opencv_single_threaded():
        if rate_hz is not None:
            return _replay_ticks(log, featurizer, rate_hz)
        return _replay_steps(log, featurizer)


def _update(log: LogStream, featurizer: StepFeaturizer, topic: str, t_ns: int,
            msg: Any) -> None:
    """Feed one message; a message a program cannot use names its channel and time."""
    try:
        featurizer.update(topic, msg)
    except ProgramInputError as exc:
        raise InputFileError(log.path, f"channel {topic} at t={t_ns / 1e9:.3f} s: "
                             f"{exc}") from None
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputFileError(log.path, f"channel {topic} at t={t_ns / 1e9:.3f} s: message "
                             f"does not have the expected fields ({exc})") from None


def _columns(rows: list[tuple[Any, ...]], feature_columns: list[str]) -> dict[str, list[Any]]:
    names = (*KEY_COLUMNS, *feature_columns)
    return ({c: list(v) for c, v in zip(names, zip(*rows))} if rows
            else {c: [] for c in names})


def _replay_steps(log: LogStream, featurizer: StepFeaturizer) -> StreamResult:
    """One row per message on the clock topic, after every message at or before its time."""
    demo_id = log.info.demo_id
    feature_columns = list(featurizer.columns())
    rows: list[tuple[Any, ...]] = []  # one per step: the key columns, then the features
    featurizer.reset()
    clock = log.clock_topic
    pending: int | None = None  # log time of a clock message whose row is not yet taken

    def take_row(t_ns: int) -> None:
        rows.append((demo_id, len(rows), t_ns / 1e9, featurizer.segment,
                     featurizer.segment_index, featurizer.phase, featurizer.phase_index,
                     *featurizer.feature_values()))
        featurizer.end_step()

    for topic, t_ns, msg in log.messages():
        if pending is not None and t_ns > pending:
            take_row(pending)
            pending = None
        _update(log, featurizer, topic, t_ns, msg)
        if topic == clock:
            pending = t_ns
    if pending is not None:
        take_row(pending)
    return StreamResult(_columns(rows, feature_columns), feature_columns, log.info)


def _replay_ticks(log: LogStream, featurizer: StepFeaturizer, rate_hz: float) -> StreamResult:
    """One row per tick T_j = j / rate_hz from the log's start to its last input message.

    Step j is [T_j, T_j+1): its sensors and labels are the latest messages at or before T_j;
    its motor levels m the last command before T_j; its action a the last command within the
    step minus m (motors/base.py). So a row's sensors are taken once every message at T_j is
    in, and its motor columns only when the next tick is reached (the step's last command
    known), before any message at T_j+1 is fed. With messages at the ticks themselves this is
    the topic clock's table, row for row."""
    demo_id = log.info.demo_id
    feature_columns = list(featurizer.columns())
    motor = [i for i, c in enumerate(feature_columns)
             if c.startswith((MOTOR_PREFIX, ACTION_PREFIX))]
    rows: list[tuple[Any, ...]] = []
    featurizer.reset()
    sensed: list[Any] | None = None   # the row of the tick whose step is still open

    def tick(j: int) -> int:   # the j-th tick's log time, without a drifting sum
        return round(j * 1e9 / rate_hz)

    def sense() -> None:
        nonlocal sensed
        sensed = [demo_id, len(rows), tick(len(rows)) / 1e9, featurizer.segment,
                  featurizer.segment_index, featurizer.phase, featurizer.phase_index,
                  *featurizer.feature_values()]

    def close_step() -> None:
        nonlocal sensed
        assert sensed is not None
        values = featurizer.feature_values()
        for i in motor:
            sensed[len(KEY_COLUMNS) + i] = values[i]
        rows.append(tuple(sensed))
        sensed = None
        featurizer.end_step()

    def advance(t_ns: int, inclusive: bool) -> None:
        """Take and close the ticks a message at t_ns comes after (or at the end: up to it)."""
        while True:
            if sensed is not None and tick(len(rows) + 1) <= t_ns and not inclusive:
                close_step()
            elif sensed is None and (tick(len(rows)) <= t_ns if inclusive
                                     else tick(len(rows)) < t_ns):
                sense()
                if inclusive:
                    close_step()
            else:
                return

    t_last: int | None = None
    for topic, t_ns, msg in log.messages():
        advance(t_ns, inclusive=False)
        _update(log, featurizer, topic, t_ns, msg)
        t_last = t_ns
    if sensed is not None:   # the last open step: no later command can come
        close_step()
    if t_last is not None:
        advance(t_last, inclusive=True)
    return StreamResult(_columns(rows, feature_columns), feature_columns, log.info)


def table_path(run_dir: Path, demo_id: str) -> Path:
    return run_dir / FEATURES_DIR / f"{demo_id}.parquet"


def is_complete(table: Path, log_digest: str, info: LogInfo, feature_columns: Sequence[str],
                topics: dict[str, str], table_digest: str | None = None,
                clock: str = ROLE_SEGMENT, ranges: Mapping[str, Any] | None = None) -> bool:
    """A table is complete when it was made from a log with the same content (SHA-256: a
    touched log is not stale, a log with other bytes of the same size is), with the same
    topics and columns (and, given `ranges`, the same declared ranges: a library file's
    parameters can change them), has one row per control step of the log, and (when the
    manifest records it: `table_digest`) is byte for byte the table featurize wrote: a table
    edited afterwards is written again, not trusted by its name."""
    if not table.is_file():
        return False
    if table_digest is not None and file_digest(table) != table_digest:
        return False
    try:
        meta = read_metadata(table)
        prov = json.loads(meta.get(PROVENANCE_METADATA_KEY, "{}"))
        if ranges is not None and json.loads(meta.get(RANGES_METADATA_KEY, "{}")) != {
                c: list(r) for c, r in ranges.items()}:
            return False
    except ValueError:
        return False
    return (prov.get("log_digest") == log_digest
            and prov.get("columns") == list(feature_columns)
            and prov.get("topics") == topics
            and prov.get("clock", ROLE_SEGMENT) == clock
            # a rate clock's step count is known only by replaying: the same log bytes and
            # rate give the same ticks, so the table's own count is checked against itself
            and (rate_of(clock) is not None or prov.get("n_steps") == info.n_steps)
            and n_rows(table) == prov.get("n_steps"))


def featurize_log(log: Path | LogSource, table: Path, topics: dict[str, str],
                  specs: Sequence[ProgramSpec], table_digest: str | None = None,
                  log_digest: str | None = None, clock: str = ROLE_SEGMENT) -> dict[str, Any]:
    """One log (a .mcap, a rosbag2 directory, or a LeRobot dataset's episode: a LogSource
    with an episode) -> its table (atomically), one row per message
    on the `clock` role's topic; skipped if already complete (`table_digest`: the table's
    SHA-256 as featurize last wrote it, from the manifest). Returns a small summary
    (`labelled`: False when the log has no segment labels and their columns are null)."""
    featurizer = StepFeaturizer(build_programs(specs), topics)
    feature_columns = list(featurizer.columns())
    source = log if isinstance(log, LogSource) else LogSource(Path(log))
    digest = log_digest or source.digest
    # The chunks' CRCs are checked as the replay reads them; the attachments' (the start
    # states evaluate restores) by no reader: a damaged log is refused here, so that
    # "record it again" is said once, by the stage that reads the log first.
    damaged = log_damage(source.path, chunks=False)
    if damaged:
        raise InputFileError(source.path, f"damaged: {damaged}; record it again")
    # one open for the check and the replay: opening a bag parses its YAML (tens of ms)
    with open_stream(source if source.episode is not None else source.path, featurizer,
                     clock) as stream:
        info = stream.info
        clock = clock_of(stream, topics, clock)   # this log's, with auto
        labelled = topics[ROLE_SEGMENT] not in stream.absent
        kept, dropped = programs_fed(stream, topics, specs)
        if dropped:   # the programs the log can feed, alone
            featurizer = StepFeaturizer(build_programs(kept), topics)
            feature_columns = list(featurizer.columns())
        if is_complete(table, digest, info, feature_columns, topics, table_digest, clock,
                       featurizer.columns()):
            return {"demo_id": info.demo_id, "status": "up to date", "n_steps": n_rows(table),
                    "table_digest": file_digest(table), "labelled": labelled,
                    "left_out": dropped}
        result = _replay(stream, featurizer, rate_of(clock))
    n = len(result.columns["step"])
    if n == 0:
        raise InputFileError(source.path, f"no messages on the step clock {topics[clock]}"
                             if rate_of(clock) is None else "no input messages to resample")
    frame = build_frame(result.columns, result.feature_columns)
    provenance = {"log": source.name, "log_digest": digest, "n_steps": n,
                  "columns": feature_columns, "topics": topics, "version": __version__,
                  "demo_id": info.demo_id}
    if clock != ROLE_SEGMENT:   # recorded only when not the default: older tables stay complete
        provenance["clock"] = clock
    if dropped:   # likewise: select reads it to leave the same abstractions out of every table
        provenance["left_out"] = dropped
    with atomic_output(table) as tmp:
        write_table(frame, tmp, featurizer.columns(), provenance)
    return {"demo_id": info.demo_id, "status": "written", "n_steps": n,
            "table_digest": file_digest(table), "labelled": labelled, "left_out": dropped}


def _featurize_item(item: tuple[str | LogSource, str, dict[str, str], list[ProgramSpec],
                                str | None, str | None, str]) -> dict[str, Any]:
    log, table, topics, specs, table_digest, log_digest, clock = item
    return featurize_log(log if isinstance(log, LogSource) else Path(log), Path(table), topics,
                         specs, table_digest, log_digest, clock)


@dataclass
class FeaturizeSummary:
    out_dir: Path
    written: int = 0
    up_to_date: int = 0
    steps: int = 0
    failures: dict[str, str] = field(default_factory=dict)
    tables: dict[str, str] = field(default_factory=dict)   # demo_id -> the table's SHA-256
    statuses: dict[str, tuple[str, int]] = field(default_factory=dict)  # demo_id -> (status, steps)
    unlabelled: list[str] = field(default_factory=list)  # demo ids whose labels are null
    # demo id -> {program: why} of the programs its log could not feed (left out of its table)
    left_out: dict[str, dict[str, str]] = field(default_factory=dict)
    library: Library | None = None   # to name the abstractions those programs leave out
    specs: list[ProgramSpec] = field(default_factory=list)   # the programs run

    def left_out_lines(self) -> list[str]:
        """One warning per set of programs left out (the tables that lack them counted), with
        why, the --topic that would feed them where the log has a channel of the type, and
        the abstractions select will leave out of every table."""
        groups: dict[tuple[tuple[str, str], ...], list[str]] = {}
        for demo_id, dropped in sorted(self.left_out.items()):
            groups.setdefault(tuple(sorted(dropped.items())), []).append(demo_id)
        lines = []
        for dropped, demos in groups.items():
            programs = [p for p, _ in dropped]
            why = "; ".join(sorted({w for _, w in dropped}))
            needs = ""
            if self.library is not None:
                columns = [c for prog in build_programs(self.specs)
                           if prog.column_stem in programs for c in prog.columns()]
                names = self.library.needing(columns)
                needs = (f"; the abstractions that need them, which select leaves out of every "
                         f"table: {', '.join(names)}" if names else "")
            lines.append(f"warning: {len(demos)} table(s) ({', '.join(demos[:3])}"
                         f"{', ...' if len(demos) > 3 else ''}) lack the inputs of "
                         f"{len(programs)} program(s), left out: {', '.join(programs)} ({why})"
                         f"{needs}; the other programs computed")
        return lines

    def line(self) -> str:
        return (f"featurize: {self.written} table(s) written, {self.up_to_date} up to date, "
                f"{len(self.failures)} failed, {self.steps} steps -> {self.out_dir}")

    def warning_line(self) -> str | None:
        """One line when some tables have no segment labels (their columns null), saying what
        finds the skills instead; None when every table has its labels."""
        if not self.unlabelled:
            return None
        run = self.out_dir.parent
        return (f"warning: {len(self.unlabelled)} table(s) have no segment labels (the log has "
                "no segment topic: its steps are its clock's messages, with --clock auto the "
                "joint states', and the segment and phase columns are null): find the skills "
                f"with `sas-pipe segment {run}`, then select on them with "
                f"`sas-pipe select {run} --segments auto`")

    def item_lines(self) -> list[str]:
        """One line per log (`-v`): its table written or up to date, its steps."""
        return [f"  {demo_id}: {status}, {steps} steps"
                for demo_id, (status, steps) in self.statuses.items()]


def stage_logs(run_dir: Path, extra: Sequence[str | os.PathLike[str]] = ()) -> list[LogSource]:
    """RUN/logs/ plus the `extra` paths, one per demonstration id (`sas_pipe.logs.sources.
    run_logs`, shared by every stage that reads logs); a RunDirError if there are none."""
    return run_logs(run_dir, extra)


def dangling_logs(run_dir: Path) -> list[Path]:
    """Symbolic links in RUN/logs/ with a log's name whose target is gone (a reader of the
    folder would skip them silently)."""
    folder = Path(run_dir) / LOGS_DIR
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir()
                  if p.is_symlink() and not p.exists() and p.suffix == ".mcap")


def distinct_logs(sources: Sequence[LogSource], batch: Batch
                  ) -> tuple[list[LogSource], dict[LogSource, str]]:
    """The logs with distinct content (SHA-256) and their digests: a log given twice under
    two names (`--logs a.mcap --logs copy.mcap`) is one demonstration, not two; the second
    is a failed item naming the first."""
    seen: dict[str, LogSource] = {}
    keep: list[LogSource] = []
    digests: dict[LogSource, str] = {}
    for src in sources:
        try:
            digest = src.digest
        except OSError as exc:
            batch.fail(src.name, f"{src.path}: cannot read ({exc.strerror or exc})")
            continue
        first = seen.get(digest)
        if first is not None:
            batch.fail(src.name, f"{src.path}: the same log as {first.path} (same "
                       "content): one demonstration, featurized once; left out")
            continue
        seen[digest] = src
        digests[src] = digest
        keep.append(src)
    return keep, digests


@locks_run("featurize")
def featurize(run_dir: str | os.PathLike[str], cfg: FeaturizeConfig | None = None,
              engine: EngineConfig | None = None,
              logs: Sequence[str | os.PathLike[str]] = ()) -> FeaturizeSummary:
    """RUN/logs/ and `logs` -> RUN/features/<demo_id>.parquet. A log that fails does not stop
    the others; after writing them, BatchError (sas_pipe.batch) names the failed logs and
    carries this summary."""
    cfg = cfg or FeaturizeConfig()
    engine = engine or EngineConfig(progress=False)
    run_dir = Path(run_dir)
    robot = recorded_robot(run_dir)
    if robot.name != DEFAULT_ROBOT:
        # another registered robot's run: its topics and library where none were given
        cfg = with_robot_library(replace(
            cfg, topics=robot_topics(cfg.topics, DEFAULT_TOPICS, robot)), run_dir)
    batch = Batch("featurize")
    dangling = dangling_logs(run_dir)
    try:
        sources = stage_logs(run_dir, logs)
    except SasPipeError:
        if not dangling:
            raise
        sources = []
    # a LeRobot dataset's episodes read their columns by the configured map
    columns = tuple(sorted(cfg.lerobot.items()))
    sources = [replace(s, columns=columns) if s.episode is not None else s for s in sources]
    written_before = stage_entry(run_dir, "featurize").get("tables") or {}
    library = None if cfg.all_programs else load_library(cfg.abstractions)
    specs = program_specs(programs_for(library))
    out_dir = ensure_writable_dir(run_dir / FEATURES_DIR)
    remove_stale_temps(out_dir)
    topics = dict(cfg.topics)
    for link in dangling:
        batch.fail(link.name, f"a symbolic link to {os.readlink(link)}, which does not exist "
                   "(the log is gone); restore it or remove the link")
    sources, digests = distinct_logs(sources, batch)
    items = [(src if src.episode is not None else str(src.path),
              str(table_path(run_dir, src.demo_id)), topics, specs,
              written_before.get(src.demo_id), digests[src], cfg.step_clock)
             for src in sources]
    summary = FeaturizeSummary(out_dir, library=library, specs=list(specs))
    for src, outcome in zip(sources, run_tasks(_featurize_item, items, engine, "featurize",
                                                 quick_here=True)):
        done = batch.result(src.name, outcome)
        if done is None:
            stale = table_path(run_dir, src.demo_id)
            if stale.is_file() or stale.is_symlink():
                # The table was made from this log as it was before (it no longer reads, or
                # it changed): select must not go on using it without a word.
                try:
                    stale.unlink()
                    note = f"its old table {stale.name} was removed"
                except OSError as exc:
                    note = f"its old table {stale.name} could not be removed: {exc.strerror}"
                batch.fail(src.name, f"{outcome.error} ({note})")
            continue
        summary.steps += done["n_steps"]
        summary.tables[done["demo_id"]] = done["table_digest"]
        summary.statuses[done["demo_id"]] = (done["status"].replace("_", " "), done["n_steps"])
        if not done.get("labelled", True):
            summary.unlabelled.append(done["demo_id"])
        if done.get("left_out"):
            summary.left_out[done["demo_id"]] = done["left_out"]
        if done["status"] == "written":
            summary.written += 1
        else:
            summary.up_to_date += 1
    summary.failures = batch.failures
    update_manifest(run_dir, "featurize", {
        "config": cfg.to_dict(), "programs": [list(s[:3]) for s in specs],
        "library": str(library.path) if library is not None else None,
        "logs": len(sources), "tables": dict(sorted(summary.tables.items())),
        "failed": dict(batch.failures)})
    return batch.finish(summary)
