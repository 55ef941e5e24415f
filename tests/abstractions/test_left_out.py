"""A log that cannot feed some programs (here: no sonar channel) gets a table without their
columns, and select and segment leave the abstractions that need them out of every table.

Independent check: the selection over a run in which one log lacks the sonar equals, frame for
frame, the selection over the complete tables with a library that never had the sonar
abstractions.
"""

from __future__ import annotations

import json
import tomllib

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.artifacts.selection import SELECTION_FILE, selection_dir
from sas_pipe.cli import main
from sas_pipe.data_files import data_path
from sas_pipe.robot.spangle import constants as SC
from tests.abstractions.test_unlabelled import SMALL_LIBRARY
from tests.logs.mcap_variants import rewrite

DEMOS = ["demo-000000", "demo-000001"]
SONAR = ("SonarObject", "SonarHole", "SonarHoleDoorBlob")
TIMING = ("wall_s",)


def invoke(*args):
    result = CliRunner().invoke(main, [*map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


def _run(root, recorded_logs, without_sonar=()):
    (root / C.LOGS_DIR).mkdir(parents=True)
    for demo in DEMOS:
        src, dest = recorded_logs / f"{demo}.mcap", root / C.LOGS_DIR / f"{demo}.mcap"
        if demo in without_sonar:
            rewrite(src, dest, drop=[SC.TOPIC_SONAR])
        else:
            dest.write_bytes(src.read_bytes())
    return root


def _library_without_sonar(path):
    doc = tomllib.loads(data_path("abstractions.toml").read_text())
    lines = []
    for a in doc["abstraction"]:
        if a["name"] in SONAR:
            continue
        sensors = ", ".join(f'"{s}"' for s in a["sensors"])
        lines += ["[[abstraction]]", f'name = "{a["name"]}"', f"sensors = [{sensors}]",
                  f'motor = "{a["motor"]}"', ""]
    path.write_text("\n".join(lines))
    return path


def _selection(run):
    frame = pl.read_parquet(selection_dir(run) / SELECTION_FILE)
    return frame.drop([c for c in frame.columns if c in TIMING])


@pytest.fixture(scope="module")
def runs(recorded_logs, tmp_path_factory):
    root = tmp_path_factory.mktemp("left_out")
    lacking = _run(root / "lacking", recorded_logs, without_sonar=[DEMOS[1]])
    complete = _run(root / "complete", recorded_logs)
    return lacking, complete, _library_without_sonar(root / "no_sonar.toml")


def test_select_leaves_the_abstractions_out_of_every_table(runs):
    lacking, complete, no_sonar = runs
    feat = invoke("featurize", lacking)
    assert feat.exit_code == 0, feat.output
    (warning,) = [x for x in feat.stderr.splitlines() if "left out" in x]
    assert warning.startswith(f"warning: 1 table(s) ({DEMOS[1]}) lack the inputs of 2 "
                              "program(s), left out: sonar_hole, sonar_object")
    sel = invoke("select", lacking, "--no-trends")
    assert sel.exit_code == 0, sel.output
    (line,) = [x for x in sel.stderr.splitlines() if x.startswith("warning:")]
    assert line.startswith("warning: 3 abstraction(s) left out of every table: ")
    assert all(name in line for name in SONAR)
    summary = json.loads((selection_dir(lacking) / "selection.json").read_text())
    assert sorted(summary["left_out_abstractions"]) == sorted(SONAR)
    assert summary["files"] == [f"{d}.parquet" for d in DEMOS]   # no table left out

    assert invoke("featurize", complete).exit_code == 0
    assert invoke("select", complete, "--no-trends", "--abstractions", no_sonar).exit_code == 0
    got, want = _selection(lacking), _selection(complete)
    assert not set(got["abstraction"]) & set(SONAR)
    assert got.equals(want)


def test_segment_leaves_them_out_too(runs, tmp_path):
    lacking = runs[0]
    library = tmp_path / "small.toml"
    library.write_text(SMALL_LIBRARY)
    assert invoke("featurize", lacking, "--abstractions", library).exit_code == 0
    seg = invoke("segment", lacking, "--abstractions", library)
    assert seg.exit_code == 0, seg.output
    (line,) = [x for x in seg.stderr.splitlines() if x.startswith("warning:")]
    assert line.startswith("warning: 1 abstraction(s) left out of every table: SonarObject")
