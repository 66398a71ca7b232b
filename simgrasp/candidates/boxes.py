"""Vectorised gripper-box tests: surface points inside the fingers, palm and approach sweep; the table.

The gripper is `GripperGeometry`'s three boxes, axis-aligned in the grasp frame, plus the volume they
sweep from the pre-grasp pose `approach_distance` back along -x to the grasp pose:

* fingers at the grasp pose: x in [d - L, d], |y| in [w/2, w/2 + thickness], |z| <= finger_height/2;
* finger sweep: the same band over x in [d - L - a, d];
* palm: x in [d - L - palm_depth, d - L], |y| <= palm_width/2, |z| <= palm_height/2;
* palm sweep: the palm's cross-section over x in [d - L - palm_depth - a, d - L];
* closing region (`GripperGeometry.closing_region`): x in [d - L, d], |y| <= w/2, |z| <= finger_height/2.

A box "collides" when a surface sample lies in it shrunk by the graze tolerance
(`simgrasp.gripper.collision.GRAZE`) on every side: a sample is a point of the surface, so a hit is a
certain collision under the one collision rule (`simgrasp.gripper.collision`), which decides the rest.
Grasps are tested in flat batches
with no Python loop over grasps: grasps that share a rotation (one view and angle) share one rotated,
z-sorted copy of the samples, a binary search gives each grasp the slab of samples within the boxes'
height, and the depth and width tests run on those (grasp, sample) pairs, all depths at once (one bit
each). The table is exact (boxes against the plane z = 0). Misses are bounded by the
sample spacing: a surface that enters a box by less than about one spacing can be missed, which is why
the scene stage finishes every cell these tests leave free with the exact rule; a box wholly inside a
solid holds no surface sample, which is why scene tests also check finger centres for containment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simgrasp.core.grasp import GraspSet
from simgrasp.gripper.collision import GRAZE, plane_hits
from simgrasp.gripper.geometry import GripperGeometry

MAX_PAIRS = 2_000_000  # pairs (and rotated samples) per batch: bounds the temporaries to ~100 MB


@dataclass(frozen=True)
class BoxHits:
    """Per (grasp, depth): which boxes hold a sample; sample counts in the closing region."""

    fingers: np.ndarray  # (K, D) bool
    finger_sweep: np.ndarray  # (K, D) bool
    palm: np.ndarray  # (K, D) bool
    palm_sweep: np.ndarray  # (K, D) bool
    closing_count: np.ndarray | None  # (K, D) int32 or None

    @property
    def collides(self) -> np.ndarray:
        return self.fingers | self.palm

    @property
    def collides_path(self) -> np.ndarray:
        """The whole approach (pre-grasp to grasp, the final pose included) meets something."""
        return self.finger_sweep | self.palm_sweep


def _slab_pairs(points: np.ndarray, R: np.ndarray, origins: np.ndarray, group: np.ndarray, half_height: float):
    """Yield (grasp index, x, |y|, |z|) of every (grasp, sample) pair whose sample lies within `half_height`
    of the grasp origin along the grasp's z axis; x, y, z are the sample's grasp-frame coordinates.

    Grasps of one `group` share their rotation (one view and angle). Per batch of groups the samples
    are rotated once per group and sorted by z, the groups' columns are laid end to end with offsets,
    and a single binary search finds each grasp's slab; a pair then costs two gathers and subtractions.
    """
    n = len(points)
    if n == 0 or len(origins) == 0:
        return
    uniq, first, ginv = np.unique(group, return_index=True, return_inverse=True)
    Rg = R[first]  # (G, 3, 3): the shared rotation of each group
    og = np.einsum("kj,kji->ki", origins, R)  # origins along their grasp axes
    og_x, og_y = np.ascontiguousarray(og[:, 0]), np.ascontiguousarray(og[:, 1])
    # Column offset: wider than any slab query can reach, so one search never crosses into another group.
    big = 2.0 * (np.linalg.norm(points, axis=1).max() + np.abs(og[:, 2]).max() + half_height) + 1.0
    by_group = np.argsort(ginv, kind="stable")
    gstart = np.searchsorted(ginv[by_group], np.arange(len(uniq) + 1))
    gstep = max(1, MAX_PAIRS // (2 * n))
    for g0 in range(0, len(uniq), gstep):
        g1 = min(len(uniq), g0 + gstep)
        Rb = Rg[g0:g1]
        z = Rb[:, :, 2] @ points.T  # (gb, n): three BLAS products instead of one batched einsum
        order = np.argsort(z, axis=1, kind="stable")
        flat_z = (np.take_along_axis(z, order, axis=1) + (np.arange(g1 - g0) * big)[:, None]).ravel()
        flat_x = np.take_along_axis(Rb[:, :, 0] @ points.T, order, axis=1).ravel()
        flat_y = np.take_along_axis(Rb[:, :, 1] @ points.T, order, axis=1).ravel()
        es = by_group[gstart[g0]:gstart[g1]]  # grasps of these groups
        zq = og[es, 2] + (ginv[es] - g0) * big
        lo = np.searchsorted(flat_z, zq - half_height, side="left")
        cnt = np.searchsorted(flat_z, zq + half_height, side="right") - lo
        # Emit in runs of grasps whose pairs stay under MAX_PAIRS.
        csum = np.cumsum(cnt)
        s = 0
        while s < len(es):
            base = csum[s - 1] if s else 0
            t = max(s + 1, int(np.searchsorted(csum, base + MAX_PAIRS, side="right")))
            c = cnt[s:t]
            tot = int(c.sum())
            if tot:
                e = np.repeat(es[s:t], c)
                f = np.repeat(lo[s:t] - (np.cumsum(c) - c), c) + np.arange(tot)
                # np.take: several times faster than fancy indexing for these large gathers.
                yield (e, np.take(flat_x, f) - np.take(og_x, e), np.abs(np.take(flat_y, f) - np.take(og_y, e)),
                       np.abs(np.take(flat_z, f) - np.repeat(zq[s:t], c)))
            s = t


def _runs(e: np.ndarray) -> np.ndarray:
    """Start indices of the runs of equal grasp indices in `e` (pairs arrive grouped by grasp)."""
    return np.flatnonzero(np.concatenate([[True], e[1:] != e[:-1]])) if len(e) else np.zeros(0, dtype=np.int64)


def _scatter(code: np.ndarray, e: np.ndarray, starts: np.ndarray, mask: np.ndarray) -> None:
    """OR the depth bits of `mask` (pairs x D) into `code` (K,) per grasp, one reduction per run."""
    bits = np.packbits(mask, axis=1, bitorder="little")[:, 0]
    code[e[starts]] |= np.bitwise_or.reduceat(bits, starts)


def _palm_bits(coarse: np.ndarray, R: np.ndarray, origins: np.ndarray, group: np.ndarray, depths: np.ndarray,
               x_lo: np.ndarray, x_hi: np.ndarray, g: GripperGeometry, a: float, palm: np.ndarray,
               palm_sweep: np.ndarray, graze: float) -> None:
    """The palm's depth bits (and its approach sweep's) from the `coarse` samples, into `palm` / `palm_sweep`;
    the boxes shrunk by `graze`."""
    shared = depths.ndim == 1
    L, pd = g.finger_length, g.palm_depth
    for e, x, ay, _ in _slab_pairs(coarse, R, origins, group, 0.5 * g.palm_height - graze):
        keep = (ay <= 0.5 * g.palm_width - graze) & (x >= np.take(x_lo, e) - pd) & (x <= np.take(x_hi, e) - L)
        e, x = e[keep], x[keep, None]
        if not len(e):
            continue
        dd = depths[None, :] if shared else np.take(depths, e, axis=0)
        below_root = x <= dd - L - graze
        st = _runs(e)
        _scatter(palm, e, st, below_root & (x >= dd - L - pd + graze))
        _scatter(palm_sweep, e, st, below_root & (x >= dd - L - pd - a + graze))


def box_hits(
    R: np.ndarray,
    origins: np.ndarray,
    widths: np.ndarray,
    depths: np.ndarray,
    geometry: GripperGeometry,
    approach_distance: float,
    fine: np.ndarray,
    coarse: np.ndarray | None = None,
    count_closing: bool = False,
    group: np.ndarray | None = None,
    graze: float = GRAZE,
) -> BoxHits:
    """Box tests for K grasps: rotations R (K, 3, 3), origins (K, 3), widths (K, D), depths (D,) shared
    by all grasps or (K, D) per grasp.

    `fine` (N, 3) samples feed the fingers and the closing-region counts, `coarse` the palm (None: use
    `fine`). All share one frame (the object's or the world's); R's columns are the grasp axes in it.
    `group` (K,) labels grasps that share a rotation (e.g. view * A + angle): fewer, larger sorts;
    None treats every grasp as its own rotation. The collision boxes are shrunk by `graze` (the rule's
    tolerance); the closing region is not.
    """
    R = np.asarray(R, dtype=np.float64)
    origins = np.asarray(origins, dtype=np.float64)
    fine = np.asarray(fine, dtype=np.float64).reshape(-1, 3)
    coarse = fine if coarse is None else np.asarray(coarse, dtype=np.float64).reshape(-1, 3)
    K, D = widths.shape
    group = np.arange(K) if group is None else np.asarray(group)
    depths = np.asarray(depths, dtype=np.float64)
    shared = depths.ndim == 1
    dmin, dmax = float(depths.min()), float(depths.max())
    g = geometry
    L, a, ft = g.finger_length, float(approach_distance), g.finger_thickness

    if D > 8:
        raise ValueError(f"box_hits packs the depths into one byte: at most 8 depths, got {D}")
    # Per grasp, one byte per box kind with a bit per depth; pairs arrive grouped by grasp, so each
    # grasp's bits are one OR-reduction over its run of pairs.
    code = {k: np.zeros(K, dtype=np.uint8) for k in ("fingers", "finger_sweep", "palm", "palm_sweep")}
    counts = np.zeros((K, D), dtype=np.int32) if count_closing else None
    half_w = 0.5 * np.asarray(widths, dtype=np.float64)
    reach_y = half_w.max(axis=1) + ft  # outer face of the widest finger over the depths
    inner_y = half_w.min(axis=1)  # pairs inside every opening matter only for the counts
    x_lo = (np.full(K, dmin) if shared else depths.min(axis=1)) - L - a
    x_hi = np.full(K, dmax) if shared else depths.max(axis=1)

    gz = float(graze)
    fh = 0.5 * g.finger_height
    for e, x, ay, az in _slab_pairs(fine, R, origins, group, fh):
        keep = (ay <= np.take(reach_y, e)) & (x >= np.take(x_lo, e)) & (x <= np.take(x_hi, e))
        if counts is None:
            keep &= (ay >= np.take(inner_y, e)) & (az <= fh - gz)
        e, x, ay, az = e[keep], x[keep, None], ay[keep, None], az[keep, None]
        if not len(e):
            continue
        dd = depths[None, :] if shared else np.take(depths, e, axis=0)
        H = np.take(half_w, e, axis=0)
        band = (ay >= H + gz) & (ay <= H + ft - gz) & (az <= fh - gz)
        tip = x <= dd - gz
        finger = (x <= dd) & (x >= dd - L)
        st = _runs(e)
        _scatter(code["fingers"], e, st, band & tip & (x >= dd - L + gz))
        _scatter(code["finger_sweep"], e, st, band & tip & (x >= dd - L - a + gz))
        if counts is not None:
            counts[e[st]] += np.add.reduceat((ay < H) & finger, st, axis=0, dtype=np.int32)

    _palm_bits(coarse, R, origins, group, depths, x_lo, x_hi, g, a, code["palm"], code["palm_sweep"], gz)
    bit = np.uint8(1) << np.arange(D, dtype=np.uint8)
    out = {k: (v[:, None] & bit) != 0 for k, v in code.items()}
    return BoxHits(closing_count=counts, **out)


def table_hits(R_world: np.ndarray, t_world: np.ndarray, widths: np.ndarray, depths: np.ndarray,
               geometry: GripperGeometry, approach_distance: float, table_z: float = 0.0,
               graze: float = GRAZE) -> tuple[np.ndarray, np.ndarray]:
    """(collides, collides_path) of grasps against the table half-space z < table_z, by the one rule
    (boxes shrunk by `graze`).

    R_world (..., 3, 3) and t_world (..., 3) broadcast against widths and depths (..., D) after a new
    trailing depth axis is added to them (depths may also be (D,)). Exact for boxes against a plane.
    """
    g = geometry
    L, a, ft = g.finger_length, float(approach_distance), g.finger_thickness
    Rw = R_world[..., None, :, :]
    tw = t_world[..., None, :]
    d = np.asarray(depths, dtype=np.float64)
    zeros = np.zeros_like(widths)

    def hit(cx, cy, hx, hy, hz):
        c = np.stack(np.broadcast_arrays(cx, cy, zeros), axis=-1)
        h = np.stack(np.broadcast_arrays(hx + zeros, hy + zeros, hz + zeros), axis=-1)
        return plane_hits(Rw, tw, c, np.maximum(h - graze, 1e-5), table_z)

    wy = 0.5 * widths + 0.5 * ft
    fh = g.finger_height / 2
    finger = hit(d - L / 2, wy, L / 2, ft / 2, fh) | hit(d - L / 2, -wy, L / 2, ft / 2, fh)
    fsweep = hit(d - (L + a) / 2, wy, (L + a) / 2, ft / 2, fh) | hit(d - (L + a) / 2, -wy, (L + a) / 2, ft / 2, fh)
    pd = g.palm_depth
    palm = hit(d - L - pd / 2, 0.0, pd / 2, g.palm_width / 2, g.palm_height / 2)
    psweep = hit(d - L - (pd + a) / 2, 0.0, (pd + a) / 2, g.palm_width / 2, g.palm_height / 2)
    collides = finger | palm
    path = fsweep | psweep | collides
    return collides, path


def finger_centres(R: np.ndarray, t: np.ndarray, w: np.ndarray, d: np.ndarray, geometry: GripperGeometry,
                    back: float) -> np.ndarray:
    """(2, N, 3) finger-box centres in the frame of R/t, shifted `back` along -x (pre-grasp)."""
    L, ft = geometry.finger_length, geometry.finger_thickness
    out = []
    for side in (-1.0, 1.0):
        c = np.stack([d - L / 2 - back, side * (w / 2 + ft / 2), np.zeros_like(w)], axis=-1)
        out.append(np.einsum("nij,nj->ni", R, c) + t)
    return np.stack(out)


def points_in_closing_region(points: np.ndarray, grasps: GraspSet, geometry: GripperGeometry,
                             chunk_pairs: int = 20_000_000) -> np.ndarray:
    """Number of `points` (N, 3, same frame as the grasps) inside each grasp's closing region.

    graspnetAPI's evaluation calls a grasp empty when fewer than 10 scene points lie there
    (docs/design.md §10); the region is `GripperGeometry.closing_region(width, depth)`, with each grasp's own
    width and depth.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(grasps)
    counts = np.zeros(n, dtype=np.int64)
    if n == 0 or len(pts) == 0:
        return counts
    L = geometry.finger_length
    step = max(1, chunk_pairs // max(1, len(pts)))
    for s in range(0, n, step):
        R = grasps.rotation[s:s + step]
        t = grasps.translation[s:s + step]
        w = geometry.clip_width(grasps.width[s:s + step])
        d = grasps.depth[s:s + step]
        q = np.einsum("nij,pi->npj", R, pts) - np.einsum("nij,ni->nj", R, t)[:, None, :]
        inside = (q[..., 0] >= (d - L)[:, None]) & (q[..., 0] <= d[:, None])
        inside &= np.abs(q[..., 1]) <= 0.5 * w[:, None]
        inside &= np.abs(q[..., 2]) <= 0.5 * geometry.finger_height
        counts[s:s + step] = inside.sum(axis=1)
    return counts
