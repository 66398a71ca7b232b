"""Fault-injection campaign: the figures of docs/reliability.md, as JSON on stdout.

    python scripts/fault_campaign.py [--kills 6] [--out campaign.json]

Every fault is injected into a real command in a real subprocess (helpers: tests/fault/faults.py):

* crash points: each two-step write is killed at each of its crash points (SIMGRASP_CRASH_AT makes the
  process `os._exit(86)` there), then the same command is rerun; survived = the rerun exits 0 and the
  output is byte-identical to an uninterrupted run's (bytes lost: reference bytes missing or different);
* random kills: SIGKILL to the process group of scenes (2 workers), labels, corrupt and train at random
  times, then a rerun to completion, compared byte for byte (train: weights and metrics);
* two writers: a second `scenes` on a folder the first is writing, at several start offsets;
* driver kills: a Ray-backed `scenes` run's process group SIGKILLed with tasks in flight; files created or
  changed in the dataset afterwards (by its orphaned Ray workers) are counted;
* bad inputs: every case of tests/fault/cases.py, classified clean (one error line, exit 2), traceback,
  internal error (exit 70), wrong exit 0 or other; the crafted-path cases again under strace, counting
  every open of a file outside the roots their inputs name.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fault"))
sys.path.insert(0, str(ROOT / "tests" / "unit" / "labels"))

import numpy as np
from faults import (
    CRASH_EXIT,
    TINY_TOML,
    bytes_lost,
    classify,
    cli_argv,
    env,
    kill_randomly,
    run_cli,
    run_py,
    temporaries,
    tree_bytes,
)


def _record(
    rows: list, writer: str, point: str, rc_crash: int, rc_rerun: int, ref: dict, got: dict, leftovers: list
) -> None:
    lost = bytes_lost(ref, got)
    rows.append(
        {
            "writer": writer,
            "point": point,
            "crashed": rc_crash == CRASH_EXIT,
            "rerun_rc": rc_rerun,
            "bytes_lost": lost,
            "temporaries_left": len(leftovers),
            "survived": rc_crash == CRASH_EXIT and rc_rerun == 0 and lost == 0 and not leftovers,
        }
    )


def crash_scenes(tmp: Path, rows: list) -> None:
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY_TOML)
    args = ("scenes", "--family", cfg, "--count", "3", "--no-progress", "--out")
    ref_dir = tmp / "scenes-ref"
    assert run_cli(*args, ref_dir).returncode == 0
    ref = tree_bytes(ref_dir)
    points = [f"directory:before-replace@{k}" for k in (1, 2, 3)] + [
        f"file:before-rename@{k}" for k in (1, 2, 4, 8)
    ]
    for i, point in enumerate(points):
        out = tmp / f"scenes-{i}"
        c = run_cli(*args, out, crash=point)
        r = run_cli(*args, out)
        _record(rows, "scenes", point, c.returncode, r.returncode, ref, tree_bytes(out), temporaries(out))
    # A damaged shard (a truncated clouds.npz) found and redone by the resume.
    out = tmp / "scenes-damaged"
    shutil.copytree(ref_dir, out)
    p = out / "scenes" / "scene_00001" / "clouds.npz"
    p.write_bytes(p.read_bytes()[:100])
    r = run_cli(*args, out)
    _record(
        rows,
        "scenes",
        "truncated clouds.npz, then resume",
        CRASH_EXIT,
        r.returncode,
        ref,
        tree_bytes(out),
        temporaries(out),
    )


LABELS = textwrap.dedent("""
    import sys
    sys.path.insert(0, {helpers!r})
    from label_helpers import label_dataset, tiny_config
    label_dataset({root!r}, tiny_config({cache!r}, budget={budget}), overwrite=True)
