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
head a classification through `simgrasp.losses.LOSSES[loss]` with `loss_params`; `noisy_delta` (robust
losses only) applies the noisy-label loss L_n with that δ to the angle, score and width heads, as the
paper applies it to OperationNet. The loss name is resolved at construction (`simgrasp.losses.resolve_loss`):
"robust" becomes the chosen variant's explicit name (`DEFAULT_ROBUST`), `loss_params` gets every default
filled in, and `loss_record` holds the record (variant, γ, ξ, λ1, λ2, δ, α1, α2) that RUN/config.json
carries and results tables print.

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
from typing import Any

from simgrasp.core.errors import ConfigError, InputError
from simgrasp.data.config import FAR_SEEDS
from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE, SCORE_SOURCES
from simgrasp.losses import ResolvedLoss, resolve_loss
from simgrasp.model.config import CONFIGS, NetConfig, get_config
from simgrasp.runtime.ranges import LIMITS, check_range

GRASPNET_EPOCHS = 18
GRASPNET_LR_DECAY = (8, 12, 16)
LR_SCHEDULES = ("graspnet", "late")  # TrainConfig.scaled_to(epochs, decay=...)
SUPERVISIONS = ("graspnet", "best-angle", "all-cells")
DEFAULT_SUPERVISION = "best-angle"  # chosen from measurements (docs/results.md, "A 60-minute training run")


