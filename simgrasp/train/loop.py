"""The training loop: `fit(dataset, config, out, resume=False) -> FitResult` (the train stage,
`simgrasp.stages.train`, is how users and scripts start a run).

Owns a run directory::

    RUN/config.json      # resolved TrainConfig + NetConfig + data settings, dataset and overlay hashes
    RUN/checkpoint.pt    # after every epoch, atomic (simgrasp.train.checkpoint)
    RUN/metrics.csv      # one row per epoch (rewritten atomically from the checkpoint's history)
    RUN/summary.json     # the last epoch's metrics and where things are
    RUN/tensorboard/     # scalars per step and epoch, config as text, when tensorboard is installed
                         # (simgrasp.train.tb_log)

Determinism: the weights come from `build_model(seed)`, the sample order of epoch e from a
torch.Generator seeded with derive_seed(seed, 1, e), point sampling and augmentation from
numpy Generators derived from (seed, epoch, sample); torch.use_deterministic_algorithms is on while
training (and restored after). The same config and seed on the same CPU give identical weights, and
`resume=True` continues from the last completed epoch to the same weights as an uninterrupted run.
The global thread count is set to `config.threads` for the run and restored after (the policy:
`simgrasp.train.compute`). Batches and their neighbour plans are built by `config.loader_workers`
processes (`simgrasp.data.loader`; 0: in this process) without changing a single weight.
Device (`TrainConfig.device`, `simgrasp train --device auto|cpu|cuda`): the weights are initialised on the
CPU and moved, batches are moved per step, CUDA steps run under bf16 autocast; checkpoints load on any
device. Determinism is the CPU's: a CUDA run is close, not bit-identical.
Progress: one bar over the run's steps (steps/s, samples/s, ETA); metrics.csv adds per epoch its
wall and CPU seconds (wall_s, cpu_s: the training process only), the run's training wall time so far
(elapsed_s, for learning curves against training minutes), steps/s and samples/s.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import torch

from simgrasp.core.errors import DatasetError
from simgrasp.core.rng import derive_seed
from simgrasp.data import DataConfig, GraspDataset, collate, label_view_index, seed_targets
from simgrasp.data.loader import EpochBatches, PlannedBatches, batch_loader, close_loader
from simgrasp.io.atomic import atomic_write_json, atomic_write_text
from simgrasp.io.meta import config_to_dict
from simgrasp.losses import EMATeacher
from simgrasp.model import GraspNet, build_model
from simgrasp.train.checkpoint import CHECKPOINT, dataset_hash, load_checkpoint, overlay_hash, save_checkpoint
from simgrasp.train.compute import autocast, choose_device, choose_threads
from simgrasp.train.config import TrainConfig
from simgrasp.train.loss import EpochMetrics, graspnet_loss
from simgrasp.train.tb_log import TensorBoardLog

log = logging.getLogger(__name__)


def data_config(config: TrainConfig) -> DataConfig:
    """The DataConfig a TrainConfig implies (augmentation on, the run's seed and label settings)."""
    return DataConfig(num_points=config.net_config.num_points, augment=config.augment,
                      assign_radius=config.assign_radius, far_seeds=config.far_seeds, score=config.score,
                      seed=config.seed, point_subsets=config.point_subsets)


def resolved(config: TrainConfig, data: DataConfig, corruption: str | None = None) -> dict[str, Any]:
    """RUN/config.json's "config": `TrainConfig.record` on overlay `corruption`, with the data settings."""
    doc = config.record(corruption)
    doc["data"] = config_to_dict(data)
    return doc


def set_bn_momentum(model: torch.nn.Module, momentum: float) -> None:
    for m in model.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            m.momentum = momentum


@torch.no_grad()
def recalibrate_bn(model: torch.nn.Module, ds: GraspDataset, config: TrainConfig, epoch: int) -> None:
    """Recompute every BatchNorm's running statistics at the current weights ("precise BN").

    Why: graspnet-baseline's BN momentum decays per epoch (0.5 halved every 2 epochs), made for epochs
    of thousands of steps. In a run of a few dozen steps the momentum reaches 0.02 while the weights are
    still moving fast, so the running statistics describe early weights and a short run predicts no
    object seed in eval mode (docs/benchmarks.md, "Figures moved out of docstrings"). The statistics are
    reset and averaged (momentum None) over `bn_recalibrate_samples` samples of this epoch in training
    batches, so they depend only on the final weights and the samples: resume stays exact. The weights do
    not change.
    """
    k = min(config.bn_recalibrate_samples, len(ds))
    if k <= 0:
        return
    bns = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the calibration batches
    pick = torch.randperm(len(ds), generator=torch.Generator().manual_seed(derive_seed(config.seed, 3, epoch)))[:k]
    was_training = model.training
    dev = next(model.parameters()).device
    model.train()
    try:
        for i in range(0, k, config.batch_size):
            model(collate([ds[int(j)] for j in pick[i:i + config.batch_size]])["points"].to(dev))
    finally:
        for m, mom in zip(bns, momenta):
            m.momentum = mom
        model.train(was_training)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in keys})
    atomic_write_text(path, buf.getvalue())


