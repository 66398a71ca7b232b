"""Regenerate the golden label table tests/golden/labels_pile_seed0.json.

One tiny generated pile (the small test library of tests/conftest.py, scene seed 0, 3-4 objects, 3 views
of 160x120) labelled by the real stages (analytic labels on a 24 points x 32 views x 6 angles x 4 depths
grid, 16 MuJoCo-verified cells), summarised compactly: the label versions, the grid, the number of valid cells,
the count of cells per invalid flag, the count of verified grasps per outcome and per reason, and a few
exact label rows (the first valid cells and every verified one) rounded to 6 decimals.
tests/unit/labels/test_golden.py regenerates the summary and compares it with the committed file.

Rerun this script (and commit the file) when the label semantics change on purpose, i.e. with a bump of
`LABEL_SEMANTICS` or `LABELS_SCHEMA_VERSION` in simgrasp/io/labels.py:

    MUJOCO_GL=egl .venv/bin/python scripts/make_golden_labels.py [--out tests/golden/labels_pile_seed0.json]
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
GOLDEN = ROOT / "tests" / "golden" / "labels_pile_seed0.json"
SCENE_SEED, N_POINTS, N_VIEWS, BUDGET, N_VALID_ROWS = 0, 24, 32, 16, 6


def _r(x: Any) -> float | None:
    """6 decimals; None for NaN (JSON has no NaN)."""
    x = float(x)
    return None if np.isnan(x) else round(x, 6)


def golden_summary(library_dir: Path, work: Path) -> dict[str, Any]:
    """Generate and label the golden scene under `work` with the library at `library_dir`; its summary."""
    sys.path.insert(0, str(ROOT / "tests"))
    from dataset_helpers import generate_tiny_dataset, tiny_scene_toml

    from simgrasp.core.vocabulary import OUTCOMES, REASONS
    from simgrasp.io.labels import (
        FLAG_NAMES,
        LABEL_SEMANTICS,
        LABELS_SCHEMA_VERSION,
        load_scene_labels,
    )

    work.mkdir(parents=True, exist_ok=True)
    root = generate_tiny_dataset(work, library_dir, tiny_scene_toml(), count=1, seed=SCENE_SEED, n_points=N_POINTS,
                                 n_views=N_VIEWS, physics_budget=BUDGET)
    lab = load_scene_labels(root, 0)
    valid = lab.valid.reshape(-1)
    flags = lab.flags.reshape(-1)
    fc, width = lab.fc_score.reshape(-1), lab.width.reshape(-1)
    cells = np.flatnonzero(valid)[:N_VALID_ROWS]
    p, v, a, d = lab.cell_indices(cells)
    phys = [{"cell": int(c), "outcome": OUTCOMES[int(o)], "reason": REASONS[int(r)], "score": _r(s),
             "trials": int(t)}
            for c, o, r, s, t in zip(lab.phys_cell, lab.phys_outcome, lab.phys_reason, lab.phys_score,
                                     lab.phys_trials, strict=True)]
    return {
        "what": "labels of one generated pile; regenerate with scripts/make_golden_labels.py",
        "versions": {"labels_schema": LABELS_SCHEMA_VERSION, "label_semantics": dict(LABEL_SEMANTICS)},
        "scene": {"seed": SCENE_SEED, "objects": lab.n_objects, "points": len(lab.point_object_id)},
        "grid_shape": list(lab.grid_shape),
        "cells": lab.n_cells,
        "valid_cells": int(valid.sum()),
        "force_closure_cells": int(np.isfinite(fc[valid]).sum()),
        "flag_cells": {name: int(((flags & bit) != 0).sum()) for bit, name in sorted(FLAG_NAMES.items())},
        "verified": len(lab.phys_cell),
        "outcomes": {o: int((lab.phys_outcome == k).sum()) for k, o in enumerate(OUTCOMES)},
        "reasons": {r: int((lab.phys_reason == k).sum()) for k, r in enumerate(REASONS)
                    if (lab.phys_reason == k).any()},
        "valid_rows": [{"cell": int(c), "point": int(pi), "view": int(vi), "angle": int(ai), "depth": int(di),
                        "object": int(lab.point_object_id[pi]), "fc_score": _r(fc[c]), "width": _r(width[c])}
                       for c, pi, vi, ai, di in zip(cells, p, v, a, d, strict=True)],
        "physics_rows": phys,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=GOLDEN)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    from conftest import make_small_library

    from simgrasp.io.atomic import atomic_write_text

    with tempfile.TemporaryDirectory() as tmp:
        lib = make_small_library(Path(tmp) / "library")
        doc = golden_summary(lib, Path(tmp) / "work")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}: {doc['valid_cells']} valid cells, outcomes {doc['outcomes']}")


if __name__ == "__main__":
    main()
