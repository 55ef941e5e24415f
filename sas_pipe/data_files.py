"""Where the packaged data files (model files, the default library) are, installed or not."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(name: str) -> Path:
    """Path of a file shipped in data/ (installed as the package sas_pipe.data)."""
    path = Path(str(resources.files("sas_pipe.data").joinpath(name)))
    if not path.exists():
        raise FileNotFoundError(f"packaged data file {name!r} is missing from {path.parent}")
    return path
