"""`simgrasp demo`: parses into `simgrasp.stages.demo` (the demo as a composition of stages) and prints
the files, timings and the results table (`--json`: as JSON)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from tyro.conf import OmitArgPrefixes

from simgrasp.cli.app import Command, ConfigFileOptions
from simgrasp.cli.guard import Output
from simgrasp.stages.demo import DemoConfig, DemoInputs


@dataclass(frozen=True)
class DemoCommand:
    """end-to-end demo: small dataset, kappa1=0.5 missing labels, baseline vs robust loss, evaluation in
    simulation (about 10 min on 2 CPU cores)

    Scenes, labels, a kappa1 = 0.5 missing-label overlay, the cpu network trained with each loss, and the
    evaluation of both networks and the analytic / random / oracle planners in MuJoCo (docs/results.md: 9 min
    47 s on a quiet 2-core machine from cold caches). A rerun into the same --out reuses what is finished.
    """

    out: Path = Path("demo_out")
    """output directory"""
    inputs: Annotated[DemoInputs, OmitArgPrefixes] = field(default_factory=DemoInputs)
    config: Annotated[DemoConfig, OmitArgPrefixes] = field(default_factory=DemoConfig)
    json: bool = False
    """print the results table (and output files, timings) as JSON"""
    files: Annotated[ConfigFileOptions, OmitArgPrefixes] = field(default_factory=ConfigFileOptions)


def _run(c: DemoCommand) -> int:
    from simgrasp.stages.demo import run_demo

    rep = run_demo(c.config, c.inputs, c.out)
    if c.json:
        print(json.dumps({**rep.table_json, "files": dict(rep.files), "timings_s": dict(rep.timings)}, indent=1))
        return 0
    for k, v in rep.files.items():
        print(f"{k}: {v}")
    print("timings (s): " + ", ".join(f"{k} {v:.0f}" for k, v in rep.timings.items()))
    print()
    print(rep.table, end="")
    return 0


COMMANDS = (Command("demo", DemoCommand, _run, (Output(lambda c: c.out, "dir", "--out"),)),)
