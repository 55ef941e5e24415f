"""record: a registered robot (Spangle by default, opening a door) performs its task in
PyBullet, each demonstration logged to MCAP (docs/record.md).

`record(run_dir, cfg, engine, demos=, seed=, keep_failed=)` and `RecordConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["RecordConfig", "RecordSummary", "record"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "record": "stage",
    "RecordSummary": "stage",
    "RecordConfig": "config",
})
