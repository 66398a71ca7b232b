"""`simgrasp --help` and commands' `--help` start-up: the imports (`python -X importtime`, top-level
cumulative, ms) and the wall time, medians of --runs runs, for this checkout and optionally another one
(--before DIR, e.g. a checkout of main), measured interleaved. JSON on stdout.

    .venv/bin/python scripts/bench_cli_startup.py --before /work/main --runs 9
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

COMMANDS = (["--help"], ["train", "--help"], ["demo", "--help"], ["corrupt", "--help"])
LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")


def imports_ms(root: Path, args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(root))
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "simgrasp", *args], env=env, capture_output=True,
                       text=True, check=False)
    return sum(int(m.group(2)) for m in map(LINE.match, r.stderr.splitlines()) if m and len(m.group(3)) == 1) / 1e3


def wall_s(root: Path, args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(root))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "simgrasp", *args], env=env, capture_output=True, check=False)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, default=None, help="another checkout to compare with")
    ap.add_argument("--runs", type=int, default=9)
    args = ap.parse_args()
    roots = {"this": Path(__file__).resolve().parents[1]}
    if args.before is not None:
        roots["before"] = args.before.resolve()
    samples: dict[str, dict[str, list[float]]] = {}
    for _ in range(args.runs):  # interleaved: load changes hit both checkouts alike
        for label, root in roots.items():
            for cmd in COMMANDS:
                key = f"{label}: simgrasp {' '.join(cmd)}"
                s = samples.setdefault(key, {"imports_ms": [], "wall_s": []})
                s["imports_ms"].append(imports_ms(root, list(cmd)))
                s["wall_s"].append(wall_s(root, list(cmd)))
    print(json.dumps({k: {m: round(statistics.median(v), 3) for m, v in s.items()} for k, s in samples.items()},
                     indent=1))


if __name__ == "__main__":
    main()
