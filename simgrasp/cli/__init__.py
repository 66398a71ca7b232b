"""Layer 7: the `simgrasp` command line. It only parses arguments into configs and dispatches to the
stage functions; each command lives in its own module with a `register(subparsers)` function.

Command modules are imported lazily-light: they must not import torch, open3d or mujoco at module
top level, so `simgrasp --help` and every command start fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from simgrasp import __version__
from simgrasp.core.errors import SimgraspError

# One module per command group, in the order `--help` lists them.
COMMAND_MODULES = [
    "simgrasp.cli.demo_cmd",
    "simgrasp.cli.assets_cmd",
    "simgrasp.cli.scenes_cmd",
    "simgrasp.cli.label_cmd",
    "simgrasp.cli.export_cmd",
    "simgrasp.cli.render_cmd",
    "simgrasp.cli.trial_cmd",
    "simgrasp.cli.corrupt_cmd",
    "simgrasp.cli.train_cmd",
    "simgrasp.cli.evaluate_cmd",
    "simgrasp.cli.view_cmd",
    "simgrasp.cli.experiment_cmd",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="simgrasp",
        description="Simulation-grounded grasp data, robust learning and physics evaluation.",
    )
    parser.add_argument("--version", action="version", version=f"simgrasp {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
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
    try:
        rc = args.func(args)
    except SimgraspError as exc:
        print(f"simgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
