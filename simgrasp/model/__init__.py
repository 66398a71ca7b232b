"""Layer 5: the GraspNet-1Billion baseline network in pure PyTorch (CPU, CUDA when present).

PointNet++ backbone with torch-only sampling and grouping (`pointnet2`), grasp geometry
(`geometry`), ApproachNet / CloudCrop / OperationNet / ToleranceNet (`heads`), binned regression
(`bins`), the assembled `GraspNet` (`net`), neighbour plans computed ahead of the forward pass (`plan`),
GraspGroup decoding (`decode`) and the `graspnet`, `cpu` and `cpu-small` configurations (`config`).
Never imports mujoco.
This package imports torch only when one of its torch names is first used, so its torch-free
configuration modules (`config`) load without torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simgrasp.runtime.lazy import lazy_attributes

if TYPE_CHECKING:
    from simgrasp.model.bins import bin_centres, decode_bins, value_to_bin
    from simgrasp.model.config import CONFIGS, CPU, CPU_SMALL, GRASPNET, BinSpec, NetConfig, get_config
    from simgrasp.model.decode import decode_grasps, decode_grasps_batch
    from simgrasp.model.geometry import cylinder_query, generate_views, viewpoint_to_matrix
    from simgrasp.model.net import OUTPUT_KEYS, GraspNet, build_model
    from simgrasp.model.plan import collate_plans, neighbour_plan
    from simgrasp.model.pointnet2 import (
        PointNet2Backbone,
        ball_query,
        farthest_point_sample,
        three_interpolate,
        three_nn,
    )

# Each public name and the module that defines it, imported on first use (PEP 562).
_WHERE = {
    **dict.fromkeys(("bin_centres", "decode_bins", "value_to_bin"), "bins"),
    **dict.fromkeys(("CONFIGS", "CPU", "CPU_SMALL", "GRASPNET", "BinSpec", "NetConfig", "get_config"), "config"),
    **dict.fromkeys(("decode_grasps", "decode_grasps_batch"), "decode"),
    **dict.fromkeys(("cylinder_query", "generate_views", "viewpoint_to_matrix"), "geometry"),
    **dict.fromkeys(("OUTPUT_KEYS", "GraspNet", "build_model"), "net"),
    **dict.fromkeys(("collate_plans", "neighbour_plan"), "plan"),
    **dict.fromkeys(("PointNet2Backbone", "ball_query", "farthest_point_sample", "three_interpolate", "three_nn"),
                    "pointnet2"),
}

__getattr__ = lazy_attributes(__name__, _WHERE)


__all__ = [
    "CONFIGS", "CPU", "CPU_SMALL", "GRASPNET", "OUTPUT_KEYS", "BinSpec", "GraspNet", "NetConfig", "PointNet2Backbone",
    "ball_query", "bin_centres", "build_model", "collate_plans", "cylinder_query", "decode_bins", "decode_grasps",
    "decode_grasps_batch", "farthest_point_sample", "generate_views", "get_config", "neighbour_plan",
    "three_interpolate", "three_nn", "value_to_bin", "viewpoint_to_matrix",
]