@dataclass(frozen=True)
class TrainConfig:
    """A training run. `net` is a config name ("cpu", "graspnet") or a NetConfig (tests use tiny ones)."""

    net: str | NetConfig = "cpu"
    loss: str = "baseline"
    loss_params: tuple[tuple[str, Any], ...] = ()  # (name, value) pairs passed to every head's loss
    noisy_delta: float | None = None  # robust loss: L_n with this δ on the angle/score/width heads
    # robust loss: (head, γ) pairs overriding loss_params' γ on those heads (chosen on validation piles,
    # docs/experiments.md, "The gate, chosen on validation piles"); recorded in loss_record["head_gamma"]
    head_gamma: tuple[tuple[str, float], ...] = ()
    epochs: int = GRASPNET_EPOCHS
    batch_size: int = 2
    lr: float = 1e-3
    weight_decay: float = 0.0
    lr_decay_steps: tuple[int, ...] = GRASPNET_LR_DECAY  # epochs at which lr is multiplied by the rate
    lr_decay_rates: tuple[float, ...] = (0.1, 0.1, 0.1)
    bn_momentum_init: float = 0.5
    bn_decay_step: int = 2
    bn_decay_rate: float = 0.5
    bn_momentum_min: float = 0.001
    head_weight: float = 0.2
    label_view_fraction: float = 0.5  # see the module docstring; 0 = graspnet-baseline (predicted views only)
    bn_recalibrate_samples: int = 16  # BN statistics recomputed at each epoch's end (simgrasp.train.loop); 0: off
    seed: int = 0
    corruption: str | None = None
    score: str = DEFAULT_SCORE_SOURCE
    supervision: str = DEFAULT_SUPERVISION
    augment: bool = True
    assign_radius: float = 0.01
    far_seeds: str = "missing"
    teacher_decay: float = 0.999  # EMA teacher (robust loss with target="teacher")
    threads: int = 1  # torch threads of the training process (simgrasp.train.compute.choose_threads picks it)
    device: str = "cpu"  # "auto" | "cpu" | "cuda" (simgrasp.train.compute.choose_device); CUDA: bf16 autocast
    loader_workers: int = 0  # processes building the next batches and their plans; any count, same weights
    point_subsets: int = 0  # DataConfig.point_subsets: 0 a fresh point subset each epoch, K cycles K fixed ones
    scene_ids: tuple[int, ...] | None = None  # train on a subset of scenes (None: every labeled scene)
    views: tuple[int, ...] | None = None  # camera views per scene (None: all)
    dense_crop_epochs: int = 0  # the last N epochs crop with dense_crop_nsample points (module docstring)
    dense_crop_nsample: int = 64  # graspnet-baseline's CloudCrop count
    extra: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)  # free-form notes
    loss_requested: str | None = None  # the name asked for ("robust"); filled from `loss` at construction
    loss_record: dict[str, Any] = field(init=False, compare=False, hash=False)  # resolve_loss(...).as_dict()

    def __post_init__(self) -> None:
        if isinstance(self.net, str) and self.net not in CONFIGS:
            raise ConfigError(f"TrainConfig.net={self.net!r}; choose one of {sorted(CONFIGS)}")
        try:
            res = resolve_loss(self.loss, dict(self.loss_params), self.noisy_delta)
        except InputError as exc:
            raise ConfigError(f"TrainConfig: {exc}") from None
        object.__setattr__(self, "loss", res.name)
        object.__setattr__(self, "loss_params", res.params)
        if self.loss_requested is None:
            object.__setattr__(self, "loss_requested", res.requested)
        object.__setattr__(self, "loss_record", {**res.as_dict(), "requested": self.loss_requested})
        if self.head_gamma:
            heads = ("view", "angle", "score", "width")
            bad = [(h, g) for h, g in self.head_gamma if h not in heads or not 0.0 <= float(g) < 1.0]
            if bad or res.family != "robust":
                raise ConfigError(f"TrainConfig.head_gamma={list(self.head_gamma)}: give (head, γ) pairs with head one "
                                  f"of {', '.join(heads)} and γ in [0, 1), for a robust loss (got {res.name!r})")
            self.loss_record["head_gamma"] = {h: float(g) for h, g in self.head_gamma}
        if self.supervision not in SUPERVISIONS:
            raise ConfigError(f"TrainConfig.supervision={self.supervision!r}; choose one of {SUPERVISIONS}")
        if self.noisy_delta is not None and not 0.0 < self.noisy_delta < 1.0:
            raise ConfigError(f"TrainConfig.noisy_delta={self.noisy_delta} must lie in (0, 1) (robust for δ > 1/C)")
        if self.loader_workers < 0 or self.point_subsets < 0:
            raise ConfigError(f"TrainConfig.loader_workers={self.loader_workers} and "
                              f"point_subsets={self.point_subsets} must be >= 0")
        for name in ("epochs", "batch_size", "threads", "bn_decay_step"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"TrainConfig.{name}={getattr(self, name)} must be a positive integer")
        if len(self.lr_decay_steps) != len(self.lr_decay_rates):
            raise ConfigError(f"TrainConfig.lr_decay_steps {self.lr_decay_steps} and lr_decay_rates "
                              f"{self.lr_decay_rates} must have the same length")
        if not self.lr > 0:
            raise ConfigError(f"TrainConfig.lr={self.lr} must be positive")
        check_range("TrainConfig.lr", self.lr, 0.0, 10.0, lo_open=True)
        check_range("TrainConfig.epochs", self.epochs, 1, LIMITS["epochs"], integer=True)
        check_range("TrainConfig.batch_size", self.batch_size, 1, LIMITS["batch"], integer=True)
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
        return self.net if isinstance(self.net, NetConfig) else get_config(self.net)

    def net_at(self, epoch: int) -> NetConfig:
        """The net that epoch `epoch` (0-based) trains: `net_config`, with the dense crop in the last
        `dense_crop_epochs` epochs."""
        net = self.net_config
        if self.dense_crop_epochs and epoch >= self.epochs - self.dense_crop_epochs:
            return net.with_(crop_nsample=self.dense_crop_nsample)
        return net

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.loss_params)

    @property
    def resolved_loss(self) -> ResolvedLoss:
        """The loss as `simgrasp.losses.resolve_loss` resolved it (name, every parameter, δ)."""
        return resolve_loss(self.loss, self.params, self.noisy_delta)

    @property
    def uses_teacher(self) -> bool:
        return self.resolved_loss.target == "teacher"

    def lr_at(self, epoch: int) -> float:
        """graspnet-baseline's get_current_lr: lr times every rate whose step has been reached."""
        lr = self.lr
        for step, rate in zip(self.lr_decay_steps, self.lr_decay_rates):
            if epoch >= step:
                lr *= rate
        return lr

    def bn_momentum_at(self, epoch: int) -> float:
        """graspnet-baseline's BN momentum: init·rate^(epoch // step), floored."""
        return max(self.bn_momentum_init * self.bn_decay_rate ** (epoch // self.bn_decay_step), self.bn_momentum_min)

    def scaled_to(self, epochs: int, decay: str = "graspnet") -> TrainConfig:
        """This config with `epochs` and the lr decay steps at the same fractions of the run (strictly
        increasing, and only those before the last epoch: a decay there would never apply).

        decay="late" (demo-sized runs): a single decay by 0.1 at the last epoch (none for one epoch),
        so every epoch but the last trains at the full lr; see the module docstring."""
        if decay not in LR_SCHEDULES:
            raise ConfigError(f"scaled_to(decay={decay!r}); choose one of {LR_SCHEDULES}")
        if decay == "late":
            last = (int(epochs) - 1,) if int(epochs) >= 2 else ()
            return dataclasses.replace(self, epochs=int(epochs), lr_decay_steps=last,
                                       lr_decay_rates=(0.1,) * len(last))
        steps: list[int] = []
        rates: list[float] = []
        for s, r in zip(GRASPNET_LR_DECAY, (0.1, 0.1, 0.1)):
            e = max(1, round(s * epochs / GRASPNET_EPOCHS), steps[-1] + 1 if steps else 1)
            if e < epochs:
                steps.append(e)
                rates.append(r)
        return dataclasses.replace(self, epochs=int(epochs), lr_decay_steps=tuple(steps),
                                   lr_decay_rates=tuple(rates))

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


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