""")


def _labels(root: Path, cache: Path, budget: int, crash: str | None = None) -> subprocess.CompletedProcess:
    code = LABELS.format(
        helpers=str(ROOT / "tests" / "unit" / "labels"), root=str(root), cache=str(cache), budget=budget
    )
    return run_py(code, crash=crash, timeout=1800)


def crash_labels(tmp: Path, rows: list) -> None:
    from label_helpers import make_cube_library, make_scenes_dataset

    lib = make_cube_library(tmp / "cube-lib")
    cache = tmp / "label-cache"
    a = make_scenes_dataset(tmp / "labels-a", lib, 3)
    assert _labels(a, cache, 10).returncode == 0
    ref_dir = make_scenes_dataset(tmp / "labels-ref", lib, 3)
    assert _labels(ref_dir, cache, 4).returncode == 0
    ref = tree_bytes(ref_dir)
    for i, point in enumerate(
        [
            "labels:json-written@1",
            "labels:json-written@2",
            "labels:json-written@3",
            "file:before-rename@2",
            "file:before-rename@3",
            "file:before-rename@6",
        ]
    ):
        out = tmp / f"labels-{i}"
        shutil.copytree(a, out)  # relabel with --overwrite: the stale-label case
        c = _labels(out, cache, 4, crash=point)
        r = _labels(out, cache, 4)
        _record(
            rows,
            "labels --overwrite",
            point,
            c.returncode,
            r.returncode,
            ref,
            tree_bytes(out),
            temporaries(out),
        )


def _box(path: Path, extents) -> Path:
    import trimesh

    trimesh.creation.box(extents).export(path)
    return path


def crash_import(tmp: Path, rows: list) -> None:
    src = tmp / "crate.obj"
    ref_dir = tmp / "import-ref"
    _box(src, (0.06, 0.04, 0.03))
    assert run_cli("assets", "import", src, "--out", ref_dir).returncode == 0
    first = tmp / "import-first"
    shutil.copytree(ref_dir, first)
    _box(src, (0.08, 0.05, 0.03))
    assert run_cli("assets", "import", src, "--out", ref_dir).returncode == 0
    ref = tree_bytes(ref_dir)
    points = [
        ("replace:exchanged", None),
        ("replace:backup-kept", None),
        ("import:installed", None),
        ("replace:moved-aside", "1"),
        ("replace:installed", "1"),
        ("file:before-rename@1", None),
    ]
    for i, (point, no_exchange) in enumerate(points):
        out = tmp / f"import-{i}"
        shutil.copytree(first, out)
        extra = {"SIMGRASP_NO_RENAME_EXCHANGE": no_exchange} if no_exchange else None
        c = run_cli("assets", "import", src, "--out", out, crash=point, extra_env=extra)
        r = run_cli("assets", "import", src, "--out", out)
        _record(
            rows,
            "assets import (re-import)",
            point + (" (no exchange)" if no_exchange else ""),
            c.returncode,
            r.returncode,
            ref,
            tree_bytes(out),
            temporaries(out),
        )


def crash_corrupt(tmp: Path, rows: list) -> None:
    from simgrasp.data.synthetic import write_synthetic_dataset

    base = tmp / "corrupt-base"
    write_synthetic_dataset(base, n_scenes=2, n_views=1, grasp_points=30)
    assert run_cli("corrupt", base, "--name", "m", "missing", "--kappa", "0.3").returncode == 0
    ref_dir = tmp / "corrupt-ref"
    shutil.copytree(base, ref_dir)
    assert run_cli("corrupt", ref_dir, "--name", "m", "missing", "--kappa", "0.6", "--force").returncode == 0
    ref = tree_bytes(ref_dir)
    points = [
        ("directory:before-replace", None),
        ("replace:exchanged", None),
        ("file:before-rename@1", None),
        ("file:before-rename@3", None),
        ("replace:moved-aside", "1"),
        ("replace:installed", "1"),
    ]
    for i, (point, no_exchange) in enumerate(points):
        out = tmp / f"corrupt-{i}"
        shutil.copytree(base, out)
        extra = {"SIMGRASP_NO_RENAME_EXCHANGE": no_exchange} if no_exchange else None
        c = run_cli(
            "corrupt", out, "--name", "m", "missing", "--kappa", "0.6", "--force", crash=point, extra_env=extra
        )
        r = run_cli("corrupt", out, "--name", "m", "missing", "--kappa", "0.6", "--force")
        _record(
            rows,
            "corrupt --force",
            point + (" (no exchange)" if no_exchange else ""),
            c.returncode,
            r.returncode,
            ref,
            tree_bytes(out),
            temporaries(out),
        )


TRAIN = textwrap.dedent("""
    import sys, torch
    torch.set_num_threads(1)
    sys.path.insert(0, {tests!r})
    from test_train import FAST
    from simgrasp.losses.spec import RobustTeacher
    from simgrasp.train import TrainConfig, fit
    cfg = TrainConfig(loss=RobustTeacher(), epochs=3, **FAST)
    fit({data!r}, cfg, {out!r}, resume=True, progress=False)
