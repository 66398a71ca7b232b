"""Fixtures shared by the export and view tests: a tiny, really generated, labelled dataset.

`gn_dataset` (session scope): the scenes stage (2 settled piles of 3-4 distinct seen objects of the small
test library, 3 rendered views of 160x120) then the labels stage on a small grid (24 points x 32 views x
6 angles x 4 depths) with a physics budget of 4 trials per scene, then a `missing` overlay (kappa 0.5).
About 15 s (with the small library).
"""

from __future__ import annotations

from pathlib import Path

import pytest

TINY = """
family = "pile"
split = "seen"
n_objects = [3, 4]
unique_objects = true
[views]
count = 3
[camera]
width = 160
height = 120
fx = 150.0
fy = 150.0
[output]
ply = false
"""


@pytest.fixture(scope="session")
def gn_dataset(small_library_dir, tmp_path_factory) -> Path:
    from simgrasp.candidates import CandidateConfig
    from simgrasp.corrupt import corrupt_dataset
    from simgrasp.labels.config import LabelConfig
    from simgrasp.labels.stage import run_labels
    from simgrasp.sensing.stage import load_stage_config, run_scenes

    d = tmp_path_factory.mktemp("gn_ds")
    toml = d / "tiny.toml"
    toml.write_text(TINY)
    root = d / "dataset"
    run_scenes(load_stage_config(toml, count=2, seed=5, library=str(small_library_dir)), root, workers=1,
               progress=False)
    cand = CandidateConfig(n_points=24, n_views=32, n_angles=6, cache_dir=str(d / "cand_cache"))
    meta = run_labels(root, LabelConfig(candidates=cand, physics_budget=4), workers=1, threads=1, progress=False)
    assert meta["status"] == "complete" and meta["scenes_labeled"] == 2
    corrupt_dataset(root, "missing-0.5", "missing", {"kappa": 0.5}, seed=0, score_source="analytic")
    return root
