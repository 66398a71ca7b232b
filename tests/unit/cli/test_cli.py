"""The command line: flags from the stages' dataclasses (tyro), one-line errors, typed loss and corruption
parameters checked before any data is read, and TOML config files that round-trip."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from simgrasp.cli import COMMANDS, find_command, main
from simgrasp.cli.app import UsageError, parse_command
from simgrasp.cli.configfile import ConfigError, config_from_dict, dump_config, load_config
from simgrasp.stages.corrupt import CorruptConfig
from simgrasp.stages.train import TrainStageConfig


def _parse(*argv: str):
    found = find_command(list(argv))
    assert not isinstance(found, str), found
    return parse_command(found[0], found[1], prog=f"simgrasp {found[0].name}")


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_top_level_help_is_each_commands_own_summary():
    """`simgrasp --help` lists the commands without importing them; its lines are the dataclasses' docstrings."""
    for name, (module, summary) in COMMANDS.items():
        commands = importlib.import_module(module).COMMANDS
        mine = [c for c in commands if c.name == name]
        if not mine:  # a group: its summary is its own; each action has a docstring
            assert all(c.cls.__doc__ for c in commands if c.name.startswith(name + " "))
            continue
        first = mine[0].cls.__doc__.strip().split("\n\n")[0]
        assert " ".join(first.split()) == summary, name


def test_documented_flags_parse_into_the_stage_config():
    c = _parse("train", "data/gen", "--corruption", "miss50", "--loss", "robust", "--config", "cpu",
               "--loss-param", "gamma=0.9", "--loss-param", "target=hard", "--no-augment", "--epochs", "4",
               "--out", "runs/robust")
    assert c.inputs.dataset == Path("data/gen") and c.inputs.corruption == "miss50" and c.out == Path("runs/robust")
    assert c.config.net == "cpu" and c.config.loss == "robust" and not c.config.augment and c.config.epochs == 4
    assert c.config.loss_param == ("gamma=0.9", "target=hard")  # repeated, none lost
    g = _parse("generate", "--family", "scenes/pile.toml", "--count", "5", "--out", "d", "--workers", "2",
               "--physics-budget", "all", "--backend", "ray")
    assert g.inputs.family == Path("scenes/pile.toml") and g.config.count == 5
    assert g.config.labels.parallel.workers == 2 and g.config.labels.parallel.backend == "ray"


