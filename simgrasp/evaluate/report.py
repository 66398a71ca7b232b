"""Results files of an evaluation: the JSON document, a markdown table in the paper's layout, and the PNG
plots of `simgrasp.evaluate.plots`.

The table has one row per planner (or planner/loss): AP, AP_0.8, AP_0.4 per split (seen / similar /
novel, the splits present), then the physics columns (success@1, top-k success rate, physics AP,
analytic/physics agreement) and the clutter columns (GSR, DR) where those modes ran.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from simgrasp.io.atomic import atomic_write_json, atomic_write_text

SPLIT_ORDER = ("seen", "similar", "novel")


def _f(x: Any, digits: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def markdown_table(docs: list[dict[str, Any]]) -> str:
    """The paper's layout: rows = planners, AP columns per split, then physics and clutter columns."""
    splits = [s for s in SPLIT_ORDER if any(s in d["aggregate"] for d in docs)]
    extra = sorted({s for d in docs for s in d["aggregate"] if s not in SPLIT_ORDER and s != "all"})
    splits += extra
    phys = any("physics" in e for d in docs for e in d["aggregate"].values())
    clutter = any("clutter" in d for d in docs)
    head = ["planner"]
    for s in splits:
        head += [f"{s} AP", f"{s} AP0.8", f"{s} AP0.4"]
    if phys:
        head += ["success@1", "top-k success", "phys AP", "phys AP0.8", "agree"]
    if clutter:
        head += ["GSR", "DR"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for d in docs:
        row = [str(d["planner"].get("label") or d["planner"].get("name"))]
        for s in splits:
            e = d["aggregate"].get(s, {})
            row += [_f(e.get("AP")), _f(e.get("AP_0.8")), _f(e.get("AP_0.4"))]
        if phys:
            p = d["aggregate"].get("all", {}).get("physics")
            if p:
                ag = p.get("agreement", {}).get("at_scene_friction", {}).get("agreement")
                pct = (lambda v: None if v is None else 100 * v)
                row += [_f(pct(p["success_at_1"]), 1), _f(pct(p["topk_success_rate"]), 1), _f(p.get("phys_AP")),
                        _f(p.get("phys_AP_0.8")), _f(pct(ag), 0)]
            else:
                row += ["–"] * 5
        if clutter:
            c = d.get("clutter")
            row += [f"{c['GSR']:.1f} ± {c['GSR_std']:.1f}", f"{c['DR']:.1f} ± {c['DR_std']:.1f}"] if c else ["–", "–"]
        lines.append("| " + " | ".join(row) + " |")
    notes = ["", ("AP columns: graspnetAPI protocol (percent; NMS 3 cm / 30°, top 10 per object, top 50, "
                  "collision or < 10 points = failure, mu in 0.2…1.2) on simgrasp's exact geometry.")]
    if phys:
        k = docs[0]["config"]["physics"]["top_k"]
        notes.append(f"Physics columns: the same ranked grasps, top {k} per view, executed in MuJoCo (percent); "
                     "phys AP uses the smallest succeeding mu in place of force closure (k = 1…top-k); "
                     "agree = analytic and physics verdicts equal at the objects' friction.")
    if clutter:
        notes.append("GSR / DR: clutter removal (VGN protocol), mean ± std over seeds.")
    return "\n".join(lines + notes) + "\n"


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
    """results.json (one document, or {"runs": [...]} for several), table.md and the PNGs; returns paths."""
    docs = [json_safe(d) for d in docs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"results": str(out / "results.json"), "table": str(out / "table.md")}
    atomic_write_json(out / "results.json", docs[0] if len(docs) == 1 else {"runs": docs})
    atomic_write_text(out / "table.md", markdown_table(docs))
    if plots and any("all" in d["aggregate"] for d in docs):
        from simgrasp.evaluate.plots import plot_precision, plot_success_by_family

        files["precision_plot"] = str(plot_precision(docs, out / "precision_at_k.png"))
        fam = plot_success_by_family(docs, out / "success_by_family.png")
        if fam:
            files["family_plot"] = str(fam)
    return files
