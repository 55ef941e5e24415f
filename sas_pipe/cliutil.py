"""Pieces every stage's click command shares: engine and verbosity options, error handling."""

from __future__ import annotations

import dataclasses
import functools
import os
import signal
import sys
import threading
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import click

from sas_pipe.engine import ENGINES, EngineConfig, usable_cores
from sas_pipe.errors import BatchError, SasPipeError
from sas_pipe.settings import StageSettings, default_of, field_types, unwrap_optional

T = TypeVar("T")

QUIET, NORMAL, VERBOSE = -1, 0, 1
_OUTPUT_KEY = "sas_pipe.output"


@dataclass(frozen=True)
class Output:
    """What a command prints at its verbosity (-q / -v). Errors are not this object's: they are
    always printed (stderr, one line each), whatever the verbosity."""

    level: int = NORMAL

    @property
    def progress(self) -> bool:
        """A progress bar on stderr: on a terminal, unless -q."""
        return self.level >= NORMAL and sys.stderr.isatty()

    def summary(self, line: str, err: bool = False) -> None:
        """A summary line (what the stage did, where it wrote): silenced by -q."""
        if self.level >= NORMAL:
            click.echo(line, err=err)

    def items(self, lines: Iterable[str]) -> None:
        """One line per item (a demonstration, log, table, rollout...): printed with -v only."""
        if self.level >= VERBOSE:
            for line in lines:
                click.echo(line)


def output_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add -q/--quiet and -v/--verbose; the command receives `out: Output`. With engine_options
    (in either order) -q also turns the progress bar off."""

    @click.option("--quiet", "-q", is_flag=True,
                  help="Print only errors: no progress bar, no summary lines.")
    @click.option("--verbose", "-v", is_flag=True,
                  help="Also print one line per item (demonstration, log, table, rollout).")
    @functools.wraps(f)
    def wrapper(*args: Any, quiet: bool, verbose: bool, **kwargs: Any) -> Any:
        if quiet and verbose:
            fail("--quiet and --verbose together: give one of them", 2)
        out = Output(QUIET if quiet else VERBOSE if verbose else NORMAL)
        ctx = click.get_current_context(silent=True)
        if ctx is not None:
            ctx.meta[_OUTPUT_KEY] = out
        if isinstance(kwargs.get("engine"), EngineConfig):   # engine_options ran first
            kwargs["engine"] = dataclasses.replace(kwargs["engine"], progress=out.progress)
        return f(*args, out=out, **kwargs)

    return wrapper


def engine_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add --workers, --engine and --ray-address; the command receives `engine: EngineConfig`."""

    @click.option("--workers", "-w", type=int, default=None,
                  help="Parallel workers (processes, or Ray tasks in flight); 1 runs in this "
                       "process. [default: one per core this process may use "
                       f"({usable_cores()} here), fewer where the available memory does not "
                       "hold that many of the stage's workers]")
    @click.option("--engine", type=click.Choice(ENGINES), default="local", show_default=True,
                  help="local: a process pool on this machine; ray: Ray tasks.")
    @click.option("--ray-address", default=None,
                  help="Ray cluster address for --engine ray (default: a local instance).")
    @functools.wraps(f)
    def wrapper(*args: Any, workers: int | None, engine: str, ray_address: str | None,
                **kwargs: Any) -> Any:
        if workers is not None and workers < 1:
            fail(f"--workers must be >= 1, got {workers}", 2)
        ctx = click.get_current_context(silent=True)
        out = ctx.meta.get(_OUTPUT_KEY, Output()) if ctx is not None else Output()
        try:
            cfg = EngineConfig(workers=workers, engine=engine, ray_address=ray_address,
                               progress=out.progress)
        except SasPipeError as exc:  # e.g. --engine ray without Ray installed
            fail(str(exc), getattr(exc, "exit_code", 1))
        return f(*args, engine=cfg, **kwargs)

    return wrapper


