"""TensorBoard logging beside metrics.csv: scalars per step and epoch, the config as text, clean resume."""

import csv

import pytest
from test_train import FAST

from simgrasp.train import TrainConfig, fit

pytest.importorskip("tensorboard")


def _events(run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tensorboard"), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


def test_scalars_per_step_and_epoch_and_config_text(synth_dataset, tmp_path):
    cfg = TrainConfig(epochs=2, **FAST)
    run = tmp_path / "run"
    fit(synth_dataset, cfg.replace(epochs=1), run, progress=False)
    s = fit(synth_dataset, cfg, run, resume=True, progress=False)  # a resumed run appends, no duplicates
    acc = _events(run)
    tags = acc.Tags()["scalars"]
    assert {"step/loss", "step/lr", "step/objectness", "step/view", "epoch/loss", "epoch/lr"} <= set(tags)
    steps = [e.step for e in acc.Scalars("step/loss")]
    assert steps == list(range(1, s.steps + 1))
    rows = list(csv.DictReader((run / "metrics.csv").read_text().splitlines()))
    ep = acc.Scalars("epoch/loss")
    assert [e.step for e in ep] == [1, 2]
    assert [e.value for e in ep] == pytest.approx([float(r["loss"]) for r in rows], rel=1e-6)
    text = acc.Tensors("config/text_summary")[0].tensor_proto.string_val[0].decode()
    assert '"loss": "baseline"' in text and '"epochs": 1' in text


def test_off_switch(tmp_path, monkeypatch):
    from simgrasp.train.tb_log import TensorBoardLog, tensorboard_available

    assert tensorboard_available()
    monkeypatch.setenv("SIMGRASP_TENSORBOARD", "0")
    log = TensorBoardLog(tmp_path, {"x": 1})
    log.step(1, 0.5, {}, 1e-3)
    log.epoch(1, {"loss": 0.5})
    log.close()
    assert not tensorboard_available() and not log.enabled and not (tmp_path / "tensorboard").exists()


def test_resumed_event_file_sorts_after_the_first(tmp_path, monkeypatch):
    """TensorBoard reads event files in name order: a resume opened within the same second as the
    first file (and with a writer counter that sorts lower as text, 10 < 9) must still be read last."""
    from tensorboard.summary.writer import event_file_writer

    from simgrasp.train.tb_log import TensorBoardLog

    class Counter:
        def __init__(self):
            self.values = iter([9, 10])

        def get(self):
            return next(self.values)

    monkeypatch.setattr(event_file_writer, "_global_uid", Counter())
    first = TensorBoardLog(tmp_path, {"x": 1})
    first.step(1, 0.5, {}, 1e-3)
    first.close()
    resumed = TensorBoardLog(tmp_path, {"x": 1}, start_step=1)
    resumed.step(2, 0.25, {}, 1e-3)
    resumed.close()
    acc = _events(tmp_path)
    assert [e.step for e in acc.Scalars("step/loss")] == [1, 2]


def test_an_event_file_from_the_future_warns_instead_of_waiting(tmp_path, caplog, monkeypatch):
    """A folder copied from a machine whose clock runs ahead: the resume warns and does not sleep."""
    import time

    import simgrasp.train.tb_log as tb

    slept = []
    monkeypatch.setattr(tb.time, "sleep", slept.append)
    (tmp_path / tb.TB_DIR).mkdir()
    (tmp_path / tb.TB_DIR / f"events.out.tfevents.{int(time.time()) + 3600}.host.1.0").write_bytes(b"")
    with caplog.at_level("WARNING"):
        tb.TensorBoardLog(tmp_path, {"x": 1}, start_step=1).close()
    assert slept == [] and "in the future" in caplog.text
