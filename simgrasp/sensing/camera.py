"""Depth cameras as plain data: intrinsics (`CameraConfig`), view poses on a spherical cap (`CameraViewsConfig`),
projection helpers and the sensor noise model (`NoiseConfig`). No MuJoCo here (see `sensing.render`).

Conventions: OpenCV camera frame (x right, y down, z forward) and pixel centres at integer
coordinates, so pixel (u, v) = (column, row) sees the ray K^-1 [u, v, 1]. Poses are `T_world_camera`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from simgrasp.core.errors import ConfigError
from simgrasp.core.transforms import look_at
from simgrasp.runtime.ranges import LIMITS, check_range


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole depth camera; the default is RealSense-D435-like (640x480, fx = fy = 615)."""

    width: int = 640
    height: int = 480
    fx: float = 615.0
    fy: float = 615.0
    cx: float | None = None  # None: image centre, (width - 1) / 2
    cy: float | None = None
    near: float = 0.1  # m, clipping planes (points outside read as depth 0)
    far: float = 2.0

    def __post_init__(self) -> None:
        check_range("camera: 'width'", self.width, 1, LIMITS["pixels"], integer=True)
        check_range("camera: 'height'", self.height, 1, LIMITS["pixels"], integer=True)
        for name in ("fx", "fy", "cx", "cy", "near", "far"):
            check_range(f"camera: {name!r}", getattr(self, name))
        if self.fx <= 0 or self.fy <= 0:
            raise ConfigError(f"camera: 'fx' and 'fy' must be > 0, got {self.fx}, {self.fy}")
        if not 0 < self.near < self.far:
            raise ConfigError(f"camera: need 0 < 'near' < 'far', got near={self.near}, far={self.far}")

    @property
    def principal(self) -> tuple[float, float]:
        cx = (self.width - 1) / 2 if self.cx is None else float(self.cx)
        cy = (self.height - 1) / 2 if self.cy is None else float(self.cy)
        return cx, cy

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix (OpenCV)."""
        cx, cy = self.principal
        return np.array([[self.fx, 0.0, cx], [0.0, self.fy, cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> CameraConfig:
        """The same camera at another resolution (same field of view)."""
        sx, sy = width / self.width, height / self.height
        cx, cy = self.principal
        return CameraConfig(width, height, self.fx * sx, self.fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5,
                            self.near, self.far)


@dataclass(frozen=True)
class CameraViewsConfig:
    """K camera views on a spherical cap around the workspace centre, looking at it."""

    count: int = 8
    radius: tuple[float, float] = (0.55, 0.70)  # m from the target
    elevation_deg: tuple[float, float] = (35.0, 80.0)  # above the table plane
    sampling: str = "fibonacci"  # "fibonacci": even spread, random azimuth offset; "random": uniform on the cap
    target_z: float = 0.0  # height of the look-at point above the table top

    def __post_init__(self) -> None:
        check_range("views: 'count'", self.count, 1, LIMITS["views"], integer=True)
        for name in ("radius", "elevation_deg"):
            for x in getattr(self, name):
                check_range(f"views: {name!r}", x)
        check_range("views: 'target_z'", self.target_z)
        if not (0 < self.radius[0] <= self.radius[1]):
            raise ConfigError(f"views: 'radius' must be [min, max] with 0 < min <= max, got {list(self.radius)}")
        e0, e1 = self.elevation_deg
        if not (0 < e0 <= e1 <= 90):
            raise ConfigError(f"views: 'elevation_deg' must be [min, max] within (0, 90], got {[e0, e1]}")
        if self.sampling not in ("fibonacci", "random"):
            raise ConfigError(f"views: 'sampling' must be 'fibonacci' or 'random', got {self.sampling!r}")


@dataclass(frozen=True)
class NoiseConfig:
    """Depth sensor noise; off by default (labels and tests use exact depth).

    sigma(z) = sigma_base + sigma_quadratic * z^2 (structured-light sensors: error grows with z^2);
    `dropout`: fraction of valid pixels lost at random; pixels at depth discontinuities larger than
    `edge_jump` are lost with probability `edge_dropout` or become "flying pixels" (a depth between the
    two sides) with probability `edge_flying`.
    """

    enabled: bool = False
    sigma_base: float = 0.0005  # m
    sigma_quadratic: float = 0.0015  # 1/m
    dropout: float = 0.01
    edge_jump: float = 0.01  # m
    edge_dropout: float = 0.3
    edge_flying: float = 0.2

    def __post_init__(self) -> None:
        for name in ("sigma_base", "sigma_quadratic", "edge_jump"):
            if getattr(self, name) < 0:
                raise ConfigError(f"noise: {name!r} must be >= 0, got {getattr(self, name)}")
        for name in ("dropout", "edge_dropout", "edge_flying"):
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(f"noise: {name!r} must be in [0, 1], got {getattr(self, name)}")
        if self.edge_dropout + self.edge_flying > 1:
            raise ConfigError("noise: 'edge_dropout' + 'edge_flying' must be <= 1")


def _dataclass_from(cls: type, data: Mapping[str, Any], section: str) -> Any:
    import dataclasses

    known = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(data) - known)
    if bad:
        raise ConfigError(f"[{section}]: unknown field {bad[0]!r}; known fields: {', '.join(sorted(known))}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def camera_from_dict(data: Mapping[str, Any]) -> CameraConfig:
    return _dataclass_from(CameraConfig, data, "camera")


def views_from_dict(data: Mapping[str, Any]) -> CameraViewsConfig:
    return _dataclass_from(CameraViewsConfig, data, "views")


def noise_from_dict(data: Mapping[str, Any]) -> NoiseConfig:
    return _dataclass_from(NoiseConfig, data, "noise")


def view_poses(views: CameraViewsConfig, workspace_xy: tuple[float, float, float, float], rng: np.random.Generator
               ) -> np.ndarray:
    """(K, 4, 4) `T_world_camera` on the cap, each looking at the workspace centre (OpenCV frames)."""
    x0, x1, y0, y1 = workspace_xy
    target = np.array([(x0 + x1) / 2, (y0 + y1) / 2, views.target_z])
    k = views.count
    s0, s1 = np.sin(np.radians(views.elevation_deg[0])), np.sin(np.radians(views.elevation_deg[1]))
    if views.sampling == "fibonacci":
        # Equal-area spiral on the cap: sin(elevation) evenly spaced, azimuth by the golden angle.
        offset = float(rng.uniform(0.0, 2 * np.pi))
        t = (np.arange(k) + 0.5) / k
        sin_el = s0 + (s1 - s0) * t
        az = offset + np.arange(k) * np.pi * (3.0 - np.sqrt(5.0))
    else:
        sin_el = rng.uniform(s0, s1, size=k)
        az = rng.uniform(0.0, 2 * np.pi, size=k)
    radius = rng.uniform(views.radius[0], views.radius[1], size=k)
    cos_el = np.sqrt(1.0 - sin_el**2)
    eyes = target + radius[:, None] * np.stack([cos_el * np.cos(az), cos_el * np.sin(az), sin_el], axis=1)
    return np.stack([look_at(e, target) for e in eyes])


def free_view_pose(azimuth_deg: float, elevation_deg: float, distance: float,
                   target: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """`T_world_camera` of a free viewpoint given in spherical coordinates around `target`."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    t = np.asarray(target, dtype=np.float64)
    eye = t + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return look_at(eye, t)


