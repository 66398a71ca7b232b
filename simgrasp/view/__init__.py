"""Layer 6: looking at scenes, labels, planners and trials in Rerun (`simgrasp view`, docs/design.md §13).

`scene.view_scene` logs one dataset scene (meshes, per-camera clouds with segmentation, labelled grasps,
a planner's top-k, a trial's trajectory on a timeline) to an `.rrd` file or a spawned viewer;
`mjlog` logs MuJoCo models. Needs the `view` extra (rerun-sdk), imported only when called.
"""

from simgrasp.view.scene import ViewConfig, view_scene

__all__ = ["ViewConfig", "view_scene"]
