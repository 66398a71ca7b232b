"""What the demo (`simgrasp.stages.demo`) needs from evaluation beyond the evaluate stage:
`render_executed` (each planner's executed grasps in one test scene, side by side, colour = outcome).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def render_executed(dataset: Path, docs: list[dict[str, Any]], planners: list[tuple[str, Any]], path: Path,
                     view: int = 0) -> Path:
    """Each planner's executed grasps in the first evaluated scene of `dataset`, side by side (colour = outcome).

    Results store verdicts, not poses: every planner is deterministic per view, so re-planning gives the
    grasps the evaluation judged; the re-planned scores are checked against the stored ones, and where
    they differ the grasps are executed again (same trial settings) rather than shown with the wrong
    verdicts.
    """
    import numpy as np

    from simgrasp.assets.library import Library
    from simgrasp.evaluate.ap import SceneGeometry, evaluate_view_ap
    from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
    from simgrasp.evaluate.config import PhysicsEvalConfig
    from simgrasp.evaluate.planners import Observation, SceneTruth, plan_view
    from simgrasp.evaluate.plots import ExecutedPanel, plot_executed_grasps, render_outcomes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(dataset)
    lib = Library.load(dset.meta.get("library_root"))
    by_label = {str(d["planner"].get("label") or d["planner"].get("name")): d for d in docs}
    panels = []
    sid = None
    for label, planner in planners:
        doc = by_label.get(label)
        recs = [s for s in (doc or {}).get("scenes", []) if s["scene_id"] in dset.scene_ids and s["split"] ==
                SceneSpec.from_json(dset.scene_json(s["scene_id"])).split]
        if not recs:
            continue
        scene = recs[0] if sid is None else next((s for s in recs if s["scene_id"] == sid), recs[0])
        sid = scene["scene_id"]
        vrec = next(v for v in scene["views"] if v["view"] == view)
        spec = SceneSpec.from_json(dset.scene_json(sid))
        pts, _ = dset.cloud(sid, view)
        obs = Observation(pts, dset.views(sid)["T_world_camera"][view], scene_id=sid, view=view)
        cf = CollisionFilterConfig(**{f: v for f, v in (doc["config"].get("collision_filter") or {}).items()  # type: ignore[index]  # results documents always carry config
                                      if f in CollisionFilterConfig.__dataclass_fields__})
        planned = plan_view(planner, obs, SceneTruth(spec, lib, dset.root), cf)
        va = evaluate_view_ap(planned.grasps, SceneGeometry(spec, lib))
        ph = vrec.get("physics", {})
        k = min(int(ph.get("n_executed", 0)), len(va.grasps))
        g = va.grasps[np.arange(k)]
        ok = np.array(ph.get("success", [])[:k], dtype=bool)
        if not np.allclose(g.score, vrec["ap"]["score"][:k]) or len(ok) != k:
            from simgrasp.physics.model import TrialModel
            from simgrasp.physics.results import SUCCESS
            from simgrasp.physics.trials import run_trials

            pcfg = PhysicsEvalConfig(**{f: v for f, v in doc["config"]["physics"].items()  # type: ignore[index]  # results documents always carry config
                                        if f in PhysicsEvalConfig.__dataclass_fields__})
            ok = run_trials(TrialModel(spec, lib, pcfg.trial_config()), g, g.object_id).outcome == SUCCESS
        panels.append(ExecutedPanel(render_outcomes(spec, lib, g, ok), label,
                                    f"{dset.root.name} scene {sid} ({spec.split}), view {view}", ok))
    if not panels:
        raise ValueError(f"no evaluated scene of {dataset} to render")
    return plot_executed_grasps(panels, path, f"Executed grasps (MuJoCo trials) of each planner's top "
                                f"{len(panels[0].success)}")
