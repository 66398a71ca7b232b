"""The experiment's aggregate: results.json, table.md, table.csv (and table.png via `plots`).

Layout of the paper's tables: rows = κ1 (Table I) or κ2 × ε (Table II), the clean row (κ = 0) first,
× method; columns AP, AP0.8, AP0.4 on seen / similar / novel; then the physics columns on the same
test views (top-k physics success, physics AP); then the paired differences method − baseline per
seed; then every method's resolved loss parameters. Every number is mean ± 95 % Student-t half-width
over the seeds finished so far (`simgrasp.experiment.stats`), with n stated.

results.json holds no paths, timings or host names, so the same experiment gives the same bytes
wherever and however (workers, interruptions) it ran.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from simgrasp.experiment.cells import corruptions
from simgrasp.experiment.config import ExperimentConfig
from simgrasp.experiment.data import AP_METRICS, PHYSICS_METRICS
from simgrasp.experiment.stats import LEVEL, paired_difference, t_interval
from simgrasp.io.atomic import atomic_write_json, atomic_write_text

RESULTS_KIND = "experiment-results"
RESULTS_SCHEMA_VERSION = 1
METRICS = tuple(k for k, _ in AP_METRICS + PHYSICS_METRICS)
HEADER = dict(AP_METRICS + PHYSICS_METRICS)
TITLES = {
    "missing": "Table I: missing ground truth (κ1 of the labels hidden, MCAR)",
    "noisy": "Table II: noisy ground truth (κ2 of the labels with rotation and width × ε)",
}


def _values(results: dict[str, Any], cells: list[str], split: str, metric: str) -> dict[int, Any]:
    out = {}
    for cid in cells:
        r = results.get(cid)
        if r is not None:
            out[int(cid.rsplit("/s", 1)[1])] = r["metrics"][split].get(metric)
    return out


def _row(
    row: Any,
    method: str,
    cells: list[str],
    results: dict[str, Any],
    splits: list[str],
    base_cells: list[str] | None,
) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "corruption": row.to_json(),
        "method": method,
        "seeds_done": sorted(int(c.rsplit("/s", 1)[1]) for c in cells if c in results),
        "metrics": {},
        "paired": {},
    }
    for split in splits:
        entry["metrics"][split] = {}
        for m in METRICS:
            vals = _values(results, cells, split, m)
            entry["metrics"][split][m] = {
                **t_interval(vals.values()).to_json(),
                "values": {str(s): v for s, v in sorted(vals.items())},
            }
            if base_cells is not None:
                pd = paired_difference(vals, _values(results, base_cells, split, m))
                entry["paired"].setdefault(split, {})[m] = pd.to_json()
    if base_cells is None:
        del entry["paired"]
    return entry


def aggregate_results(
    cfg: ExperimentConfig,
    data: Any,
    methods: dict[str, dict[str, Any]],
    tasks: list[Any],
    results: dict[str, Any],
) -> dict[str, Any]:
    """The results document of the cells finished so far (see the module docstring)."""
    splits = [t.split for t in data.tests]
    rows = []
    g = cfg.grid
    for row in corruptions(g.table, g.kappa, g.factor, g.controls):

        def cells(method: str, slug: str = row.slug) -> list[str]:
            return [f"{slug}/{method}/s{s}" for s in g.seeds]

        for method in g.methods:
            base = None if method == g.baseline else cells(g.baseline)
            rows.append(_row(row, method, cells(method), results, splits, base))
    views = {}
    for t in data.tests:
        done = [r["metrics"][t.split]["views"] for r in results.values()]
        views[t.split] = {"scenes": t.scenes, "views": done[0] if done else None}
    ev, tr = cfg.evaluate, cfg.train
    steps = sorted({r["train"]["steps"] for r in results.values()})
    return {
        "kind": RESULTS_KIND,
        "schema_version": RESULTS_SCHEMA_VERSION,
        "name": cfg.name,
        "table": g.table,
        "interval": {
            "level": LEVEL,
            "method": "Student t over seeds: mean ± t·s/√n; n = 1: spread undefined",
        },
        "baseline": g.baseline,
        "seeds": list(g.seeds),
        "splits": splits,
        "cells": {"total": len(tasks), "done": len(results)},
        "data": data.to_json(),
        "test_views": views,
        "evaluation": {
            "views": None if ev.view_ids is None else list(ev.view_ids),
            "physics_top_k": ev.physics.top_k,
            "physics_ap": ev.physics.physics_ap,
            "trial": ev.physics.trial,
        },
        "training": {
            "net": tr.net_config.name,
            "epochs": tr.epochs,
            "steps": steps,
            "lr_schedule": cfg.lr_schedule,
            "batch_size": tr.batch_size,
            "score": tr.score,
        },
        "methods": methods,
        "rows": rows,
        # Per finished cell: its key (the hash of its inputs), the training it ran and the digest of its
        # evaluations, so that two runs of one experiment can be compared cell by cell.
        "finished": {
            cid: {
                "key": r["key"],
                "train": r["train"],
                "digests": {s: r["metrics"][s]["digest"] for s in splits},
            }
            for cid, r in sorted(results.items())
        },
    }


def _kappa_cols(doc: dict[str, Any], c: dict[str, Any]) -> list[str]:
    if c["model"] is None:
        return ["0 (clean)"] if doc["table"] == "missing" else ["0 (clean)", "–"]
    k = f"{100 * c['kappa']:g} %"
    if c["model"] not in ("missing", "noisy"):  # a control row names its overlay model
        k = f"{k} {c['model']}"
    return [k] if doc["table"] == "missing" else [k, f"{c['factor']:g}" if c.get("factor") is not None else "–"]


def _cell_text(iv: dict[str, Any], n_row: int, paired: bool = False) -> str:
    if iv["mean"] is None:
        return "–"
    if iv["half_width"] is None:
        text = f"{iv['mean']:+.2f} (±undef.)" if paired else f"{iv['mean']:.2f} (±undef.)"
    else:
        text = (
            f"{iv['mean']:+.2f} ± {iv['half_width']:.2f}"
            if paired
            else f"{iv['mean']:.2f} ± {iv['half_width']:.2f}"
        )
    if paired and iv.get("sign") not in (None, "undefined"):
        text += f" ({iv['sign']})"
    return text + (f" [n={iv['n']}]" if iv["n"] != n_row else "")


def _table(doc: dict[str, Any], metrics: tuple[str, ...], paired: bool) -> list[str]:
    kcols = ["κ1"] if doc["table"] == "missing" else ["κ2", "ε"]
    head = kcols + ["method", "n"] + [f"{s} {HEADER[m]}" for s in doc["splits"] for m in metrics]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join(["---"] * (len(kcols) + 1) + ["---:"] * (len(head) - len(kcols) - 1)) + "|",
    ]
    for r in doc["rows"]:
        if paired and "paired" not in r:
            continue
        src = r["paired"] if paired else r["metrics"]
        n = len(r["seeds_done"])
        if paired:
            n = max((src[s][m]["n"] for s in doc["splits"] for m in metrics), default=0)
        cells = [_cell_text(src[s][m], n, paired) for s in doc["splits"] for m in metrics]
        name = f"{r['method']} − {doc['baseline']}" if paired else r["method"]
        lines.append("| " + " | ".join(_kappa_cols(doc, r["corruption"]) + [name, str(n)] + cells) + " |")
    return lines


def markdown(doc: dict[str, Any]) -> str:
    """table.md: the paper's layout, the physics columns, the paired differences and the methods."""
    from simgrasp.experiment.methods import describe_params

    tv = doc["test_views"]
    ev, tr = doc["evaluation"], doc["training"]
    sizes = ", ".join(
        f"{s} {tv[s]['scenes']} scenes / {tv[s]['views'] if tv[s]['views'] is not None else '?'} views"
        for s in doc["splits"]
    )
    steps = ", ".join(map(str, tr["steps"])) or "?"
    intro = [
        (
            f"Cells finished: {doc['cells']['done']} / {doc['cells']['total']}. Each entry: mean ± "
            f"half-width of the {100 * doc['interval']['level']:g} % Student-t interval over seeds "
            "(n = seeds finished; [n=k] where a metric is defined for fewer; '±undef.' where n = 1: one "
            "seed has no spread)."
        ),
        (
            f"Test sets: {sizes}. Seeds: {doc['seeds']} (a seed fixes the overlay, the initialisation and "
            "the sample order; intervals cover that randomness on these fixed test views, not test-scene "
            "sampling)."
        ),
        (
            f"Training: `{tr['net']}` network, {tr['epochs']} epochs ({steps} steps), lr schedule "
            f"`{tr['lr_schedule']}`, batch {tr['batch_size']}, score labels `{tr['score']}` (the score the "
            "overlays corrupt)."
        ),
        (
            f"Physics: the top {ev['physics_top_k']} grasps of each view executed in MuJoCo (`{ev['trial']}` "
            f"trials); top-k success in percent; physics AP over k ≤ {ev['physics_top_k']}."
        ),
    ]
    sign = (
        "Sign: + or − when the whole 95 % interval of the per-seed differences lies on that side of 0, "
        "otherwise 'not resolved'."
    )
    lines = [
        f"# {doc['name']}: {TITLES[doc['table']]}",
        "",
        *intro,
        "",
        "## AP (graspnetAPI protocol, percent)",
        "",
        *_table(doc, tuple(k for k, _ in AP_METRICS), False),
        "",
        "## Physics on the same test views",
        "",
        *_table(doc, tuple(k for k, _ in PHYSICS_METRICS), False),
        "",
        f"## Paired differences: method − {doc['baseline']} on the same seeds",
        "",
        sign,
        "",
        *_table(doc, tuple(k for k, _ in AP_METRICS), True),
        "",
        *_table(doc, tuple(k for k, _ in PHYSICS_METRICS), True),
        "",
        "## Methods (resolved loss parameters)",
        "",
        "| method | parameters | what |",
        "|---|---|---|",
    ]
    for name, rec in doc["methods"].items():
        lines.append(f"| {name} | {describe_params(rec)} | {rec['summary']} |")
    return "\n".join(lines) + "\n"


