"""table.png: the means and 95 % intervals of an experiment's results, one panel per split and metric.

Rows of panels: AP, then top-k physics success; columns: the test splits. Along x the table's rows
(clean, then each corruption level); one marker per method, offset so the intervals do not overlap.
A point without an interval is a single seed (spread undefined). matplotlib's Agg backend, imported
only here.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from simgrasp.io.atomic import atomic_write_bytes

PANELS = (("AP", "AP (%)"), ("topk_success", "top-k physics success (%)"))


def _row_label(doc: dict[str, Any], c: dict[str, Any]) -> str:
    if c["model"] is None:
        return "clean"
    k = f"{100 * c['kappa']:g}%"
    return f"κ1 {k}" if doc["table"] == "missing" else f"κ2 {k}\nε {c['factor']:g}"


def plot_results(doc: dict[str, Any], path: str | Path, dpi: int = 100) -> str:
    """Write the PNG of a results document (`simgrasp.experiment.aggregate`); returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    splits = doc["splits"]
    methods = list(doc["methods"])
    groups: list[str] = []
    for r in doc["rows"]:
        lab = _row_label(doc, r["corruption"])
        if lab not in groups:
            groups.append(lab)
    width = min(16.0, 1.0 + 4.8 * len(splits))
    fig, axes = plt.subplots(len(PANELS), len(splits), figsize=(width, 7.6), squeeze=False, sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    step = 0.8 / max(len(methods), 1)
    handles = {}
    for j, split in enumerate(splits):
        for i, (metric, ylabel) in enumerate(PANELS):
            ax = axes[i][j]
            for k, m in enumerate(methods):
                pts: list[tuple[float, float, float | None]] = []
                for r in doc["rows"]:
                    iv = r["metrics"][split][metric]
                    if r["method"] == m and iv["mean"] is not None:
                        x = groups.index(_row_label(doc, r["corruption"])) - 0.4 + step * (k + 0.5)
                        pts.append((x, iv["mean"], iv["half_width"]))
                c = colors[k % len(colors)]
                ci = [p for p in pts if p[2] is not None]
                one = [p for p in pts if p[2] is None]
                if ci:
                    handles[m] = ax.errorbar(
                        [p[0] for p in ci],
                        [p[1] for p in ci],
                        yerr=[p[2] for p in ci],
                        fmt="o",
                        color=c,
                        capsize=3,
                        ms=5,
                        lw=1.2,
                    )
                if one:  # one seed: the mean alone, hollow (no interval exists)
                    h = ax.plot([p[0] for p in one], [p[1] for p in one], "o", mfc="none", color=c, ms=6)[0]
                    handles.setdefault(m, h)
            ivs = [r["metrics"][split][metric] for r in doc["rows"]]
            lo = min([0.0] + [iv["low"] for iv in ivs if iv["low"] is not None])  # percentages: from 0 ...
            hi = max([1.0] + [iv["high"] if iv["high"] is not None else iv["mean"] for iv in ivs
                              if iv["mean"] is not None])
            ax.set_ylim(lo - 0.04 * (hi - lo), hi + 0.04 * (hi - lo))  # ... or the lowest interval, whole
            ax.set_xticks(range(len(groups)), groups, fontsize=8)
            ax.set_xlim(-0.6, len(groups) - 0.4)
            ax.grid(axis="y", alpha=0.3)
            if i == 0:
                ax.set_title(split)
            if j == 0:
                ax.set_ylabel(ylabel)
    n = sorted({len(r["seeds_done"]) for r in doc["rows"]})
    fig.suptitle(
        f"{doc['name']}: mean ± 95 % CI over seeds (n = {'/'.join(map(str, n))}; hollow: n = 1) — "
        f"{doc['cells']['done']}/{doc['cells']['total']} cells",
        fontsize=12,
    )
    if handles:
        fig.legend(
            [handles[m] for m in methods if m in handles],
            [m for m in methods if m in handles],
            loc="lower center",
            ncol=min(len(methods), 6),
            frameon=False,
        )
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return str(path)
