"""Joint and command programs pass the logged values through under their declared names."""

import pytest

from sas_pipe.programs.program import ProgramInputError, as_message
from sas_pipe.programs.registry import MOTORS, SENSORS
from sas_pipe.robot.spangle import constants as SC


def joint_state(values: dict, field="position"):
    names = list(values)
    other = [0.0] * len(names)
    return as_message({"name": names,
                       "position": list(values.values()) if field == "position" else other,
                       "velocity": list(values.values()) if field == "velocity" else other,
                       "effort": []})


ALL_JOINTS = SC.WHEEL_JOINTS + SC.FINGER_JOINTS + SC.ARM_JOINTS + (SC.WRIST_JOINT,)


def test_arm_sensors_read_positions_by_name_whatever_the_order():
    values = {n: 0.1 * (k + 1) for k, n in enumerate(ALL_JOINTS)}
    arm, grasped = SENSORS["arm"](), SENSORS["grasped_arm"]()
    for p in (arm, grasped):
        p.update("joint_states", joint_state(values))
    assert arm.features() == {"s.arm.q0": values["shoulder_yaw"],
                              "s.arm.q1": values["shoulder_pitch"],
                              "s.arm.q2": values["elbow_pitch"],
                              "s.arm.q3": values["wrist_roll"]}
    assert grasped.features() == {"s.grasped_arm.q0": values["shoulder_yaw"],
                                  "s.grasped_arm.q1": values["shoulder_pitch"],
                                  "s.grasped_arm.q2": values["elbow_pitch"]}


def arm_command(velocity: dict, gripper_setpoint: float):
    names = list(velocity)
    return as_message({"name": names, "velocity": list(velocity.values()),
                       "position": [float("nan")] * (len(names) - 1) + [gripper_setpoint],
                       "effort": []})


def test_arm_motors_level_in_force_and_change_per_step():
    """m = the command of the previous step (0 at first), a = this step's command minus m;
    joints from the velocity field, the gripper's set-point from the position field."""
    steps = [({n: -0.3 + 0.1 * k for k, n in enumerate(SC.ARM_COMMAND_NAMES)}, 0.07),
             ({n: 0.2 - 0.05 * k for k, n in enumerate(SC.ARM_COMMAND_NAMES)}, 0.0)]
    arm, grasped = MOTORS["arm"](), MOTORS["grasped_arm"]()
    names = ("shoulder_yaw", "shoulder_pitch", "elbow_pitch", "wrist_roll")
    prev, prev_grip = {n: 0.0 for n in SC.ARM_COMMAND_NAMES}, 0.0
    for u, grip in steps:
        for p in (arm, grasped):
            p.update("arm_command", arm_command(u, grip))
        want = {f"m.arm.{v}": prev[n] for v, n in zip(("q0", "q1", "q2", "wrist"), names)}
        want["m.arm.gripper"] = prev_grip
        want.update({f"a.arm.{v}": pytest.approx(u[n] - prev[n])
                     for v, n in zip(("q0", "q1", "q2", "wrist"), names)})
        want["a.arm.gripper"] = pytest.approx(grip - prev_grip)
        assert arm.features() == want
        assert grasped.features() == {
            **{f"m.grasped_arm.q{i}": prev[n] for i, n in enumerate(SC.ARM_JOINTS)},
            **{f"a.grasped_arm.q{i}": pytest.approx(u[n] - prev[n])
               for i, n in enumerate(SC.ARM_JOINTS)}}
        for p in (arm, grasped):
            p.end_step()
        prev, prev_grip = u, grip
    # a step without a command: the level holds, the change is unknown (null)
    feats = arm.features()
    assert feats["m.arm.q0"] == steps[-1][0]["shoulder_yaw"] and feats["a.arm.q0"] is None


def test_navigation_reads_speed_and_turn():
    prog = MOTORS["navigation"]()
    twist = {"linear": {"x": 0.25, "y": 9.0, "z": 9.0}, "angular": {"x": 9.0, "y": 9.0, "z": -0.5}}
    prog.update("cmd_vel", as_message(twist))
    assert prog.features() == {"m.navigation.speed": 0.0, "m.navigation.turn": 0.0,
                               "a.navigation.speed": 0.25, "a.navigation.turn": -0.5}
    prog.end_step()
    twist["linear"]["x"] = 0.1
    prog.update("cmd_vel", as_message(twist))
    assert prog.features() == {"m.navigation.speed": 0.25, "m.navigation.turn": -0.5,
                               "a.navigation.speed": pytest.approx(-0.15),
                               "a.navigation.turn": 0.0}
    prog.reset()
    assert prog.features()["m.navigation.speed"] == 0.0


def test_a_missing_joint_is_an_error_naming_it():
    prog = SENSORS["arm"]()
    with pytest.raises(ProgramInputError, match="no joint 'wrist_roll'"):
        prog.update("joint_states", joint_state({n: 0.0 for n in SC.ARM_JOINTS}))
