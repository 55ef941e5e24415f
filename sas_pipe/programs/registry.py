"""Registries of the sensor and motor programs, by name (one registry per kind).

A sensor and a motor program may share a name (`arm` is both: s.arm.* and m.arm.*), so each kind
has its own registry. Registering a name twice is an error; a lookup that misses lists the names
that exist.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Sequence

import numpy as np

from sas_pipe.programs.params import Parameters, parameters_of
from sas_pipe.programs.program import Program


class Registry:
    def __init__(self, kind: str, builtins: str | None = None) -> None:
        self.kind = kind
        self._programs: dict[str, type[Program]] = {}
        self._builtins = builtins  # package whose import registers the built-in programs

    def _load(self) -> None:
        if self._builtins is not None:
            name, self._builtins = self._builtins, None
            importlib.import_module(name)

    def register(self, cls: type[Program]) -> type[Program]:
        """Class decorator: add a program class under its `name`."""
        if cls.kind != self.kind:
            raise ValueError(f"{cls.__name__} is a {cls.kind} program, not a {self.kind} program")
        if cls.name in self._programs:
            raise ValueError(f"{self.kind} program {cls.name!r} is already registered "
                             f"(by {self._programs[cls.name].__qualname__})")
        self._programs[cls.name] = cls
        return cls

    def __getitem__(self, name: str) -> type[Program]:
        self._load()
        try:
            return self._programs[name]
        except KeyError:
            raise KeyError(f"no {self.kind} program {name!r}; known: "
                           f"{', '.join(sorted(self._programs))}") from None

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._programs

    def __iter__(self) -> Iterator[str]:
        self._load()
        return iter(self._programs)

    def names(self) -> list[str]:
        self._load()
        return list(self._programs)

    def build(self, name: str, parameters: Parameters | None = None) -> Program:
        """An instance of program `name` (unbound) with its table of `parameters` (default
        the packaged library's): a robot's library gives its own."""
        cls = self[name]
        return cls(None, parameters_of(self.kind, name, parameters, cls.inherits))

    def instances(self, parameters: Parameters | None = None) -> list[Program]:
        """One instance of every program, one per binding for bound programs, each with its
        table of `parameters` (kind -> program -> table; default the packaged library's)."""
        self._load()
        out: list[Program] = []
        for cls in self._programs.values():
            params = parameters_of(self.kind, cls.name, parameters, cls.inherits)
            bindings = cls.binding_names(params)
            out.extend(cls(b, params) for b in bindings) if bindings else out.append(
                cls(None, params))
        return out


SENSORS = Registry("sensor", "sas_pipe.programs.sensors")
MOTORS = Registry("motor", "sas_pipe.programs.motors")


def all_programs(parameters: Parameters | None = None) -> list[Program]:
    """Fresh instances of every registered program (sensors first), with `parameters` (a
    library's `parameters`; default the packaged library's)."""
    return SENSORS.instances(parameters) + MOTORS.instances(parameters)


def column_ranges(motor: str, columns: Sequence[str], parameters: Parameters | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the declared ranges of `columns` (m or a columns of motor program `motor`,
    with its table of `parameters`: default the packaged library's)."""
    ranges = MOTORS.build(motor, parameters).columns()
    return (np.array([ranges[c][0] for c in columns]), np.array([ranges[c][1] for c in columns]))
