"""refine on a real run: the full space's fit, one small simulator run through the CLI (with
resume), and the one-line errors."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from sas_pipe.artifacts.selection import load_fits, load_summary
from sas_pipe.cli import main
from sas_pipe.engine import EngineConfig
from sas_pipe.refine import outputs as O
from sas_pipe.refine.full import fit_full, library_sensor_columns
from sas_pipe.refine.stage import select_config, training_tables


def _one_line_error(result, needle: str) -> None:
    assert result.exit_code != 0
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert needle in lines[0], lines[0]


def test_full_space_is_fitted_by_selects_rule(selected_run):
    summary = load_summary(selected_run)
    scfg = select_config(summary)
    paths = training_tables(selected_run, scfg, summary)
    fits = load_fits(selected_run)
    arm = fits[("turn", "Arm")]
    sensors = [c for c in arm.basis.columns if c.startswith("s.")]
    # the same machinery given one library space's sensors gives select's own fit of it
    got = fit_full(paths, scfg, {"turn": "arm"}, EngineConfig(progress=False), sensors)["turn"]
    assert got.basis == arm.basis
    np.testing.assert_allclose(got.w_policy, arm.w_policy, rtol=1e-9, atol=1e-12)
    # the full space: every sensor column of the library, then the motor features, 200 // n
    # RBFs each
    full = fit_full(paths, scfg, {"turn": "arm"}, EngineConfig(progress=False))["turn"]
    lib = library_sensor_columns(paths[0], None)
    assert list(full.basis.columns) == lib + [c for c in arm.basis.columns if c.startswith("m.")]
    assert len(lib) > 30 and set(sensors) < set(lib)
    assert full.basis.n_per_var == (max(2, 200 // len(full.basis.columns)),) * len(
        full.basis.columns)
    assert full.motor_columns == arm.motor_columns
    # the policy in the kind of basis select fitted the library spaces' in (--policy-basis)
    assert (full.policy_basis is None) == (arm.policy_basis is None)
    assert full.pi_basis.kind == arm.pi_basis.kind
    assert full.pi_basis.columns == full.basis.columns
    assert full.w_policy.shape == (full.pi_basis.n_basis, len(arm.motor_columns))


def test_refine_cli_writes_curves_weights_figures_and_resumes(run_copy):
    args = ["refine", str(run_copy), "--segments", "turn", "--spaces", "chosen",
            "--from", "fitted,zero", "--heldout", "0", "--samples", "1", "--episodes", "1"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    out = run_copy / O.REFINE_DIR
    curves = pl.read_parquet(out / O.CURVES_FILE)
    assert dict(curves.schema) == O.CURVES_SCHEMA
    # one batch: the evaluation before it and after it, for each start
    assert curves.sort("start", "episode").select("start", "episode").rows() == [
        ("fitted", 0), ("fitted", 1), ("zero", 0), ("zero", 1)]
    assert (curves["n_eval"] == 1).all()
    chosen = load_summary(run_copy)["chosen"]["turn"]
    assert set(curves["abstraction"]) == {chosen}
    zero0 = curves.filter((pl.col("start") == "zero") & (pl.col("episode") == 0))
    assert zero0["success_rate"][0] == 0.0        # zero weights do not turn the handle
    weights = O.load_weights(run_copy)
    fit = load_fits(run_copy)[("turn", chosen)]
    assert set(weights) == {("turn", "chosen", "fitted"), ("turn", "chosen", "zero")}
    assert weights[("turn", "chosen", "fitted")].basis == fit.basis
    summary = pl.read_parquet(out / O.SUMMARY_FILE)
    assert summary.height == 2
    assert (out / O.FIGURES_DIR / "turn.png").stat().st_size > 1000
    assert "| turn |" in (out / O.SUMMARY_MD).read_text()
    # a second run finds every round stored: nothing runs again, same numbers
    stamps = {p: p.stat().st_mtime_ns for p in (out / "parts").rglob("*.npz")}
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 0, again.output
    assert {p: p.stat().st_mtime_ns for p in (out / "parts").rglob("*.npz")} == stamps
    assert pl.read_parquet(out / O.CURVES_FILE).equals(curves)


@pytest.mark.parametrize("extra, needle", [
    (["--segments", "dance"], "unknown segment 'dance'"),
    (["--spaces", "chosen,best"], "spaces"),
    (["--from", "random"], "initial"),
    (["--episodes", "-1"], "episodes"),
    (["--samples", "0"], "batch_samples"),
    (["--explore", "0"], "explore"),
    (["--segments", ","], "names nothing"),
])
def test_bad_options_are_one_line_and_write_nothing(selected_run, extra, needle):
    result = CliRunner().invoke(main, ["refine", str(selected_run), *extra])
    _one_line_error(result, needle)
    assert not (selected_run / O.REFINE_DIR).exists()


def test_a_run_without_a_selection_is_one_line(tmp_path):
    result = CliRunner().invoke(main, ["refine", str(tmp_path)])
    _one_line_error(result, "sas-pipe select")
    result = CliRunner().invoke(main, ["refine", str(tmp_path / "missing")])
    _one_line_error(result, "is not a directory")


HOLD = """
import sys, time
from sas_pipe.runlock import run_lock
with run_lock(sys.argv[1], "select"):
    print("held", flush=True)
    time.sleep(60)
"""


def test_refine_refuses_a_run_in_use(run_copy):
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run_copy)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        result = CliRunner().invoke(main, ["refine", str(run_copy), "--segments", "turn"])
    finally:
        proc.kill()
        proc.wait()
    assert result.exit_code == 3
    _one_line_error(result, f"in use by select (pid {proc.pid}")
    assert not (run_copy / O.REFINE_DIR).exists()


def test_a_stored_rounds_key_covers_the_simulator_it_runs(monkeypatch):
    """refine's key hashed only refine's and four evaluate modules, so a change in the simulator
    kept stale rounds; it now covers their whole import closure (the one code digest)."""
    from pathlib import Path

    from sas_pipe.refine import stage

    root = Path(stage.__file__).resolve().parent.parent
    names = {str(p.relative_to(root)) for p in stage.code_sources()}
    for module in ("robot/spangle/world.py", "robot/spangle/episode.py", "robot/spangle/goals.py",
                   "closedloop/rollout.py", "programs/step.py", "refine/learner.py"):
        assert module in names, module
    before = stage.code_digest()
    world = root / "robot" / "spangle" / "world.py"
    real_read = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes",
                        lambda p: real_read(p) + (b"#" if p.resolve() == world else b""))
    stage.code_digest.cache_clear()
    try:
        assert stage.code_digest() != before
    finally:
        monkeypatch.undo()
        stage.code_digest.cache_clear()
    assert stage.code_digest() == before
