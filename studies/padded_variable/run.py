"""How often each criterion chooses a space padded with a variable that names the demonstration.

    python studies/padded_variable/run.py [--seeds 4] [--demos 12]

The run of sas_pipe.testing.synthetic.write_padded_run (a progress variable that does not tell
the steps left, a per-demonstration constant "pad", a random walk; each with and without the
pad), selected with the rbf and the linear basis; prints, per basis, how many of seeds x
segments each criterion's rank-1 space is a padded one.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[2])   # the repository root, not this folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--demos", type=int, default=12)
    args = ap.parse_args()

    import polars as pl

    from sas_pipe.engine import EngineConfig
    from sas_pipe.select import SelectConfig, select
    from sas_pipe.testing.synthetic import PADDED, write_padded_run
    from sas_pipe.testing.synthetic import PADDED_SEGMENTS as SEGMENTS

    for basis in ("rbf", "linear"):
        count = {"heldout": 0, "paper": 0, "bic": 0}
        for seed in range(args.seeds):
            with tempfile.TemporaryDirectory() as tmp:
                lib = write_padded_run(Path(tmp), args.demos, seed)
                t = select(tmp, SelectConfig(abstractions=lib, basis=basis, n_rbf=40,
                                             trends=False, bootstrap_draws=0),
                           EngineConfig(progress=False)).selection
            for seg in SEGMENTS:
                for crit in count:
                    top = t.filter((pl.col("segment") == seg) & (pl.col(f"rank_{crit}") == 1))
                    count[crit] += top["abstraction"][0] in PADDED
        n = args.seeds * len(SEGMENTS)
        print(f"{basis}: padded space ranked first in " + ", ".join(
            f"{c} {k}/{n}" for c, k in count.items()))
    # The default decision (heldout, the bootstrap, the equivalent set and the compact choice)
    selected = member = sets = 0
    for seed in range(args.seeds):
        with tempfile.TemporaryDirectory() as tmp:
            lib = write_padded_run(Path(tmp), args.demos, seed)
            t = select(tmp, SelectConfig(abstractions=lib, n_rbf=40, trends=False),
                       EngineConfig(progress=False)).selection
        for seg in SEGMENTS:
            rows = t.filter(pl.col("segment") == seg)
            selected += rows.filter(pl.col("selected"))["abstraction"][0] in PADDED
            eq = rows.filter(pl.col("equivalent"))["abstraction"].to_list()
            member += any(a in PADDED for a in eq)
            sets += len(eq)
    n = args.seeds * len(SEGMENTS)
    print(f"default decision (rbf): padded space selected in {selected}/{n}, in the equivalent "
          f"set in {member}/{n}; mean set size {sets / n:.2f}")


if __name__ == "__main__":
    main()
