"""Pictures that read at a glance: at most 1600 px wide, one legend, outcome colours in executed-grasp renders."""

from __future__ import annotations

import numpy as np
from PIL import Image

FRICTION = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]


def _doc(name: str, level: float) -> dict:
    p = np.clip(level * np.linspace(1.0, 0.5, 50)[:, None] * np.linspace(0.4, 1.0, 6)[None, :], 0, 1)
    return {"planner": {"label": name}, "config": {"ap": {"friction": FRICTION}},
            "dataset": ["/x/test_seen", "/x/test_novel"],
            "aggregate": {"all": {"precision_mean": p.tolist(), "AP": 100 * float(p.mean()), "scenes": 4, "views": 8,
                                  "physics": {"success_by_family": {"box": {"grasps": 5, "success_rate": level},
                                                                    "mug": {"grasps": 3, "success_rate": level / 2}}}},
                          "seen": {}, "novel": {}}}


def test_precision_and_family_plots_fit_1600_px(tmp_path):
    from simgrasp.evaluate.plots import MAX_WIDTH_PX, plot_precision, plot_success_by_family, run_title

    docs = [_doc(n, lv) for n, lv in [("network/baseline", 0.2), ("network/robust", 0.25), ("analytic", 0.6),
                                        ("random", 0.02), ("oracle", 0.9)]]
    for path in (plot_precision(docs, tmp_path / "p.png"), plot_success_by_family(docs, tmp_path / "f.png")):
        w, h = Image.open(path).size
        assert w <= MAX_WIDTH_PX and h < w  # a grid, not one long row
    assert Image.open(tmp_path / "p.png").size[1] > 500  # five panels wrap into two rows
    assert run_title(docs, "precision@k") == ("precision@k: x/test_seen + x/test_novel; 4 scenes, 8 views; "
                                              "splits seen, novel")


def test_executed_grasps_are_drawn_in_outcome_colours(gn_dataset, tmp_path):
    from simgrasp.assets.library import Library
    from simgrasp.evaluate.plots import ExecutedPanel, plot_executed_grasps, render_outcomes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.labels import load_scene_labels
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(gn_dataset)
    spec = SceneSpec.from_json(dset.scene_json(0))
    lib = Library.load(dset.meta["library_root"])
    L = load_scene_labels(gn_dataset, 0)
    cells = np.flatnonzero(L.valid)[:: max(1, int(L.valid.sum()) // 6)][:6]
    g = L.to_graspset(cells, np.zeros(len(cells)))
    ok = np.arange(len(g)) % 2 == 0
    img = render_outcomes(spec, lib, g, ok, size=(320, 240))
    rgb = img.reshape(-1, 3).astype(int)
    green = (rgb[:, 1] > 150) & (rgb[:, 0] < 90) & (rgb[:, 2] < 110)
    red = (rgb[:, 0] > 170) & (rgb[:, 1] < 70) & (rgb[:, 2] < 70)
    assert green.sum() > 20 and red.sum() > 20
    none_ok = render_outcomes(spec, lib, g, np.zeros(len(g), bool), size=(320, 240)).reshape(-1, 3).astype(int)
    assert ((none_ok[:, 1] > 150) & (none_ok[:, 0] < 90) & (none_ok[:, 2] < 110)).sum() < green.sum() / 4
    panels = [ExecutedPanel(img, name, "scene 0 (seen), view 0", ok) for name in ("analytic", "oracle", "random")]
    w, h = Image.open(plot_executed_grasps(panels, tmp_path / "e.png", "executed grasps")).size
    assert w <= 1600 and h < w
