"""Every crash point of the atomic writers: a process killed there (os._exit through SIMGRASP_CRASH_AT)
leaves a destination that recovery turns into the old or the new complete version, never a mix, never
nothing, and no temporaries.

Both ways of replacing a directory are covered: the one-step exchange (renameat2) and the two-rename
fallback (SIMGRASP_NO_RENAME_EXCHANGE=1). With keep_backup and the manifest naming the old version (an
import killed before its manifest was rewritten), recovery must bring the old version back.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from faults import CRASH_EXIT, run_py, temporaries

from simgrasp.io.atomic import atomic_write_json, recover_directory, remove_temporaries
from simgrasp.io.hashing import sha256_bytes

FILES = ("a.txt", "sub/b.txt", "c.bin")


def _version(tag: str) -> dict[str, bytes]:
    return {name: f"{tag}:{name}\n".encode() * (1 + len(name)) for name in FILES}


def _write_tree(root: Path, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)


def _read_tree(root: Path) -> dict[str, bytes] | None:
    if not root.is_dir():
        return None
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _replace_script(dest: Path, keep_backup: bool) -> str:
    return textwrap.dedent(f"""
        from pathlib import Path
        from simgrasp.io.atomic import atomic_directory
        new = {_version("new")!r}
        with atomic_directory(Path({str(dest)!r}), keep_backup={keep_backup}) as d:
            for name, data in new.items():
                (d / name).parent.mkdir(parents=True, exist_ok=True)
                (d / name).write_bytes(data)
    """)


EXCHANGE_POINTS = ("directory:before-replace", "replace:exchanged", "replace:backup-kept", None)
FALLBACK_POINTS = (
    "directory:before-replace",
    "replace:moved-aside",
    "replace:installed",
    "replace:backup-kept",
    None,
)
CASES = [(p, False) for p in EXCHANGE_POINTS] + [(p, True) for p in FALLBACK_POINTS]


@pytest.mark.parametrize("keep_backup", [False, True])
@pytest.mark.parametrize("point,fallback", CASES)
def test_directory_replace_recovers_at_every_crash_point(tmp_path, point, fallback, keep_backup):
    if point == "replace:backup-kept" and not keep_backup:
        pytest.skip("that point exists only with keep_backup")
    dest = tmp_path / "obj"
    dest.mkdir()
    _write_tree(dest, _version("old"))
    extra = {"SIMGRASP_NO_RENAME_EXCHANGE": "1"} if fallback else None
    proc = run_py(_replace_script(dest, keep_backup), crash=point, extra_env=extra, timeout=120)
    assert proc.returncode == (0 if point is None else CRASH_EXIT), proc.stderr
    # The destination name holds a complete version at once (only the fallback's one gap: moved aside).
    now = _read_tree(dest)
    if point != "replace:moved-aside":
        assert now in (_version("old"), _version("new"))
    # Without a manifest the newest complete version wins.
    plain = tmp_path / "plain"
    import shutil

    shutil.copytree(tmp_path, plain, symlinks=True, ignore=shutil.ignore_patterns("plain"))
    recover_directory(plain / "obj")
    got = _read_tree(plain / "obj")
    new_in_place = point in (None, "replace:exchanged", "replace:installed", "replace:backup-kept")
    assert got == (_version("new") if new_in_place else _version("old"))
    assert temporaries(plain) == []
    # With the manifest naming the old version (an import killed before its manifest), the old one is back
    # wherever a copy of it survives.
    expected = {name: sha256_bytes(data) for name, data in _version("old").items()}
    recover_directory(dest, expected)
    got = _read_tree(dest)
    if keep_backup or not new_in_place:
        assert got == _version("old")
    else:
        assert got in (_version("old"), _version("new"))
    assert temporaries(tmp_path) == []


@pytest.mark.parametrize("point", ["file:before-rename", None])
def test_file_write_leaves_old_or_new(tmp_path, point):
    p = tmp_path / "meta.json"
    atomic_write_json(p, {"v": "old"})
    code = f"from simgrasp.io.atomic import atomic_write_json; atomic_write_json({str(p)!r}, {{'v': 'new'}})"
    proc = run_py(code, crash=point, timeout=60)
    assert proc.returncode == (CRASH_EXIT if point else 0), proc.stderr
    assert ('"new"' in p.read_text()) == (point is None) and p.read_text().endswith("}\n")
    assert remove_temporaries(tmp_path) == (1 if point else 0)
    assert temporaries(tmp_path) == []


def test_missing_destination_with_backup_is_restored_by_the_sweep(tmp_path):
    """The importer's old bug: a sweep deleted NAME.tmp-old while NAME was missing."""
    (tmp_path / "obj.tmp-old").mkdir()
    _write_tree(tmp_path / "obj.tmp-old", _version("old"))
    (tmp_path / "obj.tmp-new-1234").mkdir()  # a half-written new version
    assert remove_temporaries(tmp_path) == 2
    assert _read_tree(tmp_path / "obj") == _version("old") and temporaries(tmp_path) == []
