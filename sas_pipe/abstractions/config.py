"""featurize's configuration: which topic feeds which role, which library, which programs."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sas_pipe import constants as C
from sas_pipe.abstractions.program import (
    ROLE_ARM_COMMAND,
    ROLE_CAMERA,
    ROLE_CMD_VEL,
    ROLE_JOINT_STATES,
    ROLE_SEGMENT,
    ROLE_SONAR,
    ROLE_TYPES,
)
from sas_pipe.errors import ConfigError, InputFileError

# Spangle's topics. The camera role is the left camera (see sensors/blob.py for why one camera).
DEFAULT_TOPICS: dict[str, str] = {
    ROLE_SEGMENT: C.TOPIC_SEGMENT,
    ROLE_JOINT_STATES: C.TOPIC_JOINT_STATES,
    ROLE_SONAR: C.TOPIC_SONAR,
    ROLE_CAMERA: C.TOPIC_CAMERA_LEFT_IMAGE,
    ROLE_CMD_VEL: C.TOPIC_CMD_VEL,
    ROLE_ARM_COMMAND: C.TOPIC_ARM_COMMAND,
}


@dataclass(frozen=True)
class FeaturizeConfig:
    """Settings of the featurize stage.

    topics: role -> topic (roles: segment, joint_states, sonar, camera, cmd_vel, arm_command);
        missing roles take Spangle's topics. The segment topic is the control-step clock: one
        table row per message on it.
    library_path: the abstraction library (None: the packaged data/abstractions.toml); only the
        programs whose columns it names are run.
    all_programs: run every registered program whatever the library names.
    """

    topics: Mapping[str, str] = field(default_factory=dict)
    library_path: Path | None = None
    all_programs: bool = False

    def __post_init__(self) -> None:
        unknown = set(self.topics) - set(ROLE_TYPES)
        if unknown:
            raise ConfigError("featurize.topics", sorted(unknown),
                              f"roles among {', '.join(ROLE_TYPES)}")
        for role, topic in self.topics.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError(f"featurize.topics.{role}", topic, "a topic name such as "
                                  f"{DEFAULT_TOPICS[role]!r}")
        object.__setattr__(self, "topics", {**DEFAULT_TOPICS, **self.topics})

    @property
    def clock_topic(self) -> str:
        return self.topics[ROLE_SEGMENT]

    def to_json(self) -> dict[str, Any]:
        return {"topics": dict(self.topics), "all_programs": self.all_programs,
                "library_path": None if self.library_path is None else str(self.library_path)}


def load_config(path: str | Path | None = None, **overrides: Any) -> FeaturizeConfig:
    """A FeaturizeConfig from a TOML file's [featurize] table (or its top level), then overrides.

    Example file:
        [featurize.topics]
        camera = "/spangle/camera/right/image/compressed"
    """
    values: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise InputFileError(path, "config file not found") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InputFileError(path, f"cannot read the config ({exc})") from None
        section = doc.get("featurize", doc)
        if not isinstance(section, dict):
            raise InputFileError(path, "[featurize] must be a table")
        allowed = {"topics", "library_path", "all_programs"}
        extra = set(section) - allowed - ({"featurize"} if "featurize" in doc else set())
        # Other stages' tables may share the file; only keys in [featurize] are ours to check.
        if "featurize" in doc and extra:
            raise InputFileError(path, f"unknown key(s) in [featurize]: {', '.join(sorted(extra))}"
                                 f"; known: {', '.join(sorted(allowed))}")
        values = {k: v for k, v in section.items() if k in allowed}
        if "library_path" in values:
            values["library_path"] = (path.parent / values["library_path"]).resolve()
    values.update({k: v for k, v in overrides.items() if v is not None})
    if "library_path" in values and values["library_path"] is not None:
        values["library_path"] = Path(values["library_path"])
    return FeaturizeConfig(**values)
