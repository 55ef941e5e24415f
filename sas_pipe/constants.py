"""Names shared between stages, whatever the robot: column prefixes, key columns, file names,
the log's metadata record. A robot's own topics, frames, joints, limits and skills live in its
package (Spangle's: sas_pipe/robot/spangle/constants.py).

The feature-table layout of DESIGN.md lives here, once, so that the featurizer that writes a
column and the stages that read it cannot drift apart.
"""

from __future__ import annotations

# --- ROS 2 topics every robot's logs share ---------------------------------------------------
TOPIC_TF = "/tf"

# --- MCAP metadata and attachments -----------------------------------------------------------
METADATA_NAME = "sas_pipe"  # one metadata record: seed, config (JSON), version, success
ATTACHMENT_MEDIA_URDF = "application/xml"

# --- feature table -----------------------------------------------------------------------------
SENSOR_PREFIX = "s."
MOTOR_PREFIX = "m."    # motor features m_i: the command level in force (part of the state)
ACTION_PREFIX = "a."   # commands a_i: the change of m_i this control step (the policy's action)
KEY_COLUMNS: tuple[str, ...] = ("demo_id", "step", "t", "segment", "segment_index", "phase",
                                "phase_index")
# segment, segment_index: required columns, null in every row of a table featurized from a log
# without the segment topic (select --segments recorded refuses it; segment never reads them).
# The demonstrator's controller phase: written by featurize (null where the log has none), not
# required of a feature table from elsewhere
OPTIONAL_KEY_COLUMNS: tuple[str, ...] = ("phase", "phase_index")
REWARD_COLUMN = "reward"
RANGES_METADATA_KEY = "sas_pipe.ranges"

# --- run directory layout ----------------------------------------------------------------------
# demonstrations a batch records when not told (record, run and the Python API alike)
DEFAULT_DEMOS = 10
LOGS_DIR = "logs"
FEATURES_DIR = "features"
SELECTION_DIR = "selection"
REPORT_DIR = "report"
MANIFEST_FILE = "manifest.json"

