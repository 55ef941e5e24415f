"""The ROS 2 message types of every log: a rosbags typestore, plus the project's own types.

Standard types come from rosbags' Jazzy store (the distribution whose rosbag2 records type
hashes); the two sas_pipe_msgs types are registered from the `.msg` files of the ROS 2 interface
package in ros/sas_pipe_msgs/msg, the only place they are defined (installed copies find the
same files as the package data `sas_pipe.msg`). Also here: the QoS profiles the logs' channels
declare, and the conversion of the recorder's plain dicts into typestore messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from io import StringIO
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

from sas_pipe import constants as C

DISTRO = Stores.ROS2_JAZZY
OWN_PACKAGE = "sas_pipe_msgs"

# numpy dtypes of the primitive element types that rosbags keeps in arrays as numpy arrays
_NUMPY = {"bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8,
          "char": np.uint8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
          "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64, "float32": np.float32,
          "float64": np.float64}


def msg_dir() -> Path:
    """The folder of the sas_pipe_msgs .msg files: ros/sas_pipe_msgs/msg in a source tree (an
    editable install), else the installed copy sas_pipe/msg (pyproject.toml's package data)."""
    package = Path(__file__).resolve().parents[1]
    for folder in (package.parent / "ros" / OWN_PACKAGE / "msg", package / "msg"):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"the {OWN_PACKAGE} .msg files are missing (looked in "
                            f"{package.parent / 'ros' / OWN_PACKAGE / 'msg'} and {package / 'msg'})")


def own_types() -> dict[str, str]:
    """'sas_pipe_msgs/msg/Name' -> the text of its .msg file."""
    files = sorted(msg_dir().glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no .msg files in {msg_dir()} (the sas_pipe_msgs package)")
    return {f"{OWN_PACKAGE}/msg/{f.stem}": f.read_text() for f in files}


@cache
def typestore() -> Typestore:
    """Jazzy's standard types plus sas_pipe_msgs (built once per process)."""
    store = get_typestore(DISTRO)
    types: dict[str, Any] = {}
    for name, text in own_types().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def store_for(msgtype: str, log_msgdef: str | None) -> Typestore:
    """The typestore that decodes `msgtype` as a log wrote it: ours, unless the log is one of
    ours written with an older definition of a sas_pipe_msgs type (its schema record says so:
    a Segment message before the phase fields), which is decoded by its own definition."""
    if (not log_msgdef or not msgtype.startswith(f"{OWN_PACKAGE}/")
            or log_msgdef == msgdef(msgtype)):
        return typestore()
    return _older_store(msgtype, log_msgdef)


@cache
def _older_store(msgtype: str, log_msgdef: str) -> Typestore:
    store = get_typestore(DISTRO)
    types: dict[str, Any] = {}
    for name, text in own_types().items():
        if name != msgtype:
            types.update(get_types_from_msg(text, name))
    # the schema record's first part is the type's own fields (its dependencies follow after
    # a line of '=', and are standard types the store already has)
    own = log_msgdef.split("\n=", 1)[0]
    types.update(get_types_from_msg(own, msgtype))
    store.register(types)
    return store


@cache
def msgdef(msgtype: str) -> str:
    """The ros2msg schema text of a type (its fields, then each dependency after a '=' line),
    as rosbag2 writes it into an MCAP schema record."""
    return typestore().generate_msgdef(msgtype, ros_version=2)[0]


@cache
def type_hash(msgtype: str) -> str:
    """The type's RIHS01 hash (what Jazzy's rosbag2 records as type_description_hash)."""
    return typestore().hash_rihs01(msgtype)


_INFINITE = QosTime(9223372036, 854775807)  # rclcpp's "infinite" duration, as rosbag2 writes it


def qos(topic: str) -> Qos:
    """The QoS profile a robot's publisher offers on `topic`: reliable, volatile, keep-last 10
    (rclcpp's defaults); /tf as tf2_ros' broadcaster offers it (keep-last 100)."""
    return Qos(QosHistory.KEEP_LAST, 100 if topic == C.TOPIC_TF else 10,
               QosReliability.RELIABLE, QosDurability.VOLATILE, _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


@cache
def qos_yaml(topic: str) -> str:
    """`offered_qos_profiles` of a channel: rosbag2 (metadata version 9) YAML of the profile.
    Cached: a writer is made per rollout too (evaluate's in-memory capture), and dumping the
    YAML of its 11 channels took 0.2 s of a 1.7 s rollout (cProfile, issue 31)."""
    out = StringIO()
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    yaml.dump(dump_qos_v9([qos(topic)]), out)
    return out.getvalue().strip()


def build(msgtype: str, value: Any) -> Any:
    """A plain dict shaped like `msgtype` (the recorder's message dicts) -> the typestore's
    message object; a value that is already a message object is returned as it is."""
    if not isinstance(value, Mapping):
        return value
    store = typestore()
    _, fields = store.fielddefs[msgtype]
    kwargs: dict[str, Any] = {}
    for name, (nodetype, arg) in fields:
        v = value[name]
        if nodetype == Nodetype.NAME:
            kwargs[name] = build(arg, v)
        elif nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (subtype, subarg), _ = arg
            if subtype == Nodetype.BASE and subarg[0] in _NUMPY:
                kwargs[name] = (np.frombuffer(v, np.uint8) if isinstance(v, (bytes, bytearray))
                                else np.asarray(v, dtype=_NUMPY[subarg[0]]))
            elif subtype == Nodetype.BASE:
                kwargs[name] = list(v)
            else:
                kwargs[name] = [build(subarg, x) for x in v]
        else:
            kwargs[name] = v
    return store.types[msgtype](**kwargs)
