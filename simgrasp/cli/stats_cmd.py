"""`simgrasp stats DATASET [--corruption NAME]`: parses into `simgrasp.stages.stats` and prints its tables
(`--json -`: every figure as JSON instead)."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.stats import StatsConfig, StatsInputs


@dataclass(frozen=True)
class StatsCommand:
    """label counts, success rates, score sources and corruption invariants

    Figures of a labelled dataset; with --corruption NAME also the overlay's invariants (hidden fraction,
    positive rates, changed targets).
    """

    inputs: Annotated[StatsInputs, OmitArgPrefixes]
    json: Path | None = None
    """also write every figure as JSON to PATH ('-': print JSON instead of the tables)"""
    config: Annotated[StatsConfig, OmitArgPrefixes] = field(default_factory=StatsConfig)
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _stdout(c: StatsCommand) -> bool:
    return c.json is not None and str(c.json) == "-"


def _json_file(c: Any) -> Path | None:
    return None if _stdout(c) else c.json


def _run(c: StatsCommand) -> int:
    from simgrasp.stages.stats import run_stats

    rep = run_stats(c.config, c.inputs, _json_file(c))
    if _stdout(c):
        json.dump(rep.to_json(), sys.stdout, indent=1, default=str)
        sys.stdout.write("\n")
    else:
        print("\n".join(rep.lines))
    return 0


COMMANDS = (Command("stats", StatsCommand, _run, (Output(_json_file, "file", "--json"),)),)
