"""`sas-pipe record` end to end, bad input, and an interrupted batch resumed."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.record.config import RecordConfig
from sas_pipe.record.stage import record
from sas_pipe.robot.spangle.mcap_log import McapSink

from .conftest import DecodedLog

SHORT = RecordConfig(cameras=False, max_duration_s=5.0)   # stops inside approach: a fast failure


def test_record_end_to_end(tmp_path):
    run = tmp_path / "run"
    result = CliRunner().invoke(main, ["record", str(run), "--demos", "1", "--seed", "5",
                                       "--config", "cameras=false"])
    assert result.exit_code == 0, result.output
    last = result.stdout.strip().splitlines()[-1]
    assert last.startswith("record: 1 succeeded, 0 failed;") and "real-time factor" in last
    log = run / "logs" / "demo-000005.mcap"
    decoded = DecodedLog(log.read_bytes())
    assert decoded.meta["success"] == "true" and decoded.meta["seed"] == "5"
    assert json.loads(decoded.meta["config"])["cameras"] is False
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["stages"]["record"]["succeeded"] == ["demo-000005"]
    assert [p.name for p in (run / "logs").iterdir()] == ["demo-000005.mcap"]


def test_failed_demos_left_out_unless_kept(tmp_path):
    run = tmp_path / "run"
    args = ["record", str(run), "--demos", "1", "--config", "cameras=false",
            "--config", "max_duration_s=5"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 4   # the batch policy: an item failed, the others written
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: demo-000000: ") and "(left out;" in line
    assert "0 succeeded, 1 failed" in result.stdout
    assert not list((run / "logs").iterdir())
    result = CliRunner().invoke(main, args + ["--keep-failed"])
    assert result.exit_code == 0   # asked for as data: not a failed item
    assert "kept: demo-000000 failed its task" in result.stderr
    log = run / "logs" / "demo-000000.mcap"
    assert DecodedLog(log.read_bytes()).meta["success"] == "false"


@pytest.mark.parametrize("extra", [
    ["--demos", "0"], ["--demos", "-2"], ["--config", "bogus_key=1"],
    ["--config", "cameras=maybe"], ["--config", "control_rate_hz=-5"],
    ["--config", "camera_rate_hz=7"], ["--config", "noequals"],
])
def test_bad_input_one_line_error_nothing_written(tmp_path, extra):
    run = tmp_path / "run"
    result = CliRunner().invoke(main, ["record", str(run), "--demos", "1"] + extra)
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    assert not run.exists()


def test_unwritable_run_dir(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    result = CliRunner().invoke(main, ["record", str(blocker / "run"), "--demos", "1"])
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    result = CliRunner().invoke(main, ["record", str(blocker), "--demos", "1"])
    assert result.exit_code != 0 and result.stderr.count("\n") == 1


def test_interrupted_batch_leaves_no_partial_log_and_resumes(tmp_path, monkeypatch):
    run = tmp_path / "run"
    logs = run / "logs"
    original = McapSink.control_step

    def interrupt_seed_1(self, ep, data):
        if ep.seed == 1 and data.step == 30:
            raise KeyboardInterrupt
        original(self, ep, data)

    monkeypatch.setattr(McapSink, "control_step", interrupt_seed_1)
    with pytest.raises(KeyboardInterrupt):
        record(run, SHORT, demos=3, seed=0, keep_failed=True)
    assert sorted(p.name for p in logs.iterdir()) == ["demo-000000.mcap"]   # no temp, no partial
    first = (logs / "demo-000000.mcap").read_bytes()
    (logs / ".tmp-demo-000002.mcap.abcd").write_bytes(b"left by a killed process")
    monkeypatch.setattr(McapSink, "control_step", original)
    summary = record(run, SHORT, demos=3, seed=0, keep_failed=True)
    assert [r.status for r in summary.results] == ["existing", "kept-failed", "kept-failed"]
    assert sorted(p.name for p in logs.iterdir()) == [
        "demo-000000.mcap", "demo-000001.mcap", "demo-000002.mcap"]
    assert (logs / "demo-000000.mcap").read_bytes() == first


def test_config_overrides_and_validation():
    cfg = RecordConfig.load(["cameras=false", "camera_rate_hz=5", "sonar_rays_per_cone=3"])
    assert cfg.cameras is False and cfg.camera_every == 4 and cfg.sonar_rays_per_cone == 3
    assert RecordConfig().substeps == 12 and RecordConfig().camera_every == 2
    from sas_pipe.errors import ConfigError
    for bad in (["sonar_rays_per_cone=2.5"], ["physics_rate_hz=250"], ["image_width_px=0"],
                ["sonar_noise_m=nan"]):
        with pytest.raises(ConfigError):
            RecordConfig.load(bad)
    with pytest.raises(ConfigError):
        RecordConfig(cameras="yes")
