"""The label-efficiency curve of an experiment (experiments/label_efficiency_cpu.toml): per finished cell
the share of labels kept, test AP and top-5 physics success per split with bootstrap standard errors over
the test views (and paired against the clean cell of the same seed on the same views), the clean-label
validation metrics (score AUC, angle accuracy) on held-out labelled piles, the share of informative
rows hidden (the training run's metrics.csv), the gate table (coverage of hidden rows and pseudo-label
accuracy against the hidden truth per head and γ, on the validation piles under each cell's own overlay),
and a power analysis: how many seeds a paired comparison needs to resolve a given AP effect.

    PYTHONPATH=. .venv/bin/python scripts/label_efficiency_report.py --out runs/le100 --val-scenes 100-107 \
        --val-views 0 1 --json docs/label_efficiency.json --png docs/label_efficiency.png

Validation piles choose (γ, the reading of the curve); the test sets choose nothing. Each cell's own
seed spread is unknown with one seed: the power analysis then takes the seed standard deviation from
`--seed-sd` (seen AP points; docs/experiments.md, Table I with 0.2.0: 3.7) and the between-seed
correlation of paired cells from `--seed-corr` (0.2 measured there), and says so in its output.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simgrasp.evaluate.report import json_safe
from simgrasp.experiment.stats import bootstrap_se, detectable_effect, seeds_for_power
from simgrasp.io.atomic import atomic_write_json
from simgrasp.train.validate import GATE_GAMMAS, validate_run

SPLITS = ("seen", "similar", "novel")


def _ids(text: list[str]) -> list[int]:
    out: list[int] = []
    for t in text:
        a, sep, b = t.partition("-")
        out += list(range(int(a), int(b) + 1)) if sep else [int(a)]
    return out


def per_view(doc: dict[str, Any]) -> tuple[list[float], list[list[int]]]:
    """Per test view (in the document's order): AP (percent) and the top-k trial outcomes."""
    ap, success = [], []
    for scene in doc["scenes"]:
        for v in scene["views"]:
            ap.append(100.0 * float(np.mean(v["precision"])))
            success.append([int(x) for x in (v.get("physics") or {}).get("success", [])])
    return ap, success


def topk_rate(success: list[list[int]], idx: np.ndarray | None = None) -> float:
    pick = success if idx is None else [success[i] for i in idx]
    alls = [x for s in pick for x in s]
    return 100.0 * float(np.mean(alls)) if alls else float("nan")


def topk_se(success: list[list[int]], n_boot: int = 2000, seed: int = 0) -> float:
    if len(success) < 2:
        return float("nan")
    rng = np.random.default_rng(seed)
    vals = [topk_rate(success, rng.integers(0, len(success), len(success))) for _ in range(n_boot)]
    return float(np.nanstd(vals, ddof=1))


def kept_share(slug: str, overlays: dict[str, Any], seed: int) -> float:
    """Share of (point, view) label units kept: 1 − the overlay's measured hidden share (κ1 for MCAR; the
    missing-object control hides κ of the objects, whose share of the units differs)."""
    if slug == "clean":
        return 1.0
    ratios = (overlays.get(f"{slug}/s{seed}") or {}).get("ratios") or {}
    hidden = ratios.get("hidden", ratios.get("missing"))
    return 1.0 - float(hidden if hidden is not None else slug.rsplit("-", 1)[1])


def last_metrics(run: Path) -> dict[str, str]:
    rows = list(csv.DictReader((run / "metrics.csv").read_text().splitlines()))
    return rows[-1] if rows else {}


def cell_report(cell: Path, data: Path, val_scenes: list[int], val_views: list[int] | None,
                overlays: dict[str, Any]) -> dict[str, Any]:
    inputs = json.loads((cell / "cell.json").read_text())["inputs"]
    corruption = inputs["train"].get("corruption")
    rec: dict[str, Any] = {"cell": str(cell), "slug": inputs["corruption"]["slug"], "seed": inputs["seed"],
                           "method": inputs["method"]["method"], "corruption": corruption,
                           "kept": kept_share(inputs["corruption"]["slug"], overlays, inputs["seed"])}
    rec["timing"] = json.loads((cell / "timing.json").read_text()) if (cell / "timing.json").is_file() else None
    rec["test"] = {}
    for split in SPLITS:
        p = cell / f"eval_{split}.json"
        if not p.is_file():
            continue
        ap, succ = per_view(json.loads(p.read_text()))
        rec["test"][split] = {"views": len(ap), "AP": float(np.mean(ap)), "AP_se": bootstrap_se(ap),
                              "topk": topk_rate(succ), "topk_se": topk_se(succ), "ap_per_view": ap,
                              "success_per_view": succ}
    last = last_metrics(cell / "run")
    rec["train_metrics"] = {k: last.get(k) for k in last if k.startswith(("hidden_informative", "lu_", "missing_rows",
                                                                        "labeled_seed", "loss"))}
    val = validate_run(cell / "run", data, val_scenes, val_views)
    rec["validation"] = {k: val[k] for k in ("score_auc", "angle_acc", "objectness_acc", "rows", "angle_rows",
                                             "positive_share", "samples", "steps")}
    if corruption is not None:
        rec["gate"] = validate_run(cell / "run", data, val_scenes, val_views, corruption=corruption)["gate"]
        rec["crop_share"] = crop_share(cell / "run", data, val_scenes, val_views, corruption)
    return rec


def reference(config: Path, out: Path, planner: str, seed: int = 0) -> dict[str, Any]:
    """A reference planner on the experiment's own test views (the same evaluation config), its documents
    cached as OUT/reference_<planner>_<split>.json; per split AP and top-k with bootstrap SEs."""
    import dataclasses

    from simgrasp.evaluate.planners import make_planner
    from simgrasp.evaluate.report import json_safe
    from simgrasp.evaluate.runner import evaluate_planner
    from simgrasp.experiment.config import load_experiment
    from simgrasp.stages.experiment.grid import prepare_data

    cfg = load_experiment(config)
    data = prepare_data(cfg, out / "data", workers=1)
    res: dict[str, Any] = {"planner": planner, "seed": seed}
    for test in data.tests:
        p = out / f"reference_{planner}_{test.split}.json"
        if not p.is_file():
            ecfg = dataclasses.replace(cfg.evaluate, split=test.split)
            doc = evaluate_planner(test.path, make_planner(planner, seed=seed), ecfg, library=test.library).document
            atomic_write_json(p, json_safe(doc))
        ap, succ = per_view(json.loads(p.read_text()))
        res[test.split] = {"views": len(ap), "AP": float(np.mean(ap)), "AP_se": bootstrap_se(ap),
                           "topk": topk_rate(succ), "topk_se": topk_se(succ), "ap_per_view": ap}
    return res


def versus_reference(recs: list[dict[str, Any]], ref: dict[str, Any]) -> dict[str, Any]:
    """Each cell's AP minus the reference planner's on the same views, with the paired bootstrap SE."""
    out: dict[str, Any] = {}
    for r in recs:
        for split, t in r["test"].items():
            b = ref.get(split)
            if b is None or len(b["ap_per_view"]) != len(t["ap_per_view"]):
                continue
            out.setdefault(f"{r['slug']}/{r['method']}/s{r['seed']}", {})[split] = {
                "AP": t["AP"] - b["AP"], "AP_se": bootstrap_se(t["ap_per_view"], paired_with=b["ap_per_view"]),
                "topk": t["topk"] - b["topk"]}
    return out


@torch.no_grad()
def crop_share(run: Path, data: Path, scene_ids: list[int], views: list[int] | None, corruption: str,
               fractions: tuple[float, ...] = (0.0, 0.5)) -> dict[str, Any]:
    """Share of informative OperationNet rows (clean-graspable (seed, depth) rows of the cropped view) and
    of informative view rows (a good grasp at that view) that the overlay hid, when `fraction` of the
    labelled seeds are cropped along their best observed view (`label_view_index`; 0: graspnet-baseline,
    every seed along its predicted view), with the run's network choosing the seeds and predicted views."""
    from simgrasp.data import DataConfig, GraspDataset, collate, label_view_index, seed_targets
    from simgrasp.model import build_model
    from simgrasp.train.checkpoint import load_checkpoint
    from simgrasp.train.loss import head_rows
    from simgrasp.train.planner import _net_from_dict

    doc = load_checkpoint(run / "checkpoint.pt")
    net = _net_from_dict(doc["net"])
    model = build_model(net, seed=0)
    model.load_state_dict(doc["model"])
    model.eval()
    conf = doc["config"]
    far = conf["data"]["far_seeds"]
    ds = GraspDataset(data, net, DataConfig(num_points=net.num_points, score=conf["data"]["score"], far_seeds=far),
                      corruption=corruption, scene_ids=scene_ids, views=views)
    out: dict[str, Any] = {}
    for f in fractions:
        n = {"angle": [0, 0], "view": [0, 0]}
        gen = torch.Generator().manual_seed(0)
        for i in range(len(ds)):
            b = collate([ds[i]])
            o = model(b["points"], view_fn=lambda x, bb=b, g=gen, ff=f: label_view_index(bb, x, ff, g))
            rows = head_rows(o, seed_targets(b, o, far), conf.get("supervision", "best-angle"))
            for head, acc in n.items():
                r = rows[head]
                inf = r.truth > 0 if head == "view" else r.truth >= 0
                acc[0] += int((inf & r.hidden).sum())
                acc[1] += int(inf.sum())
        out[f"{f:g}"] = {h: {"hidden": a, "informative": b, "share": a / b if b else float("nan")}
                         for h, (a, b) in n.items()}
    return out


def paired(recs: list[dict[str, Any]]) -> None:
    """Each cell's test metrics minus the clean cell of its seed and method, on the same views."""
    clean = {(r["seed"], r["method"]): r for r in recs if r["slug"] == "clean"}
    for r in recs:
        base = clean.get((r["seed"], r["method"]))
        if base is None or r is base:
            continue
        r["minus_clean"] = {}
        for split, t in r["test"].items():
            b = base["test"].get(split)
            if b is None or len(b["ap_per_view"]) != len(t["ap_per_view"]):
                continue
            r["minus_clean"][split] = {"AP": t["AP"] - b["AP"],
                                       "AP_se": bootstrap_se(t["ap_per_view"], paired_with=b["ap_per_view"]),
                                       "topk": t["topk"] - b["topk"]}
        for k in ("score_auc", "angle_acc"):
            r["minus_clean"][k] = r["validation"][k] - base["validation"][k]


def versus_baseline(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Each non-baseline method minus the baseline of the same corruption and seed, on the same test views:
    paired AP differences with the paired view-bootstrap SE (the methods' rows of Tables I and II)."""
    base = {(r["slug"], r["seed"]): r for r in recs if r["method"] == "baseline"}
    out: dict[str, Any] = {}
    for r in recs:
        b = base.get((r["slug"], r["seed"]))
        if r["method"] == "baseline" or b is None:
            continue
        per = {}
        for split, t in r["test"].items():
            bt = b["test"].get(split)
            if bt is not None and len(bt["ap_per_view"]) == len(t["ap_per_view"]):
                per[split] = {"AP": t["AP"] - bt["AP"],
                              "AP_se": bootstrap_se(t["ap_per_view"], paired_with=bt["ap_per_view"]),
                              "topk": t["topk"] - bt["topk"]}
        per["score_auc"] = r["validation"]["score_auc"] - b["validation"]["score_auc"]
        per["angle_acc"] = r["validation"]["angle_acc"] - b["validation"]["angle_acc"]
        out[f"{r['slug']} s{r['seed']}: {r['method']} − baseline"] = per
    return out


def power(recs: list[dict[str, Any]], seed_sd: float, seed_corr: float) -> dict[str, Any]:
    """Seeds a paired comparison needs (80 % power, two-sided 5 %) for AP effects of 1, 2, 5 and 10 points.

    The sd of a paired seed difference is measured where rows have two seeds or more: directly, as the sd
    over seeds of (κ row − clean) for the baseline; else from the rows' own seed sd and `seed_corr`; else
    both are assumed (`seed_sd`, `seed_corr`)."""
    seeds = sorted({r["seed"] for r in recs})
    by: dict[tuple[str, str], dict[int, float]] = {}
    for r in recs:
        if "seen" in r["test"]:
            by.setdefault((r["slug"], r["method"]), {})[r["seed"]] = r["test"]["seen"]["AP"]
    sds = [float(np.std(list(v.values()), ddof=1)) for v in by.values() if len(v) >= 2]
    clean = by.get(("clean", "baseline"), {})
    diff_sds = {}
    for (slug, method), v in by.items():
        common = sorted(set(v) & set(clean))
        if slug != "clean" and method == "baseline" and len(common) >= 2:
            diff_sds[slug] = float(np.std([v[k] - clean[k] for k in common], ddof=1))
    sd = float(np.mean(sds)) if sds else seed_sd
    if diff_sds:
        # Var(a − b) measured over seeds: the test views' own sampling is inside it.
        sd_diff = float(np.mean(list(diff_sds.values())))
        source = (f"measured over seeds: paired (κ − clean) sd {', '.join(f'{k} {v:.2f}' for k, v in diff_sds.items())}"
                  f"; seed sd of a row {sd:.2f}")
    else:
        sd_diff = sd * math.sqrt(2.0 * (1.0 - seed_corr))
        source = (f"measured seed sd {sd:.2f}, assumed correlation {seed_corr}" if sds
                  else f"assumed: seed sd {seed_sd} AP points, correlation {seed_corr}")
    view_se = [r["test"]["seen"]["AP_se"] for r in recs if "seen" in r["test"]]
    return {"seeds_run": seeds, "sd_source": source, "seed_sd": sd, "seed_corr": seed_corr, "sd_diff": sd_diff,
            "paired_sd_by_row": diff_sds,
            "view_bootstrap_se_seen_AP": float(np.mean(view_se)) if view_se else None,
            "seeds_needed": {f"{e:g}": seeds_for_power(e, sd_diff) for e in (1.0, 2.0, 5.0, 10.0)},
            "detectable_at": {str(n): detectable_effect(n, sd_diff) for n in (3, 5, 10, 20)}}


def plot(recs: list[dict[str, Any]], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def test(split: str, key: str):
        return lambda r: (r["test"].get(split, {}).get(key), r["test"].get(split, {}).get(f"{key}_se"))

    panels = [("seen AP", test("seen", "AP")), ("similar AP", test("similar", "AP")), ("novel AP", test("novel", "AP")),
              ("seen top-5 physics success %", test("seen", "topk")),
              ("validation score AUC (clean labels)", lambda r: (r["validation"]["score_auc"], None)),
              ("validation angle accuracy (clean labels)", lambda r: (r["validation"]["angle_acc"], None))]
    fig, grid = plt.subplots(2, 3, figsize=(12, 6.4))
    axes = grid.ravel()
    for ax, (title, get) in zip(axes, panels):
        for control in (False, True):
            pts = sorted((r["kept"], *get(r)) for r in recs if (r["slug"].startswith("missing-object")) == control
                         and r["method"] == "baseline" and get(r)[0] is not None
                         and (r["slug"] == "clean" or r["slug"].startswith("missing")) and r["seed"] == 0)
            if not pts:
                continue
            x, y, e = zip(*pts)
            ax.errorbar(x, y, yerr=[0 if v is None or not math.isfinite(v) else v for v in e],
                        fmt="s" if control else "o-", color="tab:red" if control else "tab:blue", capsize=3,
                        label="missing-object (control)" if control else "MCAR missing")
        ax.set_xscale("log")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    for ax in axes[3:]:
        ax.set_xlabel("share of labels kept (1 − κ1)")
    fig.suptitle("Label-efficiency curve (baseline loss, seed 0; error bars: bootstrap SE over test views)",
                 fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


def _f(v: Any, d: int = 2) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{d}f}"


def markdown(doc: dict[str, Any]) -> str:
    """The tables of the report (docs/experiments.md, "Label-efficiency curve")."""
    recs = sorted(doc["cells"], key=lambda r: (r["seed"], r["slug"].startswith("missing-object"), -r["kept"]))
    lines = ["| row | seed | labels kept | " + " | ".join(f"{s} AP" for s in SPLITS) + " | seen top-5 % | "
             "similar top-5 % | novel top-5 % | val score AUC | val angle acc | seen AP − clean |",
             "|---|---:|---:|" + "---:|" * 9]
    for r in recs:
        t = r["test"]
        mc = (r.get("minus_clean") or {}).get("seen")
        row = r["slug"] if r["method"] == "baseline" else f"{r['slug']} {r['method']}"
        lines.append(f"| {row} | {r['seed']} | {100 * r['kept']:.1f} % | " + " | ".join(
            f"{_f(t[s]['AP'])} ± {_f(t[s]['AP_se'])}" if s in t else "–" for s in SPLITS) + " | " + " | ".join(
            f"{_f(t[s]['topk'], 1)} ± {_f(t[s]['topk_se'], 1)}" if s in t else "–" for s in SPLITS)
            + f" | {_f(r['validation']['score_auc'], 3)} | {_f(r['validation']['angle_acc'], 3)} | "
            + (f"{mc['AP']:+.2f} ± {_f(mc['AP_se'])}" if mc else "–") + " |")
    lines += ["", "| method − baseline (same overlay, seed and views) | " + " | ".join(f"{s} AP" for s in SPLITS)
              + " | val score AUC | val angle acc |", "|---|" + "---:|" * 5]
    for cid, per in sorted(doc.get("versus_baseline", {}).items()):
        lines.append(f"| {cid} | " + " | ".join(f"{per[s]['AP']:+.2f} ± {_f(per[s]['AP_se'])}" if s in per else "–"
                                                 for s in SPLITS)
                     + f" | {per['score_auc']:+.3f} | {per['angle_acc']:+.3f} |")
    gammas = [f"{g:g}" for g in doc["gammas"]]
    lines += ["", ("Each γ column: coverage of the hidden rows L_u takes / pseudo-label accuracy against the hidden "
                   "truth / the same on rows whose truth holds a grasp (– : no row)."), "",
              "| row | head | hidden rows L_u takes | " + " | ".join(f"γ {g}" for g in gammas) + " |",
              "|---|---|---:|" + "---|" * len(gammas)]
    for r in recs:
        for head, per in (r.get("gate") or {}).items():
            rows = next(iter(per.values()))["rows"]
            cells = [f"{_f(per[g]['coverage'], 3)} / {_f(per[g]['accuracy'], 3)} / {_f(per[g]['accuracy_pos'], 3)}"
                     for g in gammas]
            lines.append(f"| {r['slug']} s{r['seed']} | {head} | {rows} | " + " | ".join(cells) + " |")
    lines += ["", ("| row | informative OperationNet rows hidden, predicted-view crop (f = 0) | f = 0.5 (best observed "
                   "view for half the labelled seeds) | informative view rows hidden (f = 0) "
                   "| during training (f = 0) |"),
              "|---|---:|---:|---:|---:|"]
    for r in recs:
        cs = r.get("crop_share")
        if cs:
            tm = r["train_metrics"].get("hidden_informative_angle")
            lines.append(f"| {r['slug']} s{r['seed']} | {100 * cs['0']['angle']['share']:.1f} % | "
                         f"{100 * cs['0.5']['angle']['share']:.1f} % | {100 * cs['0']['view']['share']:.1f} % | "
                         f"{_f(100 * float(tm), 1) if tm not in (None, '') else '–'} % |")
    pw = doc["power"]
    lines += ["", (f"Power (paired t, two-sided 5 %, 80 %): sd of a paired seed difference {pw['sd_diff']:.2f} AP "
                   f"({pw['sd_source']}); view-bootstrap SE of one network's seen AP "
                   f"{_f(pw['view_bootstrap_se_seen_AP'])}."),
              "", "| AP effect | seeds needed |", "|---:|---:|"]
    lines += [f"| {e} | {n if n is not None else '> 10 000'} |"
              for e, n in sorted(pw["seeds_needed"].items(), key=lambda kv: float(kv[0]))]
    lines += ["", "| seeds | smallest AP effect detected at 80 % |", "|---:|---:|"]
    lines += [f"| {n} | {e:.1f} |" for n, e in sorted(pw["detectable_at"].items(), key=lambda kv: int(kv[0]))]
    if "reference" in doc:
        ref = doc["reference"]
        lines += ["", "| planner | " + " | ".join(f"{s} AP" for s in SPLITS) + " | "
                  + " | ".join(f"{s} top-5 %" for s in SPLITS) + " |", "|---|" + "---:|" * 6]
        lines.append(f"| {ref['planner']} | "
                     + " | ".join(f"{_f(ref[s]['AP'])} ± {_f(ref[s]['AP_se'])}" for s in SPLITS)
                     + " | " + " | ".join(f"{_f(ref[s]['topk'], 1)} ± {_f(ref[s]['topk_se'], 1)}" for s in SPLITS)
                     + " |")
        lines += ["", "| network − " + ref["planner"] + " (same views) | "
                  + " | ".join(f"{s} AP" for s in SPLITS) + " |",
                  "|---|" + "---:|" * 3]
        for cid, per in sorted(doc["versus_reference"].items()):
            lines.append(f"| {cid} | " + " | ".join(f"{per[s]['AP']:+.2f} ± {_f(per[s]['AP_se'])}" if s in per else "–"
                                                     for s in SPLITS) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="the experiment's output folder")
    ap.add_argument("--val-scenes", nargs="+", required=True, help="held-out labelled scene ids, e.g. 100-107")
    ap.add_argument("--val-views", nargs="*", type=int, default=None)
    ap.add_argument("--seed-sd", type=float, default=3.7)
    ap.add_argument("--seed-corr", type=float, default=0.2)
    ap.add_argument("--json", type=Path, required=True)
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--md", type=Path, default=None, help="the report's tables as markdown")
    ap.add_argument("--config", type=Path, default=None,
                    help="the experiment's TOML (for --reference, and for data it reads from elsewhere)")
    ap.add_argument("--reference", default=None, help="a reference planner on the same test views, e.g. analytic")
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = args.out / "data" / "train"
    if args.config is not None:
        # An experiment that reads existing data ([dataset] path) keeps no data folder of its own.
        from simgrasp.experiment.config import load_experiment
        from simgrasp.stages.experiment.grid import prepare_data

        data = Path(prepare_data(load_experiment(args.config), args.out / "data").train)
    overlays = json.loads((args.out / "experiment.json").read_text()).get("overlays", {})
    recs = []
    for cell in sorted(args.out.glob("cells/*/*/s*")):
        if (cell / "result.json").is_file():
            # One report per cell, kept beside it: a finished cell's numbers do not change.
            cache = cell / "label_efficiency.json"
            key = {"val_scenes": _ids(args.val_scenes), "val_views": args.val_views,
                   "result": json.loads((cell / "result.json").read_text())["key"]}
            old = json.loads(cache.read_text()) if cache.is_file() else {}
            if old.get("key") != key:
                old = {"key": key, "report": cell_report(cell, data, _ids(args.val_scenes), args.val_views, overlays)}
                old = json_safe(old)
                atomic_write_json(cache, old)
            recs.append(old["report"])
            print(f"{recs[-1]['slug']:22s} kept {recs[-1]['kept']:.2f} " + " ".join(
                f"{s} AP {t['AP']:.2f}±{t['AP_se']:.2f} top5 {t['topk']:.1f}" for s, t in recs[-1]["test"].items())
                + f" | val AUC {recs[-1]['validation']['score_auc']:.3f}"
                f" angle {recs[-1]['validation']['angle_acc']:.3f}",
                flush=True)
    paired(recs)
    doc = {"experiment": str(args.out), "val_scenes": _ids(args.val_scenes), "val_views": args.val_views,
           "gammas": list(GATE_GAMMAS), "cells": recs, "power": power(recs, args.seed_sd, args.seed_corr),
           "versus_baseline": versus_baseline(recs)}
    if args.reference:
        if args.config is None:
            ap.error("--reference needs --config (the experiment's TOML)")
        ref = reference(args.config, args.out, args.reference)
        doc["reference"] = ref
        doc["versus_reference"] = versus_reference(recs, ref)
        print(f"{args.reference}: " + " ".join(f"{s} AP {ref[s]['AP']:.2f}±{ref[s]['AP_se']:.2f} top5 "
                                               f"{ref[s]['topk']:.1f}±{ref[s]['topk_se']:.1f}"
                                               for s in SPLITS if s in ref), flush=True)
    atomic_write_json(args.json, json_safe(doc))
    if args.md:
        args.md.write_text(markdown(json_safe(doc)))
    if args.png:
        plot(recs, args.png)


if __name__ == "__main__":
    main()
