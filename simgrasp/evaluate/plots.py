"""PNG pictures of an evaluation that read at a glance: precision@k curves, physics success by object
family, and renders of executed grasps coloured by outcome.

Every figure has a title naming the run (datasets, scenes and views evaluated), one legend, and stays
within `MAX_WIDTH_PX` pixels: panels wrap into a grid instead of a long row. Matplotlib's Agg backend
is imported only inside the functions (the tables live in `simgrasp.evaluate.report`).
"""

from __future__ import annotations

import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simgrasp.io.atomic import atomic_write_bytes

DPI = 110
MAX_WIDTH_PX = 1600
MAX_COLS = 3
SUCCESS_RGBA = (0.10, 0.75, 0.20, 1.0)
FAIL_RGBA = (0.90, 0.12, 0.10, 1.0)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig: Any, path: Path) -> Path:
    """Save within MAX_WIDTH_PX (the figure is sized for it; no tight bbox, which would let it grow)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    _plt().close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def _grid(n: int, panel_w: float, panel_h: float) -> tuple[int, int, float, float]:
    """(rows, cols, fig width in, fig height in) of n panels, at most MAX_COLS wide and MAX_WIDTH_PX."""
    cols = max(1, min(MAX_COLS, n))
    rows = max(1, math.ceil(n / cols))
    width = min(cols * panel_w, MAX_WIDTH_PX / DPI)
    return rows, cols, width, rows * panel_h + 0.9


def planner_label(doc: dict[str, Any]) -> str:
    return str(doc["planner"].get("label") or doc["planner"].get("name"))


def run_title(docs: list[dict[str, Any]], what: str) -> str:
    """'<what>: <datasets> (<scenes> scenes x <views> views, splits ...)' of a set of results documents."""
    if not docs:
        return what
    d = docs[0]
    ds = d.get("dataset")
    names = [f"{Path(x).parent.name}/{Path(x).name}" for x in (ds if isinstance(ds, list) else [ds]) if x]
    agg = d.get("aggregate", {}).get("all", {})
    order = ("seen", "similar", "novel")
    splits = sorted((s for s in d.get("aggregate", {}) if s != "all"), key=lambda s: (order.index(s) if s in order
                                                                                     else len(order), s))
    parts = []
    if names:
        parts.append(" + ".join(names))
    if agg:
        parts.append(f"{agg.get('scenes', '?')} scenes, {agg.get('views', '?')} views")
    if splits:
        parts.append("splits " + ", ".join(splits))
    return f"{what}: {'; '.join(parts)}" if parts else what


def plot_precision(docs: list[dict[str, Any]], path: Path, title: str | None = None) -> Path:
    """precision@k per friction mu, one panel per planner in a grid, pooled over every evaluated view."""
    plt = _plt()
    docs = [d for d in docs if "all" in d["aggregate"]]
    rows, cols, w, h = _grid(len(docs), 4.4, 3.0)
    fig, axes = plt.subplots(rows, cols, figsize=(w, h), squeeze=False, sharex=True, sharey=True)
    handles: list[Any] = []
    for ax, d in zip(axes.flat, docs):
        p = np.array(d["aggregate"]["all"]["precision_mean"])
        fr = d["config"]["ap"]["friction"]
        k = np.arange(1, p.shape[0] + 1)
        lines = [ax.plot(k, p[:, m], label=f"μ ≤ {mu:g}", color=plt.cm.viridis(m / max(1, len(fr) - 1)))[0]
                 for m, mu in enumerate(fr)]
        handles = handles or lines
        ap = d["aggregate"]["all"].get("AP")
        ax.set_title(f"{planner_label(d)}" + (f"  (AP {ap:.1f})" if ap is not None else ""), fontsize=10)
        ax.grid(alpha=0.3)
        ax.set_ylim(0, 1)
    spare = list(axes.flat[len(docs):])
    for ax in spare:
        ax.set_visible(False)
    for c in range(cols):  # x labels on the lowest drawn panel of each column
        col = [axes[r, c] for r in range(rows) if axes[r, c].get_visible()]
        if col:
            col[-1].xaxis.set_tick_params(labelbottom=True)
            col[-1].set_xlabel("k (top-k grasps of a view)")
    for ax in axes[:, 0]:
        ax.set_ylabel("precision@k")
    fig.suptitle(title or run_title(docs, "precision@k"), fontsize=11)
    legend = {"handles": handles, "fontsize": 9, "frameon": False, "title": "success when force closure holds at",
                  "title_fontsize": 9}
    if spare:  # the legend takes the first empty slot of the grid
        spare[0].set_visible(True)
        spare[0].axis("off")
        spare[0].legend(loc="center", ncol=2, **legend)
        fig.tight_layout(rect=(0, 0, 1, 0.95))
    else:
        fig.legend(loc="lower center", ncol=len(handles), **legend)
        fig.tight_layout(rect=(0, 0.1 if rows == 1 else 0.06, 1, 0.95))
    return _png(fig, path)


def plot_success_by_family(docs: list[dict[str, Any]], path: Path, title: str | None = None) -> Path | None:
    """Physics success rate of executed grasps by object family, one bar per planner in each group."""
    rows = [(planner_label(d), d["aggregate"].get("all", {}).get("physics", {}).get("success_by_family"))
            for d in docs]
    rows = [(n, r) for n, r in rows if r]
    if not rows:
        return None
    plt = _plt()
    fams = sorted({f for _, r in rows for f in r})
    width_in = min(max(6.0, 0.5 * len(fams) * len(rows) + 2.5), MAX_WIDTH_PX / DPI)
    fig, ax = plt.subplots(figsize=(width_in, 3.8))
    w = 0.8 / len(rows)
    for i, (name, r) in enumerate(rows):
        ax.bar(np.arange(len(fams)) + i * w, [100 * r.get(f, {}).get("success_rate", 0.0) for f in fams], w, label=name)
    ax.set_xticks(np.arange(len(fams)) + 0.4 - w / 2)
    ax.set_xticklabels(fams, rotation=30 if len(fams) > 6 else 0, ha="right" if len(fams) > 6 else "center",
                       fontsize=8)
    ax.set_ylabel("physics success of the top-k (%)")
    ax.set_ylim(0, 100)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=min(len(rows), 5), loc="upper center", bbox_to_anchor=(0.5, -0.18), frameon=False)
    ax.set_title(title or run_title(docs, "physics success by object family"), fontsize=10)
    fig.tight_layout()
    return _png(fig, path)


@dataclass(frozen=True, eq=False)
class ExecutedPanel:
    """One planner's executed grasps in one scene view, rendered."""

    image: np.ndarray  # (H, W, 3) uint8
    planner: str
    scene: str  # e.g. "scene 0 (seen), view 0"
    success: np.ndarray  # (K,) bool, in rank order
    reasons: tuple[str, ...] = ()


