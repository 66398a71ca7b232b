"""`simgrasp assets build|import|list`: the object library commands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from simgrasp.cli.parallel_opts import add_parallel_options, workers_of


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("assets", help="build, import and list object libraries")
    asub = p.add_subparsers(dest="assets_command", metavar="ACTION")
    asub.required = True

    b = asub.add_parser("build", help="rebuild the built-in procedural library deterministically")
    b.add_argument("--out", type=Path, default=None, help="library directory (default: the built-in assets/library)")
    b.add_argument("--workers", type=int, default=1, help="processes for mesh generation and CoACD")
    b.set_defaults(func=_build)

    i = asub.add_parser("import", help="import users' meshes (OBJ, STL, PLY, GLB/GLTF, OFF, URDF) into a library")
    i.add_argument("paths", nargs="+", type=Path, help="files or folders (searched recursively)")
    i.add_argument("--out", type=Path, required=True, help="library directory to write (created or extended)")
    i.add_argument("--split", default="imported", help="split name given to the imported objects")
    i.add_argument("--scale", default="auto", help="'auto' (detect mm/cm/m) or a factor to metres, e.g. 0.001")
    i.add_argument("--density", type=float, default=500.0, help="kg/m^3 used for mass")
    i.add_argument("--max-hulls", type=int, default=16, help="CoACD hull budget per object")
    i.add_argument("--coacd-threshold", type=float, default=None,
                   help="CoACD concavity tolerance (default 0.08; higher: coarser, faster)")
    i.add_argument("--time-limit", type=float, default=30.0,
                   help="CPU seconds per CoACD attempt; past it coarser settings, then the single convex hull, said "
                   "in the manifest (0: no limit, results then independent of the machine's speed; default 30)")
    i.add_argument("--repair", choices=("auto", "strict"), default="auto",
                   help="auto: open / non-manifold surfaces are closed by MeshFix or a watertight voxel remesh "
                   "(default); strict: such surfaces are rejected")
    i.add_argument("--convex-hull-fallback", action="store_true",
                   help="a surface no repair can close becomes its convex hull instead of being rejected")
    i.add_argument("--no-reuse-pieces", action="store_true",
                   help="decompose with CoACD even when the file's collision parts are already convex pieces")
    i.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_parallel_options(i, "objects")
    i.set_defaults(func=_import)

    ls = asub.add_parser("list", help="print the objects of a library")
    ls.add_argument("--library", type=Path, default=None, help="library directory (default: built-in)")
    ls.add_argument("--split", default=None, help="only this split (seen, similar, novel, ...)")
    ls.add_argument("--json", action="store_true", help="one JSON array of objects")
    ls.set_defaults(func=_list)


def _build(args: argparse.Namespace) -> int:
    from simgrasp.assets.build import BuildConfig, build_library

    summary = build_library(BuildConfig(), out=args.out, workers=args.workers)
    print(json.dumps(summary, indent=2))
    return 0


def _import(args: argparse.Namespace) -> int:
    from simgrasp.assets.importer import ImportConfig, import_meshes
    from simgrasp.core.errors import InputError

    if args.scale == "auto":
        scale = None
    else:
        try:
            scale = float(args.scale)
        except ValueError:
            raise InputError(f"--scale {args.scale!r}: use 'auto' or a positive number (metres per file unit)")
    extra = {} if args.coacd_threshold is None else {"coacd_threshold": args.coacd_threshold}
    cfg = ImportConfig(split=args.split, scale=scale, density_kg_m3=args.density, max_hulls=args.max_hulls,
                       time_limit_s=args.time_limit if args.time_limit > 0 else None, repair=args.repair,
                       convex_hull_fallback=args.convex_hull_fallback, reuse_convex_pieces=not args.no_reuse_pieces,
                       progress=not args.no_progress, **extra)
    report = import_meshes(args.paths, args.out, cfg, workers=workers_of(args), backend=args.backend,
                           address=args.address)
    for item in report.items:
        status = "unchanged" if item.unchanged else ("imported" if item.ok else "rejected")
        print(f"{status:9s} {item.path}  {item.message}")
    print(f"{report.n_imported} imported, {report.n_rejected} rejected -> {args.out}")
    return 0 if report.n_rejected == 0 else 1


def _list(args: argparse.Namespace) -> int:
    from simgrasp.assets.library import Library

    lib = Library.load(args.library)
    objs = lib.by_split(args.split)
    if args.json:
        rows = []
        for o in objs:
            rows.append(
                {
                    "name": o.name,
                    "family": o.family,
                    "split": o.split,
                    "extents_m": [float(x) for x in o.extents_m],
                    "mass_kg": o.mass_kg,
                    "n_hulls": o.n_hulls,
                    "primitive": o.primitive["type"] if o.primitive else None,
                    "friction": o.friction,
                }
            )
        json.dump(rows, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"{'name':28s} {'family':14s} {'split':8s} {'extents (cm)':20s} {'mass (g)':>9s} {'hulls':>5s}")
    for o in objs:
        ext = " x ".join(f"{100 * x:.1f}" for x in o.extents_m)
        print(f"{o.name:28s} {o.family:14s} {o.split:8s} {ext:20s} {1000 * o.mass_kg:9.1f} {o.n_hulls:5d}")
    print(f"{len(objs)} objects ({', '.join(f'{s}: {len(lib.by_split(s))}' for s in lib.splits)}) in {lib.root}")
    return 0
