"""Every `simgrasp ...` command line written in README.md, docs/*.md and the experiments/*.toml comments
parses with the command line as it is (parse only: nothing runs). A flag renamed without its docs fails here."""

from __future__ import annotations

import pytest
from doc_commands import command_argv, documented

from simgrasp.cli import find_command
from simgrasp.cli.app import UsageError, parse_command

DOCUMENTED = documented()


def test_the_docs_hold_command_lines_of_every_main_command():
    names = {argv[0] for _, _, argv, inline in DOCUMENTED if not inline}
    assert {"demo", "scenes", "label", "generate", "corrupt", "train", "evaluate", "export", "experiment"} <= names
    assert len(DOCUMENTED) > 60


# Inline code in prose often names a command or one flag of it (`simgrasp train --supervision`): those must
# name real flags and valid values, but may leave out what the command requires.
INCOMPLETE = ("Missing from simgrasp", "Missing value for argument")
# Prose also shows a bad value on purpose (`simgrasp train DS --out R robust --gamma inf`): its flags parse, and
# the config's own check, which runs while the line is parsed, rejects the value (UsageError.bad_value).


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
        if inline and (any(m in str(exc) for m in INCOMPLETE) or exc.bad_value):
            return
        pytest.fail(f"{where}:{no}: `simgrasp {' '.join(argv)}` does not parse: {exc}")


def test_a_documented_line_with_a_wrong_flag_fails():
    """The check above can fail: a renamed flag in a documented line is caught."""
    argv = command_argv("    simgrasp train data/gen --out runs/r robust --no-augmentation   # comment")
    assert argv == ["train", "data/gen", "--out", "runs/r", "robust", "--no-augmentation"]
    found = find_command(argv)
    assert not isinstance(found, str)
    with pytest.raises(UsageError, match="no-augmentation"):
        parse_command(found[0], found[1], prog="simgrasp train")