def test_invalid_arguments_are_one_line(capsys):
    assert main(["train", "ds", "--loss", "robus", "--out", "r"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("simgrasp train: error:") and "'robus'" in line and "robust-hard" in line
    assert main(["scenes", "--family", "x.toml", "--count", "1", "--out", "o", "--bogus"]) == 2
    assert "--bogus" in _one_line(capsys.readouterr().err)
    assert main(["nope"]) == 2
    assert "unknown command 'nope'" in _one_line(capsys.readouterr().err)


def test_loss_parameters_are_checked_before_any_data_is_read(tmp_path, capsys):
    """The dataset does not exist: the error is about the parameter, and nothing was written."""
    out = tmp_path / "run"
    assert main(["train", str(tmp_path / "no-such-dataset"), "--loss", "robust-hard", "--loss-param", "bogus=1",
                 "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "'bogus'" in line and "gamma" in line and "xi" in line, line  # the parameter and the valid ones
    assert main(["train", str(tmp_path / "no-such-dataset"), "--loss", "robust", "--loss-param", "gamma=high",
                 "--out", str(out)]) == 2
    assert "gamma" in _one_line(capsys.readouterr().err)
    assert not out.exists()


def test_the_loss_check_needs_no_torch():
    """`train --loss-param bogus=1` fails at once: the check imports no torch (a subprocess, fresh imports)."""
    import subprocess
    import sys

    code = ("import sys; from simgrasp.cli import main; rc = main(['train', 'nowhere', '--loss', 'gce', "
            "'--loss-param', 'bogus=1', '--out', 'nowhere/run']); print(rc, 'torch' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.stdout.split() == ["2", "False"], res.stdout + res.stderr
    assert "'bogus'" in res.stderr and "its parameters: q" in res.stderr


def test_corruption_parameters_are_checked_before_any_label_is_read(tmp_path, capsys):
    ds = tmp_path / "no-such-dataset"
    assert main(["corrupt", str(ds), "--name", "x", "--model", "missing", "--param", "bogus=1"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "'bogus'" in line and "kappa" in line, line
    assert main(["corrupt", str(ds), "--name", "x", "--missing", "1.5"]) == 2
    assert "kappa" in _one_line(capsys.readouterr().err)
    assert main(["corrupt", str(ds), "--name", "x", "--missing", "0.5", "--noisy", "0.5"]) == 2
    assert "exclude each other" in _one_line(capsys.readouterr().err)
    assert not ds.exists()


@pytest.mark.parametrize("config", [
    TrainStageConfig(loss="robust", loss_param=("gamma=0.9", "target=teacher"), noisy_delta=0.3, net="cpu-small",
                     epochs=3, lr_schedule="late", lr=5e-4, score="physical", augment=False, threads=1),
    CorruptConfig(noisy="0.5", factor="0.6", seed=7, score="analytic"),
    CorruptConfig(model="missing-visibility", param=("tolerance=0.01",)),
])
def test_toml_round_trip(config, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(dump_config(config))
    again = load_config(type(config), path)
    assert again == config
    assert dump_config(again) == path.read_text()


def test_config_file_gives_defaults_and_flags_override_it(tmp_path, capsys):
    saved = tmp_path / "train.toml"
    assert main(["train", "ds", "--loss", "robust", "--loss-param", "gamma=0.9", "--epochs", "3", "--out", "r",
                 "--save-config", str(saved)]) == 0
    assert not Path("r").exists()  # --save-config writes the settings, not the run
    c = _parse("train", "ds2", "--out", "r2", "--config-file", str(saved), "--epochs", "5")
    assert c.config.loss == "robust" and c.config.loss_param == ("gamma=0.9",) and c.config.epochs == 5
    capsys.readouterr()
    assert main(["train", "ds", "--out", "r", "--config-file", str(saved), "--print-config"]) == 0
    assert capsys.readouterr().out == saved.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text('loss = "robust"\nlearning_rate = 0.1\n')
    assert main(["train", "ds", "--out", "r", "--config-file", str(bad)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "learning_rate" in line and "batch_size" in line  # the key and the valid ones


def test_config_file_values_are_typed(tmp_path):
    with pytest.raises(ConfigError, match="epochs"):
        config_from_dict(TrainStageConfig, {"epochs": "three"})
    with pytest.raises(ConfigError, match="loss"):
        config_from_dict(TrainStageConfig, {"loss": "robus"})
    assert config_from_dict(TrainStageConfig, {"lr": 1}).lr == 1.0


def test_scenes_config_file_may_hold_the_required_count(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("count = 3\nworkers = 2\n")
    c = _parse("scenes", "--family", "scenes/pile.toml", "--out", "o", "--config-file", str(f))
    assert c.config.count == 3 and c.config.parallel.workers == 2
    with pytest.raises(UsageError, match="--count"):
        _parse("scenes", "--family", "scenes/pile.toml", "--out", "o")


def test_print_config_is_the_parsed_config(capsys):
    import tomllib

    argv = ["corrupt", "ds", "--name", "n", "--model", "noisy-cells", "--param", "kappa=0.6", "--seed", "4"]
    assert main([*argv, "--print-config"]) == 0
    printed = tomllib.loads(capsys.readouterr().out)
    assert config_from_dict(CorruptConfig, printed) == _parse(*argv).config
    assert main(["corrupt", "--list-models"]) == 0
    assert "missing-visibility" in capsys.readouterr().out