def _progress(total: int, initial: int, enabled: bool):
    """One bar for the whole run, in optimizer steps: tqdm shows steps/s and the run's ETA."""
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, desc="train", unit="step", disable=not enabled, leave=False,
                dynamic_ncols=True, smoothing=0.1)


class _Throughput:
    """Wall and CPU time of the run's epochs: the metrics CSV columns and the progress line."""

    def __init__(self, history: list[dict[str, Any]]) -> None:
        # Training wall time already spent by the resumed run (its epochs' wall_s), for learning curves.
        self.elapsed = sum(float(r.get("wall_s", r.get("seconds", 0.0)) or 0.0) for r in history)

    def start(self) -> None:
        self.t0, self.c0 = time.perf_counter(), time.process_time()

    def row(self, steps: int, samples: int) -> dict[str, float]:
        wall = time.perf_counter() - self.t0
        self.elapsed += wall
        return {"wall_s": wall, "cpu_s": time.process_time() - self.c0, "elapsed_s": self.elapsed,
                "steps_per_s": steps / wall if wall > 0 else float("nan"),
                "samples_per_s": samples / wall if wall > 0 else float("nan")}


def _grasp_dataset(dataset: str | Path | GraspDataset, config: TrainConfig,
                   corruption: str | None) -> tuple[GraspDataset, Path]:
    """The training samples of `dataset` (a GraspDataset as given, else built from the directory) and its root."""
    if isinstance(dataset, GraspDataset):
        return dataset, dataset.scenes.root
    root = Path(dataset)
    ds = GraspDataset(root, config.net_config, data_config(config), corruption=corruption,
                      scene_ids=list(config.scene_ids) if config.scene_ids is not None else None,
                      views=list(config.views) if config.views is not None else None)
    return ds, root


def _resume_state(out: Path, conf: dict[str, Any], d_hash: str, o_hash: str | None,
                  resume: bool) -> dict[str, Any] | None:
    """The checkpoint a run continues from (None: a new run); a DatasetError where it cannot continue."""
    ckpt_path = out / CHECKPOINT
    if not ckpt_path.is_file():
        return None
    if not resume:
        raise DatasetError(f"{out} already holds a run ({CHECKPOINT}); pass --resume to continue it or "
                           "choose another --out")
    state = load_checkpoint(ckpt_path)
    old = dict(state["config"])
    new = dict(conf)
    # Extending a run (--epochs) may move the scaled lr decay steps; everything else must match.
    # Loader workers change where batches are built, never what they hold (or the weights).
    old.pop("loader_workers", None)
    new.pop("loader_workers", None)
    old.pop("device", None)  # a run may continue on another device
    new.pop("device", None)
    old.setdefault("dense_crop_epochs", 0)  # runs written before the dense-crop phase had none
    old.setdefault("dense_crop_nsample", TrainConfig.dense_crop_nsample)
    # The dense phase sits at the run's end, so extending a run may add or lengthen it.
    for k in ("epochs", "lr_decay_steps", "dense_crop_epochs"):
        if old.pop(k, None) != new.pop(k, None):
            log.warning("resuming %s with a different %s than it was started with", out, k)
    if old != new:
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        raise DatasetError(f"{ckpt_path} was trained with another config (differs in {diff}); resume with "
                           "the same settings (only --epochs may change) or choose another --out")
    if state["dataset_hash"] != d_hash or state["overlay_hash"] != o_hash:
        raise DatasetError(f"{ckpt_path} was trained on other data (dataset or overlay hash differs); "
                           "resume on the same dataset and corruption or choose another --out")
    return state


def _restore(state: dict[str, Any] | None, model: torch.nn.Module, opt: torch.optim.Optimizer,
             teacher: EMATeacher | None, out: Path) -> tuple[int, int, list[dict[str, Any]]]:
    """Load a checkpoint's weights, optimizer, teacher and torch RNG; (start epoch, step, history)."""
    if state is None:
        return 0, 0, []
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["optimizer"])
    if teacher is not None and state.get("teacher") is not None:
        teacher.load_state_dict(state["teacher"])
    torch.set_rng_state(state["rng"]["torch"])
    log.info("resuming %s at epoch %d", out, int(state["epoch"]))
    return int(state["epoch"]), int(state["step"]), list(state["history"])


