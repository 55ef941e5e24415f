"""The real stages on a tiny run (2 synthetic demonstrations): featurize, select, report.

What the report shows must be what select wrote: its chosen space per segment, its trends row
for row, and its fitted policy as evaluated by select's own reader.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.report import recording as R
from sas_pipe.report.readback import component_values, read_recording
from sas_pipe.robot.spangle import constants as SC
from tests.report.conftest import DEMOS, build_run


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    from sas_pipe.model.config import SelectConfig
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report
    from sas_pipe.select.stage import select

    # Under the common umask 022 (test_output_directories_follow_the_umask): a shared run's
    # outputs must be readable by the other users.
    old = os.umask(0o022)
    try:
        run_dir = build_run(tmp_path_factory.mktemp("e2e"), selection=False)
        # A smaller RBF budget than the default 200: the same code, in a fraction of the time.
        # The synthetic logs drive the base and the arm at once in every segment, which no one
        # program reproduces (select's coverage rule would leave no space eligible): activity
        # alone decides here, as the report is what is tested.
        select(run_dir, SelectConfig(n_rbf=40, motor_coverage=False))
        # figures are checked in test_figures; here only what the data says
        return run_dir, report(run_dir, ReportConfig(demo_id=DEMOS[1].demo_id, figures=False))
    finally:
        os.umask(old)


def test_output_directories_follow_the_umask(real_run):
    """Every stage's output directory gets mkdir's mode under the umask (755 under 022), also
    those written whole through a temp directory (selection/, report/)."""
    run_dir, _ = real_run
    for name in (C.LOGS_DIR, C.FEATURES_DIR, C.SELECTION_DIR, C.REPORT_DIR):
        assert stat.S_IMODE((run_dir / name).stat().st_mode) == 0o755, name


def test_recording_verifies(real_run):
    rerun = Path(sys.executable).with_name("rerun")
    out = subprocess.run([str(rerun), "rrd", "verify", str(real_run[1].recording)],
                         check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_summary_names_selects_choice(real_run):
    from sas_pipe.artifacts.selection import chosen

    run_dir, result = real_run
    md = result.summary.read_text()
    for seg, name in chosen(run_dir).items():
        row = next(line for line in md.splitlines() if line.startswith(f"| {seg} | "))
        assert row.split(" | ")[2] == (name or "none")


def test_summary_agrees_with_selection_on_every_segment(real_run):
    """Each segment's summary is select's decision: selection.json's choice, verdict and
    equivalent set, and the selection table's best (rank 1), eligible spaces and
    per-criterion winners (rank 1), read, not recomputed."""
    from sas_pipe.artifacts.selection import load_selection, load_summary
    from sas_pipe.report.selection import load_selection_outputs
    from sas_pipe.report.summary import summarise

    run_dir, _ = real_run
    sel = load_selection_outputs(run_dir)
    table, summary = load_selection(run_dir), load_summary(run_dir)
    segments = list(dict.fromkeys(table["segment"].to_list()))
    got = {s.segment: s for s in summarise(sel.table, segments, sel.deciding,
                                           summary["verdicts"])}
    assert set(got) == set(summary["chosen"]) == set(summary["verdicts"]) == set(segments)
    for seg in segments:
        s, rows = got[seg], table.filter(pl.col("segment") == seg)
        verdict = summary["verdicts"][seg]
        assert s.chosen == summary["chosen"][seg] == verdict["selected"]
        assert s.verdict == verdict["verdict"]
        assert set(s.equivalent) == set(verdict["equivalent"])
        eligible = rows.filter(pl.col("eligible")).sort("rank")
        assert [x.abstraction for x in s.spaces] == eligible["abstraction"].to_list()
        assert s.best == (eligible["abstraction"][0] if eligible.height else None)
        if s.chosen is None:
            continue
        for crit, col in (("paper", "e_value"), ("bic", "bic"), ("heldout", "heldout")):
            first = rows.filter(pl.col(f"rank_{crit}") == 1)["abstraction"].to_list()
            assert s.winners[col] == (first[0] if first else None)
        best = s.space(s.best)
        assert best.score == best.criteria[sel.deciding]


def test_every_trend_of_select_is_in_the_recording(real_run):
    from sas_pipe.artifacts.selection import load_trends

    run_dir, result = real_run
    rows = read_recording(result.recording).rows
    trends = load_trends(run_dir)
    assert trends.height > 0
    for (seg, name), g in trends.group_by(["segment", "abstraction"]):
        assert rows[R.trend_entity(seg, name)] == g.height


def test_fitted_policy_is_selects_fit(real_run):
    from sas_pipe.artifacts.selection import chosen, load_fits

    run_dir, result = real_run
    fits = load_fits(run_dir)
    frame = pl.read_parquet(run_dir / C.FEATURES_DIR / f"{DEMOS[1].demo_id}.parquet")
    checked = 0
    for seg, name in chosen(run_dir).items():
        if name is None:
            continue
        fit = fits[(seg, name)]
        rows = frame.filter(pl.col("segment") == seg).sort("step")
        expect = fit.policy(rows)
        for j, var in enumerate(fit.motor_columns):
            got = component_values(result.recording, R.policy_entity(seg, var, "fitted"),
                                   "Scalars:scalars")
            np.testing.assert_allclose(np.concatenate(got), expect[:, j], rtol=1e-12)
            checked += 1
    assert checked >= len(SC.SEGMENTS)
