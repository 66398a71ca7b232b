"""The `simgrasp ...` command lines written in README.md, docs/*.md and the experiments/*.toml comments, as
argv lists: parsed by tests/unit/cli/test_doc_commands.py, run by tests/e2e/test_doc_commands_run.py."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from simgrasp.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
# A command starts at `simgrasp`, `.venv/bin/simgrasp` or `python -m simgrasp` followed by a command name.
START = re.compile(r"(?:^|[\s;`(])(?:\S*/)?(?:simgrasp|python -m simgrasp) (" + "|".join(COMMANDS) + r")\b")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*$")  # DATASET, N, K1 ...: a value, not a flag


def command_lines(path: Path) -> list[tuple[int, str, bool]]:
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


def command_argv(text: str, for_parsing: bool = True) -> list[str] | None:
    """The argv after `simgrasp` of a documented command; None for a sketch that is not meant to parse
    (`...`, alternatives `a | b`). `for_parsing`: drop `--config-file FILE` (the user's file) and put "1"
    for a placeholder value (`--out DIR`); otherwise the tokens as written."""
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
    if not for_parsing:
        return argv
    if "--config-file" in argv:  # the file is the user's: parse the flags without reading it
        k = argv.index("--config-file")
        del argv[k:k + 2]
    out = []
    for k, tok in enumerate(argv):
        prev = argv[k - 1] if k else ""
        out.append("1" if PLACEHOLDER.match(tok) and prev.startswith("--") else tok)
    return out


def documented(for_parsing: bool = True) -> list[tuple[str, int, list[str], bool]]:
    """(file, line, argv, inline) of every documented command line, in document order."""
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "experiments").glob("*.toml"))]
    found = []
    for path in files:
        for no, text, inline in command_lines(path):
            argv = command_argv(text, for_parsing)
            if argv is not None:
                found.append((str(path.relative_to(ROOT)), no, argv, inline))
    return found


