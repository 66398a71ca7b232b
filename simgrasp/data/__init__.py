"""Layer 5: torch datasets of labeled scenes for the GraspNet network (never imports mujoco).

`GraspDataset` turns (scene, camera view) samples into camera-frame clouds with per-point objectness
and the labels of nearby grasp points on the network's grid (`grid`), observed and clean;
`seed_targets` (`assign`) reads them at the network's seeds and chosen views after the forward pass.
Configuration: `DataConfig`; label sources: `LabelRows`, `DatasetLabels`.
"""

from simgrasp.data.assign import label_view_index, seed_targets
from simgrasp.data.config import DataConfig
from simgrasp.data.dataset import GraspDataset, augmentation_matrix, collate, workspace_mask
from simgrasp.data.grid import IGNORE, MISSING
from simgrasp.data.source import DatasetLabels, LabelRows

__all__ = [
    "IGNORE", "MISSING", "DataConfig", "DatasetLabels", "GraspDataset", "LabelRows",
    "augmentation_matrix", "collate", "label_view_index", "seed_targets", "workspace_mask",
]
