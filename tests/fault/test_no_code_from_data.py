"""Loading a data file never runs code: checkpoints load weights-only (a pickled payload is refused and
does not run), and no reader in the package unpickles, evals or yaml-loads anything."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch

from simgrasp.core.errors import DatasetError
from simgrasp.train.checkpoint import CHECKPOINT_KIND, load_checkpoint, plain_data, save_checkpoint

PACKAGE = Path(__file__).resolve().parents[2] / "simgrasp"
RAN: list[str] = []


def _record(text: str) -> None:
    RAN.append(text)


class Payload:
    """What an attacker's checkpoint would carry: unpickling it calls a function of their choice."""

    def __reduce__(self):
        return (_record, ("payload ran",))


def test_pickled_payload_is_refused_and_does_not_run(tmp_path):
    p = tmp_path / "checkpoint.pt"
    torch.save({"kind": CHECKPOINT_KIND, "schema_version": 1, "model": {}, "extra": Payload()}, p)
    with pytest.raises(DatasetError, match="refused"):
        load_checkpoint(p)
    assert RAN == []
    (tmp_path / "t.pt").write_bytes(p.read_bytes()[:50])
    with pytest.raises(DatasetError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "t.pt")


def test_checkpoint_holds_plain_data_only(tmp_path):
    import numpy as np

    state = {
        "epoch": 1,
        "model": {"w": torch.ones(2)},
        "history": [{"loss": np.float32(0.5)}],
        "rng": {"seed": 3},
    }
    save_checkpoint(tmp_path / "c.pt", state)
    doc = load_checkpoint(tmp_path / "c.pt")
    assert doc["history"][0]["loss"] == 0.5 and type(doc["history"][0]["loss"]) is float
    with pytest.raises(TypeError, match="not a tensor or plain data"):
        plain_data({"x": object()})


FORBIDDEN = [
    (re.compile(r"weights_only\s*=\s*False"), "torch.load with full unpickling"),
    (re.compile(r"allow_pickle\s*=\s*True"), "numpy unpickling"),
    (re.compile(r"\bpickle\.loads?\("), "pickle.load"),
    (re.compile(r"\b(?:c?Pickle|dill|joblib)\.load"), "pickle-like load"),
    (re.compile(r"(?<![\w.])eval\("), "eval"),
    (re.compile(r"(?<![\w.])exec\("), "exec"),
    (re.compile(r"yaml\.(?:unsafe_)?load\("), "yaml.load"),
    (re.compile(r"np\.load\((?![^\n]*allow_pickle=False)"), "np.load without allow_pickle=False"),
    (re.compile(r"torch\.load\((?![^\n]*weights_only=True)"), "torch.load without weights_only=True"),
]


def test_no_reader_executes_code_from_a_data_file():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        for rx, what in FORBIDDEN:
            for m in rx.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {what}")
    assert found == []
