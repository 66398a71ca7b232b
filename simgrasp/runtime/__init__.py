"""Process-wide machinery that knows nothing about grasps: the environment defaults every simgrasp process
needs (`process`), the bounds of every numeric setting (`ranges`), the process / Ray pool of the batch
stages (`parallel`) and the lazy attributes of the packages that import torch (`lazy`).

The layer above `simgrasp.core`; entry points (the package root, the CLI, worker initialisers) call
`process`, so that no other module sets an environment variable.
"""
