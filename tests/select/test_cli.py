"""`sas-pipe select` through click: the chosen spaces printed, bad inputs as one-line errors."""

from __future__ import annotations

import json

import polars as pl
from click.testing import CliRunner

from sas_pipe.constants import RANGES_METADATA_KEY
from sas_pipe.select.cli import command
from sas_pipe.testing.runs import make_run
from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo


def run(*args):
    return CliRunner().invoke(command, [str(a) for a in args])


def one_line_error(res, *needles):
    assert res.exit_code != 0
    assert res.exception is None or isinstance(res.exception, SystemExit)
    err = res.stderr if hasattr(res, "stderr") else res.output
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def select_run(tmp_path, n=3, spec=None, edit=None):
    """(run, library): n synthetic feature tables d0.. (edit(k, df, ranges) may damage one)."""
    spec = spec or SyntheticSpec()
    tables = []
    for k in range(n):
        df, ranges = synthetic_demo(spec, f"d{k}", k), spec.ranges()
        tables.append((f"d{k}", *(edit(k, df, ranges) if edit else (df, ranges))))
    lib = tmp_path / "lib.toml"
    lib.write_text(spec.library_toml())
    return make_run(tmp_path / "run", tables=tables), lib


def test_prints_chosen_space_per_segment(tmp_path):
    runp, lib = select_run(tmp_path)
    res = run(runp, "--abstractions", lib, "--basis", "linear", "--workers", 1)
    assert res.exit_code == 0, res.output
    lines = {ln.split(":")[0]: ln for ln in res.output.splitlines()}
    for seg in ("one", "two"):
        # 3 demonstrations are too few folds for a verdict: the choice stands, undecided
        assert lines[seg].startswith(f"{seg}: sig (undecided: ") and "heldout " in lines[seg]
    assert (runp / "selection" / "selection.parquet").is_file()


def test_no_feature_tables(tmp_path):
    (tmp_path / "run").mkdir()
    line = one_line_error(run(tmp_path / "run"), "no feature tables", "featurize")
    assert not (tmp_path / "run" / "selection").exists(), line


def test_nan_names_column_and_demonstration(tmp_path):
    def edit(k, df, ranges):
        if k == 1:
            df = df.with_columns(pl.when(pl.col("step") == 7).then(float("nan"))
                                 .otherwise(pl.col("s.noise_b.v2")).alias("s.noise_b.v2"))
        return df, ranges
    runp, lib = select_run(tmp_path, edit=edit)
    res = run(runp, "--abstractions", lib)
    one_line_error(res, "s.noise_b.v2", "'d1'", "NaN")
    # the batch policy: d1 is left out, the selection is over the other two (exit 4)
    assert res.exit_code == 4
    summary = json.loads((runp / "selection" / "selection.json").read_text())
    assert summary["files"] == ["d0.parquet", "d2.parquet"] and list(summary["left_out"]) == [
        "d1.parquet"]


def test_infinity_in_motor_column(tmp_path):
    def edit(k, df, ranges):
        if k == 2:
            df = df.with_columns(pl.when(pl.col("step") == 3).then(float("inf"))
                                 .otherwise(pl.col("m.drive.turn")).alias("m.drive.turn"))
        return df, ranges
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib), "m.drive.turn", "'d2'")


def test_schemas_disagree_names_both_files(tmp_path):
    def edit(k, df, ranges):
        if k == 2:
            df = df.drop("s.noise_a.v1")
            ranges = {c: r for c, r in ranges.items() if c != "s.noise_a.v1"}
        return df, ranges
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib), "d2.parquet", "d0.parquet",
                   "s.noise_a.v1")


def test_declared_ranges_disagree(tmp_path):
    def edit(k, df, ranges):
        if k == 1:
            ranges = dict(ranges, **{"s.sig.v0": [0.0, 2.0]})
        return df, ranges
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib), "d1.parquet", "d0.parquet", "s.sig.v0")


def test_missing_declared_range_for_rbf(tmp_path):
    def edit(k, df, ranges):
        return df, {c: r for c, r in ranges.items() if c != "s.sig.v1"}
    runp, lib = select_run(tmp_path, edit=edit)
    one_line_error(run(runp, "--abstractions", lib), "s.sig.v1", "declared range")
    # the linear basis needs no ranges
    assert run(runp, "--abstractions", lib, "--basis", "linear").exit_code == 0


