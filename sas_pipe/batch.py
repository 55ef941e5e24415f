"""The one batch-failure policy every stage follows.

A stage's batch is a list of independent items: record's demonstrations (seeds), featurize's
logs, select's and segment's feature tables, evaluate's rollouts (one fit run from one
segment's start state). Whatever the stage:

1. A failed item does not stop the others (the engine returns an item's SasPipeError as data).
2. Each failed item is one line on stderr, `error: ITEM: CAUSE` (or the cause alone when it
   starts with the item's path).
3. Everything that succeeded is written, atomically, and recorded in RUN/manifest.json, with
   the failed items and their causes under the stage's "failed" key.
4. The stage then exits with code 4 (BATCH_FAILED_EXIT), the same in every stage. Exit 1
   means the stage failed as a whole and wrote nothing (no run directory, an unwritable
   output, a library that does not bind); 2 a bad option; 3 the run is in use; 130 Ctrl-C.
   `sas-pipe run` goes on to the next stage with what was written, and exits 4 at the end.
5. Run again (after fixing the items) and only the failed and missing items are done: each
   stage skips an item whose output is up to date with its input's content digest
   (sas_pipe.digests). select and segment, whose output is one aggregate over every table,
   compute that aggregate again (segment from the per-table chains it keeps).

What counts as a failed item:
- record: a demonstration whose simulation raises, or whose task fails (its log is not
  written). `--keep-failed` asks for failed tasks as data: their logs are kept with
  success=false, and they are not failed items.
- featurize: a log that does not read, fails a chunk's or an attachment's CRC, is a dangling
  link, or has the same content as an earlier log (one demonstration, not two).
- select: a feature table that cannot be used (unreadable, a data page failing its CRC, NaN
  or infinite values, no rows, out of date with its log in RUN/logs/, made from the same log
  as an earlier table, columns or declared ranges that disagree with the majority of the
  tables that bind the library, a demo_id already seen) is left out, and the selection is
  the one over the other tables, exactly: the map runs again without it, so the folds and
  sums are those of a run that never saw it. selection.json says how many demonstrations
  it is over and lists the tables left out with their causes.
  Why not refuse the whole batch, as select did: featurize already leaves out a log that
  cannot be read, and select then (rightly) selects over the tables there are; refusing a
  table that exists but cannot be used, while accepting one that is missing, was two answers
  to one fault. Leaving it out is visible (a line, exit 4, the count in the selection and the
  manifest) and repaired by a re-run, whose selection is byte-identical to a clean run's.
  Refused as a whole (exit 1): no table at all, a library that does not bind, an output that
  cannot be written.
- segment: a table that fails is left out of segments.parquet; `select --segments auto` then
  leaves that table out in its own line (it has no detected segments).
- evaluate: a rollout that fails to run (its start state fails its CRC or does not restore,
  its worker process dies); the table holds the others.

Whatever the stage, an OSError inside an item fails that item, and a worker process that
dies fails the item it ran (sas_pipe.engine), not the batch. No traceback reaches the user:
an error the stage did not expect is one line, exit 1 (sas_pipe.cliutil.reports_errors);
SIGTERM is handled as Ctrl-C, one line, exit 143. RUN/manifest.json is read by one function
(sas_pipe.fsutil.read_manifest): a damaged one is refused in one line by every stage, never
replaced.

From Python the stage raises BatchError after writing; its `result` is what the stage would
have returned, over the items that succeeded (None when none did, and nothing was written).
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
