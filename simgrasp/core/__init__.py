"""The shared vocabulary (docs/design.md §2, row 0): value types, transforms, RNG helpers and typed errors
used by every stage."""

from simgrasp.core.errors import (
    ConfigError,
    DatasetError,
    InputError,
    MeshError,
    SimgraspError,
    SimulationError,
)
from simgrasp.core.grasp import GRASPGROUP_COLUMNS, GraspSet
from simgrasp.core.rng import derive_seeds, make_rng

__all__ = [
    "GRASPGROUP_COLUMNS",
    "ConfigError",
    "DatasetError",
    "GraspSet",
    "InputError",
    "MeshError",
    "SimgraspError",
    "SimulationError",
    "derive_seeds",
    "make_rng",
]
