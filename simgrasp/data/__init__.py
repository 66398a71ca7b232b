"""Layer 5: torch datasets of labeled scenes for the GraspNet network (never imports mujoco).

`GraspDataset` turns (scene, camera view) samples into camera-frame clouds with per-point objectness
and the labels of nearby grasp points on the network's grid (`grid`), observed and clean;
`seed_targets` (`assign`) reads them at the network's seeds and chosen views after the forward pass.
Configuration: `DataConfig`; label sources: `LabelRows`, `DatasetLabels`.
This package imports torch only when one of its torch names is first used, so its torch-free
configuration modules (`config`) load without torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simgrasp.runtime.lazy import lazy_attributes

if TYPE_CHECKING:
    from simgrasp.data.assign import label_view_index, seed_targets
    from simgrasp.data.config import DataConfig
    from simgrasp.data.dataset import GraspDataset, augmentation_matrix, collate, workspace_mask
    from simgrasp.data.grid import IGNORE, MISSING
    from simgrasp.data.source import DatasetLabels, LabelRows

# Each public name and the module that defines it, imported on first use (PEP 562).
_WHERE = {
    **dict.fromkeys(("label_view_index", "seed_targets"), "assign"),
    "DataConfig": "config",
    **dict.fromkeys(("GraspDataset", "augmentation_matrix", "collate", "workspace_mask"), "dataset"),
    **dict.fromkeys(("IGNORE", "MISSING"), "grid"),
    **dict.fromkeys(("DatasetLabels", "LabelRows"), "source"),
}

__getattr__ = lazy_attributes(__name__, _WHERE)


__all__ = [
    "IGNORE", "MISSING", "DataConfig", "DatasetLabels", "GraspDataset", "LabelRows",
    "augmentation_matrix", "collate", "label_view_index", "seed_targets", "workspace_mask",
]
