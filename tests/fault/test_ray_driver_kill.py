"""A distributed run stops writing when its driver dies: `simgrasp scenes --backend ray` is SIGKILLed
(its whole process group) while its tasks are running on a local Ray instance, whose workers live in
process groups of their own; after the kill no file or folder of the dataset is created, renamed into
place or changed. The tasks check, before every write and rename, that the driver still holds the
dataset's lock (`simgrasp.io.lock.check_fences`), and queued tasks stop before they start writing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from faults import TINY_TOML, cli_argv, env

pytest.importorskip("ray")
pytestmark = pytest.mark.xdist_group("ray")


def _snapshot(root: Path) -> dict[str, int | None]:
    """{path: mtime} of every file under `root` (folders: None; removing an entry changes a folder's mtime,
    and removing is no write)."""
    out: dict[str, int | None] = {}
    for p in root.rglob("*"):
        try:
            st = p.lstat()
            out[p.relative_to(root).as_posix()] = None if p.is_dir() else st.st_mtime_ns
        except FileNotFoundError:
            pass  # removed while listing (an aborted task's temporary)
    return out


def _final(rel: str) -> bool:
    return ".tmp-" not in rel


def _kill_driver_mid_run(tmp_path: Path) -> tuple[dict, dict]:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "ds"
    proc = subprocess.Popen(cli_argv("scenes", "--config", cfg, "--count", "40", "--out", out, "--backend", "ray",
                                     "--workers", "2", "--no-progress"),
                            env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            shards = [p for p in (out / "scenes").glob("scene_*") if _final(p.name)] if (out / "scenes").is_dir() else []
            if len(shards) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read()[-2000:]}"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        at_kill = _snapshot(out)
        time.sleep(8)  # the issue saw the orphaned tasks rename shards up to 1.6 s after the kill
        return at_kill, _snapshot(out)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.slow
def test_nothing_is_written_after_the_driver_is_killed(tmp_path):
    at_kill, later = _kill_driver_mid_run(tmp_path)
    assert any(rel.startswith("scenes/scene_") and _final(rel) for rel in at_kill)
    added = sorted(rel for rel in later if rel not in at_kill)
    changed = sorted(rel for rel in later if rel in at_kill and later[rel] != at_kill[rel]
                     and not rel.endswith(".simgrasp.lock"))
    assert added == [] and changed == [], (added, changed)
