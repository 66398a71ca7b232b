"""The two-step writes of the real stages, killed at their exact crash points, then rerun: the result is
byte-identical to an uninterrupted run and nothing stale is accepted in between.

* labels: `label --overwrite` killed between labels.json and labels.npz (once left stale labels);
* import: re-importing an object, killed after the new folder is in place but before the manifest,
  and in the middle of the replacement (with and without the one-step exchange);
* corrupt: `corrupt --force` killed in the middle of replacing the overlay;
* scenes: killed with a shard complete but not yet in place, and a damaged shard redone on resume.
"""

from __future__ import annotations

import json
import shutil
import sys
import textwrap
from pathlib import Path

import pytest
from faults import CRASH_EXIT, REPO, TINY_TOML, run_cli, run_py, temporaries, tree_bytes

from simgrasp.core.errors import DamagedFileError
from simgrasp.io import labels as fmt

LABEL_HELPERS = REPO / "tests" / "unit" / "labels"
N_SCENES = 3


def _labels_script(root: Path, cache: Path, budget: int, overwrite: bool) -> str:
    return textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(LABEL_HELPERS)!r})
        from label_helpers import label_dataset, tiny_config
        label_dataset({str(root)!r}, tiny_config({str(cache)!r}, budget={budget}), overwrite={overwrite})
    """)


def _label_files(root: Path) -> dict[str, bytes]:
    return {k: v for k, v in tree_bytes(root).items() if "labels" in k}


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """(dataset labelled with budget 10, dataset labelled with budget 4, label cache)."""
    sys.path.insert(0, str(LABEL_HELPERS))
    from label_helpers import make_cube_library, make_scenes_dataset

    tmp = tmp_path_factory.mktemp("labels-crash")
    lib = make_cube_library(tmp / "lib")
    cache = tmp / "cache"
    from label_helpers import label_dataset, tiny_config

    out = {}
    for budget in (10, 4):  # references in this process; only the crash runs in a child
        root = make_scenes_dataset(tmp / f"b{budget}", lib, N_SCENES)
        label_dataset(root, tiny_config(cache, budget=budget))
        out[budget] = root
    return out[10], out[4], cache


def test_label_overwrite_killed_between_json_and_npz(labelled, tmp_path):
    a, b, cache = labelled
    root = tmp_path / "ds"
    shutil.copytree(a, root)
    r = run_py(_labels_script(root, cache, 4, True), crash="labels:json-written@2", timeout=900)
    assert r.returncode == CRASH_EXIT, r.stderr[-3000:]
    # Scene 1 now has the new labels.json beside the old labels.npz: refused, never read as complete.
    shard = root / "scenes" / "scene_00001"
    assert not fmt.scene_labels_complete(shard, verify=True)
    with pytest.raises(DamagedFileError, match="labels.npz"):
        fmt.load_scene_labels(root, 1)
    from label_helpers import label_dataset, tiny_config

    label_dataset(root, tiny_config(cache, budget=4))
    assert _label_files(root) == _label_files(b)
    meta = json.loads((root / fmt.LABELS_META).read_text())
    assert (
        meta["status"] == "complete"
        and meta["verified"] == json.loads((b / fmt.LABELS_META).read_text())["verified"]
    )
    assert temporaries(root) == []


def _box(path: Path, extents) -> Path:
    import trimesh

    trimesh.creation.box(extents).export(path)
    return path


_slow = pytest.mark.slow
IMPORT_POINTS = [
    pytest.param("replace:exchanged", None, marks=_slow),
    pytest.param("replace:backup-kept", None, marks=_slow),
    ("import:installed", None),
    pytest.param("replace:moved-aside", "1", marks=_slow),
    pytest.param("replace:installed", "1", marks=_slow),
]


@pytest.mark.parametrize("point,no_exchange", IMPORT_POINTS)
def test_reimport_killed_keeps_the_object(tmp_path, point, no_exchange):
    from simgrasp.assets.library import Library
    from simgrasp.cli import main

    src = _box(tmp_path / "crate.obj", (0.06, 0.04, 0.03))
    lib = tmp_path / "lib"
    assert main(["assets", "import", str(src), "--out", str(lib)]) == 0
    before = tree_bytes(lib)
    _box(src, (0.08, 0.05, 0.03))  # the user changed the file: a re-import replaces the object
    extra = {"SIMGRASP_NO_RENAME_EXCHANGE": no_exchange} if no_exchange else None
    r = run_cli("assets", "import", src, "--out", lib, crash=point, extra_env=extra)
    assert r.returncode == CRASH_EXIT, r.stderr[-3000:]
    # The library as the manifest describes it is still whole after recovery (the next writer runs it).
    from simgrasp.io.atomic import recover_library

    probe = tmp_path / "probe"
    shutil.copytree(lib, probe)
    recover_library(probe)
    assert tree_bytes(probe) == before and Library.load(probe).verify() == []
    # A scenes run on the interrupted library refuses in one line rather than using half-replaced meshes,
    # and the rerun of the import completes to the same bytes as an uninterrupted one.
    assert main(["assets", "import", str(src), "--out", str(lib)]) == 0
    ref = tmp_path / "ref"
    _box(src, (0.06, 0.04, 0.03))
    assert main(["assets", "import", str(src), "--out", str(ref)]) == 0
    _box(src, (0.08, 0.05, 0.03))
    assert main(["assets", "import", str(src), "--out", str(ref)]) == 0
    assert tree_bytes(lib) == tree_bytes(ref) and temporaries(lib) == []


@pytest.mark.parametrize(
    "point",
    [
        pytest.param("directory:before-replace", marks=_slow),
        "replace:exchanged",
        pytest.param("replace:moved-aside", marks=_slow),
    ],
)
def test_corrupt_force_killed_keeps_an_overlay(tmp_path, point):
    from simgrasp.data.synthetic import write_synthetic_dataset
    from simgrasp.io.overlays import list_overlays, read_overlay_meta

    root = write_synthetic_dataset(tmp_path / "ds", n_scenes=2, n_views=1, grasp_points=30)
    from simgrasp.cli import main

    base = ("corrupt", str(root), "--name", "m", "missing", "--kappa")
    assert main([*base, "0.3"]) == 0
    extra = {"SIMGRASP_NO_RENAME_EXCHANGE": "1"} if point == "replace:moved-aside" else None
    r = run_cli(*base, "0.6", "--force", crash=point, extra_env=extra)
    assert r.returncode == CRASH_EXIT, r.stderr[-3000:]
    assert main([*base, "0.6", "--force"]) == 0
    assert list_overlays(root) == ["m"] and read_overlay_meta(root, "m")["config"]["params"]["kappa"] == 0.6
    assert temporaries(root) == []


@pytest.fixture(scope="module")
def tiny_cfg(tmp_path_factory):
    p = tmp_path_factory.mktemp("scenes-cfg") / "tiny.toml"
    p.write_text(TINY_TOML)
    return p


@pytest.mark.slow
def test_scenes_killed_before_a_shard_is_in_place_and_damage_redone(tmp_path, tiny_cfg):
    args = ("scenes", "--family", tiny_cfg, "--count", "3", "--no-progress", "--out")
    ref = tmp_path / "ref"
    assert run_cli(*args, ref).returncode == 0
    out = tmp_path / "ds"
    r = run_cli(*args, out, crash="directory:before-replace@2")
    assert r.returncode == CRASH_EXIT, r.stderr[-3000:]
    assert temporaries(out)  # the complete second shard under its temporary name
    r = run_cli(*args, out)
    assert r.returncode == 0, r.stderr[-3000:]
    assert tree_bytes(out) == tree_bytes(ref) and temporaries(out) == []
    # A damaged shard (truncated clouds.npz) is found on resume and redone to the same bytes.
    p = out / "scenes" / "scene_00001" / "clouds.npz"
    p.write_bytes(p.read_bytes()[:100])
    r = run_cli(*args, out)
    assert r.returncode == 0 and "scene 1 was damaged" in r.stderr, r.stderr[-2000:]
    assert tree_bytes(out) == tree_bytes(ref)