""")


def _train_state(run: Path) -> dict[str, bytes]:
    """The run's data: weights, optimizer, teacher, history (not wall times) as comparable bytes."""
    import io

    import torch

    from simgrasp.train import load_checkpoint

    doc = load_checkpoint(run)
    out = {}
    for part in ("model", "teacher", "optimizer"):
        buf = io.BytesIO()
        torch.save(doc[part], buf)
        out[part] = buf.getvalue()
    hist = [{k: v for k, v in r.items() if k != "seconds" and not k.endswith("_s")} for r in doc["history"]]
    out["history"] = json.dumps(hist, sort_keys=True).encode()
    return out


def crash_train(tmp: Path, rows: list) -> None:
    from simgrasp.data.synthetic import write_synthetic_dataset

    data = write_synthetic_dataset(tmp / "train-data", n_scenes=2, n_views=2, grasp_points=80)
    tests = str(ROOT / "tests" / "unit" / "train")

    def go(out: Path, crash: str | None = None) -> subprocess.CompletedProcess:
        return run_py(TRAIN.format(tests=tests, data=str(data), out=str(out)), crash=crash, timeout=1800)

    assert go(tmp / "train-ref").returncode == 0
    ref = _train_state(tmp / "train-ref")
    for i, point in enumerate(["file:before-rename@1", "file:before-rename@4", "file:before-rename@6"]):
        out = tmp / f"train-{i}"
        c = go(out, point)
        r = go(out)
        _record(
            rows,
            "train (checkpoint, metrics)",
            point,
            c.returncode,
            r.returncode,
            ref,
            _train_state(out),
            temporaries(out),
        )


def random_kills(tmp: Path, kills: int) -> list[dict]:
    from label_helpers import make_cube_library, make_scenes_dataset

    from simgrasp.data.synthetic import write_synthetic_dataset

    rng = np.random.default_rng(17)
    rows = []

    def one(stage: str, argv: list[str], ref: dict, out: Path, max_delay: float, state=tree_bytes) -> None:
        rec = kill_randomly(argv, rng, max_delay=max_delay, kills=kills)
        got = state(out)
        rows.append(
            {
                "stage": stage,
                "kills": rec.kills,
                "completed": rec.completed,
                "bytes_lost": bytes_lost(ref, got),
                "temporaries_left": len(temporaries(out)),
            }
        )

    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY_TOML)
    args = ("scenes", "--family", cfg, "--count", "8", "--workers", "2", "--no-progress", "--out")
    assert run_cli(*args, tmp / "k-scenes-ref").returncode == 0
    one(
        "scenes (2 workers)",
        cli_argv(*args, tmp / "k-scenes"),
        tree_bytes(tmp / "k-scenes-ref"),
        tmp / "k-scenes",
        8.0,
    )

    lib = make_cube_library(tmp / "k-lib")
    cache = tmp / "k-cache"
    ref_l = make_scenes_dataset(tmp / "k-labels-ref", lib, 4)
    assert _labels(ref_l, cache, 10).returncode == 0
    out_l = make_scenes_dataset(tmp / "k-labels", lib, 4)
    code = LABELS.format(
        helpers=str(ROOT / "tests" / "unit" / "labels"), root=str(out_l), cache=str(cache), budget=10
    )
    one("labels", [sys.executable, "-c", code], tree_bytes(ref_l), out_l, 6.0)

    ref_c = write_synthetic_dataset(tmp / "k-corrupt-ref", n_scenes=3, n_views=1, grasp_points=60)
    out_c = write_synthetic_dataset(tmp / "k-corrupt", n_scenes=3, n_views=1, grasp_points=60)
    cargs = ("--name", "noisy", "noisy", "--kappa", "0.5", "--factor", "0.5", "--force")
    assert run_cli("corrupt", ref_c, *cargs).returncode == 0
    one("corrupt", cli_argv("corrupt", out_c, *cargs), tree_bytes(ref_c), out_c, 3.0)

    data = write_synthetic_dataset(tmp / "k-train-data", n_scenes=2, n_views=2, grasp_points=80)
    tests = str(ROOT / "tests" / "unit" / "train")
    assert (
        run_py(
            TRAIN.format(tests=tests, data=str(data), out=str(tmp / "k-train-ref")), timeout=1800
        ).returncode
        == 0
    )
    one(
        "train",
        [sys.executable, "-c", TRAIN.format(tests=tests, data=str(data), out=str(tmp / "k-train"))],
        _train_state(tmp / "k-train-ref"),
        tmp / "k-train",
        20.0,
        state=_train_state,
    )
    return rows


