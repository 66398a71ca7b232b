"""The model files graspnetAPI's GraspNetEval reads (models/OOO/textured.sdf, textured.obj, nontextured.ply),
read back the way dex-net's `SdfFile` / `ObjFile` and open3d's `read_point_cloud` read them (re-written
here: text lines of the SDF with x fastest, `v` / `f` lines of the OBJ, every PLY vertex).

The SDF is checked against signed distances known in closed form at hand-picked points of two library
objects: a box (centre, face centres, points outside a face and beyond a corner) and a torus (tube
centre, inside the hole, above the tube), interpolated trilinearly as dex-net's `Sdf3D` does.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from simgrasp.assets.library import Library
from simgrasp.export import models


def read_sdf(data: bytes) -> tuple[np.ndarray, np.ndarray, float]:
    """dex-net SdfFile._read_3d: dims, origin, resolution, then sdf_data[i][j][k] for k, j, i loops."""
    lines = data.decode().splitlines()
    nx, ny, nz = (int(x) for x in lines[0].split())
    origin = np.array([float(x) for x in lines[1].split()])
    resolution = float(lines[2])
    vals = np.array([float(x) for x in lines[3:3 + nx * ny * nz]])
    assert len(lines) == 3 + nx * ny * nz
    return vals.reshape(nz, ny, nx).transpose(2, 1, 0), origin, resolution


def trilinear(grid: np.ndarray, origin: np.ndarray, res: float, p: np.ndarray) -> float:
    g = (np.asarray(p, dtype=np.float64) - origin) / res
    i0 = np.floor(g).astype(int)
    f = g - i0
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (f[0] if dx else 1 - f[0]) * (f[1] if dy else 1 - f[1]) * (f[2] if dz else 1 - f[2])
                out += w * grid[i0[0] + dx, i0[1] + dy, i0[2] + dz]
    return float(out)


def _mesh(name: str):
    lib = Library.load(None)
    return trimesh.load(lib.path(lib.get(name).collision_mesh), force="mesh", process=False)


def box_sd(p: np.ndarray, half: np.ndarray) -> float:
    q = np.abs(p) - half
    return float(np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0.0))


@pytest.mark.parametrize("point", [(0.015, 0, 0), (0.025, 0, 0), (0, 0, 0.04015), (0.035, 0, 0), (0, -0.0315, 0.01),
                                   (0.03, 0.0265, 0.045), (0.01, 0.005, -0.03)])
def test_box_sdf_file_matches_the_box(point):
    mesh = _mesh("seen_box_04")
    grid, origin, res = read_sdf(models.sdf_file_bytes(*models.sdf_grid(mesh, dim=60)))
    half = np.array([0.025, 0.0215, 0.04015])
    p = np.array(point, dtype=np.float64)
    assert grid.shape == (60, 60, 60) and res == pytest.approx(0.0803 / 49)
    # trilinear interpolation of a distance field is exact where one plane is nearest; the points are
    # away from the medial axes (where two faces are equally near and the field has a kink)
    assert trilinear(grid, origin, res, p) == pytest.approx(box_sd(p, half), abs=0.5 * res)


def test_torus_sdf_file_matches_the_torus():
    mesh = _mesh("novel_torus_00")
    grid, origin, res = read_sdf(models.sdf_file_bytes(*models.sdf_grid(mesh, dim=80)))
    R, r = 0.0361, 0.0101
    # the tessellated tube (12 segments around it) lies inside the true circle by up to r (1 - cos(pi / 12))
    # and the ring (32 segments) by up to R (1 - cos(pi / 32))
    tol = 0.5 * res + r * (1 - np.cos(np.pi / 12)) + R * (1 - np.cos(np.pi / 32))
    for p, want in [((R + 0.004, 0, 0.002), np.hypot(0.004, 0.002) - r), ((0.01, 0, 0), R - r - 0.01),
                    ((0, -R, 0.02), 0.02 - r), ((-R, 0, -0.005), -0.005),
                    ((R + r + 0.004, 0, 0), 0.004)]:
        assert trilinear(grid, origin, res, np.array(p)) == pytest.approx(want, abs=tol), p


def test_obj_and_ply_read_back_as_the_mesh_and_a_dense_cloud(tmp_path):
    mesh = _mesh("seen_box_04")
    obj = models.mesh_obj_bytes(mesh).decode().splitlines()
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in obj if ln.startswith("v ")])
    f = np.array([[int(x) - 1 for x in ln.split()[1:]] for ln in obj if ln.startswith("f ")])
    np.testing.assert_allclose(v, mesh.vertices, atol=1e-9)
    np.testing.assert_array_equal(f, mesh.faces)
    (tmp_path / "m.ply").write_bytes(models.model_ply_bytes(mesh))
    import open3d as o3d

    pts = np.asarray(o3d.io.read_point_cloud(str(tmp_path / "m.ply")).points)
    assert len(pts) == 8 + int(np.ceil(mesh.area / 1e-6))
    # every point on the box's surface, and no 8 mm voxel of the surface without one (graspnetAPI's sampling)
    half = np.array([0.025, 0.0215, 0.04015])
    assert max(abs(box_sd(p, half)) for p in pts[::50]) < 1e-7  # float32 PLY
    cells = {tuple(c) for c in np.floor(pts / 0.008).astype(int)}
    surf, _ = trimesh.sample.sample_surface(mesh, 5000, seed=np.random.default_rng(1).integers(1 << 31))
    assert {tuple(c) for c in np.floor(surf / 0.008).astype(int)} <= cells
    back = trimesh.load(tmp_path / "m.ply", process=False)
    np.testing.assert_array_equal(back.faces, mesh.faces)  # a mesh reader still gets the collision mesh
