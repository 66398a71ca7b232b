"""Fault-injection helpers shared by tests/fault and scripts/fault_campaign.py.

Real commands in real subprocesses: `run_cli` runs `simgrasp ...` (optionally with a crash point armed
through SIMGRASP_CRASH_AT, which makes the process `os._exit(86)` there), `run_py` runs a Python
snippet, `kill_randomly` SIGKILLs a command's whole process group after a random delay. `tree_bytes`
and `temporaries` compare folders and find leftovers. `check_one_line_error` is the contract of the
command line's error path: a non-zero exit that is not an internal error, no traceback, exactly one
`simgrasp ...: error:` line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CRASH_EXIT = 86
LOCK_NAMES = (".simgrasp.lock",)

# A scene family small enough for subprocess tests: 2-3 built-in objects, one 64x48 view.
TINY_TOML = """
family = "pile"
split = "seen"
n_objects = [2, 3]
unique_objects = true
max_attempts = 6
[views]
count = 1
[camera]
width = 64
height = 48
fx = 60.0
fy = 60.0
cx = 32.0
cy = 24.0
"""


def env(**extra: str | None) -> dict[str, str]:
    """The environment of a child: this checkout first on the path, headless GL, no crash point armed."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e.setdefault("MUJOCO_GL", "egl")
    e["OMP_WAIT_POLICY"] = "PASSIVE"
    e.pop("SIMGRASP_CRASH_AT", None)
    e.pop("SIMGRASP_DEBUG", None)
    for k, v in extra.items():
        if v is None:
            e.pop(k, None)
        else:
            e[k] = v
    return e


CLI = "import sys; from simgrasp.cli import main; sys.exit(main())"


def cli_argv(*args: str | Path) -> list[str]:
    return [sys.executable, "-c", CLI, *map(str, args)]


def run_argv(
    argv: list[str], crash: str | None = None, timeout: float = 600, extra_env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """`argv` in a child process (crash point `crash` armed); stdout/stderr captured as text."""
    return subprocess.run(
        argv,
        env=env(SIMGRASP_CRASH_AT=crash, **(extra_env or {})),
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
        check=False,
    )


def run_cli(*args: str | Path, **kw) -> subprocess.CompletedProcess:
    """`simgrasp ARGS` in a child process (keywords: see `run_argv`)."""
    return run_argv(cli_argv(*args), **kw)


def run_py(code: str, **kw) -> subprocess.CompletedProcess:
    """A Python snippet in a child process (keywords: see `run_argv`)."""
    return run_argv([sys.executable, "-c", code], **kw)


def start(argv: list[str], extra_env: dict[str, str] | None = None) -> subprocess.Popen:
    """A child in its own session (so a kill reaches its workers too)."""
    return subprocess.Popen(
        argv,
        env=env(**(extra_env or {})),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        cwd=REPO,
    )


def kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


@dataclass
class KillRun:
    """How one command ended under random kills: kills delivered, whether a run completed."""

    kills: int = 0
    completed: bool = False
    last_rc: int | None = None


def kill_randomly(
    argv: list[str],
    rng,
    max_delay: float,
    kills: int,
    timeout: float = 900,
    extra_env: dict[str, str] | None = None,
) -> KillRun:
    """Run `argv` repeatedly, SIGKILLing its process group after a random delay in (0.2, max_delay) s
    up to `kills` times, then once to completion; returns the record."""
    rec = KillRun()
    for _ in range(kills):
        proc = start(argv, extra_env)
        delay = float(rng.uniform(0.2, max_delay))
        t0 = time.time()
        while time.time() - t0 < delay and proc.poll() is None:
            time.sleep(0.02)
        if proc.poll() is None:
            kill_group(proc)
            rec.kills += 1
        else:
            proc.wait()
    done = subprocess.run(
        argv,
        env=env(**(extra_env or {})),
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
        check=False,
    )
    rec.last_rc = done.returncode
    rec.completed = done.returncode == 0
    if not rec.completed:
        raise AssertionError(f"final run failed ({done.returncode}): {done.stderr[-3000:]}")
    return rec


def tree_bytes(root: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every file under `root` (lock files excluded: they are not data)."""
    root = Path(root)
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in LOCK_NAMES and not p.name.endswith(".simgrasp.lock")
    }


def temporaries(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in Path(root).rglob("*") if ".tmp-" in p.name)


def bytes_lost(reference: dict[str, bytes], got: dict[str, bytes]) -> int:
    """Bytes of the reference that are missing or different in `got` (0: nothing lost or stale)."""
    return sum(len(v) for k, v in reference.items() if got.get(k) != v) + sum(
        len(v) for k, v in got.items() if k not in reference
    )


def error_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ": error:" in ln and ln.startswith("simgrasp")]


def check_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """Assert the error contract; returns the error line."""
    err = proc.stderr
    assert proc.returncode not in (0, 70), (proc.returncode, err[-2000:])
    assert "Traceback" not in err, err[-3000:]
    lines = error_lines(err)
    assert len(lines) == 1, err[-2000:]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def classify(proc: subprocess.CompletedProcess) -> str:
    """ "clean" (one-line error, exit 2), "traceback", "internal" (exit 70), "ok" (exit 0) or "other"."""
    if "Traceback" in proc.stderr:
        return "traceback"
    if proc.returncode == 0:
        return "ok"
    if proc.returncode == 70:
        return "internal"
    return "clean" if len(error_lines(proc.stderr)) == 1 else "other"


# --- a distributed run's driver killed -------------------------------------------------------------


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


def kill_ray_driver_mid_run(tmp_path: Path, wait_s: float = 8.0) -> dict:
    """SIGKILL `simgrasp scenes --backend ray --workers 2`'s process group once two shards are in place;
    what was created or changed in the dataset in the `wait_s` after the kill."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "ds"
    proc = subprocess.Popen(cli_argv("scenes", "--family", cfg, "--count", "40", "--out", out, "--backend", "ray",
                                     "--workers", "2", "--no-progress"),
                            env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            shards = ([p for p in (out / "scenes").glob("scene_*") if _final(p.name)]
                      if (out / "scenes").is_dir() else [])
            if len(shards) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read()[-2000:]}"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        at_kill = _snapshot(out)
        time.sleep(wait_s)  # orphaned tasks used to rename shards into place up to 1.6 s after the kill
        later = _snapshot(out)
        return {"shards_at_kill": sum(1 for r in at_kill if r.startswith("scenes/scene_") and "/" not in r[7:]
                                      and _final(r)),
                "added_after_kill": sorted(r for r in later if r not in at_kill),
                "changed_after_kill": sorted(r for r in later if r in at_kill and later[r] != at_kill[r]
                                             and not r.endswith(".simgrasp.lock")),
                "temporaries_left": sorted(r for r in later if not _final(r))}
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
