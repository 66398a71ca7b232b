"""Typed exceptions of simgrasp.

Every error message names the input at fault and says what to change; batch jobs catch
`SimgraspError` subclasses per item, record them, and go on. The command line prints any
`SimgraspError` as one line on stderr and exits non-zero (`simgrasp.cli.report_error`).
"""

from __future__ import annotations


class SimgraspError(Exception):
    """Base class of every error simgrasp raises on purpose."""


class InputError(SimgraspError, ValueError):
    """A user-supplied value or file is invalid (the message names it and the fix)."""


class ConfigError(InputError):
    """A configuration file or config field is invalid."""


class MeshError(InputError):
    """A mesh file cannot be read, repaired or used (empty, non-manifold, zero volume, ...)."""


class DestinationError(InputError):
    """An output location cannot be written (read-only, full, not a directory, ...)."""


class DatasetError(SimgraspError):
    """A dataset, overlay or checkpoint on disk is missing, incomplete or of another schema."""


class DamagedFileError(DatasetError):
    """A file on disk is truncated, unreadable or differs from the hash its manifest records."""


class OutputLockedError(SimgraspError):
    """Another live process holds the exclusive lock of an output folder (`simgrasp.io.lock`)."""


class OutputLockLostError(OutputLockedError):
    """A worker of a distributed run found that the run holding its output's lock is gone (its driver
    died): it stops before writing anything more."""


class SimulationError(SimgraspError):
    """A MuJoCo model failed to compile or a simulation became numerically unstable."""
