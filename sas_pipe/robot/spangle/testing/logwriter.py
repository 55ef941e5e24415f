"""The one synthetic-log writer: steps of plain-dict messages -> an MCAP file, written with
mcap-ros2-support's own encoder (not the project's rosbags-based writer in sas_pipe.logs), in
the layout record writes: ROS 2 message types by topic (sas_pipe.constants.TOPIC_TYPES), log
time = the step's simulation time at the control rate, the metadata record, attachments.

What a step carries is the scenario's business (featurize_log, report_log); this module only
writes it, so the two scenarios cannot drift apart in how a log is laid out.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from sas_pipe import constants as C
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.robot.spangle.testing.messages import make_writer, msgdef

DT_NS = 50_000_000  # 20 Hz control rate

Step = tuple[int, list[tuple[str, dict[str, Any]]]]   # (step index, [(topic, message)])


def write_log(target: Path | io.BytesIO, steps: Iterable[Step], *, demo_id: str,
              datatypes: Mapping[str, str] | None = None, empty: Iterable[str] = (),
              attachments: Iterable[tuple[str, str, bytes]] = ()) -> Path | io.BytesIO:
    """Write `steps` (in the order given; log time = step * DT_NS) to `target`.

    datatypes: topic -> message type where it is not SC.TOPIC_TYPES's (bad-input tests);
    empty: topics whose channel is registered with no message on it;
    attachments: (name, media type, bytes), as record attaches the models.
    """
    datatypes = dict(datatypes or {})
    if isinstance(target, Path):
        target.parent.mkdir(parents=True, exist_ok=True)
    stream = target.open("wb") if isinstance(target, Path) else target
    try:
        writer = make_writer(stream)
        schemas: dict[str, Any] = {}

        def schema(topic: str):
            if topic not in schemas:
                datatype = datatypes.get(topic, SC.TOPIC_TYPES[topic])
                schemas[topic] = writer.register_msgdef(datatype, msgdef(datatype))
            return schemas[topic]

        for topic in empty:   # a channel nobody published on: mcap's own writer underneath
            writer._writer.register_channel(topic, "cdr", schema(topic).id)
        for step, messages in steps:
            for topic, msg in messages:
                writer.write_message(topic, schema(topic), msg, log_time=step * DT_NS,
                                     publish_time=step * DT_NS)
        writer.add_metadata(C.METADATA_NAME, {"demo_id": demo_id, "seed": "0",
                                              "version": "test", "success": "true"})
        for name, media_type, data in attachments:
            writer.add_attachment(0, 0, name, media_type, data)
        writer.finish()
    finally:
        if isinstance(target, Path):
            stream.close()
    return target
