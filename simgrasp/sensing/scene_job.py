"""One scene of a scenes dataset: the scene family a dataset is made from (`SceneFamily`, a family
TOML's content) and the per-scene work: sample and settle scene i, render its views, write its shard
(`process_scene`), plus the library check and the totals over written shards. The resumable, parallel run
over all scenes is `simgrasp.stages.scenes`. It lives in layer 4 (sensing) because it needs both scenes
(layer 3) and cameras; every file format is io's.

Determinism: scene i uses only `derive_seed(seed, i)` (attempts, views and noise derive from it), so a
scene's shard does not depend on the worker count or on which scenes were already done.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import ConfigError, DatasetError
from simgrasp.core.rng import derive_seed, make_rng
from simgrasp.io import dataset as ds
from simgrasp.scenes.config import SceneConfig, read_toml, scene_config_from_dict
from simgrasp.sensing.camera import (
    CameraConfig,
    CameraViewsConfig,
    NoiseConfig,
    apply_depth_noise,
    camera_from_dict,
    depth_to_world_points,
    noise_from_dict,
    view_poses,
    views_from_dict,
)

# Seed paths under a scene seed (attempt seeds use the 1-element paths (k,), so these never collide).
VIEW_STREAM = (0, 1)
NOISE_STREAM = (0, 2)


@dataclass(frozen=True)
class SceneFamily:
    """A scene family: how scenes are sampled and settled, the cameras, and what is written per scene."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    views: CameraViewsConfig = field(default_factory=CameraViewsConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    point_clouds: bool = True  # clouds.npz
    ply: bool = False  # cloud_XX.ply per view (off by default: `simgrasp export --ply` writes one on demand)
    # Clouds keep points within this margin (m) of the workspace box (x, y) and above z = -margin; the
    # far table (most pixels) is dropped. None keeps every valid pixel. Depth images are never cropped.
    crop_margin: float | None = 0.05


def load_family(path: str | Path) -> SceneFamily:
    """The family of a scene-family TOML file ([scene], [views], [camera], [noise], [output] sections);
    `path` may name a packaged family (`pile`; `simgrasp.scenes.families.resolve_family`)."""
    from simgrasp.scenes.families import resolve_family

    doc = read_toml(resolve_family(path))
    src = str(path)
    scene = scene_config_from_dict(doc, source=src)
    try:
        views = views_from_dict(doc.get("views", {}))
        camera = camera_from_dict(doc.get("camera", {}))
        noise = noise_from_dict(doc.get("noise", {}))
    except ConfigError as exc:
        raise ConfigError(f"{src}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{src}: {exc}") from None
    output = doc.get("output", {})
    bad = sorted(set(output) - {"point_clouds", "ply", "crop_margin"})
    if bad:
        raise ConfigError(
            f"{src}: unknown field 'output.{bad[0]}'; known fields: crop_margin, point_clouds, ply"
        )
    kw: dict[str, Any] = {
        "point_clouds": bool(output.get("point_clouds", True)),
        "ply": bool(output.get("ply", False)),
    }
    if "crop_margin" in output:
        cm = output["crop_margin"]
        kw["crop_margin"] = None if isinstance(cm, str) and cm.lower() == "none" else float(cm)
    return SceneFamily(scene=scene, camera=camera, views=views, noise=noise, **kw)


# --- one scene ---------------------------------------------------------------------------------------


def sense_scene(spec: Any, library: Library, config: SceneFamily, scene_seed: int) -> dict[str, Any]:
    """Render every view of a settled scene: arrays for views.npz / clouds.npz and per-view clouds."""
    from simgrasp.sensing.render import SceneRenderer, render_model

    cam = config.camera
    T = view_poses(config.views, spec.workspace_xy, make_rng(scene_seed, *VIEW_STREAM))
    noise_rng = make_rng(scene_seed, *NOISE_STREAM)
    model, data = render_model(spec, library, cam)
    depth = np.zeros((len(T), cam.height, cam.width), np.float32)
    seg = np.zeros((len(T), cam.height, cam.width), np.int16)
    with SceneRenderer(model, data, cam) as r:
        for v, Tv in enumerate(T):
            depth[v], seg[v] = r.depth_and_segmentation(Tv)
    out: dict[str, Any] = {"depth": depth, "segmentation": seg, "K": cam.K, "T_world_camera": T}
    used = depth
    if config.noise.enabled:
        used = np.stack([apply_depth_noise(d, config.noise, noise_rng) for d in depth])
        out["depth_noisy"] = used
    clouds = []
    x0, x1, y0, y1 = spec.workspace_xy
    m = config.crop_margin
    for v in range(len(T)):
        _, pw, idx = depth_to_world_points(used[v], cam.K, T[v])
        ids = seg[v].reshape(-1)[idx].astype(np.int16)
        if m is not None:
            keep = (
                (pw[:, 0] >= x0 - m)
                & (pw[:, 0] <= x1 + m)
                & (pw[:, 1] >= y0 - m)
                & (pw[:, 1] <= y1 + m)
                & (pw[:, 2] >= -m)
            )
            pw, ids = pw[keep], ids[keep]
        clouds.append((pw.astype(np.float32), ids))
    out["clouds"] = clouds
    return out


