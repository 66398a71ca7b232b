"""The flags every batch command shares to choose where its items run: `--workers`, `--backend`,
`--address` (mapped onto `simgrasp.core.parallel.parallel_map`)."""

from __future__ import annotations

import argparse


def add_parallel_options(p: argparse.ArgumentParser, what: str = "items") -> None:
    """Add `--workers`, `--backend` and `--address` to a command's parser."""
    p.add_argument("--workers", type=int, default=None,
                   help=f"processes (process backend, default 1) or concurrent Ray tasks (default: every CPU of "
                   f"the Ray instance); the {what} written do not depend on it")
    p.add_argument("--backend", choices=("process", "ray"), default="process",
                   help="process: a local process pool (default); ray: one Ray task per item, on a local Ray "
                   "instance or the cluster at --address (pip install 'simgrasp[ray]'; docs/scale-out.md)")
    p.add_argument("--address", default=None,
                   help="Ray cluster to use with --backend ray ('auto', HOST:6379 or ray://HOST:10001); "
                   "default: start a local instance (loopback only)")


def workers_of(args: argparse.Namespace) -> int | None:
    """The worker count the stage functions take: 1 for a local pool when not given, None (all) for Ray."""
    if args.workers is None and args.backend == "process":
        return 1
    return args.workers
