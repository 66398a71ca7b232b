"""Bad inputs, damaged files and unwritable destinations, as real `simgrasp` command lines.

`prepare(tmp)` builds the inputs once (a tiny rendered scenes dataset on the built-in library, a
synthetic labelled dataset with an overlay, damaged copies of their files, grasp files of every bad
kind, a pickled checkpoint, a read-only and a full mount where mounting is allowed); `CASES` lists
(name, argv, needles): each must end in one error line that contains every needle, exit 2, and no
traceback. Used by tests/fault/test_bad_inputs.py and scripts/fault_campaign.py.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from faults import TINY_TOML, run_cli


@dataclass(frozen=True)
class Case:
    name: str
    argv: tuple[str, ...]
    needles: tuple[str, ...]
    needs: str = ""  # "ro" / "full": only where that mount exists


def _grasps(path: Path, rotation=None, width: float = 0.05, dtype=np.float64) -> Path:
    a = np.zeros((3, 17))
    a[:, 1] = width
    a[:, 2] = 0.02
    a[:, 3] = 0.02
    a[:, 4:13] = (np.eye(3) if rotation is None else np.asarray(rotation)).reshape(-1)
    a[:, 13:16] = [0.0, 0.0, 0.05]
    np.save(path, a.astype(dtype))
    return path


def _truncate(src: Path, dst_root: Path, rel: str, keep: int = 200) -> Path:
    shutil.copytree(src, dst_root, symlinks=True)
    p = dst_root / rel
    p.chmod(0o644)
    data = p.read_bytes()
    p.write_bytes(data[:keep])
    return dst_root


def mount(kind: str, where: Path) -> Path | None:
    """A read-only bind mount ("ro") or a full 64 KiB tmpfs ("full") at `where`; None where not allowed."""
    where.mkdir(parents=True, exist_ok=True)
    if kind == "ro":
        src = where.with_name(where.name + "-src")
        src.mkdir(exist_ok=True)
        cmds = [["mount", "--bind", str(src), str(where)], ["mount", "-o", "remount,bind,ro", str(where)]]
    else:
        cmds = [["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)]]
    for c in cmds:
        if subprocess.run(c, capture_output=True, check=False).returncode != 0:
            unmount(where)
            return None
    if kind == "full":
        try:
            with open(where / "filler", "wb") as f:
                f.write(b"\0" * (1 << 20))
        except OSError:
            pass  # ENOSPC: the tmpfs is full now
    return where


def unmount(where: Path) -> None:
    subprocess.run(["umount", "-l", str(where)], capture_output=True, check=False)


def prepare(tmp: Path) -> dict[str, str]:
    """Build every input of CASES under `tmp`; returns the placeholders CASES use."""
    from simgrasp.corrupt.dataset import corrupt_dataset
    from simgrasp.data.synthetic import write_synthetic_dataset

    tmp = Path(tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY_TOML)
    scenes = tmp / "scenes"
    r = run_cli("scenes", "--config", cfg, "--count", "1", "--out", scenes, "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    synth = write_synthetic_dataset(tmp / "synth", n_scenes=2, n_views=2, grasp_points=40)
    corrupt_dataset(synth, "missing-0.5", "missing", {"kappa": 0.5}, seed=0)
    only_scenes = tmp / "only-scenes"
    shutil.copytree(scenes, only_scenes)
    s0 = "scenes/scene_00000"
    p = {
        "cfg": str(cfg), "scenes": str(scenes), "synth": str(synth), "only_scenes": str(only_scenes),
        "tmp": str(tmp), "missing": str(tmp / "no-such-folder"),
        "trunc_clouds": str(_truncate(synth, tmp / "t-clouds", f"{s0}/clouds.npz")),
        "trunc_views": str(_truncate(synth, tmp / "t-views", f"{s0}/views.npz")),
        "trunc_labels": str(_truncate(synth, tmp / "t-labels", f"{s0}/labels.npz")),
        "trunc_overlay": str(_truncate(synth, tmp / "t-overlay", "corruptions/missing-0.5/scene_00000.npz")),
        "trunc_meta": str(_truncate(synth, tmp / "t-meta", "meta.json", keep=30)),
        "trunc_lmeta": str(_truncate(synth, tmp / "t-lmeta", "labels_meta.json", keep=30)),
        "trunc_scene_clouds": str(_truncate(scenes, tmp / "t-sclouds", f"{s0}/clouds.npz")),
        "g_zero": str(_grasps(tmp / "zero.npy", np.zeros((3, 3)))),
        "g_int": str(_grasps(tmp / "int.npy", np.zeros((3, 3)), dtype=np.int64)),
        "g_skew": str(_grasps(tmp / "skew.npy", [[1, 0.3, 0], [0, 1, 0], [0, 0, 1]])),
        "g_mirror": str(_grasps(tmp / "mirror.npy", np.diag([1.0, 1.0, -1.0]))),
        "g_neg": str(_grasps(tmp / "neg.npy", width=-0.01)),
        "g_wide": str(_grasps(tmp / "wide.npy", width=0.5)),
        "g_ok": str(_grasps(tmp / "ok.npy")),
        "g_text": str(tmp / "grasps.txt"), "a_file": str(tmp / "a-file"),
    }
    Path(p["g_text"]).write_text("0.5 0.05 0.02 0.02 1 0 0 0 1 0 0 0 1 0 0 0.05 0\n")
    Path(p["a_file"]).write_text("a file, not a folder\n")
    # A dataset moved away from the library it names (a relative library reference).
    lib = tmp / "lib"
    moved = tmp / "moved"
    shutil.copytree(REPO_LIBRARY, lib)
    r = run_cli("scenes", "--config", cfg, "--count", "1", "--out", tmp / "with-lib", "--library", lib,
                "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    shutil.copytree(tmp / "with-lib", moved / "deeper" / "ds")
    p["moved"] = str(moved / "deeper" / "ds")
    # A checkpoint that would run code when unpickled, and a truncated one.
    import torch

    class Payload:
        def __reduce__(self):
            return (print, ("this checkpoint ran code",))

    torch.save({"kind": "simgrasp-train-checkpoint", "schema_version": 1, "x": Payload()}, tmp / "evil.pt")
    (tmp / "trunc.pt").write_bytes((tmp / "evil.pt").read_bytes()[:64])
    p["evil"], p["trunc_ckpt"] = str(tmp / "evil.pt"), str(tmp / "trunc.pt")
    ro, full = mount("ro", tmp / "ro"), mount("full", tmp / "full")
    p["ro"] = str(ro) if ro else ""
    p["full"] = str(full) if full else ""
    return p


REPO_LIBRARY = Path(__file__).resolve().parents[2] / "assets" / "library"

_T = ("trial", "{scenes}", "--scene", "0", "--grasps")
CASES: tuple[Case, ...] = (
    # grasps entering trial
    Case("trial: all-zero rotation", (*_T, "{g_zero}"), ("zero.npy", "not a proper rotation")),
    Case("trial: integer zeros", (*_T, "{g_int}"), ("int.npy", "not a proper rotation")),
    Case("trial: non-orthonormal rotation", (*_T, "{g_skew}"), ("skew.npy", "R^T R")),
    Case("trial: reflection", (*_T, "{g_mirror}"), ("mirror.npy", "det")),
    Case("trial: negative width", (*_T, "{g_neg}"), ("neg.npy", "width out of range")),
    Case("trial: width beyond the gripper", (*_T, "{g_wide}"), ("wide.npy", "width out of range")),
    Case("trial: a text file as grasps", (*_T, "{g_text}"), ("grasps.txt", "not a .npy file")),
    Case("trial: missing grasp file", (*_T, "{tmp}/none.npy"), ("none.npy", "does not exist")),
    Case("trial: scene id not in the dataset", ("trial", "{scenes}", "--scene", "99", "--grasps", "{g_ok}"),
         ("scene 99",)),
    Case("trial: --index out of range", (*_T, "{g_ok}", "--index", "7"), ("--index 7",)),
    # train arguments: refused before any data is read
    Case("train: unknown loss parameter", ("train", "{synth}", "--loss", "robust", "--loss-param", "bogus=1",
                                           "--out", "{tmp}/r1"), ("bogus", "has no parameter")),
    Case("train: non-numeric loss parameter", ("train", "{synth}", "--loss", "robust", "--loss-param",
                                               "gamma=abc",
                                               "--out", "{tmp}/r2"), ("gamma", "number")),
    Case("train: malformed --loss-param", ("train", "{synth}", "--loss", "robust", "--loss-param", "gamma",
                                           "--out", "{tmp}/r3"), ("NAME=VALUE",)),
    Case("train: missing dataset", ("train", "{missing}", "--loss", "baseline", "--out", "{tmp}/r4"),
         ("does not exist",)),
    Case("train: unknown overlay", ("train", "{synth}", "--loss", "baseline", "--corruption", "nope",
                                    "--out", "{tmp}/r5"), ("nope",)),
    # "does not exist" against "has no labels"
    Case("stats: missing folder", ("stats", "{missing}"), ("does not exist",)),
    Case("corrupt: missing folder", ("corrupt", "{missing}", "--name", "m", "--missing", "0.5"),
         ("does not exist",)),
    Case("export: missing folder", ("export", "{missing}", "--scene", "0", "--grasps", "{tmp}/e.npy"),
         ("does not exist",)),
    Case("stats: unlabelled dataset", ("stats", "{only_scenes}"), ("has no labels", "simgrasp label")),
    Case("label: missing folder", ("label", "{missing}"), ("does not exist",)),
    # ranges and empty selections
    Case("evaluate: --views out of range", ("evaluate", "{scenes}", "--planner", "random", "--views", "99",
                                           "--out", "{tmp}/ev1", "--no-plots"), ("--views 99", "views")),
    Case("evaluate: --views not integers", ("evaluate", "{scenes}", "--planner", "random", "--views", "a,b",
                                           "--out", "{tmp}/ev2"), ("--views",)),
    Case("scenes: split the library lacks", ("scenes", "--config", "{tmp}/nosplit.toml", "--count", "1",
                                            "--out", "{tmp}/s1"), ("split", "no objects")),
    Case("scenes: negative count", ("scenes", "--config", "{cfg}", "--count", "-1", "--out", "{tmp}/s2"),
         ("count",)),
    Case("scenes: zero workers", ("scenes", "--config", "{cfg}", "--count", "1", "--workers", "0",
                                 "--out", "{tmp}/s3"), ("--workers",)),
    Case("scenes: missing config file", ("scenes", "--config", "{tmp}/none.toml", "--count", "1",
                                        "--out", "{tmp}/s4"), ("none.toml",)),
    Case("corrupt: kappa out of range", ("corrupt", "{synth}", "--name", "bad", "--missing", "2.0"),
         ("kappa",)),
    Case("render: bad --size", ("render", "{scenes}", "--scene", "0", "--size", "big",
                                "--out", "{tmp}/r.png"),
         ("--size",)),
    Case("cli: unknown option", ("scenes", "--config", "{cfg}", "--count", "1", "--out", "{tmp}/s5",
                                 "--bogus"),
         ("--bogus",)),
    # outputs that are not folders, moved datasets
    Case("assets import: --out is a file", ("assets", "import", "{g_ok}", "--out", "{a_file}"),
         ("is a file",)),
    Case("scenes: --out is a file", ("scenes", "--config", "{cfg}", "--count", "1", "--out", "{a_file}"),
         ("is a file",)),
    Case("train: --out is a file", ("train", "{synth}", "--loss", "baseline", "--out", "{a_file}"),
         ("is a file",)),
    Case("label: dataset moved away from its library", ("label", "{moved}", "--physics-budget", "0"),
         ("--library",)),
    # damaged files: named, with the command that rewrites them
    Case("train: truncated clouds.npz", ("train", "{trunc_clouds}", "--loss", "baseline", "--epochs", "1",
                                         "--out", "{tmp}/d1", "--no-progress"),
         ("clouds.npz", "damaged", "rerun")),
    Case("train: truncated views.npz", ("train", "{trunc_views}", "--loss", "baseline", "--epochs", "1",
                                        "--out", "{tmp}/d2", "--no-progress"), ("views.npz", "damaged")),
    Case("train: truncated labels.npz", ("train", "{trunc_labels}", "--loss", "baseline", "--epochs", "1",
                                         "--out", "{tmp}/d3", "--no-progress"),
         ("labels.npz", "simgrasp label")),
    Case("train: truncated overlay", ("train", "{trunc_overlay}", "--loss", "baseline", "--epochs", "1",
                                      "--corruption", "missing-0.5", "--out", "{tmp}/d4", "--no-progress"),
         ("scene_00000.npz", "simgrasp corrupt")),
    Case("stats: truncated labels.npz", ("stats", "{trunc_labels}"), ("labels.npz", "damaged")),
    Case("corrupt: truncated labels.npz", ("corrupt", "{trunc_labels}", "--name", "m2", "--missing", "0.5"),
         ("labels.npz", "damaged")),
    Case("export: truncated labels.npz", ("export", "{trunc_labels}", "--scene", "0",
                                          "--grasps", "{tmp}/e2.npy"),
         ("labels.npz", "damaged")),
    Case("export --ply: truncated clouds.npz", ("export", "{trunc_clouds}", "--scene", "0", "--grasps",
                                                "{tmp}/e3.npy", "--ply", "{tmp}/e3.ply"),
         ("clouds.npz", "damaged")),
    Case("train: truncated meta.json", ("train", "{trunc_meta}", "--loss", "baseline", "--out", "{tmp}/d5"),
         ("meta.json", "damaged")),
    Case("stats: truncated labels_meta.json", ("stats", "{trunc_lmeta}"), ("labels_meta.json", "damaged")),
    Case("evaluate: checkpoint with a pickled payload", ("evaluate", "{scenes}", "--planner", "{evil}",
                                                         "--out", "{tmp}/ev3"), ("evil.pt", "refused")),
    Case("evaluate: truncated checkpoint", ("evaluate", "{scenes}", "--planner", "{trunc_ckpt}",
                                            "--out", "{tmp}/ev4"), ("trunc.pt", "not a readable checkpoint")),
    Case("evaluate: truncated clouds.npz", ("evaluate", "{trunc_scene_clouds}", "--planner", "random",
                                            "--out", "{tmp}/ev5", "--no-plots"), ("clouds.npz", "damaged")),
    # unwritable destinations: refused before the work starts
    Case("render: --out under /proc", ("render", "{scenes}", "--scene", "0", "--out", "/proc/simgrasp/x.png"),
         ("/proc",)),
    Case("trial: --out under /proc", (*_T, "{g_ok}", "--out", "/proc/simgrasp/t.npz"), ("/proc",)),
    Case("scenes: --out under /proc", ("scenes", "--config", "{cfg}", "--count", "1",
                                       "--out", "/proc/simgrasp"),
         ("/proc",)),
    Case("render: read-only --out", ("render", "{scenes}", "--scene", "0", "--out", "{ro}/x.png"),
         ("Read-only",), needs="ro"),
    Case("trial: read-only --png-strip", (*_T, "{g_ok}", "--png-strip", "{ro}/s.png"),
         ("Read-only",), needs="ro"),
    Case("scenes: read-only --out", ("scenes", "--config", "{cfg}", "--count", "1", "--out", "{ro}/ds"),
         ("Read-only",), needs="ro"),
    Case("train: read-only --out", ("train", "{synth}", "--loss", "baseline", "--out", "{ro}/run"),
         ("Read-only",), needs="ro"),
    Case("evaluate: read-only --out", ("evaluate", "{scenes}", "--planner", "random", "--out", "{ro}/ev"),
         ("Read-only",), needs="ro"),
    Case("corrupt: read-only dataset", ("corrupt", "{ro}", "--name", "m", "--missing", "0.5"),
         ("{ro}",), needs="ro"),
    Case("stats: read-only --json", ("stats", "{synth}", "--json", "{ro}/q.json"),
         ("Read-only",), needs="ro"),
    Case("assets import: read-only --out", ("assets", "import", "{tmp}/box.obj", "--out", "{ro}/lib"),
         ("Read-only",), needs="ro"),
    Case("scenes: full disk", ("scenes", "--config", "{cfg}", "--count", "1", "--out", "{full}/ds"),
         ("No space left",), needs="full"),
    Case("train: full disk", ("train", "{synth}", "--loss", "baseline", "--out", "{full}/run"),
         ("No space left",), needs="full"),
    Case("render: full disk", ("render", "{scenes}", "--scene", "0", "--out", "{full}/x.png"),
         ("No space left",), needs="full"),
    Case("export: full disk", ("export", "{synth}", "--scene", "0", "--grasps", "{full}/g.npy"),
         ("No space left",), needs="full"),
)


def extra_inputs(p: dict[str, str]) -> None:
    """Inputs some cases need beyond `prepare` (kept apart so `prepare` stays readable)."""
    tmp = Path(p["tmp"])
    (tmp / "nosplit.toml").write_text(TINY_TOML.replace('split = "seen"', 'split = "kitchen"'))
    import trimesh

    trimesh.creation.box((0.05, 0.04, 0.03)).export(tmp / "box.obj")


def argv(case: Case, p: dict[str, str]) -> list[str]:
    return [a.format(**p) for a in case.argv]


def needles(case: Case, p: dict[str, str]) -> list[str]:
    return [n.format(**p) for n in case.needles]
