"""Helpers of the label tests: a one-cube library, lone-box scenes datasets written without rendering,
a tiny label config, and the labels stage run on one worker and one thread."""

from __future__ import annotations

from pathlib import Path

import numpy as np

CUBE = "cube_5cm"


def make_cube_library(root: Path):
    """A library with a 5 cm cube (exact box primitive) and a 7 x 3 x 2.5 cm bar; returns the Library."""
    import trimesh

    from simgrasp.assets.library import Library, write_manifest
    from simgrasp.assets.objects import write_object

    root = Path(root)
    recs = [
        write_object(root, CUBE, "box", "seen", {"extents": [0.05] * 3}, 0, trimesh.creation.box((0.05, 0.05, 0.05)),
                     500.0, 0.6, primitive={"type": "box", "size": [0.025] * 3}),
        write_object(root, "bar", "box", "novel", {"extents": [0.07, 0.03, 0.025]}, 0,
                     trimesh.creation.box((0.07, 0.03, 0.025)), 500.0, 0.6,
                     primitive={"type": "box", "size": [0.035, 0.015, 0.0125]}),
    ]
    write_manifest(root, recs, name="labels-test")
    return Library.load(root)


def lone_box_spec(library, scene_id: int = 0, xy=(0.0, 0.0), yaw: float = 0.0, name: str = CUBE):
    from simgrasp.scenes.spec import SceneObject, SceneSpec

    rec = library.get(name)
    h = rec.extents_m[2] / 2
    q = (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))
    obj = SceneObject(name, (float(xy[0]), float(xy[1]), float(h)), q, 0.6, rec.mass_kg)
    return SceneSpec(scene_id, scene_id, "test", rec.split, library.hash, (obj,), settled=True)


def make_scenes_dataset(root: Path, library, n_scenes: int = 2) -> Path:
    """A scenes dataset of lone objects (scene.json + a small clouds.npz per shard), no rendering."""
    from simgrasp.io import dataset as ds
    from simgrasp.io.atomic import canonical_json
    from simgrasp.io.meta import artifact_meta

    root = Path(root)
    for i in range(n_scenes):
        spec = lone_box_spec(library, i, xy=(0.01 * i, -0.01 * i), yaw=0.3 * i, name=CUBE if i % 2 == 0 else "bar")
        with ds.shard_writer(root, i, {"status": ds.STATUS_ACCEPTED, "seed": i, "n_objects": 1, "attempts": []}) as tmp:
            (tmp / "scene.json").write_text(canonical_json(spec.to_json()))
            pts = (np.random.default_rng(i).random((50, 3)) * 0.05).astype(np.float32)
            np.savez(tmp / "clouds.npz", points=pts, object_id=np.zeros(50, np.int16),
                     view_offsets=np.array([0, 50], np.int64))
    ds.write_meta(root, artifact_meta(ds.DATASET_KIND, {"test": True}, 0, library.hash, library_hash=library.hash,
                                      library_root=str(library.root), status="complete", count=n_scenes))
    return root


def tiny_config(cache_dir: Path, budget: int | str = 10, **kw):
    from simgrasp.candidates import CandidateConfig
    from simgrasp.labels.config import LabelConfig

    cand = CandidateConfig(n_points=12, n_views=16, n_angles=4, cache_dir=str(cache_dir))
    return LabelConfig(candidates=cand, physics_budget=budget, **kw)


def label_dataset(root: Path, config, overwrite: bool = False, workers: int = 1, threads: int | None = 1):
    """`simgrasp.stages.labels.run_labels` of `config` (a LabelConfig), by default on one worker and one trial
    thread (`threads=None`: the stage's default split of the cores)."""
    from simgrasp.stages.base import ParallelOptions
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels

    return run_labels(LabelsConfig(config, threads=threads, overwrite=overwrite, no_progress=True,
                                   parallel=ParallelOptions(workers=workers)), LabelsInputs(), Path(root))
