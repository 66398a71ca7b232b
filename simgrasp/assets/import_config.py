"""The settings of one `simgrasp assets import` run (`ImportConfig`), shared by its modules."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from simgrasp.assets.decompose import DecompositionConfig

REPAIR_MODES = ("auto", "strict")


@dataclass(frozen=True)
class ImportConfig:
    """Settings of one import run (each has a CLI flag; docs/scale-out.md and docs/benchmarks.md)."""

    split: str = "imported"  # split name given to the imported objects
    scale: float | None = None  # metres per file unit; None = detect mm / cm / m (see `prepare.detect_scale`)
    density_kg_m3: float = 500.0  # mass = volume of the (repaired) collision mesh x density
    friction: float = 0.5  # sliding friction recorded for every imported object
    # CoACD, chosen by measurement on the real-mesh corpus (docs/benchmarks.md, "CoACD settings"):
    max_hulls: int = 16  # hull budget per non-convex object
    coacd_threshold: float = 0.08  # concavity tolerance: higher is coarser and faster
    coacd_resolution: int = 1000  # surface samples of the concavity metric
    coacd_mcts_iterations: int = 60  # cutting-plane search iterations (CoACD's default: 150)
    coacd_mcts_depth: int = 2  # search depth (CoACD's default: 3)
    max_hull_vertices: int = 64
    # CPU seconds per CoACD attempt; past it, coarser settings, then the single convex hull (the
    # manifest says which). None: no limit, results independent of the machine's speed.
    time_limit_s: float | None = 30.0
    reuse_convex_pieces: bool = True  # a URDF's / multi-part file's convex parts are the hulls (no CoACD)
    min_extent_m: float = 0.005  # largest extent below this after scaling: absurd size (too small)
    max_extent_m: float = 1.0  # largest extent above this after scaling: absurd size (too large)
    # Holes whose filling patch is at most this fraction of the surface area are closed by simple repair.
    max_hole_area_fraction: float = 0.1
    flat_ratio: float = 1e-6  # smallest principal extent / largest below this = zero volume
    max_collision_faces: int = 10_000  # collision meshes above this are decimated (visual kept as given)
    max_simplify_volume_change: float = 0.01  # a decimation that changes volume more is not used
    # "auto": open and non-manifold surfaces go through MeshFix, else a watertight voxel remesh;
    # "strict": such surfaces are rejected (unless convex_hull_fallback).
    repair: str = "auto"
    remesh_resolution: int = 64  # voxels along the largest extent of the voxel remesh (1.6 % of the size)
    convex_hull_fallback: bool = False  # last resort: an unrepairable surface becomes its convex hull
    cache_dir: Path | None = None  # CoACD cache (None: $SIMGRASP_CACHE/coacd or ~/.cache/simgrasp/coacd)
    progress: bool = True  # tqdm progress bar on stderr

    @property
    def decomposition(self) -> DecompositionConfig:
        return DecompositionConfig(threshold=self.coacd_threshold, max_hulls=self.max_hulls,
                                   resolution=self.coacd_resolution, max_hull_vertices=self.max_hull_vertices,
                                   mcts_iterations=self.coacd_mcts_iterations, mcts_max_depth=self.coacd_mcts_depth)
