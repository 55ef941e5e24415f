"""segment: find the skill segments of unlabelled demonstrations (after CST).

`segment(run_dir, cfg, engine)` and `SegmentConfig` (docs/segment.md)."""

from sas_pipe.lazy import lazy_exports

__all__ = ["SegmentConfig", "SegmentResult", "segment"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "segment": "stage",
    "SegmentResult": "stage",
    "SegmentConfig": "config",
})
