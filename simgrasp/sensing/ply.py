"""PLY export of point clouds: xyz (float32), colour by object (uchar rgb) and an int `object_id` property.

MeshLab, CloudCompare and open3d open these files; the object id travels as an extra per-vertex
property (CloudCompare shows it as a scalar field). open3d is imported inside the functions only.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from simgrasp.scenes.build import object_rgba

TABLE_RGB = (150, 150, 150)


def object_colors(object_id: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours: the scene palette per object id, grey for -1 (table, walls)."""
    ids = np.asarray(object_id, dtype=np.int64)
    n = int(ids.max()) + 1 if len(ids) and ids.max() >= 0 else 0
    lut = np.array([TABLE_RGB] + [np.round(np.array(object_rgba(i)[:3]) * 255) for i in range(n)], dtype=np.uint8)
    return lut[np.clip(ids + 1, 0, None)]


def write_ply(path: str | Path, points: np.ndarray, object_id: np.ndarray | None = None) -> Path:
    """Write a binary PLY of `points` (N, 3), coloured by `object_id` (N,) when given. Atomic."""
    import open3d as o3d

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
    pc = o3d.t.geometry.PointCloud()
    pc.point.positions = o3d.core.Tensor(pts)  # type: ignore[call-overload]  # open3d's Tensor takes a numpy array (stub lists dtypes only)
    if object_id is not None:
        ids = np.asarray(object_id).reshape(-1)
        pc.point.colors = o3d.core.Tensor(np.ascontiguousarray(object_colors(ids)))  # type: ignore[call-overload]  # open3d's Tensor takes a numpy array (stub lists dtypes only)
        pc.point.object_id = o3d.core.Tensor(np.ascontiguousarray(ids.astype(np.int32).reshape(-1, 1)))  # type: ignore[call-overload]  # open3d's Tensor takes a numpy array (stub lists dtypes only)
    # open3d writes by file name, so write a temporary sibling and rename it into place.
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".tmp-", suffix=".ply", dir=path.parent)
    os.close(fd)
    try:
        if not o3d.t.io.write_point_cloud(tmp, pc, write_ascii=False):  # type: ignore[arg-type]  # open3d takes a str path (its stub says PathLike)
            raise OSError(f"open3d could not write {path}")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(points (N, 3) float32, object ids (N,) or None) of a PLY written by `write_ply`."""
    import open3d as o3d

    pc = o3d.t.io.read_point_cloud(str(path))  # type: ignore[arg-type]  # open3d takes a str path (its stub says PathLike)
    pts = pc.point.positions.numpy().astype(np.float32)
    ids = pc.point.object_id.numpy().reshape(-1) if "object_id" in pc.point else None
    return pts, ids
