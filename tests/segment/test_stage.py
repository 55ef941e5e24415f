"""The stage as a batch: labels never read, bad inputs, resume, the CLI, select --segments auto."""

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts import segments as labels
from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import BatchError
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.stage import segment
from tests.segment.synth import planted_table, write_library, write_table

QUIET = EngineConfig(progress=False)


def make_run(tmp_path, n=3, drop_labels=False):
    run = tmp_path / "run"
    for i in range(n):
        df = planted_table([60 + 4 * i, 50, 70], "ABA", seed=i, demo_id=f"demo-{i:06d}")
        if drop_labels:
            df = df.drop("segment", "segment_index")
        write_table(df, run / "features" / f"demo-{i:06d}.parquet")
    return run, SegmentConfig(abstractions=write_library(tmp_path))


def test_output_does_not_depend_on_the_recorded_labels(tmp_path):
    run, cfg = make_run(tmp_path / "a")
    with_labels = segment(run, cfg, QUIET).segments
    run2, cfg2 = make_run(tmp_path / "b", drop_labels=True)
    without = segment(run2, cfg2, QUIET).segments
    assert with_labels.equals(without)
    assert list(with_labels.schema) == ["demo_id", "segment_index", "start_step", "end_step",
                                        "skill", "abstraction", "log_evidence"]
    on_disk = pl.read_parquet(run / "segmentation" / "segments.parquet")
    assert on_disk.equals(with_labels)


def test_two_workers_give_the_same_segments_and_a_rerun_resumes(tmp_path):
    run, cfg = make_run(tmp_path)
    one = segment(run, cfg, QUIET)
    again = segment(run, cfg, QUIET)
    assert again.skipped == 3 and again.segments.equals(one.segments)
    run2, _ = make_run(tmp_path / "b")
    two = segment(run2, cfg, EngineConfig(workers=2, progress=False))
    assert two.segments.equals(one.segments)


@pytest.mark.parametrize("damage, message", [
    (lambda df: df.drop("step"), "no column 'step'"),
    (lambda df: df.with_columns(pl.when(pl.col("step") == 7).then(float("nan"))
                                .otherwise(pl.col("s.a.x")).alias("s.a.x")), "NaN"),
    (lambda df: df.head(6), "fewer than the minimum segment"),   # the minimum is 10
])
def test_a_bad_table_is_named_the_others_are_processed_and_written(tmp_path, damage,
                                                                   message):
    run, cfg = make_run(tmp_path)
    bad = run / "features" / "demo-000001.parquet"
    write_table(damage(pl.read_parquet(bad)), bad)
    with pytest.raises(BatchError) as err:
        segment(run, cfg, QUIET)
    assert "demo-000001.parquet" in str(err.value) and message in str(err.value)
    assert "\n" not in str(err.value)
    out = run / "segmentation"
    # the batch policy: the others' segments are written, and the error carries them
    assert sorted(pl.read_parquet(out / "segments.parquet")["demo_id"].unique()) == [
        "demo-000000", "demo-000002"]
    assert err.value.result.n_demos == 2
    assert sorted(p.name for p in (out / "demos").iterdir()) == [
        "demo-000000.parquet", "demo-000002.parquet"]


def test_reward_column_asked_for_but_missing(tmp_path):
    run, _ = make_run(tmp_path, n=1)
    cfg = SegmentConfig(abstractions=tmp_path / "library.toml", reward="column")
    with pytest.raises(BatchError, match="demo-000000.parquet.*no 'reward' column"):
        segment(run, cfg, QUIET)


def test_cli_prints_one_line_and_errors_are_one_line(tmp_path):
    run, cfg = make_run(tmp_path, n=2)
    res = CliRunner().invoke(main, ["segment", str(run), "--abstractions",
                                    str(cfg.abstractions)])
    assert res.exit_code == 0, res.output
    assert "2 demonstrations" in res.output
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "nowhere")])
    assert res.exit_code != 0
    assert res.output.startswith("error: ") and res.output.count("\n") == 1


