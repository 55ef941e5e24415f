"""refine's outputs in RUN/refine/: the curves, the refined weights, the summary, the figures.

- `curves.parquet`: one row per (segment, space, start, batch): `episode` (explored episodes
  run before it: samples x starts), `samples` (explored parameter vectors before it),
  `success_rate` and `mean_return` of the policy without noise over the fixed starts, and the
  batch's own explored samples' success rate and best mean return (null after the last).
- `weights.parquet`: every curve's last policy, in fits.parquet's form (basis JSON, motor
  columns, row-major weights, the policy's own basis JSON or null) with `space` and `start`,
  so `load_weights` gives `Fit`s that evaluate's rollout runs.
- `summary.parquet` / `summary.md`: per segment, space and start, the episodes until the
  success rate first reached `threshold` (0.9), the first and last success rate.
- `figures/<segment>.png`: success rate and mean return against episodes, every space, solid
  from the fitted policy, dashed from zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl

from sas_pipe.artifacts.curves import CURVES_FILE, REFINE_DIR, load_curves  # noqa: F401 (re-exported)
from sas_pipe.artifacts.selection import Fit, policy_basis_json, policy_basis_of
from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import atomic_output
from sas_pipe.model.basis import Basis

WEIGHTS_FILE = "weights.parquet"
SUMMARY_FILE = "summary.parquet"
SUMMARY_MD = "summary.md"
FIGURES_DIR = "figures"
THRESHOLD = 0.9

CURVES_SCHEMA = {
    "segment": pl.String, "space": pl.String, "abstraction": pl.String, "motor": pl.String,
    "start": pl.String, "batch": pl.Int64, "samples": pl.Int64, "episode": pl.Int64,
    "success_rate": pl.Float64, "mean_return": pl.Float64, "n_eval": pl.Int64,
    "explore_success_rate": pl.Float64, "explore_best_return": pl.Float64,
    "explore_scale": pl.Float64, "unseen_success_rate": pl.Float64,
    "unseen_mean_return": pl.Float64, "n_unseen": pl.Int64,
}


def curves_frame(rows: list[dict]) -> pl.DataFrame:
    return pl.DataFrame(rows, schema=CURVES_SCHEMA)


def weights_frame(rows: list[tuple[str, str, Fit]]) -> pl.DataFrame:
    """(space, start, fit with the refined w_policy) -> weights.parquet."""
    return pl.DataFrame({
        "segment": [f.segment for _, _, f in rows],
        "space": [s for s, _, _ in rows], "start": [st for _, st, _ in rows],
        "abstraction": [f.abstraction for _, _, f in rows],
        "motor": [f.motor for _, _, f in rows],
        "basis": [f.basis.to_json() for _, _, f in rows],
        "motor_columns": [list(f.motor_columns) for _, _, f in rows],
        "w_policy": [np.asarray(f.w_policy, np.float64).ravel().tolist() for _, _, f in rows],
        "policy_basis": [policy_basis_json(f.policy_basis) for _, _, f in rows],
    }, schema={"segment": pl.String, "space": pl.String, "start": pl.String,
               "abstraction": pl.String, "motor": pl.String, "basis": pl.String,
               "motor_columns": pl.List(pl.String), "w_policy": pl.List(pl.Float64),
               "policy_basis": pl.String})


def load_weights(run_dir: str | Path) -> dict[tuple[str, str, str], Fit]:
    """(segment, space, start) -> the refined policy as a Fit (w_value: zeros, not learned)."""
    path = Path(run_dir) / REFINE_DIR / WEIGHTS_FILE
    if not path.is_file():
        raise RunDirError(run_dir, f"no {REFINE_DIR}/{WEIGHTS_FILE}",
                          "run `sas-pipe refine RUN_DIR` first")
    out = {}
    for r in pl.read_parquet(path).iter_rows(named=True):
        basis = Basis.from_json(r["basis"])
        policy = policy_basis_of(r.get("policy_basis"))    # absent in older files
        cols = tuple(r["motor_columns"])
        w = np.asarray(r["w_policy"], np.float64).reshape(
            (basis if policy is None else policy).n_basis, len(cols))
        out[(r["segment"], r["space"], r["start"])] = Fit(
            r["segment"], r["abstraction"], r["motor"], basis, cols, np.zeros(basis.n_basis), w,
            policy)
    return out


def episodes_to(curve: pl.DataFrame, threshold: float = THRESHOLD) -> int | None:
    """The first `episode` whose success_rate >= threshold (None: never within the budget)."""
    hit = curve.sort("episode").filter(pl.col("success_rate") >= threshold - 1e-12)
    return None if hit.height == 0 else int(hit["episode"][0])


def summary_frame(curves: pl.DataFrame, threshold: float = THRESHOLD) -> pl.DataFrame:
    rows = []
    keys = curves.select("segment", "space", "abstraction", "start").unique(maintain_order=True)
    for seg, space, name, start in keys.iter_rows():
        c = curves.filter((pl.col("segment") == seg) & (pl.col("space") == space)
                          & (pl.col("start") == start)).sort("episode")
        rows.append({"segment": seg, "space": space, "abstraction": name, "start": start,
                     "episodes_to_threshold": episodes_to(c, threshold),
                     "first_success_rate": float(c["success_rate"][0]),
                     "last_success_rate": float(c["success_rate"][-1]),
                     "best_success_rate": float(c["success_rate"].max()),
                     "episodes": int(c["episode"].max())})
    return pl.DataFrame(rows, schema={
        "segment": pl.String, "space": pl.String, "abstraction": pl.String, "start": pl.String,
        "episodes_to_threshold": pl.Int64, "first_success_rate": pl.Float64,
        "last_success_rate": pl.Float64, "best_success_rate": pl.Float64,
        "episodes": pl.Int64})


def markdown_table(summary: pl.DataFrame, threshold: float = THRESHOLD) -> str:
    """Per segment (rows) and space (columns): episodes to >= threshold success from the fitted
    policy / from zero ("-" never within the budget of `episodes`), and the success rates
    first -> last."""
    spaces = list(dict.fromkeys(summary["space"].to_list()))
    head = "| segment | " + " | ".join(spaces) + " |"
    out = [(f"Episodes until >= {100 * threshold:.0f}% success (fitted start / zero start; "
           "'-': not within the budget), success rate first -> last in brackets."), "",
           head, "| --- |" + " --- |" * len(spaces)]
    for seg in dict.fromkeys(summary["segment"].to_list()):
        cells = []
        for sp in spaces:
            part = summary.filter((pl.col("segment") == seg) & (pl.col("space") == sp))
            if part.height == 0:
                cells.append("n/a")
                continue
            name = part["abstraction"][0]
            bits = []
            for st in ("fitted", "zero"):
                r = part.filter(pl.col("start") == st)
                if r.height:
                    e = r["episodes_to_threshold"][0]
                    bits.append(f"{'-' if e is None else e} "
                                f"({r['first_success_rate'][0]:.1f}->"
                                f"{r['last_success_rate'][0]:.1f})")
            cells.append(f"{name}: " + " / ".join(bits))
        out.append(f"| {seg} | " + " | ".join(cells) + " |")
    budget = int(summary["episodes"].max()) if summary.height else 0
    out += ["", f"Budget: {budget} explored episodes per curve."]
    return "\n".join(out) + "\n"


def write_figures(curves: pl.DataFrame, out_dir: Path) -> list[Path]:
    """One PNG per segment: success rate and mean return against explored episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for seg in dict.fromkeys(curves["segment"].to_list()):
        c = curves.filter(pl.col("segment") == seg)
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
        spaces = list(dict.fromkeys(c["space"].to_list()))
        colours = plt.get_cmap("tab10")
        for i, sp in enumerate(spaces):
            for st, style in (("fitted", "-"), ("zero", "--")):
                k = c.filter((pl.col("space") == sp) & (pl.col("start") == st)).sort("episode")
                if k.height == 0:
                    continue
                label = f"{sp} ({k['abstraction'][0]}), {st}"
                ax1.plot(k["episode"], k["success_rate"], style, color=colours(i),
                         marker="o", ms=3, label=label)
                ax2.plot(k["episode"], k["mean_return"], style, color=colours(i), marker="o",
                         ms=3)
        ax1.axhline(THRESHOLD, color="grey", lw=0.5)
        ax1.set(title=f"{seg}: success rate", xlabel="explored episodes", ylim=(-0.05, 1.05))
        ax2.set(title=f"{seg}: mean return", xlabel="explored episodes")
        ax1.legend(fontsize=6, loc="best")
        fig.tight_layout()
        target = out_dir / FIGURES_DIR / f"{seg}.png"
        with atomic_output(target) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
        paths.append(target)
    return paths


