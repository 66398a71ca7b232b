"""Layer 8: the `simgrasp` command line. It only parses and calls: each command is a frozen dataclass
(tyro generates its flags and `--help` from the fields and their docstrings) in its own module, whose
`COMMANDS` names the `simgrasp.stages` function it calls.

Command modules are light: they must not import torch, open3d or mujoco at module top level, so
`simgrasp --help` and every command start fast; `simgrasp --help` itself imports none of them (the
one-line helps below are checked against the commands' docstrings by tests/unit/cli).

Errors: every command runs through `simgrasp.cli.guard.run_guarded`, the one error path: its config is
checked and its outputs checked and locked before the work starts, and every error is one line on stderr
with a non-zero exit (`--debug` or SIMGRASP_DEBUG=1 shows tracebacks). Invalid arguments are one line too.
"""

from __future__ import annotations

import importlib
import logging
import sys
from collections.abc import Sequence
from typing import Any

from simgrasp import __version__
from simgrasp.cli.guard import EXIT_USER_ERROR, debug_requested, describe_error, run_guarded

# Command -> (module, one-line help), in the order `--help` lists them. A group ("assets") has actions.
_HELP = {  # one line each: the first paragraph of the command dataclass's docstring (tests/unit/cli)
    "demo": "end-to-end demo: small dataset, kappa1=0.5 missing labels, baseline vs robust loss, evaluation in "
            "simulation (about 10 min on 2 CPU cores)",
    "assets": "build, import and list object libraries",
    "scenes": "sample, settle and render cluttered scenes into a dataset directory (resumable)",
    "label": "add analytic and physics-verified grasp labels to a scenes dataset (resumable)",
    "generate": "scenes then labels in one go (resumable)",
    "export": "a dataset as GraspNet-1Billion (--format graspnet1b) or a scene as GraspGroup .npy",
    "stats": "label counts, success rates, score sources and corruption invariants",
    "render": "render a dataset scene to PNG (optionally with grasps drawn)",
    "trial": "execute grasps physically in a dataset scene (MuJoCo grasp trials)",
    "corrupt": "write a corruption overlay (missing / noisy labels) of a labelled dataset",
    "train": "train the GraspNet network on a labeled dataset (resumable)",
    "evaluate": "evaluate a grasp planner in simulation: analytic AP, physics success, clutter removal",
    "view": "look at a scene in Rerun: meshes, clouds, labelled grasps, planner top-k, trials",
    "experiment": "the paper's tables re-measured: corruption x method x seed, with intervals",
}
_MODULE = {"generate": "label", "assets": "assets"}
COMMANDS: dict[str, tuple[str, str]] = {
    name: (f"simgrasp.cli.{_MODULE.get(name, name)}_cmd", help_) for name, help_ in _HELP.items()}
COMMAND_MODULES = list(dict.fromkeys(module for module, _ in COMMANDS.values()))

_GLOBAL_HELP = """\
options (before COMMAND):
  -h, --help     show this help and exit (`simgrasp COMMAND --help`: a command's flags)
  --version      show the version and exit
  -v, --verbose  debug logging
  --debug        show tracebacks instead of one-line errors (also: SIMGRASP_DEBUG=1)
"""


def usage() -> str:
    """`simgrasp --help`."""
    width = max(len(n) for n in COMMANDS) + 2
    rows = "\n".join(f"  {name:{width}s} {help_}" for name, (_, help_) in COMMANDS.items())
    return ("usage: simgrasp [-h] [--version] [-v] [--debug] COMMAND ...\n\n"
            "Simulation-grounded grasp data, robust learning and physics evaluation.\n\n"
            f"commands:\n{rows}\n\n{_GLOBAL_HELP}")


def _fail(message: str) -> int:
    print(f"simgrasp: error: {message} (see `simgrasp --help`)", file=sys.stderr)
    return EXIT_USER_ERROR


def find_command(argv: Sequence[str]) -> tuple[Any, list[str]] | str:
    """The `Command` an argv (after the global options) names and the rest of argv, or an error message."""
    if not argv:
        return "give a COMMAND"
    name = argv[0]
    if name not in COMMANDS:
        return f"unknown command {name!r}; choose one of {', '.join(COMMANDS)}"
    found = {c.name: c for c in importlib.import_module(COMMANDS[name][0]).COMMANDS}
    if name in found:
        return found[name], list(argv[1:])
    actions = [c.name.split(" ", 1)[1] for c in found.values() if c.name.startswith(name + " ")]
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        if len(argv) >= 2:
            print(f"usage: simgrasp {name} {{{','.join(actions)}}} ...\n\n{COMMANDS[name][1]}")
            raise SystemExit(0)
        return f"{name}: give an ACTION, one of {', '.join(actions)}"
    key = f"{name} {argv[1]}"
    if key not in found:
        return f"{name}: unknown action {argv[1]!r}; choose one of {', '.join(actions)}"
    return found[key], list(argv[2:])


def _check(parsed: Any) -> None:
    """No nan or inf in any setting, then a stage config's own checks (typed loss / corruption parameters,
    ranges ...), before any data is read."""
    from simgrasp.runtime.ranges import refuse_non_finite

    refuse_non_finite(parsed)
    check = getattr(parsed, "check", None) or getattr(getattr(parsed, "config", None), "check", None)
    if callable(check):
        check()


def main(argv: Sequence[str] | None = None) -> int:
    from simgrasp.cli.app import UsageError, config_file_action, parse_command, wants_config_file

    args = list(sys.argv[1:] if argv is None else argv)
    verbose = debug = False
    while args and args[0].startswith("-"):
        opt = args.pop(0)
        if opt in ("-h", "--help"):
            print(usage(), end="")
            return 0
        if opt == "--version":
            print(f"simgrasp {__version__}")
            return 0
        if opt in ("-v", "--verbose"):
            verbose = True
        elif opt == "--debug":
            debug = True
        else:
            return _fail(f"unrecognized arguments: {opt}")
    try:
        found = find_command(args)
        if isinstance(found, str):
            return _fail(found)
        cmd, rest = found
        parsed = parse_command(cmd, rest, prog=f"simgrasp {cmd.name}")
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return EXIT_USER_ERROR
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except Exception as exc:  # reading the command line and its config file: the one error path too
        if debug_requested(debug):
            raise
        msg, code = describe_error(exc)
        print(f"simgrasp {args[0] if args else ''}: error: {msg}", file=sys.stderr)
        return code
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    debug = debug_requested(debug)
    rc = run_guarded(cmd.name, lambda: _check(parsed), (), parsed, debug=debug)
    if rc:
        return rc
    if wants_config_file(parsed):  # --print-config / --save-config: the settings, not the work
        return run_guarded(cmd.name, lambda: config_file_action(parsed), (), parsed, debug=debug)
    return run_guarded(cmd.name, lambda: cmd.run(parsed), cmd.outputs, parsed, debug=debug)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
