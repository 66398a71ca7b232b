"""Config files of the commands: a TOML file whose keys are the fields of a command's config dataclass
(the flags' names with underscores: `batch_size`, `workers`), read into that dataclass and written back
from it.

`--config-file FILE.toml` gives the defaults (flags on the command line override them),
`--print-config` prints the resolved config as TOML and `--save-config FILE.toml` writes it; both then
stop without doing the work. Nested dataclasses (the parallel options) are flattened: their fields are
top-level keys, as their flags are top-level flags. A key that is no field, or a value of the wrong
type, is a one-line error naming the file and the key.

A typed choice (a field whose type is a union of dataclasses, each naming itself by a `kind` class
attribute: the loss of `train`, the model of `corrupt`) is a table: `kind` names the choice, the other
keys are its fields, e.g. `[loss]` / `kind = "robust-paper"` / `gamma = 0.9`.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from simgrasp.core.errors import ConfigError

_UNSET = object()


def _strip(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def choices(tp: Any) -> dict[str, type] | None:
    """The options of a typed-choice type (a union of dataclasses) by their `kind`; None for other types."""
    tp = _strip(tp)
    if typing.get_origin(tp) not in (Union, types.UnionType):
        return None
    options = [_strip(a) for a in typing.get_args(tp)]
    if not all(_is_dataclass_type(o) and isinstance(getattr(o, "kind", None), str) for o in options):
        return None
    return {o.kind: o for o in options}


def _suppressed(hint: Any) -> bool:
    """A field hidden from the command line (tyro's Suppress) is no setting of a config file either."""
    from tyro.conf import Suppress

    return typing.get_origin(hint) is typing.Annotated and any(m is Suppress for m in typing.get_args(hint)[1:])


def leaf_names(cls: type) -> list[str]:
    """Every key a config file of `cls` may hold (nested dataclasses flattened; a typed choice is a table)."""
    names: list[str] = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if _suppressed(hints[f.name]):
            continue
        tp = _strip(hints[f.name])
        names += leaf_names(tp) if _is_dataclass_type(tp) else [f"[{f.name}]" if choices(tp) else f.name]
    return names


def _choice(options: dict[str, type], value: Any, where: str, missing: Any) -> Any:
    """The choice a table names (`kind` plus that choice's fields)."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where} = {value!r}: expected a table with kind = one of {', '.join(options)}")
    table = dict(value)
    kind = table.pop("kind", None)
    if kind not in options:
        raise ConfigError(f"{where}: kind = {kind!r}; choose one of {', '.join(options)}")
    cls = options[kind]
    obj = _build(cls, table, f"{where} ({kind})", missing)
    if table:
        raise ConfigError(f"{where}: {min(table)!r} is no setting of {kind!r}; its settings: "
                          f"{', '.join(['kind', *leaf_names(cls)])}")
    return obj


def _convert(tp: Any, value: Any, where: str) -> Any:
    tp = _strip(tp)
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        options = typing.get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: unsupported value {value!r}")
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise ConfigError(f"{where} = {value!r}; choose one of {list(typing.get_args(tp))}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {value!r}: expected a list")
        item = args[0] if len(args) == 2 and args[1] is Ellipsis else None
        if item is None and len(args) != len(value):
            raise ConfigError(f"{where} = {value!r}: expected {len(args)} values")
        return tuple(_convert(item if item is not None else a, v, where) for a, v in
                     zip(args if item is None else [item] * len(value), value))
    if tp is Path:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r}: expected a path (a string)")
        return Path(value)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if tp in (int, float, str, bool):
        if not isinstance(value, tp) or (tp is int and isinstance(value, bool)):
            raise ConfigError(f"{where} = {value!r}: expected {tp.__name__}")
        return value
    raise ConfigError(f"{where}: fields of type {tp} cannot be set from a config file")


def _build(cls: type, flat: dict[str, Any], source: str, missing: Any) -> Any:
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if _suppressed(hints[f.name]):
            continue
        tp = _strip(hints[f.name])
        options = choices(tp)
        if _is_dataclass_type(tp):
            kwargs[f.name] = _build(tp, flat, source, missing)
        elif options is not None and f.name in flat:
            kwargs[f.name] = _choice(options, flat.pop(f.name), f"{source}: {f.name}", missing)
        elif f.name in flat:
            kwargs[f.name] = _convert(hints[f.name], flat.pop(f.name), f"{source}: {f.name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            kwargs[f.name] = missing  # a required field the command line must give
    return cls(**kwargs)


def config_from_dict(cls: type, data: dict[str, Any], source: str = "config", missing: Any = _UNSET) -> Any:
    """An instance of config dataclass `cls` from flat keys (unknown keys: a ConfigError listing the valid
    ones). `missing` stands in for required fields the data lacks (tyro.MISSING for command-line defaults)."""
    flat = dict(data)
    obj = _build(cls, flat, source, missing)
    if flat:
        raise ConfigError(f"{source}: {min(flat)!r} is no setting of this command; its settings: "
                          f"{', '.join(leaf_names(cls))}")
    return obj


def load_config(cls: type, path: Path, missing: Any = _UNSET) -> Any:
    """Config dataclass `cls` from TOML file `path` (see the module docstring)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef,import-not-found]

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"--config-file {path}: {exc.strerror or exc}; check the path") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"--config-file {path}: not a text file (byte {exc.start} is not UTF-8); pass a TOML "
                          "file (see --print-config)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--config-file {path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"--config-file {path}: values nested too deeply to be settings; pass a TOML file "
                          "of flat keys (see --print-config)") from None
    return config_from_dict(cls, data, str(path), missing)


def config_to_dict(obj: Any) -> dict[str, Any]:
    """The flat keys of config dataclass instance `obj` (None values left out: TOML has no null; a typed
    choice as a table with its `kind`)."""
    out: dict[str, Any] = {}
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        if _suppressed(hints[f.name]):
            continue
        value = getattr(obj, f.name)
        if choices(hints[f.name]) is not None:
            out[f.name] = {"kind": value.kind, **config_to_dict(value)}
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(config_to_dict(value))
        elif value is not None:
            out[f.name] = str(value) if isinstance(value, Path) else \
                [str(v) if isinstance(v, Path) else v for v in value] if isinstance(value, tuple) else value
    return out


def dump_config(obj: Any) -> str:
    """TOML text of config dataclass instance `obj`; `load_config` reads it back to an equal instance."""
    import tomli_w

    return tomli_w.dumps(config_to_dict(obj))