def outcome_overlays(grasps: Any, success: np.ndarray) -> list:
    """Gripper outlines of `grasps` (sensing.pictures) coloured by outcome: green success, red failure."""
    from simgrasp.sensing.pictures import grasp_overlays

    ov = grasp_overlays(grasps)
    if not len(grasps):
        return []
    per = len(ov) // len(grasps)  # the outline's boxes of grasp k are contiguous
    rgba = [SUCCESS_RGBA if s else FAIL_RGBA for s in np.asarray(success, dtype=bool)]
    return [dataclasses.replace(o, rgba=rgba[k // per]) for k, o in enumerate(ov)]


def render_outcomes(spec: Any, library: Any, grasps: Any, success: np.ndarray, size: tuple[int, int] = (640, 480),
                    azimuth_deg: float = -60.0, elevation_deg: float = 50.0, distance: float = 0.5) -> np.ndarray:
    """(H, W, 3) uint8 render of the scene with `grasps` drawn in their outcome colours."""
    from simgrasp.sensing.camera import CameraConfig, free_view_pose
    from simgrasp.sensing.render import SceneRenderer, render_model

    cam = CameraConfig().scaled(*size)
    x0, x1, y0, y1 = spec.workspace_xy
    T = free_view_pose(azimuth_deg, elevation_deg, distance, ((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
    ov = outcome_overlays(grasps, success)
    model, data = render_model(spec, library, cam)
    with SceneRenderer(model, data, cam, max_geom=1000 + len(ov)) as r:
        return r.rgb(T, ov)


def plot_executed_grasps(panels: list[ExecutedPanel], path: Path, title: str) -> Path:
    """Renders of several planners' executed grasps side by side, one legend (colour = outcome).

    The scene goes into each panel's title only when the panels show different scenes (else the title).
    """
    from matplotlib.patches import Patch

    plt = _plt()
    h0, w0 = panels[0].image.shape[:2]
    rows, cols, w, _ = _grid(len(panels), 7.5 if len(panels) == 1 else 4.8, 1.0)
    one_scene = len({p.scene for p in panels}) == 1
    title_h = 0.6 if one_scene else 0.8
    fig, axes = plt.subplots(rows, cols, figsize=(w, rows * ((w / cols) * h0 / w0 + title_h) + 1.0), squeeze=False,
                             layout="constrained")
    for ax, p in zip(axes.flat, panels):
        ax.imshow(p.image)
        k = len(p.success)
        ax.set_title(f"{p.planner}: {int(np.sum(p.success))}/{k} held" + ("" if one_scene else f"\n{p.scene}"),
                     fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    fig.suptitle(title + (f"\n{panels[0].scene}" if one_scene and panels[0].scene not in title else ""),
                 fontsize=11)
    fig.legend(handles=[Patch(color=SUCCESS_RGBA, label="success: lifted and held through the shake"),
                        Patch(color=FAIL_RGBA, label="failure: collided, closed on air, dropped, slipped or lifted "
                              "another object")],
               loc="outside lower center", ncol=2 if w >= 12 else 1, fontsize=9, frameon=False)
    return _png(fig, path)
