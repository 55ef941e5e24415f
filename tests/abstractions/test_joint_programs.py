"""Joint and command programs pass the logged values through under their declared names."""

import pytest

from sas_pipe import constants as C
from sas_pipe.abstractions.program import ProgramInputError, as_message
from sas_pipe.abstractions.registry import MOTORS, SENSORS


def joint_state(values: dict, field="position"):
    names = list(values)
    other = [0.0] * len(names)
    return as_message({"name": names,
                       "position": list(values.values()) if field == "position" else other,
                       "velocity": list(values.values()) if field == "velocity" else other,
                       "effort": []})


ALL_JOINTS = C.WHEEL_JOINTS + C.FINGER_JOINTS + C.ARM_JOINTS + (C.WRIST_JOINT,)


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


def test_arm_motors_read_the_command_velocities():
    u = {n: -0.3 + 0.1 * k for k, n in enumerate(C.ARM_COMMAND_NAMES)}
    arm, grasped = MOTORS["arm"](), MOTORS["grasped_arm"]()
    for p in (arm, grasped):
        p.update("arm_command", joint_state(u, field="velocity"))
    assert arm.features() == {"m.arm.q0": u["shoulder_yaw"], "m.arm.q1": u["shoulder_pitch"],
                              "m.arm.q2": u["elbow_pitch"], "m.arm.wrist": u["wrist_roll"],
                              "m.arm.gripper": u["gripper"]}
    assert grasped.features() == {"m.grasped_arm.q0": u["shoulder_yaw"],
                                  "m.grasped_arm.q1": u["shoulder_pitch"],
                                  "m.grasped_arm.q2": u["elbow_pitch"]}


def test_navigation_reads_speed_and_turn():
    prog = MOTORS["navigation"]()
    prog.update("cmd_vel", as_message({"linear": {"x": 0.25, "y": 9.0, "z": 9.0},
                                       "angular": {"x": 9.0, "y": 9.0, "z": -0.5}}))
    assert prog.features() == {"m.navigation.speed": 0.25, "m.navigation.turn": -0.5}


def test_a_missing_joint_is_an_error_naming_it():
    prog = SENSORS["arm"]()
    with pytest.raises(ProgramInputError, match="no joint 'wrist_roll'"):
        prog.update("joint_states", joint_state({n: 0.0 for n in C.ARM_JOINTS}))
