"""Every `simgrasp ...` command line of README.md and docs/*.md is run, through the installed CLI, in a
scratch folder per document, in document order (slow: about 20 minutes on 2 cores).

A documented command is run as written except for its sizes, which shrink to seconds (scene families of 3
objects, `--count 1`,
`--epochs 2`, one view, a few physics trials, the `cpu-small` network, the default candidate grid instead
of GraspNet's full one), absolute paths, which move into the scratch folder, and placeholders
(`DATASET`, `$S`), which get a value. What a command reads and the document did not make first (a
dataset, an overlay, a trained run, a grasp file) is made by the CLI before it runs. The few lines that
cannot run here are listed in SKIP with the reason. A command that exits non-zero fails the test, with
the document and line.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import tomli_w
import tomllib
from doc_commands import ROOT, documented

SIMGRASP = [sys.executable, "-m", "simgrasp"]
READS_DATASET = {"label", "stats", "export", "view", "render", "trial", "corrupt", "train", "evaluate"}
BUILTIN_PLANNERS = {"analytic", "random", "oracle"}
# Lines that cannot run on this machine, by what they need.
SKIP = {
    "graspnet1b-dump": "needs graspnet-baseline's test.py output (docs/interop.md runs it in scripts/)",
    "--address": "needs a running Ray cluster",
    "assets build": "rebuilds the whole built-in library (about an hour of CoACD)",
    "--size graspnet": "needs GraspNet-size scenes (256 views of 1280 x 720), which no shrunk run has",
}
SIZES = {"--count": "1", "--epochs": "2", "--train-epochs": "2", "--dense-crop-epochs": "1",
         "--physics-budget": "4", "--workers": "1", "--top-k": "2", "--rounds": "1", "--scenes": "1",
         "--max-scenes": "1", "--train-scenes": "2", "--test-scenes": "1", "--clutter-rounds": "1",
         "--clutter-seeds": "0", "--max-grasps": "20", "--passes": "1"}
PER_COMMAND = {("scenes", "--views"): "1", ("generate", "--views"): "1", ("demo", "--views"): "1",
               ("evaluate", "--views"): "0", ("stats", "--views"): "0"}
LISTS = ("--views", "--clutter-seeds")  # flags that take several values: shrunk to the one above


def _env(cache: Path) -> dict[str, str]:
    return {**os.environ, "SIMGRASP_THREADS": "1", "OMP_NUM_THREADS": "1", "SIMGRASP_CACHE": str(cache)}


def _sim(argv: list[str], cwd: Path, cache: Path, where: str) -> None:
    res = subprocess.run([*SIMGRASP, *argv], cwd=cwd, env=_env(cache), capture_output=True, text=True,
                         check=False, timeout=900)
    assert res.returncode == 0, f"{where}: `simgrasp {' '.join(argv)}` exited {res.returncode}:\n" \
                                f"{res.stderr[-2000:]}"


def _placeholder(tok: str) -> str:
    tok = tok.replace("$S", "seen").replace("$P", "analytic").replace("SPLIT", "seen").replace("NN", "01")
    if tok.startswith(("/", "~/")):
        tok = tok.lstrip("~/").lstrip("/")
    return tok


def _shrink_experiment(src: Path, dst: Path) -> None:
    doc = tomllib.loads(src.read_text())
    grid = doc.setdefault("grid", {})
    for key in ("kappa", "kappa2", "epsilon", "seeds"):
        if isinstance(grid.get(key), list):
            grid[key] = grid[key][:1]
    if isinstance(grid.get("methods"), list):
        grid["methods"] = grid["methods"][:2]
    ds = doc.setdefault("dataset", {})
    if any(k in ds for k in ("path", "train", "test")):
        # A file that reads an earlier experiment's data: the sandbox has none, so generate a tiny set.
        for k in ("path", "train", "test", "splits"):
            ds.pop(k, None)
        ds["scenes"] = "pile"
    ds.update(train_scenes=2, test_scenes=1, views=1)
    ds.setdefault("scene", {})["n_objects"] = [3, 3]
    ds.setdefault("labels", {})["physics_budget"] = 4
    tr = doc.setdefault("train", {})
    tr.update(net="cpu-small", epochs=2)
    tr.pop("dense_crop_epochs", None)
    if "views" in tr:
        tr["views"] = [0]
    if "scene_ids" in tr:
        tr["scene_ids"] = [0, 1]
    ev = doc.setdefault("evaluate", {})
    ev["views"] = [0]
    ev.setdefault("physics", {})["top_k"] = 2
    if "clutter" in ev:
        ev["clutter"].update(rounds=1, seeds=[0])
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(tomli_w.dumps(doc))


class Sandbox:
    """One document's scratch folder and the fixtures its commands may need."""

    def __init__(self, root: Path, cache: Path, where: str) -> None:
        self.root, self.cache, self.where = root, cache, where
        root.mkdir(parents=True, exist_ok=True)
        if not (root / "experiments").exists():
            (root / "experiments").symlink_to(ROOT / "experiments")
        # The scene families as the docs name them (scenes/pile.toml ...), with 3 objects a scene.
        (root / "scenes").mkdir(exist_ok=True)
        for family in sorted((ROOT / "scenes").glob("*.toml")):
            doc = tomllib.loads(family.read_text())
            doc["n_objects"] = [3, 3]
            (root / "scenes" / family.name).write_text(tomli_w.dumps(doc))

    def run(self, argv: list[str]) -> None:
        _sim(argv, self.root, self.cache, self.where)

    def dataset(self, path: str) -> None:
        """A labelled dataset at `path` (1 pile of 3 objects, 1 view) unless one is there."""
        if not (self.root / path / "labels_meta.json").is_file():
            if (self.root / path).exists():
                shutil.rmtree(self.root / path)
            self.run(["generate", "--family", "scenes/pile.toml", "--count", "1", "--seed", "0", "--views",
                      "2", "--physics-budget", "4", "--out", path, "--no-progress"])

    def overlay(self, dataset: str, name: str) -> None:
        if not (self.root / dataset / "corruptions" / name).is_dir():
            self.run(["corrupt", dataset, "--name", name, "missing", "--kappa", "0.5", "--seed", "0"])

    def trained(self, path: str, dataset: str) -> None:
        if not (self.root / path / "checkpoint.pt").is_file():
            self.run(["train", dataset, "--net", "cpu-small", "--epochs", "1", "--out", path, "--no-progress"])

    def grasp_folder(self, path: str, dataset: str) -> None:
        """A planner's grasp folder (GRASPS/scene_XXXXX/VVVV.npy) for scene 0, view 0."""
        if not (self.root / path).is_dir():
            self.run(["export", dataset, "--scene", "0", "--out", f"{path}/scene_00000/0000.npy"])

    def grasps(self, path: str, dataset: str) -> None:
        if not (self.root / path).is_file():
            self.run(["export", dataset, "--scene", "0", "--out", path])


