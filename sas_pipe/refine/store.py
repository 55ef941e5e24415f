"""Completed rounds on disk: RUN/refine/parts/<segment>__<space>__<start>/round_NNNN.npz.

Each file is written atomically once its round is complete, with the curve's digest inside; a
file with another digest (other settings, other starts, other code) is stale and is run again.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from sas_pipe.fsutil import remove_stale_temps, write_bytes_atomic
from sas_pipe.refine.loop import CurveSpec, Round, RoundStore

PARTS_DIR = "parts"


class FileRoundStore(RoundStore):
    def __init__(self, out_dir: Path):
        super().__init__()
        self.root = Path(out_dir) / PARTS_DIR

    def curve_dir(self, spec: CurveSpec) -> Path:
        return self.root / "__".join(spec.key)

    def path(self, spec: CurveSpec, index: int) -> Path:
        return self.curve_dir(spec) / f"round_{index:04d}.npz"

    def load(self, spec: CurveSpec, index: int) -> Round | None:
        path = self.path(spec, index)
        if index == 0:
            remove_stale_temps(path.parent)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["digest"]) != spec.digest:
                    return None
                unseen = ((z["unseen_success"], z["unseen_return"]) if "unseen_success" in z
                          else ())      # rounds stored before --unseen have none
                return Round(int(z["index"]), z["theta"], z["eval_success"], z["eval_return"],
                             z["params"], z["returns"], z["success"], z["weights"],
                             float(z["eval_weight"]), *unseen)
        except (OSError, ValueError, KeyError):
            return None     # unreadable: run the round again

    def save(self, spec: CurveSpec, rnd: Round) -> None:
        buf = io.BytesIO()
        np.savez(buf, digest=np.array(spec.digest), index=np.array(rnd.index),
                 theta=rnd.theta, eval_success=rnd.eval_success, eval_return=rnd.eval_return,
                 params=rnd.params, weights=rnd.weights, success=rnd.success,
                 returns=rnd.returns, eval_weight=np.array(rnd.eval_weight),
                 unseen_success=rnd.unseen_success, unseen_return=rnd.unseen_return)
        write_bytes_atomic(self.path(spec, rnd.index), buf.getvalue())
