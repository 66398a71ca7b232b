"""The training data pipeline: batches with the network's neighbour plans, built beside the training step.

Owns `PlannedBatches` (a map-style dataset whose item is one whole batch: the `GraspDataset` samples of
a list of (epoch, index) keys, collated, with their neighbour plans), `CachedClouds` (a bounded
in-memory cache of decompressed view clouds in front of a `SceneDataset`), `EpochBatches` (the
sampler the training loop refills each epoch) and `batch_loader` (a torch DataLoader over them with
0 or more worker processes).

Why (docs/benchmarks.md, "Training throughput"): in a cpu-config training step, building the samples
and the index work of the forward pass (farthest point sampling, ball queries, the crop's candidate
lists: `simgrasp.model.plan`) take about half the CPU time and need no gradients. A loader worker
builds batch k + 1, plans included, while the main process trains on batch k; with
`DataConfig.point_subsets` > 0 a sample's plan is computed once per subset and reused (it depends on
distances only, so the flip / rotation augmentation leaves it unchanged); and the cloud of a view is
decompressed once (a scene's clouds.npz holds every view in one array, so each sample otherwise
decompresses all of them).

Keys carry the epoch so that persistent workers need no `set_epoch` call: a batch depends only on its
keys, never on which process built it or what it built before, so a run with workers gives the same
weights as one without (tested).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler
from torch.utils.data import Dataset as TorchDataset

from simgrasp.core.errors import ConfigError
from simgrasp.data.dataset import GraspDataset, collate
from simgrasp.io.dataset import SceneDataset
from simgrasp.model.config import NetConfig
from simgrasp.model.plan import collate_plans, compact_plan, neighbour_plan

Key = tuple[int, int]  # (epoch, sample index)


class CachedClouds:
    """A `SceneDataset` whose `cloud(scene, view)` keeps decompressed views in memory (LRU, at most
    `max_mb` MB). On a miss every view of the scene is kept: the others are read later in the epoch.
    Everything else is the wrapped dataset's."""

    def __init__(self, scenes: SceneDataset, max_mb: float = 1024.0) -> None:
        self._scenes = scenes
        self._max_bytes = int(max_mb * 2**20)
        self._views: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._bytes = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._scenes, name)

    def cloud(self, scene_id: int, view: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        if view is None or self._max_bytes <= 0:
            return self._scenes.cloud(scene_id, view)
        key = (int(scene_id), int(view))
        if key in self._views:
            self._views.move_to_end(key)
            return self._views[key]
        pts, ids = self._scenes.cloud(scene_id)
        with np.load(self._scenes._shard(scene_id) / "clouds.npz", allow_pickle=False) as z:
            off = z["view_offsets"]
        if not 0 <= view < len(off) - 1:
            return self._scenes.cloud(scene_id, view)  # raises the dataset's own error
        # The asked-for view goes in last, so that it is the most recent entry.
        for v in [u for u in range(len(off) - 1) if u != view] + [int(view)]:
            self._put((key[0], v), (pts[off[v]:off[v + 1]].copy(), ids[off[v]:off[v + 1]].copy()))
        return pts[off[view]:off[view + 1]], ids[off[view]:off[view + 1]]

    def _put(self, key: tuple[int, int], value: tuple[np.ndarray, np.ndarray]) -> None:
        if key in self._views:
            return
        size = value[0].nbytes + value[1].nbytes
        while self._views and self._bytes + size > self._max_bytes:
            old = self._views.popitem(last=False)[1]
            self._bytes -= old[0].nbytes + old[1].nbytes
        if size <= self._max_bytes:
            self._views[key] = value
            self._bytes += size


class PlannedBatches(TorchDataset):
    """Item = a list of (epoch, index) keys -> `collate` of those `GraspDataset` samples plus
    ``batch["plan"]`` (`simgrasp.model.plan.collate_plans`). plans: compute them here (False: leave
    them to the forward pass). Plans of samples with a fixed point subset are cached (LRU, at most
    `plan_cache_mb` MB of compact plans); `ds` reads its clouds through a `CachedClouds` of
    `cloud_cache_mb` MB (0: none)."""

    def __init__(self, ds: GraspDataset, net: NetConfig, plans: bool = True, plan_cache_mb: float = 2048.0,
                 cloud_cache_mb: float = 1024.0) -> None:
        self.ds, self.net, self.plans = ds, net, bool(plans)
        if cloud_cache_mb > 0 and not isinstance(ds.scenes, CachedClouds):
            ds.scenes = CachedClouds(ds.scenes, cloud_cache_mb)  # type: ignore[assignment]  # CachedClouds stands in for SceneDataset (the reads the dataset makes); the dataset reads clouds through it
        self._cache: OrderedDict[tuple[int, int], dict[str, torch.Tensor]] = OrderedDict()
        self._cache_bytes, self._max_bytes = 0, int(plan_cache_mb * 2**20)
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self.ds)

    def sample(self, key: Key) -> dict[str, Any]:
        """One sample of `key` with its (single-cloud) plan under "plan" when plans are on."""
        epoch, index = int(key[0]), int(key[1])
        if self.ds.epoch != epoch:
            self.ds.set_epoch(epoch)
        s = self.ds[index]
        if self.plans:
            s["plan"] = self._plan(index, int(s.get("subset", -1)), s["points"])
        return s

    def __getitem__(self, keys: Sequence[Key]) -> dict[str, Any]:
        samples = [self.sample(k) for k in keys]
        plans = [s.pop("plan") for s in samples] if self.plans else None
        batch = collate(samples)
        if plans is not None:
            batch["plan"] = collate_plans(plans)
        return batch

    def _plan(self, index: int, subset: int, points: torch.Tensor) -> dict[str, torch.Tensor]:
        if subset < 0:  # a fresh point subset: nothing to reuse
            return compact_plan(neighbour_plan(points, self.net), self.net.num_points)
        key = (index, subset)
        if key in self._cache:
            self.hits += 1
            self._cache.move_to_end(key)
            return self._cache[key]
        self.misses += 1
        plan = compact_plan(neighbour_plan(points, self.net), self.net.num_points)
        size = sum(v.numel() * v.element_size() for v in plan.values())
        while self._cache and self._cache_bytes + size > self._max_bytes:
            old = self._cache.popitem(last=False)[1]
            self._cache_bytes -= sum(v.numel() * v.element_size() for v in old.values())
        if size <= self._max_bytes:
            self._cache[key] = plan
            self._cache_bytes += size
        return plan


