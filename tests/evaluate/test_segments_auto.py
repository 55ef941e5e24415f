"""evaluate with segments="auto": each recorded segment (start state, goal test) runs the
spaces and fits of the detected skill that covers most of it (real segment and select stages
on the session's tiny real run)."""

from __future__ import annotations

import json
import shutil

import polars as pl
import pytest

from sas_pipe.errors import RunDirError

from .conftest import HELDOUT

# segment and select on a real 900-step demonstration: about 20 s more than the shared run
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def auto_run(selected_run, tmp_path_factory):
    from sas_pipe.engine import EngineConfig
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.segment.stage import segment
    from sas_pipe.select.stage import select

    run = tmp_path_factory.mktemp("evaluate-auto") / "run"
    shutil.copytree(selected_run, run)
    quiet = EngineConfig(progress=False)
    segment(run, engine=quiet)
    select(run, SelectConfig(segments="auto", trends=False), quiet)
    return run


def test_each_recorded_segment_runs_its_detected_skills_chosen_space(auto_run):
    from sas_pipe.artifacts.segments import load_segments, skill_of_recorded
    from sas_pipe.evaluate.config import EvaluateConfig
    from sas_pipe.evaluate.stage import evaluate

    tables = sorted((auto_run / "features").glob("*.parquet"))
    skill_of = skill_of_recorded(tables, load_segments(auto_run))
    sel = pl.read_parquet(auto_run / "selection" / "selection.parquet").filter(
        pl.col("selected"))
    chosen = dict(zip(sel["segment"], sel["abstraction"]))
    # the shortest recorded segment whose skill has a chosen space
    lengths = pl.read_parquet(tables[0]).group_by("segment").len()
    seg = next(s for s in lengths.sort("len")["segment"] if skill_of.get(s) in chosen)
    res = evaluate(auto_run, EvaluateConfig(heldout_demos=0, spaces=("chosen",), replay=False,
                                            horizon_factor=0.3, segments="auto"),
                   segments=[seg])
    row = res.table.row(0, named=True)
    assert res.table.height == 1 and row["segment"] == seg and row["demo_id"] == HELDOUT
    assert row["role"] == "chosen" and row["abstraction"] == chosen[skill_of[seg]]
    manifest = json.loads((auto_run / "manifest.json").read_text())["stages"]["evaluate"]
    assert manifest["skills"] == {seg: skill_of[seg]}
    assert manifest["config"]["segments"] == "auto"


def test_skill_of_recorded_is_the_skill_holding_most_steps(auto_run):
    from sas_pipe.artifacts.segments import load_segments, skill_of_recorded

    tables = sorted((auto_run / "features").glob("*.parquet"))
    segs = load_segments(auto_run)
    got = skill_of_recorded(tables, segs)
    df = pl.read_parquet(tables[0]).sort("step")
    for rec, skill in got.items():
        steps = df.filter(pl.col("segment") == rec)["step"]
        counts = {}
        for r in segs.iter_rows(named=True):
            counts[r["skill"]] = counts.get(r["skill"], 0) + int(
                steps.is_between(r["start_step"], r["end_step"]).sum())
        assert counts[skill] == max(counts.values())


@pytest.mark.parametrize("asked", ["recorded", "auto"])
def test_a_selection_made_on_other_segments_is_one_line(auto_run, selected_run, asked):
    from sas_pipe.evaluate.config import EvaluateConfig
    from sas_pipe.evaluate.stage import evaluate

    run = auto_run if asked == "recorded" else selected_run
    with pytest.raises(RunDirError) as err:
        evaluate(run, EvaluateConfig(heldout_demos=0, segments=asked))
    assert "\n" not in str(err.value) and f"not the {asked} ones" in str(err.value)


def test_bad_segments_value_is_a_config_error():
    from sas_pipe.errors import ConfigError
    from sas_pipe.evaluate.config import EvaluateConfig

    with pytest.raises(ConfigError, match="segments"):
        EvaluateConfig(segments="detected")