def two_writers(tmp: Path, offsets=(0.5, 2.0, 5.0)) -> list[dict]:
    cfg = tmp / "tiny.toml"
    cfg.write_text(TINY_TOML)
    args = ("scenes", "--family", cfg, "--count", "6", "--no-progress", "--out")
    ref = tmp / "w-ref"
    assert run_cli(*args, ref).returncode == 0
    rows = []
    for i, off in enumerate(offsets):
        out = tmp / f"w-{i}"
        first = subprocess.Popen(
            cli_argv(*args, out), env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        time.sleep(off)
        second = run_cli(*args, out)
        first.communicate(timeout=1800)
        ok = run_cli(*args, out).returncode == 0  # a rerun after both: complete
        rows.append(
            {
                "offset_s": off,
                "first_rc": first.returncode,
                "second_rc": second.returncode,
                "second": classify(second),
                "names_pid": f"PID {first.pid}" in second.stderr,
                "bytes_lost": bytes_lost(tree_bytes(ref), tree_bytes(out)) if ok else None,
            }
        )
    return rows


def bad_inputs(tmp: Path) -> dict:
    from cases import CASES, argv, extra_inputs, needles, prepare, unmount

    p = prepare(tmp / "bad")
    sentinel = tmp / "bad" / "outside" / "abs-secret.txt"  # what crafted manifests name; nothing may open it
    sentinel.parent.mkdir(parents=True, exist_ok=True)
    sentinel.write_text("a file outside every root\n")
    extra_inputs(p, absolute=str(sentinel))
    counts = {
        "tried": 0,
        "clean": 0,
        "traceback": 0,
        "internal": 0,
        "other": 0,
        "ok": 0,
        "skipped": 0,
        "missing_needle": 0,
    }
    failures = []
    try:
        for case in CASES:
            if case.needs and not p[case.needs]:
                counts["skipped"] += 1
                continue
            proc = run_cli(*argv(case, p), timeout=1800)
            kind = classify(proc)
            if case.exit == 1:  # a batch item rejected: its reason in the report, exit 1
                ok = proc.returncode == 1 and "Traceback" not in proc.stderr and any(
                    all(n in ln for n in needles(case, p)) for ln in proc.stdout.splitlines())
                kind = "clean" if ok else kind
            counts["tried"] += 1
            counts[kind] += 1
            if kind == "clean" and case.exit == 2 and not all(n in proc.stderr for n in needles(case, p)):
                counts["missing_needle"] += 1
                kind = "missing_needle"
            if kind != "clean":
                failures.append({"case": case.name, "kind": kind, "stderr": proc.stderr[-400:]})
        outside = outside_accesses(p, CASES, argv)
    finally:
        for key in ("ro", "full"):
            if p[key]:
                unmount(Path(p[key]))
    return {"counts": counts, "failures": failures, "outside": outside}


OUTSIDE_CASES = ("scenes: library names /etc/passwd", "scenes: library names ../outside",
                 "scenes: library mesh is a symlink out", "label: shipped library names /etc/passwd",
                 "export graspnet1b: shipped library names /etc/passwd",
                 "graspnet1b-dump: scene_id ../../../../outside", "assets import: --split ../evil")


def outside_accesses(p: dict, cases, argv) -> dict:
    """The crafted-path cases again under `strace -f`: every open of a file outside the roots their inputs
    name (the sentinel files under OUTSIDE, the export's copy target), and any file the run left outside
    its output. Without strace: skipped."""
    if shutil.which("strace") is None:
        return {"skipped": "no strace here"}
    outside = Path(p["tmp"]) / "outside"
    before = sorted(q.name for q in outside.iterdir())
    opened, rows = 0, []
    by_name = {c.name: c for c in cases}
    for name in OUTSIDE_CASES:
        log = Path(p["tmp"]) / "strace.log"
        subprocess.run(["strace", "-f", "-qq", "-e", "trace=open,openat,creat,rename,renameat,renameat2,mkdir",
                        "-o", str(log), *cli_argv(*argv(by_name[name], p))], env=env(), capture_output=True,
                       text=True, check=False, timeout=900)
        hits = [ln for ln in log.read_text(errors="replace").splitlines()
                if str(outside) in ln and "ENOENT" not in ln]
        opened += len(hits)
        rows.append({"case": name, "syscalls_outside": len(hits), "examples": hits[:3]})
    after = sorted(q.name for q in outside.iterdir())
    copied = [str(q) for q in Path(p["tmp"]).rglob("*") if q.is_file() and not q.is_symlink()
              and q.stat().st_size == len(b"a file outside every root\n") and q.parent != outside
              and q.read_bytes() == b"a file outside every root\n"]
    return {"cases": rows, "syscalls_outside": opened, "created_outside": sorted(set(after) - set(before)),
            "copies_of_outside_files": copied, "evil_split_folder": (Path(p["tmp"]) / "evil").exists()}


def driver_kills(tmp: Path, trials: int = 3) -> list[dict]:
    """A Ray-backed `scenes` run's driver SIGKILLed with tasks in flight: what is written afterwards."""
    from faults import kill_ray_driver_mid_run

    rows = []
    for k in range(trials):
        r = kill_ray_driver_mid_run(tmp / f"driver-{k}")
        rows.append({**r, "written_after_kill": len(r["added_after_kill"]) + len(r["changed_after_kill"])})
    return rows


def totals(doc: dict) -> dict:
    crash, kills, writers = (
        doc.get("crash_points", []),
        doc.get("random_kills", []),
        doc.get("two_writers", []),
    )
    bad = doc.get("bad_inputs", {}).get("counts", {})
    return {
        "faults_injected": len(crash) + sum(r["kills"] for r in kills) + len(writers),
        "survived": sum(r["survived"] for r in crash)
        + sum(r["kills"] for r in kills if r["bytes_lost"] == 0 and not r["temporaries_left"])
        + sum(1 for w in writers if w["second"] == "clean" and w["bytes_lost"] == 0),
        "bytes_lost": sum(r["bytes_lost"] for r in crash)
        + sum(r["bytes_lost"] for r in kills)
        + sum(w["bytes_lost"] or 0 for w in writers),
        "bad_inputs_tried": bad.get("tried", 0),
        "clean_errors": bad.get("clean", 0),
        "tracebacks": bad.get("traceback", 0),
        "internal_errors": bad.get("internal", 0),
        "wrong_exit_0": bad.get("ok", 0),
        "syscalls_outside_a_root": doc.get("bad_inputs", {}).get("outside", {}).get("syscalls_outside"),
        "driver_kills": len(doc.get("driver_kills", [])),
        "written_after_driver_kill": sum(r["written_after_kill"] for r in doc.get("driver_kills", [])),
    }


PHASES = ("crash", "kills", "writers", "driver", "bad")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kills", type=int, default=6, help="random kills per stage (default 6)")
    ap.add_argument(
        "--only", default=",".join(PHASES), help=f"comma-separated phases of {PHASES} (default all)"
    )
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here (after every phase)")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    args = ap.parse_args()
    phases = [p for p in args.only.split(",") if p]
    tmp = Path(tempfile.mkdtemp(prefix="simgrasp-faults-"))
    t0 = time.time()
    doc: dict = {}

    def save() -> None:
        doc["totals"] = totals(doc)
        doc["wall_s"] = round(time.time() - t0, 1)
        if args.out:
            args.out.write_text(json.dumps(doc, indent=2) + "\n")

    try:
        if "crash" in phases:
            doc["crash_points"] = []
            for fn in (crash_scenes, crash_labels, crash_import, crash_corrupt, crash_train):
                fn(tmp, doc["crash_points"])
                save()
        if "kills" in phases:
            doc["random_kills"] = random_kills(tmp, args.kills)
            save()
        if "writers" in phases:
            doc["two_writers"] = two_writers(tmp)
            save()
        if "driver" in phases:
            doc["driver_kills"] = driver_kills(tmp)
            save()
        if "bad" in phases:
            doc["bad_inputs"] = bad_inputs(tmp)
            save()
    finally:
        save()
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
