"""Results files of an evaluation: the JSON document, the results table (markdown and JSON), and the PNG
plots of `simgrasp.evaluate.plots`.

The table (`results_table`, printed by `simgrasp evaluate` and `simgrasp demo`, and the layout of
docs/results.md) has one row per planner: for network planners the run's training record (`loss`,
`training data`: `simgrasp.train.planner.loss_record`); AP, AP0.8, AP0.4 per split (seen / similar /
novel, the splits present; precision@k averaged over k = 1..50); then the physics columns, which name
the k they average (success@1; success over the top K; physics AP and AP0.8 over k = 1..K; the analytic
AP of the same top K beside them; analytic / physics agreement); and clutter removal (GSR, DR, mean ± std
over seeds; a single seed has no spread and says so). `markdown_table` formats it; `table_json` is the
same rows for machines.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from simgrasp.io.atomic import atomic_write_json, atomic_write_text

SPLIT_ORDER = ("seen", "similar", "novel")


def _f(x: Any, digits: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(float(x))


def mean_spread(mean: Any, std: Any, n: int, digits: int = 1) -> str:
    """"m ± s" over n runs; with one run the spread is undefined and the text says so ("m (1 seed)")."""
    if not _finite(mean):
        return "–"
    if n < 2 or not _finite(std):
        return f"{mean:.{digits}f} (1 seed)" if n == 1 else f"{mean:.{digits}f} (spread undefined)"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _label(d: dict[str, Any]) -> str:
    return str(d["planner"].get("label") or d["planner"].get("name"))


def loss_text(record: dict[str, Any] | None) -> tuple[str, str]:
    """(loss, training data) cells of a network row from its training record; "–" for other planners."""
    if not record:
        return "–", "–"
    skip = {"loss", "corruption", "score", "epochs"}
    params = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in record.items() if k not in skip and v is not None)
    loss = f"{record.get('loss')}" + (f" ({params})" if params else "")
    data = f"{record.get('corruption') or 'clean'}, {record.get('score')} scores"
    if record.get("epochs") is not None:
        data += f", {record['epochs']} epochs"
    return loss, data


def _physics_k(docs: list[dict[str, Any]]) -> int | None:
    ks = {d.get("config", {}).get("physics", {}).get("top_k") for d in docs
          if any("physics" in e for e in d["aggregate"].values())}
    return ks.pop() if len(ks) == 1 else None


def results_table(docs: list[dict[str, Any]]) -> dict[str, Any]:
    """The results table as data: {"columns": [...], "rows": [{column: value}], "notes": [...]}.

    Values are numbers (percent), strings, or None where a column does not apply."""
    splits = [s for s in SPLIT_ORDER if any(s in d["aggregate"] for d in docs)]
    splits += sorted({s for d in docs for s in d["aggregate"] if s not in SPLIT_ORDER and s != "all"})
    phys = any("physics" in e for d in docs for e in d["aggregate"].values())
    clutter = any("clutter" in d for d in docs)
    network = any(d["planner"].get("kind") == "network" for d in docs)
    K = _physics_k(docs)
    kk = f"k≤{K}" if K else "k≤top-k"
    cols = ["planner"] + (["loss", "training data"] if network else [])
    for s in splits:
        cols += [f"{s} AP", f"{s} AP0.8", f"{s} AP0.4"]
    if phys:
        cols += ["success@1", f"success top-{K or 'k'}", f"phys AP {kk}", f"phys AP0.8 {kk}", f"AP {kk}", "agree"]
    if clutter:
        cols += ["GSR", "DR"]
    rows = []
    for d in docs:
        row: dict[str, Any] = {"planner": _label(d)}
        if network:
            row["loss"], row["training data"] = loss_text(d["planner"].get("loss"))
        for s in splits:
            e = d["aggregate"].get(s, {})
            row.update({f"{s} AP": e.get("AP"), f"{s} AP0.8": e.get("AP_0.8"), f"{s} AP0.4": e.get("AP_0.4")})
        if phys:
            p = d["aggregate"].get("all", {}).get("physics") or {}
            pct = (lambda v: None if v is None or not _finite(v) else 100.0 * v)
            ag = p.get("agreement", {}).get("at_scene_friction", {}).get("agreement")
            row.update({"success@1": pct(p.get("success_at_1")),
                        f"success top-{K or 'k'}": pct(p.get("topk_success_rate")),
                        f"phys AP {kk}": p.get("phys_AP"), f"phys AP0.8 {kk}": p.get("phys_AP_0.8"),
                        f"AP {kk}": p.get("analytic_topk_AP"), "agree": pct(ag)})
        if clutter:
            c = d.get("clutter") or {}
            n = int(c.get("seeds", len(c.get("per_seed", []))))
            row.update({"GSR": c.get("GSR"), "GSR_std": c.get("GSR_std") if n > 1 else None,
                        "DR": c.get("DR"), "DR_std": c.get("DR_std") if n > 1 else None, "clutter_seeds": n})
        rows.append(row)
    return {"columns": cols, "rows": rows, "notes": _notes(docs, phys, clutter, K)}


def _notes(docs: list[dict[str, Any]], phys: bool, clutter: bool, K: int | None) -> list[str]:
    rules = sorted({(d.get("config", {}).get("ap") or {}).get("contact_rule", "crossing") for d in docs})
    notes = [("AP columns: graspnetAPI protocol (percent; NMS 3 cm / 30°, top 10 per object, precision@k averaged "
              "over k = 1…50 and mu in 0.2…1.2; collision, table penetration or < 10 points = failure) on "
              f"simgrasp's exact geometry; force closure by the contact rule {' / '.join(rules)} "
              "(crossing: the labels' rule, which physics follows; graspnetapi: graspnetAPI's own).")]
    filt = {_label(d): (d.get("config", {}).get("collision_filter") or {}).get("enabled") for d in docs}
    on = [k for k, v in filt.items() if v]
    if on:
        notes.append("Collision filter: graspnet-baseline's test-time model-free check on the observed cloud (1 cm "
                     "voxels, threshold 0.01, 5 cm approach) applied to every planner's grasps but the oracle's"
                     + ("" if len(on) == len(filt) else f"; off for {', '.join(k for k in filt if k not in on)}")
                     + ".")
    else:
        notes.append("Collision filter: off (planners' grasps judged as returned).")
    if phys:
        k = K if K else "top-k"
        notes.append(f"Physics columns: the same ranked grasps, top {k} per view, executed in MuJoCo (percent); "
                     f"phys AP replaces force closure by the smallest succeeding mu and averages k = 1…{k} "
                     f"(AP {('k≤' + str(K)) if K else 'k≤top-k'} is the analytic AP of the same grasps and k); "
                     "agree = analytic and physics verdicts equal at the objects' friction.")
    if clutter:
        notes.append("GSR / DR: clutter removal (VGN protocol), mean ± sample std over seeds.")
    if any(d["planner"].get("kind") == "network" for d in docs):
        notes.append("loss / training data: the network run's resolved training record (loss and its parameters, "
                     "corruption overlay, score source, epochs).")
    return notes


def _cell(col: str, row: dict[str, Any]) -> str:
    v = row.get(col)
    if col in ("GSR", "DR"):
        return mean_spread(v, row.get(f"{col}_std"), int(row.get("clutter_seeds", 0)))
    if isinstance(v, str):
        return v
    if col == "agree":
        return _f(v, 0)
    if col.startswith("success"):
        return _f(v, 1)
    return _f(v)


def markdown_table(docs: list[dict[str, Any]]) -> str:
    """The results table in markdown (docs/results.md's layout), with its notes."""
    t = results_table(docs)
    cols = t["columns"]
    lines = ["| " + " | ".join(cols) + " |",
             "|" + "|".join("---" if c in ("planner", "loss", "training data") else "---:" for c in cols) + "|"]
    for row in t["rows"]:
        lines.append("| " + " | ".join(_cell(c, row) for c in cols) + " |")
    return "\n".join(lines + [""] + t["notes"]) + "\n"


def table_json(docs: list[dict[str, Any]]) -> dict[str, Any]:
    """The results table for machines (`--json`): the same columns and rows, NaN as null."""
    return json_safe(results_table(docs))


def json_safe(obj: Any) -> Any:
    """NaN / inf become null (JSON has no NaN): e.g. a success rate of a planner that returned no grasp."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def write_outputs(out: Path, docs: list[dict[str, Any]], plots: bool = True) -> dict[str, str]:
    """results.json (one document, or {"runs": [...]} for several), table.md, table.json and the PNGs;
    returns paths."""
    docs = [json_safe(d) for d in docs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"results": str(out / "results.json"), "table": str(out / "table.md"),
             "table_json": str(out / "table.json")}
    atomic_write_json(out / "results.json", docs[0] if len(docs) == 1 else {"runs": docs})
    atomic_write_text(out / "table.md", markdown_table(docs))
    atomic_write_json(out / "table.json", table_json(docs))
    if plots and any("all" in d["aggregate"] for d in docs):
        from simgrasp.evaluate.plots import plot_precision, plot_success_by_family

        files["precision_plot"] = str(plot_precision(docs, out / "precision_at_k.png"))
        fam = plot_success_by_family(docs, out / "success_by_family.png")
        if fam:
            files["family_plot"] = str(fam)
    return files
