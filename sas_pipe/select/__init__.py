"""select: fit every abstraction per segment and choose one (docs/select.md).

`select(run_dir, cfg, engine)` and `SelectConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["SelectConfig", "SelectResult", "select"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "select": "stage",
    "SelectResult": "stage",
    "SelectConfig": "config",
})
