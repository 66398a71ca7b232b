"""`simgrasp corrupt`: write a corruption overlay (missing / noisy ground truth) of a labelled dataset.

    simgrasp corrupt DATASET --name NAME (--missing K1 | --noisy K2 --factor EPS | --model MODEL --param k=v ...)
                     [--seed S] [--score hybrid|physical|analytic] [--force]
    simgrasp corrupt --list-models

`--missing` and `--noisy` are the paper's protocols over (point, view) ground-truth units (DESIGN
section 7); the old row protocols are `--model missing-valid` (MNAR) and `--model noisy-cells`.

Parses arguments into `simgrasp.corrupt.corrupt_dataset`; nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "corrupt", help="write a corruption overlay (missing / noisy labels) of a labelled dataset",
        description="Write DATASET/corruptions/NAME: observed labels under a corruption model (the paper's "
        "missing (kappa1) and noisy (kappa2, epsilon) protocols, and more: see --list-models). The clean "
        "labels are never modified.")
    p.add_argument("dataset", type=Path, nargs="?", help="labelled dataset directory")
    p.add_argument("--name", help="overlay name, e.g. missing-0.5 (a directory under DATASET/corruptions)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--missing", type=str, metavar="K1",
                   help="paper 5.1: fraction of (point, view) ground-truth units made missing, MCAR over every grasp")
    g.add_argument("--noisy", type=str, metavar="K2",
                   help="paper 5.2: fraction of units whose rotation and width targets are scaled (needs --factor)")
    g.add_argument("--model", help="any registered model (see --list-models), parameters with --param")
    p.add_argument("--factor", type=str, metavar="EPS", help="with --noisy: factor on rotation and width (epsilon)")
    p.add_argument("--param", action="append", default=[], metavar="K=V", help="with --model: a model parameter")
    p.add_argument("--seed", type=int, default=0, help="base seed (scene i uses derive_seed(seed, i)); default 0")
    p.add_argument("--score", choices=("hybrid", "physical", "analytic"), default=None,
                   help="row models: the clean score corrupted (default hybrid); unit models apply to every "
                   "score source and this only picks the headline statistics")
    p.add_argument("--force", action="store_true", help="replace an existing overlay of the same name")
    p.add_argument("--list-models", action="store_true", help="list the models and their parameters, then exit")
    p.set_defaults(func=_run)


def _params(items: list[str]) -> dict[str, str]:
    from simgrasp.core.errors import InputError

    out = {}
    for it in items:
        k, sep, v = it.partition("=")
        if not sep or not k.strip():
            raise InputError(f"--param {it!r}: write it as name=value, e.g. --param kappa=0.5")
        out[k.strip()] = v.strip()
    return out


def _run(args: argparse.Namespace) -> int:
    from simgrasp.core.errors import InputError

    if args.list_models:
        from simgrasp.corrupt.models import MODELS

        print("\n".join(m.usage() for m in MODELS.values()))
        return 0
    if args.dataset is None or args.name is None:
        raise InputError("corrupt: give DATASET and --name NAME (or --list-models)")
    if args.factor is not None and args.noisy is None:
        raise InputError("--factor goes with --noisy K2 (for other models use --model MODEL --param factor=...)")
    if args.param and args.model is None:
        raise InputError("--param goes with --model MODEL")
    if args.missing is not None:
        model, params = "missing", {"kappa": args.missing}
    elif args.noisy is not None:
        if args.factor is None:
            raise InputError("--noisy K2 needs --factor EPS (the paper's epsilon in [0, 1])")
        model, params = "noisy", {"kappa": args.noisy, "factor": args.factor}
    elif args.model is not None:
        model, params = args.model, _params(args.param)
    else:
        raise InputError("corrupt: choose a corruption: --missing K1, --noisy K2 --factor EPS or --model MODEL")

    from simgrasp.corrupt.dataset import corrupt_dataset
    from simgrasp.corrupt.models import get_model
    from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE

    spec = get_model(model)
    score = args.score or spec.score_source or DEFAULT_SCORE_SOURCE
    meta = corrupt_dataset(args.dataset, args.name, model, params, seed=args.seed, score_source=score,
                           overwrite=args.force)
    r = meta["ratios"]
    doc = {"overlay": str(Path(args.dataset) / "corruptions" / args.name), "model": model,
           "params": meta["config"]["params"], "unit": meta["unit"], "seed": args.seed, "scenes": len(meta["scenes"])}
    if meta["unit"] == "point-view":
        doc.update(units=r["units"], cells=r["cells"], hidden=r["hidden"], scaled=r["scaled"])
    else:
        doc.update(score_source=score, rows=r["rows"], missing=r["missing"], changed=r["changed"],
                   selected=r.get("selected"))
    doc["time_s"] = round(meta["timing_s"], 3)
    print(json.dumps(doc, indent=2))
    return 0