def test_library_pattern_matching_nothing(tmp_path):
    runp, lib = select_run(tmp_path)
    lib.write_text('[[abstraction]]\nname = "X"\nsensors = ["s.nothing.*"]\nmotor = "drive"\n')
    one_line_error(run(runp, "--abstractions", lib), "'X'", "s.nothing.*")


def test_default_library_on_foreign_tables(tmp_path):
    runp, _ = select_run(tmp_path)
    one_line_error(run(runp), "abstraction", "matches no column")


def test_bad_options(tmp_path):
    runp, lib = select_run(tmp_path)
    one_line_error(run(runp, "--abstractions", lib, "--rho", "1.5"), "rho")
    one_line_error(run(runp, "--abstractions", lib, "--reward", "column"), "reward")
    res = run(runp, "--criterion", "magic")
    assert res.exit_code != 0


def test_not_parquet(tmp_path):
    feats = tmp_path / "run" / "features"
    feats.mkdir(parents=True)
    (feats / "bad.parquet").write_text("not parquet")
    one_line_error(run(tmp_path / "run"), "bad.parquet")


def test_ranges_metadata_not_json(tmp_path):
    spec = SyntheticSpec()
    feats = tmp_path / "run" / "features"
    feats.mkdir(parents=True)
    synthetic_demo(spec, "d0", 0).write_parquet(feats / "d0.parquet",
                                                 metadata={RANGES_METADATA_KEY: "{oops"})
    lib = tmp_path / "lib.toml"
    lib.write_text(spec.library_toml())
    one_line_error(run(tmp_path / "run", "--abstractions", lib), RANGES_METADATA_KEY)
    assert json.loads(json.dumps(spec.ranges()))


def test_one_demonstration_falls_back_to_paper_and_says_so(tmp_path):
    runp, lib = select_run(tmp_path, n=1)
    res = run(runp, "--abstractions", lib, "--basis", "linear")   # default: heldout
    assert res.exit_code == 0, res.output
    assert "note: the heldout criterion needs 2 or more demonstrations; chosen by paper" \
        in res.output
    assert "one: sig (undecided: " in res.output and "; paper " in res.output
    summary = json.loads((runp / "selection" / "selection.json").read_text())
    assert summary["criterion"] == "paper" and summary["criterion_asked"] == "heldout"
    table = pl.read_parquet(runp / "selection" / "selection.parquet")
    assert table["heldout"].is_nan().all() and table["win_rate"].is_nan().all()


def test_workers_start_before_the_stage_is_imported_unless_a_selection_may_be_reused(
        tmp_path, monkeypatch):
    """`sas-pipe select` on a run with no selection starts (warms) its pool before it
    imports the stage, and select() runs on that pool; a rerun whose selection may be up to
    date starts none before select() has checked it (and, up to date, none at all)."""
    from sas_pipe import engine as engine_module
    from sas_pipe.artifacts.selection import SUMMARY_FILE
    from sas_pipe.select import cli as select_cli

    assert select_cli.SUMMARY_FILE == SUMMARY_FILE
    warmed: list[str] = []
    real_warm = engine_module.Engine.warm

    def warm(self, module):
        warmed.append(module)
        return real_warm(self, module)

    monkeypatch.setattr(engine_module.Engine, "warm", warm)
    runp, lib = select_run(tmp_path)
    args = (runp, "--abstractions", lib, "--basis", "linear", "--workers", 1, "--no-trends",
            "--bootstrap", 0)
    res = run(*args)
    assert res.exit_code == 0, res.output
    assert warmed == ["sas_pipe.fitting.tasks", "sas_pipe.fitting.tasks"]  # the CLI's, select's
    warmed.clear()
    res = run(*args)
    assert res.exit_code == 0 and "up to date" in res.output, res.output
    assert warmed == []
    res = run(*args, "--force")
    assert res.exit_code == 0, res.output
    assert warmed == ["sas_pipe.fitting.tasks", "sas_pipe.fitting.tasks"]