def depth_to_points(depth: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (N, 3) float32 of the valid (depth > 0) pixels and their flat pixel indices (N,)."""
    w = depth.shape[1]
    flat = depth.reshape(-1)
    idx = np.flatnonzero(flat > 0)
    # float32 throughout (depth is float32; 1e-7 m rounding at 1 m): half the memory traffic of float64.
    z = flat[idx].astype(np.float32)
    v, u = np.divmod(idx, w)
    x = (u.astype(np.float32) - np.float32(K[0, 2])) * z * np.float32(1.0 / K[0, 0])
    y = (v.astype(np.float32) - np.float32(K[1, 2])) * z * np.float32(1.0 / K[1, 1])
    return np.stack([x, y, z], axis=1), idx


def depth_to_world_points(depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points_camera, points_world, pixel indices) of the valid pixels of one depth image (float32 points)."""
    pc, idx = depth_to_points(depth, K)
    T = np.asarray(T_world_camera, dtype=np.float32)
    # Column-wise instead of pc @ R.T: an (N, 3) x (3, 3) BLAS call is slow under thread contention.
    pw = pc[:, 0:1] * T[:3, 0] + pc[:, 1:2] * T[:3, 1] + pc[:, 2:3] * T[:3, 2] + T[:3, 3]
    return pc, pw, idx


def apply_depth_noise(depth: np.ndarray, noise: NoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of `depth` (0 = no return); the input is unchanged. Identity when noise is off."""
    d = np.array(depth, dtype=np.float32, copy=True)
    if not noise.enabled:
        return d
    valid = d > 0
    # Edges first, on the clean image: a pixel whose 4-neighbour differs by more than edge_jump.
    big = np.zeros_like(valid)
    other = np.zeros_like(d)
    for axis in (0, 1):
        for shift in (1, -1):
            nb = np.roll(d, shift, axis=axis)
            # no wrap-around: the border row/column compares with itself
            border = (0 if shift == 1 else -1)
            if axis == 0:
                nb[border, :] = d[border, :]
            else:
                nb[:, border] = d[:, border]
            jump = np.abs(nb - d) > noise.edge_jump
            take = jump & ~big
            other[take] = nb[take]
            big |= jump
    u = rng.random(d.shape)
    edge_drop = big & (u < noise.edge_dropout)
    flying = big & (u >= noise.edge_dropout) & (u < noise.edge_dropout + noise.edge_flying) & (other > 0)
    mix = rng.random(d.shape).astype(np.float32)
    d = np.where(flying, d + mix * (other - d), d)
    sigma = noise.sigma_base + noise.sigma_quadratic * d.astype(np.float64) ** 2
    d = (d + rng.normal(size=d.shape) * sigma).astype(np.float32)
    drop = (rng.random(d.shape) < noise.dropout) | edge_drop | ~valid | (d <= 0)
    d[drop] = 0.0
    return d
