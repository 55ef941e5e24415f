"""benchmarks/grasp_dagger.py: its refit is ridge least squares in the policy's basis (checked
against numpy.linalg.lstsq on the augmented system), and importing it registers nothing."""

import numpy as np

from sas_pipe.model.basis import Basis
from sas_pipe.programs.registry import SENSORS
from tests._benchmarks import load_benchmark


def _load():
    return load_benchmark("grasp_dagger")


def test_refit_is_ridge_least_squares_in_the_policy_basis():
    dagger = _load()
    rng = np.random.default_rng(0)
    basis = Basis.quadratic(["x", "y"], {"x": (-1.0, 1.0), "y": (0.0, 2.0)})
    X = np.column_stack([rng.uniform(-1, 1, 40), rng.uniform(0, 2, 40)])
    A = rng.standard_normal((40, 3))
    lam = 0.3
    W = dagger.ridge_fit(basis, X, A, lam)
    Psi = basis.dense(X)
    aug = np.vstack([Psi, np.sqrt(lam) * np.eye(Psi.shape[1])])
    want = np.linalg.lstsq(aug, np.vstack([A, np.zeros((Psi.shape[1], 3))]), rcond=None)[0]
    np.testing.assert_allclose(W, want, rtol=1e-9, atol=1e-12)


def test_import_leaves_the_registered_programs_alone():
    before = SENSORS.names()
    _load()
    assert SENSORS.names() == before


def test_the_demonstrators_command_maps_onto_each_programs_levels():
    dagger = _load()
    cmd = [0.1, 0.2, 0.3, 0.4, 0.05]     # q0, q1, q2, wrist velocities; gripper set-point
    assert dagger.program_levels("arm", cmd) == cmd
    assert dagger.program_levels("grasped_arm", cmd) == [0.1, 0.2, 0.3]
    assert dagger.program_levels("navigation", cmd) == [0.0, 0.0]


def test_the_state_expert_grasps_by_itself(recorded_logs):
    # the expert DAgger is labelled by with --expert state must do the grasp on its own
    demo, ok, steps = _load().expert_alone(str(recorded_logs / "demo-000000.mcap"))
    assert demo == "demo-000000" and ok and steps > 10


def test_dagger_benchmark_refuses_a_directory_without_logs_in_one_line(tmp_path):
    import subprocess
    import sys

    from tests._benchmarks import BENCHMARKS

    (tmp_path / "logs").mkdir()
    bad = subprocess.run([sys.executable, str(BENCHMARKS / "grasp_dagger.py"), str(tmp_path),
                          "--expert-alone"], check=False, capture_output=True, text=True)
    assert bad.returncode != 0
    assert bad.stderr.strip().splitlines() == [f"error: no .mcap logs in {tmp_path / 'logs'}"]


def test_beta_one_sends_the_experts_actions_and_grasps_as_it_does(selected_run):
    """With beta = 1 every step of a labelled rollout sends the state expert's action through
    the rollout's own actuator, so it must grasp in the steps the expert takes alone; with
    beta = 0 it sends none, and the rollout is the policy's own."""
    import polars as pl

    from sas_pipe.artifacts.selection import load_fits, load_selection
    from sas_pipe.closedloop.rollout import rollout
    from sas_pipe.evaluate.tasks import load_start_log

    dagger = _load()
    sel = load_selection(selected_run)
    name = sel.filter((pl.col("segment") == "grasp") & pl.col("selected"))["abstraction"][0]
    fit = load_fits(selected_run)[("grasp", name)]
    log_path = str(selected_run / "logs" / "demo-000000.mcap")
    _, ok_alone, steps_alone = dagger.expert_alone(log_path)
    demo, ok, _, X, A, phases, extra = dagger.expert_rollout(
        (log_path, fit, True, None, "state", 1.0, 0, "expert"))
    assert demo == "demo-000000" and ok and ok_alone and extra[3] == 1.0
    assert len(X) == len(A) == len(phases) == steps_alone - 1   # the goal step sends nothing
    assert phases[0] == "reach" and "close" in phases
    # the control (--steer-to zero): every step sets the levels to zero, so nothing moves
    held = dagger.expert_rollout((log_path, fit, True, None, "state", 1.0, 0, "zero"))
    assert not held[1] and held[6][3] == 1.0
    levels = [j for j, c in enumerate(fit.pi_basis.columns) if c.startswith("m.")]
    assert levels and np.all(held[3][1:, levels] == 0.0)
    off = dagger.expert_rollout((log_path, fit, True, None, "state", 0.0, 0, "expert"))
    plain = rollout(*load_start_log(log_path), "grasp", fit, horizon_factor=1.5)
    assert off[6][3] == 0.0 and off[1] == plain.success
    np.testing.assert_array_equal(off[3], np.array(
        [[f[c] for c in fit.pi_basis.columns] for f in plain.features], dtype=float))