def process_scene(config: SceneFamily, seed: int, library: Library, out: Path, scene_id: int) -> dict[str, Any]:
    """Make, sense and write scene `scene_id` of the dataset of base seed `seed` as one shard
    (`simgrasp.io.dataset.write_scene_shard`); returns its summary (with timings)."""
    from simgrasp.scenes.build import export_meshes, scene_mjcf_xml
    from simgrasp.scenes.settle import make_scene
    from simgrasp.sensing.ply import write_ply

    t0, c0 = time.perf_counter(), time.process_time()
    scene_seed = derive_seed(seed, scene_id)
    result = make_scene(config.scene, library, scene_id, scene_seed)
    timings = dict(result.timings)
    attempts = [dict(a) for a in result.attempts]
    record: dict[str, Any] = {"seed": scene_seed, "attempts": attempts}
    if result.spec is None:
        ds.write_failed_shard(out, scene_id, record)
        return {"scene_id": scene_id, "status": ds.STATUS_FAILED, "attempts": attempts, "timings": timings}
    spec = result.spec
    t1 = time.perf_counter()
    sensed = sense_scene(spec, library, config, scene_seed)
    timings["render_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    meshes = export_meshes(spec, library, Path(out) / ds.MESHES_DIR)
    clouds = sensed["clouds"]

    def ply_files(tmp: Path) -> None:
        for v, (p, i) in enumerate(clouds):
            write_ply(tmp / f"cloud_{v:02d}.ply", p, i)

    ds.write_scene_shard(
        out,
        scene_id,
        {"n_objects": len(spec.objects), **record},
        scene=spec.to_json(),
        # The temporary shard sits next to the final one, so the relative mesh path resolves the same.
        scene_xml=lambda tmp: scene_mjcf_xml(spec, library, ds.MESH_DIR_FROM_SHARD, model_dir=tmp),
        views={
            k: sensed[k]
            for k in ("depth", "segmentation", "K", "T_world_camera", "depth_noisy")
            if k in sensed
        },
        clouds=clouds if config.point_clouds else None,
        meshes=meshes,
        extra=ply_files if config.ply else None,
    )
    timings["write_s"] = time.perf_counter() - t2
    timings["total_s"] = time.perf_counter() - t0
    timings["cpu_s"] = time.process_time() - c0  # all threads of this process (llvmpipe renders on threads)
    return {"scene_id": scene_id, "status": ds.STATUS_ACCEPTED, "attempts": attempts, "timings": timings}


def check_library(library: Library, split: str) -> None:
    """The library is intact (every file matches its manifest) and has objects of `split`."""
    from simgrasp.assets.library import default_library_dir

    bad = library.verify()
    if bad:
        builtin = Path(library.root).resolve() == default_library_dir().resolve()
        fix = (
            "rebuild it with `simgrasp assets build`"
            if builtin
            else f"rerun the `simgrasp assets import ... --out {library.root}` that made it"
        )
        raise DatasetError(
            f"library {library.root} is damaged: {len(bad)} file(s) differ from its manifest "
            f"(e.g. {bad[0]}); {fix}"
        )
    if not library.by_split(split):
        raise ConfigError(
            f"scene config: split {split!r} has no objects in library {library.root} (its splits: "
            f"{', '.join(library.splits)}); set `split` to one of them or 'all'"
        )


def summarize(out: Path) -> dict[str, Any]:
    """Totals over the complete shards of a dataset (accepted, failed, rejected attempts by reason)."""
    shards = ds.complete_shards(out)
    reasons: dict[str, int] = {}
    for s in shards.values():
        for a in s.get("attempts", []):
            if not a.get("accepted"):
                reasons[a.get("reason") or "unknown"] = reasons.get(a.get("reason") or "unknown", 0) + 1
    return {
        "scenes_complete": len(shards),
        "scenes_accepted": sum(1 for s in shards.values() if s.get("status") == ds.STATUS_ACCEPTED),
        "scenes_failed": sum(1 for s in shards.values() if s.get("status") == ds.STATUS_FAILED),
        "attempts_rejected": sum(reasons.values()),
        "rejected_reasons": dict(sorted(reasons.items())),
    }


def timing_summary(results: list[dict[str, Any]]) -> dict[str, float]:
    """Mean seconds per accepted scene of each timed step (empty when none was accepted)."""
    keys = ("sample_s", "compile_s", "settle_s", "render_s", "write_s", "total_s", "cpu_s")
    acc = [r["timings"] for r in results if r.get("status") == ds.STATUS_ACCEPTED]
    return {k: float(np.mean([t.get(k, 0.0) for t in acc])) for k in keys} if acc else {}
