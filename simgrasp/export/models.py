"""The per-object model files of a GraspNet-1Billion export: what graspnetAPI's `GraspNetEval` reads.

    models/OOO/nontextured.ply   collision mesh faces over its vertices + dense surface samples (`model_ply_bytes`)
    models/OOO/textured.obj      the collision mesh (dex-net's `ObjFile`)
    models/OOO/textured.sdf      signed distance grid of the collision mesh (dex-net's `SdfFile`, `sdf_file_bytes`)

graspnetAPI reads `nontextured.ply` as a point cloud (`o3d.io.read_point_cloud`: every vertex), then
voxel-samples it at 8 mm to assign grasps to objects, find gripper collisions and count the points in a
grasp's closing region. A collision mesh's own vertices (8 for a box) leave holes in that cloud, so the
file also holds points sampled on the surface, one per `DENSE_SPACING_M`^2 of area (GraspNet's scanned
models hold a vertex every millimetre or so). The faces index the mesh's own vertices only, so a mesh
reader (trimesh) still gets the collision mesh; the samples are unreferenced vertices.

The SDF is dex-net's text format, which graspnetAPI reads when no pickled model (`dex_models/OOO.pkl`)
exists: a line `nx ny nz`, a line with the grid origin (m, object frame), a line with the cell size
(m), then nx*ny*nz signed distances (m, negative inside), x fastest. Grid point (i, j, k) lies at
origin + resolution * (i, j, k). Like dex-net's own SDF generator the grid is a cube around the mesh's
bounding box with `SDF_PADDING` cells of margin on each side.
"""

from __future__ import annotations

import io

import numpy as np

from simgrasp.core.errors import InputError

DENSE_SPACING_M = 0.001  # one surface sample per mm^2
SDF_DIM = 100  # cells per axis (dex-net's default sdf_dim)
SDF_PADDING = 5  # cells of margin around the bounding box (dex-net's default)


def dense_surface_points(mesh, spacing: float = DENSE_SPACING_M, seed: int = 0) -> np.ndarray:
    """(N, 3) points sampled uniformly on `mesh`'s surface, N = ceil(area / spacing^2) (deterministic)."""
    import trimesh

    n = int(np.ceil(float(mesh.area) / spacing**2))
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts, dtype=np.float64)


def model_ply_bytes(mesh, spacing: float = DENSE_SPACING_M, seed: int = 0) -> bytes:
    """nontextured.ply: the mesh's vertices and faces, then the dense surface samples as extra vertices."""
    import trimesh

    dense = dense_surface_points(mesh, spacing, seed)
    out = trimesh.Trimesh(np.concatenate([np.asarray(mesh.vertices, dtype=np.float64), dense]),
                          np.asarray(mesh.faces), process=False)
    data = out.export(file_type="ply")
    if not isinstance(data, bytes):  # trimesh returns bytes for a binary PLY when no file object is given
        raise TypeError(f"trimesh PLY export gave {type(data).__name__}, not bytes")
    return data


def mesh_obj_bytes(mesh) -> bytes:
    """textured.obj: `v` and `f` lines of the mesh (what dex-net's ObjFile parses)."""
    buf = io.StringIO()
    np.savetxt(buf, np.asarray(mesh.vertices, dtype=np.float64), fmt="v %.9g %.9g %.9g")
    np.savetxt(buf, np.asarray(mesh.faces, dtype=np.int64) + 1, fmt="f %d %d %d")
    return buf.getvalue().encode()


def signed_distance(mesh, points: np.ndarray) -> np.ndarray:
    """Signed distance (m) of `points` to the watertight `mesh`: negative inside (open3d ray-parity sign)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.faces, dtype=np.uint32)))
    q = o3d.core.Tensor.from_numpy(np.ascontiguousarray(points, dtype=np.float32))
    return np.asarray(scene.compute_signed_distance(q).numpy(), dtype=np.float64)


def sdf_grid(mesh, dim: int = SDF_DIM, padding: int = SDF_PADDING) -> tuple[np.ndarray, np.ndarray, float]:
    """(data (dim, dim, dim) m, origin (3,) m, resolution m) of `mesh`'s signed distance on a cube grid."""
    if not mesh.is_watertight:
        raise InputError("sdf_grid: the collision mesh is not watertight; its inside is undefined (repair it "
                         "with `simgrasp assets import`)")
    if dim <= 2 * padding + 1:
        raise InputError(f"sdf_grid: dim {dim} leaves no cells inside a padding of {padding}")
    lo, hi = np.asarray(mesh.bounds, dtype=np.float64)
    resolution = float(np.max(hi - lo)) / (dim - 2 * padding - 1)
    centre = (lo + hi) / 2
    origin = centre - resolution * (dim - 1) / 2
    ijk = np.stack(np.meshgrid(*[np.arange(dim)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    data = signed_distance(mesh, origin + resolution * ijk).reshape(dim, dim, dim)
    return data, origin, resolution


def sdf_file_bytes(data: np.ndarray, origin: np.ndarray, resolution: float) -> bytes:
    """dex-net's .sdf text: dims, origin, resolution, then the values with x fastest (its reader's loop)."""
    nx, ny, nz = data.shape
    head = f"{nx} {ny} {nz}\n" + " ".join(f"{float(x):.9g}" for x in origin) + f"\n{float(resolution):.9g}\n"
    values = np.transpose(np.asarray(data, dtype=np.float64), (2, 1, 0)).reshape(-1)  # k, j, i loops: i fastest
    buf = io.StringIO()
    np.savetxt(buf, values, fmt="%.7f")
    return head.encode() + buf.getvalue().encode()
