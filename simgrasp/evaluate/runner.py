"""`evaluate_planner`: one planner on a dataset's scenes in the chosen modes, as one results document
(`PlannerResults`); `pool_results`: one planner's documents on several datasets as one, scenes pooled per split.

Scenes of the chosen split (or every split, reported per split), views `EvaluateConfig.views` of each: the
observation is that view's stored cloud (world frame) and camera pose, nothing else (an oracle is told
the scene through `GroundTruthPlanner.set_truth`); the planner's grasps, less those the cloud collision
filter removes (`simgrasp.evaluate.cloud_filter`, every planner but the oracle), go through the analytic AP
(`simgrasp.evaluate.ap`) and, in physics mode, the same ranked grasps through MuJoCo
trials (`simgrasp.evaluate.physics_eval`). Clutter mode samples its own rounds from the library
(`simgrasp.evaluate.clutter`). Everything the numbers depend on (config, planner, dataset hash, seeds,
versions) is in the document; timings are reported apart, per scene and mode.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.planner import Observation, Planner
from simgrasp.evaluate.oracle import SceneTruth
from simgrasp.evaluate.planners import describe, plan_view
from simgrasp.evaluate.settings import EvaluateConfig
from simgrasp.io.meta import artifact_meta

log = logging.getLogger(__name__)

RESULTS_KIND = "evaluation"
SPLITS = ("seen", "similar", "novel")


def _library(dset: Any, library: str | Path | None) -> Library:
    lib = Library.load(library or dset.meta.get("library_root"))
    if dset.meta.get("library_hash") not in (None, lib.hash):
        raise DatasetError(f"library {lib.root} is not the one {dset.root} was made with; pass it with --library")
    return lib


def dataset_hash(root: Path) -> str:
    from simgrasp.labels.scene_job import scenes_dataset_hash

    return scenes_dataset_hash(root)


def select_scenes(dset: Any, split: str, max_scenes: int | None) -> list[tuple[int, Any]]:
    """[(scene id, SceneSpec)] of the accepted scenes of `split` ("all": every split), ascending ids."""
    from simgrasp.scenes.spec import SceneSpec

    out = []
    for sid in dset.scene_ids:
        spec = SceneSpec.from_json(dset.scene_json(sid))
        if split in ("all", spec.split):
            out.append((sid, spec))
        if max_scenes is not None and len(out) >= max_scenes:
            break
    if not out:
        have = sorted({SceneSpec.from_json(dset.scene_json(s)).split for s in dset.scene_ids})
        raise InputError(f"{dset.root}: no accepted scene of split {split!r} (splits present: {have}); "
                         "pass --split with one of them or 'all'")
    return out


def _scene_view_ids(views: dict[str, Any], config: EvaluateConfig, sid: int, root: Path) -> list[int]:
    n_views = len(views["T_world_camera"])
    vids = list(range(n_views)) if config.view_ids is None else list(config.view_ids)
    if any(not 0 <= v < n_views for v in vids):
        raise InputError(f"--views {' '.join(map(str, vids))}: scene {sid} of {root} has {n_views} "
                         f"views (0..{n_views - 1}); pass view ids in that range or 'all'")
    return vids


def _evaluate_scene(dset: Any, sid: int, spec: Any, lib: Library, planner: Planner, config: EvaluateConfig,
                    root: Path) -> dict[str, Any]:
    """One scene's record: per view the planned grasps, their analytic AP and (physics mode) trials."""
    from simgrasp.evaluate.ap import SceneGeometry, ap_summary, evaluate_view_ap

    views = dset.views(sid)
    vids = _scene_view_ids(views, config, sid, root)
    geom = SceneGeometry(spec, lib, config.ap)
    tm = None
    rec: dict[str, Any] = {"scene_id": sid, "split": spec.split, "family": spec.family,
                           "seed": int(spec.seed), "views": [],
                           "object_families": [lib.get(o.name).family for o in spec.objects],
                           "objects": [o.name for o in spec.objects]}
    t_plan = t_ap = t_phys = 0.0
    truth = SceneTruth(spec, lib, root, geom)  # only an oracle is told it (plan_view)
    for v in vids:
        pts, _ = dset.cloud(sid, v)  # the per-point object ids stay here: planners see no segmentation
        obs = Observation(pts, views["T_world_camera"][v], scene_id=sid, view=v)
        t0 = time.perf_counter()
        planned = plan_view(planner, obs, truth, config.collision_filter_config)
        t1 = time.perf_counter()
        va = evaluate_view_ap(planned.grasps, geom, config.ap)
        t2 = time.perf_counter()
        vrec = {"view": v, **planned.to_json(), "ap": va.to_json(), "precision": va.precision.tolist(),
                **{k: val for k, val in ap_summary(va.precision, config.ap.friction).items()}}
        if "physics" in config.modes:
            from simgrasp.evaluate.physics_eval import evaluate_view_physics
            from simgrasp.physics.model import TrialModel

            if tm is None:
                tm = TrialModel(spec, lib, config.physics.trial_config())
            vrec["physics"] = evaluate_view_physics(va, spec, lib, config.physics, trial_model=tm)
        t3 = time.perf_counter()
        t_plan += t1 - t0
        t_ap += t2 - t1
        t_phys += t3 - t2
        rec["views"].append(vrec)
    rec["timing"] = {"plan_s": t_plan, "analytic_s": t_ap, "physics_s": t_phys}
    return rec


