"""Layer 6: evaluation of any grasp planner in simulation.

Owns the planner protocol and the built-in planners (network, analytic antipodal baseline, random,
oracle, user callable, folder of GraspGroup files), analytic AP exactly as graspnetAPI computes it,
physics evaluation of the same grasps (success@1, top-k success, physics AP, failure reasons), clutter
removal (VGN/GIGA protocol), the results files (JSON, markdown table, PNG plots) and the end-to-end
demo stage. Importing this package is light: mujoco, torch and open3d are imported inside the
functions that need them (torch only on the network planner's path).
"""

from simgrasp.evaluate.settings import EvaluateConfig

__all__ = ["EvaluateConfig"]
