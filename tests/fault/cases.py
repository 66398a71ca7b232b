"""Bad inputs, damaged files and unwritable destinations, as real `simgrasp` command lines.

`prepare(tmp)` builds the inputs once (a tiny rendered scenes dataset on the built-in library, a
synthetic labelled dataset with an overlay, damaged copies of their files, grasp files of every bad
kind, a pickled checkpoint, a read-only and a full mount where mounting is allowed); `CASES` lists
(name, argv, needles): each must end in one error line that contains every needle, exit 2, and no
traceback. Used by tests/fault/test_bad_inputs.py and scripts/fault_campaign.py.
"""

from __future__ import annotations

import json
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
    exit: int = 2  # 1: a batch command that reports the item it rejected (needles in its stdout) and goes on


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
    from dataset_helpers import corrupt

    from simgrasp.data.synthetic import write_synthetic_dataset

    tmp = Path(tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY_TOML)
    scenes = tmp / "scenes"
    r = run_cli("scenes", "--family", cfg, "--count", "1", "--out", scenes, "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    synth = write_synthetic_dataset(tmp / "synth", n_scenes=2, n_views=2, grasp_points=40)
    corrupt(synth, "missing-0.5", "missing", {"kappa": 0.5}, seed=0)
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
    r = run_cli("scenes", "--family", cfg, "--count", "1", "--out", tmp / "with-lib", "--library", lib,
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
_DUMP = ("export", "--format", "graspnet1b-dump", "--dump", "{dump}", "--out", "{tmp}/dumped")
# Trust boundaries: paths out of a folder, files that differ from their manifest, config files, ranges.
TRUST_CASES: tuple[Case, ...] = (
    Case("scenes: library names /etc/passwd", ("scenes", "--family", "{cfg}", "--count", "1", "--library",
                                               "{lib_abs}", "--out", "{tmp}/p1"), ("{abs_target}", "absolute")),
    Case("scenes: library names ../outside", ("scenes", "--family", "{cfg}", "--count", "1", "--library",
                                              "{lib_up}", "--out", "{tmp}/p2"), ("../outside/secret.txt", "leaves")),
    Case("scenes: library mesh is a symlink out", ("scenes", "--family", "{cfg}", "--count", "1", "--library",
                                                   "{lib_link}", "--out", "{tmp}/p3"), ("{abs_target}", "outside")),
    Case("label: shipped library names /etc/passwd", ("label", "{shipped}", "--physics-budget", "0",
                                                      "--overwrite"), ("{abs_target}", "absolute")),
    Case("export graspnet1b: shipped library names /etc/passwd", ("export", "{shipped}", "--format", "graspnet1b",
                                                                  "--out", "{tmp}/gn1"), ("{abs_target}",)),
    Case("label: edited scene.json", ("label", "{edited_scene}", "--physics-budget", "0"),
         ("scene.json", "differs", "shard.json", "simgrasp scenes")),
    Case("label: truncated shard.json", ("label", "{trunc_shard}", "--physics-budget", "0"),
         ("shard.json", "damaged", "simgrasp scenes")),
    Case("render: edited scene.json", ("render", "{edited_scene}", "--scene", "0", "--out", "{tmp}/e.png"),
         ("scene.json", "differs")),
    Case("stats: garbage labels.json", ("stats", "{garbage_labels}"), ("labels.json", "damaged", "simgrasp label")),
    Case("train: garbage labels.json", ("train", "{garbage_labels}", "baseline", "--out", "{tmp}/g1"),
         ("labels.json", "damaged")),
    Case("scenes: --config-file not UTF-8", ("scenes", "--family", "{cfg}", "--config-file", "{binary}",
                                            "--out", "{tmp}/c1"), ("binary.toml", "UTF-8")),
    Case("scenes: --config-file nested 50000 deep", ("scenes", "--family", "{cfg}", "--config-file", "{deep}",
                                                    "--out", "{tmp}/c2"), ("deep.toml", "nested")),
    Case("train: --config-file not UTF-8", ("train", "{synth}", "--config-file", "{binary}", "--out", "{tmp}/c3"),
         ("binary.toml", "UTF-8")),
    Case("scenes: binary scene-family file", ("scenes", "--family", "{binary}", "--count", "1", "--out", "{tmp}/c4"),
         ("binary.toml", "UTF-8")),
    Case("scenes: count 2^63-1 in a config file", ("scenes", "--family", "{cfg}", "--config-file", "{huge_count}",
                                                  "--out", "{tmp}/c5"), ("count", "100000")),
    Case("scenes: --views 1e8", ("scenes", "--family", "{cfg}", "--count", "1", "--views", "100000000",
                                 "--out", "{tmp}/c6"), ("count", "256")),
    Case("scenes: --n-objects 1000 1000", ("scenes", "--family", "{cfg}", "--count", "1", "--n-objects", "1000",
                                           "1000", "--out", "{tmp}/c7"), ("n_objects", "64")),
    Case("scenes: --workers 100000", ("scenes", "--family", "{cfg}", "--count", "1", "--workers", "100000",
                                      "--out", "{tmp}/c8"), ("--workers",)),
    Case("train: --lr inf", ("train", "{synth}", "baseline", "--lr", "inf", "--out", "{tmp}/c9"),
         ("--lr", "finite")),
    Case("train: --lr nan", ("train", "{synth}", "baseline", "--lr", "nan", "--out", "{tmp}/c10"),
         ("--lr", "finite")),
    Case("train: robust --gamma nan", ("train", "{synth}", "robust", "--gamma", "nan",
                                           "--out", "{tmp}/c11"), ("gamma", "finite")),
    Case("train: --epochs 1e12", ("train", "{synth}", "baseline", "--epochs", "1000000000000",
                                  "--out", "{tmp}/c12"), ("epochs", "100000")),
    Case("label: --threads 0", ("label", "{scenes}", "--physics-budget", "0", "--threads", "0"), ("--threads",)),
    Case("evaluate: --views ''", ("evaluate", "{scenes}", "--planner", "random", "--views", "", "--out",
                                  "{tmp}/ev6"), ("--views",)),
    Case("evaluate: --max-scenes -1", ("evaluate", "{scenes}", "--planner", "random", "--max-scenes", "-1",
                                       "--out", "{tmp}/ev7"), ("--max-scenes",)),
    Case("stats: --views 99", ("stats", "{synth}", "--corruption", "missing-0.5", "--views", "99"),
         ("--views 99", "views")),
    Case("stats: --views without an overlay", ("stats", "{synth}", "--views", "0"), ("--views", "--corruption")),
    Case("render: --size 100000 100000", ("render", "{scenes}", "--scene", "0", "--size", "100000", "100000",
                                           "--out", "{tmp}/r2.png"), ("--size", "4096")),
    Case("render: --distance nan", ("render", "{scenes}", "--scene", "0", "--distance", "nan",
                                    "--out", "{tmp}/r3.png"), ("--distance", "finite")),
    Case("trial: structured-dtype grasps", (*_T, "{g_struct}"), ("structured.npy", "real-valued")),
    Case("trial: complex128 grasps", (*_T, "{g_complex}"), ("complex.npy", "complex128")),
    Case("assets import: cyclic URDF", ("assets", "import", "{cyclic}", "--out", "{tmp}/lib-cyc", "--no-progress"),
         ("loop.urdf", "cycle"), exit=1),
    Case("assets import: --split ../evil", ("assets", "import", "{tmp}/box.obj", "--split", "../evil",
                                            "--out", "{tmp}/lib-s"), ("--split", "../evil")),
    Case("assets import: --time-limit -5", ("assets", "import", "{tmp}/box.obj", "--time-limit", "-5",
                                            "--out", "{tmp}/lib-t"), ("--time-limit",)),
    Case("graspnet1b-dump: abc.npy", ("export", "{exp_ok}", "--format", "graspnet1b-dump", "--dump", "{dump_abc}",
                                      "--out", "{tmp}/dd1"), ("abc.npy",)),
    Case("graspnet1b-dump: truncated simgrasp_export.json", ("export", "{exp_trunc}", *_DUMP[1:]),
         ("simgrasp_export.json", "damaged")),
    Case("graspnet1b-dump: simgrasp_export.json without scenes", ("export", "{exp_nokeys}", *_DUMP[1:]),
         ("simgrasp_export.json", "scenes")),
    Case("graspnet1b-dump: scene_id ../../../../outside", ("export", "{exp_escape}", *_DUMP[1:]),
         ("simgrasp_export.json", "scene_id")),
    Case("graspnet1b-dump: wrong-shape camera_poses.npy", ("export", "{exp_shape}", *_DUMP[1:]),
         ("camera_poses.npy", "poses")),
)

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
    Case("train: unknown loss parameter", ("train", "{synth}", "robust", "--bogus", "1",
                                           "--out", "{tmp}/r1"), ("--bogus",)),
    Case("train: non-numeric loss parameter", ("train", "{synth}", "robust", "--gamma", "abc",
                                               "--out", "{tmp}/r2"), ("--gamma", "float")),
    Case("train: loss parameter without a value", ("train", "{synth}", "robust", "--out", "{tmp}/r3", "--gamma"),
         ("--gamma",)),
    Case("train: missing dataset", ("train", "{missing}", "baseline", "--out", "{tmp}/r4"),
         ("does not exist",)),
    Case("train: unknown overlay", ("train", "{synth}", "baseline", "--corruption", "nope",
                                    "--out", "{tmp}/r5"), ("nope",)),
    # "does not exist" against "has no labels"
    Case("stats: missing folder", ("stats", "{missing}"), ("does not exist",)),
    Case("corrupt: missing folder", ("corrupt", "{missing}", "--name", "m", "missing", "--kappa", "0.5"),
         ("does not exist",)),
    Case("export: missing folder", ("export", "{missing}", "--scene", "0", "--out", "{tmp}/e.npy"),
         ("does not exist",)),
    Case("stats: unlabelled dataset", ("stats", "{only_scenes}"), ("has no labels", "simgrasp label")),
    Case("label: missing folder", ("label", "{missing}"), ("does not exist",)),
    # ranges and empty selections
    Case("evaluate: --views out of range", ("evaluate", "{scenes}", "--planner", "random", "--views", "99",
                                           "--out", "{tmp}/ev1", "--no-plots"), ("--views 99", "views")),
    Case("evaluate: --views not integers", ("evaluate", "{scenes}", "--planner", "random", "--views", "a", "b",
                                           "--out", "{tmp}/ev2"), ("--views",)),
    Case("scenes: split the library lacks", ("scenes", "--family", "{tmp}/nosplit.toml", "--count", "1",
                                            "--out", "{tmp}/s1"), ("split", "no objects")),
    Case("scenes: negative count", ("scenes", "--family", "{cfg}", "--count", "-1", "--out", "{tmp}/s2"),
         ("count",)),
    Case("scenes: zero workers", ("scenes", "--family", "{cfg}", "--count", "1", "--workers", "0",
                                 "--out", "{tmp}/s3"), ("--workers",)),
    Case("scenes: missing config file", ("scenes", "--family", "{tmp}/none.toml", "--count", "1",
                                        "--out", "{tmp}/s4"), ("none.toml",)),
    Case("corrupt: kappa out of range", ("corrupt", "{synth}", "--name", "bad", "missing", "--kappa", "2.0"),
         ("kappa",)),
    Case("render: bad --size", ("render", "{scenes}", "--scene", "0", "--size", "big",
                                "--out", "{tmp}/r.png"),
         ("--size",)),
    Case("cli: unknown option", ("scenes", "--family", "{cfg}", "--count", "1", "--out", "{tmp}/s5",
                                 "--bogus"),
         ("--bogus",)),
    # outputs that are not folders, moved datasets
    Case("assets import: --out is a file", ("assets", "import", "{g_ok}", "--out", "{a_file}"),
         ("is a file",)),
    Case("scenes: --out is a file", ("scenes", "--family", "{cfg}", "--count", "1", "--out", "{a_file}"),
         ("is a file",)),
    Case("train: --out is a file", ("train", "{synth}", "baseline", "--out", "{a_file}"),
         ("is a file",)),
    Case("label: dataset moved away from its library", ("label", "{moved}", "--physics-budget", "0"),
         ("--library",)),
    # damaged files: named, with the command that rewrites them
    Case("train: truncated clouds.npz", ("train", "{trunc_clouds}", "baseline", "--epochs", "1",
                                         "--out", "{tmp}/d1", "--no-progress"),
         ("clouds.npz", "damaged", "rerun")),
    Case("train: truncated views.npz", ("train", "{trunc_views}", "baseline", "--epochs", "1",
                                        "--out", "{tmp}/d2", "--no-progress"), ("views.npz", "damaged")),
    Case("train: truncated labels.npz", ("train", "{trunc_labels}", "baseline", "--epochs", "1",
                                         "--out", "{tmp}/d3", "--no-progress"),
         ("labels.npz", "simgrasp label")),
    Case("train: truncated overlay", ("train", "{trunc_overlay}", "baseline", "--epochs", "1",
                                      "--corruption", "missing-0.5", "--out", "{tmp}/d4", "--no-progress"),
         ("scene_00000.npz", "simgrasp corrupt")),
    Case("stats: truncated labels.npz", ("stats", "{trunc_labels}"), ("labels.npz", "damaged")),
    Case("corrupt: truncated labels.npz", ("corrupt", "{trunc_labels}", "--name", "m2", "missing", "--kappa", "0.5"),
         ("labels.npz", "damaged")),
    Case("export: truncated labels.npz", ("export", "{trunc_labels}", "--scene", "0",
                                          "--out", "{tmp}/e2.npy"),
         ("labels.npz", "damaged")),
    Case("export --ply: truncated clouds.npz", ("export", "{trunc_clouds}", "--scene", "0", "--out",
                                                "{tmp}/e3.npy", "--ply", "{tmp}/e3.ply"),
         ("clouds.npz", "damaged")),
    Case("train: truncated meta.json", ("train", "{trunc_meta}", "baseline", "--out", "{tmp}/d5"),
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
    Case("scenes: --out under /proc", ("scenes", "--family", "{cfg}", "--count", "1",
                                       "--out", "/proc/simgrasp"),
         ("/proc",)),
    Case("render: read-only --out", ("render", "{scenes}", "--scene", "0", "--out", "{ro}/x.png"),
         ("Read-only",), needs="ro"),
    Case("trial: read-only --png-strip", (*_T, "{g_ok}", "--png-strip", "{ro}/s.png"),
         ("Read-only",), needs="ro"),
    Case("scenes: read-only --out", ("scenes", "--family", "{cfg}", "--count", "1", "--out", "{ro}/ds"),
         ("Read-only",), needs="ro"),
    Case("train: read-only --out", ("train", "{synth}", "baseline", "--out", "{ro}/run"),
         ("Read-only",), needs="ro"),
    Case("evaluate: read-only --out", ("evaluate", "{scenes}", "--planner", "random", "--out", "{ro}/ev"),
         ("Read-only",), needs="ro"),
    Case("corrupt: read-only dataset", ("corrupt", "{ro}", "--name", "m", "missing", "--kappa", "0.5"),
         ("{ro}",), needs="ro"),
    Case("stats: read-only --json", ("stats", "{synth}", "--json", "{ro}/q.json"),
         ("Read-only",), needs="ro"),
    Case("assets import: read-only --out", ("assets", "import", "{tmp}/box.obj", "--out", "{ro}/lib"),
         ("Read-only",), needs="ro"),
    Case("scenes: full disk", ("scenes", "--family", "{cfg}", "--count", "1", "--out", "{full}/ds"),
         ("No space left",), needs="full"),
    Case("train: full disk", ("train", "{synth}", "baseline", "--out", "{full}/run"),
         ("No space left",), needs="full"),
    Case("render: full disk", ("render", "{scenes}", "--scene", "0", "--out", "{full}/x.png"),
         ("No space left",), needs="full"),
    Case("export: full disk", ("export", "{synth}", "--scene", "0", "--out", "{full}/g.npy"),
         ("No space left",), needs="full"),
    Case("view --save: full disk", ("view", "{scenes}", "--scene", "0", "--save", "{full}/v.rrd"),
         ("--save", "No space left"), needs="full"),
) + TRUST_CASES


def extra_inputs(p: dict[str, str], absolute: str = "/etc/passwd") -> None:
    """Inputs some cases need beyond `prepare` (kept apart so `prepare` stays readable); `absolute`: the
    file outside every root that crafted manifests name (the campaign names a sentinel it watches)."""
    tmp = Path(p["tmp"])
    (tmp / "nosplit.toml").write_text(TINY_TOML.replace('split = "seen"', 'split = "kitchen"'))
    import trimesh

    trimesh.creation.box((0.05, 0.04, 0.03)).export(tmp / "box.obj")
    trust_inputs(p, absolute)


def _craft_manifest(lib: Path, visual: str) -> None:
    m = json.loads((lib / "manifest.json").read_text())
    for o in m["objects"]:
        o["visual_mesh"] = visual
    (lib / "manifest.json").write_text(json.dumps(m))


def trust_inputs(p: dict[str, str], absolute: str = "/etc/passwd") -> None:
    """Crafted files that name paths outside their folder, files that differ from their manifest, config
    files no parser should choke on, and settings beyond their ranges."""
    tmp = Path(p["tmp"])
    p["abs_target"] = absolute
    (tmp / "outside").mkdir(exist_ok=True)
    (tmp / "outside" / "secret.txt").write_text("a file outside every root\n")
    # Libraries whose manifest names a file outside the library, and one whose mesh is a symlink out.
    for key, visual in (("lib_abs", absolute), ("lib_up", "../outside/secret.txt")):
        shutil.copytree(REPO_LIBRARY, tmp / key)
        _craft_manifest(tmp / key, visual)
        p[key] = str(tmp / key)
    shutil.copytree(REPO_LIBRARY, tmp / "lib_link")
    m = json.loads((tmp / "lib_link" / "manifest.json").read_text())
    victim = tmp / "lib_link" / m["objects"][0]["visual_mesh"]
    victim.unlink()
    victim.symlink_to(absolute)
    p["lib_link"] = str(tmp / "lib_link")
    # A labelled dataset shipped with its own library, the library's manifest then crafted: label and
    # export must not read (or copy) /etc/passwd.
    ship = tmp / "shipped"
    shutil.copytree(REPO_LIBRARY, ship / "lib")
    r = run_cli("scenes", "--family", p["cfg"], "--count", "1", "--out", ship / "ds", "--library", ship / "lib",
                "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_cli("label", ship / "ds", "--physics-budget", "0", "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    _craft_manifest(ship / "lib", absolute)
    p["shipped"] = str(ship / "ds")
    # Scene shards and label records that differ from what their manifests say.
    s1 = "scenes/scene_00000"
    edited = tmp / "edited-scene"
    shutil.copytree(p["scenes"], edited)
    sj = edited / s1 / "scene.json"
    sj.chmod(0o644)
    sj.write_text(sj.read_text().replace('"name": "', '"name": "X', 1))
    p["edited_scene"] = str(edited)
    p["trunc_shard"] = str(_truncate(Path(p["scenes"]), tmp / "t-shard", f"{s1}/shard.json", keep=40))
    garbage = tmp / "garbage-labels"
    shutil.copytree(p["synth"], garbage)
    (garbage / s1 / "labels.json").chmod(0o644)
    (garbage / s1 / "labels.json").write_text('{"garbage": [1, 2')
    p["garbage_labels"] = str(garbage)
    # Config files: not UTF-8, nested 50 000 deep, a scene family that is binary, a count that is 2^63-1.
    (tmp / "binary.toml").write_bytes(b"\xff\xfe\x00\x01 count = 1\n")
    (tmp / "deep.toml").write_text("count = " + "[" * 50_000 + "]" * 50_000 + "\n")
    (tmp / "huge-count.toml").write_text("count = 9223372036854775807\n")
    p.update(binary=str(tmp / "binary.toml"), deep=str(tmp / "deep.toml"), huge_count=str(tmp / "huge-count.toml"))
    # Grasp files of a record dtype and of complex numbers.
    rec = np.zeros(3, dtype=[("score", "f8"), ("width", "f8")])
    np.save(tmp / "structured.npy", rec)
    np.save(tmp / "complex.npy", np.load(p["g_ok"]).astype(np.complex128))
    p.update(g_struct=str(tmp / "structured.npy"), g_complex=str(tmp / "complex.npy"))
    # A URDF whose joints form a cycle.
    urdf = tmp / "cyclic" / "loop.urdf"
    urdf.parent.mkdir()
    urdf.write_text('<robot name="loop">'
                    '<link name="a"><collision><geometry><box size="0.05 0.04 0.03"/></geometry></collision></link>'
                    '<link name="b"><collision><geometry><box size="0.02 0.02 0.02"/></geometry></collision></link>'
                    '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
                    '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>')
    p["cyclic"] = str(urdf)
    # graspnet-baseline dumps against a crafted export folder.
    for key, meta, poses in (
        ("exp_trunc", None, (1, 4, 4)),
        ("exp_nokeys", {"layout": {}}, (1, 4, 4)),
        ("exp_escape", {"scenes": {"scene_0000": {"dataset": p["scenes"], "scene_id": "../../../../outside"}}},
         (1, 4, 4)),
        ("exp_shape", {"scenes": {"scene_0000": {"dataset": p["scenes"], "scene_id": 0}}}, (3, 3)),
        ("exp_ok", {"scenes": {"scene_0000": {"dataset": p["scenes"], "scene_id": 0}}}, (1, 4, 4)),
    ):
        exp = tmp / key
        cam = exp / "scenes" / "scene_0000" / "realsense"
        cam.mkdir(parents=True)
        np.save(cam / "camera_poses.npy", np.broadcast_to(np.eye(4)[: poses[-2], : poses[-1]], poses).copy())
        np.save(cam / "cam0_wrt_table.npy", np.eye(4))
        text = json.dumps(meta) if meta is not None else '{"scenes": {"scene_0000": {"data'
        (exp / "simgrasp_export.json").write_text(text)
        p[key] = str(exp)
    dump = tmp / "dump" / "scene_0000" / "realsense"
    dump.mkdir(parents=True)
    shutil.copy(p["g_ok"], dump / "0000.npy")
    p["dump"] = str(tmp / "dump")
    bad_dump = tmp / "dump-abc" / "scene_0000" / "realsense"
    bad_dump.mkdir(parents=True)
    shutil.copy(p["g_ok"], bad_dump / "abc.npy")
    p["dump_abc"] = str(tmp / "dump-abc")


def argv(case: Case, p: dict[str, str]) -> list[str]:
    return [a.format(**p) for a in case.argv]


def needles(case: Case, p: dict[str, str]) -> list[str]:
    return [n.format(**p) for n in case.needles]
