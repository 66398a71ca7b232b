"""The thread policy shared by every entry point that trains or infers."""

import os
import subprocess
import sys

import pytest

from simgrasp.core.errors import ConfigError
from simgrasp.train.compute import DEFAULT_THREADS, THREADS_ENV, choose_threads, torch_threads


def test_threads_come_from_the_argument_then_the_environment_then_one(monkeypatch):
    monkeypatch.delenv(THREADS_ENV, raising=False)
    assert choose_threads() == DEFAULT_THREADS == 1
    monkeypatch.setenv(THREADS_ENV, "2")
    assert choose_threads() == 2 and choose_threads(3) == 3
    monkeypatch.setenv(THREADS_ENV, "two")
    with pytest.raises(ConfigError, match=THREADS_ENV):
        choose_threads()
    with pytest.raises(ConfigError):
        choose_threads(0)


def test_torch_threads_sets_and_restores(monkeypatch):
    import torch

    monkeypatch.delenv(THREADS_ENV, raising=False)
    before = torch.get_num_threads()
    with torch_threads(2) as n:
        assert n == 2 and torch.get_num_threads() == 2
    assert torch.get_num_threads() == before


def test_importing_simgrasp_sets_passive_waiting_before_torch_starts():
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    code = "import os, simgrasp; print(os.environ['OMP_WAIT_POLICY'])"  # the root is light: torch not imported
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "PASSIVE"
    env["OMP_WAIT_POLICY"] = "ACTIVE"  # a user's choice wins
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ACTIVE"
