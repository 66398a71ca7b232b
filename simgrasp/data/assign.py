"""Per-seed supervision, assigned after the network's forward pass (torch).

Owns `seed_targets`: the network picks its seeds (farthest point sampling) and, per seed, the approach
view it crops along; this module reads the batch's per-point assignment (`GraspDataset`) at the seed
indices and the label codes at the chosen view, for every head (`simgrasp.data.grid` defines them):

* objectness (B, S): object id >= 0 at the seed;
* view (B, S, V): view targets of the seed's grasp point at every template view;
* best-angle targets (B, S, D) at the chosen view: "angle" (the class of the best angle; IGNORE where
  the seed has no good grasp at that depth, graspnet-baseline's graspable mask), "cell" (the class
  where score, width and tolerance are read: the clean best angle), "bscore", "bwidth", "btol";
* every cell (B, S, D, A) at the chosen view: "score", "width", "tol" (the every-cell supervision)
  and "source" (SOURCE_*: which stage the clean score came from).

Codes keep their meaning: >= 0 label, -1 MISSING (unlabeled: the baseline masks it, the robust losses
use it), -2 IGNORE. Background seeds are IGNORE on every grasp head; object seeds with no grasp point
within the assignment radius are MISSING in both versions (or IGNORE with ``far_seeds="ignore"``; with
``far_seeds="nearest"`` every object seed has a grasp point). MISSING in both versions means "never
labelled", which the losses leave out entirely; only an observed MISSING over a clean label is a label
the overlay hid (`simgrasp.train.loss`). Every target comes
in an observed and a clean version. Which of them a loss supervises is `simgrasp.train.loss`'s choice.

`label_view_index` picks the view a seed is cropped along during training: the best labeled view of
its grasp point (observed view target, ties broken by the network's own view score) for a random
fraction of the labeled seeds, the predicted view for the rest. graspnet-baseline always crops along
the predicted view; with simgrasp's sparse grids (about 1 % of the cells of a grasp point are
collision-free contacts) a predicted view of an untrained network almost never holds a good grasp, so
OperationNet saw only failures (angle loss 0: no angle target at all) and learned "no grasp anywhere".
The predicted share keeps it learning what bad views look like.
"""

from __future__ import annotations

import torch

from simgrasp.data.grid import IGNORE, MISSING


def _gather_points(arr: torch.Tensor, gp: torch.Tensor) -> torch.Tensor:
    """arr (B, P, ...) at grasp-point indices gp (B, S) (clamped; callers mask gp < 0)."""
    b = arr.shape[0]
    idx = gp.clamp_min(0)
    return arr[torch.arange(b, device=arr.device)[:, None], idx]


def label_view_index(batch: dict[str, torch.Tensor], outputs: dict[str, torch.Tensor], fraction: float,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, S) long view index per seed: the best observed labeled view for a `fraction` of the object
    seeds whose grasp point has a good view (code > 0), else the network's predicted view."""
    seed = outputs["seed_inds"].long()
    pred_score = outputs["view_score"].detach()
    predicted = pred_score.argmax(-1)
    if fraction <= 0.0:
        return predicted
    dev = seed.device
    obj = torch.gather(batch["objectness"].to(dev), 1, seed) > 0
    gp = torch.gather(batch["point_gp"].to(dev), 1, seed)
    codes = _gather_points(batch["view_obs"].to(dev), gp).float()  # (B, S, V), MISSING/IGNORE < 0
    # The network's own score (in [0, 1], under one code step) only breaks ties between equal codes.
    label = (codes + 0.5 * pred_score.clamp(0, 1)).argmax(-1)
    has = obj & (gp >= 0) & (codes.amax(-1) > 0)
    pick = torch.rand(seed.shape, generator=generator, device="cpu").to(dev) < fraction
    return torch.where(has & pick, label, predicted)


def seed_targets(batch: dict[str, torch.Tensor], outputs: dict[str, torch.Tensor],
                 far_seeds: str = "missing") -> dict[str, torch.Tensor]:
    """Targets per head for the seeds of `outputs` (see the module docstring); all long tensors."""
    seed = outputs["seed_inds"].long()
    dev = seed.device
    obj = torch.gather(batch["objectness"].to(dev), 1, seed)
    gp = torch.gather(batch["point_gp"].to(dev), 1, seed)
    is_obj = obj > 0
    far = MISSING if far_seeds == "missing" else IGNORE
    view_idx = outputs["view_index"].long()
    b = seed.shape[0]
    bi = torch.arange(b, device=dev)[:, None]
    out = {"objectness": obj}

    def finish(t: torch.Tensor) -> torch.Tensor:
        extra = t.dim() - 2
        shape = (*gp.shape, *([1] * extra))
        t = torch.where((gp < 0).view(shape) & is_obj.view(shape), torch.full_like(t, far), t)
        return torch.where(~is_obj.view(shape), torch.full_like(t, IGNORE), t)

    def at_view(key: str) -> torch.Tensor:
        return batch[key].to(dev)[bi, gp.clamp_min(0), view_idx].long()

    for version in ("obs", "clean"):
        view = _gather_points(batch[f"view_{version}"].to(dev), gp).long()  # (B, S, V)
        out[f"view_{version}"] = finish(view)
        for k in ("score", "width", "tol"):
            out[f"{k}_{version}"] = finish(at_view(f"{k}_{version}"))
        for k, src in (("angle", "angle"), ("cell", "cell"), ("bscore", "score"), ("bwidth", "width"),
                       ("btol", "tol")):
            out[f"{k}_{version}"] = finish(at_view(f"best_{src}_{version}"))
    out["source"] = finish(at_view("source"))
    out["labeled_seed"] = is_obj & (gp >= 0)
    out["object_seed"] = is_obj
    return out
