"""graspnet-baseline's predictions back into simgrasp: its test.py dump as a `grasps:FOLDER` planner.

graspnet-baseline's `test.py` writes one GraspGroup array (N, 17) per image,
`DUMP/scene_NNNN/<camera>/VVVV.npy`, in that camera's frame and with GraspNet scene ids. simgrasp's
`FolderPlanner` reads `FOLDER/scene_XXXXX/VVVV.npy` in the world frame with simgrasp scene ids. This
module maps one to the other through the export's `simgrasp_export.json` (which simgrasp scene each
GraspNet scene is) and `camera_poses.npy` / `cam0_wrt_table.npy` (T_world_camera of each image), so that
`simgrasp evaluate DATASET --planner grasps:FOLDER` scores the network in simulation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.core.vocabulary import scene_dir_name
from simgrasp.io.grasps import load_graspgroup, save_graspgroup
from simgrasp.io.hashing import read_json
from simgrasp.io.paths import inside, safe_name

MAX_SCENE_ID = 100_000  # simgrasp's scene folders are scene_XXXXX


def _pose(path: Path, shape: tuple[int, ...], fix: str) -> np.ndarray:
    """A pose array of the export (`shape`, -1 any length), finite, never unpickled."""
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise DatasetError(f"{path} is damaged or missing ({' '.join(str(exc).split())}); {fix}") from None
    ok = (isinstance(a, np.ndarray) and a.dtype.kind == "f" and a.ndim == len(shape)
          and all(s in (-1, n) for s, n in zip(shape, a.shape)) and np.isfinite(a).all())
    if not ok:
        want = "x".join("N" if s == -1 else str(s) for s in shape)
        raise DatasetError(f"{path} holds {getattr(a, 'dtype', '?')} {getattr(a, 'shape', '?')}, not finite "
                           f"{want} poses; {fix}")
    return a


def dump_to_folder(export_dir: str | Path, dump_dir: str | Path, out: str | Path, dataset: str | Path | None = None,
                   camera: str = "realsense") -> dict[str, Any]:
    """Convert graspnet-baseline's dump of an export into a simgrasp grasps folder (world frame).

    `dataset`: convert only the scenes exported from this simgrasp dataset (default: the export must come
    from one dataset). Returns counts: scenes, views, grasps.
    """
    export_dir, dump_dir, out = Path(export_dir), Path(dump_dir), Path(out)
    meta_p = export_dir / "simgrasp_export.json"
    if not meta_p.is_file():
        raise DatasetError(f"{export_dir} is not a simgrasp GraspNet-1Billion export (no simgrasp_export.json)")
    fix = f"re-export with `simgrasp export DATASET --format graspnet1b --out {export_dir}`"
    meta = read_json(meta_p, fix=fix)
    scenes = meta.get("scenes") if isinstance(meta, dict) else None
    if not isinstance(scenes, dict):
        raise DatasetError(f"{meta_p} is damaged (no 'scenes' table); {fix}")
    recs = []
    for name, r in scenes.items():
        safe_name(name, f"{meta_p} (scenes)")
        if not isinstance(r, dict) or not isinstance(r.get("dataset"), str) \
                or not isinstance(r.get("scene_id"), int) or isinstance(r.get("scene_id"), bool) \
                or not 0 <= r["scene_id"] < MAX_SCENE_ID:
            raise DatasetError(f"{meta_p} is damaged (scene {name!r}: a dataset path and an integer scene_id in "
                               f"[0, {MAX_SCENE_ID}) expected); {fix}")
        recs.append((name, r))
    camera = safe_name(camera, "--camera")
    sources = sorted({r["dataset"] for _, r in recs})
    if dataset is not None:
        want = str(Path(dataset).resolve())
        recs = [(n, r) for n, r in recs if r["dataset"] == want]
        if not recs:
            raise InputError(f"--dataset {dataset}: {export_dir} holds scenes of {sources}")
    elif len(sources) > 1:
        raise InputError(f"{export_dir} holds scenes of several datasets {sources}; pick one with --dataset")
    n_views = n_grasps = n_scenes = 0
    for name, rec in sorted(recs):
        src = inside(dump_dir, f"{name}/{camera}", f"--dump {dump_dir}")
        if not src.is_dir():
            continue
        cam_dir = inside(export_dir, f"scenes/{name}/{camera}", str(meta_p))
        T_table_cam = _pose(cam_dir / "cam0_wrt_table.npy", (4, 4), fix) @ _pose(cam_dir / "camera_poses.npy",
                                                                                   (-1, 4, 4), fix)
        n_scenes += 1
        for f in sorted(src.glob("*.npy")):
            inside(dump_dir, f.relative_to(dump_dir).as_posix(), f"--dump {dump_dir}")
            if not f.stem.isdigit():
                raise InputError(f"{f}: not an image file of graspnet-baseline's dump (VVVV.npy, VVVV the image "
                                 "number); remove it or point --dump at test.py's --dump_dir")
            v = int(f.stem)
            if not 0 <= v < len(T_table_cam):
                raise InputError(f"{f}: image {v} but scene {name} has {len(T_table_cam)} images")
            g = load_graspgroup(f)
            T = T_table_cam[v]  # the table frame of the export is simgrasp's world frame
            world = GraspSet(g.score, g.width, g.height, g.depth, np.einsum("ij,njk->nik", T[:3, :3], g.rotation),
                             g.translation @ T[:3, :3].T + T[:3, 3], g.object_id)
            save_graspgroup(out / scene_dir_name(rec["scene_id"]) / f"{v:04d}.npy", world)
            n_views += 1
            n_grasps += len(world)
    if n_views == 0:
        raise InputError(f"{dump_dir}: no scene_NNNN/{camera}/VVVV.npy of the export's scenes; point --dump at "
                         "graspnet-baseline's test.py --dump_dir")
    return {"scenes": n_scenes, "views": n_views, "grasps": n_grasps, "out": str(out)}
