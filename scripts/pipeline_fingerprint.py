"""A fingerprint of every stage's output bytes on all three scene families, to show that a refactor changes
nothing that a user reads.

For each family (pile, packed, bin) it runs, through the CLI, `scenes` -> `label` -> `corrupt` -> `train`
(one epoch of `cpu-small`) -> `evaluate` (analytic AP) -> `export` (GraspGroup and GraspNet-1Billion) on one
small scene, then hashes every file written: arrays inside `.npz` / `.npy` one by one, JSON documents with
the keys that record time, place or software versions removed (they differ between two runs of the same
code), and every other file as bytes. It prints one line per file (`family/path sha256`) and a total; two
commits give the same total exactly when every stage wrote the same content.

    python scripts/pipeline_fingerprint.py --out /tmp/fp_new > new.txt
    git stash; python scripts/pipeline_fingerprint.py --out /tmp/fp_old > old.txt; git stash pop
    diff old.txt new.txt

Each family takes about a minute on 2 cores (most of it the candidate caches, kept in OUT/cache).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

FAMILIES = ("pile", "packed", "bin")
ROOT = Path(__file__).resolve().parents[1]
# Keys whose values record when, where, how long or with which software a file was written.
VOLATILE = re.compile(r"(time|date|elapsed|wall|duration|seconds|_s$|host|created|started|finished|"
                      r"version|versions|python|platform|machine|pid|cwd|eta|per_s)", re.IGNORECASE)
# Files that only record a run's progress or measurements of speed.
SKIP_FILES = re.compile(r"(\.lock$|progress|timings|events\.out\.tfevents|\.log$)")


def _clean(doc: object, work: str) -> object:
    """`doc` without volatile keys, with the scratch folder's path written as <OUT>."""
    if isinstance(doc, dict):
        return {str(k): _clean(v, work) for k, v in sorted(doc.items(), key=lambda kv: str(kv[0]))
                if not VOLATILE.search(str(k))}
    if isinstance(doc, (list, tuple)):
        return [_clean(v, work) for v in doc]
    if isinstance(doc, str):
        return doc.replace(work, "<OUT>")
    if isinstance(doc, Path):
        return str(doc).replace(work, "<OUT>")
    return doc


def _checkpoint_digest(path: Path, h: hashlib._Hash, work: str) -> None:
    import torch

    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    # The saved torch RNG state differs between two runs of the same commit (weights do not): left out.
    ckpt.pop("rng", None)

    def visit(obj: object, key: str) -> None:
        if isinstance(obj, torch.Tensor):
            h.update(key.encode() + str(obj.dtype).encode() + obj.contiguous().numpy().tobytes())
        elif isinstance(obj, dict):
            for k in sorted(obj, key=str):
                if not VOLATILE.search(str(k)):
                    visit(obj[k], f"{key}/{k}")
        elif isinstance(obj, (list, tuple)):
            for i, v in enumerate(obj):
                visit(v, f"{key}[{i}]")
        else:
            h.update(key.encode() + json.dumps(_clean(obj, work), default=str).encode())

    visit(ckpt, "")


def _digest(path: Path, work: str) -> str:
    h = hashlib.sha256()
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            for key in sorted(z.files):
                a = z[key]
                h.update(key.encode() + str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    elif path.suffix == ".npy":
        a = np.load(path, allow_pickle=False)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    elif path.suffix == ".json":
        h.update(json.dumps(_clean(json.loads(path.read_text()), work), sort_keys=True).encode())
    elif path.suffix == ".pt":
        _checkpoint_digest(path, h, work)
    elif path.suffix == ".csv":
        rows = list(csv.reader(path.read_text().splitlines()))
        keep = [i for i, name in enumerate(rows[0] if rows else []) if not VOLATILE.search(name)]
        for row in rows:
            h.update(",".join(row[i] for i in keep if i < len(row)).encode() + b"\n")
    else:
        h.update(path.read_bytes())
    return h.hexdigest()


def _run(argv: list[str], cwd: Path, env: dict[str, str]) -> None:
    res = subprocess.run([sys.executable, "-m", "simgrasp", *argv], cwd=cwd, env=env, capture_output=True,
                         text=True, check=False)
    if res.returncode != 0:
        sys.exit(f"simgrasp {' '.join(argv)} failed:\n{res.stderr[-2000:]}")


def fingerprint_family(family: str, out: Path, env: dict[str, str], graspnet1b: bool) -> dict[str, str]:
    """Run the pipeline for one family into out/family and return {relative path: digest}."""
    work = out / family
    if work.exists():
        sys.exit(f"{work} exists; choose a new --out")
    work.mkdir(parents=True)
    data = work / "data"
    _run(["scenes", "--family", str(ROOT / "scenes" / f"{family}.toml"), "--count", "1", "--seed", "7",
          "--views", "2", "--n-objects", "4", "4", "--out", str(data), "--no-progress"], work, env)
    _run(["label", str(data), "--physics-budget", "6", "--workers", "1", "--no-progress"], work, env)
    _run(["corrupt", str(data), "--name", "miss50", "missing", "--kappa", "0.5", "--seed", "0"], work, env)
    _run(["train", str(data), "--corruption", "miss50", "--net", "cpu-small", "--epochs", "1", "--out",
          str(work / "run"), "--no-progress"], work, env)
    _run(["evaluate", str(data), "--planner", "analytic", "--planner", str(work / "run"), "--split", "all",
          "--mode", "analytic", "--no-plots", "--out", str(work / "eval")], work, env)
    _run(["export", str(data), "--scene", "0", "--out", str(work / "g.npy"), "--ply", str(work / "c.ply")],
         work, env)
    if graspnet1b:
        _run(["export", str(data), "--format", "graspnet1b", "--out", str(work / "graspnet")], work, env)
    digests = {}
    for path in sorted(p for p in work.rglob("*") if p.is_file() and not SKIP_FILES.search(p.name)):
        digests[f"{family}/{path.relative_to(work)}"] = _digest(path, str(work))
    return digests


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="a new scratch folder")
    ap.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    ap.add_argument("--no-graspnet1b", action="store_true",
                    help="leave out the GraspNet-1Billion export (for commits whose export cannot run)")
    args = ap.parse_args()
    env = {**os.environ, "SIMGRASP_THREADS": "1", "OMP_NUM_THREADS": "1",
           "SIMGRASP_CACHE": str(args.out / "cache")}
    total = hashlib.sha256()
    for family in args.families:
        for name, digest in fingerprint_family(family, args.out, env, not args.no_graspnet1b).items():
            print(f"{name} {digest}")
            total.update(f"{name} {digest}\n".encode())
    print(f"total {total.hexdigest()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
