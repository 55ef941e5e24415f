"""The project's errors. Each says what was wrong, where, and what to do about it.

The CLI turns any SasPipeError into one line on stderr and a non-zero exit; nothing else
should reach the user as a traceback.
"""

from __future__ import annotations

from collections.abc import Sequence


class SasPipeError(Exception):
    """Root of every error the pipeline reports to the user."""

    exit_code = 1


class ConfigError(SasPipeError):
    """A configuration value is out of range or of the wrong kind."""

    exit_code = 2

    def __init__(self, field: str, value: object, expected: str):
        self.field, self.value, self.expected = field, value, expected
        super().__init__(f"bad config value {field}={value!r}: expected {expected}")


class UnknownNameError(ConfigError):
    """A demonstration, segment or space name that the run does not have."""

    def __init__(self, kind: str, name: str, known: Sequence[str]):
        self.kind, self.name = kind, name
        shown = ", ".join(list(known)[:8]) + (", ..." if len(known) > 8 else "")
        Exception.__init__(self, f"unknown {kind} {name!r}; known: {shown or 'none'}")


class RunDirError(SasPipeError):
    """The run directory is missing, unwritable, or lacks a stage's inputs."""

    def __init__(self, path: object, problem: str, fix: str = ""):
        self.path, self.problem, self.fix = path, problem, fix
        msg = f"{path}: {problem}"
        super().__init__(f"{msg}; {fix}" if fix else msg)


class InputFileError(SasPipeError):
    """An input file (log, table, library) cannot be used."""

    def __init__(self, path: object, problem: str):
        self.path, self.problem = path, problem
        super().__init__(f"{path}: {problem}")


class OutputWriteError(SasPipeError):
    """An output could not be written (full disk, no permission, something in the way).

    Raised by fsutil's atomic writers, which have already removed their temp file, so the
    previous complete output (if any) is untouched.
    """

    def __init__(self, path: object, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"cannot write {path}: {reason}")


# Some items of a batch failed and the others were written (sas_pipe.batch); the same code in
# every stage. 1 is a stage that failed as a whole.
BATCH_FAILED_EXIT = 4


class BatchError(SasPipeError):
    """Some items of a batch failed; the others were processed and written.

    `failures` maps each failed item to its one-line cause; `result` is what the stage
    returns for the items that succeeded (None when none did).
    """

    exit_code = BATCH_FAILED_EXIT

    def __init__(self, stage: str, failures: dict[str, str], result: object = None):
        self.stage, self.failures, self.result = stage, dict(failures), result
        first = next(iter(self.failures.items()), ("?", "?"))
        super().__init__(
            f"{stage}: {len(self.failures)} item(s) failed (first: {first[0]}: {first[1]}); "
            "the others are written; fix the failed ones and run again"
        )

    def lines(self) -> list[str]:
        """One line per failed item, as the CLI prints them: `ITEM: CAUSE`, or the cause alone
        when it starts by naming the item already (an InputFileError's `PATH: problem`)."""
        return [cause if item in cause.split(": ", 1)[0] else f"{item}: {cause}"
                for item, cause in self.failures.items()]