def test_labels_apply_rewrites_the_segment_columns(tmp_path):
    run, cfg = make_run(tmp_path, n=1)
    segs = segment(run, cfg, QUIET).segments
    table = pl.read_parquet(run / "features" / "demo-000000.parquet")
    out = labels.apply(table.sample(fraction=1.0, shuffle=True, seed=1), segs).sort("step")
    for r in segs.iter_rows(named=True):
        part = out.filter(pl.col("step").is_between(r["start_step"], r["end_step"]))
        assert set(part["segment"]) == {r["skill"]}
        assert set(part["segment_index"]) == {labels.skill_index(r["skill"])}
    assert out.height == table.height
    with pytest.raises(Exception, match="no detected segments"):
        labels.apply(table.with_columns(pl.lit("other").alias("demo_id")), segs)


def test_select_on_the_detected_segments(tmp_path):
    from sas_pipe.errors import RunDirError
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.select.stage import select

    run, cfg = make_run(tmp_path, n=3)
    scfg = SelectConfig(abstractions=cfg.abstractions, segments="auto", trends=False)
    with pytest.raises(RunDirError, match="run `sas-pipe segment RUN_DIR` first"):
        select(run, scfg, QUIET)
    segs = segment(run, cfg, QUIET).segments
    sel = select(run, scfg, QUIET).selection
    assert set(sel["segment"]) == set(segs["skill"])
    # Each skill's samples are exactly the detected segments': n_samples sums their lengths.
    lengths = segs.group_by("skill").agg((pl.col("end_step") - pl.col("start_step") + 1).sum())
    n = dict(sel.filter(pl.col("abstraction") == "A").select("segment", "n_samples").iter_rows())
    assert n == dict(lengths.iter_rows())


def test_cli_motor_variance_is_passed_and_changes_the_settings(tmp_path):
    """--motor-variance and --motor-noise-scale reach the stage: the per-table files record
    them, so a run with another value segments every table again (no stale resume)."""
    import json

    from sas_pipe.segment.stage import SETTINGS_KEY

    run, cfg = make_run(tmp_path, n=1)
    args = ["segment", str(run), "--abstractions", str(cfg.abstractions)]
    for extra, want in (([], ("known-idle", 1e-4)),
                        (["--motor-variance", "segment", "--motor-noise-scale", "0.001"],
                         ("segment", 1e-3))):
        res = CliRunner().invoke(main, args + extra)
        assert res.exit_code == 0, res.output
        f = run / "segmentation" / "demos" / "demo-000000.parquet"
        settings = json.loads(pl.read_parquet_metadata(f)[SETTINGS_KEY])
        assert (settings["motor_variance"], settings["motor_noise_scale"]) == want
    res = CliRunner().invoke(main, args + ["--motor-variance", "bogus"])
    assert res.exit_code != 0 and "bogus" in res.output


def test_the_skills_do_not_depend_on_which_file_sorts_first(tmp_path):
    # the consensus folds the chains starting from each one in turn, so renaming the files to
    # rotate their order changes nothing; one demonstration has an extra segment
    lib = write_library(tmp_path)
    tables = [planted_table([60, 50, 70], "ABA", seed=1, demo_id="demo-a"),
              planted_table([64, 50, 70], "ABA", seed=2, demo_id="demo-b"),
              planted_table([60, 40, 50, 70], "ABBA", seed=3, demo_id="demo-c")]
    got = []
    for run, names in ((tmp_path / "r1", ["1", "2", "3"]), (tmp_path / "r2", ["2", "3", "1"])):
        for df, name in zip(tables, names):
            write_table(df, run / "features" / f"{name}.parquet")
        seg = segment(run, SegmentConfig(abstractions=lib), QUIET).segments
        got.append(seg.sort("demo_id", "segment_index").select("demo_id", "start_step", "skill"))
    assert got[0].equals(got[1])
    assert got[0]["skill"].n_unique() >= 2


@pytest.mark.parametrize("off", [{"merge_align_margin": float("inf")},
                                 {"merge_recurrent_sd": 0.0}])
def test_the_names_alignment_moves_no_boundary_and_reuses_the_chains(tmp_path, off):
    run, cfg = make_run(tmp_path, n=4)
    on = segment(run, cfg, QUIET)
    off = segment(run, SegmentConfig(abstractions=cfg.abstractions, **off), QUIET)
    assert off.skipped == 4   # a merge setting: the per-demonstration files are reused
    cols = ["demo_id", "segment_index", "start_step", "end_step", "abstraction"]
    assert on.segments.select(cols).equals(off.segments.select(cols))
    demo = pl.read_parquet(min((run / "segmentation" / "demos").glob("*.parquet")))
    assert {"levels_in", "levels_out"} <= set(demo.columns)
