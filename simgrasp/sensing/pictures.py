"""Pictures of scenes: RGB renders from a dataset camera or a free viewpoint, with grasps drawn as
gripper outlines (what a user looks at to trust a dataset).

A grasp (GraspGroup layout, docs/design.md §3) is drawn in its grasp frame (x approach, y closing, z
height) as a U: two finger bars reaching from x = depth - finger_length to x = depth at y = +-width/2,
the palm bar joining their roots, and a short stem behind it along -x. Sizes come from
`simgrasp.gripper.geometry.GripperGeometry`; bars are drawn thin so that many grasps stay readable.
Colour runs from red (lowest score drawn) to green (highest).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import DatasetError, InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io.atomic import atomic_write_bytes
from simgrasp.scenes.spec import SceneSpec
from simgrasp.sensing.camera import CameraConfig, free_view_pose

BAR = 0.0018  # m, half thickness of the drawn bars
STEM = 0.03  # m, length of the approach stem behind the palm


def score_colors(score: np.ndarray) -> np.ndarray:
    """(N, 4) RGBA from red (low) through yellow to green (high), scores normalised over the set."""
    s = np.asarray(score, dtype=np.float64)
    t = (s - s.min()) / (s.max() - s.min()) if len(s) and s.max() > s.min() else np.ones_like(s)
    r = np.clip(2.0 * (1.0 - t), 0.0, 1.0)
    g = np.clip(2.0 * t, 0.0, 1.0)
    return np.stack([r, g, np.full_like(t, 0.1), np.ones_like(t)], axis=1)


def grasp_overlays(grasps: GraspSet, geometry: GripperGeometry | None = None) -> list:
    """Overlay boxes (sensing.render.OverlayGeom) drawing each grasp as a gripper outline."""
    import mujoco

    from simgrasp.sensing.render import OverlayGeom

    g = geometry or GripperGeometry()
    out = []
    colors = score_colors(grasps.score)
    box = int(mujoco.mjtGeom.mjGEOM_BOX)
    for k in range(len(grasps)):
        R, t = grasps.rotation[k], grasps.translation[k]
        w = float(g.clip_width(grasps.width[k]))
        d = float(grasps.depth[k])
        root = d - g.finger_length
        half_len = 0.5 * g.finger_length
        parts = [  # (centre in the grasp frame, half extents)
            ((root + half_len, -(0.5 * w + BAR), 0.0), (half_len, BAR, BAR)),
            ((root + half_len, +(0.5 * w + BAR), 0.0), (half_len, BAR, BAR)),
            ((root - BAR, 0.0, 0.0), (BAR, 0.5 * w + 2 * BAR, BAR)),
            ((root - 2 * BAR - 0.5 * STEM, 0.0, 0.0), (0.5 * STEM, BAR, BAR)),
        ]
        rgba = tuple(float(x) for x in colors[k])
        mat = tuple(float(x) for x in R.reshape(-1))
        for c, h in parts:
            out.append(OverlayGeom(box, tuple(h), tuple(float(x) for x in R @ np.array(c) + t), mat, rgba))  # type: ignore[arg-type]  # tuple() of fixed-size vectors: mypy cannot see their length
    return out


def render_rgb(spec: SceneSpec, library: Library, camera: CameraConfig, T_world_camera: np.ndarray,
               grasps: GraspSet | None = None, geometry: GripperGeometry | None = None) -> np.ndarray:
    """(H, W, 3) uint8 render of `spec` from `T_world_camera`, grasps drawn if given."""
    from simgrasp.sensing.render import SceneRenderer, render_model

    model, data = render_model(spec, library, camera)
    overlays = grasp_overlays(grasps, geometry) if grasps is not None and len(grasps) else []
    with SceneRenderer(model, data, camera, max_geom=1000 + len(overlays)) as r:
        return r.rgb(T_world_camera, overlays)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB image as PNG atomically."""
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, np.asarray(image, dtype=np.uint8), extension=".png")
    atomic_write_bytes(Path(path), buf.getvalue())
    Path(path).chmod(0o644)  # atomic writes start owner-only (mkstemp)
    return Path(path)


@dataclass(frozen=True)
class RenderRequest:
    """What `simgrasp render` draws."""

    scene: int
    view: int | None = None  # dataset camera index; None: free viewpoint below
    azimuth_deg: float = -60.0
    elevation_deg: float = 50.0
    distance: float = 0.75
    width: int = 960
    height: int = 720
    grasps: Path | None = None
    top: int = 50
    library: Path | None = None


def load_dataset_scene(dataset: str | Path, scene_id: int,
                       library: str | Path | None = None) -> tuple[SceneSpec, Library]:
    """A dataset scene and its object library (default: the dataset's), checked to belong together."""
    from simgrasp.io.dataset import SceneDataset

    dset = SceneDataset(dataset)
    spec = SceneSpec.from_json(dset.scene_json(scene_id))
    lib = Library.load(library or dset.meta.get("library_root"))
    if lib.hash != spec.library_hash:
        raise DatasetError(
            f"library {lib.root} is not the one scene {scene_id} was made with (hash differs); "
            "pass the dataset's library with --library"
        )
    return spec, lib


