"""One suite over every registered program, and the registry's own rules."""

import math

import pytest

from sas_pipe import constants as C
from sas_pipe.abstractions.program import ROLE_TYPES, Program
from sas_pipe.abstractions.registry import MOTORS, SENSORS, Registry, all_programs

PROGRAMS = all_programs()

# The column names of DESIGN.md, exactly.
EXPECTED_COLUMNS = (
    [f"s.arm.q{i}" for i in range(4)]
    + [f"s.blob.{b}.{f}" for b in ("door", "handle", "wrist") for f in "hwxy"]
    + [f"s.blob_distance.{p}.{f}" for p in ("door_handle", "handle_wrist")
       for f in ("h", "w", "x", "y", "dh", "dw", "dx", "dy")]
    + [f"s.grasped_arm.q{i}" for i in range(3)]
    + [f"s.{p}.{f}" for p in ("sonar_object", "sonar_hole")
       for f in ("angle_center", "angle_left", "angle_right", "dist_center")]
    + [f"m.arm.{v}" for v in ("q0", "q1", "q2", "wrist", "gripper")]
    + [f"m.grasped_arm.q{i}" for i in range(3)]
    + ["m.navigation.speed", "m.navigation.turn"]
)


def test_every_design_column_is_produced_exactly_once():
    produced = [c for p in PROGRAMS for c in p.columns()]
    assert sorted(produced) == sorted(EXPECTED_COLUMNS)


def test_registries_hold_the_design_programs():
    assert sorted(SENSORS.names()) == ["arm", "blob", "blob_distance", "grasped_arm",
                                       "sonar_hole", "sonar_object"]
    assert sorted(MOTORS.names()) == ["arm", "grasped_arm", "navigation"]
    assert SENSORS["blob"].bindings == ("door", "handle", "wrist")
    assert SENSORS["blob_distance"].bindings == ("door_handle", "handle_wrist")


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_declares_columns_and_ranges_without_data(program: Program):
    cols = program.columns()
    prefix = C.SENSOR_PREFIX if program.kind == "sensor" else C.MOTOR_PREFIX
    assert cols and all(c.startswith(prefix + program.name + ".") for c in cols)
    for c, (lo, hi) in cols.items():
        assert isinstance(lo, float) and isinstance(hi, float) and lo < hi, c
        assert math.isfinite(lo) and math.isfinite(hi), c
    assert set(program.roles) <= set(ROLE_TYPES)


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_has_no_reading_before_any_message_and_after_reset(program: Program):
    assert program.features() == {c: None for c in program.columns()}
    program.reset()
    assert list(program.features()) == list(program.columns())


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_ignores_roles_it_does_not_read(program: Program):
    for role in set(ROLE_TYPES) - set(program.roles):
        program.update(role, object())  # would raise if the program looked at it
    assert all(v is None for v in program.features().values())


def test_declared_ranges_come_from_the_shared_limits():
    ranges = {c: r for p in PROGRAMS for c, r in p.columns().items()}
    assert ranges["s.arm.q2"] == C.ARM_JOINT_LIMITS_RAD["elbow_pitch"]
    assert ranges["s.arm.q3"] == C.ARM_JOINT_LIMITS_RAD["wrist_roll"]
    assert ranges["m.arm.gripper"] == (-C.GRIPPER_VELOCITY_LIMIT_M_S, C.GRIPPER_VELOCITY_LIMIT_M_S)
    assert ranges["m.navigation.speed"] == (-C.BASE_SPEED_LIMIT_M_S, C.BASE_SPEED_LIMIT_M_S)
    assert ranges["s.sonar_hole.dist_center"] == (0.0, C.SONAR_MAX_RANGE_M)
    assert ranges["s.sonar_object.angle_left"] == (-math.pi, math.pi)
    assert ranges["s.blob.door.x"] == (0.0, 1.0)
    assert ranges["s.blob_distance.handle_wrist.dy"] == (-1.0, 1.0)


def test_registry_rejects_a_duplicate_name_and_lists_known_names_on_a_miss():
    reg = Registry("sensor")

    class A(Program):
        name, kind, roles = "a", "sensor", ()

    class A2(Program):
        name, kind, roles = "a", "sensor", ()

    reg.register(A)
    with pytest.raises(ValueError, match="already registered"):
        reg.register(A2)
    with pytest.raises(KeyError, match="known: a"):
        reg["b"]
    with pytest.raises(KeyError, match="known: .*blob_distance"):
        SENSORS["blobs"]


def test_bound_program_needs_a_known_binding():
    with pytest.raises(ValueError, match="door, handle, wrist"):
        SENSORS["blob"]("knob")
    with pytest.raises(ValueError, match="takes no binding"):
        MOTORS["navigation"]("door")
