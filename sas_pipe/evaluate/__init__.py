"""evaluate: the fitted policies run closed loop in the simulator (docs/evaluate.md).

`evaluate(run_dir, cfg, engine, demos=, segments=, logs=)` and `EvaluateConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["EvaluateConfig", "EvaluateResult", "evaluate"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "evaluate": "stage",
    "EvaluateResult": "stage",
    "EvaluateConfig": "config",
})