def csv_text(doc: dict[str, Any]) -> str:
    """table.csv: one line per (row, method, split, metric) with the interval and the paired difference."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "table",
            "kappa",
            "factor",
            "method",
            "split",
            "metric",
            "n",
            "mean",
            "half_width",
            "low",
            "high",
            "values",
            "paired_n",
            "paired_mean",
            "paired_half_width",
            "paired_sign",
            "loss_params",
        ]
    )
    from simgrasp.experiment.methods import describe_params

    for r in doc["rows"]:
        c = r["corruption"]
        for s in doc["splits"]:
            for m in METRICS:
                iv = r["metrics"][s][m]
                pd = r.get("paired", {}).get(s, {}).get(m, {})
                vals = ";".join(f"{k}:{v}" for k, v in iv["values"].items())
                w.writerow(
                    [
                        doc["table"],
                        c["kappa"],
                        "" if c["factor"] is None else c["factor"],
                        r["method"],
                        s,
                        m,
                        iv["n"],
                        _num(iv["mean"]),
                        _num(iv["half_width"]),
                        _num(iv["low"]),
                        _num(iv["high"]),
                        vals,
                        pd.get("n", ""),
                        _num(pd.get("mean")),
                        _num(pd.get("half_width")),
                        pd.get("sign", ""),
                        describe_params(doc["methods"][r["method"]]),
                    ]
                )
    return buf.getvalue()


def _num(x: Any) -> str:
    return "" if x is None else repr(float(x))


def write_aggregate(
    out: Path,
    cfg: ExperimentConfig,
    data: Any,
    methods: dict[str, dict[str, Any]],
    tasks: list[Any],
    results: dict[str, Any],
    plot: bool = True,
) -> dict[str, str]:
    """Write results.json, table.md, table.csv (and table.png) into `out` atomically; returns their paths."""
    doc = aggregate_results(cfg, data, methods, tasks, results)
    out = Path(out)
    files = {"results": out / "results.json", "table": out / "table.md", "csv": out / "table.csv"}
    atomic_write_json(files["results"], doc)
    atomic_write_text(files["table"], markdown(doc))
    atomic_write_text(files["csv"], csv_text(doc))
    if plot:
        from simgrasp.experiment.plots import plot_results

        files["plot"] = Path(plot_results(doc, out / "table.png"))
    return {k: str(v) for k, v in files.items()}
