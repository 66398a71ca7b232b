"""`CandidateConfig`: the grasp candidate grid and the analytic stage's settings (frozen).

The grid is GraspNet-1Billion's (docs/design.md §6): grasp points on each object's collision-mesh
surface x `n_views` approach views (Fibonacci sphere) x `n_angles` in-plane angles over [0, pi) x
`depths`. The default is a small grid for fast runs; `CandidateConfig.graspnet()` is the full one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from simgrasp.core.errors import ConfigError
from simgrasp.io.labels import LABEL_SEMANTICS

GRASPNET_FRICTION = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)  # graspnetAPI's evaluation list, ascending
GRASPNET_DEPTHS = (0.01, 0.02, 0.03, 0.04)
# What the analytic labels mean. Part of every candidate cache key and of the resolved label config, so
# a change of meaning relabels scenes and never serves a stale cache entry. History:
# 1: contacts on the tessellated collision mesh;
# 2: contacts and normals on the exact MuJoCo primitive for primitive objects (the shape MuJoCo
#    simulates), and the contact rule a named setting (default "crossing", as in version 1);
# 3: the collision flags are the one collision rule's verdict (simgrasp.gripper.collision: boxes shrunk by
#    a 1 mm graze, exact for every cell the sampled tests leave free), the family's walls included.
ANALYTIC_VERSION: int = int(LABEL_SEMANTICS["analytic"])
CONTACT_RULES = ("crossing", "graspnetapi")  # simgrasp.candidates.contacts


@dataclass(frozen=True)
class CandidateConfig:
    """Grid sizes, sampling densities and analytic thresholds (metres, radians)."""

    n_points: int = 64  # grasp points per object (farthest-point subsample of a dense surface sample)
    point_spacing: float | None = None  # if set: stop adding points once they are this close (n_points caps)
    n_views: int = 60  # approach views on a Fibonacci sphere (GraspNet: 300)
    n_angles: int = 6  # in-plane angles k*pi/n_angles, k = 0..n_angles-1 (GraspNet: 12)
    depths: tuple[float, ...] = GRASPNET_DEPTHS  # fingertip reach past the grasp point, m
    friction: tuple[float, ...] = GRASPNET_FRICTION  # mu list for force closure, ascending
    width_margin: float = 0.01  # added to the symmetric contact opening (m), split over both fingers
    approach_distance: float = 0.05  # pre-grasp offset back along -x (m); its swept volume is checked
    empty_min_points: int = 10  # fewer target-surface samples than this in the closing region: empty
    sample_spacing: float = 0.004  # fine surface samples (fingers, closing region), m
    coarse_spacing: float = 0.008  # coarse surface samples (palm and its approach sweep), m
    seed: int = 0  # seeds each object's grasp points together with its mesh hash (rng=None path)
    contact_rule: str = "crossing"  # "crossing" (measured in physics) or "graspnetapi" (each finger on its half)
    exact_primitives: bool = True  # contacts and normals on the object's MuJoCo primitive when it has one
    analytic_version: int = ANALYTIC_VERSION  # the labels' meaning (not a setting: always the current one)
    ray_engine: str = "auto"  # "auto" (embree when importable), "embree" or "triangle" (rtree, slow)
    cache: bool = True  # per-object on-disk cache of the object-frame stage
    cache_dir: str | None = None  # default $SIMGRASP_CACHE/candidates or ~/.cache/simgrasp/candidates

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ConfigError:
            return ConfigError(f"CandidateConfig.{name} = {getattr(self, name)!r}: {why}")

        for name in ("n_points", "n_views", "n_angles", "empty_min_points"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < (0 if name == "empty_min_points" else 1):
                raise bad(name, "must be a positive integer")
        for name in ("width_margin", "approach_distance", "sample_spacing", "coarse_spacing"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0) or (name.endswith("spacing") and v <= 0):
                raise bad(name, "must be a non-negative finite length in metres (spacings > 0)")
        if self.point_spacing is not None and not self.point_spacing > 0:
            raise bad("point_spacing", "must be None or a positive spacing in metres")
        object.__setattr__(self, "depths", tuple(float(d) for d in self.depths))
        object.__setattr__(self, "friction", tuple(float(m) for m in self.friction))
        if not self.depths or any(not (0 < d < 0.2) for d in self.depths) or list(self.depths) != sorted(self.depths):
            raise bad("depths", "must be ascending depths in (0, 0.2) m, e.g. (0.01, 0.02, 0.03, 0.04)")
        if not self.friction or any(m <= 0 for m in self.friction) or list(self.friction) != sorted(set(self.friction)):
            raise bad("friction", "must be distinct ascending positive coefficients, e.g. (0.2, 0.4, ..., 1.2)")
        if self.contact_rule not in CONTACT_RULES:
            raise bad("contact_rule", f"must be one of {CONTACT_RULES}")
        if self.analytic_version != ANALYTIC_VERSION:
            raise bad("analytic_version", f"this simgrasp labels with analytic version {ANALYTIC_VERSION}; "
                      "relabel with `simgrasp label DATASET --overwrite`")
        if self.ray_engine not in ("auto", "embree", "triangle"):
            raise bad("ray_engine", 'must be "auto", "embree" or "triangle"')

    @staticmethod
    def graspnet(**overrides: Any) -> CandidateConfig:
        """GraspNet-1Billion's full grid: 300 views x 12 angles x 4 depths (points per object: 64)."""
        base: dict[str, Any] = {"n_points": 64, "n_views": 300, "n_angles": 12, "depths": GRASPNET_DEPTHS}
        base.update(overrides)
        return CandidateConfig(**base)

    def replace(self, **changes: Any) -> CandidateConfig:
        return dataclasses.replace(self, **changes)

    @property
    def angles(self) -> np.ndarray:
        """In-plane angles (A,) over [0, pi): a parallel jaw is symmetric under a half turn."""
        return np.arange(self.n_angles, dtype=np.float64) * (np.pi / self.n_angles)

    @property
    def grid_shape(self) -> tuple[int, int, int, int]:
        """(points, views, angles, depths) of one object's grid (points: at most n_points)."""
        return (self.n_points, self.n_views, self.n_angles, len(self.depths))

    def object_stage_key(self) -> dict[str, Any]:
        """The fields the per-object (scene-independent) stage depends on: the cache key's config part."""
        skip = {"cache", "cache_dir", "ray_engine"}
        key = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip}
        key["collision_graze_m"] = LABEL_SEMANTICS["collision_graze_m"]  # the cached flags' tolerance
        return key