def _flag(argv: list[str], name: str) -> str | None:
    return argv[argv.index(name) + 1] if name in argv and argv.index(name) + 1 < len(argv) else None


def shrink(argv: list[str], exists: Callable[[Path], bool] = Path.is_file) -> list[str] | None:
    """The argv to run for a documented `argv`: sizes shrunk, placeholders filled, absolute paths made
    relative; None for a line in SKIP. `exists(path)` tells whether a scene family file is there."""
    line = " ".join(argv)
    if any(key in line for key in SKIP):
        return None
    cmd = argv[0]
    out: list[str] = [cmd]
    k = 1
    while k < len(argv):
        tok = argv[k]
        val = argv[k + 1] if k + 1 < len(argv) else None
        if (tok in SIZES or (cmd, tok) in PER_COMMAND) and val is not None and not val.startswith("--"):
            out += [tok, PER_COMMAND.get((cmd, tok), SIZES.get(tok, val))]
            k += 2
            while tok in LISTS and k < len(argv) and argv[k].isdigit():
                k += 1
            continue
        if tok == "--grid":
            k += 2
            continue
        if tok in ("--config", "--net") and cmd == "train":
            out += [tok, "cpu-small"]
            k += 2
            continue
        out.append(_placeholder(tok))
        k += 1
    if cmd in ("scenes", "generate"):
        family = _flag(out, "--family")
        if family is not None and not exists(Path(family)):
            out[out.index(family)] = "scenes/pile.toml"
        if cmd == "scenes" and "--n-objects" not in out:
            out += ["--n-objects", "3", "3"]
        out += ["--views", "1"] if "--views" not in out else []
        if cmd == "generate" and "--physics-budget" not in out:
            out += ["--physics-budget", "4"]
    if cmd == "label" and "--physics-budget" not in out:
        out += ["--physics-budget", "4"]
    if cmd == "demo":
        out += ["--train-scenes", "2", "--test-scenes", "1", "--views", "1", "--n-objects", "3", "3",
                "--physics-budget", "4", "--epochs", "2", "--eval-views", "0", "--top-k", "2",
                "--clutter-rounds", "1", "--clutter-seeds", "0"]
    if cmd == "train" and "--epochs" not in out and "--config-file" not in out:
        out += ["--epochs", "1"]
    if cmd == "view" and "--save" not in out:
        out += ["--save", "view.rrd"]  # no display here: the recording instead of a spawned viewer
    return out


