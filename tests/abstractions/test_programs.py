"""One suite over every registered program, and the registry's own rules."""

import math

import pytest

from sas_pipe import constants as C
from sas_pipe.programs.program import ROLE_TYPES, Program
from sas_pipe.programs.registry import MOTORS, SENSORS, Registry, all_programs
from sas_pipe.robot.spangle import constants as SC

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
    + [f"{k}.arm.{v}" for k in "ma" for v in ("q0", "q1", "q2", "wrist", "gripper")]
    + [f"{k}.grasped_arm.q{i}" for k in "ma" for i in range(3)]
    + [f"{k}.navigation.{v}" for k in "ma" for v in ("speed", "turn")]
)


def no_reading(program: Program) -> dict:
    """Before any message: sensors have no reading; a motor program's levels are at rest (0)
    and it has no change this step (no command yet)."""
    return {c: (0.0 if c.startswith(C.MOTOR_PREFIX) else None) for c in program.columns()}


def test_every_design_column_is_produced_exactly_once():
    produced = [c for p in PROGRAMS for c in p.columns()]
    assert sorted(produced) == sorted(EXPECTED_COLUMNS)


def test_registries_hold_the_design_programs():
    assert sorted(SENSORS.names()) == ["arm", "blob", "blob_distance", "grasped_arm",
                                       "sonar_hole", "sonar_object"]
    assert sorted(MOTORS.names()) == ["arm", "grasped_arm", "navigation"]
    # the bindings follow the packaged library's parameters (Spangle's colours and pairs)
    assert [p.binding for p in SENSORS.instances() if p.name == "blob"] == [
        "door", "handle", "wrist"]
    assert [p.binding for p in SENSORS.instances() if p.name == "blob_distance"] == [
        "door_handle", "handle_wrist"]


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_declares_columns_and_ranges_without_data(program: Program):
    cols = program.columns()
    prefixes = (C.SENSOR_PREFIX,) if program.kind == "sensor" else (C.MOTOR_PREFIX,
                                                                     C.ACTION_PREFIX)
    assert cols and all(c.startswith(tuple(p + program.name + "." for p in prefixes))
                        for c in cols)
    if program.kind == "motor":   # one change per level, in the same order
        levels = [c[2:] for c in cols if c.startswith(C.MOTOR_PREFIX)]
        assert [c[2:] for c in cols if c.startswith(C.ACTION_PREFIX)] == levels
    for c, (lo, hi) in cols.items():
        assert isinstance(lo, float) and isinstance(hi, float) and lo < hi, c
        assert math.isfinite(lo) and math.isfinite(hi), c
    assert set(program.roles) <= set(ROLE_TYPES)


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_has_no_reading_before_any_message_and_after_reset(program: Program):
    assert program.features() == no_reading(program)
    program.reset()
    assert list(program.features()) == list(program.columns())


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.label)
def test_program_ignores_roles_it_does_not_read(program: Program):
    for role in set(ROLE_TYPES) - set(program.roles):
        program.update(role, object())  # would raise if the program looked at it
    assert program.features() == no_reading(program)


def test_declared_ranges_come_from_the_shared_limits():
    ranges = {c: r for p in PROGRAMS for c, r in p.columns().items()}
    assert ranges["s.arm.q2"] == SC.ARM_JOINT_LIMITS_RAD["elbow_pitch"]
    assert ranges["s.arm.q3"] == SC.ARM_JOINT_LIMITS_RAD["wrist_roll"]
    assert ranges["m.arm.gripper"] == SC.GRIPPER_OPENING_LIMITS_M
    assert ranges["a.arm.gripper"] == (-0.08, 0.08)   # a whole opening in one step
    assert ranges["m.arm.q0"] == (-1.0, 1.0) and ranges["a.arm.q0"] == (-2.0, 2.0)
    assert ranges["m.navigation.speed"] == (-SC.BASE_SPEED_LIMIT_M_S, SC.BASE_SPEED_LIMIT_M_S)
    assert ranges["a.navigation.speed"] == (-2 * SC.BASE_SPEED_LIMIT_M_S,
                                            2 * SC.BASE_SPEED_LIMIT_M_S)
    assert ranges["s.sonar_hole.dist_center"] == (0.0, SC.SONAR_MAX_RANGE_M)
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


def test_a_program_gives_its_values_by_name_or_in_column_order():
    """A program implements features() or feature_values(); the base class derives the other
    (featurize's rows come from feature_values, the online API reads features); neither is an
    error naming the class."""

    class ByName(Program):
        name, kind, roles = "by_name", "sensor", ()

        def _ranges(self):
            return {"a": (0.0, 1.0), "b": (0.0, 1.0)}

        def features(self):
            return {"s.by_name.b": 0.25, "s.by_name.a": 0.5}   # any key order

    class InOrder(ByName):
        name = "in_order"
        features = Program.features

        def feature_values(self):
            return [0.5, None]

    class Neither(ByName):
        name = "neither"
        features = Program.features

    assert ByName().feature_values() == [0.5, 0.25]
    assert InOrder().features() == {"s.in_order.a": 0.5, "s.in_order.b": None}
    with pytest.raises(NotImplementedError, match="Neither implements neither"):
        Neither().feature_values()