def _clutter(planner: Planner, lib: Library, config: EvaluateConfig, say: Callable[[str], None],
             timing: dict[str, list[float]]) -> dict[str, Any]:
    """Clutter mode's document (rounds sampled from the library); its time per round goes to `timing`."""
    from simgrasp.evaluate.clutter import clutter_removal
    from simgrasp.evaluate.report import mean_spread

    t0 = time.perf_counter()
    c = clutter_removal(planner, lib, config.clutter, config.physics, progress=say,
                        collision_filter=config.collision_filter_config)
    n_rounds = config.clutter.rounds * len(config.clutter.seeds)
    timing["clutter_s_per_round"] = [(time.perf_counter() - t0) / n_rounds]
    say(f"[{planner.name}] clutter removal: GSR {mean_spread(c['GSR'], c['GSR_std'], len(c['per_seed']))}, "
        f"DR {mean_spread(c['DR'], c['DR_std'], len(c['per_seed']))}")
    return c


@dataclass(frozen=True)
class SplitFigures:
    """The table's figures of one split (or "all") of a results document: AP columns in percent (nan: no
    view), and the physics columns where trials ran (None otherwise)."""

    scenes: int
    views: int
    ap: float
    ap_08: float
    ap_04: float
    topk_success_rate: float | None = None
    phys_ap: float | None = None
    grasps_executed: int | None = None

    @classmethod
    def from_entry(cls, entry: Mapping[str, Any]) -> SplitFigures:
        ph = entry.get("physics") or {}
        return cls(scenes=int(entry["scenes"]), views=int(entry["views"]), ap=float(entry["AP"]),
                   ap_08=float(entry["AP_0.8"]), ap_04=float(entry["AP_0.4"]),
                   topk_success_rate=ph.get("topk_success_rate"), phys_ap=ph.get("phys_AP"),
                   grasps_executed=ph.get("grasps_executed"))


@dataclass(frozen=True)
class PlannerResults:
    """One planner's results and its name in the table. `document` is the serialised form, the results
    document as results.json holds it (docs/results.md; an experiment's cells keep it too), so it stays a
    JSON document; `planner` and `splits` are its typed figures."""

    name: str
    document: dict[str, Any] = field(repr=False)

    @property
    def planner(self) -> Mapping[str, Any]:
        """The planner's record (its `describe()`, and the table label when one was given)."""
        return cast(Mapping[str, Any], self.document["planner"])

    @property
    def splits(self) -> dict[str, SplitFigures]:
        """The figures per split evaluated, and "all" (none for clutter removal alone)."""
        return {s: SplitFigures.from_entry(e) for s, e in self.document.get("aggregate", {}).items()}

    def labelled(self, label: str) -> PlannerResults:
        """The same results under `label` (the document's planner block records it)."""
        doc = dict(self.document)
        doc["planner"] = {**doc["planner"], "label": label}
        return PlannerResults(label, doc)


