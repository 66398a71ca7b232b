"""simgrasp: simulation-grounded parallel-jaw grasp data, robust learning and physics evaluation.

The package root carries the version and applies the process-wide defaults
(`simgrasp.runtime.process.apply_defaults`: headless MuJoCo, passive OpenMP waiting) before any other
simgrasp module can import MuJoCo or torch. Nothing heavy is imported here.
"""

from simgrasp.runtime.process import apply_defaults as _apply_defaults

__version__ = "0.2.0"

_apply_defaults()
