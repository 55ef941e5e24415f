"""One config style for every stage: a frozen dataclass whose fields carry their help text.

A stage's config is a frozen dataclass deriving from `StageSettings`, each field declared with
`setting(default, help)` (units in the field's name where it has units; the value checked in
the dataclass's `__post_init__`). From that one declaration come:

- the command line: one option per field, its default shown from the dataclass and never
  written again (`sas_pipe.cliutil.config_options`);
- `--config FILE.toml`: a TOML file of the stage's fields (top level, or a table named after
  the stage so that one file can hold several stages' settings); `--config KEY=VALUE` on top;
- `to_dict()` (JSON-ready: paths as strings, tuples as lists), the form manifests record.

Values from TOML or KEY=VALUE text are converted by the field's annotation; an unknown key or
a value of the wrong kind is one ConfigError line naming the key and what it takes.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import field, fields
from pathlib import Path
from typing import Any

from sas_pipe.errors import ConfigError, InputFileError

_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


def setting(default: Any = dataclasses.MISSING, help: str = "", *,
            default_factory: Any = dataclasses.MISSING, option: str | None = None,
            aliases: tuple[str, ...] = (), choices: Iterable[str] | None = None,
            multiple: bool = False, cli: bool = True, **extra: Any) -> Any:
    """A config field: its default, its help text (one sentence or two, with units) and how the
    command line shows it.

    option: the option's name (default: --field-name); aliases: older spellings kept working;
    choices: the allowed strings (shown in the help, checked by click); multiple: a tuple
    field given as a repeatable option (--logs A --logs B) instead of A,B; cli: False for a field
    the command line cannot express (none yet); extra: more metadata (record's lo/hi bounds).
    """
    meta = {"help": help, "option": option, "aliases": tuple(aliases),
            "choices": tuple(choices) if choices is not None else None, "multiple": multiple,
            "cli": cli, **extra}
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def field_types(cls: type) -> dict[str, Any]:
    """Field name -> resolved annotation (configs use `from __future__ import annotations`)."""
    return typing.get_type_hints(cls)


def unwrap_optional(kind: Any) -> tuple[Any, bool]:
    """(T, True) for `T | None`, (kind, False) otherwise."""
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(kind)) == 2:
            return args[0], True
    return kind, False


def describe_type(kind: Any) -> str:
    base, optional = unwrap_optional(kind)
    origin = typing.get_origin(base)
    if base is bool:
        text = "true or false"
    elif base is int:
        text = "a whole number"
    elif base is float:
        text = "a number"
    elif base is Path:
        text = "a path"
    elif origin is tuple:
        inner = describe_type(typing.get_args(base)[0]).removeprefix("a ")
        text = f"a comma-separated list of {inner}s"
    elif origin is Mapping or origin is dict:
        text = "a table of NAME = VALUE"
    else:
        text = "a string"
    return text + (" (or none)" if optional else "")


def convert(name: str, kind: Any, value: Any) -> Any:
    """`value` (TOML-typed, or text from KEY=VALUE / the command line) as the field's type."""
    base, optional = unwrap_optional(kind)
    if optional and (value is None or (isinstance(value, str)
                                       and value.strip().lower() in ("none", "null", ""))):
        return None
    origin = typing.get_origin(base)
    bad = ConfigError(name, value, describe_type(kind))
    if base is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
            return value.strip().lower() in _TRUE
        raise bad
    if base is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                raise bad from None
        raise bad
    if base is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                out = float(value.strip())
            except ValueError:
                raise bad from None
            if math.isnan(out):
                raise bad
            return out
        raise bad
    if base is Path:
        if isinstance(value, (str, Path)) and str(value):
            return Path(value)
        raise bad
    if origin is tuple:
        item = typing.get_args(base)[0]
        if isinstance(value, str):
            value = [v for v in (p.strip() for p in value.split(",")) if v]
        if not isinstance(value, (list, tuple)):
            raise bad
        return tuple(convert(name, item, v) for v in value)
    if origin is Mapping or origin is dict:
        if isinstance(value, Mapping) and all(isinstance(v, str) for v in value.values()):
            return dict(value)
        raise bad
    if isinstance(value, str):
        return value
    raise bad


class StageSettings:
    """The shared behaviour of every stage's frozen config dataclass (see the module doc)."""

    #: the TOML table name that may hold this stage's fields ([record], [select], ...)
    SECTION: typing.ClassVar[str] = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: paths as strings, tuples as lists."""
        def plain(v: Any) -> Any:
            if isinstance(v, Path):
                return str(v)
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            if isinstance(v, Mapping):
                return {k: plain(x) for k, x in v.items()}
            return v
        return {f.name: plain(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    def replace(self, **changes: Any) -> typing.Self:
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "") -> dict[str, Any]:
        """Check and convert a mapping of field values (TOML, KEY=VALUE); returns the changes.

        Dotted keys set one entry of a table field (`topics.camera=/x`)."""
        kinds = field_types(cls)
        known = cls.field_names()
        out: dict[str, Any] = {}
        for key, value in values.items():
            name, _, sub = str(key).replace("-", "_").partition(".")
            if name not in known:
                raise ConfigError(f"{where}{key}", value,
                                  f"one of the known keys ({', '.join(sorted(known))})")
            if sub:
                base = unwrap_optional(kinds[name])[0]
                if typing.get_origin(base) not in (Mapping, dict):
                    raise ConfigError(f"{where}{key}", value, f"{name} without '.{sub}'")
                out.setdefault(name, {})[sub] = value
                continue
            out[name] = value
        return {k: convert(f"{where}{k}", kinds[k], v) for k, v in out.items()}

    @classmethod
    def read_toml(cls, path: str | Path) -> dict[str, Any]:
        """The stage's fields in a TOML file: its [SECTION] table if it has one (other stages'
        tables may share the file), else its top level. Relative paths are from the file's
        folder. Returns the converted changes."""
        path = Path(path)
        try:
            doc = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise InputFileError(path, "config file not found") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputFileError(path, f"cannot read the config ({reason})") from None
        section = doc.get(cls.SECTION, doc) if cls.SECTION else doc
        if not isinstance(section, dict):
            raise InputFileError(path, f"[{cls.SECTION}] must be a table")
        if section is doc:   # no [SECTION] table: the top level, less other stages' tables
            known = set(cls.field_names())
            section = {k: v for k, v in doc.items() if k in known or not isinstance(v, dict)}
        changes = cls.from_mapping(section, f"{path.name}: ")
        kinds = field_types(cls)
        for name, value in changes.items():
            if unwrap_optional(kinds[name])[0] is Path and value is not None:
                changes[name] = (path.parent / value).resolve()
        return changes

    @classmethod
    def load(cls, sources: Iterable[str] = (), **explicit: Any) -> typing.Self:
        """A config from `--config` values, then explicit settings on top.

        sources: TOML file paths and KEY=VALUE overrides, in the order given (a value with '='
        that is not an existing file is an override); explicit: field values (None: unset)."""
        changes: dict[str, Any] = {}
        for src in sources:
            key, sep, text = src.partition("=")
            if sep and not Path(src).is_file():
                changes.update(_merge(changes, cls.from_mapping({key.strip(): text.strip()})))
            elif src.endswith(".toml") or Path(src).is_file():
                changes.update(_merge(changes, cls.read_toml(src)))
            else:
                raise ConfigError("--config", src, "a .toml file or KEY=VALUE")
        given = {k: v for k, v in explicit.items() if v is not None}
        changes.update(_merge(changes, cls.from_mapping(given)))
        return cls(**changes)


def _shown(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return f.default


def default_of(f: dataclasses.Field) -> Any:
    """The field's default value (calling its factory)."""
    return _shown(f)


def _merge(old: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    """Later values win; a table field (topics) is merged entry by entry."""
    out = dict(new)
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(old.get(k), dict):
            out[k] = {**old[k], **v}
    return out
