"""The real stages on a tiny run (2 synthetic demonstrations): featurize, select, report.

What the report shows must be what select wrote: its chosen space per segment, its trends row
for row, and its fitted policy as evaluated by select's own reader.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from sas_pipe import constants as C
from sas_pipe.report import recording as R
from sas_pipe.report.readback import component_values, read_recording
from tests.report.conftest import DEMOS, build_run


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    from sas_pipe.report.config import ReportConfig
    from sas_pipe.report.stage import report
    from sas_pipe.select.config import SelectConfig
    from sas_pipe.select.stage import select

    run_dir = build_run(tmp_path_factory.mktemp("e2e"), selection=False)
    # A smaller RBF budget than the default 200: the same code, in a fraction of the time.
    select(run_dir, SelectConfig(n_rbf=40))
    # figures are checked in test_figures; here only what the data says
    return run_dir, report(run_dir, ReportConfig(demo_id=DEMOS[1].demo_id, figures=False))


def test_recording_verifies(real_run):
    rerun = Path(sys.executable).with_name("rerun")
    out = subprocess.run([str(rerun), "rrd", "verify", str(real_run[1].recording)],
                         check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_summary_names_selects_choice(real_run):
    from sas_pipe.select.outputs import chosen

    run_dir, result = real_run
    md = result.summary.read_text()
    for seg, name in chosen(run_dir).items():
        row = next(line for line in md.splitlines() if line.startswith(f"| {seg} | "))
        assert row.split(" | ")[1] == (name or "none")


def test_every_trend_of_select_is_in_the_recording(real_run):
    from sas_pipe.select.outputs import load_trends

    run_dir, result = real_run
    rows = read_recording(result.recording).rows
    trends = load_trends(run_dir)
    assert trends.height > 0
    for (seg, name), g in trends.group_by(["segment", "abstraction"]):
        assert rows[R.trend_entity(seg, name)] == g.height


def test_fitted_policy_is_selects_fit(real_run):
    from sas_pipe.select.outputs import chosen, load_fits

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
    assert checked >= len(C.SEGMENTS)
