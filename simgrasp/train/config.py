"""`TrainConfig`: every setting of a training run (frozen), and the paper's learning-rate schedule.

Owns the run's configuration and its schedules. Defaults follow graspnet-baseline's train.py (the
reference implementation of GraspNet-1Billion, whose loss weighting the paper keeps): Adam, lr 1e-3,
no weight decay, batch size 2, 18 epochs with the lr multiplied by 0.1 at epochs 8, 12 and 16; batch-norm
momentum (PyTorch convention) 0.5 halved every 2 epochs, floored at 0.001. `scaled_to(epochs)` keeps
that schedule's shape for a shorter or longer run (decays at the same fractions 8/18, 12/18, 16/18),
one decay per epoch at most and none at or after the last epoch: rounding alone put all three decays
of a 2-epoch run at epoch 1, so its second half trained at lr 1e-6.
`scaled_to(epochs, decay="late")` is the schedule for demo-sized runs (`simgrasp demo`): the full lr
until the last epoch, then one decay by 0.1 for that epoch only. A run of a few hundred steps is far
from converged, and the graspnet shape spent half of such a run at lr 1e-5..1e-6, where the weights
barely move. The default (`decay="graspnet"`) is unchanged and is what `simgrasp train` uses.

`label_view_fraction`: the share of labeled object seeds cropped along their best labeled view rather
than the predicted one during training (`simgrasp.data.label_view_index`; graspnet-baseline: 0).
`bn_recalibrate_samples`: after each epoch the BatchNorm statistics are recomputed at the epoch's final
weights on that many training samples (`simgrasp.train.loop.recalibrate_bn`; graspnet-baseline: 0,
its epochs are long enough for the running averages to settle).
The robust paper itself states no schedule, so it trains GraspNet as GraspNet does.
`dense_crop_epochs`: the last that many epochs crop each seed's cylinder with `dense_crop_nsample`
points instead of the net's `crop_nsample` (`net_at`). The crop's MLP is shared by every point and
max-pooled, so its weights do not depend on the count: the cheap sparse crop trains the backbone and the
approach head, and the dense phase refines the score and angle heads, which read contact geometry from
those points (docs/benchmarks.md, "Crop density"). The checkpoint records the net of its last epoch, so a
planner crops as the network was trained. The phase is counted from the run's end: extending a run
(resume with more `epochs`) moves it to the new end, so extend before the phase starts.

Loss: L = L_obj + L_view + head_weight·(L_score + L_angle + L_width + L_tol), head_weight 0.2, every
head a classification through `simgrasp.losses.LOSSES[loss_name]` with `loss_params`; `noisy_delta` (robust
losses only) applies the noisy-label loss L_n with that δ to the angle, score and width heads, as the
paper applies it to OperationNet. `loss` is a typed choice (`simgrasp.losses.spec`, one subcommand per
loss on the command line), resolved at construction (`LossChoice.resolve`): "robust" becomes the chosen
variant's explicit name (`DEFAULT_ROBUST`), `loss_params` gets every default filled in, and `loss_record`
holds the record (variant, γ, ξ, λ1, λ2, δ, α1, α2) that RUN/config.json carries and results tables print.

One class serves the command line (tyro) and Python: the fields a user sets from `simgrasp train` carry
their help text; the rest are `Suppress`ed there and set from Python or an experiment file. `threads`,
`device` and `loader_workers` are resolved when a run starts (`simgrasp.train.compute`); `record()` writes
the resolved form RUN/config.json, checkpoints and experiment cell keys hold. Making and checking a config
imports no torch (the command line checks one before it loads torch); `record` does for device "auto".

`supervision` (`simgrasp.train.loss`): which cells the score, width and tolerance heads learn from;
"graspnet" (graspnet-baseline's graspable best-angle cells of object seeds), "best-angle" (the
default: the same plus a 0 score at the predicted angle of each observed (seed, depth) where nothing is
graspable, so decoding, which reads the score there to pick the depth and rank the seeds, learns where
not to grasp) or "all-cells" (every cell of the chosen view, simgrasp's first supervision).
docs/benchmarks.md "Supervision" and docs/results.md "A 60-minute training run" measure them; docs/design.md §9
names graspnet-baseline's, and `--supervision graspnet` gives it. Missing ground truth stays missing in
every one: the extra 0 targets are on observed rows only.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, cast

from tyro.conf import Suppress, subcommand

from simgrasp.core.errors import ConfigError, InputError
from simgrasp.data.config import FAR_SEEDS
from simgrasp.io.meta import config_to_dict
from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE, SCORE_SOURCES
from simgrasp.losses.spec import (
    Baseline,
    Fixmatch,
    Gce,
    Ls,
    ResolvedLoss,
    Robust,
    RobustHard,
    RobustPaper,
    RobustTeacher,
    Sce,
    resolve_loss,
)
from simgrasp.model.config import CONFIGS, NetConfig, get_config
from simgrasp.runtime.ranges import LIMITS, check_range
from simgrasp.train.compute import DEFAULT_LOADER_WORKERS, choose_device, choose_threads

GRASPNET_EPOCHS = 18
GRASPNET_LR_DECAY = (8, 12, 16)
LR_SCHEDULES = ("graspnet", "late")  # TrainConfig.scaled_to(epochs, decay=...)
SUPERVISIONS = ("graspnet", "best-angle", "all-cells")
Supervision = Literal["graspnet", "best-angle", "all-cells"]
# Chosen from measurements (docs/results.md, "A 60-minute training run").
DEFAULT_SUPERVISION: Supervision = "best-angle"

ScoreSource = Literal["hybrid", "physical", "analytic"]
_DEFAULT_SCORE = cast(ScoreSource, DEFAULT_SCORE_SOURCE)
NetName = Literal["cpu", "cpu-small", "graspnet"]

# The loss as a subcommand per choice (`simgrasp train DATA --out RUN robust-paper --gamma 0.9`), named by
# each choice's `kind`; tests/unit/stages check that every loss of simgrasp.losses.LOSSES is here.
LossArg = (
    Annotated[Baseline, subcommand(Baseline.kind)] | Annotated[Robust, subcommand(Robust.kind)]
    | Annotated[RobustPaper, subcommand(RobustPaper.kind)] | Annotated[RobustHard, subcommand(RobustHard.kind)]
    | Annotated[RobustTeacher, subcommand(RobustTeacher.kind)] | Annotated[Fixmatch, subcommand(Fixmatch.kind)]
    | Annotated[Sce, subcommand(Sce.kind)] | Annotated[Gce, subcommand(Gce.kind)] | Annotated[Ls, subcommand(Ls.kind)]
)


def decay_schedule(epochs: int, decay: str = "graspnet") -> tuple[tuple[int, ...], tuple[float, ...]]:
    """(lr decay steps, rates) of an `epochs` run: graspnet-baseline's decays at the same fractions of the
    run (strictly increasing, and only those before the last epoch: a decay there would never apply), or
    decay="late" (demo-sized runs): a single decay by 0.1 at the last epoch (none for one epoch), so every
    epoch but the last trains at the full lr; see the module docstring."""
    if decay not in LR_SCHEDULES:
        raise ConfigError(f"TrainConfig.lr_schedule={decay!r}; choose one of {LR_SCHEDULES}")
    if decay == "late":
        last = (int(epochs) - 1,) if int(epochs) >= 2 else ()
        return last, (0.1,) * len(last)
    steps: list[int] = []
    rates: list[float] = []
    for s, r in zip(GRASPNET_LR_DECAY, (0.1, 0.1, 0.1)):
        e = max(1, round(s * epochs / GRASPNET_EPOCHS), steps[-1] + 1 if steps else 1)
        if e < epochs:
            steps.append(e)
            rates.append(r)
    return tuple(steps), tuple(rates)


@dataclass(frozen=True)
class TrainConfig:
    """Settings of a training run (`simgrasp train`'s flags; the Suppressed fields from Python and
    experiment files only)."""

    loss: LossArg = field(default_factory=Baseline)
    ("the loss, a subcommand with its own flags (default baseline: cross entropy with missing labels "
     "masked; robust: the paper's L_m / L_n in the measured default variant, robust-hard)")
    net: NetName = "cpu"
    """network configuration (cpu; cpu-small: 2048 points, docs/benchmarks.md; graspnet)"""
    epochs: int = GRASPNET_EPOCHS
    """epochs (default 18, graspnet-baseline's; lr decay steps scale with it, see --lr-schedule)"""
    lr_schedule: Literal["graspnet", "late"] = "graspnet"
    ("graspnet (default): graspnet-baseline's lr decays at the same fractions of the run (epochs 8, 12, 16 of "
     "18); late: the full lr until the last epoch, then x0.1 (demo-sized runs; TrainConfig.scaled_to)")
    batch_size: int = 2
    """samples per optimizer step"""
    lr: float = 1e-3
    """Adam learning rate"""
    seed: int = 0
    """seed of the weights, the point subsets and the augmentation"""
    score: ScoreSource = _DEFAULT_SCORE
    ("score labels: hybrid (default: physical where verified, analytic elsewhere), physical (verified cells "
     "only) or analytic")
    supervision: Supervision = DEFAULT_SUPERVISION
    ("cells the score/width/tolerance heads learn from (default best-angle: graspnet-baseline's graspable "
     "best-angle cells of object seeds plus a 0 score where nothing is graspable; graspnet: those cells only)")
    assign_radius: float = 0.01
    """label assignment radius, m"""
    augment: bool = True
    """flip / rotation augmentation (--no-augment: none)"""
    bn_recalibrate_samples: int = 16
    """BatchNorm statistics recomputed on this many samples after each epoch (0: off)"""
    threads: int | None = None
    """torch threads (default: $SIMGRASP_THREADS, else 1; simgrasp.train.compute)"""
    device: Literal["auto", "cpu", "cuda"] = "cpu"
    """where the network trains: cpu (default), cuda (bf16 mixed precision) or auto (cuda if torch sees one)"""
    loader_workers: int | None = None
    """processes building the next batches beside the training step (default 1; 0: none)"""
    dense_crop_epochs: int = 0
    ("the last N epochs crop each seed with --dense-crop-nsample points (the cheap sparse crop before; "
     "docs/benchmarks.md, \"Crop density\")")
    dense_crop_nsample: int = 64
    """points per seed crop in the dense epochs (graspnet-baseline: 64)"""
    point_subsets: int = 0
    ("K >= 1: each sample cycles over K fixed point subsets, so its neighbour plan is cached (default 0: a "
     "fresh subset every epoch)")
    # Python and experiment files only (hidden from the command line).
    net_override: Suppress[NetConfig | None] = None  # a custom network in place of `net` (tests use tiny ones)
    # robust loss: (head, γ) pairs overriding the loss's γ on those heads (chosen on validation piles,
    # docs/experiments.md, "The gate, chosen on validation piles"); recorded in loss_record["head_gamma"]
    head_gamma: Suppress[tuple[tuple[str, float], ...]] = ()
    weight_decay: Suppress[float] = 0.0
    # Epochs at which lr is multiplied by the rate; None: `decay_schedule(epochs, lr_schedule)`.
    lr_decay_steps: Suppress[tuple[int, ...] | None] = None
    lr_decay_rates: Suppress[tuple[float, ...] | None] = None
    bn_momentum_init: Suppress[float] = 0.5
    bn_decay_step: Suppress[int] = 2
    bn_decay_rate: Suppress[float] = 0.5
    bn_momentum_min: Suppress[float] = 0.001
    head_weight: Suppress[float] = 0.2
    label_view_fraction: Suppress[float] = 0.5  # see the module docstring; 0 = graspnet-baseline (predicted views)
    far_seeds: Suppress[str] = "missing"
    teacher_decay: Suppress[float] = 0.999  # EMA teacher (robust loss with target="teacher")
    scene_ids: Suppress[tuple[int, ...] | None] = None  # train on a subset of scenes (None: every labeled scene)
    views: Suppress[tuple[int, ...] | None] = None  # camera views per scene (None: all)
    extra: Suppress[dict[str, Any]] = field(default_factory=dict, compare=False, hash=False)  # free-form notes
    # The loss name the record gives as requested (None: `loss`'s own). A config derived with `replace`
    # re-derives it, so the experiment passes its base config's name on: its cell keys hash that record.
    loss_requested: Suppress[str | None] = None

    def __post_init__(self) -> None:
        if self.net not in CONFIGS:
            raise ConfigError(f"TrainConfig.net={self.net!r}; choose one of {sorted(CONFIGS)}")
        if not hasattr(self.loss, "resolve"):
            raise ConfigError(f"TrainConfig.loss={self.loss!r}; give a loss choice of simgrasp.losses.spec "
                              "(e.g. Robust(), or loss_from_name(name, params))")
        try:
            res = self.loss.resolve()
        except InputError as exc:
            raise ConfigError(f"TrainConfig: {exc}") from None
        object.__setattr__(self, "_resolved", res)
        if self.head_gamma:
            heads = ("view", "angle", "score", "width")
            bad = [(h, g) for h, g in self.head_gamma if h not in heads or not 0.0 <= float(g) < 1.0]
            if bad or res.family != "robust":
                raise ConfigError(f"TrainConfig.head_gamma={list(self.head_gamma)}: give (head, γ) pairs with head one "
                                  f"of {', '.join(heads)} and γ in [0, 1), for a robust loss (got {res.name!r})")
        if self.supervision not in SUPERVISIONS:
            raise ConfigError(f"TrainConfig.supervision={self.supervision!r}; choose one of {SUPERVISIONS}")
        if res.delta is not None and not 0.0 < res.delta < 1.0:
            raise ConfigError(f"TrainConfig.noisy_delta={res.delta} must lie in (0, 1) (robust for δ > 1/C)")
        if self.loader_worker_count < 0 or self.point_subsets < 0:
            raise ConfigError(f"TrainConfig.loader_workers={self.loader_workers} and "
                              f"point_subsets={self.point_subsets} must be >= 0")
        for name in ("epochs", "batch_size", "bn_decay_step"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"TrainConfig.{name}={getattr(self, name)} must be a positive integer")
        steps, rates = self.decay_steps, self.decay_rates
        if len(steps) != len(rates):
            raise ConfigError(f"TrainConfig.lr_decay_steps {steps} and lr_decay_rates {rates} must have the same "
                              "length")
        check_range("TrainConfig.lr", self.lr, 0.0, 10.0, lo_open=True)
        check_range("TrainConfig.epochs", self.epochs, 1, LIMITS["epochs"], integer=True)
        check_range("TrainConfig.batch_size", self.batch_size, 1, LIMITS["batch"], integer=True)
        if self.threads is not None:
            check_range("TrainConfig.threads", self.threads, 1, LIMITS["threads"], integer=True)
        if not 0 <= self.dense_crop_epochs <= self.epochs or self.dense_crop_nsample < 1:
            raise ConfigError(f"TrainConfig.dense_crop_epochs={self.dense_crop_epochs} must lie in [0, epochs="
                              f"{self.epochs}] and dense_crop_nsample={self.dense_crop_nsample} must be >= 1")
        if self.bn_recalibrate_samples < 0:
            raise ConfigError(f"TrainConfig.bn_recalibrate_samples={self.bn_recalibrate_samples} must be >= 0")
        if not 0.0 <= self.label_view_fraction <= 1.0:
            raise ConfigError(f"TrainConfig.label_view_fraction={self.label_view_fraction} must lie in [0, 1]")
        if self.score not in SCORE_SOURCES:
            raise ConfigError(f"TrainConfig.score={self.score!r}; choose one of {SCORE_SOURCES}")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ConfigError(f"TrainConfig.device={self.device!r}; choose one of auto, cpu, cuda")
        if self.far_seeds not in FAR_SEEDS:
            raise ConfigError(f"TrainConfig.far_seeds={self.far_seeds!r}; choose one of {FAR_SEEDS}")

    @property
    def net_config(self) -> NetConfig:
        return self.net_override if self.net_override is not None else get_config(self.net)

    def net_at(self, epoch: int) -> NetConfig:
        """The net that epoch `epoch` (0-based) trains: `net_config`, with the dense crop in the last
        `dense_crop_epochs` epochs."""
        net = self.net_config
        if self.dense_crop_epochs and epoch >= self.epochs - self.dense_crop_epochs:
            return net.with_(crop_nsample=self.dense_crop_nsample)
        return net

    @property
    def resolved_loss(self) -> ResolvedLoss:
        """The loss as `LossChoice.resolve` resolved it (name, every parameter, δ)."""
        res: ResolvedLoss = self.__dict__["_resolved"]
        return res

    @property
    def loss_name(self) -> str:
        """The registry loss that runs (`simgrasp.losses.LOSSES`; "robust" resolved to its variant)."""
        return self.resolved_loss.name

    @property
    def loss_params(self) -> tuple[tuple[str, Any], ...]:
        """(name, value) pairs passed to every head's loss, every default filled in."""
        return self.resolved_loss.params

    @property
    def noisy_delta(self) -> float | None:
        """robust loss: L_n with this δ on the angle/score/width heads (None: off)."""
        return self.resolved_loss.delta

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.loss_params)

    @property
    def requested_loss(self) -> str:
        return self.loss_requested if self.loss_requested is not None else self.resolved_loss.requested

    @property
    def loss_record(self) -> dict[str, Any]:
        """`ResolvedLoss.as_dict` with the requested name (and the per-head γ): RUN/config.json's record."""
        rec = {**self.resolved_loss.as_dict(), "requested": self.requested_loss}
        if self.head_gamma:
            rec["head_gamma"] = {h: float(g) for h, g in self.head_gamma}
        return rec

    @property
    def loader_worker_count(self) -> int:
        """`loader_workers`, DEFAULT_LOADER_WORKERS when not given."""
        return DEFAULT_LOADER_WORKERS if self.loader_workers is None else self.loader_workers

    @property
    def uses_teacher(self) -> bool:
        return self.resolved_loss.target == "teacher"

    @property
    def decay_steps(self) -> tuple[int, ...]:
        """The epochs at which lr is multiplied by `decay_rates`."""
        if self.lr_decay_steps is not None:
            return tuple(self.lr_decay_steps)
        return decay_schedule(self.epochs, self.lr_schedule)[0]

    @property
    def decay_rates(self) -> tuple[float, ...]:
        if self.lr_decay_rates is not None:
            return tuple(self.lr_decay_rates)
        if self.lr_decay_steps is not None:
            return (0.1,) * len(self.lr_decay_steps)
        return decay_schedule(self.epochs, self.lr_schedule)[1]

    def lr_at(self, epoch: int) -> float:
        """graspnet-baseline's get_current_lr: lr times every rate whose step has been reached."""
        lr = self.lr
        for step, rate in zip(self.decay_steps, self.decay_rates):
            if epoch >= step:
                lr *= rate
        return lr

    def bn_momentum_at(self, epoch: int) -> float:
        """graspnet-baseline's BN momentum: init·rate^(epoch // step), floored."""
        return max(self.bn_momentum_init * self.bn_decay_rate ** (epoch // self.bn_decay_step), self.bn_momentum_min)

    def scaled_to(self, epochs: int, decay: str = "graspnet") -> TrainConfig:
        """This config with `epochs` and the lr decay steps of `decay_schedule(epochs, decay)`."""
        decay_schedule(epochs, decay)  # names a bad schedule
        return dataclasses.replace(self, epochs=int(epochs), lr_schedule=decay,  # type: ignore[arg-type]
                                   lr_decay_steps=None, lr_decay_rates=None)

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)

    def record(self, corruption: str | None = None) -> dict[str, Any]:
        """The resolved run configuration (RUN/config.json's "config" without its data block, the
        checkpoint's, an experiment cell key's "train"), on overlay `corruption`. Its keys and values are
        those of the runs already written: threads, device and loader workers resolved, the loss as its
        registry name, parameters, δ, requested name and record; imports torch only for device "auto"."""
        res = self.resolved_loss
        doc = {
            "net": self.net_config, "loss": res.name, "loss_params": res.params, "noisy_delta": res.delta,
            "head_gamma": self.head_gamma, "epochs": self.epochs, "batch_size": self.batch_size, "lr": self.lr,
            "weight_decay": self.weight_decay, "lr_decay_steps": self.decay_steps,
            "lr_decay_rates": self.decay_rates, "bn_momentum_init": self.bn_momentum_init,
            "bn_decay_step": self.bn_decay_step, "bn_decay_rate": self.bn_decay_rate,
            "bn_momentum_min": self.bn_momentum_min, "head_weight": self.head_weight,
            "label_view_fraction": self.label_view_fraction, "bn_recalibrate_samples": self.bn_recalibrate_samples,
            "seed": self.seed, "corruption": corruption, "score": self.score, "supervision": self.supervision,
            "augment": self.augment, "assign_radius": self.assign_radius, "far_seeds": self.far_seeds,
            "teacher_decay": self.teacher_decay, "threads": choose_threads(self.threads),
            "device": choose_device(self.device),
            "loader_workers": self.loader_worker_count,
            "point_subsets": self.point_subsets, "scene_ids": self.scene_ids, "views": self.views,
            "dense_crop_epochs": self.dense_crop_epochs, "dense_crop_nsample": self.dense_crop_nsample,
            "loss_requested": self.requested_loss, "loss_record": self.loss_record,
        }
        out: dict[str, Any] = config_to_dict(doc)
        return out


def loss_record(run: str | Path | TrainConfig) -> dict[str, Any]:
    """The resolved loss record of a run (its RUN/config.json) or a TrainConfig: loss, family, requested,
    target variant, γ, ξ, λ1, λ2, δ, α1, α2 and every parameter, as `ResolvedLoss.as_dict` gives them,
    plus the run's score source and supervision. Results tables print `loss_label` of it."""
    if isinstance(run, TrainConfig):
        return {**run.loss_record, "score": run.score, "supervision": run.supervision}
    p = Path(run) / "config.json" if Path(run).is_dir() else Path(run)
    try:
        conf = json.loads(p.read_text())["config"]
    except (OSError, KeyError, json.JSONDecodeError):
        raise ConfigError(f"{p}: no training config.json with a 'config' block; pass a run directory") from None
    rec = conf.get("loss_record")
    if rec is None:  # runs written before the record existed: resolve what they stored
        rec = resolve_loss(conf["loss"], dict(conf.get("loss_params") or []), conf.get("noisy_delta")).as_dict()
    return {**rec, "score": conf.get("score"), "supervision": conf.get("supervision", "all-cells")}


def loss_label(record: dict[str, Any]) -> str:
    """One line of a loss record for results tables, e.g.
    "robust-hard (gamma 0.95, xi 0.99, lambda 1/1, delta -, alpha 1/1)"."""
    params = tuple(sorted(dict(record.get("params") or {}).items()))
    return ResolvedLoss(record["loss"], record.get("requested", record["loss"]), params, record.get("delta")).label()
