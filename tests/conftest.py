"""Shared test fixtures.

`small_library`: a tiny object library written once per test session (boxes and cylinders as exact
primitives, a hexagonal prism as a convex mesh, an annulus as a non-convex CoACD object), so scene,
sensing and physics tests run without the built-in library. Use `make_small_library(root)` to write one
elsewhere (e.g. inside a subprocess test).

`labelled_dataset_master` (session scope): a tiny, really generated, labelled dataset on disk: the
scenes stage (2 settled piles of 3-4 objects from the small test library, 3 rendered views of 160x120)
then the labels stage (`simgrasp.stages.labels`) on a small grid (48 points x 48 views x 6 angles x 4
depths per object; about 1 000 and 2 000 valid label rows in the two scenes) with PHYSICS_BUDGET
MuJoCo-verified candidates per scene. About 15 s. `labelled_dataset`: a private copy per test (tests
write overlays into it). Corruption and target-invariant tests use them.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from dataset_helpers import generate_tiny_dataset, tiny_scene_toml


def make_small_library(root: Path) -> Path:
    """Write the small test library into `root` and return `root`."""
    import trimesh

    from simgrasp.assets.decompose import DecompositionConfig
    from simgrasp.assets.library import write_manifest
    from simgrasp.assets.objects import write_object

    root = Path(root)
    recs = []
    for k, (ext, split) in enumerate([((0.05, 0.04, 0.03), "seen"), ((0.07, 0.03, 0.025), "seen"),
                                      ((0.04, 0.04, 0.06), "novel")]):
        m = trimesh.creation.box(ext)
        recs.append(write_object(root, f"box_{k}", "box", split, {"extents": list(ext)}, k, m, 400.0, 0.6,
                                 primitive={"type": "box", "size": [e / 2 for e in ext]}))
    for k, (r, h) in enumerate([(0.02, 0.05), (0.03, 0.03)]):
        m = trimesh.creation.cylinder(radius=r, height=h, sections=48)
        recs.append(write_object(root, f"cyl_{k}", "cylinder", "seen", {"radius": r, "height": h}, k, m, 500.0,
                                 0.5, primitive={"type": "cylinder", "size": [r, h / 2]}))
    prism = trimesh.creation.cylinder(radius=0.025, height=0.04, sections=6)
    recs.append(write_object(root, "prism_0", "prism", "seen", {"sections": 6}, 0, prism, 600.0, 0.7))
    ring = trimesh.creation.annulus(r_min=0.018, r_max=0.032, height=0.03, sections=24)
    recs.append(write_object(root, "ring_0", "ring", "seen", {"r_min": 0.018}, 0, ring, 500.0, 0.5,
                             decomposition=DecompositionConfig(max_hulls=8, resolution=500, preprocess_resolution=30),
                             cache_dir=root / ".coacd-cache"))
    write_manifest(root, recs, name="test-small")
    return root


@pytest.fixture(scope="session")
def small_library_dir(tmp_path_factory) -> Path:
    return make_small_library(tmp_path_factory.mktemp("small_library"))


@pytest.fixture(scope="session")
def small_library(small_library_dir):
    from simgrasp.assets.library import Library

    return Library.load(small_library_dir)


@pytest.fixture(scope="session")
def synth_dataset(tmp_path_factory):
    """A small synthetic labeled dataset (real on-disk formats, boxes on a table) and two overlays of it."""
    from simgrasp.corrupt.dataset import corrupt_dataset
    from simgrasp.data.synthetic import write_synthetic_dataset

    root = write_synthetic_dataset(tmp_path_factory.mktemp("synth") / "ds", n_scenes=2, n_views=2, grasp_points=80)
    corrupt_dataset(root, "missing-0.5", "missing", {"kappa": 0.5}, seed=0)
    corrupt_dataset(root, "noisy-0.5", "noisy", {"kappa": 0.5}, seed=0)
    return root


PHYSICS_BUDGET = 24


@pytest.fixture(scope="session")
def labelled_dataset_master(small_library_dir, small_library, tmp_path_factory) -> Path:
    return generate_tiny_dataset(tmp_path_factory.mktemp("corrupt_ds"), small_library_dir, tiny_scene_toml(), count=2,
                                 seed=3, n_points=48, n_views=48, physics_budget=PHYSICS_BUDGET)


@pytest.fixture
def labelled_dataset(labelled_dataset_master, tmp_path) -> Path:
    """A private copy of the master dataset (tests write overlays into it)."""
    dst = tmp_path / "dataset"
    shutil.copytree(labelled_dataset_master, dst)
    return dst