def render_dataset_scene(dataset: str | Path, req: RenderRequest, out: str | Path) -> Path:
    """Render scene `req.scene` of a dataset to the PNG `out`."""
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.io.grasps import load_graspgroup

    dset = SceneDataset(dataset)
    spec, library = load_dataset_scene(dataset, req.scene, req.library)
    cam_cfg = dset.meta.get("config", {}).get("camera", {})
    base = CameraConfig(**{k: v for k, v in cam_cfg.items()}) if cam_cfg else CameraConfig()
    if req.view is not None:
        views = dset.views(req.scene)
        n = len(views["T_world_camera"])
        if not 0 <= req.view < n:
            raise InputError(f"--view {req.view}: scene {req.scene} has views 0..{n - 1}")
        camera, T = base, views["T_world_camera"][req.view]
    else:
        camera = base.scaled(req.width, req.height)
        x0, x1, y0, y1 = spec.workspace_xy
        T = free_view_pose(req.azimuth_deg, req.elevation_deg, req.distance, ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
    grasps = None
    if req.grasps is not None:
        grasps = load_graspgroup(req.grasps)
        if req.top and len(grasps) > req.top:
            grasps = grasps[np.argsort(-grasps.score, kind="stable")[: req.top]]
    return write_png(out, render_rgb(spec, library, camera, T, grasps))


def random_grasps_near_objects(spec: SceneSpec, library: Library, rng: np.random.Generator, per_object: int = 3,
                               geometry: GripperGeometry | None = None) -> GraspSet:
    """Placeholder grasps for pictures: top-down-ish approaches through each object's centre, random
    in-plane angle, width from the object's size. Not labels; only for drawing until real labels exist."""
    from simgrasp.core.transforms import look_at

    g = geometry or GripperGeometry()
    rows = []
    for i, o in enumerate(spec.objects):
        rec = library.get(o.name)
        for _ in range(per_object):
            a = rng.normal(size=3) * np.array([0.35, 0.35, 0.0]) + np.array([0.0, 0.0, -1.0])
            a /= np.linalg.norm(a)  # approach: mostly downward
            T = look_at(np.asarray(o.pos) - a, np.asarray(o.pos))  # z axis of T = approach
            R_cam = T[:3, :3]
            ang = rng.uniform(0, np.pi)
            y = np.cos(ang) * R_cam[:, 0] + np.sin(ang) * R_cam[:, 1]
            z = np.cross(a, y)
            R = np.stack([a, y, z], axis=1)
            width = float(min(g.max_width, 1.2 * float(np.median(rec.extents_m))))
            rows.append((float(rng.uniform(0.1, 1.0)), width, g.finger_height, 0.02, R, np.asarray(o.pos), i))
    return GraspSet(
        score=np.array([r[0] for r in rows]), width=np.array([r[1] for r in rows]),
        height=np.array([r[2] for r in rows]), depth=np.array([r[3] for r in rows]),
        rotation=np.stack([r[4] for r in rows]), translation=np.stack([r[5] for r in rows]),
        object_id=np.array([r[6] for r in rows]),
    )


# --- pictures of one grasp trial -----------------------------------------------------------------------


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    """The image with `text` written in its top-left corner (white on a dark band)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(np.asarray(image, dtype=np.uint8))
    draw = ImageDraw.Draw(im)
    box = draw.textbbox((4, 3), text)
    draw.rectangle((0, 0, box[2] + 4, box[3] + 3), fill=(20, 20, 20))
    draw.text((4, 3), text, fill=(255, 255, 255))
    return np.asarray(im)


def render_trial_frames(model, apply, indices, lookat: np.ndarray, captions: list[str] | None = None,
                        size: tuple[int, int] = (320, 240)) -> list[np.ndarray]:
    """RGB frames (H, W, 3) of states `indices` of one trial.

    `model` is the trial's compiled MjModel; `apply(data, k)` sets a MjData to the trial's state k (the
    `TrialTrajectory.apply` of `simgrasp.physics.trajectory`, which also places the gripper's base).
    Convex hulls are shown (what the trial collides), and `captions` are written on the frames.
    """
    import mujoco

    d = mujoco.MjData(model)
    w, h = size
    cam = mujoco.MjvCamera()
    cam.lookat[:] = np.asarray(lookat, dtype=np.float64)
    cam.distance, cam.azimuth, cam.elevation = 0.55, -60.0, -25.0
    opt = mujoco.MjvOption()
    opt.geomgroup[3] = 1  # show the convex hulls the trial collides
    frames = []
    with mujoco.Renderer(model, h, w) as r:
        for n, k in enumerate(indices):
            apply(d, int(k))
            r.update_scene(d, camera=cam, scene_option=opt)
            img = r.render().copy()
            frames.append(_caption(img, captions[n]) if captions else img)
    return frames


def write_strip(path: str | Path, frames: list[np.ndarray]) -> Path:
    """The frames side by side as one PNG."""
    return write_png(path, np.concatenate(frames, axis=1))


def write_video(path: str | Path, frames: list[np.ndarray], fps: int = 30) -> Path:
    """The frames as an mp4 (imageio-ffmpeg), written atomically."""
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, np.stack(frames), extension=".mp4", fps=fps)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)
