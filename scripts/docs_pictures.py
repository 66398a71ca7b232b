"""Regenerate the pictures shipped in docs/ from real runs (the lead reruns this after merges).

* `--demo DEMO_OUT`: docs/demo_precision.png and docs/demo_executed_grasps.png (docs/results.md) drawn
  again from a finished `simgrasp demo --out DEMO_OUT` (its eval/results.json; the planners are rebuilt
  from their descriptions and re-plan the rendered view, `simgrasp.evaluate.demo.render_executed`), so
  the pictures follow the plotting code without rerunning the demo;
* `--pile DATASET --scene I`: docs/pile.png, a settled pile with physics-verified labels drawn in their
  outcome colours (up to 2 successes and 1 failure per object, the first in cell order), with title and
  legend.

    .venv/bin/python scripts/docs_pictures.py --demo demo_out --pile data/pile7 --scene 0
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parents[1] / "docs"


def pile_picture(dataset: Path, scene: int, out: Path) -> Path:
    from simgrasp.assets.library import Library
    from simgrasp.core.vocabulary import SUCCESS
    from simgrasp.evaluate.plots import ExecutedPanel, plot_executed_grasps, render_outcomes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import load_scene_labels
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(dataset)
    spec = SceneSpec.from_json(dset.scene_json(scene))
    lib = Library.load(dset.meta.get("library_root"))
    L = load_scene_labels(dataset, scene)
    obj = L.point_object_id[L.cell_indices(L.phys_cell)[0]]
    ok = L.phys_outcome == SUCCESS
    pick = []
    for i in range(L.n_objects):
        rows = np.flatnonzero(obj == i)
        pick += list(rows[ok[rows]][:2]) + list(rows[~ok[rows]][:1])
    pick = np.array(sorted(pick), dtype=np.int64)
    grasps = L.to_graspset(L.phys_cell[pick], np.zeros(len(pick)))
    img = render_outcomes(spec, lib, grasps, ok[pick], size=(960, 720), distance=0.55)
    panel = ExecutedPanel(img, "physics-verified labels", f"{dataset.name} scene {scene}: {L.n_objects} objects, "
                          "up to 2 held and 1 failed label per object", ok[pick])
    return plot_executed_grasps([panel], out, f"A settled {L.n_objects}-object pile with labels verified in MuJoCo")


def _planner(desc: dict):
    from simgrasp.evaluate.planners import AnalyticPlanner, OraclePlanner, RandomPlanner
    from simgrasp.train.planner import NetworkPlanner

    label, kind = desc.get("label") or desc["name"], desc.get("kind")
    if kind == "network":
        return NetworkPlanner(desc["path"], name=label)
    if kind == "analytic-antipodal":
        return AnalyticPlanner(seed=desc.get("seed", 0), name=label)
    if kind == "random":
        return RandomPlanner(seed=desc.get("seed", 0), name=label)
    if kind == "oracle":
        return OraclePlanner(name=label)
    raise ValueError(f"planner {label!r} of kind {kind!r} cannot be rebuilt for the picture")


def demo_pictures(demo: Path, docs: Path) -> list[Path]:
    import json

    from simgrasp.evaluate.demo import render_executed
    from simgrasp.evaluate.plots import plot_precision

    res = json.loads((demo / "eval" / "results.json").read_text())
    runs = res.get("runs", [res])
    planners = [(r["planner"].get("label") or r["planner"]["name"], _planner(r["planner"])) for r in runs]
    first = Path(runs[0]["dataset"][0] if isinstance(runs[0]["dataset"], list) else runs[0]["dataset"])
    return [plot_precision(runs, docs / "demo_precision.png"),
            render_executed(first, runs, planners, docs / "demo_executed_grasps.png")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo", type=Path, default=None, help="a finished `simgrasp demo --out` directory")
    ap.add_argument("--pile", type=Path, default=None, help="a labelled dataset for docs/pile.png")
    ap.add_argument("--scene", type=int, default=0)
    ap.add_argument("--docs", type=Path, default=DOCS)
    args = ap.parse_args()
    if args.demo is not None:
        print(demo_pictures(args.demo, args.docs))
    if args.pile is not None:
        print(pile_picture(args.pile, args.scene, args.docs / "pile.png"))


if __name__ == "__main__":
    main()
