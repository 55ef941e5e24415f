"""A small selection in select's output layout (docs/select.md), computed here from the tables.

Independent of select's fitting on purpose: the report must draw whatever select wrote, so
these tests fix the numbers themselves; the decision (rank, equivalent set, selected, verdict)
is select's own `decide_segment`, so no second definition of the decision exists to drift.
Fits are plain least squares in select's own `Basis` (so `load_fits` evaluates them), the
error is the paper's w^T A w - 2 w.b with A = Phi^T Phi and b = Phi^T R (R the undiscounted
return to go), trends are that error on every prefix; the learning curve is the same decision
on the first demonstration, then on both.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe import constants as C
from sas_pipe.artifacts.selection import (
    CURVE_FILE,
    FITS_FILE,
    SELECTION_FILE,
    SUMMARY_FILE,
    TRENDS_FILE,
    Fit,
    fits_frame,
)
from sas_pipe.model.basis import Basis
from sas_pipe.model.config import CRITERION_COLUMNS, SelectConfig
from sas_pipe.robot.spangle import constants as SC
from sas_pipe.select.decide import decide_segment
from sas_pipe.select.stage import selection_frame

# name -> (sensor columns, motor program)
SPACES: dict[str, tuple[tuple[str, ...], str]] = {
    "DoorBlob": (tuple(f"s.blob.door.{p}" for p in "hwxy"), "navigation"),
    "HandleBlob": (tuple(f"s.blob.handle.{p}" for p in "hwxy"), "navigation"),
    "Arm": (tuple(f"s.arm.q{i}" for i in range(4)), "arm"),
    "HandleBlob@arm": (tuple(f"s.blob.handle.{p}" for p in "hwxy"), "arm"),
}
# the paper's motor programs (select's default): the command levels m join the state, their
# changes a per step are the actions
LEVELS = {"navigation": ("m.navigation.speed", "m.navigation.turn"),
          "arm": ("m.arm.q0", "m.arm.q1", "m.arm.q2", "m.arm.wrist", "m.arm.gripper")}
MOTORS = {k: tuple("a." + c[2:] for c in v) for k, v in LEVELS.items()}
N_RBF = 16


def _returns(n: int) -> np.ndarray:
    r = np.full(n, -1.0)
    r[-1] += 1000.0
    return np.cumsum(r[::-1])[::-1]


def _error(phi: np.ndarray, ret: np.ndarray) -> float:
    A = phi.T @ phi + 1e-6 * np.eye(phi.shape[1])
    b = phi.T @ ret
    w = np.linalg.solve(A, b)
    return float(w @ A @ w - 2 * w @ b)


def _fit_rows(parts_of: dict[str, list[pl.DataFrame]], ranges: dict, active: dict,
              cfg: SelectConfig, criterion: str, fits: list | None = None,
              trends: list | None = None) -> list[dict]:
    """The selection rows of every segment of SC.SEGMENTS over the demonstrations' rows
    `parts_of[segment]`; the fits and trends go to `fits` and `trends` when given."""
    rows = []
    for k, seg in enumerate(SC.SEGMENTS):
        parts = parts_of[seg]
        seg_rows = []
        for name, (sensors, motor) in SPACES.items():
            cols = sensors + LEVELS[motor]
            basis = Basis.rbf(cols, ranges, n_rbf=N_RBF)
            phis = [basis.dense(p.select(cols).cast(pl.Float64).to_numpy()) for p in parts]
            rets = [_returns(p.height) for p in parts]
            phi, ret = np.vstack(phis), np.concatenate(rets)
            acts = np.vstack([p.select(MOTORS[motor]).to_numpy() for p in parts])
            w_pi = np.linalg.lstsq(phi, acts, rcond=None)[0]
            w_v = np.linalg.lstsq(phi, ret, rcond=None)[0]
            e = _error(phi, ret)
            resid = float(((phi @ w_pi - acts) ** 2).sum())
            resid_v = float(((phi @ w_v - ret) ** 2).sum())
            n = len(ret)
            rank_a = int(np.linalg.matrix_rank(phi))
            seg_rows.append({
                "segment": seg, "segment_index": k, "abstraction": name, "motor": motor,
                "n_basis": basis.n_basis, "n_state": len(cols), "n_demos": len(parts),
                "n_samples": n, "e_value": e, "e_policy": resid,
                "bic": n * np.log(max(e + ret @ ret, 1e-12) / n) + basis.n_basis * np.log(n),
                "heldout": e * 1.1, "rss_value": resid_v, "eligible": motor in active[seg],
                # the effective degrees of freedom of a least-squares fit: its rank
                "edf_value": float(rank_a), "rank_A": rank_a,
                "singular": rank_a < basis.n_basis,
                **{f"win_rate_{c}": float("nan") for c in CRITERION_COLUMNS},
                "flags": []})
            if fits is not None:
                fits.append(Fit(seg, name, motor, basis, MOTORS[motor], w_v, w_pi))
            if trends is not None:
                longest = max(p.height for p in parts)
                for step in range(longest):
                    pre = [(ph[: step + 1], rt[: step + 1]) for ph, rt in zip(phis, rets)]
                    trends.append({"segment": seg, "abstraction": name, "step": step,
                                   "error": _error(np.vstack([a for a, _ in pre]),
                                                   np.concatenate([b for _, b in pre])),
                                   "n_samples": sum(len(b) for _, b in pre)})
        # Decided by select's own rule (the numbers are this module's, the decision select's),
        # so the report is tested on exactly the decision columns select writes.
        decide_segment(seg_rows, cfg, criterion, None, len(parts))
        rows += seg_rows
    return rows


def write_selection(run_dir: Path, *, criterion: str = "paper",
                    motors_active: dict[str, tuple[str, ...]] | None = None) -> pl.DataFrame:
    """Fit every space of SPACES in every segment of the run's tables; write RUN/selection/:
    selection.parquet, fits, trends, selection.json (with its verdicts) and curve.parquet (the
    decision on the first demonstration, then on all).

    motors_active: segment -> motor programs counted active (default: navigation in approach,
    push and traverse, arm elsewhere), so eligibility is known to the tests.
    """
    tables = sorted((run_dir / C.FEATURES_DIR).glob("*.parquet"))
    frames = [pl.read_parquet(p) for p in tables]
    ranges = {k: tuple(v) for k, v in json.loads(
        pl.read_parquet_metadata(tables[0])[C.RANGES_METADATA_KEY]).items()}
    active = motors_active or {s: ("navigation",) if s in ("approach", "push", "traverse")
                               else ("arm",) for s in SC.SEGMENTS}
    cfg = SelectConfig(criterion=criterion, bootstrap_draws=0)
    parts_of = {}
    for seg in SC.SEGMENTS:
        parts = [f.filter(pl.col("segment") == seg).sort("step") for f in frames]
        parts_of[seg] = [p for p in parts if p.height]
    fits, trends = [], []
    rows = _fit_rows(parts_of, ranges, active, cfg, criterion, fits, trends)
    curve = []
    for k in range(1, len(frames) + 1):
        rung = rows if k == len(frames) else _fit_rows(
            {s: p[:k] for s, p in parts_of.items()}, ranges, active, cfg, criterion)
        for seg in SC.SEGMENTS:
            seg_rows = [r for r in rung if r["segment"] == seg]
            size = sum(r["equivalent"] for r in seg_rows)
            curve += [{"segment": seg, "segment_index": r["segment_index"], "n_folds": k,
                       "n_demos": k, "abstraction": r["abstraction"], "eligible": r["eligible"],
                       "p_best": r["p_best"], "equivalent": r["equivalent"],
                       "selected": r["selected"], "verdict": r["verdict"], "set_size": size}
                      for r in seg_rows]
    for r in rows:
        r["flags"] = ",".join(r["flags"])
    table = selection_frame(rows)
    out = run_dir / C.SELECTION_DIR
    out.mkdir(parents=True, exist_ok=True)
    pl.DataFrame(trends).write_parquet(out / TRENDS_FILE)
    fits_frame(fits).write_parquet(out / FITS_FILE)
    pl.DataFrame(curve).write_parquet(out / CURVE_FILE)
    chosen = {r["segment"]: r["abstraction"] for r in table.iter_rows(named=True)
              if r["selected"]}
    verdicts = {seg: {"verdict": next(r["verdict"] for r in rows if r["segment"] == seg),
                      "equivalent": [r["abstraction"] for r in rows
                                     if r["segment"] == seg and r["equivalent"]],
                      "selected": chosen.get(seg), "n_demos": len(parts_of[seg]),
                      "n_folds": len(frames), "more_demos": None}
                for seg in SC.SEGMENTS}
    # keys sorted, as select writes it (fsutil.write_json_atomic): not in skill order
    (out / SUMMARY_FILE).write_text(json.dumps({
        "chosen": chosen, "verdicts": verdicts, "criterion": criterion,
        "n_demos": len(frames), "heldout_folds": len(frames),
        "config": {"bootstrap_draws": 0}, "files": [p.name for p in tables]}, sort_keys=True))
    table.write_parquet(out / SELECTION_FILE)
    return table
