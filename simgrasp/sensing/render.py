"""Headless MuJoCo rendering of scenes: depth, segmentation (scene object ids) and RGB, with overlays.

Owns the OpenGL side of sensing. One GL context per process is kept and reused across scenes (creating
one is slow: docs/benchmarks.md, "Figures moved out of docstrings"); each compiled model gets its own
MjrContext. The backend is EGL where libEGL
exists, else OSMesa; set MUJOCO_GL to choose (it must be set before mujoco is first imported).

The render model is the scene compiled by `simgrasp.scenes.build.scene_mjspec` plus one fixed camera
`sensor` carrying the intrinsics; its pose is written per view. MuJoCo cameras look along -z with y up;
OpenCV's look along +z with y down, so R_world_mujococam = R_world_opencvcam @ diag(1, -1, -1).
Rendered pixel i covers [i, i + 1) in MuJoCo's image plane, i.e. its centre sits at i + 0.5; the
camera's principal point is shifted by half a pixel so that OpenCV's integer pixel centres hold exactly.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import mujoco
import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import SimulationError
from simgrasp.scenes.build import geom_object_ids, scene_mjspec
from simgrasp.scenes.spec import SceneSpec
from simgrasp.sensing.camera import CameraConfig

SENSOR_CAMERA = "sensor"
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])
_PIXEL_PITCH = 3e-6  # m; any value works, MuJoCo only uses focal length / sensor size ratios

_GL: dict[str, Any] = {}


def _gl_context(width: int, height: int) -> Any:
    """The process's GL context (created once, grown if a larger image is asked for)."""
    ctx = _GL.get("ctx")
    if ctx is not None and _GL["size"][0] >= width and _GL["size"][1] >= height:
        return ctx
    if ctx is not None:
        ctx.free()
    try:
        ctx = _context_class()(max(width, 64), max(height, 64))
    except Exception as exc:  # missing libEGL / libOSMesa, no device
        raise SimulationError(
            f"cannot create a headless OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} ({exc}); "
            "install libegl1 or libosmesa6, or set MUJOCO_GL=osmesa before starting"
        ) from exc
    _GL["ctx"], _GL["size"] = ctx, (width, height)
    return ctx


def _context_class() -> Any:
    """mujoco's GLContext, unless mujoco was imported before simgrasp chose a backend and picked GLFW
    on a machine without a display: then EGL's (or OSMesa's) context class directly."""
    cls = mujoco.GLContext
    if "glfw" in getattr(cls, "__module__", "") and not os.environ.get("DISPLAY"):
        try:
            from mujoco.egl import GLContext as cls  # type: ignore[no-redef]  # one name for the GL context class of the chosen backend
        except Exception:  # noqa: BLE001 -- no libEGL (an ImportError or a failed EGL init)
            from mujoco.osmesa import GLContext as cls  # type: ignore[no-redef]  # one name for the GL context class of the chosen backend
    return cls


def add_sensor_camera(ms: mujoco.MjSpec, camera: CameraConfig) -> None:
    """Add the `sensor` camera with `camera`'s intrinsics (pose set per render) and size the offscreen buffer."""
    cx, cy = camera.principal
    cam = ms.worldbody.add_camera(name=SENSOR_CAMERA)
    cam.resolution = [camera.width, camera.height]
    cam.sensor_size = [camera.width * _PIXEL_PITCH, camera.height * _PIXEL_PITCH]
    cam.focal_pixel = [camera.fx, camera.fy]
    # MuJoCo's principal offset (measured): image x = W/2 - px and y = H/2 - py, pixel centres at i + 0.5.
    cam.principal_pixel = [camera.width / 2 - (cx + 0.5), camera.height / 2 - (cy + 0.5)]
    ms.visual.global_.offwidth = max(int(ms.visual.global_.offwidth), camera.width)
    ms.visual.global_.offheight = max(int(ms.visual.global_.offheight), camera.height)
    ms.stat.extent = 1.0  # so znear / zfar below are metres
    ms.visual.map.znear = camera.near
    ms.visual.map.zfar = camera.far


