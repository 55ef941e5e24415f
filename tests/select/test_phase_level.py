"""The phase level (model/phases.py): which phases join, on small exact counts, and the inputs
the rule rejects; select builds it from its tables, labels the rows with it and stores it."""

from __future__ import annotations

import json

import polars as pl
import pytest

from sas_pipe.artifacts.selection import load_phase_level
from sas_pipe.engine import EngineConfig
from sas_pipe.errors import RunDirError, SasPipeError
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.phases import MIN_PHASE_STEPS, PhaseLevel, join_short_phases, joined_name
from sas_pipe.select.stage import select
from sas_pipe.testing.synthetic import SyntheticSpec, synthetic_demo, write_demo

ENG = EngineConfig(progress=False, workers=1)
INDEX = {"a.drive": 0, "a.square": 1, "a.creep": 2, "b.reach": 3, "b.insert": 4,
         "c.clear": 5, "c.drive": 6, "d.turn": 7}


def _skills(level):
    return [(n, list(ph)) for n, ph, _ in level.skills]


def test_a_short_phase_joins_the_next_of_its_segment_and_the_last_the_one_before():
    # square 1 step: joins creep (9 < 10 still) -> joins drive; clear 5 joins drive after it;
    # d.turn is short but alone in its segment: it stays
    demo = {"a.drive": 280, "a.square": 1, "a.creep": 8, "b.reach": 60, "b.insert": 30,
            "c.clear": 5, "c.drive": 70, "d.turn": 3}
    level = join_short_phases(INDEX, [demo, demo, demo], 10)
    assert _skills(level) == [("a.drive+square+creep", ["a.drive", "a.square", "a.creep"]),
                              ("b.reach", ["b.reach"]), ("b.insert", ["b.insert"]),
                              ("c.clear+drive", ["c.clear", "c.drive"]), ("d.turn", ["d.turn"])]
    assert [i for _, _, i in level.skills] == [0, 3, 4, 5, 7]
    # a joined skill long enough stops there: square + creep = 12 >= 10
    demo2 = {**demo, "a.creep": 11}
    level = join_short_phases(INDEX, [demo2], 10)
    assert _skills(level)[:2] == [("a.drive", ["a.drive"]),
                                  ("a.square+creep", ["a.square", "a.creep"])]
    assert level.skill_of("a.creep") == "a.square+creep" and level.index("a.square+creep") == 1
    assert level.steps("a.square+creep", demo2) == 12 and level.last_phase("a.square+creep") \
        == "a.creep" and level.segment("a.square+creep") == "a"
    assert level.first_of_segment("a.drive") and not level.first_of_segment("a.square+creep")


def test_short_in_most_demonstrations_not_in_some():
    long, short = {"b.reach": 60, "b.insert": 30}, {"b.reach": 60, "b.insert": 4}
    index = {"b.reach": 3, "b.insert": 4}
    # 2 of 3 short: joined; 1 of 3, or 1 of 2 (not more than half): not
    assert _skills(join_short_phases(index, [short, short, long], 10))[0] == \
        ("b.reach+insert", ["b.reach", "b.insert"])
    for demos in ([short, long, long], [short, long]):
        assert ("b.insert", ["b.insert"]) in _skills(join_short_phases(index, demos, 10))
    # only the demonstrations a phase ran in count: absent in two, short in the one it ran
    assert ("b.reach+insert", ["b.reach", "b.insert"]) in _skills(
        join_short_phases(index, [short, {"b.reach": 60}, {"b.reach": 60, "b.insert": 0}], 10))
    # exactly the minimum is not short
    assert ("b.insert", ["b.insert"]) in _skills(
        join_short_phases(index, [{"b.reach": 60, "b.insert": 10}], 10))
    assert len(join_short_phases(index, [long], 1).skills) == len(index)


