"""The registered robots, by name: what record's `--robot` chooses from, and what the closed
loop picks by the name a log's metadata records.

A log without a robot name (recorded before the name was logged) is Spangle's: `DEFAULT_ROBOT`.
Registering a name twice is an error; a lookup that misses lists the registered names.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

from sas_pipe.errors import UnknownNameError
from sas_pipe.robot.interface import ROBOT_KEY, Robot
from sas_pipe.robot.panda.plugin import Panda
from sas_pipe.robot.spangle.plugin import Spangle

DEFAULT_ROBOT = "spangle"
__all__ = ["DEFAULT_ROBOT", "ROBOTS", "ROBOT_KEY", "RobotRegistry", "robot_of", "skills_naming"]


class RobotRegistry:
    def __init__(self) -> None:
        self._robots: dict[str, Robot] = {}

    def register(self, robot: Robot) -> Robot:
        """Add a robot (an instance of a `Robot` subclass) under its `name`."""
        if not isinstance(robot, Robot):
            raise TypeError(f"{robot!r} is not a sas_pipe.robot.interface.Robot")
        if robot.name in self._robots:
            raise ValueError(f"robot {robot.name!r} is already registered "
                             f"(by {type(self._robots[robot.name]).__qualname__})")
        self._robots[robot.name] = robot
        return robot

    def __getitem__(self, name: str) -> Robot:
        try:
            return self._robots[name]
        except KeyError:
            raise UnknownNameError("robot", name, sorted(self._robots)) from None

    def __contains__(self, name: object) -> bool:
        return name in self._robots

    def __iter__(self) -> Iterator[str]:
        return iter(self._robots)

    def names(self) -> list[str]:
        return list(self._robots)


ROBOTS = RobotRegistry()
ROBOTS.register(Spangle())
ROBOTS.register(Panda())


def robot_of(metadata: Mapping[str, str] | None) -> Robot:
    """The robot that recorded a log, by its metadata record's `robot` field (Spangle where
    there is none); an unregistered name is a one-line error listing the registered ones."""
    name = (metadata or {}).get(ROBOT_KEY) or DEFAULT_ROBOT
    return ROBOTS[name]


def skills_naming(names: Iterable[str]) -> tuple[str, ...] | None:
    """The skills, in order, of the first registered robot (the default robot first) whose
    skills include every one of `names` (skill names read from data: a table's segment
    labels); None when no robot's do. How a stage that sees only the data's labels orders
    them as the robot performs them."""
    wanted = set(names)
    for name in [DEFAULT_ROBOT, *(n for n in ROBOTS if n != DEFAULT_ROBOT)]:
        skills = ROBOTS[name].skills
        if wanted <= set(skills):
            return skills
    return None
