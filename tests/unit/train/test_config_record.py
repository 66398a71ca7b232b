"""`TrainConfig` as the command line and Python build it: its loss subcommands, its record (the form every
RUN/config.json, checkpoint and experiment cell key holds) and a module that loads without torch."""

from __future__ import annotations

import subprocess
import sys
import typing

from simgrasp.losses.spec import LOSS_CHOICES, Baseline, Robust, RobustPaper
from simgrasp.train.config import LossArg, TrainConfig
from simgrasp.train.loop import data_config, resolved

# RUN/config.json's "config" of `simgrasp train DS --corruption m --net cpu-small --epochs 4 robust --gamma 0.9
# --noisy-delta 0.5` as the stage wrote it before TrainConfig was the stage's settings ("net" and "data" aside).
OLD_ROBUST_RECORD = {
    "loss": "robust-hard", "loss_params": [["alpha1", 1.0], ["alpha2", 1.0], ["gamma", 0.9], ["lambda1", 1.0],
                                           ["lambda2", 1.0], ["xi", 0.99]],
    "noisy_delta": 0.5, "head_gamma": [], "epochs": 4, "batch_size": 2, "lr": 0.001, "weight_decay": 0.0,
    "lr_decay_steps": [2, 3], "lr_decay_rates": [0.1, 0.1], "bn_momentum_init": 0.5, "bn_decay_step": 2,
    "bn_decay_rate": 0.5, "bn_momentum_min": 0.001, "head_weight": 0.2, "label_view_fraction": 0.5,
    "bn_recalibrate_samples": 16, "seed": 0, "corruption": "m", "score": "hybrid", "supervision": "best-angle",
    "augment": True, "assign_radius": 0.01, "far_seeds": "missing", "teacher_decay": 0.999, "threads": 1,
    "device": "cpu", "loader_workers": 1, "point_subsets": 0, "scene_ids": None, "views": None,
    "dense_crop_epochs": 0, "dense_crop_nsample": 64, "loss_requested": "robust",
    "loss_record": {"loss": "robust-hard", "family": "robust", "requested": "robust", "target": "hard", "gamma": 0.9,
                    "xi": 0.99, "lambda1": 1.0, "lambda2": 1.0, "delta": 0.5, "alpha1": 1.0, "alpha2": 1.0,
                    "params": {"alpha1": 1.0, "alpha2": 1.0, "gamma": 0.9, "lambda1": 1.0, "lambda2": 1.0,
                               "xi": 0.99}},
}


def test_every_loss_choice_is_a_subcommand_of_the_loss_field():
    kinds = set()
    for member in typing.get_args(LossArg):
        cls, *marks = typing.get_args(member)
        assert [m.name for m in marks] == [cls.kind]
        kinds.add(cls.kind)
    assert kinds == set(LOSS_CHOICES)


def test_record_keeps_the_form_runs_were_written_in(monkeypatch):
    monkeypatch.delenv("SIMGRASP_THREADS", raising=False)
    cfg = TrainConfig(loss=Robust(gamma=0.9, noisy_delta=0.5), net="cpu-small", epochs=4)
    doc = resolved(cfg, data_config(cfg), "m")
    assert list(doc) == ["net", *OLD_ROBUST_RECORD, "data"]  # checkpoints pickle the dict in this order
    assert {k: v for k, v in doc.items() if k not in ("net", "data")} == OLD_ROBUST_RECORD
    assert doc["net"]["name"] == "cpu-small"


def test_derived_configs_keep_the_request_they_are_given():
    base = TrainConfig()
    cell = base.replace(loss=RobustPaper(), loss_requested=base.requested_loss)
    assert cell.loss_record["requested"] == cell.record()["loss_requested"] == "baseline"
    assert base.replace(loss=RobustPaper()).requested_loss == "robust-paper"
    assert TrainConfig(loss=Robust()).loss_name == "robust-hard" and TrainConfig().loss == Baseline()


def test_the_schedule_follows_epochs_unless_given():
    assert TrainConfig().decay_steps == (8, 12, 16)
    assert TrainConfig(epochs=6, lr_schedule="late").decay_steps == (5,)
    assert TrainConfig(epochs=6).replace(epochs=2).decay_steps == (1,)
    fixed = TrainConfig(lr_decay_steps=(1,), lr_decay_rates=(0.5,))
    assert fixed.lr_at(1) == 0.5e-3 and fixed.replace(epochs=4).decay_steps == (1,)


def test_the_config_and_the_command_line_load_without_torch():
    code = "import sys, simgrasp.train.config, simgrasp.cli.app; print('torch' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.stdout.strip() == "False", res.stdout + res.stderr
