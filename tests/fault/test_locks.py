"""One exclusive lock per output folder: a second writer is refused at once with the holder's PID, a lock
left by a killed process is taken over, the lock is re-entrant within a process, and a real second
`simgrasp scenes` on the same --out stops in one line while the first finishes untouched."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from faults import env

from simgrasp.core.errors import DestinationError, OutputLockedError
from simgrasp.io.lock import LOCK_NAME, is_locked, lock_file, output_lock


def _holder(out: Path, seconds: float = 60) -> subprocess.Popen:
    code = textwrap.dedent(f"""
        import sys, time
        from simgrasp.io.lock import output_lock
        with output_lock({str(out)!r}):
            print("locked", flush=True)
            time.sleep({seconds})
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], env=env(), stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_second_writer_is_refused_with_the_holders_pid(tmp_path):
    out = tmp_path / "ds"
    proc = _holder(out)
    try:
        assert is_locked(out) == proc.pid
        with pytest.raises(OutputLockedError, match=f"PID {proc.pid}"), output_lock(out):
            pass
    finally:
        proc.kill()
        proc.wait()


def test_lock_of_a_killed_process_is_taken_over(tmp_path):
    out = tmp_path / "ds"
    proc = _holder(out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (out / LOCK_NAME).is_file()  # left behind by the kill
    assert is_locked(out) is None
    with output_lock(out) as lf:
        assert str(os.getpid()) in lf.read_text()
    assert not (out / LOCK_NAME).exists()


def test_reentrant_and_beside(tmp_path):
    out = tmp_path / "run"
    with output_lock(out):
        with output_lock(out):  # generate: the stages take the dataset's lock again
            assert (out / LOCK_NAME).is_file()
        assert (out / LOCK_NAME).is_file()
    assert not (out / LOCK_NAME).exists()
    f = tmp_path / "corruptions" / "noisy"
    with output_lock(f, beside=True) as lf:
        assert lf == lock_file(f, beside=True) and lf.parent == f.parent and not f.exists()


def test_a_file_where_the_folder_should_be(tmp_path):
    (tmp_path / "x").write_text("not a folder")
    with pytest.raises(DestinationError, match="is a file"), output_lock(tmp_path / "x"):
        pass


def test_lock_release_race_never_gives_two_holders(tmp_path):
    """Processes that lock, write a marker, and release in a tight loop: never two inside at once."""
    out = tmp_path / "ds"
    code = textwrap.dedent(f"""
        import os, time
        from pathlib import Path
        from simgrasp.core.errors import OutputLockedError
        from simgrasp.io.lock import output_lock
        inside = Path({str(tmp_path / "inside")!r})
        entered = 0
        t0 = time.time()
        while time.time() - t0 < 3:
            try:
                with output_lock({str(out)!r}):
                    fd = os.open(inside, os.O_CREAT | os.O_EXCL | os.O_WRONLY)  # fails if another is inside
                    os.close(fd)
                    entered += 1
                    os.unlink(inside)
            except OutputLockedError:
                pass
        print(entered)
    """)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code], env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=60) for p in procs]
    for p, (o, e) in zip(procs, outs):
        assert p.returncode == 0, e[-2000:]
    assert sum(int(o.strip()) for o, _ in outs) > 3


@pytest.mark.slow
def test_two_scenes_runs_on_one_folder(tmp_path):
    from faults import TINY_TOML, cli_argv, run_cli, tree_bytes

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "ds"
    first = subprocess.Popen(
        cli_argv("scenes", "--family", cfg, "--count", "6", "--out", out, "--no-progress"),
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.time()
    while not (out / LOCK_NAME).exists() and time.time() - t0 < 120:
        time.sleep(0.05)
    second = run_cli("scenes", "--family", cfg, "--count", "6", "--out", out, "--no-progress", timeout=120)
    _, e = first.communicate(timeout=600)
    assert first.returncode == 0, e[-3000:]
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert f"PID {first.pid}" in second.stderr and "being written by another process" in second.stderr
    ref = tmp_path / "ref"
    assert run_cli("scenes", "--family", cfg, "--count", "6", "--out", ref, "--no-progress").returncode == 0
    assert tree_bytes(out) == tree_bytes(ref)


def test_a_killed_runs_lock_file_is_swept_but_a_live_one_is_kept(tmp_path):
    from simgrasp.io.atomic import remove_temporaries

    out = tmp_path / "lib"
    proc = _holder(out)
    remove_temporaries(out)
    assert (out / LOCK_NAME).is_file()  # held by a live process
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with output_lock(out):
        remove_temporaries(out)  # this process holds it now
        assert (out / LOCK_NAME).is_file()
    proc = _holder(out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    remove_temporaries(out)
    assert not (out / LOCK_NAME).exists()
