"""report and evaluate find their logs as featurize does (sas_pipe.logs.sources): rosbag2
directories in RUN/logs/ or given with --logs, as well as bare .mcap files.

The seed-0 and seed-1 demonstrations (recorded once per suite) as bags: rewritten by rosbags'
Writer (messages only), or kept as the storage file of a bag directory (`ros2 bag reindex`),
which keeps the saved start states evaluate needs.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from sas_pipe import constants as C
from sas_pipe.api import Run
from sas_pipe.closedloop.heldout import start_logs
from sas_pipe.closedloop.startstate import read_demo_log, restore_segment_start
from sas_pipe.errors import InputFileError
from sas_pipe.report.demo_log import read_demo_log_file
from sas_pipe.report.inputs import find_inputs
from tests.logs.bags import reindexed_bag, rewrite_as_bag

DEMO, OTHER = "demo-000000", "demo-000001"


def _run_with_selection(tmp_path):
    """A run directory with features and selection files present (report checks they exist
    before it looks for the log)."""
    run = tmp_path / "run"
    (run / C.FEATURES_DIR).mkdir(parents=True)
    for demo in (DEMO, OTHER):
        (run / C.FEATURES_DIR / f"{demo}.parquet").write_bytes(b"")
    (run / C.SELECTION_DIR).mkdir()
    for name in ("selection.parquet", "trends.parquet"):
        (run / C.SELECTION_DIR / name).write_bytes(b"")
    return run


def test_report_reads_the_demonstration_from_a_bag_in_run_logs(recorded_logs, tmp_path):
    run = _run_with_selection(tmp_path)
    (run / C.LOGS_DIR).mkdir()
    bag = rewrite_as_bag(recorded_logs / f"{DEMO}.mcap", run / C.LOGS_DIR / DEMO)
    inputs = find_inputs(run, DEMO)
    assert inputs.log_path == bag
    from_bag = read_demo_log_file(inputs.log_path, DEMO)
    from_mcap = read_demo_log_file(recorded_logs / f"{DEMO}.mcap", DEMO)
    assert from_mcap.cameras and set(from_bag.cameras) == set(from_mcap.cameras)
    for side, stream in from_mcap.cameras.items():
        got = from_bag.cameras[side]
        assert got.images == stream.images and len(stream.images) > 100, side
        assert np.array_equal(got.t_s, stream.t_s) and np.array_equal(got.k, stream.k), side
    assert from_bag.segments.names == from_mcap.segments.names
    assert Run(run).logs() == [bag]


def test_report_finds_a_log_given_with_logs(recorded_logs, tmp_path):
    run = _run_with_selection(tmp_path)
    bag = rewrite_as_bag(recorded_logs / f"{OTHER}.mcap", tmp_path / "bags" / OTHER,
                         storage="sqlite3")
    assert find_inputs(run, OTHER, logs=[tmp_path / "bags"]).log_path == bag
    with pytest.raises(Exception, match="sas-pipe record"):   # neither RUN/logs nor --logs
        find_inputs(run, OTHER)


def test_evaluate_starts_from_bags_in_run_logs_and_given_with_logs(recorded_logs, tmp_path):
    run = tmp_path / "run"
    (run / C.LOGS_DIR).mkdir(parents=True)
    fitted = reindexed_bag(recorded_logs / f"{DEMO}.mcap", run / C.LOGS_DIR / DEMO)
    heldout = reindexed_bag(recorded_logs / f"{OTHER}.mcap", tmp_path / "bags" / OTHER)
    got = start_logs(run, 0, None, None, None, {DEMO}, extra=[tmp_path / "bags"])
    assert got == [(heldout, True)]
    assert start_logs(run, 0, None, None, [DEMO], {DEMO}) == [(fitted, False)]
    # the bag's storage file carries the seed and the start states: the same as the .mcap's
    a, b = read_demo_log(heldout), read_demo_log(recorded_logs / f"{OTHER}.mcap")
    assert (a.demo_id, a.seed, a.spans, a.states) == (b.demo_id, b.seed, b.spans, b.states)
    ep = restore_segment_start(a, "turn")
    try:
        assert ep.step_count == a.spans["turn"].first_step
    finally:
        ep.close()


def test_a_bag_without_start_states_is_named_in_one_line(recorded_logs, tmp_path):
    """rosbag2 has no attachments: a bag rewritten message by message keeps the metadata
    (custom_data) but not the saved states, and evaluate says so."""
    bag = rewrite_as_bag(recorded_logs / f"{OTHER}.mcap", tmp_path / OTHER)
    log = read_demo_log(bag)
    assert log.seed == read_demo_log(recorded_logs / f"{OTHER}.mcap").seed and not log.states
    with pytest.raises(InputFileError, match="no saved start state for segment 'turn'") as exc:
        restore_segment_start(log, "turn")
    assert "\n" not in str(exc.value) and str(bag) in str(exc.value)


def test_the_held_out_folder_holds_bags_too(recorded_logs, tmp_path):
    run = tmp_path / "run"
    (run / "evaluate" / C.LOGS_DIR).mkdir(parents=True)
    shutil.copy(recorded_logs / f"{DEMO}.mcap", run / "evaluate" / C.LOGS_DIR)
    bag = reindexed_bag(recorded_logs / f"{OTHER}.mcap", run / "evaluate" / C.LOGS_DIR / OTHER)
    got = start_logs(run, 0, None, None, None, set())
    assert got == [(run / "evaluate" / C.LOGS_DIR / f"{DEMO}.mcap", True), (bag, True)]


def test_report_names_a_missing_logs_path_in_one_line(tmp_path):
    from click.testing import CliRunner

    from sas_pipe.cli import main

    run = _run_with_selection(tmp_path)
    missing = tmp_path / "nowhere"
    result = CliRunner().invoke(main, ["report", str(run), "--logs", str(missing)])
    lines = result.output.strip().splitlines()
    assert result.exit_code != 0 and len(lines) == 1, result.output
    assert lines[0].startswith("error:") and str(missing) in lines[0], lines
