"""The robot behind a small interface: what record, the closed loop, evaluate and refine need
of a robot and its task, and nothing about any one robot.

A robot is a package under `sas_pipe/robot/` with a `Robot` subclass registered in
`sas_pipe.robot.registry.ROBOTS` (Spangle: `sas_pipe/robot/spangle/`). The stages never name
one: record takes a robot's name (`--robot`, written into every log's metadata record), and
the closed loop picks the implementation by the name a log records (`robot_of`).

What a robot provides (class attributes describe it, methods run it):

- `name`, `config_class` (its episode parameters, a `StageSettings` with `control_rate_hz`
  and `save_segment_states`, checked when built: record's settings),
  `skills` (the demonstrator's skills, in the order it performs them: the segment names of
  its logs), `topics` (role -> topic: featurize's default topic config, and what a rollout's
  programs read), `topic_types` (topic -> ROS 2 type of everything it logs), `command_roles`
  (the roles carrying the commands a policy sends), `camera_topics` (camera name -> image
  topic, rendered only when a program reads it), `tracked_frames` (the /tf frames of the
  points a rollout's path is measured by: the base and the end effector), `models` (the
  packaged data files its simulator loads: part of a closed-loop result's code digest),
  `library` (its packaged abstraction library file: its programs' parameters, which a
  rollout runs the programs with);
- `record_demo(writer, seed, cfg, demo_id)`: build the episode of a seed (world, robot,
  sensors, demonstrator), run the demonstration, log it (messages, the skill-label topic, a
  metadata record with `robot` = its name, the saved state at each skill's start, its
  models as attachments) -> `DemoOutcome`;
- `restore(log_path, seed, cfg, layout, skill, bullet, snapshot)`: a fresh `Episode` of the
  seed, at a skill's saved start;
- `goal(skill)`: the skill's `GoalTest`; `goal_state(skill, ep)` and `goal_floors`
  (optional): the goal split into quantities that evaluate's derived goal tests take
  tolerances for from the demonstrations' end states, the least tolerance of each, and the
  events that stay as they are;
- `actuator(motor, action_columns, held)`: drives the robot with a motor program's command
  levels (`Actuator`); `held_commands(commands, first_step)`: what stays commanded at a
  skill's start that a motor program may not command (Spangle: the gripper's set-point);
- `sink(writer, demo_id, seed, cfg)`: the object that turns an episode's control steps into
  the robot's messages (`StepSink`), for a rollout's log and its online features;
- `replay_command(ep, commands)`: send one step's logged commands (evaluate's replay);
- `save_state(ep, step)`, `restore_state(seed, cfg, bullet, snapshot)`: any state of an
  episode kept and resumed; `controller_reaches(ep, skill, step)`: the robot's own controller
  of a skill run from `ep`'s state (evaluate's `--handoff`; a robot without one raises
  NotImplementedError, the default).

What report draws and export writes of a robot's logs (each optional; the report and the
export of a run or log find its robot by the record manifest or the log's metadata):

- `task` (the task text of export's frames), `streams` (export's stream -> topic: by default
  the program roles' topics, each camera its own `camera_<name>` stream, and /tf);
- `camera_frames` (camera name -> its optical /tf frame, where a CameraInfo names none),
  `camera_size_px` (width, height: where a log has no CameraInfo), `frame_models` (/tf frame
  -> the model attachment, the URDF link the frame follows, and whether the frame is the
  link's centre of mass: the scene's shapes), `frame_blobs` (/tf frame -> the blob binding of
  the object it follows: the frame's label takes its colour), `blob_colours()` (binding ->
  RGB 0..1, its library's blob program's colours).

A second robot is one new package with these, one registration in `registry.py`, and its
abstraction library file (its programs' parameters: `sas_pipe.programs.params`); no stage
changes.
"""

from __future__ import annotations

