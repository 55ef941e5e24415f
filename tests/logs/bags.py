"""Rewrite a log as a rosbag2 bag with rosbags' own Writer (mcap or sqlite3 storage, split
into several files or not): the bags a robot's `ros2 bag record` would hand over."""

from __future__ import annotations

import shutil
from collections.abc import Iterable
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from ruamel.yaml import YAML

from sas_pipe.logs import open_log, typestore
from sas_pipe.logs.reader import CUSTOM_PREFIX
from sas_pipe.logs.types import qos
from sas_pipe.robot.spangle import constants as SC


def rewrite_as_bag(src: Path, dest: Path, storage: str = "mcap", parts: int = 1,
                   metadata: bool = True, serialization_format: str = "cdr", *,
                   rename: dict[str, str] | None = None, drop: Iterable[str] = ()) -> Path:
    """The messages of `src` (raw CDR, their log times) into the bag directory `dest`, split
    into `parts` storage files of consecutive messages; the sas_pipe metadata goes into
    custom_data (`sas_pipe.<key>`) unless metadata=False; every channel declared with
    `serialization_format` (rosbag2's wrong_rmw_test bag declares another than cdr). `rename`
    (old topic -> new) and `drop` (topics left out) make another robot's topic layout."""
    rename, drop = rename or {}, set(drop)
    with open_log(src) as log:
        messages = [(rename.get(topic, topic), t + log.start_ns, data)
                    for topic, t, data in log.messages(decoded=False) if topic not in drop]
        topics = {rename.get(t, t): ty for t, ty in log.topics.items() if t not in drop}
        meta = dict(log.metadata)
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    size = -(-len(messages) // parts)
    work = dest.parent / f".{dest.name}.parts"
    infos = []
    for i in range(parts):
        part = work / f"{dest.name}_{i}"
        with Writer(part, version=9, storage_plugin=plugin) as writer:
            if metadata:
                for key, value in meta.items():
                    writer.set_custom_data(CUSTOM_PREFIX + key, value)
            conns = {t: writer.add_connection(t, msgtype, typestore=typestore(),
                                              serialization_format=serialization_format,
                                              offered_qos_profiles=[qos(t)])
                     for t, msgtype in topics.items()}
            for topic, t_ns, data in messages[i * size:(i + 1) * size]:
                writer.write(conns[topic], t_ns, data)
        infos.append(YAML(typ="safe").load((part / "metadata.yaml").read_text()))
    dest.mkdir(parents=True)
    files = []
    for i in range(parts):
        (stored,) = infos[i]["rosbag2_bagfile_information"]["relative_file_paths"]
        shutil.move(str(work / f"{dest.name}_{i}" / stored), dest / stored)
        files.append(stored)
    shutil.rmtree(work)
    merged = infos[0]
    info = merged["rosbag2_bagfile_information"]
    others = [x["rosbag2_bagfile_information"] for x in infos]
    start = min(x["starting_time"]["nanoseconds_since_epoch"] for x in others)
    end = max(x["starting_time"]["nanoseconds_since_epoch"] + x["duration"]["nanoseconds"]
              for x in others)
    info["relative_file_paths"] = files
    info["files"] = [f for x in others for f in x["files"]]
    info["message_count"] = sum(x["message_count"] for x in others)
    info["starting_time"] = {"nanoseconds_since_epoch": start}
    info["duration"] = {"nanoseconds": end - start}
    for k, topic in enumerate(info["topics_with_message_count"]):
        topic["message_count"] = sum(x["topics_with_message_count"][k]["message_count"]
                                     for x in others)
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    with (dest / "metadata.yaml").open("w") as f:
        yaml.dump(merged, f)
    return dest


def reindexed_bag(src: Path, dest: Path) -> Path:
    """`src` itself as the storage file of a rosbag2 directory, beside the metadata.yaml
    rosbag2 keeps for it (what `ros2 bag reindex` makes of a bare .mcap): the sas_pipe
    metadata record and the saved start states (MCAP attachments) stay in the storage file."""
    bag = rewrite_as_bag(src, dest)
    (stored,) = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    shutil.copyfile(src, stored)
    return bag


def string_labelled_bag(src: Path, dest: Path, label_topic: str, every_step: bool = False
                        ) -> Path:
    """`src` as a bag whose skill labels are a std_msgs/String topic `label_topic` (a robot's
    own label topic) instead of sas-pipe's Segment topic: the segment's name, published when it
    changes (every_step: with every Segment message), at the Segment message's log time."""
    store = typestore()
    string = store.types["std_msgs/msg/String"]
    with open_log(src) as log:
        segment_type = log.topics[SC.TOPIC_SEGMENT]
        messages, last = [], None
        for topic, t, data in log.messages(decoded=False):
            if topic != SC.TOPIC_SEGMENT:
                messages.append((topic, t + log.start_ns, data))
                continue
            name = store.deserialize_cdr(data, segment_type).name
            if every_step or name != last:
                messages.append((label_topic, t + log.start_ns,
                                 bytes(store.serialize_cdr(string(data=name),
                                                           "std_msgs/msg/String"))))
            last = name
        topics = {t: ty for t, ty in log.topics.items() if t != SC.TOPIC_SEGMENT}
    topics[label_topic] = "std_msgs/msg/String"
    with Writer(dest, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t: writer.add_connection(t, ty, typestore=store, offered_qos_profiles=[qos(t)])
                 for t, ty in topics.items()}
        for topic, t_ns, data in messages:
            writer.write(conns[topic], t_ns, data)
    return dest