def test_bad_inputs_are_rejected_in_one_line():
    ok = [{"a.drive": 100}]
    for args, match in (((INDEX, []), "no demonstrations"),
                        ((INDEX, ok, 0), "whole number >= 1"),
                        ((INDEX, ok, 2.5), "whole number >= 1"),
                        ((INDEX, [{"a.drive": -1}]), "not a whole number"),
                        ((INDEX, [{"a.drive": 1.5}]), "not a whole number"),
                        ((INDEX, [{"z.nope": 3}]), "no phase_index"),
                        (({"a.x": 0, "a.y": 0}, ok), "share a phase_index"),
                        (({"a.x": 0, "b.y": 1, "a.z": 2}, ok), "not consecutive"),
                        (({"a.x+y": 0}, ok), "segment.phase"),
                        (({"a.": 0}, ok), "segment.phase")):
        with pytest.raises(ValueError, match=match) as e:
            join_short_phases(*args)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="different segments"):
        joined_name(["a.x", "b.y"])
    with pytest.raises(ValueError, match="segment.phase"):
        joined_name(["a", "a"])   # a segment of one phase has nothing to join


def test_the_level_round_trips_and_a_misnamed_one_is_refused():
    level = join_short_phases(INDEX, [{"a.drive": 280, "a.square": 1, "a.creep": 8}])
    assert level.min_steps == MIN_PHASE_STEPS
    assert PhaseLevel.from_json(json.loads(json.dumps(level.to_json()))) == level
    bad = level.to_json()
    bad["skills"][0]["name"] = "a.drive"
    with pytest.raises(ValueError, match="not named by its phases"):
        PhaseLevel.from_json(bad)
    with pytest.raises(ValueError, match="not a phase level"):
        PhaseLevel.from_json({"skills": [{"name": "a.drive"}]})


def _short_phase(df):
    """Segment one: its first 3 rows phase p (short), the rest q; the rest of the table r."""
    n1 = df.filter(pl.col("segment") == "one").height
    idx = pl.int_range(0, pl.len())
    return df.sort("step").with_columns(
        phase=pl.when(idx < 3).then(pl.lit("one.p")).when(idx < n1).then(pl.lit("one.q"))
        .otherwise(pl.lit("two.r"))).with_columns(
        phase_index=pl.col("phase").replace_strict({"one.p": 0, "one.q": 1, "two.r": 2},
                                                   return_dtype=pl.Int32))


def test_select_fits_and_stores_the_joined_skills(tmp_path):
    spec = SyntheticSpec()
    for k in range(3):
        df = _short_phase(synthetic_demo(spec, f"demo_{k:04d}", 11 + k))
        write_demo(df, tmp_path / "run" / "features" / f"demo_{k:04d}.parquet", spec.ranges())
    lib = tmp_path / "run" / "library.toml"
    lib.write_text(spec.library_toml())
    res = select(tmp_path / "run", SelectConfig(abstractions=lib, segments="phases"), ENG)
    assert set(res.selection["segment"].to_list()) == {"one.p+q", "two.r"}
    level = load_phase_level(tmp_path / "run")
    assert _skills(level) == [("one.p+q", ["one.p", "one.q"]), ("two.r", ["two.r"])]
    summary = json.loads((tmp_path / "run" / "selection" / "selection.json").read_text())
    assert summary["phase_level"] == level.to_json()
    # (refine, evaluate and report run on the level: tests/refine/test_phases.py and beside)
    # a selection on the recorded segments has no phase level: one line
    select(tmp_path / "run", SelectConfig(abstractions=lib), ENG)
    with pytest.raises(RunDirError, match="not the phases"):
        load_phase_level(tmp_path / "run")


def test_tables_whose_phase_indices_disagree_are_refused(tmp_path):
    spec = SyntheticSpec()
    for k in range(2):
        df = _short_phase(synthetic_demo(spec, f"demo_{k:04d}", 11 + k))
        if k:
            df = df.with_columns(phase_index=pl.col("phase_index").replace({2: 5}))
        write_demo(df, tmp_path / "run" / "features" / f"demo_{k:04d}.parquet", spec.ranges())
    lib = tmp_path / "run" / "library.toml"
    lib.write_text(spec.library_toml())
    with pytest.raises(SasPipeError, match="phase 'two.r' has phase_index 5 here but 2"):
        select(tmp_path / "run", SelectConfig(abstractions=lib, segments="phases"), ENG)
    assert not (tmp_path / "run" / "selection").exists()
