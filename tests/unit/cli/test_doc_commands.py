"""Every `simgrasp ...` command line written in README.md, docs/*.md and the experiments/*.toml comments
parses with the command line as it is (parse only: nothing runs). A flag renamed without its docs fails here."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from simgrasp.cli import COMMANDS, find_command
from simgrasp.cli.app import UsageError, parse_command

ROOT = Path(__file__).resolve().parents[3]
# A command starts at `simgrasp`, `.venv/bin/simgrasp` or `python -m simgrasp` followed by a command name.
START = re.compile(r"(?:^|[\s;`(])(?:\S*/)?(?:simgrasp|python -m simgrasp) (" + "|".join(COMMANDS) + r")\b")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*$")  # DATASET, N, K1 ...: a value, not a flag


def _lines(path: Path) -> list[tuple[int, str, bool]]:
    """(line number, text, inline) of the command lines of a file: code-block lines and inline code spans."""
    text = path.read_text()
    rows: list[tuple[int, str, bool]] = []
    lines = text.splitlines()
    in_fence = False
    i = 0
    while i < len(lines):
        line, no = lines[i], i + 1
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        block = in_fence or line.startswith("    ") or path.suffix == ".toml"
        while line.rstrip().endswith("\\") and i + 1 < len(lines):  # shell continuation
            i += 1
            line = line.rstrip()[:-1] + " " + lines[i].strip().lstrip("#").strip()
        spans = re.findall(r"`([^`]+)`", line) if not block else [line.lstrip("#").strip()]
        rows += [(no, s, not block) for s in spans if START.search(s)]
        i += 1
    return rows


def _argv(text: str) -> list[str] | None:
    """The argv after `simgrasp` of a documented command; None for a sketch that is not meant to parse
    (`...`, alternatives `a | b`)."""
    m = START.search(text)
    assert m
    rest = text[m.start(1):]
    rest = re.split(r"\s{2,}#|\s#\s", rest)[0]  # trailing comment
    rest = re.sub(r"\[[^\[\]]*\]", " ", rest)  # optional parts: [--workers 2]
    rest = rest.split(";")[0].split(" && ")[0].rstrip("`).,")
    if "..." in rest or "|" in rest or "…" in rest:
        return None
    try:
        argv = shlex.split(rest)
    except ValueError:
        return None
    if "--config-file" in argv:  # the file is the user's: parse the flags without reading it
        k = argv.index("--config-file")
        del argv[k:k + 2]
    out = []
    for k, tok in enumerate(argv):
        prev = argv[k - 1] if k else ""
        out.append("1" if PLACEHOLDER.match(tok) and prev.startswith("--") else tok)
    return out


def _documented() -> list[tuple[str, int, list[str], bool]]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "experiments").glob("*.toml"))]
    found = []
    for path in files:
        for no, text, inline in _lines(path):
            argv = _argv(text)
            if argv is not None:
                found.append((str(path.relative_to(ROOT)), no, argv, inline))
    return found


DOCUMENTED = _documented()


def test_the_docs_hold_command_lines_of_every_main_command():
    names = {argv[0] for _, _, argv, inline in DOCUMENTED if not inline}
    assert {"demo", "scenes", "label", "generate", "corrupt", "train", "evaluate", "export", "experiment"} <= names
    assert len(DOCUMENTED) > 60


# Inline code in prose often names a command or one flag of it (`simgrasp train --supervision`): those must
# name real flags and valid values, but may leave out what the command requires.
INCOMPLETE = ("Missing from simgrasp", "Missing value for argument")


@pytest.mark.parametrize("where,no,argv,inline", DOCUMENTED, ids=[f"{w}:{n}" for w, n, _, _ in DOCUMENTED])
def test_documented_command_line_parses(where, no, argv, inline):
    found = find_command(argv)
    assert not isinstance(found, str), f"{where}:{no}: {found}"
    cmd, rest = found
    try:
        parse_command(cmd, rest, prog=f"simgrasp {cmd.name}")
    except SystemExit as exc:  # a documented `--help`
        assert exc.code == 0 and "--help" in rest, (where, no)
    except UsageError as exc:
        if inline and any(m in str(exc) for m in INCOMPLETE):
            return
        pytest.fail(f"{where}:{no}: `simgrasp {' '.join(argv)}` does not parse: {exc}")


def test_a_documented_line_with_a_wrong_flag_fails():
    """The check above can fail: a renamed flag in a documented line is caught."""
    argv = _argv("    simgrasp train data/gen --loss robust --out runs/r --no-augmentation   # comment")
    assert argv == ["train", "data/gen", "--loss", "robust", "--out", "runs/r", "--no-augmentation"]
    found = find_command(argv)
    assert not isinstance(found, str)
    with pytest.raises(UsageError, match="no-augmentation"):
        parse_command(found[0], found[1], prog="simgrasp train")
