"""The trust-boundary helpers on their own: `inside` (a name read from a file stays in its folder), the
lock fence a distributed run's workers check before they write, and `check_range`."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from simgrasp.core.errors import ConfigError, InputError, OutputLockedError, OutputLockLostError
from simgrasp.io.paths import inside, safe_name
from simgrasp.runtime.ranges import check_range, refuse_non_finite


def test_inside_keeps_relative_names_and_refuses_every_way_out(tmp_path):
    root = tmp_path / "lib"
    (root / "a").mkdir(parents=True)
    (root / "a" / "m.obj").write_text("v 0 0 0\n")
    (tmp_path / "secret.txt").write_text("secret\n")
    assert inside(root, "a/m.obj", "manifest") == root / "a" / "m.obj"
    assert inside(root, "a/not-yet.obj", "manifest") == root / "a" / "not-yet.obj"  # need not exist
    (root / "a" / "inner").symlink_to(root / "a" / "m.obj")  # a link that stays inside is fine
    inside(root, "a/inner", "manifest")
    (root / "out").symlink_to(tmp_path / "secret.txt")
    (root / "dirlink").symlink_to(tmp_path)
    for bad, why in (("/etc/passwd", "absolute"), ("../secret.txt", "'..'"), ("a/../../secret.txt", "'..'"),
                     ("out", "symbolic link"), ("dirlink/secret.txt", "symbolic link"), ("", "not a file name"),
                     ("a\0b", "not a file name")):
        with pytest.raises(InputError, match="manifest") as exc:
            inside(root, bad, "manifest")
        assert why in str(exc.value), (bad, str(exc.value))
    with pytest.raises(InputError):
        inside(root, 7, "manifest")  # type: ignore[arg-type]
    assert safe_name("imported", "--split") == "imported"
    for bad in ("../evil", "a/b", "..", ".", ""):
        with pytest.raises(InputError, match="--split"):
            safe_name(bad, "--split")


def test_library_refuses_a_manifest_naming_files_outside_or_unrecorded(tmp_path):
    import shutil

    from simgrasp.assets.library import Library, default_library_dir

    lib = tmp_path / "lib"
    shutil.copytree(default_library_dir(), lib)
    Library.load(lib)
    m = json.loads((lib / "manifest.json").read_text())
    rec = m["objects"][0]
    good = rec["visual_mesh"]
    for bad in ("/etc/passwd", "../outside/x"):
        rec["visual_mesh"] = bad
        (lib / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(InputError, match="manifest.json"):
            Library.load(lib)
    rec["visual_mesh"] = good
    del m["files"][good]  # a file the manifest has no hash of cannot be checked
    (lib / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(Exception, match="records no sha256|does not record"):
        Library.load(lib)


def test_library_path_checks_a_file_against_the_manifest_before_it_is_used(tmp_path):
    import shutil

    from simgrasp.assets.library import Library, default_library_dir
    from simgrasp.core.errors import DamagedFileError

    lib = tmp_path / "lib"
    shutil.copytree(default_library_dir(), lib)
    library = Library.load(lib)
    rel = library.objects[0].collision_mesh
    assert library.path(rel).is_file()
    (lib / rel).write_text("v 0 0 0\n")
    with pytest.raises(DamagedFileError, match="differs from the sha256"):
        Library.load(lib).path(rel)


_HOLDER = """
import sys, time
from simgrasp.io.lock import held_tokens, output_lock
with output_lock(sys.argv[1]):
    print(__import__("json").dumps(held_tokens()), flush=True)
    time.sleep(600)
"""


def test_a_worker_stops_writing_once_its_driver_dies(tmp_path):
    """The fence of `simgrasp.io.lock`: tokens of a driver process (here a child holding the dataset's lock)
    pass while it lives; after its SIGKILL every atomic write of the worker (this process) is refused and
    leaves nothing; a new run's lock (another token) also ends the old run's writes."""
    from simgrasp.io import lock
    from simgrasp.io.atomic import atomic_directory, atomic_write_bytes
    from simgrasp.io.lock import check_fences, install_fences, output_lock

    out = tmp_path / "ds"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    driver = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        tokens = json.loads(driver.stdout.readline())
        assert len(tokens) == 1
        install_fences(tokens)
        atomic_write_bytes(out / "before.bin", b"written while the driver lives")
        with pytest.raises(OutputLockedError), output_lock(out):  # no second run can take the lock meanwhile
            pass
        driver.send_signal(signal.SIGKILL)
        driver.wait()
        with pytest.raises(OutputLockLostError, match="driver died"):
            atomic_write_bytes(out / "after.bin", b"x")
        with pytest.raises(OutputLockLostError), atomic_directory(out / "scene_00000") as tmp:
            (tmp / "f").write_bytes(b"x")
        assert sorted(p.name for p in out.iterdir()) == [".simgrasp.lock", "before.bin"]
        # The next run takes the lock over: another token, still refused.
        with output_lock(out), pytest.raises(OutputLockLostError, match="another run"):
            check_fences()
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
        lock._FENCES.clear()
    check_fences()  # outside a distributed run's worker: nothing to check


def test_check_range_and_non_finite_settings_are_named():
    check_range("--views", 3, 1, 256, integer=True)
    for value, msg in ((0, r"\[1, 256\]"), (257, "256"), (math.nan, "finite"), (math.inf, "finite"),
                       (2.5, "integer"), (True, "integer"), ("3", "integer")):
        with pytest.raises(ConfigError, match="--views"):
            check_range("--views", value, 1, 256, integer=True)
    with pytest.raises(ConfigError, match=r"\(0"):
        check_range("--lr", 0.0, 0.0, 10.0, lo_open=True)
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class Inner:
        radius: tuple[float, float] = (0.5, math.inf)

    @dataclass(frozen=True)
    class Outer:
        lr: float = 1e-3
        inner: Inner = field(default_factory=Inner)

    with pytest.raises(ConfigError, match="--radius"):
        refuse_non_finite(Outer())
    with pytest.raises(ConfigError, match="--lr = nan"):
        refuse_non_finite(Outer(lr=math.nan, inner=Inner((0.5, 0.6))))
    refuse_non_finite(Outer(inner=Inner((0.5, 0.6))))