import functools
import json
from abc import ABC, abstractmethod
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from sas_pipe.errors import SasPipeError
from sas_pipe.settings import StageSettings

if TYPE_CHECKING:   # light to import: the registry and every stage's config import it
    import numpy as np

ROBOT_KEY = "robot"   # the metadata record's field naming the robot (and the record manifest's)


def demo_name(seed: int) -> str:
    """The demonstration id of a seed (its log's name), whatever the robot."""
    return f"demo-{seed:06d}"


@dataclass(frozen=True)
class DemoOutcome:
    """What one recorded demonstration did: success, why not, and how many control steps."""

    success: bool
    failure: str
    steps: int


class GoalTest(Protocol):
    """A skill's goal on the simulator's state (call once per control step)."""

    def reached(self, ep: Any) -> bool: ...

    def residual(self, ep: Any) -> float:
        """A distance to the goal, 0 when reached (units per skill)."""
        ...


class Episode(Protocol):
    """One seeded simulation, as the closed loop drives it.

    Per control step: `observation(step, cameras, topics)` (the sensors, as the step data the
    robot's sink writes, with a placeholder command until the policy has chosen, images
    rendered for `cameras` only, and, given `topics`, only the sensors whose topics are among
    them read; the step data's `with_command(command)` is the step with the policy's command
    and no images), `send(command)` (an `Actuator.drive` result), `advance()` (physics to the
    next control step). `points()`: the world positions of the tracked frames (the robot's
    `tracked_frames` order), for the rollout's path. `skill`: the index of the skill in force (settable: a chain of skills
    sets it as each takes over)."""

    seed: int
    cfg: Any
    step_count: int
    skill: int

    def observation(self, step: int, cameras: Sequence[str],
                    topics: Collection[str] | None = None) -> Any: ...

    def send(self, command: Any) -> None: ...

    def advance(self) -> None: ...

    def points(self) -> list[np.ndarray]: ...

    def close(self) -> None: ...


class Actuator(Protocol):
    """A motor program's command levels -> the robot's commands (see spangle/actuate.py).

    `level_columns` (m), `action_columns` (the fit's outputs), `increments` (whether the
    outputs are changes of m); `next_levels(m, u)`, `drive(levels, ep)` (the robot command
    that puts the levels in force in `ep`'s state), `logged(skill, command)` (the command as
    the robot's log records it, fed back to the motor programs), `held(command)` (what an
    actuator taking over after `command` holds: `Robot.actuator`'s `held`)."""

    level_columns: list[str]
    action_columns: list[str]
    increments: bool

    def next_levels(self, levels: np.ndarray, u: np.ndarray) -> np.ndarray: ...

    def drive(self, levels: np.ndarray, ep: Any) -> Any: ...

    def logged(self, skill: int, command: Any) -> Any: ...

    def held(self, command: Any) -> Mapping[str, float]: ...


def policy_outputs(motor: str, levels: Sequence[str], increments: Sequence[str],
                   action_columns: Sequence[str] | None) -> tuple[bool, list[str]]:
    """(whether a policy's outputs are increments, the outputs) for motor program `motor`, whose
    level columns are `levels` and increment columns `increments`: an actuator accepts either
    (None: the increments, select's default), never a mix; anything else is a one-line error."""
    actions = list(action_columns) if action_columns is not None else list(increments)
    if actions == list(increments):
        return True, actions
    if actions == list(levels):
        return False, actions
    raise SasPipeError(f"a policy for {motor!r} must output {', '.join(increments)} "
                       f"(increments) or {', '.join(levels)} (levels); got {', '.join(actions)}")


class StepSink(Protocol):
    """Writes an episode's control steps as the robot's messages (through a LogWriter, or an
    object with the mcap Writer's methods: online features capture them in memory)."""

    log: Any

    def control_step(self, ep: Any, data: Any, topics: Collection[str] | None = None) -> None: ...

    def write_metadata(self, ep: Any, *, success: bool, failure: str, segments: list[list],
                       steps: int, **extra: str) -> None: ...


