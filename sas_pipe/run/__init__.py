"""run: record, featurize, select and report on the built-in default, one after another.

`run(run_dir, cfg, engine, echo=, echo_items=)` and `RunConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["DEFAULT_RUN_DIR", "RunConfig", "RunResult", "run"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "run": "stage",
    "RunResult": "stage",
    "RunConfig": "config",
    "DEFAULT_RUN_DIR": "stage",
})
