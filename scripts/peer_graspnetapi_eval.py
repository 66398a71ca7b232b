"""graspnetAPI's own evaluator (`GraspNetEval.eval_scene`, and `eval_seen` when the 30 seen test scenes are
there) beside simgrasp's analytic AP, on the same grasps of one planner, on a simgrasp GraspNet-1B export.

    python scripts/peer_graspnetapi_eval.py --graspnetapi ~/src/graspnetAPI --export data/graspnet \
        --dataset data/test_seen --planner analytic --out runs/peer_eval

For every exported scene of --dataset and every one of its images (graspnetAPI's eval_scene reads 256),
the planner plans on that view's cloud (`simgrasp.evaluate.planners.plan_view`, the cloud collision
filter included, as `simgrasp evaluate` does); the grasps are

* written as graspnet-baseline's test.py dump (`OUT/dump/scene_NNNN/<camera>/VVVV.npy`, camera frame),
  which graspnetAPI's `eval_scene` reads and scores with its dex-net models (the export's
  models/OOO/textured.obj and textured.sdf) and its 8 mm model clouds (nontextured.ply);
* scored by simgrasp's `evaluate_view_ap` (exact geometry) in the world frame, with its own contact rule
  and with graspnetAPI's (`APConfig(contact_rule="graspnetapi")`), which isolates that one difference.

--images A:B:C (a Python slice) or a comma list scores only those images of each scene (eval_scene reads all
256; a subset runs the very per-image calls eval_scene makes, `_eval_images`, when CPU time is short).

graspnetAPI is imported from --graspnetapi (its source checkout; it is not a dependency of simgrasp). Its
own imports must resolve in this interpreter (docs/interop.md: transforms3d, autolab_core, cvxopt,
grasp_nms, ...). Its code predates NumPy 1.24, which removed the `np.int` / `np.float` / `np.bool` aliases its
SDF and grasp code still use; they are set back to the builtins before it is imported.

Writes OUT/results.json: per scene and overall AP, AP_0.8, AP_0.4 from both evaluators, and the time each took.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np


def _import_graspnetapi(path: Path):
    for alias, builtin in (("int", int), ("float", float), ("bool", bool)):
        if alias not in np.__dict__:
            setattr(np, alias, builtin)
    sys.path.insert(0, str(path))
    from graspnetAPI import GraspNetEval

    return GraspNetEval


def _summary(acc: np.ndarray) -> dict[str, float]:
    """graspnetAPI's numbers from an accuracy array (..., 50, 6) over mu 0.2 ... 1.2 (percent)."""
    a = np.asarray(acc, dtype=np.float64)
    return {"AP": 100 * float(a.mean()), "AP_0.8": 100 * float(a[..., 3].mean()),
            "AP_0.4": 100 * float(a[..., 1].mean())}


def _moved(g, T: np.ndarray):
    """GraspSet `g` with every grasp pose premultiplied by the rigid transform T (4, 4)."""
    return type(g)(g.score, g.width, g.height, g.depth, np.einsum("ij,njk->nik", T[:3, :3], g.rotation),
                   g.translation @ T[:3, :3].T + T[:3, 3], g.object_id)


