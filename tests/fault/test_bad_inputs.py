"""Every bad input, damaged file and unwritable destination of tests/fault/cases.py ends in one error line
that names it (exit 2, no traceback); unwritable destinations are refused before the work starts."""

from __future__ import annotations

import subprocess

import pytest
from cases import CASES, argv, extra_inputs, needles, prepare, unmount
from faults import check_one_line_error, run_cli


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad-inputs")
    p = prepare(tmp)
    extra_inputs(p)
    yield p
    for key in ("ro", "full"):
        if p[key]:
            unmount(tmp / key)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_clean_line(inputs, case):
    if case.needs and not inputs[case.needs]:
        pytest.skip(f"no {case.needs} mount here (needs root and mount)")
    proc = run_cli(*argv(case, inputs), timeout=600)
    check_one_line_error(proc, *needles(case, inputs))


FAST = (
    "trial: all-zero rotation",
    "trial: a text file as grasps",
    "train: unknown loss parameter",
    "stats: missing folder",
    "stats: truncated labels.npz",
    "render: --out under /proc",
    "evaluate: checkpoint with a pickled payload",
    "assets import: --out is a file",
)


def test_core_bad_inputs(inputs, capsys):
    """The default suite's share: one case of each kind, through the same `main` in this process (the
    slow test runs every case as its own process)."""
    from simgrasp.cli import main

    by_name = {c.name: c for c in CASES}
    for name in FAST:
        case = by_name[name]
        rc = main(argv(case, inputs))
        out, err = capsys.readouterr()
        proc = subprocess.CompletedProcess(argv(case, inputs), rc, out, err)
        check_one_line_error(proc, *needles(case, inputs))
        assert "this checkpoint ran code" not in out + err


def test_unwritable_destination_is_found_before_the_work(inputs):
    """trial and render used to simulate or render first and fail at the end."""
    proc = run_cli(
        "trial",
        inputs["scenes"],
        "--scene",
        "0",
        "--grasps",
        inputs["g_ok"],
        "--score",
        "--out",
        "/proc/simgrasp/t.npz",
        timeout=600,
    )
    check_one_line_error(proc, "/proc")
    assert "outcome" not in proc.stdout  # no trial ran
