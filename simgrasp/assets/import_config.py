"""The settings of one `simgrasp assets import` run (`ImportConfig`), shared by its modules and parsed by
the command line."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from tyro.conf import Suppress

if TYPE_CHECKING:  # the command line parses into ImportConfig: the meshing modules load when a run starts
    from simgrasp.assets.decompose import DecompositionConfig

REPAIR_MODES = ("auto", "strict")
COACD_THRESHOLD = 0.08  # concavity tolerance: higher is coarser and faster


@dataclass(frozen=True)
class ImportConfig:
    """Settings of one import run: the flags of `simgrasp assets import` (docs/scale-out.md, docs/benchmarks.md)
    and, without flags, the repair and CoACD limits; `record` is the manifest's form of them."""

    split: str = "imported"
    """split name given to the imported objects"""
    scale: float | Literal["auto"] = "auto"
    """'auto' (detect mm/cm/m) or a factor to metres, e.g. 0.001"""
    density: float = 500.0
    """kg/m^3 used for mass"""
    friction: Suppress[float] = 0.5  # sliding friction recorded for every imported object
    # CoACD, chosen by measurement on the real-mesh corpus (docs/benchmarks.md, "CoACD settings"):
    max_hulls: int = 16
    """CoACD hull budget per object"""
    coacd_threshold: float | None = None
    """CoACD concavity tolerance (default 0.08; higher: coarser, faster)"""
    coacd_resolution: Suppress[int] = 1000  # surface samples of the concavity metric
    coacd_mcts_iterations: Suppress[int] = 60  # cutting-plane search iterations (CoACD's default: 150)
    coacd_mcts_depth: Suppress[int] = 2  # search depth (CoACD's default: 3)
    max_hull_vertices: Suppress[int] = 64
    time_limit: float = 30.0
    ("CPU seconds per CoACD attempt; past it coarser settings, then the single convex hull, said in the "
     "manifest (0: no limit, results then independent of the machine's speed)")
    min_extent_m: Suppress[float] = 0.005  # largest extent below this after scaling: absurd size (too small)
    max_extent_m: Suppress[float] = 1.0  # largest extent above this after scaling: absurd size (too large)
    # Holes whose filling patch is at most this fraction of the surface area are closed by simple repair.
    max_hole_area_fraction: Suppress[float] = 0.1
    flat_ratio: Suppress[float] = 1e-6  # smallest principal extent / largest below this = zero volume
    max_collision_faces: Suppress[int] = 10_000  # collision meshes above this are decimated (visual kept as given)
    max_simplify_volume_change: Suppress[float] = 0.01  # a decimation that changes volume more is not used
    repair: Literal["auto", "strict"] = "auto"
    ("auto: open / non-manifold surfaces are closed by MeshFix or a watertight voxel remesh; strict: such "
     "surfaces are rejected")
    remesh_resolution: Suppress[int] = 64  # voxels along the largest extent of the voxel remesh (1.6 % of the size)
    convex_hull_fallback: bool = False
    """a surface no repair can close becomes its convex hull instead of being rejected"""
    no_reuse_pieces: bool = False
    """decompose with CoACD even when the file's collision parts are already convex pieces"""
    cache_dir: Suppress[Path | None] = None  # CoACD cache (None: $SIMGRASP_CACHE/coacd or ~/.cache/simgrasp/coacd)
    progress: Suppress[bool] = True  # tqdm progress bar on stderr (the stage's --no-progress)

    @property
    def metres_per_unit(self) -> float | None:
        """The scale given, or None: detect mm / cm / m (see `prepare.detect_scale`)."""
        return None if self.scale == "auto" else float(self.scale)

    @property
    def time_limit_s(self) -> float | None:
        """CPU seconds per CoACD attempt (None: no limit, results independent of the machine's speed)."""
        return self.time_limit if self.time_limit > 0 else None

    @property
    def threshold(self) -> float:
        """CoACD's concavity tolerance."""
        return COACD_THRESHOLD if self.coacd_threshold is None else self.coacd_threshold

    @property
    def decomposition(self) -> DecompositionConfig:
        from simgrasp.assets.decompose import DecompositionConfig

        return DecompositionConfig(threshold=self.threshold, max_hulls=self.max_hulls,
                                   resolution=self.coacd_resolution, max_hull_vertices=self.max_hull_vertices,
                                   mcts_iterations=self.coacd_mcts_iterations, mcts_max_depth=self.coacd_mcts_depth)

    def record(self) -> dict[str, Any]:
        """The manifest's record of these settings (JSON-ready; the settings hash is taken over it)."""
        return {"split": self.split, "scale": self.metres_per_unit, "density_kg_m3": self.density,
                "friction": self.friction, "max_hulls": self.max_hulls, "coacd_threshold": self.threshold,
                "coacd_resolution": self.coacd_resolution, "coacd_mcts_iterations": self.coacd_mcts_iterations,
                "coacd_mcts_depth": self.coacd_mcts_depth, "max_hull_vertices": self.max_hull_vertices,
                "time_limit_s": self.time_limit_s, "reuse_convex_pieces": not self.no_reuse_pieces,
                "min_extent_m": self.min_extent_m, "max_extent_m": self.max_extent_m,
                "max_hole_area_fraction": self.max_hole_area_fraction, "flat_ratio": self.flat_ratio,
                "max_collision_faces": self.max_collision_faces,
                "max_simplify_volume_change": self.max_simplify_volume_change, "repair": self.repair,
                "remesh_resolution": self.remesh_resolution, "convex_hull_fallback": self.convex_hull_fallback,
                "cache_dir": None if self.cache_dir is None else str(self.cache_dir), "progress": self.progress}
