"""featurize: the abstraction programs replayed over logs into feature tables
(docs/featurize.md).

`featurize(run_dir, cfg, engine, logs=())` and `FeaturizeConfig`."""

from sas_pipe.lazy import lazy_exports

__all__ = ["FeaturizeConfig", "FeaturizeSummary", "featurize"]
__getattr__, __dir__ = lazy_exports(__name__, {
    "featurize": "stage",
    "FeaturizeSummary": "stage",
    "FeaturizeConfig": "config",
})
