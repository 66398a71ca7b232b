"""simgrasp: simulation-grounded parallel-jaw grasp data, robust learning and physics evaluation.

The package root carries the version and two process-wide defaults: MuJoCo fixes its OpenGL backend
when it is first imported, and any simgrasp module may be the first to import it, so the headless
backend is chosen here (EGL where libEGL exists, else OSMesa); and OpenMP reads OMP_WAIT_POLICY once,
when torch starts, so PASSIVE waiting is chosen here too (spinning threads collapse throughput on
shared cores; `simgrasp.train.compute` owns the thread policy). A user's MUJOCO_GL / OMP_WAIT_POLICY
wins. Nothing heavy is imported here.
"""

import ctypes.util as _ctypes_util
import logging as _logging
import os as _os
import sys as _sys

__version__ = "0.2.0"

_os.environ.setdefault("MUJOCO_GL", "egl" if _ctypes_util.find_library("EGL") else "osmesa")

_TORCH_BEFORE_SIMGRASP = "torch" in _sys.modules  # then the policy below comes too late for torch
_OMP_POLICY_SET_HERE = "OMP_WAIT_POLICY" not in _os.environ
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# PyOpenGL, loaded by mujoco's EGL/OSMesa backend, logs an INFO line on every start.
_logging.getLogger("OpenGL").setLevel(_logging.WARNING)
