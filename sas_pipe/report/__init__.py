"""report: the Rerun recording, figures and summary of a run (docs/report.md).

`report(run_dir, cfg)` and `ReportConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["ReportConfig", "ReportResult", "report"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "report": "stage",
    "ReportResult": "stage",
    "ReportConfig": "config",
})
