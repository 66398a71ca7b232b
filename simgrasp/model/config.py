"""Network configurations: frozen dataclasses for GraspNet-1Billion's baseline and a CPU-sized one.

Owns `NetConfig`, `BinSpec` and the named configurations (`GRASPNET`, `CPU`, `CPU_SMALL`, `get_config`).

`graspnet` is the paper's network (Fang et al., CVPR 2020; docs/design.md §9): 20 000 input points;
PointNet++ set abstraction to 2048/1024/512/256 points with radii 0.04/0.1/0.2/0.3 m and 64/32/16/16
neighbours; two feature-propagation layers back to the 1024 SA2 points = seeds with 256 features;
V = 300 approach views, A = 12 in-plane angles, D = 4 depths (0.01-0.04 m); cylinder crops of radius
0.05 m from −0.02 m to each depth with 64 points; OperationNet/ToleranceNet widths 128.

`cpu` is the same architecture, smaller, to train in minutes on a 2-core CPU: 4096 points;
SA to 1024/256/128/64 points (same radii) with 32/16/16/16 neighbours; 256 seeds with 128 features
(6 % of the cloud, like graspnet's 1024 of 20 000); MLPs at half width or less; V = 60 views with
6 view-score bins; A = 12, D = 4 as in the paper; 16-point crops.

`cpu-small` is `cpu` on 2048 points with SA to 512/128/64/32 points (128 seeds), everything else equal.

Binned heads: view scores, grasp scores, widths and tolerances are predicted as logits over
bins so that every classification loss applies; the value is decoded as the expectation over the bin
centres (differentiable, for the baseline's regression losses) or the argmax centre.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from simgrasp.core.errors import ConfigError


@dataclass(frozen=True)
class BinSpec:
    """`num` bin centres evenly spaced over [low, high], both ends included (nearest-centre binning)."""

    low: float
    high: float
    num: int

    def __post_init__(self) -> None:
        if self.num < 2 or not self.high > self.low:
            raise ConfigError(f"BinSpec(low={self.low}, high={self.high}, num={self.num}) needs num >= 2 "
                              "and high > low")

    def centres(self) -> list[float]:
        step = (self.high - self.low) / (self.num - 1)
        return [self.low + i * step for i in range(self.num)]


@dataclass(frozen=True)
class NetConfig:
    """Every size of the network. Seeds are the SA2 points: num_seeds == sa_npoints[1]."""

    name: str
    num_points: int
    sa_npoints: tuple[int, int, int, int]
    sa_radii: tuple[float, float, float, float]
    sa_nsamples: tuple[int, int, int, int]
    sa_mlps: tuple[tuple[int, ...], ...]  # per SA layer, the widths after the (C_in + 3) input
    fp_mlps: tuple[tuple[int, ...], ...]  # two FP layers (SA4→SA3, SA3→SA2)
    num_view: int
    num_angle: int
    depths: tuple[float, ...]  # the D crop depths, m
    cylinder_radius: float = 0.05
    cylinder_hmin: float = -0.02
    crop_nsample: int = 64
    crop_mlp: tuple[int, ...] = (64, 128, 256)
    approach_hidden: int = 256
    op_hidden: int = 128
    view_bins: BinSpec = field(default_factory=lambda: BinSpec(0.0, 1.0, 11))
    score_bins: BinSpec = field(default_factory=lambda: BinSpec(0.0, 1.0, 11))  # 1.1 − μ, 0 = no grasp
    width_bins: BinSpec = field(default_factory=lambda: BinSpec(0.0, 0.10, 11))  # m
    tolerance_bins: BinSpec = field(default_factory=lambda: BinSpec(0.0, 0.05, 6))  # m
    crop_chunk: int = 2_000_000  # seed × point pairs per cylinder-query chunk (bounds memory)

    def __post_init__(self) -> None:
        if len(self.sa_npoints) != 4 or len(self.sa_radii) != 4 or len(self.sa_nsamples) != 4:
            raise ConfigError(f"config {self.name!r}: four SA layers need four npoints, radii and nsamples")
        if len(self.sa_mlps) != 4 or len(self.fp_mlps) != 2:
            raise ConfigError(f"config {self.name!r}: need 4 sa_mlps and 2 fp_mlps")
        if list(self.sa_npoints) != sorted(self.sa_npoints, reverse=True) or self.sa_npoints[0] > self.num_points:
            raise ConfigError(f"config {self.name!r}: sa_npoints {self.sa_npoints} must decrease and not "
                              f"exceed num_points={self.num_points}")
        if not self.depths or list(self.depths) != sorted(self.depths) or self.depths[0] <= self.cylinder_hmin:
            raise ConfigError(f"config {self.name!r}: depths {self.depths} must increase and exceed hmin")
        if self.num_view < 1 or self.num_angle < 2:
            raise ConfigError(f"config {self.name!r}: num_view >= 1 and num_angle >= 2 needed")

    @property
    def num_seeds(self) -> int:
        return self.sa_npoints[1]

    @property
    def num_depth(self) -> int:
        return len(self.depths)

    @property
    def seed_feature_dim(self) -> int:
        return self.fp_mlps[-1][-1]

    def with_(self, **changes: Any) -> NetConfig:
        """A copy with fields changed (configs are frozen)."""
        return replace(self, **changes)


GRASPNET = NetConfig(
    name="graspnet",
    num_points=20_000,
    sa_npoints=(2048, 1024, 512, 256),
    sa_radii=(0.04, 0.1, 0.2, 0.3),
    sa_nsamples=(64, 32, 16, 16),
    sa_mlps=((64, 64, 128), (128, 128, 256), (128, 128, 256), (128, 128, 256)),
    fp_mlps=((256, 256), (256, 256)),
    num_view=300,
    num_angle=12,
    depths=(0.01, 0.02, 0.03, 0.04),
)

CPU = NetConfig(
    name="cpu",
    num_points=4096,
    sa_npoints=(1024, 256, 128, 64),
    sa_radii=(0.04, 0.1, 0.2, 0.3),
    sa_nsamples=(32, 16, 16, 16),
    sa_mlps=((32, 32, 64), (64, 64, 128), (64, 64, 128), (64, 64, 128)),
    fp_mlps=((128, 128), (128, 128)),
    num_view=60,
    num_angle=12,
    depths=(0.01, 0.02, 0.03, 0.04),
    crop_nsample=16,
    crop_mlp=(32, 64, 128),
    approach_hidden=128,
    op_hidden=64,
    view_bins=BinSpec(0.0, 1.0, 6),
    score_bins=BinSpec(0.0, 1.0, 11),
    width_bins=BinSpec(0.0, 0.10, 11),
    tolerance_bins=BinSpec(0.0, 0.05, 6),
)

# The cpu network on half the points: SA to 512/128/64/32 points (same radii and neighbours), 128 seeds
# (6 % of the cloud, as in cpu and graspnet), every width as in cpu. Its cost per step and per CPU-second
# against cpu: docs/benchmarks.md, "Training throughput".
CPU_SMALL = CPU.with_(name="cpu-small", num_points=2048, sa_npoints=(512, 128, 64, 32))

CONFIGS: dict[str, NetConfig] = {"graspnet": GRASPNET, "cpu": CPU, "cpu-small": CPU_SMALL}


def get_config(name: str) -> NetConfig:
    """The named configuration ("graspnet", "cpu" or "cpu-small")."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise ConfigError(f"unknown network config {name!r}; choose one of {sorted(CONFIGS)}") from None
