"""The one batch-failure policy every stage follows.

A stage's batch is a list of independent items: record's demonstrations (seeds), featurize's
logs, select's and segment's feature tables, evaluate's rollouts (one fit run from one
segment's start state). Whatever the stage:

1. A failed item does not stop the others (the engine returns an item's SasPipeError as data).
2. Each failed item is one line, `error: ITEM: CAUSE`, on stderr.
3. Everything that succeeded is written, atomically, and recorded in RUN/manifest.json, with the
   failed items and their causes under the stage's "failed" key.
4. The stage then exits with BATCH_FAILED_EXIT (4) -- the same code in every stage, and not
   1, which means the stage as a whole failed and wrote nothing (no run directory, an
   unwritable output, a library that does not bind).
5. Run again (after fixing the items) and only the failed and missing items are done: each
   stage skips an item whose output is up to date with its input's content digest
   (sas_pipe.digests). select and segment, whose output is one aggregate over every table,
   compute that aggregate again (from the per-table results segment keeps).

From Python the stage raises BatchError after writing; its `result` is what the stage would
have returned, over the items that succeeded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

from sas_pipe.engine import Outcome
from sas_pipe.errors import BATCH_FAILED_EXIT, BatchError

__all__ = ["BATCH_FAILED_EXIT", "Batch", "BatchError"]

T = TypeVar("T")


def one_line(cause: str | None) -> str:
    """An item's cause as one line (its first; the engine keeps only the error's text)."""
    text = (cause or "").strip()
    return text.splitlines()[0] if text else "failed (no message)"


@dataclass
class Batch:
    """The failed items of one stage's batch, collected while it runs, in item order."""

    stage: str
    failures: dict[str, str] = field(default_factory=dict)

    def fail(self, item: str, cause: str | None) -> None:
        self.failures[item] = one_line(cause)

    def result(self, item: str, outcome: Outcome) -> Any | None:
        """The item's result, or None after recording its failure."""
        if outcome.ok:
            return outcome.result
        self.fail(item, outcome.error)
        return None

    def __len__(self) -> int:
        return len(self.failures)

    def __bool__(self) -> bool:
        return bool(self.failures)

    def error(self) -> BatchError:
        """The batch's failures as an error with no result: nothing was written."""
        return BatchError(self.stage, self.failures)

    def finish(self, result: T) -> T:
        """Return `result` if nothing failed; else raise BatchError carrying it. Call after
        the outputs and the manifest are written."""
        if self.failures:
            raise BatchError(self.stage, self.failures, result)
        return result
