"""Process-wide machinery that knows nothing about grasps: the environment defaults every simgrasp process
needs (`process`), the bounds of every numeric setting (`ranges`) and the process / Ray pool of the batch
stages (`parallel`).

The layer above `simgrasp.core`; entry points (the package root, the CLI, worker initialisers) call
`process`, so that no other module sets an environment variable.
"""
