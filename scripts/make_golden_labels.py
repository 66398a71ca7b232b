"""Regenerate the golden label tables in tests/golden.

Two tables, both written by the real stages:

- `analytic_pile_builtin.json`: the analytic labels (24 points x 32 views x 6 angles x 4 depths per object)
  of one settled pile of built-in objects whose scene files are committed in `tests/golden/pile_builtin/`
  (the scenes stage's output: settled poses, MJCF, views). No simulator runs to compute it, so it is the
  same on every machine; tests/unit/labels/test_golden.py recomputes it in the default suite.
- `labels_pile_seed0.json`: one tiny generated pile of the small test library (tests/conftest.py), settled
  by MuJoCo and labelled analytically and with 16 MuJoCo trials (slow test: another machine's
  floating-point bits can settle it into other poses).

Each summarises the label versions, the grid, valid cells, cells per invalid flag, a few exact label rows
(6 decimals) and, for the physics table, verified grasps per outcome and reason. Rerun this script (and
commit its files) when the label semantics change on purpose, i.e. with a bump of `LABEL_SEMANTICS` or
`LABELS_SCHEMA_VERSION` in simgrasp/io/labels.py:

    MUJOCO_GL=egl .venv/bin/python scripts/make_golden_labels.py [--out tests/golden]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN_DIR = ROOT / "tests" / "golden"
GOLDEN = GOLDEN_DIR / "labels_pile_seed0.json"
GOLDEN_SCENE = GOLDEN_DIR / "pile_builtin"  # a scenes dataset (no labels): settled poses, MJCF, views
GOLDEN_ANALYTIC = GOLDEN_DIR / "analytic_pile_builtin.json"
SCENE_SEED, N_POINTS, N_VIEWS, BUDGET, N_VALID_ROWS = 0, 24, 32, 16, 6


def _r(x: Any) -> float | None:
    """6 decimals; None for NaN (JSON has no NaN)."""
    x = float(x)
    return None if np.isnan(x) else round(x, 6)


def _analytic_part(lab: Any) -> dict[str, Any]:
    """The analytic figures of one scene's labels (no physics)."""
    from simgrasp.io.labels import FLAG_NAMES, LABEL_SEMANTICS, LABELS_SCHEMA_VERSION

    valid = lab.valid.reshape(-1)
    flags = lab.flags.reshape(-1)
    fc, width = lab.fc_score.reshape(-1), lab.width.reshape(-1)
    cells = np.flatnonzero(valid)[:N_VALID_ROWS]
    p, v, a, d = lab.cell_indices(cells)
    return {
        "versions": {"labels_schema": LABELS_SCHEMA_VERSION, "label_semantics": dict(LABEL_SEMANTICS)},
        "grid_shape": list(lab.grid_shape),
        "cells": lab.n_cells,
        "valid_cells": int(valid.sum()),
        "force_closure_cells": int(np.isfinite(fc[valid]).sum()),
        "flag_cells": {name: int(((flags & bit) != 0).sum()) for bit, name in sorted(FLAG_NAMES.items())},
        "valid_rows": [{"cell": int(c), "point": int(pi), "view": int(vi), "angle": int(ai), "depth": int(di),
                        "object": int(lab.point_object_id[pi]), "fc_score": _r(fc[c]), "width": _r(width[c])}
                       for c, pi, vi, ai, di in zip(cells, p, v, a, d, strict=True)],
    }


def analytic_summary(scene_dataset: Path, work: Path) -> dict[str, Any]:
    """Copy the scenes dataset `scene_dataset` into `work`, label it analytically (no MuJoCo trial) with the
    built-in library on the golden grid, and return the analytic summary of its scene 0."""
    import shutil

    from simgrasp.candidates import CandidateConfig
    from simgrasp.io.labels import load_scene_labels
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels

    root = Path(work) / "dataset"
    shutil.copytree(scene_dataset, root)
    cand = CandidateConfig(n_points=N_POINTS, n_views=N_VIEWS, n_angles=6, cache_dir=str(Path(work) / "cache"))
    rep = run_labels(LabelsConfig(LabelConfig(candidates=cand, physics_budget=0), threads=1, no_progress=True),
                     LabelsInputs(), root)
    assert rep.status == "complete", rep
    lab = load_scene_labels(root, 0)
    return {"what": "analytic labels of tests/golden/pile_builtin; regenerate with scripts/make_golden_labels.py",
            "objects": lab.n_objects, "points": len(lab.point_object_id), **_analytic_part(lab)}


