"""The command line: flags from the stages' dataclasses (tyro), one-line errors, typed loss and corruption
parameters checked before any data is read, and TOML config files that round-trip."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from simgrasp.cli import COMMANDS, find_command, main
from simgrasp.cli.app import UsageError, parse_command
from simgrasp.cli.configfile import ConfigError, config_from_dict, dump_config, load_config
from simgrasp.losses.spec import Gce, Robust, RobustTeacher
from simgrasp.stages.corrupt import CorruptConfig, corruption_model
from simgrasp.stages.train import TrainStageConfig
from simgrasp.train.config import TrainConfig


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
    c = _parse("train", "data/gen", "--corruption", "miss50", "robust", "--net", "cpu", "--gamma", "0.9",
               "--no-augment", "--epochs", "4", "--out", "runs/robust")
    assert c.inputs.dataset == Path("data/gen") and c.inputs.corruption == "miss50" and c.out == Path("runs/robust")
    t = c.config.train
    assert t.net == "cpu" and t.loss == Robust(gamma=0.9) and not t.augment
    assert t.epochs == 4
    # the command's own flags may follow the loss subcommand and its flags
    late = _parse("train", "d", "robust", "--gamma", "0.9", "--out", "r", "--epochs", "2").config.train
    assert late.loss == Robust(gamma=0.9) and late.epochs == 2
    assert _parse("train", "d", "--out", "r").config.train.loss.kind == "baseline"
    k = _parse("corrupt", "d", "--name", "n", "noisy", "--kappa", "0.3", "--factor", "0.6", "--seed", "2")
    assert k.config.model == corruption_model("noisy", kappa=0.3, factor=0.6) and k.config.seed == 2
    g = _parse("generate", "--family", "scenes/pile.toml", "--count", "5", "--out", "d", "--workers", "2",
               "--physics-budget", "all", "--backend", "ray")
    assert g.inputs.family == Path("scenes/pile.toml") and g.config.count == 5
    assert g.config.labels.parallel.workers == 2 and g.config.labels.parallel.backend == "ray"


def test_invalid_arguments_are_one_line(capsys):
    assert main(["train", "ds", "robus", "--out", "r"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("simgrasp train: error:") and "robus" in line, line
    assert main(["train", "ds", "gce", "--gamma", "0.9", "--out", "r"]) == 2  # gamma is no flag of gce
    assert "--gamma" in _one_line(capsys.readouterr().err)
    assert main(["scenes", "--family", "x.toml", "--count", "1", "--out", "o", "--bogus"]) == 2
    assert "--bogus" in _one_line(capsys.readouterr().err)
    assert main(["nope"]) == 2
    assert "unknown command 'nope'" in _one_line(capsys.readouterr().err)


def test_loss_parameters_are_checked_before_any_data_is_read(tmp_path, capsys):
    """The dataset does not exist: the error is about the parameter, and nothing was written."""
    out = tmp_path / "run"
    assert main(["train", str(tmp_path / "no-such-dataset"), "robust-hard", "--gamma", "inf",
                 "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "gamma" in line and "finite" in line, line
    assert main(["train", str(tmp_path / "no-such-dataset"), "robust", "--gamma", "high", "--out", str(out)]) == 2
    assert "gamma" in _one_line(capsys.readouterr().err)
    assert not out.exists()


def test_the_loss_check_needs_no_torch():
    """`train gce --q nan` fails at once: the check imports no torch (a subprocess, fresh imports)."""
    import subprocess
    import sys

    code = ("import sys; from simgrasp.cli import main; rc = main(['train', 'nowhere', 'gce', "
            "'--q', 'nan', '--out', 'nowhere/run']); print(rc, 'torch' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.stdout.split() == ["2", "False"], res.stdout + res.stderr
    assert "q = nan" in res.stderr and "finite" in res.stderr


def test_corruption_parameters_are_checked_before_any_label_is_read(tmp_path, capsys):
    ds = tmp_path / "no-such-dataset"
    assert main(["corrupt", str(ds), "--name", "x", "missing", "--bogus", "1"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--bogus" in line, line
    assert main(["corrupt", str(ds), "--name", "x", "missing", "--kappa", "1.5"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "kappa" in line and "[0, 1]" in line, line
    assert main(["corrupt", str(ds), "--name", "x", "missing", "noisy"]) == 2  # one model
    _one_line(capsys.readouterr().err)
    assert main(["corrupt", str(ds), "--name", "x"]) == 2  # a model is required
    assert "missing-visibility" in _one_line(capsys.readouterr().err)
    assert not ds.exists()


@pytest.mark.parametrize("config", [
    TrainStageConfig(TrainConfig(loss=RobustTeacher(gamma=0.9, noisy_delta=0.3), net="cpu-small", epochs=3,
                                 lr_schedule="late", lr=5e-4, score="physical", augment=False, threads=1), resume=True),
    TrainStageConfig(),
    CorruptConfig(corruption_model("noisy", kappa=0.5, factor=0.6), seed=7, score="analytic"),
    CorruptConfig(corruption_model("missing-visibility", tolerance=0.02)),
    CorruptConfig(corruption_model("analytic-as-truth"), force=True),
])
def test_toml_round_trip(config, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(dump_config(config))
    again = load_config(type(config), path)
    assert again == config
    assert dump_config(again) == path.read_text()


def test_config_file_gives_defaults_and_flags_override_it(tmp_path, capsys):
    saved = tmp_path / "train.toml"
    assert main(["train", "ds", "robust", "--gamma", "0.9", "--epochs", "3", "--out", "r",
                 "--save-config", str(saved)]) == 0
    assert not Path("r").exists()  # --save-config writes the settings, not the run
    assert '[loss]\nkind = "robust"\ngamma = 0.9\n' in saved.read_text()
    c = _parse("train", "ds2", "--out", "r2", "--config-file", str(saved), "--epochs", "5")
    assert c.config.train.loss == Robust(gamma=0.9) and c.config.train.epochs == 5
    c = _parse("train", "ds2", "--out", "r2", "--config-file", str(saved), "--xi", "0.5")  # the file's choice
    assert c.config.train.loss == Robust(gamma=0.9, xi=0.5)
    assert _parse("train", "d", "--out", "r", "--config-file", str(saved), "gce").config.train.loss == Gce()
    capsys.readouterr()
    assert main(["train", "ds", "--out", "r", "--config-file", str(saved), "--print-config"]) == 0
    assert capsys.readouterr().out == saved.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text('learning_rate = 0.1\n[loss]\nkind = "robust"\n')
    assert main(["train", "ds", "--out", "r", "--config-file", str(bad)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "learning_rate" in line and "batch_size" in line  # the key and the valid ones


def test_config_file_values_are_typed(tmp_path):
    with pytest.raises(ConfigError, match="epochs"):
        config_from_dict(TrainStageConfig, {"epochs": "three"})
    with pytest.raises(ConfigError, match="loss"):
        config_from_dict(TrainStageConfig, {"loss": "robust"})  # a choice is a table
    with pytest.raises(ConfigError, match="kind = 'robus'; choose one of baseline"):
        config_from_dict(TrainStageConfig, {"loss": {"kind": "robus"}})
    with pytest.raises(ConfigError, match="'gamma' is no setting of 'gce'; its settings: kind, q"):
        config_from_dict(TrainStageConfig, {"loss": {"kind": "gce", "gamma": 0.9}})
    with pytest.raises(ConfigError, match="q = 'high': expected float"):
        config_from_dict(TrainStageConfig, {"loss": {"kind": "gce", "q": "high"}})
    with pytest.raises(ConfigError, match="choose one of"):
        config_from_dict(CorruptConfig, {"model": {"kappa": 0.5}})  # no kind
    assert config_from_dict(TrainStageConfig, {"lr": 1}).train.lr == 1.0
    assert config_from_dict(TrainStageConfig, {"loss": {"kind": "gce", "q": 1}}).train.loss == Gce(q=1.0)


def test_scenes_config_file_may_hold_the_required_count(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("count = 3\nworkers = 2\n")
    c = _parse("scenes", "--family", "scenes/pile.toml", "--out", "o", "--config-file", str(f))
    assert c.config.count == 3 and c.config.parallel.workers == 2
    with pytest.raises(UsageError, match="--count"):
        _parse("scenes", "--family", "scenes/pile.toml", "--out", "o")


def test_print_config_is_the_parsed_config(capsys):
    import tomllib

    argv = ["corrupt", "ds", "--name", "n", "noisy-cells", "--kappa", "0.6", "--seed", "4"]
    assert main([*argv, "--print-config"]) == 0
    printed = tomllib.loads(capsys.readouterr().out)
    assert printed["model"] == {"kind": "noisy-cells", "kappa": 0.6, "factor": 0.5, "selection": "exact"}
    assert config_from_dict(CorruptConfig, printed) == _parse(*argv).config
