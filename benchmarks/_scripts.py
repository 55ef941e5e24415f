"""Another benchmark script as a module, loaded once per process. benchmarks/ holds scripts run
as files, not a package to import from: its select.py would shadow the standard library's
`select` if the folder itself were on sys.path."""

import functools
import importlib.util
from pathlib import Path


@functools.cache
def bench_module(name: str):
    """benchmarks/<name>.py, executed once and kept."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
