"""Helpers of the experiment tests: a primitive library with seen / similar / novel objects and a tiny
experiment file (tiny scenes, tiny label grid, a tiny network, a few steps, one test view)."""

from __future__ import annotations

from pathlib import Path


def make_split_library(root: Path) -> Path:
    """Boxes and cylinders as exact primitives: three seen, one similar, one novel; returns `root`."""
    import trimesh

    from simgrasp.assets.library import write_manifest
    from simgrasp.assets.objects import write_object

    root = Path(root)
    recs = []
    for k, (ext, split) in enumerate(
        [((0.05, 0.04, 0.03), "seen"), ((0.06, 0.03, 0.03), "seen"), ((0.08, 0.035, 0.03), "similar")]
    ):
        recs.append(
            write_object(
                root,
                f"box_{k}",
                "box",
                split,
                {"extents": list(ext)},
                k,
                trimesh.creation.box(ext),
                400.0,
                0.6,
                primitive={"type": "box", "size": [e / 2 for e in ext]},
            )
        )
    for k, (r, h, split) in enumerate([(0.02, 0.05, "seen"), (0.025, 0.04, "novel")]):
        m = trimesh.creation.cylinder(radius=r, height=h, sections=32)
        recs.append(
            write_object(
                root,
                f"cyl_{k}",
                "cylinder",
                split,
                {"radius": r, "height": h},
                k,
                m,
                500.0,
                0.6,
                primitive={"type": "cylinder", "size": [r, h / 2]},
            )
        )
    write_manifest(root, recs, name="experiment-test")
    return root


TINY_NET = """
[train.net]
base = "cpu"
num_points = 512
sa_npoints = [128, 64, 32, 16]
sa_nsamples = [8, 8, 8, 8]
sa_mlps = [[16, 16, 32], [32, 32, 32], [32, 32, 32], [32, 32, 32]]
fp_mlps = [[32, 32], [32, 32]]
num_view = 12
crop_nsample = 8
crop_mlp = [16, 32]
approach_hidden = 32
op_hidden = 16
"""


GENERATE = """[dataset]
scenes = "pile"
seed = 3
train_scenes = 2
test_scenes = 1
splits = ["seen", "novel"]
views = 2
library = "{library}"

[dataset.scene]
n_objects = [1, 2]

[dataset.camera]
width = 160
height = 120
fx = 154.0
fy = 154.0
cx = 79.5
cy = 59.5

[dataset.labels]
physics_budget = 4

[dataset.candidates]
n_points = 12
n_views = 16
n_angles = 4
cache_dir = "{cache}"

"""


def tiny_experiment_toml(
    library: Path,
    cache: Path,
    *,
    kappa=(0.5,),
    seeds=(0, 1),
    methods=("baseline", "robust"),
    table: str = "missing",
    dataset: str | None = None,
) -> str:
    """A 2 x 2 x 2 grid (clean + kappa, two methods, two seeds) of tiny scenes and a tiny network.

    `dataset`: the [dataset] section (default: generate 2 training scenes and 1 test scene per split)."""
    factor = "factor = [0.5]\n" if table == "noisy" else ""
    if dataset is None:
        dataset = GENERATE.format(library=library, cache=cache)
    # An untrained net is never 95 % sure: the default gamma would leave L_u off in a 2-step run.
    robust = "[methods.robust]\ngamma = 0.2\n" if "robust" in methods else ""
    return f"""
name = "tiny"
table = "{table}"

[grid]
kappa = {list(kappa)}
{factor}seeds = {list(seeds)}
methods = {list(methods)!r}
baseline = "{methods[0]}"

{robust}
{dataset}[train]
epochs = 1
batch_size = 2
score = "analytic"
bn_recalibrate_samples = 2
{TINY_NET}
[evaluate]
views = [0]

[evaluate.planner]
min_grasps = 30

[evaluate.physics]
top_k = 2
physics_ap = false
"""
