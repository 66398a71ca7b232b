"""Layer 5: the labels stage. Analytic labels over the candidate grid plus physics-verified labels of a
budgeted, stratified sample of the valid candidates, written into a scenes dataset.

`simgrasp.labels.config.LabelConfig` (light), `simgrasp.labels.scene.label_scene` (one scene; imports
candidates and physics, hence mujoco), `simgrasp.labels.sampling` (the physics sampling rule, numpy
only) and `simgrasp.labels.scene_job` (one scene's label files and the dataset's labels_meta.json; the
resumable, parallel run over all scenes is `simgrasp.stages.labels`). The on-disk format is
`simgrasp.io.labels`. Never imports torch.
"""

from simgrasp.labels.config import LabelConfig

__all__ = ["LabelConfig"]