@functools.cache
def _library_parameters(name: str) -> Mapping[str, Mapping[str, Mapping[str, Any]]]:
    """The packaged library file `name`'s program tables, each program's over the packaged
    default library's (a table the file lacks, or a key, is the default's: as featurize
    builds the programs with a library, `programs.choose.library_programs`)."""
    from sas_pipe.data_files import data_path
    from sas_pipe.programs.library import load_library
    from sas_pipe.programs.params import default_parameters

    own, defaults = load_library(data_path(name)).parameters, default_parameters()
    return {kind: {program: {**defaults.get(kind, {}).get(program, {}),
                             **own.get(kind, {}).get(program, {})}
                   for program in {**defaults.get(kind, {}), **own.get(kind, {})}}
            for kind in {**defaults, **own}}


class Robot(ABC):
    """A robot and its task in a simulator (module docstring). Subclasses set the class
    attributes and implement the methods; `registry.ROBOTS.register` adds one by `name`."""

    name: ClassVar[str]
    config_class: ClassVar[type[StageSettings]]
    skills: ClassVar[tuple[str, ...]]
    topics: ClassVar[Mapping[str, str]]
    topic_types: ClassVar[Mapping[str, str]]
    command_roles: ClassVar[tuple[str, ...]]
    camera_topics: ClassVar[Mapping[str, str]]
    tracked_frames: ClassVar[tuple[str, ...]]
    models: ClassVar[tuple[str, ...]]
    library: ClassVar[str]
    # what report draws and export writes (module docstring); a robot without them is drawn
    # with its frames' axes only
    task: ClassVar[str] = ""
    camera_frames: ClassVar[Mapping[str, str]] = {}
    camera_size_px: ClassVar[tuple[int, int] | None] = None
    frame_models: ClassVar[Mapping[str, tuple[str, str, bool]]] = {}
    frame_blobs: ClassVar[Mapping[str, str]] = {}

    @property
    def streams(self) -> Mapping[str, str]:
        """export's stream -> topic: each program role's topic but the camera role's, a
        `camera_<name>` stream per camera, and /tf (a robot whose logs carry more sets its own)."""
        from sas_pipe.constants import TOPIC_TF
        from sas_pipe.programs.program import ROLE_CAMERA

        return {**{role: topic for role, topic in self.topics.items() if role != ROLE_CAMERA},
                **{f"camera_{name}": topic for name, topic in self.camera_topics.items()},
                "tf": TOPIC_TF}

    def blob_colours(self) -> dict[str, tuple[float, float, float]]:
        """Blob binding -> RGB 0..1: its library's blob program's colours (none: no blobs)."""
        table = self.parameters().get("sensor", {}).get("blob", {})
        return {name: tuple(float(c) for c in rgb)   # type: ignore[misc]
                for name, rgb in table.get("colours_rgb", {}).items()}

    def config(self, values: str | Mapping[str, Any] | None = None) -> StageSettings:
        """The robot's config from a log's config JSON or a manifest's dict (defaults: None)."""
        if values is None:
            return self.config_class()
        if isinstance(values, str):
            values = json.loads(values)
        return self.config_class(**values)

    def parameters(self) -> Mapping[str, Mapping[str, Mapping[str, Any]]]:
        """Its library file's program parameters (kind -> program -> table, the packaged
        library's where the file has none: what its programs are built with wherever a stage
        builds them for its logs), read once."""
        return _library_parameters(self.library)

    def skill_index(self, skill: str) -> int:
        """The position of `skill` in `skills`; a one-line error naming them if unknown."""
        if skill not in self.skills:
            raise ValueError(f"robot {self.name!r} has no skill {skill!r} (its skills: "
                             f"{', '.join(self.skills)})")
        return self.skills.index(skill)

    @abstractmethod
    def record_demo(self, writer: Any, seed: int, cfg: Any, demo_id: str) -> DemoOutcome:
        """Simulate the demonstration of `seed` and write it through `writer` (a LogWriter;
        not finished here: the caller owns it)."""

    @abstractmethod
    def restore(self, log_path: Path, seed: int, cfg: Any, layout: Mapping[str, Any],
                skill: str, bullet: bytes, snapshot: Mapping[str, Any]) -> Episode:
        """A new Episode of `seed` at the saved start of `skill` (the log's `state/`
        attachments); InputFileError naming `log_path` if the log's world or state does not
        fit. The caller closes it."""

    @abstractmethod
    def goal(self, skill: str) -> GoalTest:
        """The goal test of `skill`."""

    def goal_state(self, skill: str, ep: Any) -> tuple[dict[str, float], bool]:
        """(the quantities of `skill`'s goal in `ep`'s state, whether the rest of its goal, the
        events, holds): what evaluate's derived goal test judges (`goal_floors`: skill ->
        quantity -> the least tolerance it takes)."""
        raise NotImplementedError(f"robot {self.name!r} does not split its goals into "
                                  "quantities (evaluate --goal-test derived)")

    @property
    def goal_floors(self) -> Mapping[str, Mapping[str, float]]:
        return {}

    @property
    def phases(self) -> tuple[str, ...]:
        """The demonstrator's controller phases, "skill.phase", in the order they first run
        (`--segments phases`; `goal(phase)` their goal tests); none: a robot without them."""
        return ()

    def skill_of_phase(self, phase: str) -> str:
        """The skill a phase belongs to ("grasp.reach" -> "grasp")."""
        if phase not in self.phases:
            raise ValueError(f"robot {self.name!r} has no phase {phase!r}")
        return phase.split(".", 1)[0]

    @abstractmethod
    def actuator(self, motor: str, action_columns: Sequence[str] | None,
                 held: Mapping[str, float]) -> Actuator:
        """An Actuator for motor program `motor`; `held`: what the robot keeps commanding that
        the program does not (from the log's last command before the skill's start:
        `held_commands`)."""

    @abstractmethod
    def held_commands(self, commands: Mapping[str, Sequence[Any]], first_step: int
                      ) -> dict[str, float]:
        """From a log's decoded command messages (topic -> one per step, None where none),
        what is in force at `first_step` that a motor program may not command."""

    @abstractmethod
    def sink(self, writer: Any, demo_id: str, seed: int, cfg: Any,
             image_format: str = "png") -> StepSink:
        """The robot's message writer for an episode of `seed` (its clock starts at the
        seed's start time). image_format: the camera frames' encoding ("png", a log's; "bmp",
        lossless and cheaper, for online features that are never written)."""

    @abstractmethod
    def replay_command(self, ep: Any, commands: Mapping[str, Any]) -> None:
        """Send one step's logged command messages (topic -> decoded message) as the
        demonstrator sent them."""

    def save_state(self, ep: Any, step: int) -> tuple[bytes, dict]:
        """The simulator's full state and the episode's snapshot at `step` (reads `ep` only)."""
        raise NotImplementedError(f"robot {self.name!r} cannot save an episode's state")

    def restore_state(self, seed: int, cfg: Any, bullet: bytes,
                      snapshot: Mapping[str, Any]) -> Episode:
        """A new Episode of `seed` in a state `save_state` kept (the caller closes it)."""
        raise NotImplementedError(f"robot {self.name!r} cannot restore a saved state")

    def controller_reaches(self, ep: Any, skill: str, step: int) -> tuple[bool, int]:
        """Run the robot's own controller of `skill` from `ep`'s state (control step `step`)
        until the skill's goal test holds or its budget runs out: (reached, steps run)."""
        raise NotImplementedError(f"robot {self.name!r} has no controller of its own to hand "
                                  "off to (evaluate --handoff)")
