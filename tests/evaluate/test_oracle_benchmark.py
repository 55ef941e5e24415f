"""benchmarks/oracle_state.py's truths line up with what was recorded: the shadow demonstrator
(its controller state restored from the log, run on the replayed state) sends the logged grasp
commands up to the recorder's command noise, and importing the benchmark registers nothing."""

import numpy as np

from sas_pipe.constants import ARM_JOINTS, ARM_VELOCITY_LIMIT_RAD_S, TOPIC_ARM_COMMAND, WRIST_JOINT
from sas_pipe.evaluate.tasks import load_start_log
from sas_pipe.programs.registry import SENSORS
from sas_pipe.record.config import RecordConfig
from tests._benchmarks import load_benchmark


def _load():
    return load_benchmark("oracle_state")


def test_import_leaves_the_registered_programs_alone():
    before = SENSORS.names()
    _load()
    assert SENSORS.names() == before
    assert "oracle" not in SENSORS


def test_shadow_demonstrator_sends_the_logged_grasp_commands_up_to_the_noise(recorded_logs):
    oracle = _load()
    log, track = load_start_log(str(recorded_logs / "demo-000000.mcap"))
    truth = oracle.demonstrated_truth(log, track, "grasp_command")
    span = log.spans["grasp"]
    steps = range(span.first_step, span.last_step + 1)
    assert sorted(truth) == list(steps)
    shadow = np.array([truth[s][:4] for s in steps])
    logged = np.array([np.asarray(track.commands[TOPIC_ARM_COMMAND][s].velocity[:4])
                       for s in steps])
    limits = np.array([ARM_VELOCITY_LIMIT_RAD_S[j] for j in (*ARM_JOINTS, WRIST_JOINT)])
    sigma = RecordConfig().command_noise_frac * limits
    # the logged command is the controller's plus one noise draw per step: the difference is
    # that draw (about one sigma RMS), not the controller's own commands (up to the limits)
    rms = np.sqrt(np.mean(((shadow - logged) / sigma) ** 2, axis=0))
    assert np.all(rms < 1.5), rms
    assert np.abs(logged).max() > 10 * sigma.max()
    # the gripper set-point is never perturbed: it is the logged one exactly
    gripper = np.array([truth[s][4] for s in steps])
    logged_gripper = np.array([track.commands[TOPIC_ARM_COMMAND][s].position[-1] for s in steps])
    assert np.array_equal(gripper, logged_gripper)


def test_each_rollout_has_its_own_shadow_demonstrator(selected_run):
    """The shadow's per-step values belong to one rollout: a space rolled out after another
    from the same start sees what it sees when rolled out alone (the first version of the
    benchmark reused the first rollout's values)."""
    from sas_pipe.artifacts.selection import load_fits

    oracle = _load()
    kind = "grasp_command"
    _, ranges, _, truth_of = oracle.TRUTHS[kind]
    oracle._Truth.ranges, oracle._Truth.fn = ranges, truth_of
    fits = load_fits(selected_run)
    log, track = load_start_log(str(next((selected_run / "evaluate" / "logs").glob("*.mcap"))))
    arm, wrist = fits[("grasp", "Arm")], fits[("grasp", "WristBlob@arm")]
    alone = oracle.truth_rollout(log, track, wrist, kind, truth_of)[1]
    oracle.truth_rollout(log, track, arm, kind, truth_of)
    after = oracle.truth_rollout(log, track, wrist, kind, truth_of)[1]
    assert len(alone) > 2
    assert np.array_equal(np.array(alone), np.array(after))