def config_options(cls: type[StageSettings], *, skip: tuple[str, ...] = ()
                   ) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """One option per field of the stage's config `cls` (sas_pipe.settings), generated from
    the dataclass: --field-name (or the field's `option`, with its `aliases`), its help and
    the dataclass's default in the help text (the option itself defaults to unset, so a
    --config file's value stands unless the option is given); booleans as --x/--no-x. Plus
    `--config FILE.toml|KEY=VALUE` (repeatable). The command receives `cfg`, built as:
    the dataclass defaults < --config files and KEY=VALUE in order < the options given."""

    kinds = field_types(cls)
    chosen = [f for f in dataclasses.fields(cls)
              if f.name not in skip and f.metadata.get("cli", True)]

    def option_for(f: dataclasses.Field) -> Callable[[Callable[..., Any]], Any]:
        base, _ = unwrap_optional(kinds[f.name])
        origin = typing.get_origin(base)
        name = f.metadata.get("option") or "--" + f.name.replace("_", "-")
        default = default_of(f)
        shown = "" if default is None or default in ({}, ()) else f" [default: {_text(default)}]"
        help_ = (f.metadata.get("help") or "") + shown
        aliases = tuple(f.metadata.get("aliases") or ())
        if base is bool:
            return click.option(f"{name}/--no-{name[2:]}", f.name, default=None, help=help_)
        if f.metadata.get("choices"):
            kind: Any = click.Choice(f.metadata["choices"])
        elif base is int:
            kind = int
        elif base is float:
            kind = float
        elif base is Path:
            kind = click.Path(path_type=Path)
        else:
            kind = str
        if origin in (Mapping, dict):
            return click.option(name, *aliases, f.name, multiple=True, default=(),
                                metavar="KEY=VALUE", help=help_ + " Repeatable.")
        if origin is tuple and f.metadata.get("multiple"):   # --logs A --logs B
            return click.option(name, *aliases, f.name, type=kind, multiple=True, default=(),
                                help=help_ + " Repeatable.")
        metavar = "A,B,..." if origin is tuple else None
        return click.option(name, *aliases, f.name, type=kind, default=None, metavar=metavar,
                            help=help_)

    def decorate(f: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(f)
        def wrapper(*args: Any, config: tuple[str, ...], **kwargs: Any) -> Any:
            explicit: dict[str, Any] = {}
            for fld in chosen:
                value = kwargs.pop(fld.name)
                origin = typing.get_origin(unwrap_optional(kinds[fld.name])[0])
                if isinstance(value, tuple) and origin in (Mapping, dict):
                    value = _pairs(fld.name, value) if value else None
                elif isinstance(value, tuple) and not value:   # a repeatable option not given
                    value = None
                explicit[fld.name] = value
            try:
                cfg = cls.load(config, **explicit)
            except SasPipeError as exc:   # a bad setting or config file: exit 2, as a bad option
                fail(str(exc).splitlines()[0], 2)
            return f(*args, cfg=cfg, **kwargs)

        wrapped: Callable[..., Any] = wrapper
        for fld in reversed(chosen):
            wrapped = option_for(fld)(wrapped)
        return click.option(
            "--config", "-c", "config", multiple=True, metavar="FILE.toml|KEY=VALUE",
            help=f"Settings from a TOML file of {cls.__name__}'s fields (top level or a "
                 f"[{cls.SECTION}] table), or one KEY=VALUE; repeatable, applied in order, "
                 "options given by name win.")(wrapped)

    return decorate


def _text(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def _pairs(name: str, values: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for pair in values:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            fail(f"bad config value {name}={pair!r}: expected KEY=VALUE", 2)
        out[key.strip()] = value.strip()
    return out


def fail(message: str, code: int = 1) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the stage is, so it unwinds as after Ctrl-C: temp files removed,
    the pool shut down, the lock released, one line (it used to end with exit 143 and no
    line)."""


TERMINATED_EXIT = 128 + signal.SIGTERM   # 143, the shell's code for a process ended by TERM
DEBUG_ENV = "SAS_PIPE_DEBUG"             # set: an unexpected error shows its traceback


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


def reports_errors(f: Callable[..., Any]) -> Callable[..., Any]:
    """Turn SasPipeError into one line on stderr and a non-zero exit; Ctrl-C and SIGTERM into
    a resume hint; an OSError the stage did not expect into one line naming the path (exit
    1), and any other unexpected error into one line (exit 1; SAS_PIPE_DEBUG=1 shows the
    traceback): no traceback reaches the user."""

    @functools.wraps(f)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _terminate)
        try:
            return f(*args, **kwargs)
        except BatchError as exc:   # the batch policy (sas_pipe.batch): a line per failed item
            for line in exc.lines():
                click.echo(f"error: {line}", err=True)
            sys.exit(exc.exit_code)
        except SasPipeError as exc:
            fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__,
                 getattr(exc, "exit_code", 1))
        except Terminated:
            fail("terminated (SIGTERM); run the same command again to finish what is "
                 "missing", TERMINATED_EXIT)
        except KeyboardInterrupt:
            fail("interrupted; run the same command again to finish what is missing", 130)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or _one_line(exc)}", 1)
        except Exception as exc:
            if os.environ.get(DEBUG_ENV):
                raise
            fail(f"unexpected error ({_one_line(exc)}); nothing more was written; run again "
                 f"with {DEBUG_ENV}=1 for the traceback and report it", 1)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapper


def batch_result(stage: Callable[..., T], *args: Any, **kwargs: Any) -> tuple[T, BatchError | None]:
    """Call a stage; on BatchError with a partial result return (that result, the error), so
    the command prints what was done before `end_batch` reports the failures and exits."""
    try:
        return stage(*args, **kwargs), None
    except BatchError as exc:
        if exc.result is None:
            raise
        return exc.result, exc  # type: ignore[return-value]


def end_batch(failed: BatchError | None) -> None:
    """Re-raise a batch's failures (inside `reports_errors`: one line each, exit 4)."""
    if failed is not None:
        raise failed


def name_list(value: str | None, option: str = "") -> list[str] | None:
    """A comma-separated list; None when the option was not given. Given but naming nothing
    (`--segments ,`) is an error: it used to mean "all"."""
    if value is None:
        return None
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise click.BadParameter(f"{value!r} names nothing; leave the option out for the default",
                                 param_hint=option)
    return names
