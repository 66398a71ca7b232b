"""`simgrasp experiment`: parses into `simgrasp.stages.experiment` and prints the cells' count.

    simgrasp experiment CONFIG.toml --out DIR [--workers N] [--backend process|ray [--address ADDR]]
    simgrasp experiment --list-methods
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes, Positional

from simgrasp.cli.app import Command
from simgrasp.stages.experiment import ExperimentRunOptions


@dataclass(frozen=True)
class ExperimentCommand:
    """the paper's tables re-measured: corruption x method x seed, with intervals

    Run the grid of an experiment file (experiments/*.toml): one clean dataset (generated or given), an
    overlay per corruption and seed, then per cell training and evaluation on the seen / similar / novel test
    scenes. Resumable: rerun the same command to continue; finished cells are reused. Writes DIR/results.json,
    table.md, table.csv and table.png (docs/experiments.md). The experiment file is its config file.
    """

    experiment: Positional[Path | None] = None
    """experiment TOML file, e.g. experiments/table1_cpu.toml"""
    out: Path | None = None
    """output directory (created; rerun with the same one to resume)"""
    run: Annotated[ExperimentRunOptions, OmitArgPrefixes] = field(default_factory=ExperimentRunOptions)
    list_methods: bool = False
    """list the methods and their resolved parameters"""

    def check(self) -> None:
        from simgrasp.core.errors import InputError

        if not self.list_methods and (self.experiment is None or self.out is None):
            raise InputError("experiment: give CONFIG.toml and --out DIR (or --list-methods)")


def _run(c: ExperimentCommand) -> int:
    from simgrasp.stages.experiment import ExperimentInputs, method_lines, run_experiment

    if c.list_methods:
        print("\n".join(method_lines()))
        return 0
    assert c.out is not None and c.experiment is not None  # ExperimentCommand.check
    rep = run_experiment(c.run.load(c.experiment), ExperimentInputs(), c.out)
    print(f"{rep.done}/{rep.total} cells finished ({rep.reused} reused, {len(rep.failed)} failed); "
          f"table: {rep.files.get('table')}")
    for cell, reason in sorted(rep.failed.items()):
        print(f"failed: {cell}: {reason}")
    return 1 if rep.failed else 0


COMMANDS = (Command("experiment", ExperimentCommand, _run),)
