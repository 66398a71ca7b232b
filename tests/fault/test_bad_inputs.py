"""Every bad input, damaged file and unwritable destination of tests/fault/cases.py ends in one error line
that names it (exit 2, no traceback); unwritable destinations are refused before the work starts."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from cases import CASES, TRUST_CASES, argv, extra_inputs, needles, prepare, unmount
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
    check_case(proc, case, inputs)


def check_case(proc: subprocess.CompletedProcess, case, inputs) -> None:
    """One clean error line naming the input (exit 2); or, for a batch item it rejects (`case.exit` 1), the
    rejection in the report and exit 1."""
    if case.exit == 1:
        assert proc.returncode == 1 and "Traceback" not in proc.stderr, (proc.returncode, proc.stderr[-2000:])
        line = next((ln for ln in proc.stdout.splitlines() if all(n in ln for n in needles(case, inputs))), None)
        assert line is not None, proc.stdout[-2000:]
        return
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


@pytest.mark.parametrize("case", [c for c in TRUST_CASES if not c.needs],
                         ids=[c.name for c in TRUST_CASES if not c.needs])
def test_trust_boundary_case(inputs, case, capsys):
    """Every crafted path, damaged record, config file and out-of-range setting: refused in one line naming
    it, through the same `main` in this process (the slow test above runs each as its own process)."""
    from simgrasp.cli import main

    rc = main(argv(case, inputs))
    out, err = capsys.readouterr()
    check_case(subprocess.CompletedProcess(argv(case, inputs), rc, out, err), case, inputs)
    assert not (Path(inputs["tmp"]) / "gn1" / "models").exists()  # nothing of /etc/passwd was copied


SUBPROCESS_SHARE = ("scenes: --config-file nested 50000 deep", "train: --config-file not UTF-8",
                    "export graspnet1b: shipped library names /etc/passwd", "label: edited scene.json")


@pytest.mark.parametrize("name", SUBPROCESS_SHARE)
def test_trust_boundary_case_as_its_own_process(inputs, name):
    """A share of them as real `simgrasp` processes: no traceback reaches the terminal."""
    case = {c.name: c for c in TRUST_CASES}[name]
    check_case(run_cli(*argv(case, inputs), timeout=600), case, inputs)


def test_view_save_onto_a_disk_that_fills_up_leaves_no_partial_rrd(inputs, tmp_path):
    """The destination check passes (a few KiB are free), the recording does not fit: one line naming the
    file, and neither the .rrd nor a temporary is left (the recording is written in one atomic step)."""
    where = tmp_path / "nearly-full"
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)], capture_output=True,
                      check=False).returncode != 0:
        pytest.skip("no tmpfs mount here (needs root and mount)")
    try:
        (where / "filler").write_bytes(b"\0" * 56 * 1024)
        proc = run_cli("view", inputs["scenes"], "--scene", "0", "--labels", "none", "--save", where / "v.rrd",
                       timeout=600)
        check_one_line_error(proc, "v.rrd", "No space left")
        assert sorted(p.name for p in where.iterdir()) == ["filler"]
    finally:
        unmount(where)
