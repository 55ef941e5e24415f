"""The one batch-failure policy (sas_pipe/batch.py), stage by stage: a batch with one bad item
finishes the others, names the bad one in one line, exits 4, records both in the manifest, and
once the item is fixed a re-run does only that item and ends byte-identical to a clean run."""

from __future__ import annotations

import json
import shutil

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.batch import BATCH_FAILED_EXIT
from sas_pipe.cli import main
from sas_pipe.errors import SasPipeError
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec, write_log
from tests.evaluate.conftest import policy_segment
from tests.evaluate.conftest import run_dir as evaluated_run  # noqa: F401  (a fixture)
from tests.select.test_cli import select_run


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _manifest(run, stage):
    return json.loads((run / C.MANIFEST_FILE).read_text())["stages"][stage]


def _bytes(d, pattern="*"):
    return {p.name: p.read_bytes() for p in sorted(d.glob(pattern)) if p.is_file()}


@pytest.mark.fault("record: one demonstration of a batch fails with an error (a simulation "
                   "that raises)",
                   "the other is recorded; one line naming the demonstration, exit 4, the "
                   "manifest lists it; the re-run records only it, byte-identical to a clean "
                   "recording")
def test_record_batch_with_one_failed_demonstration(tmp_path, monkeypatch):
    from sas_pipe.robot.registry import ROBOTS

    pipeline = ROBOTS["spangle"]   # the robot record_one records with

    # 5 s demonstrations (they stop short of the goal) kept as data: fast, and a failed task
    # that is kept is not a failed item; the error below is
    args = ["--demos", "2", "--seed", "3", "--config", "cameras=false", "--config",
            "max_duration_s=5", "--keep-failed"]
    real = pipeline.record_demo

    def seed_4_breaks(writer, seed, *rest, **kw):
        if seed == 4:
            raise SasPipeError("the simulation diverged")
        return real(writer, seed, *rest, **kw)

    run = tmp_path / "run"
    monkeypatch.setattr(pipeline, "record_demo", seed_4_breaks)
    result = _invoke("record", run, *args)
    assert result.exit_code == BATCH_FAILED_EXIT
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error: ")]
    assert errors == ["error: demo-000004: the simulation diverged"]
    assert sorted(_bytes(run / "logs")) == ["demo-000003.mcap"]
    assert _manifest(run, "record")["failed"] == {"demo-000004": "the simulation diverged"}

    monkeypatch.setattr(pipeline, "record_demo", real)
    again = _invoke("record", run, *args)
    assert again.exit_code == 0, again.output
    assert again.stdout.startswith("record: 0 succeeded, 0 failed, 1 kept with success=false, 1 already "
                                 "recorded")
    assert "error: " not in again.stderr
    assert _manifest(run, "record")["failed"] == {}
    clean = tmp_path / "clean"
    assert _invoke("record", clean, *args).exit_code == 0
    assert _bytes(run / "logs") == _bytes(clean / "logs")


def _three_logs(root):
    (root / "logs").mkdir(parents=True)
    for d in "abc":
        write_log(root / "logs" / f"{d}.mcap", LogSpec(n_steps=4, demo_id=d))
    return root


@pytest.mark.fault("featurize: one log of three truncated",
                   "the other two tables are written; one line naming the log, exit 4, the "
                   "manifest lists it; after the log is restored the re-run writes only its "
                   "table, and all three are byte-identical to a clean run's")
