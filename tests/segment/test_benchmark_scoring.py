"""benchmarks/segment.py's precision against the recorded boundaries and the demonstrator's
phase changes: known answers on small exact lists, and a conditions file read back."""

from tests._benchmarks import load_benchmark as _load


def test_event_precision_counts_each_detection_once_against_the_union():
    seg = _load("segment")
    truth, phases = [100, 200], [150, 203]
    # 98 -> 100; 149 -> phase 150; 201 -> 200 (nearest first), 206 -> phase 203 (3 away);
    # 300 matches nothing; 151 would be a second detection for phase 150: only one counts
    found = [98, 149, 151, 201, 206, 300]
    assert seg.event_precision(truth, phases, found, 5) == (6, 2, 4)
    # without phases (b) equals (a); at +-1 only 201 -> 200 and 149 -> 150 are left
    assert seg.event_precision(truth, [], found, 5) == (6, 2, 2)
    assert seg.event_precision(truth, phases, found, 1) == (6, 1, 2)
    assert seg.event_precision([], [], [], 5) == (0, 0, 0)


def test_phase_changes_are_read_from_world_conditions_output(tmp_path):
    text = (
        "demo-000000 seed 0: success True, segments {'approach': 304}, re-simulation repeats "
        "the log: True\n"
        "    step  296 approach      drive -> square   on distance: +0.0091 m\n"
        "    step  303 approach      creep -> end      on distance: +0.0029 m\n"
        "    step  783 push           push -> let_go   on door_angle: door 1.129 rad\n"
        "  steps held by min_segment_steps: 0\n"
        "demo-000001 seed 1: success True, segments {}, re-simulation repeats the log: True\n"
        "    step  10 grasp         reach -> insert   on distance: 0.012 m\n")
    f = tmp_path / "conditions.txt"
    f.write_text(text)
    got = _load("segment_strength").phase_changes(f)
    # the first step of each new phase; the segment's own end ("-> end") is not a phase change
    assert got == {"demo-000000": [(297, "approach:drive->square"), (784, "push:push->let_go")],
                   "demo-000001": [(11, "grasp:reach->insert")]}


def test_split_strength_favours_the_planted_boundary_and_its_columns_add_up(tmp_path):
    from sas_pipe.segment.config import SegmentConfig
    from sas_pipe.segment.tables import build_plan, load_demo, returns
    from tests.segment.synth import planted_table, write_library, write_table

    path = write_table(planted_table([60, 50], "AB"), tmp_path / "features" / "d.parquet")
    cfg = SegmentConfig(abstractions=write_library(tmp_path))
    plan = build_plan(path, cfg)
    d = load_demo(path, plan, cfg)
    split = _load("segment_strength").split_strength
    at = split(d, returns(d.reward), 0, 60, 109, cfg, plan.motor_columns)
    inside = split(d, returns(d.reward), 0, 30, 59, cfg, plan.motor_columns)
    assert at["total"] > 50 and inside["total"] < 0
    for bf in (at, inside):
        cols = sum(v for k, v in bf.items() if k.startswith("col:"))
        assert abs(cols - bf["motor"]) < 1e-6
        assert abs(bf["return"] + bf["motor"] - bf["total"]) < 1e-6
    names = [m.name for m in plan.models]
    assert (names[at["q_before"]], names[at["q_after"]]) == ("A", "B")


def test_saturation_switches_explain_only_what_boundaries_and_phases_leave():
    sat = _load("segment_saturation")
    # a switch is a step whose value differs from the one before; the first step is none
    assert sat.changes(50, [True, True, False, False, True]) == [52, 54]
    assert sat.changes(50, []) == [] and sat.changes(50, [False]) == []
    truth, phases, switches = [100], [150], [120, 180]
    # 101 -> boundary; 149 -> phase; 121 and 183 are near switches only; 140 is near nothing
    found = [101, 121, 140, 149, 183]
    got = sat.classify(found, truth, phases, switches, 5)
    assert (got["recorded"], got["phase"], got["unmatched"]) == (1, 1, 3)
    assert got["unmatched_far_from_events"] == 3 and got["unmatched_near_switch"] == 2
    assert sat.offsets(found, truth, phases, switches, 5) == [1, 3]
    # a logged clamp change counts only where no switch is near: 140 (clamp at 142), not 121
    got = sat.classify(found, truth, phases, switches, 5, clamps=[118, 142])
    assert got["unmatched_near_clamp_only"] == 1 and got["unmatched_near_switch"] == 2
    # a switch next to a phase change explains nothing the phase change does not
    got = sat.classify([151], truth, phases, [152], 5)
    assert got["phase"] == 1 and got["unmatched_near_switch"] == 0


def test_auto_choice_parts_relabels_one_way_at_a_time():
    import numpy as np
    import polars as pl

    parts = _load("auto_choice_parts")
    df = pl.DataFrame({"step": range(8), "segment": ["a"] * 3 + ["b"] * 5,
                       "segment_index": pl.Series([0] * 3 + [1] * 5, dtype=pl.Int32)})
    skill = np.array(["k1", "k1", "k2", "k2", "k2", "k3", "k3", "k3"])
    names = df["segment"].to_numpy()
    # b's own largest piece in this demonstration is k3 (3 of its 5 rows)
    assert parts.local_mode(names, skill, "b").tolist() == [False] * 5 + [True] * 3
    # the cut: b keeps its k2 rows, its k3 rows become b~rest (index 100 + 1); a is untouched
    cut = parts.relabel(df, {"b": skill == "k2"})
    assert cut["segment"].to_list() == ["a"] * 3 + ["b"] * 2 + ["b~rest"] * 3
    assert cut["segment_index"].to_list() == [0, 0, 0, 1, 1, 101, 101, 101]
    # all of K: b is every k2 row, a's row 2 included; b's other rows are b~rest
    took = parts.relabel(df, {"b": skill == "k2"}, take=("b", skill == "k2"))
    assert took["segment"].to_list() == ["a", "a", "b", "b", "b", "b~rest", "b~rest", "b~rest"]
    assert took["segment_index"].dtype == pl.Int32


def test_saturation_benchmark_refuses_bad_arguments_in_one_line(tmp_path):
    import subprocess
    import sys

    from tests._benchmarks import BENCHMARKS

    def run(*args):
        return subprocess.run([sys.executable, str(BENCHMARKS / "segment_saturation.py"), *args],
                              check=False, capture_output=True, text=True)
    bad = run(str(tmp_path), "--segments", "grasp,foo")
    want = ("error: --segments: no segment 'foo' (one of approach, grasp, turn, reposition, "
            "push, traverse)")
    assert bad.returncode != 0 and bad.stderr.strip().splitlines() == [want]
    bad = run(str(tmp_path))
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1
    assert "no segmentation/segments.parquet" in bad.stderr