def _eval_images(ge, scene_id: int, dump_folder: str, images: list[int], TOP_K: int = 50,
                 max_width: float = 0.1) -> np.ndarray:
    """graspnetAPI 1.2.11's `GraspNetEval.eval_scene` restricted to `images`: its per-image body line for line,
    with graspnetAPI's own functions (its loop is a fixed `range(256)`). Returns (len(images), TOP_K, 6)."""
    import os

    from graspnetAPI import GraspGroup
    from graspnetAPI.utils.config import get_config
    from graspnetAPI.utils.eval_utils import (
        create_table_points,
        eval_grasp,
        get_scene_name,
        transform_points,
        voxel_sample_points,
    )

    config = get_config()
    table = create_table_points(1.0, 1.0, 0.05, dx=-0.5, dy=-0.5, dz=-0.05, grid_size=0.008)
    list_coe_of_friction = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]
    model_list, dexmodel_list, _ = ge.get_scene_models(scene_id, ann_id=0)
    model_sampled_list = [voxel_sample_points(model, 0.008) for model in model_list]
    scene_accuracy = []
    for ann_id in images:
        grasp_group = GraspGroup().from_npy(os.path.join(dump_folder, get_scene_name(scene_id), ge.camera,
                                                         f"{ann_id:04d}.npy"))
        _, pose_list, camera_pose, align_mat = ge.get_model_poses(scene_id, ann_id)
        table_trans = transform_points(table, np.linalg.inv(np.matmul(align_mat, camera_pose)))
        gg_array = grasp_group.grasp_group_array
        gg_array[gg_array[:, 1] < 0, 1] = 0
        gg_array[gg_array[:, 1] > max_width, 1] = max_width
        grasp_group.grasp_group_array = gg_array
        grasp_list, score_list, _coll = eval_grasp(grasp_group, model_sampled_list, dexmodel_list, pose_list, config,
                                                   table=table_trans, voxel_size=0.008, TOP_K=TOP_K)
        grasp_list = [x for x in grasp_list if len(x) != 0]
        score_list = [x for x in score_list if len(x) != 0]
        grasp_accuracy = np.zeros((TOP_K, len(list_coe_of_friction)))
        if grasp_list:
            grasps, scores = np.concatenate(grasp_list), np.concatenate(score_list)
            scores = scores[np.argsort(-grasps[:, 0])]
            for fric_idx, fric in enumerate(list_coe_of_friction):
                for k in range(TOP_K):
                    top = scores[0:k + 1]  # the whole list once k + 1 exceeds it, as eval_scene's two branches
                    grasp_accuracy[k, fric_idx] = np.sum(((top <= fric) & (top > 0)).astype(int)) / (k + 1)
        print(f"Mean Accuracy for scene:{scene_id:04d} ann:{ann_id:04d} = {100.0 * np.mean(grasp_accuracy):.3f}",
              flush=True)
        scene_accuracy.append(grasp_accuracy)
    return np.array(scene_accuracy)


def _image_list(spec: str) -> list[int]:
    """--images: 'A:B:C' (a slice of 0..255) or '0,8,16'."""
    try:
        if ":" in spec:
            return list(range(256))[slice(*(int(x) if x else None for x in spec.split(":")))]
        return [int(x) for x in spec.split(",")]
    except ValueError:
        raise SystemExit(f"--images {spec!r}: give a slice such as 0:256:8 or a comma list such as 0,8,16") from None


def plan_and_dump(export: Path, dataset: Path, planner_spec: str, out: Path, camera: str,
                  scenes: list[int] | None, images: list[int] | None = None) -> Iterator[tuple[str, dict]]:
    """Plan every exported view (or read the dump a killed run left), write the dump, score with simgrasp;
    yields (scene name, record) one scene at a time."""
    from simgrasp.assets.library import Library
    from simgrasp.core.transforms import invert_T
    from simgrasp.evaluate.ap import SceneGeometry, ap_summary, evaluate_view_ap
    from simgrasp.evaluate.config import APConfig
    from simgrasp.evaluate.planners import Observation, SceneTruth, make_planner, plan_view
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.grasps import load_graspgroup, save_graspgroup
    from simgrasp.scenes.spec import SceneSpec

    meta = json.loads((export / "simgrasp_export.json").read_text())
    dset = SceneDataset(dataset)
    lib = Library.load(dset.meta.get("library_root"))
    planner = make_planner(planner_spec)
    cfg = APConfig()
    cfg_rule = APConfig(contact_rule="graspnetapi")  # graspnetAPI's contact rule, simgrasp's exact geometry
    want = str(dataset.resolve())
    picked = [(name, rec) for name, rec in sorted(meta["scenes"].items())
              if rec["dataset"] == want and (scenes is None or int(rec["graspnet_id"]) in scenes)]
    if not picked:
        raise SystemExit(f"{export} holds no scene exported from {dataset}")
    for name, rec in picked:
        sid = int(rec["scene_id"])
        spec = SceneSpec.from_json(dset.scene_json(sid))
        geom = SceneGeometry(spec, lib, cfg)
        geom_rule = SceneGeometry(spec, lib, cfg_rule)  # force closure reads the rule from the geometry's config
        truth = SceneTruth(spec, lib, dataset)
        views = dset.views(sid)
        precision, precision_rule, n_grasps, t0 = [], [], 0, time.perf_counter()
        for v in range(len(views["T_world_camera"])) if images is None else images:
            T_wc = views["T_world_camera"][v]
            f = out / "dump" / name / camera / f"{v:04d}.npy"
            if f.is_file():  # a rerun resumes: the dump is the planner's output, read back to the world frame
                planned = _moved(load_graspgroup(f), T_wc)
            else:
                pts, _ = dset.cloud(sid, v)
                planned = plan_view(planner, Observation(pts, T_wc, scene_id=sid, view=v), truth).grasps
                save_graspgroup(f, _moved(planned, invert_T(T_wc)))
            precision.append(evaluate_view_ap(planned, geom, cfg).precision)
            precision_rule.append(evaluate_view_ap(planned, geom_rule, cfg_rule).precision)
            n_grasps += len(planned)
        r = {"graspnet_id": int(rec["graspnet_id"]), "scene_id": sid, "views": len(precision), "grasps": n_grasps,
             "images": "all" if images is None else images,
             "simgrasp": ap_summary(np.stack(precision), cfg.friction),
             "simgrasp_graspnetapi_contact_rule": ap_summary(np.stack(precision_rule), cfg.friction),
             "simgrasp_s": time.perf_counter() - t0,
             "precision": np.stack(precision)}
        print(f"{name}: simgrasp AP {r['simgrasp']['AP']:.2f} over {len(precision)} views", flush=True)
        yield name, r