def make_golden_scene(out: Path, work: Path) -> None:
    """The scenes stage (built-in library, one pile of 3-4 objects, one 160x120 view) into `out`."""
    import shutil

    sys.path.insert(0, str(ROOT / "tests"))
    from dataset_helpers import tiny_scene_toml

    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    Path(work).mkdir(parents=True, exist_ok=True)
    toml = Path(work) / "golden.toml"
    toml.write_text(tiny_scene_toml(views=1))
    tmp = Path(work) / "scenes"
    run_scenes(ScenesConfig(count=1, seed=SCENE_SEED, no_progress=True), ScenesInputs(toml), tmp)
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(tmp, out, ignore=shutil.ignore_patterns(".simgrasp.lock", ".tmp-*"))


def golden_summary(library_dir: Path, work: Path) -> dict[str, Any]:
    """Generate and label the golden scene under `work` with the library at `library_dir`; its summary."""
    sys.path.insert(0, str(ROOT / "tests"))
    from dataset_helpers import generate_tiny_dataset, tiny_scene_toml

    from simgrasp.core.vocabulary import OUTCOMES, REASONS
    from simgrasp.io.labels import load_scene_labels

    work.mkdir(parents=True, exist_ok=True)
    root = generate_tiny_dataset(work, library_dir, tiny_scene_toml(), count=1, seed=SCENE_SEED, n_points=N_POINTS,
                                 n_views=N_VIEWS, physics_budget=BUDGET)
    lab = load_scene_labels(root, 0)
    phys = [{"cell": int(c), "outcome": OUTCOMES[int(o)], "reason": REASONS[int(r)], "score": _r(s),
             "trials": int(t)}
            for c, o, r, s, t in zip(lab.phys_cell, lab.phys_outcome, lab.phys_reason, lab.phys_score,
                                     lab.phys_trials, strict=True)]
    analytic = _analytic_part(lab)
    return {
        "what": "labels of one generated pile; regenerate with scripts/make_golden_labels.py",
        "versions": analytic.pop("versions"),
        "scene": {"seed": SCENE_SEED, "objects": lab.n_objects, "points": len(lab.point_object_id)},
        **analytic,
        "verified": len(lab.phys_cell),
        "outcomes": {o: int((lab.phys_outcome == k).sum()) for k, o in enumerate(OUTCOMES)},
        "reasons": {r: int((lab.phys_reason == k).sum()) for k, r in enumerate(REASONS)
                    if (lab.phys_reason == k).any()},
        "physics_rows": phys,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=GOLDEN_DIR, help="folder of the golden files")
    ap.add_argument("--keep-scene", action="store_true",
                    help="relabel the committed golden scene instead of settling a new one")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    from conftest import make_small_library

    from simgrasp.io.atomic import atomic_write_text

    with tempfile.TemporaryDirectory() as tmp:
        scene = args.out / GOLDEN_SCENE.name
        if not args.keep_scene:
            make_golden_scene(scene, Path(tmp) / "scene")
        analytic = analytic_summary(scene, Path(tmp) / "analytic")
        lib = make_small_library(Path(tmp) / "library")
        doc = golden_summary(lib, Path(tmp) / "work")
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / GOLDEN_ANALYTIC.name, json.dumps(analytic, indent=1, sort_keys=True) + "\n")
    atomic_write_text(args.out / GOLDEN.name, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}: analytic {analytic['valid_cells']} valid cells; physics pile "
          f"{doc['valid_cells']} valid cells, outcomes {doc['outcomes']}")


if __name__ == "__main__":
    main()
