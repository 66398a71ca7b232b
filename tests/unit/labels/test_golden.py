"""The golden label tables: labels regenerated and compared with the committed summaries.

tests/golden/analytic_pile_builtin.json holds the analytic labels of a settled pile whose scene files are
committed (tests/golden/pile_builtin, built-in objects): no simulator runs, so the default suite checks it
on every machine. tests/golden/labels_pile_seed0.json summarises the labels of one tiny pile settled and
trial-verified by MuJoCo (see scripts/make_golden_labels.py: the grid, valid cells, cells per invalid flag,
verified grasps per outcome and reason, a few exact label rows). A change of what labels mean shows up
here as a diff in these figures.

Counts and indices are compared exactly, floats to 1e-5 (their bits may differ between machines; the rows
are stored to 6 decimals). When the label semantics change on purpose (a bump of `LABEL_SEMANTICS` or
`LABELS_SCHEMA_VERSION` in simgrasp/io/labels.py), regenerate the file and commit it:

    MUJOCO_GL=egl .venv/bin/python scripts/make_golden_labels.py

The physics table is marked slow: its pile is settled by MuJoCo, and another machine's floating-point bits can settle it
into other poses, so its counts are exact only on machines like the one that wrote the file. Run it before
changing label code (`python -m pytest -m slow tests/unit/labels/test_golden.py`).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "scripts" / "make_golden_labels.py"
GOLDEN = ROOT / "tests" / "golden" / "labels_pile_seed0.json"
GOLDEN_ANALYTIC = ROOT / "tests" / "golden" / "analytic_pile_builtin.json"
GOLDEN_SCENE = ROOT / "tests" / "golden" / "pile_builtin"
REGENERATE = "MUJOCO_GL=egl .venv/bin/python scripts/make_golden_labels.py"


def _script() -> Any:
    spec = importlib.util.spec_from_file_location("make_golden_labels", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _compare(got: Any, want: Any, where: str = "") -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for k in want:
            _compare(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: {len(got)} items != {len(want)}"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert isinstance(got, float) and got == pytest.approx(want, abs=1e-5), f"{where}: {got} != {want}"
    else:  # counts, indices, names, None (NaN): exact
        assert got == want and type(got) is type(want), f"{where}: {got!r} != {want!r}"


def _check_versions(got: Any, want: Any) -> None:
    assert got == want, (
        f"label versions {got} differ from the golden file's {want}: if the change of meaning is intended, "
        f"regenerate it with `{REGENERATE}` and commit it")


def test_analytic_labels_of_the_committed_pile_are_unchanged(tmp_path):
    want = json.loads(GOLDEN_ANALYTIC.read_text())
    got = json.loads(json.dumps(_script().analytic_summary(GOLDEN_SCENE, tmp_path)))  # as stored
    _check_versions(got["versions"], want["versions"])
    # what a user of the labels relies on, before the exact figures
    assert want["valid_cells"] > 100 and want["force_closure_cells"] > 0
    _compare(got, want, "golden")


@pytest.mark.slow
def test_labels_of_the_golden_pile_are_unchanged(small_library_dir, tmp_path):
    want = json.loads(GOLDEN.read_text())
    got = json.loads(json.dumps(_script().golden_summary(small_library_dir, tmp_path)))  # as stored
    _check_versions(got["versions"], want["versions"])
    # what a user of the labels relies on, before the exact figures
    assert want["valid_cells"] > 100 and want["outcomes"]["success"] > 0 and want["outcomes"]["fail"] > 0
    _compare(got, want, "golden")
