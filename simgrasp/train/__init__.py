"""Layer 6: training the GraspNet network on simgrasp labels (never imports mujoco).

`TrainConfig` (frozen; graspnet-baseline's optimiser and schedule), `fit(dataset, config, out)` (the
loop: checkpoints, exact resume, per-epoch metrics CSV / TensorBoard; `simgrasp.stages.train` runs it),
`graspnet_loss` (GraspNet's loss weighting with any `simgrasp.losses` entry) and `NetworkPlanner` (a
checkpoint as a `Planner` returning world-frame GraspSets for evaluation).
This package imports torch only when one of its torch names is first used, so its torch-free
configuration modules (`config`) load without torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simgrasp.runtime.lazy import lazy_attributes

if TYPE_CHECKING:
    from simgrasp.train.checkpoint import dataset_hash, load_checkpoint, overlay_hash, save_checkpoint
    from simgrasp.train.config import TrainConfig, loss_label, loss_record
    from simgrasp.train.loop import FitResult, data_config, fit
    from simgrasp.train.loss import EpochMetrics, graspnet_loss
    from simgrasp.train.planner import NetworkPlanner

# Each public name and the module that defines it, imported on first use (PEP 562).
_WHERE = {
    **dict.fromkeys(("dataset_hash", "load_checkpoint", "overlay_hash", "save_checkpoint"), "checkpoint"),
    **dict.fromkeys(("TrainConfig", "loss_label", "loss_record"), "config"),
    **dict.fromkeys(("FitResult", "data_config", "fit"), "loop"),
    **dict.fromkeys(("EpochMetrics", "graspnet_loss"), "loss"),
    "NetworkPlanner": "planner",
}

__getattr__ = lazy_attributes(__name__, _WHERE)


__all__ = [
    "EpochMetrics", "FitResult", "NetworkPlanner", "TrainConfig", "data_config", "dataset_hash", "fit",
    "graspnet_loss", "load_checkpoint", "loss_label", "loss_record", "overlay_hash", "save_checkpoint",
]
