"""`DataConfig`: how (scene, view) samples become network inputs and per-point supervision (frozen).

Owns the sampling, cropping, augmentation and label-assignment settings of `simgrasp.data`.

Label assignment radius (`assign_radius`, default 0.01 m): a cloud point takes the labels of the
nearest labeled grasp point *of the same object* only when that point is closer than this; farther
points are unlabeled (docs/design.md §9: graspnet-baseline's unlimited nearest assignment turns a
dropped label into a wrong label borrowed from a distant point). 1 cm rather than 5 mm because
simgrasp's default candidate grid puts about 48 grasp points on an object (1-2 cm apart on a 5-10 cm
object, versus graspnet-1Billion's 5 mm voxels): at 5 mm most object seeds would be unlabeled, at 1 cm
every surface point is within about half a grid spacing of a labeled point, and the gripper's
geometry (2 cm fingers, 5 cm crop cylinder) changes little over 1 cm. Use about half the grasp-point
spacing of your label grid; the per-epoch metrics report the fraction of object seeds labeled.
`far_seeds="nearest"` drops the radius (graspnet-baseline's rule: no object seed is without a label).

Score source (`score`): "hybrid" by default, physical where the cell was verified and analytic elsewhere
(docs/benchmarks.md "Score source" has the measurements that chose it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

from simgrasp.core.errors import ConfigError
from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE, SCORE_SOURCES

ScoreSource = Literal["physical", "analytic", "hybrid"]
FAR_SEEDS = ("missing", "ignore", "nearest")


@dataclass(frozen=True)
class DataConfig:
    """Sampling, augmentation and label assignment of training samples (metres, radians)."""

    num_points: int = 4096  # points per cloud fed to the network (the net config's num_points)
    augment: bool = False  # random flip and rotation (train only)
    flip_probability: float = 0.5  # flip x -> -x (the camera's y-z plane), graspnet-baseline's 0.5
    max_rotation: float = math.pi / 6  # rotation about the camera's z (view) axis, uniform in ±this
    workspace_margin: float | None = 0.02  # crop to the box of the points above the table ± this (None: no crop)
    table_z: float = 0.005  # m: cloud points higher than this above the table (z = 0) count as objects for the crop
    assign_radius: float = 0.01  # see the module docstring
    # object seeds beyond assign_radius: "missing" (-1: no label, out of every loss, robust L_u included),
    # "ignore" (-2: not supervised) or "nearest" (graspnet-baseline: every object point takes the nearest
    # grasp point of its object, however far)
    far_seeds: str = "missing"
    score: str = DEFAULT_SCORE_SOURCE  # "hybrid" (default), "physical" or "analytic" (simgrasp.data.source)
    seed: int = 0  # sampling and augmentation streams derive from (seed, epoch, sample index)
    fixed_sampling: bool = False  # the same points (and augmentation) every epoch: overfit checks
    # 0: a fresh random point subset of the cloud every epoch; K >= 1: sample i uses one of K fixed subsets
    # (epoch mod K) while augmentation stays fresh, so a per-subset cache (the network's neighbour plan,
    # simgrasp.data.loader) is reused; see docs/benchmarks.md, "Training throughput"
    point_subsets: int = 0

    def __post_init__(self) -> None:
        if self.num_points < 1:
            raise ConfigError(f"DataConfig.num_points={self.num_points}; give a positive point count")
        if not 0.0 <= self.flip_probability <= 1.0:
            raise ConfigError(f"DataConfig.flip_probability={self.flip_probability} must lie in [0, 1]")
        if not 0.0 <= self.max_rotation <= math.pi:
            raise ConfigError(f"DataConfig.max_rotation={self.max_rotation} must lie in [0, pi] radians")
        if self.workspace_margin is not None and self.workspace_margin < 0:
            raise ConfigError(f"DataConfig.workspace_margin={self.workspace_margin}; use >= 0 m or None")
        if not self.assign_radius > 0:
            raise ConfigError(f"DataConfig.assign_radius={self.assign_radius}; use a positive radius in m "
                              "(about half your grasp-point spacing, default 0.01)")
        if self.far_seeds not in FAR_SEEDS:
            raise ConfigError(f"DataConfig.far_seeds={self.far_seeds!r}; choose one of {FAR_SEEDS}")
        if self.score not in SCORE_SOURCES:
            raise ConfigError(f"DataConfig.score={self.score!r}; choose one of {SCORE_SOURCES}")
        if self.point_subsets < 0:
            raise ConfigError(f"DataConfig.point_subsets={self.point_subsets}; use 0 (fresh subsets) or K >= 1")

    def replace(self, **changes: Any) -> DataConfig:
        return replace(self, **changes)
