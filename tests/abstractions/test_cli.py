"""`sas-pipe featurize` on bad input: one clear line, other logs still done, no partial table."""

import pytest
from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.testing.featurize_log import LogSpec


def invoke(*args):
    result = CliRunner().invoke(main, ["featurize", *map(str, args)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exc_info
    return result


def error_lines(result):
    return [line for line in result.stderr.splitlines() if line.strip()]


def features(run):
    return sorted(p.name for p in (run / "features").iterdir())


def test_good_run_prints_one_summary_line(make_run):
    run = make_run(LogSpec(n_steps=4, demo_id="a"), LogSpec(n_steps=4, demo_id="b"))
    result = invoke(run, "--workers", "1")
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().splitlines() == [
        f"featurize: 2 table(s) written, 0 up to date, 0 failed, 8 steps -> {run / 'features'}"]
    assert features(run) == ["a.parquet", "b.parquet"]


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def corrupt(path):
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage,needle", [(truncate, "truncated or corrupt"),
                                           (corrupt, "truncated or corrupt")])
def test_damaged_log_is_named_and_the_others_still_processed(make_run, damage, needle):
    run = make_run(LogSpec(n_steps=4, demo_id="bad"), LogSpec(n_steps=4, demo_id="good"))
    damage(run / "logs" / "bad.mcap")
    result = invoke(run)
    assert result.exit_code == 4   # the batch policy: one log failed, the other is written
    (line,) = error_lines(result)
    assert line.startswith("error: ") and "bad.mcap: " in line
    assert needle in line and "Traceback" not in result.output
    assert features(run) == ["good.parquet"]
    assert "1 table(s) written, 0 up to date, 1 failed" in result.stdout


def test_missing_channel_is_named(make_run):
    run = make_run(LogSpec(n_steps=4, omit=(C.TOPIC_SONAR,)))
    result = invoke(run)
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert f"channel {C.TOPIC_SONAR} (sonar) is missing" in line and "demo_0000.mcap" in line
    assert features(run) == []


def test_channel_with_an_unexpected_schema_is_named(make_run):
    run = make_run(LogSpec(n_steps=4, schema_override={C.TOPIC_CMD_VEL: "sas_pipe_msgs/msg/Segment"}))
    result = invoke(run)
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert (f"channel {C.TOPIC_CMD_VEL} has schema 'sas_pipe_msgs/msg/Segment', expected "
            "'geometry_msgs/msg/Twist'") in line
    assert features(run) == []


def test_image_that_does_not_decode_is_named_with_its_channel_and_time(make_run):
    run = make_run(LogSpec(n_steps=6, bad_image_step=4, demo_id="bad"),
                   LogSpec(n_steps=3, demo_id="good"))
    result = invoke(run, "--workers", "2")
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert "bad.mcap" in line and f"channel {C.TOPIC_CAMERA_LEFT_IMAGE} at t=0.200 s" in line
    assert "does not decode" in line
    assert features(run) == ["good.parquet"]


def test_every_failure_gets_its_line(make_run):
    run = make_run(LogSpec(n_steps=2, demo_id="a", omit=(C.TOPIC_CMD_VEL,)),
                   LogSpec(n_steps=2, demo_id="b", omit=(C.TOPIC_SEGMENT,)))
    result = invoke(run)
    lines = error_lines(result)
    assert result.exit_code != 0 and len(lines) == 2
    assert "a.mcap" in lines[1] or "a.mcap" in lines[0]
    assert any(f"channel {C.TOPIC_SEGMENT} (segment) is missing" in x for x in lines)


def test_library_naming_a_column_that_does_not_exist(make_run, tmp_path):
    lib = tmp_path / "lib.toml"
    lib.write_text('[[abstraction]]\nname = "Knob"\nsensors = ["s.blob.knob.*"]\n'
                   'motor = "navigation"\n')
    run = make_run(LogSpec(n_steps=2))
    result = invoke(run, "--abstractions", lib)
    assert result.exit_code != 0
    (line,) = error_lines(result)
    assert str(lib) in line and "'Knob'" in line and "'s.blob.knob.*'" in line
    assert not (run / "features").exists() or features(run) == []


def test_unknown_role_in_config_and_missing_logs(make_run, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[featurize.topics]\nlidar = "/scan"\n')
    run = make_run(LogSpec(n_steps=2))
    result = invoke(run, "--config", cfg)
    assert result.exit_code != 0 and "featurize.topics" in error_lines(result)[0]
    result = invoke(tmp_path / "nowhere")
    assert result.exit_code != 0
    assert "no logs/ directory" in error_lines(result)[0]
