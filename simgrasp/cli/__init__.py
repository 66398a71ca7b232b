"""Layer 7: the `simgrasp` command line. It only parses arguments into configs and dispatches to the
stage functions; each command lives in its own module with a `register(subparsers)` function.

Command modules are imported lazily-light: they must not import torch, open3d or mujoco at module
top level, so `simgrasp --help` and every command start fast.

Errors: every command runs through `simgrasp.cli.guard.run_guarded`, the one error path: outputs are
checked and locked before the work starts, and every error is one line on stderr with a non-zero exit
(`--debug` or SIMGRASP_DEBUG=1 shows tracebacks). Invalid arguments are one line too.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import NoReturn

from simgrasp import __version__
from simgrasp.cli.guard import EXIT_USER_ERROR, OUTPUTS, command_key, run_guarded

# One module per command group, in the order `--help` lists them.
COMMAND_MODULES = [
    "simgrasp.cli.demo_cmd",
    "simgrasp.cli.assets_cmd",
    "simgrasp.cli.scenes_cmd",
    "simgrasp.cli.label_cmd",
    "simgrasp.cli.export_cmd",
    "simgrasp.cli.stats_cmd",
    "simgrasp.cli.render_cmd",
    "simgrasp.cli.trial_cmd",
    "simgrasp.cli.corrupt_cmd",
    "simgrasp.cli.train_cmd",
    "simgrasp.cli.evaluate_cmd",
    "simgrasp.cli.view_cmd",
    "simgrasp.cli.experiment_cmd",
]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse prints the usage block first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="simgrasp",
        description="Simulation-grounded grasp data, robust learning and physics evaluation.",
    )
    parser.add_argument("--version", action="version", version=f"simgrasp {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show tracebacks instead of one-line errors (also: SIMGRASP_DEBUG=1)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    key = command_key(args)
    return run_guarded(key, lambda: args.func(args), OUTPUTS.get(key, ()), args, debug=args.debug)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
