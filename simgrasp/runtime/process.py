"""The process-wide settings of simgrasp, in one place.

Two settings must be made before a library reads them, once per process: MuJoCo fixes its OpenGL
backend when it is first imported (any simgrasp module may be first to import it), and OpenMP reads
OMP_WAIT_POLICY once, when torch starts (spinning threads collapse throughput on shared cores:
docs/benchmarks.md, "Threads on shared cores"). `apply_defaults` makes both, and is called by the package
root, so a library user, the CLI and every worker process get them; a user's own MUJOCO_GL /
OMP_WAIT_POLICY wins. `single_threaded_worker` is what a worker process of a pool calls first: one
OpenMP thread, so that N workers use N cores. Nothing heavy is imported here.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys

TORCH_BEFORE_SIMGRASP = False  # torch was imported before `apply_defaults` ran (then the policy is too late)
WAIT_POLICY_SET_HERE = False  # `apply_defaults` chose OMP_WAIT_POLICY (the user had not)


def apply_defaults() -> None:
    """Headless MuJoCo rendering (EGL where libEGL exists, else OSMesa), passive OpenMP waiting, and no
    INFO line from PyOpenGL on every start. Idempotent."""
    global TORCH_BEFORE_SIMGRASP, WAIT_POLICY_SET_HERE
    os.environ.setdefault("MUJOCO_GL", "egl" if ctypes.util.find_library("EGL") else "osmesa")
    if "OMP_WAIT_POLICY" not in os.environ:
        TORCH_BEFORE_SIMGRASP = "torch" in sys.modules
        WAIT_POLICY_SET_HERE = True
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    logging.getLogger("OpenGL").setLevel(logging.WARNING)


def single_threaded_worker() -> None:
    """A pool worker's first call: passive waiting and one OpenMP thread (before torch or CoACD loads)."""
    apply_defaults()
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
