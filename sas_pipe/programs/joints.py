"""Reading named entries out of sensor_msgs/JointState (used by the joint and command programs)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from sas_pipe.programs.program import ProgramInputError


def named_values(msg: Any, field: str, names: Sequence[str], program: str,
                 role: str) -> list[float]:
    """msg.<field> for each of `names`, in that order (float64).

    A name the message does not carry, or a field shorter than its `name` list, is an input
    error naming what is missing (a robot whose joints are named differently needs its own
    program, not silent zeros).
    """
    positions = _positions(tuple(msg.name), tuple(names))
    values = getattr(msg, field)
    if hasattr(values, "tolist"):  # a decoded log's numpy array: one C call, then list speed
        values = values.tolist()
    out = []
    for n, i in zip(names, positions):
        if i is None:
            raise ProgramInputError(program, role, f"no joint {n!r} in the message (it has "
                                    f"{', '.join(msg.name) or 'no names'})")
        if i >= len(values):
            raise ProgramInputError(program, role, f"joint {n!r} has no {field} value "
                                    f"({len(values)} values for {len(msg.name)} names)")
        out.append(float(values[i]))
    return out


@lru_cache(maxsize=256)
def _positions(have: tuple[str, ...], names: tuple[str, ...]) -> tuple[int | None, ...]:
    """Where each of `names` is in a message's name list (None: not there). Remembered: a
    robot's joint messages name the same joints in the same order every time."""
    index = {n: i for i, n in enumerate(have)}
    return tuple(index.get(n) for n in names)
