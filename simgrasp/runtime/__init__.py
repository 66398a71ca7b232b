"""Process-wide state: the environment defaults every simgrasp process needs (`simgrasp.runtime.process`).

The layer above `simgrasp.core`: nothing here knows about grasps; entry points (the package root, the CLI,
worker initialisers) call it so that no other module sets an environment variable.
"""
