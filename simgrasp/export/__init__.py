"""Layer 5: datasets in other tools' formats (docs/design.md §13). Generation side: numpy, scipy, Pillow and
MuJoCo (for RGB renders); never torch.

`graspnet1b.export_graspnet1b` writes GraspNet-1Billion's directory layout, which graspnet-baseline and
graspnetAPI read; `labels` maps simgrasp's labels (and corruption overlays) onto GraspNet's label arrays.
"""

from simgrasp.export.graspnet1b import (
           GRASPNET_SPLITS,
           GraspNet1BConfig,
           export_graspnet1b,
           library_object_ids,
)
from simgrasp.export.labels import FAILURE, MISSING, GridLabels, clean_grid, overlay_grid, tolerance_labels

__all__ = ["FAILURE", "GRASPNET_SPLITS", "MISSING", "GraspNet1BConfig", "GridLabels", "clean_grid",
           "export_graspnet1b", "library_object_ids", "overlay_grid", "tolerance_labels"]
