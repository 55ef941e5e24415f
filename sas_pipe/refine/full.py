"""The `full` space: every sensor feature of the library plus a motor program's features.

The paper's baseline for learning "directly in the robot's sensor and motor spaces". It is
built as one more abstraction of the library (its sensors: every sensor column any library
abstraction reads, in table order; its motor: the segment's chosen space's program) and fitted
by select's own code: `build_plan` (the same state, actions and basis rule as every other
space: ~n_rbf RBFs shared by its variables, so with ~45 variables 4 per variable),
`reduce_demos` (the Fig. 2 statistics summed over the same training tables, in the same folds)
and `solve` with the policy ridge chosen by the held-out action error (`fit_solution`), so
its fitted policy is what select would have written had the library held it.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

from threadpoolctl import threadpool_limits

from sas_pipe.artifacts.features import read_spec
from sas_pipe.artifacts.selection import Fit
from sas_pipe.engine import Engine, EngineConfig
from sas_pipe.errors import RunDirError
from sas_pipe.fitting.mapreduce import build_plan, fit_solution, reduce_demos
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.phases import PhaseLevel
from sas_pipe.programs.library import load_library

FULL_PREFIX = "full@"


def full_name(motor: str) -> str:
    return f"{FULL_PREFIX}{motor}"


def library_sensor_columns(table: Path, abstractions: Path | None) -> list[str]:
    """Every sensor column some abstraction of the library reads, in the table's order."""
    spec = read_spec(table)
    used = {c for r in load_library(abstractions).resolve(spec.names) for c in r.sensor_columns}
    return [c for c in spec.names if c in used]


def full_library_text(sensors: list[str], motors: list[str]) -> str:
    """A library TOML of one full space per motor program."""
    out = []
    for m in motors:
        out += ["[[abstraction]]", f"name = {json.dumps(full_name(m))}",
                f"sensors = {json.dumps(sensors)}", f"motor = {json.dumps(m)}", ""]
    return "\n".join(out)


def fit_full(paths: list[Path], scfg: SelectConfig, segment_motor: dict[str, str],
             engine: EngineConfig | Engine, sensors: list[str] | None = None,
             phases: PhaseLevel | None = None) -> dict[str, Fit]:
    """segment -> the full space's fit with that segment's motor program (`segment_motor`),
    from the training tables `paths` under the selection's config `scfg`. `sensors`: the
    space's sensor columns (default: every one the library reads; the tests give one
    abstraction's, whose fit must then be select's)."""
    if not paths:
        raise RunDirError("", "the selection lists no feature tables", "run select again")
    motors = sorted(set(segment_motor.values()))
    if sensors is None:
        sensors = library_sensor_columns(paths[0], scfg.abstractions)
    with tempfile.TemporaryDirectory(prefix="sas-pipe-full-") as tmp:
        lib = Path(tmp) / "full.toml"
        lib.write_text(full_library_text(sensors, motors))
        # trends are not needed; the library is the full spaces alone
        cfg = dataclasses.replace(scfg, abstractions=lib, trends=False)
        plan = build_plan(paths, cfg)
    if phases is not None:   # the selection's phase level: its skills are the segments
        plan = dataclasses.replace(plan, phases=phases)
    red = reduce_demos(paths, plan, cfg, engine)
    by_name = {a.name: a for a in plan.abstractions}
    out: dict[str, Fit] = {}
    with threadpool_limits(limits=1, user_api="blas"):   # as select's solves
        for segment, motor in segment_motor.items():
            a = by_name[full_name(motor)]
            key = (segment, a.name)
            folds = [f.get(key, a.zero_stats()) for f in red.folds]
            total = a.zero_stats()      # shaped for the policy's own basis, if it has one
            for s in folds:
                total.add(s)
            if total.n == 0:
                continue
            _, _, _, sol = fit_solution(folds, total, cfg, with_rank=False)
            out[segment] = Fit(segment, a.name, a.motor, a.basis.with_support(sol.support),
                               a.motor_columns, sol.w, sol.w_pi,
                               None if a.policy_basis is None
                               else a.policy_basis.with_support(sol.policy_support))
    return out
