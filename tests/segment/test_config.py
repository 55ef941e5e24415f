"""SegmentConfig is a StageSettings like every stage's config: its options generated from the
dataclass (the older option names still working), --config FILE.toml|KEY=VALUE, one-line
errors, and the same to_dict (the per-table files' settings fingerprint) as before."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.cliutil import config_options
from sas_pipe.segment.config import SegmentConfig
from sas_pipe.segment.stage import settings_fingerprint
from sas_pipe.settings import StageSettings, default_of
from tests.segment.synth import planted_table, write_library, write_table


@click.command()
@config_options(SegmentConfig)
def probe(cfg: SegmentConfig) -> None:
    click.echo(json.dumps(cfg.to_dict()))


def probed(*args: str) -> dict:
    res = CliRunner().invoke(probe, list(args))
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def test_every_field_has_help_and_an_option_defaulting_to_unset():
    assert issubclass(SegmentConfig, StageSettings) and SegmentConfig.SECTION == "segment"
    params = {p.name: p for p in main.get_command(None, "segment").params}
    assert "config" in params
    for f in dataclasses.fields(SegmentConfig):
        assert f.metadata.get("help"), f.name
        opt = params[f.name]
        assert opt.default is None, f.name          # the default is the dataclass's alone
        if default_of(f) is not None:
            assert f"[default: {default_of(f)}]" in opt.help, (f.name, opt.help)


@pytest.mark.parametrize("args, field, value", [
    (["--features", "/f"], "features_dir", "/f"), (["--features-dir", "/f"], "features_dir", "/f"),
    (["--particles", "7"], "max_particles", 7), (["--max-particles", "7"], "max_particles", 7),
    (["--motor", "active"], "motor", "active"), (["--reward", "column"], "reward", "column"),
    (["--motor-variance", "known"], "motor_variance", "known"),
    (["--motor-noise-scale", "0.01"], "motor_noise_scale", 0.01),
    (["--merge-on", "abstraction"], "merge_on", "abstraction"),
    (["--min-segment-steps", "3"], "min_segment_steps", 3),
    (["--consolidate", "total"], "consolidate", "total"),
    (["--consolidate-min-log-bf", "2.5"], "consolidate_min_log_bf", 2.5),
    (["--same-program-penalty", "4"], "same_program_penalty", 4.0),
    (["--driver-penalty", "3"], "driver_penalty", 3.0),
    (["--driver-unit", "column"], "driver_unit", "column"),
    (["--driver-active-frac", "0.2"], "driver_active_frac", 0.2),
    (["--driver-idle", "penalised"], "driver_idle", "penalised"),
    (["--n-rbf", "24"], "n_rbf", 24),
])
def test_the_option_names_of_before_still_work(args, field, value):
    got = probed(*args)
    assert got[field] == value
    assert {k: v for k, v in got.items() if k != field} == {
        k: v for k, v in SegmentConfig().to_dict().items() if k != field}


def test_no_option_is_the_dataclass_defaults():
    assert probed() == SegmentConfig().to_dict()
    assert SegmentConfig().to_dict()["merge_min_log_bf"] == float("-inf")


def test_toml_table_or_top_level_then_key_value_then_options(tmp_path):
    table = tmp_path / "all.toml"
    table.write_text('[segment]\nn_rbf = 24\nmotor = "active"\nabstractions = "lib.toml"\n'
                     '[select]\nn_rbf = 100\n')
    cfg = SegmentConfig.load([str(table)])
    assert (cfg.n_rbf, cfg.motor) == (24, "active")
    assert cfg.abstractions == (tmp_path / "lib.toml").resolve()   # relative to the file
    top = tmp_path / "segment.toml"
    top.write_text('max_particles = 12\ndriver_penalty = 50\n[select]\nn_rbf = 100\n')
    assert (SegmentConfig.load([str(top)]).max_particles, SegmentConfig.load(
        [str(top)]).driver_penalty) == (12, 50.0)
    got = probed("-c", str(table), "-c", "n_rbf=30", "--config", str(top), "--particles", "5")
    assert (got["n_rbf"], got["motor"], got["max_particles"], got["driver_penalty"]) == (
        30, "active", 5, 50.0)


@pytest.mark.parametrize("args, needle", [
    (["-c", "bogus=1"], "bogus='1': expected one of the known keys"),
    (["-c", "n_rbf=2.5"], "n_rbf='2.5': expected a whole number"),
    (["-c", "motor=maybe"], "motor='maybe': expected one of none, active, policy"),
    (["-c", "driver_penalty=5", "--same-program-penalty", "5"], "driver_penalty"),
    (["--merge-join-z", "-1"], "merge_join_z"),
    (["--merge-occasional-share", "1.5"], "merge_occasional_share"),
    (["--merge-recurrent-sd", "-1"], "merge_recurrent_sd"),
])
def test_bad_settings_are_one_line_exit_2(tmp_path, args, needle):
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), *args])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert not (tmp_path / "run").exists()     # nothing written


def test_the_settings_fingerprint_is_the_one_of_before():
    # the dict the hand-written to_dict gave (asdict, paths as strings): per-table files
    # written before the change stay valid
    cfg = SegmentConfig(features_dir=Path("/f"), driver_penalty=2.0)
    assert cfg.to_dict() == {k: (str(v) if isinstance(v, Path) else v)
                             for k, v in dataclasses.asdict(cfg).items()}
    assert json.loads(settings_fingerprint(SegmentConfig()))["n_rbf"] == 40


def test_the_command_runs_from_a_config_file(tmp_path):
    lib = write_library(tmp_path)
    write_table(planted_table([60, 50], "AB"), tmp_path / "run" / "features" / "d.parquet")
    conf = tmp_path / "c.toml"
    conf.write_text(f'[segment]\nabstractions = "{lib.name}"\nmin_segment_steps = 5\n')
    res = CliRunner().invoke(main, ["segment", str(tmp_path / "run"), "--config", str(conf),
                                    "-c", "driver_penalty=40"])
    assert res.exit_code == 0, res.output
    got = json.loads((tmp_path / "run" / "manifest.json").read_text())["stages"]["segment"][
        "config"]
    assert (got["abstractions"], got["min_segment_steps"], got["driver_penalty"]) == (
        str(lib.resolve()), 5, 40.0)