class EpochBatches(Sampler):
    """Yields the batches of one epoch as key lists; `set_epoch(epoch, order)` refills it (the
    training loop's shuffled order). Iterated in the main process, so persistent workers follow."""

    def __init__(self, batch_size: int) -> None:
        if batch_size < 1:
            raise ConfigError(f"batch_size={batch_size} must be a positive integer")
        self.batch_size = int(batch_size)
        self.batches: list[list[Key]] = []

    def set_epoch(self, epoch: int, order: Sequence[int], start: int = 0) -> None:
        """Batches of `order` from position `start` on (resuming inside an epoch is not supported: start
        is for benchmarks)."""
        keys = [(int(epoch), int(i)) for i in order]
        self.batches = [keys[i:i + self.batch_size] for i in range(start, len(keys), self.batch_size)]

    def __iter__(self) -> Iterator[list[Key]]:
        return iter(list(self.batches))

    def __len__(self) -> int:
        return len(self.batches)


def batch_loader(batches: PlannedBatches, sampler: EpochBatches, workers: int,
                 prefetch: int = 2) -> DataLoader:
    """A DataLoader yielding `batches[keys]` for each key list of `sampler`, built by `workers`
    persistent processes (0: in the calling process, one batch at a time)."""
    if workers < 0:
        raise ConfigError(f"loader workers={workers} must be >= 0")
    kw: dict[str, Any] = {}
    if workers > 0:  # persistent: the workers keep their plan and cloud caches from epoch to epoch
        kw = {"persistent_workers": True, "prefetch_factor": max(1, prefetch)}
    return DataLoader(batches, batch_size=None, sampler=sampler, num_workers=workers,
                      collate_fn=_identity, **kw)


def close_loader(loader: DataLoader | None) -> None:
    """Stop a loader's persistent worker processes now (not whenever the garbage collector gets to them)."""
    it = getattr(loader, "_iterator", None)
    if it is not None and hasattr(it, "_shutdown_workers"):
        it._shutdown_workers()
    if loader is not None:
        loader._iterator = None


def _identity(batch: Any) -> Any:
    return batch