def make_inputs(out: list[str], box: Sandbox) -> list[str]:
    """Make in `box` what the shrunk command `out` reads and the document did not make; the argv to run."""
    cmd = out[0]
    target = _flag(out, "--out")
    if cmd in ("scenes", "generate", "train") and target and "--resume" not in out and (box.root / target).is_dir():
        # A documented run into a folder an earlier line of the document (with other settings) filled.
        shutil.rmtree(box.root / target)
    if cmd == "experiment" and len(out) > 1 and not out[1].startswith("--"):
        src = ROOT / out[1] if (ROOT / out[1]).is_file() else ROOT / "experiments" / "table1_cpu.toml"
        shrunk = f"shrunk/{src.name}"
        _shrink_experiment(src, box.root / shrunk)
        out[1] = shrunk
    if cmd == "assets" and len(out) > 2 and out[1] == "import":
        _mesh_folder(box.root / out[2])
    if cmd in READS_DATASET and len(out) > 1 and not out[1].startswith("--"):
        ds = out[1]
        if cmd != "label" or not (box.root / ds / "meta.json").is_file():
            box.dataset(ds)
        name = _flag(out, "--corruption")
        if name is not None:
            box.overlay(ds, name)
        if "--config-file" in out:
            cf = _flag(out, "--config-file")
            if cf is not None and not (box.root / cf).is_file():
                box.run(["train", ds, "--out", "cfgrun", "--save-config", cf])
        for k, tok in enumerate(out):
            if tok == "--planner" and k + 1 < len(out):
                p = out[k + 1]
                if p.startswith("grasps:"):
                    box.grasp_folder(p.split(":", 1)[1], ds)
                elif p not in BUILTIN_PLANNERS:
                    box.trained(p, ds)
            if tok == "--grasps" and cmd in ("render", "trial") and k + 1 < len(out):
                box.grasps(out[k + 1], ds)
    return out


def _mesh_folder(path: Path) -> None:
    import trimesh

    path.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.05, 0.04, 0.03)).export(path / "box.obj")
    trimesh.creation.cylinder(radius=0.02, height=0.06).export(path / "can.stl")


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.slow
@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_every_documented_command_runs(doc, tmp_path_factory):
    rows = [(w, n, a) for w, n, a, inline in documented(for_parsing=False)
            if not inline and w == str(doc.relative_to(ROOT))]
    if not rows:
        pytest.skip(f"{doc.name} documents no command line")
    cache = tmp_path_factory.getbasetemp() / "cache"
    box = Sandbox(tmp_path_factory.mktemp(doc.stem), cache, doc.name)
    ran = skipped = 0
    failures: list[str] = []
    for where, no, argv in rows:
        box.where = f"{where}:{no}"
        try:
            if argv[-1] == "--help" or "--list-methods" in argv or argv[:2] == [
                    "assets", "list"]:
                box.run(argv)
            else:
                todo = shrink(argv, exists=lambda p: (box.root / p).is_file())
                if todo is None:
                    skipped += 1
                    continue
                box.run(make_inputs(todo, box))
        except AssertionError as exc:  # every failing line of the document, not only the first
            failures.append(str(exc).splitlines()[0] + " | " + " ".join(str(exc).splitlines()[1:])[-400:])
        ran += 1
    assert failures == [], "\n".join(failures)
    if ran == 0:
        pytest.skip(f"{doc.name}: every command line needs what SKIP names")
    assert ran >= skipped, (ran, skipped)


@pytest.mark.parametrize("line,expected", [
    ("train /tmp/r13/train baseline --net cpu --epochs 20 --dense-crop-epochs 9 --out /work/r",
     "train tmp/r13/train baseline --net cpu-small --epochs 2 --dense-crop-epochs 1 --out work/r"),
    ("evaluate R/test_$S --planner $P --split $S --out E --views 0 1 --top-k 5",
     "evaluate R/test_seen --planner analytic --split seen --out E --views 0 --top-k 2"),
    ("generate --family R/pile_novel.toml --count 100 --seed 0 --grid graspnet --out d",
     "generate --family scenes/pile.toml --count 1 --seed 0 --out d --views 1 --physics-budget 4"),
    ("generate --family scenes/pile.toml --count 10000 --out /shared/ds --backend ray --address auto", None),
    ("view data/train --scene 0", "view data/train --scene 0 --save view.rrd"),
])
def test_the_rewriting_keeps_what_the_line_says(line, expected):
    """Flags and values survive, sizes shrink, placeholders get a value, absolute paths move in."""
    got = shrink(line.split(), exists=lambda p: str(p).startswith("scenes/"))
    assert got == (expected.split() if expected else None)