def _write(a: argparse.Namespace, recs: dict[str, dict]) -> dict:
    doc: dict = {"planner": a.planner, "export": str(a.export), "dataset": str(a.dataset), "scenes": {}}
    for name, r in recs.items():
        doc["scenes"][name] = {k: v for k, v in r.items() if k not in ("precision", "graspnetapi_acc")}
    doc["simgrasp"] = _summary(np.concatenate([r["precision"] for r in recs.values()]))
    doc["graspnetapi"] = _summary(np.concatenate([r["graspnetapi_acc"] for r in recs.values()]))
    np.savez(a.out / "accuracy.npz", **{f"{n}_simgrasp": r["precision"] for n, r in recs.items()},
             **{f"{n}_graspnetapi": r["graspnetapi_acc"] for n, r in recs.items()})
    (a.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--graspnetapi", type=Path, required=True, help="graspnetAPI source checkout (its repo root)")
    ap.add_argument("--export", type=Path, required=True, help="simgrasp export --format graspnet1b directory")
    ap.add_argument("--dataset", type=Path, required=True, help="the simgrasp dataset those test scenes came from")
    ap.add_argument("--planner", default="analytic", help="analytic | random | RUN_DIR (a trained network)")
    ap.add_argument("--camera", default="realsense")
    ap.add_argument("--scenes", default=None, help="comma-separated GraspNet scene ids (default: every one)")
    ap.add_argument("--images", default=None, help="image subset of every scene: A:B:C or a comma list (default: all)")
    ap.add_argument("--proc", type=int, default=1, help="graspnetAPI eval_seen processes")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    GraspNetEval = _import_graspnetapi(a.graspnetapi)
    scenes = None if a.scenes is None else [int(s) for s in a.scenes.split(",")]
    images = None if a.images is None else _image_list(a.images)
    ge = GraspNetEval(str(a.export), a.camera, split="custom")
    recs: dict[str, dict] = {}
    for name, r in plan_and_dump(a.export, a.dataset, a.planner, a.out, a.camera, scenes, images):
        t0 = time.perf_counter()
        if images is None:
            acc = np.array(ge.eval_scene(r["graspnet_id"], str(a.out / "dump")))
        else:
            acc = _eval_images(ge, r["graspnet_id"], str(a.out / "dump"), images)
        r["graspnetapi"], r["graspnetapi_s"], r["graspnetapi_acc"] = _summary(acc), time.perf_counter() - t0, acc
        print(f"\n{name}: graspnetAPI AP {r['graspnetapi']['AP']:.2f}, simgrasp AP {r['simgrasp']['AP']:.2f}",
              flush=True)
        recs[name] = r
        _write(a, recs)  # after every scene: a long run killed midway keeps what it finished
    doc = _write(a, recs)
    if images is None and set(range(100, 130)) <= {r["graspnet_id"] for r in recs.values()}:
        _res, ap_seen = ge.eval_seen(str(a.out / "dump"), proc=a.proc)
        doc["graspnetapi_eval_seen_AP"] = 100 * float(ap_seen)
        (a.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps({k: doc[k] for k in ("simgrasp", "graspnetapi")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
