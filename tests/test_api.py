"""sas_pipe.Run: the Python API reads what the stages wrote, with the stages' own loaders."""

from __future__ import annotations

import polars as pl
import pytest
from click.testing import CliRunner

import sas_pipe
from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.errors import RunDirError
from sas_pipe.robot.spangle import constants as SC
from tests.report.conftest import unreported_run  # noqa: F401  (a fixture, used by name)


def test_features_are_every_table_as_one_lazy_frame(unreported_run):  # noqa: F811
    run = sas_pipe.Run(unreported_run)
    tables = sorted((unreported_run / C.FEATURES_DIR).glob("*.parquet"))
    lazy = run.features()
    assert isinstance(lazy, pl.LazyFrame)
    whole = lazy.collect()
    assert whole.height == sum(pl.read_parquet(t).height for t in tables)
    assert sorted(whole["demo_id"].unique()) == sorted(t.stem for t in tables)


def test_selection_and_manifest(unreported_run):  # noqa: F811
    run = sas_pipe.Run(unreported_run)
    expected = pl.read_parquet(unreported_run / C.SELECTION_DIR / "selection.parquet")
    assert run.selection().equals(expected)
    assert "featurize" in run.manifest["stages"]


def test_missing_outputs_name_the_stage_to_run(tmp_path):
    run = sas_pipe.Run(tmp_path)
    with pytest.raises(RunDirError, match="sas-pipe featurize"):
        run.features()
    with pytest.raises(RunDirError, match="sas-pipe evaluate"):
        run.evaluation()
    assert run.manifest == {}


def test_info_says_what_the_run_holds(unreported_run):  # noqa: F811
    out = CliRunner().invoke(main, ["info", str(unreported_run)])
    assert out.exit_code == 0, out.output
    n_tables = len(list((unreported_run / C.FEATURES_DIR).glob("*.parquet")))
    assert f"featurize: {n_tables} table(s)" in out.output
    assert "report: not run" in out.output and "evaluate: not run" in out.output


def test_info_on_a_missing_run_is_one_line(tmp_path):
    out = CliRunner().invoke(main, ["info", str(tmp_path / "nope")])
    assert out.exit_code == 1 and out.stderr.count("\n") == 1


def test_every_stage_is_a_method_that_runs_the_stage(tmp_path):
    """The methods call the stages themselves: on an empty run each refuses as its stage does."""
    run = sas_pipe.Run(tmp_path)
    with pytest.raises(RunDirError, match="sas-pipe featurize"):
        run.segment()
    with pytest.raises(RunDirError, match="sas-pipe select"):
        run.refine()
    for name in ("record", "featurize", "select", "report", "evaluate", "refine", "segment"):
        assert callable(getattr(run, name))


def test_chosen_and_info_list_the_segments_in_skill_order(unreported_run):  # noqa: F811
    """selection.json's keys are sorted by name; the API and `info` give the chain's order."""
    import json

    summary = json.loads((unreported_run / C.SELECTION_DIR / "selection.json").read_text())
    assert list(summary["chosen"]) == sorted(SC.SEGMENTS)     # what the file holds
    chosen = sas_pipe.Run(unreported_run).chosen()
    assert list(chosen) == list(SC.SEGMENTS)
    assert chosen == summary["chosen"]
    out = CliRunner().invoke(main, ["info", str(unreported_run)])
    assert out.exit_code == 0, out.output
    listed = [line.split(":")[0].strip() for line in out.output.splitlines()
              if line.startswith("  ") and line.split(":")[0].strip() in SC.SEGMENTS]
    assert listed == list(SC.SEGMENTS)
    # each with select's verdict, and the equivalent set when it holds several spaces
    for seg, v in summary["verdicts"].items():
        members = f": {', '.join(v['equivalent'])}" if len(v["equivalent"]) > 1 else ""
        assert f"  {seg}: {chosen[seg]} ({v['verdict']}{members})" in out.output


def test_skill_order_puts_phases_with_their_segment_and_follows_the_index():
    from sas_pipe.api import skill_order

    assert skill_order(["turn", "approach", "grasp.reach", "grasp.insert", "zz", "grasp"]) == [
        "approach", "grasp", "grasp.insert", "grasp.reach", "turn", "zz"]
    # select's segment_index, where it has one, is the order (detected skills: skill_0, ...)
    assert skill_order(["b", "a", "c"], {"c": 0, "a": 1, "b": 2}) == ["c", "a", "b"]


def test_fits_are_indexed_by_segment_and_abstraction(unreported_run):  # noqa: F811
    fits = sas_pipe.Run(unreported_run).fits()
    segment, name = next(iter(fits))
    fit = fits[segment, name]
    assert (fit.segment, fit.abstraction) == (segment, name)
    assert fits[(segment, name)] is fit
    assert fits.get((segment, name)) is fit
    assert fits.get((segment, "NoSuchSpace")) is None
    sentinel = object()
    assert fits.get((segment, "NoSuchSpace"), sentinel) is sentinel
    assert (segment, name) in fits and (segment, "NoSuchSpace") not in fits
    with pytest.raises(KeyError, match=f"abstraction 'NoSuchSpace'.*the fits of '{segment}': "
                                       f".*{name}"):
        fits[segment, "NoSuchSpace"]


@pytest.mark.parametrize("call", [
    lambda f: f.get("grasp", "ArmWristBlob"),   # two arguments, as for a dict: no silent default
    lambda f: f.get("grasp"),
    lambda f: f["grasp"],
    lambda f: f["grasp", "ArmWristBlob", "x"],
    lambda f: f[("grasp", 3)],
    lambda f: "grasp" in f,
])
def test_a_malformed_fits_key_is_a_type_error_showing_the_form(unreported_run, call):  # noqa: F811
    fits = sas_pipe.Run(unreported_run).fits()
    with pytest.raises(TypeError, match=r"keyed by \(segment, abstraction\)"):
        call(fits)