def render_model(spec: SceneSpec, library: Library, camera: CameraConfig, **kwargs: Any
                 ) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile `spec` with the sensor camera (objects at their spec poses, no stepping)."""
    ms = scene_mjspec(spec, library, offscreen=(camera.width, camera.height), **kwargs)
    add_sensor_camera(ms, camera)
    try:
        model = ms.compile()
    except Exception as exc:
        raise SimulationError(f"scene {spec.scene_id}: render model does not compile ({exc})") from exc
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@dataclass(frozen=True)
class OverlayGeom:
    """A visual-only geom drawn into a render (e.g. a gripper outline): box/capsule/... in the world."""

    type: int  # mujoco.mjtGeom value
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    mat: tuple[float, ...]  # 3x3 rotation, row-major
    rgba: tuple[float, float, float, float]


class SceneRenderer:
    """Renders one compiled scene model (with a `sensor` camera) from arbitrary OpenCV camera poses."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera: CameraConfig, max_geom: int = 4000):
        self.model, self.data, self.camera = model, data, camera
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, SENSOR_CAMERA)
        if self.cam_id < 0:
            raise SimulationError("render model has no 'sensor' camera; build it with sensing.render.render_model")
        self._ctx = _gl_context(camera.width, camera.height)
        self._ctx.make_current()
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._opt = mujoco.MjvOption()  # default geom groups 0-2 visible: hulls (group 3) stay hidden
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.cam_id
        self._rect = mujoco.MjrRect(0, 0, camera.width, camera.height)
        self._geom_obj = geom_object_ids(model)
        h, w = camera.height, camera.width
        self._rgb = np.empty((h, w, 3), dtype=np.uint8)
        self._depth = np.empty((h, w), dtype=np.float32)

    def close(self) -> None:
        if self._mjr is not None:
            self._ctx.make_current()
            self._mjr.free()
            self._mjr = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _update(self, T_world_camera: np.ndarray, overlays: Sequence[OverlayGeom] = ()) -> None:
        T = np.asarray(T_world_camera, dtype=np.float64)
        # mjv_updateScene reads the camera pose from data.cam_xpos / cam_xmat, so writing them moves it.
        self.data.cam_xpos[self.cam_id] = T[:3, 3]
        self.data.cam_xmat[self.cam_id] = (T[:3, :3] @ _CV_TO_MJ).reshape(-1)
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        for g in overlays:
            if self._scene.ngeom >= self._scene.maxgeom:
                break
            mujoco.mjv_initGeom(self._scene.geoms[self._scene.ngeom], int(g.type), np.asarray(g.size, float),
                                np.asarray(g.pos, float), np.asarray(g.mat, float), np.asarray(g.rgba, np.float32))
            self._scene.ngeom += 1

    def depth_and_segmentation(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Depth (H, W) float32 in m along the optical axis (0 = no return) and object ids (H, W) int16.

        Ids are scene object indices; -1 is table, walls or background.
        """
        self._ctx.make_current()
        self._update(T_world_camera)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(self._rect, self._scene, self._mjr)
            mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._mjr)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        rgb = self._rgb[::-1].astype(np.int64)  # GL rows run bottom-up
        segid = rgb[..., 0] + (rgb[..., 1] << 8) + (rgb[..., 2] << 16)  # 0 = background, else scene geom + 1
        lut = np.full(self._scene.ngeom + 1, -1, dtype=np.int64)
        hit = np.zeros(self._scene.ngeom + 1, dtype=bool)
        for k in range(self._scene.ngeom):
            g = self._scene.geoms[k]
            if g.segid < 0:
                continue
            hit[g.segid + 1] = True
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and 0 <= g.objid < len(self._geom_obj):
                lut[g.segid + 1] = self._geom_obj[g.objid]
        segid = np.clip(segid, 0, len(lut) - 1)
        seg = lut[segid].astype(np.int16)
        # Reverse-Z depth buffer (1 at near, 0 at far) to metric depth: z = f n / (n + b (f - n)).
        n, f = self.camera.near, self.camera.far
        b = self._depth[::-1].astype(np.float64)
        z = (f * n) / (n + b * (f - n))
        valid = hit[segid] & (b > 0) & (z < f * (1 - 1e-6))
        depth = np.where(valid, z, 0.0).astype(np.float32)
        seg[~valid] = -1
        return depth, seg

    def rgb(self, T_world_camera: np.ndarray, overlays: Sequence[OverlayGeom] = ()) -> np.ndarray:
        """Colour image (H, W, 3) uint8 from `T_world_camera`, with `overlays` drawn in."""
        self._ctx.make_current()
        self._update(T_world_camera, overlays)
        mujoco.mjr_render(self._rect, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return self._rgb[::-1].copy()
