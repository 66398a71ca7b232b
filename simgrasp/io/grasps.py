"""GraspGroup `.npy` files: the grasp exchange format shared with graspnetAPI."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.core.grasp import GraspSet
from simgrasp.io.atomic import atomic_save_npy

NPY_MAGIC = b"\x93NUMPY"


def save_graspgroup(path: str | Path, grasps: GraspSet) -> None:
    """Write (N, 17) GraspGroup rows atomically; graspnetAPI's `GraspGroup().from_npy(path)` reads it."""
    atomic_save_npy(Path(path), grasps.to_graspgroup_array())


def load_graspgroup(path: str | Path, max_width: float | None = None) -> GraspSet:
    """Read a GraspGroup `.npy` file (N, 17) into a GraspSet, validated (`GraspSet.check`: proper
    rotations, widths in [0, max_width]); never unpickles."""
    p = Path(path)
    if not p.is_file():
        what = "is a folder" if p.is_dir() else "does not exist"
        raise InputError(f"grasp file {p} {what}; pass a GraspGroup .npy of shape (N, 17)")
    try:
        with open(p, "rb") as f:
            head = f.read(6)
    except OSError as exc:
        raise InputError(f"grasp file {p} cannot be read ({exc.strerror or exc})") from None
    if head != NPY_MAGIC:
        kind = "an .npz archive" if head[:2] == b"PK" else "empty" if not head else "not a .npy file"
        raise InputError(f"grasp file {p} is {kind}; pass a GraspGroup array of shape (N, 17) saved with "
                         "numpy.save")
    try:
        arr = np.load(p, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - a truncated or object-dtype npy file
        text = " ".join(str(exc).split())
        if "pickled" in text:
            text = "it holds Python objects, not numbers"
        raise InputError(f"grasp file {p} is not a readable numeric .npy array ({text})") from None
    if arr.dtype.names is not None or arr.dtype.kind not in "biuf":
        raise InputError(f"grasp file {p} holds {arr.dtype} values; pass a real-valued GraspGroup array of shape "
                         "(N, 17)")
    if arr.ndim != 2 or arr.shape[1] != 17:
        raise InputError(f"grasp file {p} has shape {arr.shape}; pass a GraspGroup array of shape (N, 17)")
    if not np.isfinite(arr).all():
        raise InputError(f"grasp file {p} holds non-finite values (nan or inf); pass finite grasps")
    return GraspSet.from_graspgroup_array(arr, source=str(p)).check(str(p), max_width=max_width)
