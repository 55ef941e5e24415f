"""One config style (sas_pipe/settings.py, cliutil.config_options): every stage's settings a
frozen dataclass with help in its fields, every field an option whose default is the
dataclass's alone, --config FILE.toml|KEY=VALUE the same in every stage, one-line errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from sas_pipe.cli import main
from sas_pipe.cliutil import config_options
from sas_pipe.errors import ConfigError
from sas_pipe.evaluate.config import EvaluateConfig
from sas_pipe.featurize.config import FeaturizeConfig
from sas_pipe.model.config import SelectConfig
from sas_pipe.record.config import RecordConfig
from sas_pipe.refine.config import RefineConfig
from sas_pipe.report.config import ReportConfig
from sas_pipe.run.config import RunConfig
from sas_pipe.settings import StageSettings, default_of

STAGES = {"record": RecordConfig, "featurize": FeaturizeConfig, "select": SelectConfig,
          "report": ReportConfig, "evaluate": EvaluateConfig, "refine": RefineConfig,
          "run": RunConfig}


@pytest.mark.parametrize("name", sorted(STAGES))
def test_every_field_has_help_and_an_option_defaulting_to_unset(name):
    cls = STAGES[name]
    assert issubclass(cls, StageSettings) and cls.__dataclass_params__.frozen
    assert cls.SECTION == name
    params = {p.name: p for p in main.get_command(None, name).params}
    assert "config" in params
    for f in dataclasses.fields(cls):
        assert f.metadata.get("help"), (name, f.name)
        if not f.metadata.get("cli", True):       # the command sets it from its own option
            continue
        opt = params[f.name]                      # every setting reachable from the CLI
        assert opt.default in (None, ()), (name, f.name, opt.default)   # not written twice
        shown = default_of(f)
        if shown not in (None, (), {}):
            text = ",".join(map(str, shown)) if isinstance(shown, tuple) else (
                str(shown).lower() if isinstance(shown, bool) else str(shown))
            assert f"[default: {text}]" in opt.help, (name, f.name, opt.help)


def _probe(cls):
    """A click command with cls's generated options that returns the config it built."""
    @click.command()
    @config_options(cls)
    def probe(cfg):
        click.echo(repr(cfg.to_dict()))
    return probe


def test_toml_then_key_value_then_options_in_that_order(tmp_path):
    toml = tmp_path / "select.toml"
    toml.write_text('[select]\nrho = 0.9\nn_rbf = 40\nbasis = "linear"\n'
                    'abstractions = "lib.toml"\n[featurize]\nall_programs = true\n')
    cfg = SelectConfig.load([str(toml), "n_rbf=60"], basis="rbf")
    assert (cfg.rho, cfg.n_rbf, cfg.basis) == (0.9, 60, "rbf")
    assert cfg.abstractions == (tmp_path / "lib.toml").resolve()   # relative to the file
    res = CliRunner().invoke(_probe(SelectConfig), ["-c", str(toml), "--config", "rho=0.8",
                                                    "--n-rbf", "30", "--no-trends",
                                                    "--policy-ridges", "1e-4,1e-2"])
    assert res.exit_code == 0, res.output
    got = eval(res.output)
    assert (got["rho"], got["n_rbf"], got["trends"], got["policy_ridges"]) == (
        0.8, 30, False, [1e-4, 1e-2])


def test_a_file_without_the_stage_table_is_read_from_its_top_level(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('episodes = 12\nexplore = 0.5\nspaces = ["chosen"]\n'
                    '[select]\nrho = 0.5\n')         # another stage's table: not refine's
    cfg = RefineConfig.load([str(toml)])
    assert (cfg.episodes, cfg.explore, cfg.spaces) == (12, 0.5, ("chosen",))


def test_table_fields_take_dotted_keys_and_the_repeatable_option(tmp_path):
    right = "/spangle/camera/right/image/compressed"
    assert FeaturizeConfig.load([f"topics.camera={right}"]).topics["camera"] == right
    res = CliRunner().invoke(_probe(FeaturizeConfig), ["--topic", f"camera={right}"])
    assert eval(res.output)["topics"]["camera"] == right


@pytest.mark.parametrize("args, needle", [
    (["-c", "bogus=1"], "bad config value bogus='1': expected one of the known keys"),
    (["-c", "rho=abc"], "bad config value rho='abc': expected a number"),
    (["-c", "n_rbf=2.5"], "bad config value n_rbf='2.5': expected a whole number"),
    (["-c", "trends=maybe"], "bad config value trends='maybe': expected true or false"),
    (["-c", "rho=2"], "bad config value rho=2.0: expected a number in (0, 1]"),
    (["-c", "no-such-file.toml"], "no-such-file.toml: config file not found"),
])
def test_bad_settings_are_one_line_exit_2(tmp_path, args, needle):
    res = CliRunner().invoke(main, ["select", str(tmp_path / "run"), *args])
    assert res.exit_code == 2, res.output
    assert res.stderr.strip().splitlines() == [f"error: {needle}"] or (
        len(res.stderr.strip().splitlines()) == 1 and needle in res.stderr), res.stderr
    assert not (tmp_path / "run").exists()     # nothing written


def test_bad_toml_values_name_the_file_and_key(tmp_path):
    toml = tmp_path / "r.toml"
    toml.write_text('[record]\ncameras = "sometimes"\n')
    with pytest.raises(ConfigError, match=r"r\.toml: cameras='sometimes': expected true or false"):
        RecordConfig.load([str(toml)])
    toml.write_text('[record]\nunknown_key = 1\n')
    with pytest.raises(ConfigError, match="unknown_key"):
        RecordConfig.load([str(toml)])
    toml.write_text('[record\n')
    res = CliRunner().invoke(main, ["record", str(tmp_path / "run"), "-c", str(toml)])
    assert res.exit_code != 0 and len(res.stderr.strip().splitlines()) == 1
    assert "r.toml: cannot read the config" in res.stderr


def test_old_spellings_still_work():
    assert RecordConfig.load(["cameras=false"]).cameras is False      # record's --config K=V
    res = CliRunner().invoke(_probe(EvaluateConfig), ["--heldout", "3", "--horizon", "2",
                                                      "--no-replay", "--spaces", "all"])
    got = eval(res.output)
    assert (got["heldout_demos"], got["horizon_factor"], got["replay"], got["spaces"]) == (
        3, 2.0, False, ["all"])
    res = CliRunner().invoke(_probe(RefineConfig), ["--samples", "2", "--from", "zero"])
    assert (eval(res.output)["batch_samples"], eval(res.output)["initial"]) == (2, ["zero"])


def test_to_dict_is_json_ready_and_round_trips():
    cfg = SelectConfig(abstractions=Path("lib.toml"), policy_ridges=(1e-3,))
    d = cfg.to_dict()
    assert d["abstractions"] == "lib.toml" and d["policy_ridges"] == [1e-3]
    assert SelectConfig.load(**SelectConfig.from_mapping(d)) == cfg
