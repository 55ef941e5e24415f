"""`featurize --clock-rate-hz R`: steps at a fixed rate, each with the latest message of every
input, for logs whose topics do not run at the control rate.

Known answers on a recorded log (every topic at the 20 Hz control rate, stamped k x 50 ms): at
20 Hz the ticks are the control steps, so the table is the default one; at 10 Hz every other
step's sensor readings and levels in force, and each action the change over two steps.
"""

from __future__ import annotations

import json

import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.artifacts.feature_table import PROVENANCE_METADATA_KEY
from sas_pipe.cli import main
from sas_pipe.errors import ConfigError
from sas_pipe.featurize.config import FeaturizeConfig

DEMO = "demo-000000"


def invoke(*args):
    result = CliRunner().invoke(main, [*map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


@pytest.fixture(scope="module")
def tables(recorded_logs, tmp_path_factory):
    """The default table, and the 20 Hz and 10 Hz ones (each from its own run)."""
    out = {}
    for name, args in [("default", []), ("20", ["--clock-rate-hz", "20"]),
                       ("10", ["--clock-rate-hz", "10"])]:
        run = tmp_path_factory.mktemp(f"rate{name}")
        (run / C.LOGS_DIR).mkdir()
        (run / C.LOGS_DIR / f"{DEMO}.mcap").write_bytes(
            (recorded_logs / f"{DEMO}.mcap").read_bytes())
        result = invoke("featurize", run, *args)
        assert result.exit_code == 0, result.output
        out[name] = run / C.FEATURES_DIR / f"{DEMO}.parquet"
    return out


def test_at_the_control_rate_the_table_is_the_default_one(tables):
    assert pl.read_parquet(tables["20"]).equals(pl.read_parquet(tables["default"]))
    meta = json.loads(pl.read_parquet_metadata(tables["20"])[PROVENANCE_METADATA_KEY])
    assert meta["clock"] == "rate:20"


def test_at_half_the_rate_every_other_step(tables):
    full, half = pl.read_parquet(tables["default"]), pl.read_parquet(tables["10"])
    assert half.height == (full.height + 1) // 2
    assert half["t"].to_list() == pytest.approx([0.1 * k for k in range(half.height)])
    assert half["step"].to_list() == list(range(half.height))
    even = full.gather_every(2)
    held = [c for c in full.columns
            if c.startswith((C.SENSOR_PREFIX, C.MOTOR_PREFIX)) or c in ("segment",
                                                                         "segment_index")]
    assert half.select(held).equals(even.select(held))
    # an action is the change of its level in force over the step: here two control steps
    for a in (c for c in full.columns if c.startswith(C.ACTION_PREFIX)):
        m = C.MOTOR_PREFIX + a[len(C.ACTION_PREFIX):]
        levels = even[m].to_numpy()
        assert half[a].to_numpy()[:-1] == pytest.approx(levels[1:] - levels[:-1], abs=1e-12)


def test_a_rate_table_is_up_to_date_for_its_rate_only(tables):
    run = tables["10"].parent.parent
    again = invoke("featurize", run, "--clock-rate-hz", "10")
    assert again.exit_code == 0 and "1 up to date" in again.stdout
    other = invoke("featurize", run, "--clock-rate-hz", "5")
    assert other.exit_code == 0 and "1 table(s) written" in other.stdout


@pytest.mark.parametrize("kwargs", [{"clock_rate_hz": 0.0}, {"clock_rate_hz": -1.0},
                                    {"clock_rate_hz": 20.0, "clock": "joint_states"}])
def test_bad_rates_are_refused(kwargs):
    with pytest.raises(ConfigError):
        FeaturizeConfig(**kwargs)
