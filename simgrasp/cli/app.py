"""How a command line becomes a call: `Command` (a command's name, its dataclass, what it writes and the
function it calls), the TOML config-file options every configurable command shares, and `parse_command`,
which runs tyro on a command's dataclass with one-line errors.

Flags come from the command's frozen dataclass only (tyro; field docstrings are the `--help` texts), so
`--help` and the configs cannot drift. A command whose dataclass has a `config` field (the stage's config
dataclass) reads `--config-file FILE.toml` (keys: that config's fields; flags override them) and writes
its resolved config with `--print-config` / `--save-config FILE.toml` (`simgrasp.cli.configfile`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re
import sys
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simgrasp.cli.guard import Output


@dataclass(frozen=True)
class ConfigFileOptions:
    """The config-file options of a configurable command."""

    config_file: Path | None = None
    """TOML file whose keys are this command's settings (see --print-config); flags given override it"""
    print_config: bool = False
    """print the resolved settings as TOML (a --config-file) and stop"""
    save_config: Path | None = None
    """write the resolved settings as TOML to this file and stop"""


@dataclass(frozen=True)
class Command:
    """One command: `name` ("train", "assets import"), `cls` its frozen dataclass (the flags), `run` what
    it calls with the parsed instance (returns the exit code), `outputs` what `run_guarded` checks and locks
    before the work starts."""

    name: str
    cls: type
    run: Callable[[Any], int]
    outputs: tuple[Output, ...] = ()


class UsageError(Exception):
    """An invalid command line (already one line); main prints it and exits with EXIT_USER_ERROR.
    `bad_value`: the flags parsed and a config's own check rejected a value."""

    def __init__(self, message: str, bad_value: bool = False) -> None:
        super().__init__(message)
        self.bad_value = bad_value


_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_BOX = re.compile("[\u2500-\u257f]")


# A config's own check fails inside tyro as "Error parsing config.train: TrainConfig.lr=...": the user
# typed flags, so the message names the flag.
_PARSING = re.compile(r"Error parsing [\w.]+: ")
_FIELD = re.compile(r"\b[A-Z]\w*Config\.([a-z_][a-z0-9_]*)\b")


def one_line(tyro_error: str) -> str:
    """tyro's boxed error message as one line (title, rules and help footer dropped; config fields named
    as their flags)."""
    lines = [_BOX.sub(" ", _ANSI.sub("", ln)).strip() for ln in tyro_error.splitlines()]
    lines = [ln for ln in lines if ln.strip("-= ")]
    body = lines[1:] if len(lines) > 1 else lines
    cut = next((i for i, ln in enumerate(body) if ln.startswith("For full helptext")), len(body))
    text = _PARSING.sub("", " ".join(" ".join(body[:cut]).split()))
    return _FIELD.sub(lambda m: "--" + m.group(1).replace("_", "-"), text) or "invalid arguments"


def _option_value(argv: Sequence[str], flag: str) -> str | None:
    for i, tok in enumerate(argv):
        if tok == flag and i + 1 < len(argv):
            return argv[i + 1]
        if tok.startswith(flag + "="):
            return tok[len(flag) + 1:]
    return None


def _partial(cls: type, missing: Any, given: dict[str, Any]) -> Any:
    """An instance of dataclass `cls`: `given` fields, the others' defaults, `missing` where there is none
    (nested dataclasses likewise), the default instance tyro fills from the command line."""
    hints = typing.get_type_hints(cls, include_extras=True)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        while typing.get_origin(tp) is typing.Annotated:
            tp = typing.get_args(tp)[0]
        if f.name in given:
            kwargs[f.name] = given[f.name]
        elif f.default is not dataclasses.MISSING:
            kwargs[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            kwargs[f.name] = f.default_factory()
        elif isinstance(tp, type) and dataclasses.is_dataclass(tp):
            kwargs[f.name] = _partial(tp, missing, {})
        else:
            kwargs[f.name] = missing
    return cls(**kwargs)


def _defaults(cmd: Command, argv: Sequence[str]) -> Any:
    """The command's default instance when `--config-file` is given (its values under the flags), else None."""
    path = _option_value(argv, "--config-file")
    if path is None or "config" not in {f.name for f in dataclasses.fields(cmd.cls)}:
        return None
    import tyro

    from simgrasp.cli.configfile import load_config

    config_cls = typing.get_type_hints(cmd.cls, include_extras=True)["config"]
    while typing.get_origin(config_cls) is typing.Annotated:
        config_cls = typing.get_args(config_cls)[0]
    return _partial(cmd.cls, tyro.MISSING, {"config": load_config(config_cls, Path(path), missing=tyro.MISSING)})


def parse_command(cmd: Command, argv: Sequence[str], prog: str) -> Any:
    """`argv` parsed into `cmd.cls` by tyro; an invalid command line raises UsageError (one line), `--help`
    prints and raises SystemExit(0)."""
    import tyro

    from simgrasp.core.errors import SimgraspError

    try:
        default = _defaults(cmd, argv)
    except SimgraspError as exc:  # a config file that does not fit the command
        raise UsageError(f"{prog}: error: {exc}") from None
    buf = io.StringIO()
    try:
        with contextlib.redirect_stderr(buf):
            kwargs: dict[str, Any] = {} if default is None else {"default": default}
            # Typed choices (a loss, a corruption model) are subcommands without prefixes whose flags may
            # stand anywhere on the line: `train DATA --out RUN robust-paper --gamma 0.9`.
            config = (tyro.conf.FlagCreatePairsOff, tyro.conf.OmitSubcommandPrefixes,
                      tyro.conf.CascadeSubcommandArgs)
            parsed = tyro.cli(cmd.cls, args=list(argv), prog=prog, config=config, **kwargs)
    except SystemExit as exc:
        if exc.code in (0, None):
            raise
        raw = buf.getvalue()
        raise UsageError(f"{prog}: error: {one_line(raw)} (see `{prog} --help`)",
                         bad_value=_PARSING.search(_ANSI.sub("", raw)) is not None) from None
    sys.stderr.write(buf.getvalue())  # tyro's warnings, if any
    return parsed


def wants_config_file(parsed: Any) -> bool:
    """Whether a parsed command asks for --print-config or --save-config (then it does not do the work)."""
    files = getattr(parsed, "files", None)
    return isinstance(files, ConfigFileOptions) and (files.print_config or files.save_config is not None)


def config_file_action(parsed: Any) -> int:
    """Print (--print-config) and / or write (--save-config) the resolved config of a parsed command."""
    files: ConfigFileOptions = parsed.files
    from simgrasp.cli.configfile import dump_config

    text = dump_config(parsed.config)
    if files.print_config:
        sys.stdout.write(text)
    if files.save_config is not None:
        from simgrasp.io.atomic import atomic_write_text

        atomic_write_text(files.save_config, text)
        print(files.save_config)
    return 0
