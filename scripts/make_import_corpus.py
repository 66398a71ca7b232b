"""Rebuild the 50-file import corpus: 45 real household-scale meshes from two PyPI wheels, 5 broken files.

simgrasp does not redistribute third-party meshes; this script fetches the wheels with pip (the
package registry is all it needs) and extracts the files, so the corpus is the same everywhere:

* pybullet 3.2.7's `pybullet_data` (zlib licence): 20 random URDF objects (`random_urdfs/000`-`019`,
  multi-part convex blobs), the duck, teddy, lego brick and mug URDFs (V-HACD collision pieces),
  the domino, jenga block and cube URDFs, and the bunny, torus, soccer ball and smooth sphere meshes;
* robosuite 1.5.2's object meshes (MIT licence): bottle, bread, can, cereal, lemon, milk, handles as
  STL, and sphere8, cylinder, bottle, can, lemon, milk as OBJ (several are open or non-manifold);
* 5 broken files: an empty OBJ, random bytes as STL, a truncated binary STL, NaN vertices, a URDF
  whose mesh is missing.

    python scripts/make_import_corpus.py --out /tmp/import_corpus [--wheels DIR]

then `simgrasp assets import /tmp/import_corpus --out /tmp/corpus_lib --workers 2` (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

WHEELS = {"pybullet": "pybullet==3.2.7", "robosuite": "robosuite==1.5.2"}
PB = "pybullet_data/"
RS = "robosuite/models/assets/objects/meshes/"
# (wheel, member inside the wheel, path in the corpus)
FILES: list[tuple[str, str, str]] = []
for k in range(20):
    for ext in ("urdf", "obj"):
        FILES.append(("pybullet", f"{PB}random_urdfs/{k:03d}/{k:03d}.{ext}",
                      f"pybullet/random_urdfs/{k:03d}/{k:03d}.{ext}"))
for rel in ("duck_vhacd.urdf", "duck.obj", "duck_vhacd.obj", "teddy_vhacd.urdf", "teddy2_VHACD_CHs.obj",
            "lego/lego.urdf", "lego/lego.obj", "lego/lego_vhacd.obj", "objects/mug.urdf", "objects/mug.obj",
            "objects/mug_col.obj", "domino/domino.urdf", "domino/domino.obj", "jenga/jenga.urdf", "jenga/jenga.obj",
            "cube.urdf", "cube.obj", "bunny.obj", "torus/torus_textured.obj", "soccerball.obj", "sphere_smooth.obj"):
    FILES.append(("pybullet", PB + rel, "pybullet/" + rel))
for name in ("bottle", "bread", "can", "cereal", "lemon", "milk", "handles"):
    FILES.append(("robosuite", f"{RS}{name}.stl", f"robosuite/stl/{name}.stl"))
for name in ("sphere8", "cylinder", "bottle", "can", "lemon", "milk"):
    FILES.append(("robosuite", f"{RS}{name}.obj", f"robosuite/obj/{name}.obj"))


def _wheel(dest: Path, package: str) -> Path:
    found = sorted(dest.glob(f"{package}-*.whl"))
    if found:
        return found[0]
    subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", "-d", str(dest), WHEELS[package]],
                   check=True)
    return min(dest.glob(f"{package}-*.whl"))


def _broken(out: Path, truncated_from: Path) -> list[str]:
    b = out / "broken"
    b.mkdir(parents=True, exist_ok=True)
    (b / "empty.obj").write_bytes(b"")
    (b / "garbage.stl").write_bytes(np.random.default_rng(0).bytes(3000))
    data = truncated_from.read_bytes()
    (b / "truncated.stl").write_bytes(data[: len(data) // 2])
    (b / "nan.obj").write_text("v 0 0 0\nv 0.05 0 0\nv 0 nan 0\nv 0 0 0.05\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    (b / "missing_mesh").mkdir(exist_ok=True)
    (b / "missing_mesh" / "missing_mesh.urdf").write_text(
        '<robot name="spoon"><link name="l"><collision><geometry><mesh filename="spoon.obj"/></geometry>'
        "</collision></link></robot>\n")
    return ["broken/empty.obj", "broken/garbage.stl", "broken/truncated.stl", "broken/nan.obj",
            "broken/missing_mesh/missing_mesh.urdf"]


def make_corpus(out: Path, wheels: Path) -> dict:
    """Write the corpus into `out`; returns its index (inputs, real and broken counts)."""
    out.mkdir(parents=True, exist_ok=True)
    wheels.mkdir(parents=True, exist_ok=True)
    for package in WHEELS:
        with zipfile.ZipFile(_wheel(wheels, package)) as z:
            for pkg, member, dest in FILES:
                if pkg == package:
                    (out / dest).parent.mkdir(parents=True, exist_ok=True)
                    (out / dest).write_bytes(z.read(member))
    broken = _broken(out, out / "robosuite/stl/bottle.stl")
    inputs = sorted({d for _, _, d in FILES if not (d.endswith(".obj") and "random_urdfs" in d)}
                    - {"pybullet/duck.obj", "pybullet/duck_vhacd.obj", "pybullet/teddy2_VHACD_CHs.obj",
                       "pybullet/lego/lego.obj", "pybullet/objects/mug.obj",
                       "pybullet/objects/mug_col.obj", "pybullet/domino/domino.obj", "pybullet/jenga/jenga.obj",
                       "pybullet/cube.obj"})
    index = {"real": inputs, "broken": broken, "n_files": len(inputs) + len(broken),
             "sources": {k: v for k, v in WHEELS.items()}}
    (out / "corpus.json").write_text(json.dumps(index, indent=1) + "\n")
    return index


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="corpus folder to write")
    ap.add_argument("--wheels", type=Path, default=None, help="folder holding (or receiving) the two wheels")
    args = ap.parse_args()
    wheels = args.wheels or Path(tempfile.gettempdir()) / "simgrasp-corpus-wheels"
    index = make_corpus(args.out, wheels)
    print(f"{args.out}: {len(index['real'])} real inputs, {len(index['broken'])} broken, {index['n_files']} in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