def _begin_epoch(model: GraspNet, opt: torch.optim.Optimizer, ds: GraspDataset, sampler: EpochBatches,
                 config: TrainConfig, epoch: int, teacher: EMATeacher | None = None) -> float:
    """Set epoch `epoch`'s learning rate, BN momentum, augmentation stream and sample order; returns the lr."""
    lr = config.lr_at(epoch)
    nsample = config.net_at(epoch).crop_nsample  # the dense-crop phase (TrainConfig.dense_crop_epochs)
    model.set_crop_nsample(nsample)
    if teacher is not None:
        teacher.module.set_crop_nsample(nsample)  # type: ignore[operator]  # EMATeacher.module is a GraspNet copy
    for g in opt.param_groups:
        g["lr"] = lr
    set_bn_momentum(model, config.bn_momentum_at(epoch))
    ds.set_epoch(epoch)
    order = torch.randperm(len(ds), generator=torch.Generator().manual_seed(derive_seed(config.seed, 1, epoch)))
    sampler.set_epoch(epoch, order.tolist())
    model.train()
    return lr


def _checkpoint(epoch: int, step: int, model: torch.nn.Module, opt: torch.optim.Optimizer,
                teacher: EMATeacher | None, config: TrainConfig, conf: dict[str, Any], d_hash: str,
                o_hash: str | None, history: list[dict[str, Any]]) -> dict[str, Any]:
    """What RUN/checkpoint.pt holds after `epoch` completed epochs (simgrasp.train.checkpoint)."""
    return {
        "epoch": epoch, "step": step, "model": model.state_dict(), "optimizer": opt.state_dict(),
        "teacher": teacher.state_dict() if teacher is not None else None,
        "rng": {"torch": torch.get_rng_state(), "numpy": "derived from (seed, epoch, sample)", "seed": config.seed},
        "config": conf, "net": config_to_dict(config.net_at(epoch - 1)), "dataset_hash": d_hash, "overlay_hash": o_hash,
        "history": history,
    }


