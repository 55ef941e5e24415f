"""Lazy package exports (PEP 562): a stage package names its public function and config in its
__init__ without importing them, because `sas-pipe --help` imports every stage package (to find
the commands' modules) and must not load numpy, polars, PyBullet or OpenCV for it."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, names: Mapping[str, str]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """(__getattr__, __dir__) for `package`: names maps an exported name to the submodule
    (relative to the package) that defines it, imported on first access."""

    def __getattr__(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(names)

    return __getattr__, __dir__
