"""export: a run's demonstrations out in another format (docs/export.md): a LeRobot dataset
in the v3.0 layout, written with pyarrow.

`export(run_dir, out, cfg)` and `ExportConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["ExportConfig", "ExportSummary", "export"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "export": "stage",
    "ExportSummary": "stage",
    "ExportConfig": "config",
})
