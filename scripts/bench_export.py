"""Benchmark: `simgrasp export --format graspnet1b` and `simgrasp view --save` on a labelled dataset.

Exports DATASET into a fresh temporary directory REPEAT times (with RGB renders and without), then writes
one Rerun recording of scene 0 (labels only), and prints a JSON summary: seconds per scene (median of the
repeats), the share spent in tolerance labels, and the export's size per scene.

    .venv/bin/python scripts/bench_export.py --dataset /tmp/gen6 --repeat 3 --json /tmp/bench_export.json
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from simgrasp.export import GraspNet1BConfig, export_graspnet1b
from simgrasp.export import labels as export_labels
from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.labels import LabelDataset


def _timed_export(dataset: Path, rgb: bool) -> tuple[float, float, int]:
    """(wall s, tolerance s, bytes) of one export into a new directory."""
    spent = [0.0]
    real = export_labels.tolerance_labels

    def counted(*a, **k):
        t = time.perf_counter()
        try:
            return real(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t

    import simgrasp.export.graspnet1b as g1b

    g1b.tolerance_labels = counted
    tmp = Path(tempfile.mkdtemp(prefix="bench_export_"))
    try:
        t0 = time.perf_counter()
        export_graspnet1b(dataset, tmp / "out", GraspNet1BConfig(no_rgb=not rgb))
        wall = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in (tmp / "out").rglob("*") if p.is_file())
    finally:
        g1b.tolerance_labels = real
        shutil.rmtree(tmp, ignore_errors=True)
    return wall, spent[0], size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    n = len(LabelDataset(args.dataset).scene_ids)
    out: dict = {"dataset": str(args.dataset), "scenes": n}
    for rgb in (True, False):
        runs = [_timed_export(args.dataset, rgb) for _ in range(args.repeat)]
        key = "with_rgb" if rgb else "no_rgb"
        out[key] = {"s_per_scene_median": statistics.median(r[0] for r in runs) / n,
                    "s_per_scene_all": [r[0] / n for r in runs],
                    "tolerance_share": statistics.median(r[1] / r[0] for r in runs),
                    "mb_per_scene": runs[0][2] / n / 1e6}
    try:
        from simgrasp.view import ViewConfig, view_scene

        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            sid = LabelDataset(args.dataset).scene_ids[0]
            view_scene(args.dataset, ViewConfig(scene=sid), save=Path(d) / "s.rrd")
            out["view_s"] = time.perf_counter() - t0
            out["view_mb"] = (Path(d) / "s.rrd").stat().st_size / 1e6
    except ImportError:
        out["view_s"] = None
    print(json.dumps(out, indent=2))
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
