"""sas-pipe: sensorimotor abstraction selection over logged robot demonstrations.

`sas_pipe.Run(path)` is the Python API (sas_pipe/api.py); it is imported on first use, so
`import sas_pipe` (and the CLI's --help) stays free of polars and the stages.
"""

__version__ = "0.1.0"

__all__ = ["Run", "__version__"]

# PEP 562, as every stage package names its exports (sas_pipe.lazy): the API module is
# imported on first use, not by `import sas_pipe`.
from sas_pipe.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {"Run": "api"})
