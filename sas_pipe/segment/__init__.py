"""segment: find the skill segments of unlabelled demonstrations (after CST).

`segment(run_dir, cfg, engine)` and `SegmentConfig` (docs/segment.md); `command_jumps`, the
steps where a logged command level jumps (a change of the command's law, jumps.py)."""

from sas_pipe.lazy import lazy_exports

__all__ = ["SegmentConfig", "SegmentResult", "command_jumps", "segment"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "segment": "stage",
    "SegmentResult": "stage",
    "SegmentConfig": "config",
    "command_jumps": "jumps",
})