def test_featurize_batch_with_one_bad_log(tmp_path):
    run = _three_logs(tmp_path / "run")
    log = run / "logs" / "b.mcap"
    good = log.read_bytes()
    log.write_bytes(good[: len(good) // 2])
    result = _invoke("featurize", run)
    assert result.exit_code == BATCH_FAILED_EXIT
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: ") and "b.mcap: " in line
    assert sorted(_bytes(run / "features")) == ["a.parquet", "c.parquet"]
    entry = _manifest(run, "featurize")
    assert list(entry["failed"]) == ["b.mcap"] and sorted(entry["tables"]) == ["a", "c"]

    log.write_bytes(good)
    again = _invoke("featurize", run)
    assert again.exit_code == 0, again.output
    assert "1 table(s) written, 2 up to date, 0 failed" in again.stdout
    clean = _three_logs(tmp_path / "clean")
    assert _invoke("featurize", clean).exit_code == 0
    assert _bytes(run / "features") == _bytes(clean / "features")


def _nan_in(df):
    return df.with_columns(pl.when(pl.col("step") == 7).then(float("nan"))
                           .otherwise(pl.col("s.noise_b.v2")).alias("s.noise_b.v2"))


@pytest.mark.fault("select: one feature table of three has a NaN",
                   "that table is left out in one line, exit 4; the selection is exactly the "
                   "one over the other two (bytes of selection.parquet and fits.parquet) and "
                   "says so; after the fix the re-run's selection/ is byte-identical to a clean "
                   "run's")
def test_select_leaves_a_bad_table_out(tmp_path):
    run, lib = select_run(tmp_path)
    table = run / "features" / "d1.parquet"
    good = table.read_bytes()
    meta = pl.read_parquet_metadata(table)
    meta.pop("ARROW:schema", None)
    _nan_in(pl.read_parquet(table)).write_parquet(table, metadata=meta)
    opts = ["--abstractions", lib, "--bootstrap", "20"]
    result = _invoke("select", run, *opts)
    assert result.exit_code == BATCH_FAILED_EXIT
    (line,) = result.stderr.strip().splitlines()
    assert "d1.parquet: " in line and "'s.noise_b.v2'" in line and "NaN" in line
    assert "select: over 2 demonstration(s); 1 feature table(s) left out" in result.stdout
    summary = json.loads((run / C.SELECTION_DIR / "selection.json").read_text())
    assert summary["n_demos"] == 2 and list(summary["left_out"]) == ["d1.parquet"]
    assert list(_manifest(run, "select")["failed"]) == ["d1.parquet"]

    two = tmp_path / "two"
    (two / "features").mkdir(parents=True)
    for name in ("d0.parquet", "d2.parquet"):
        shutil.copy(run / "features" / name, two / "features")
    assert _invoke("select", two, *opts).exit_code == 0
    for f in ("selection.parquet", "fits.parquet", "trends.parquet"):
        assert (run / C.SELECTION_DIR / f).read_bytes() == (two / C.SELECTION_DIR / f
                                                            ).read_bytes(), f

    table.write_bytes(good)
    assert _invoke("select", run, *opts).exit_code == 0
    clean = tmp_path / "clean"
    shutil.copytree(run / "features", clean / "features")
    assert _invoke("select", clean, *opts).exit_code == 0
    assert _bytes(run / C.SELECTION_DIR) == _bytes(clean / C.SELECTION_DIR)


def _evaluation(run):
    # wall_s is the rollout's measured time, the one column that is not deterministic
    return pl.read_parquet(run / "evaluate" / "evaluation.parquet").drop("wall_s")


@pytest.mark.fault("evaluate: one rollout of a batch fails to run",
                   "the others are written; one line naming demonstration/segment/space, exit "
                   "4; the re-run runs only that rollout (the others' stored results are "
                   "untouched) and the table equals a clean run's")
def test_evaluate_rerun_does_only_the_failed_rollout(evaluated_run, tmp_path,  # noqa: F811
                                                     monkeypatch):
    from sas_pipe.evaluate import stage

    def fresh(name):
        run = shutil.copytree(evaluated_run, tmp_path / name)
        shutil.rmtree(run / "evaluate" / "parts", ignore_errors=True)
        return run

    run = fresh("run")
    segment = policy_segment(run)
    args = ["--heldout", "1", "--segments", segment, "--horizon", "0.6", "--spaces", "chosen"]
    real = stage.run_one

    def replay_breaks(task):
        if task.role == "replay":
            raise SasPipeError("the start state does not restore")
        return real(task)

    monkeypatch.setattr(stage, "run_one", replay_breaks)
    result = _invoke("evaluate", run, *args)
    assert result.exit_code == BATCH_FAILED_EXIT
    (line,) = result.stderr.strip().splitlines()
    assert line == f"error: demo-000001/{segment}/demonstration: the start state does not restore"
    parts = run / "evaluate" / "parts" / "demo-000001"
    before = {p.name: p.stat().st_mtime_ns for p in parts.iterdir()}
    assert list(before) == [f"{segment}__{_chosen(run, segment)}.json"]
    assert list(_manifest(run, "evaluate")["failed"]) == [f"demo-000001/{segment}/demonstration"]

    monkeypatch.setattr(stage, "run_one", real)
    assert _invoke("evaluate", run, *args).exit_code == 0
    after = {p.name: p.stat().st_mtime_ns for p in parts.iterdir()}
    assert sorted(after) == sorted([*before, f"{segment}__demonstration.json"])
    assert all(after[name] == t for name, t in before.items())   # not run again
    clean = fresh("clean")
    assert _invoke("evaluate", clean, *args).exit_code == 0
    assert _evaluation(run).equals(_evaluation(clean))


def _chosen(run, segment):
    sel = pl.read_parquet(run / C.SELECTION_DIR / "selection.parquet")
    return sel.filter((pl.col("segment") == segment) & pl.col("selected"))["abstraction"][0]


@pytest.mark.fault("segment: one feature table of three cut to 6 rows; then `select "
                   "--segments auto`",
                   "segment writes segments.parquet over the other two, names the table in one "
                   "line, exit 4; select leaves the table out in one line (no detected "
                   "segments) and selects over the two")
def test_segment_then_select_auto_leave_the_same_table_out(tmp_path):
    from tests.segment.test_stage import make_run as make_segment_run
    from tests.segment.test_stage import write_table

    run, cfg = make_segment_run(tmp_path)
    bad = run / "features" / "demo-000001.parquet"
    write_table(pl.read_parquet(bad).head(6), bad)   # fewer than min_segment_steps (10)
    lib = ["--abstractions", cfg.abstractions]
    seg = _invoke("segment", run, *lib)
    assert seg.exit_code == BATCH_FAILED_EXIT
    (line,) = seg.stderr.strip().splitlines()
    assert "demo-000001.parquet: " in line
    found = pl.read_parquet(run / "segmentation" / "segments.parquet")
    assert sorted(found["demo_id"].unique()) == ["demo-000000", "demo-000002"]
    sel = _invoke("select", run, *lib, "--segments", "auto", "--no-trends")
    assert sel.exit_code == BATCH_FAILED_EXIT
    (line,) = sel.stderr.strip().splitlines()
    assert "demo-000001.parquet: " in line and "no detected segments" in line
    summary = json.loads((run / C.SELECTION_DIR / "selection.json").read_text())
    assert summary["files"] == ["demo-000000.parquet", "demo-000002.parquet"]


@pytest.mark.slow   # the whole pipeline: record (one log copied), featurize, select, report
@pytest.mark.fault("`sas-pipe run` where one demonstration of two fails to record",
                   "featurize, select and report run on the other; the failed one is named in "
                   "one line at the end, exit 4")
def test_run_goes_on_with_what_was_recorded(recorded_logs, tmp_path, monkeypatch):
    from sas_pipe.robot.registry import ROBOTS

    pipeline = ROBOTS["spangle"]   # the robot record_one records with

    run = tmp_path / "run"
    (run / "logs").mkdir(parents=True)
    shutil.copy(recorded_logs / "demo-000000.mcap", run / "logs")   # seed 0: already there
    real = pipeline.record_demo

    def seed_1_breaks(writer, seed, *rest, **kw):
        if seed == 1:
            raise SasPipeError("the simulation diverged")
        return real(writer, seed, *rest, **kw)

    monkeypatch.setattr(pipeline, "record_demo", seed_1_breaks)
    result = _invoke("run", run, "--demos", "2")
    assert result.exit_code == BATCH_FAILED_EXIT, result.output
    assert result.stderr.strip().splitlines() == ["error: demo-000001: the simulation diverged"]
    assert sorted(_bytes(run / C.FEATURES_DIR)) == ["demo-000000.parquet"]
    summary = json.loads((run / C.SELECTION_DIR / "selection.json").read_text())
    assert summary["files"] == ["demo-000000.parquet"]
    assert (run / C.REPORT_DIR / "report.rrd").is_file()