@dataclass(frozen=True)
class FitResult:
    """What a training run did (RUN/summary.json holds the same but the model): the run directory, the
    epochs completed, the optimizer steps, the dataset and overlay hashes, the checkpoint, the wall
    seconds, the last epoch's metrics (metrics.csv's row), whether `max_steps` stopped it, and the
    trained model (not written)."""

    run: str
    epochs: int
    steps: int
    dataset_hash: str
    overlay_hash: str | None
    checkpoint: str
    seconds: float
    last: Mapping[str, Any] | None
    stopped_early: bool
    model: GraspNet = field(repr=False, compare=False)

    def record(self) -> dict[str, Any]:
        """RUN/summary.json: every field but the model."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "model"}


def fit(dataset: str | Path | GraspDataset, config: TrainConfig, out: str | Path, resume: bool = False,
        progress: bool = True, max_steps: int | None = None, corruption: str | None = None) -> FitResult:
    """Train the network of `config` on `dataset` (a labeled dataset directory or a GraspDataset; its
    overlay `corruption`, None: clean labels) into run directory `out`; returns what it did
    (RUN/summary.json has it too).

    resume: continue from RUN/checkpoint.pt (same config except `epochs`, same dataset and overlay
    hashes, else a DatasetError;
    `epochs` and `lr_decay_steps` may differ, to extend a run). max_steps: stop after that many optimizer
    steps in all (benchmarks; no checkpoint is written for a partial epoch).
    """
    out = Path(out)
    net = config.net_config
    ds, root = _grasp_dataset(dataset, config, corruption)
    d_hash = dataset_hash(root)
    o_hash = overlay_hash(root, corruption)
    conf = resolved(config, ds.config, corruption)
    ckpt_path = out / CHECKPOINT
    state = _resume_state(out, conf, d_hash, o_hash, resume)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "config.json", {"config": conf, "dataset": str(root), "dataset_hash": d_hash,
                                            "overlay_hash": o_hash})

    threads0 = torch.get_num_threads()
    det0 = (torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled())
    torch.set_num_threads(choose_threads(config.threads))
    torch.use_deterministic_algorithms(True, warn_only=True)
    loader = None
    try:
        device = choose_device(config.device)
        # Built on the CPU from the seed, then moved: the same initial weights on every device.
        model = build_model(net, seed=config.seed).to(device)
        opt = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        teacher = EMATeacher(model) if config.uses_teacher else None
        start, step, history = _restore(state, model, opt, teacher, out)
        tb = TensorBoardLog(out, conf, start_step=step)
        n = len(ds)
        bs = config.batch_size
        # Samples and their neighbour plans are built by `loader_workers` processes beside the step.
        sampler = EpochBatches(bs)
        loader = batch_loader(PlannedBatches(ds, net), sampler, config.loader_worker_count)
        bar = _progress(config.epochs * math.ceil(n / bs), start * math.ceil(n / bs), progress)
        clock = _Throughput(history)
        t_run = time.perf_counter()
        stopped = False
        for epoch in range(start, config.epochs):
            lr = _begin_epoch(model, opt, ds, sampler, config, epoch, teacher)
            clock.start()
            t0 = time.perf_counter()
            metrics, step, stopped = _epoch_steps(model, opt, teacher, loader, config, epoch, step, bar,
                                                  max_steps, tb, device)
            if stopped:
                break
            recalibrate_bn(model, ds, config, epoch)
            row = {"epoch": epoch + 1, "step": step, "lr": lr, "samples": n,
                   "seconds": time.perf_counter() - t0, **metrics.summary()}
            row.update(clock.row(math.ceil(n / bs), n))  # steps + BN recalibration (not the checkpoint write)
            history.append(row)
            save_checkpoint(ckpt_path, _checkpoint(epoch + 1, step, model, opt, teacher, config, conf, d_hash,
                                                   o_hash, history))
            _write_csv(out / "metrics.csv", history)
            tb.epoch(epoch + 1, row)
            log.info("epoch %d: loss %.4f objectness acc %.3f, %.2f steps/s, %.0f s; run ETA %.0f s", epoch + 1,
                     row["loss"], row.get("objectness_acc", float("nan")), row["steps_per_s"], row["wall_s"],
                     row["wall_s"] * (config.epochs - epoch - 1))
        if bar is not None:
            bar.close()
        tb.close()
        result = FitResult(run=str(out), epochs=len(history), steps=step, dataset_hash=d_hash, overlay_hash=o_hash,
                           checkpoint=str(ckpt_path), seconds=time.perf_counter() - t_run,
                           last=history[-1] if history else None, stopped_early=stopped, model=model)
        if not stopped:
            atomic_write_json(out / "summary.json", _jsonable(result.record()))
        return result
    finally:
        close_loader(loader)
        torch.set_num_threads(threads0)
        torch.use_deterministic_algorithms(det0[0], warn_only=det0[1])


def _epoch_steps(model: torch.nn.Module, opt: torch.optim.Optimizer, teacher: EMATeacher | None, loader,
                 config: TrainConfig, epoch: int, step: int, bar, max_steps: int | None,
                 tb: TensorBoardLog, device: str = "cpu") -> tuple[EpochMetrics, int, bool]:
    """One epoch's optimizer steps over `loader`'s batches; returns (metrics, step, stopped by max_steps).

    On CUDA the forward pass and the loss run under bf16 autocast (`simgrasp.train.compute.autocast`)
    and the CPU-built neighbour plans are not used (the GPU's own grouping is faster than a transfer)."""
    metrics = EpochMetrics()
    bs = config.batch_size
    for k, batch in enumerate(loader):
        # Which seeds crop along their labeled view: a stream per (seed, epoch, batch), so that
        # resume and reruns pick the same ones.
        gen = torch.Generator().manual_seed(derive_seed(config.seed, 2, epoch, k * bs))
        points = batch["points"].to(device)
        plan = batch.get("plan") if device == "cpu" else None
        with autocast(device):
            outputs = model(points, plan=plan, view_fn=lambda o, b=batch, g=gen:
                            label_view_index(b, o, config.label_view_fraction, g))
            targets = seed_targets(batch, outputs, config.far_seeds)
            t_out = None
            if teacher is not None:
                t_out = teacher(points, view_index=outputs["view_index"], plan=plan)
            loss, terms = graspnet_loss(outputs, targets, config, t_out)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if teacher is not None:
            teacher.update(model, config.teacher_decay)
        step += 1
        metrics.add(loss.detach(), {k: v.detach() for k, v in terms.items()}, outputs, targets)
        tb.step(step, loss.detach(), terms, opt.param_groups[0]["lr"])  # type: ignore[arg-type]  # the TensorBoard logger takes a 0-d tensor (float() inside)
        if bar is not None:
            bar.update(1)
            rate = bar.format_dict.get("rate") or 0.0
            bar.set_postfix(epoch=f"{epoch + 1}/{config.epochs}", loss=f"{float(loss.detach()):.3f}",
                            samples_s=f"{rate * bs:.2f}")
        if max_steps is not None and step >= max_steps:
            return metrics, step, True
    return metrics, step, False


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
