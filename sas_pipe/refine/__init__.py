"""refine: improve each segment's fitted policy by episodic policy search in the simulator.

`refine(run_dir, cfg, engine, segments=)` and `RefineConfig` (docs/refine.md)."""

from sas_pipe.lazy import lazy_exports

__all__ = ["RefineConfig", "RefineResult", "refine"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "refine": "stage",
    "RefineResult": "stage",
    "RefineConfig": "config",
})
