"""A learning curve: a run's analytic AP and top-k physics success against its training wall time (PNG).

Each training run is `LABEL=RUN_DIR=EVAL_DIR`: RUN_DIR/metrics.csv gives each epoch's training wall time
(`elapsed_s`), EVAL_DIR/epNN.json the `simgrasp evaluate --json` document of that epoch's snapshot
(one split, analytic + physics modes). Horizontal lines: the reference planners' documents
(`--reference NAME=JSON`, the same split and views). Also writes the plotted points as JSON.

    .venv/bin/python scripts/plot_learning_curve.py --split seen \
        --run "best-angle=/work/runs/r13c/run=/work/runs/r13c/snap_eval" \
        --reference analytic=EVAL/analytic_seen.json --reference oracle=EVAL/oracle_seen.json \
        --out docs/learning_curve.png --points /tmp/curve_points.json

A snapshot of an epoch is RUN_DIR/checkpoint.pt copied when metrics.csv gains that epoch's row
(docs/results.md gives the loop); `simgrasp evaluate SNAPSHOT_DIR --planner ...` then scores it.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

COLUMNS = (("AP", "AP (%)"), ("success top-5", "top-5 physics success (%)"))


def table_row(doc: Path, split: str) -> dict:
    """The results-table row of an `evaluate --json` document, with the split's prefix dropped."""
    row = json.loads(doc.read_text())["rows"][0]
    return {k[len(split) + 1:] if k.startswith(f"{split} ") else k: v for k, v in row.items()}


def curve(run: Path, evals: Path, split: str) -> list[dict]:
    """Points (minutes, epoch, lr, AP, top-5 success) of every evaluated snapshot of a run."""
    rows = {int(r["epoch"]): r for r in csv.DictReader((run / "metrics.csv").read_text().splitlines())}
    pts = []
    for n in sorted(rows):
        f = evals / f"ep{n:02d}.json"
        if f.is_file() and f.stat().st_size:
            r = table_row(f, split)
            pts.append({"minutes": float(rows[n]["elapsed_s"]) / 60.0, "epoch": n, "lr": float(rows[n]["lr"]),
                        "AP": r["AP"], "success top-5": r["success top-5"], "phys AP k≤5": r.get("phys AP k≤5")})
    return pts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, help="LABEL=RUN_DIR=EVAL_DIR (repeatable)")
    ap.add_argument("--reference", action="append", default=[], help="NAME=JSON of a reference planner")
    ap.add_argument("--split", default="seen")
    ap.add_argument("--title", default="")
    ap.add_argument("--xlabel", default="training wall time (min, 2-core CPU)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--points", type=Path)
    a = ap.parse_args(argv)
    curves = {}
    for spec in a.run:
        label, run, evals = spec.split("=")
        curves[label] = curve(Path(run), Path(evals), a.split)
    refs = {name: table_row(Path(doc), a.split) for name, doc in (r.split("=") for r in a.reference)}
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 4.8), dpi=120)
    for ax, (key, ylabel) in zip(axes, COLUMNS):
        for (label, pts), colour, marker in zip(curves.items(), ("C0", "C4", "C5"), ("o-", "s-", "^-")):
            ax.plot([p["minutes"] for p in pts], [p[key] for p in pts], marker, color=colour, label=f"network, {label}")
            for p in pts:
                ax.annotate(str(p["epoch"]), (p["minutes"], p[key]), textcoords="offset points", xytext=(0, 6),
                            ha="center", fontsize=7, color=colour)
        for (name, r), colour, ls in zip(refs.items(), ("C1", "C3", "C2"), ("--", "-.", ":")):
            ax.axhline(r[key], ls=ls, color=colour, lw=1.6, label=f"{name} planner ({r[key]:.1f})")
        ax.set_xlabel(a.xlabel)
        ax.set_ylabel(f"{a.split} {ylabel}")
        ax.set_ylim(0, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_title("Analytic AP (numbers: epochs)")
    axes[1].set_title("Top-5 grasps per view executed in MuJoCo")
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out)
    if a.points:
        a.points.write_text(json.dumps(curves, indent=1))
    print(json.dumps(curves, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
