"""Fixtures shared by the export and view tests: a tiny, really generated, labelled dataset.

`gn_dataset` (session scope): the scenes stage (2 settled piles of 3-4 distinct seen objects of the small
test library, 3 rendered views of 160x120) then the labels stage on a small grid (24 points x 32 views x
6 angles x 4 depths) with a physics budget of 4 trials per scene, then a `missing` overlay (kappa 0.5).
About 15 s (with the small library).
"""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def gn_dataset(small_library_dir, tmp_path_factory) -> Path:
    from dataset_helpers import corrupt, generate_tiny_dataset, tiny_scene_toml

    root = generate_tiny_dataset(tmp_path_factory.mktemp("gn_ds"), small_library_dir,
                                 tiny_scene_toml(split="seen", unique_objects=True), count=2, seed=5, n_points=24,
                                 n_views=32, physics_budget=4)
    corrupt(root, "missing-0.5", "missing", {"kappa": 0.5}, seed=0, score="analytic")
    return root
