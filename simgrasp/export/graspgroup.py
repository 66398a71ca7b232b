"""One scene's labelled grasps as a graspnetAPI GraspGroup `.npy` (and its fused point cloud as PLY)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.vocabulary import graspnet_label_score
from simgrasp.io.grasps import save_graspgroup
from simgrasp.io.labels import load_scene_labels


def export_graspgroup(dataset: str | Path, scene_id: int, grasps: str | Path, score: str = "physical",
                      ply: str | Path | None = None) -> dict[str, Any]:
    """Write scene `scene_id`'s labelled grasps as GraspGroup rows (N, 17) to `grasps`.

    physical: the verified cells, score 1.1 - physical mu (0: fails at every mu); analytic: every valid
    cell, score 1.1 - force-closure mu (0: none). `ply`: the scene's fused point cloud (world frame).
    """
    if score not in ("physical", "analytic"):
        raise InputError(f"--score {score!r}: use physical or analytic")
    L = load_scene_labels(dataset, scene_id)
    if score == "physical":
        cells = L.phys_cell  # verified cells are valid cells
        mu = L.phys_score.astype(np.float64)
    else:
        cells = np.flatnonzero(L.valid)
        mu = L.fc_score.reshape(-1)[cells].astype(np.float64)
    gs = L.to_graspset(cells, graspnet_label_score(mu))
    save_graspgroup(grasps, gs)
    out: dict[str, Any] = {"grasps": str(grasps), "n": len(gs), "positive": int(np.isfinite(mu).sum()), "score": score}
    if ply is not None:
        from simgrasp.io.dataset import SceneDataset
        from simgrasp.sensing.ply import write_ply

        pts, ids = SceneDataset(dataset).cloud(scene_id)
        write_ply(ply, pts, ids)
        out |= {"ply": str(ply), "points": len(pts)}
    return out
