import pytest

from sas_pipe.errors import InputFileError
from sas_pipe.programs.library import load_library

COLUMNS = [
    "demo_id", "step", "t", "segment", "segment_index",
    "s.blob.door.h", "s.blob.door.w", "s.blob.door.x", "s.blob.door.y",
    "s.blob.handle.h", "s.blob.handle.w", "s.blob.handle.x", "s.blob.handle.y",
    "s.arm.q0", "s.arm.q1", "s.arm.q2", "s.arm.q3",
    "m.navigation.speed", "m.navigation.turn",
    "m.arm.q0", "m.arm.q1", "m.arm.q2", "m.arm.wrist", "m.arm.gripper",
    "a.navigation.speed", "a.navigation.turn",
    "a.arm.q0", "a.arm.q1", "a.arm.q2", "a.arm.wrist", "a.arm.gripper",
]


def write(tmp_path, text):
    path = tmp_path / "lib.toml"
    path.write_text(text)
    return path


def test_default_library_has_the_papers_twenty_unique_abstractions():
    lib = load_library()
    assert len(lib.abstractions) == 20
    assert len(set(lib.names)) == 20
    motors = [a.motor for a in lib.abstractions]
    assert (motors.count("navigation"), motors.count("arm"), motors.count("grasped_arm")) == (9, 8, 3)
    assert lib["HandleBlob@arm"].motor == "arm" and lib["HandleBlob"].motor == "navigation"


def test_resolve_expands_globs_in_table_order(tmp_path):
    lib = load_library(write(tmp_path, """
[[abstraction]]
name = "ArmDoor"
sensors = ["s.arm.*", "s.blob.door.x", "s.blob.door.*"]
motor = "arm"
"""))
    (res,) = lib.resolve(COLUMNS)
    assert res.sensor_columns == ("s.arm.q0", "s.arm.q1", "s.arm.q2", "s.arm.q3",
                                  "s.blob.door.x", "s.blob.door.h", "s.blob.door.w",
                                  "s.blob.door.y")
    assert res.level_columns == ("m.arm.q0", "m.arm.q1", "m.arm.q2", "m.arm.wrist",
                                 "m.arm.gripper")
    assert res.action_columns == ("a.arm.q0", "a.arm.q1", "a.arm.q2", "a.arm.wrist",
                                  "a.arm.gripper")


def test_action_columns_must_pair_with_the_levels_one_for_one(tmp_path):
    path = write(tmp_path, '[[abstraction]]\nname = "X"\nsensors = ["s.arm.*"]\n'
                           'motor = "arm"\n')
    cols = [c for c in COLUMNS if c != "a.arm.wrist"]
    with pytest.raises(InputFileError, match="one for one"):
        load_library(path).resolve(cols)
    # a table without any a columns resolves (only the absolute variant can use it)
    (res,) = load_library(path).resolve([c for c in COLUMNS if not c.startswith("a.")])
    assert res.action_columns == ()


def test_a_pattern_that_matches_nothing_names_abstraction_pattern_and_file(tmp_path):
    path = write(tmp_path, '[[abstraction]]\nname = "X"\nsensors = ["s.blob.dor.*"]\n'
                           'motor = "navigation"\n')
    with pytest.raises(InputFileError) as err:
        load_library(path).resolve(COLUMNS)
    msg = str(err.value)
    assert str(path) in msg and "'X'" in msg and "s.blob.dor.*" in msg


def test_a_motor_program_without_columns_is_an_error(tmp_path):
    path = write(tmp_path, '[[abstraction]]\nname = "X"\nsensors = ["s.arm.*"]\n'
                           'motor = "grasped_arm"\n')
    with pytest.raises(InputFileError, match="m.grasped_arm"):
        load_library(path).resolve(COLUMNS)


@pytest.mark.parametrize("text, problem", [
    ("not toml [", "not valid TOML"),
    ("x = 1", "no \\[\\[abstraction\\]\\]"),
    ('[[abstraction]]\nname = "A"\nsensors = ["s.arm.*"]\nmotor = "arm"\n' * 2, "used twice"),
    ('[[abstraction]]\nname = "A"\nsensors = []\nmotor = "arm"\n', "'sensors'"),
    ('[[abstraction]]\nname = "A"\nsensors = ["arm.q0"]\nmotor = "arm"\n', "'sensors'"),
    ('[[abstraction]]\nname = "A"\nsensors = ["s.arm.*"]\n', "'motor'"),
    ('[[abstraction]]\nname = "A"\nsensors = ["s.arm.*"]\nmotor = "arm"\nfoo = 1\n',
     "unknown key"),
])
def test_malformed_libraries_are_rejected_with_the_file_named(tmp_path, text, problem):
    path = write(tmp_path, text)
    with pytest.raises(InputFileError, match=problem) as err:
        load_library(path)
    assert str(path) in str(err.value)


def test_missing_library_file(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        load_library(tmp_path / "nope.toml")