def evaluate_planner(dataset: str | Path, planner: Planner, config: EvaluateConfig | None = None,
                     library: str | Path | None = None,
                     progress: Callable[[str], None] | None = None) -> PlannerResults:
    """Evaluate `planner` on `dataset` in `config.modes` (default `EvaluateConfig()`)."""
    config = EvaluateConfig() if config is None else config
    from simgrasp.io.dataset import SceneDataset

    say = progress or (lambda msg: log.info(msg))
    root = Path(dataset)
    dset = SceneDataset(root)
    lib = _library(dset, library)
    scene_modes = [m for m in config.modes if m in ("analytic", "physics")]
    scenes_out: list[dict[str, Any]] = []
    timing: dict[str, list[float]] = {"plan_s": [], "analytic_s": [], "physics_s": []}
    if scene_modes:
        chosen = select_scenes(dset, config.split, config.max_scenes)
        for n, (sid, spec) in enumerate(chosen):
            rec = _evaluate_scene(dset, sid, spec, lib, planner, config, root)
            for k, val in rec["timing"].items():
                timing[k].append(val)
            scenes_out.append(rec)
            ap_txt = ", ".join(f"{vr['AP']:.1f}" for vr in rec["views"])
            say(f"[{planner.name}] scene {sid} ({spec.split}) {n + 1}/{len(chosen)}: AP {ap_txt}"
                + (f", success@1 {[vr['physics']['success'][:1] for vr in rec['views']]}"
                   if "physics" in config.modes else "")
                + f" ({sum(rec['timing'].values()):.1f} s)")
    doc = artifact_meta(RESULTS_KIND, config.record(library), None, dataset_hash(root) if scene_modes else None,
                        planner=describe(planner), dataset=str(root.resolve()), library_hash=lib.hash)
    doc["scenes"] = scenes_out
    doc["aggregate"] = aggregate(scenes_out, config)
    if "clutter" in config.modes:
        doc["clutter"] = _clutter(planner, lib, config, say, timing)
    doc["timing"] = {k: {"mean_s": float(np.mean(v)), "n": len(v)} for k, v in timing.items() if v}
    return PlannerResults(planner.name, doc)


def pool_results(results: Sequence[PlannerResults], config: EvaluateConfig) -> PlannerResults:
    """One planner's results on several datasets as one document (scenes pooled per split; the first
    clutter removal, which does not depend on the dataset)."""
    docs = [r.document for r in results]
    out = dict(docs[0])
    out["scenes"] = [s for d in docs for s in d["scenes"]]
    out["dataset"] = [d["dataset"] for d in docs]
    out["parent_hash"] = [d["parent_hash"] for d in docs]
    out["aggregate"] = aggregate(out["scenes"], config)
    clutter = [d["clutter"] for d in docs if "clutter" in d]
    if clutter:
        out["clutter"] = clutter[0]
    return PlannerResults(results[0].name, out)


def aggregate(scenes: list[dict[str, Any]], config: EvaluateConfig) -> dict[str, Any]:
    """AP columns (and physics columns) per split and over all scenes."""
    from simgrasp.evaluate.ap import ap_summary
    from simgrasp.evaluate.physics_eval import summarize_physics

    out: dict[str, Any] = {}
    groups = {s: [r for r in scenes if r["split"] == s] for s in sorted({r["split"] for r in scenes})}
    groups["all"] = scenes
    fr = config.ap.friction
    for name, rows in groups.items():
        views = [v for r in rows for v in r["views"]]
        if not views:
            continue
        p = np.array([v["precision"] for v in views])
        entry: dict[str, Any] = {"scenes": len(rows), "views": len(views), **ap_summary(p, fr),
                                 "precision_mean": p.mean(axis=0).tolist()}
        if all("physics" in v for v in views):
            entry["physics"] = summarize_physics([v["physics"] for v in views], tuple(config.physics.friction))
            entry["physics"]["precision_mean"] = (np.mean([v["physics"]["precision"] for v in views], axis=0).tolist()
                                                  if config.physics.physics_ap else None)
            entry["physics"]["success_by_family"] = _success_by_family(rows)
        out[name] = entry
    return out


def _success_by_family(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Physics success of executed grasps by the object family of their target."""
    acc: dict[str, list[int]] = {}
    for r in rows:
        for v in r["views"]:
            ph = v["physics"]
            for obj, s in zip(v["ap"]["object_id"][: ph["n_executed"]], ph["success"]):
                acc.setdefault(r["object_families"][obj], []).append(int(s))
    return {f: {"grasps": len(s), "success_rate": float(np.mean(s))} for f, s in sorted(acc.items())}
