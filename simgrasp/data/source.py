"""Where the training side gets one scene's labels: `LabelRows` and the providers that fill it.

Owns `LabelRows` (the label-table columns training needs, observed and clean side by side, the unit
masks of a unit overlay, plus the label grid and the object poses) and `DatasetLabels`, the default
provider, which reads them through the dataset's own readers (`simgrasp.io.labels`,
`simgrasp.io.overlays.unit_masks` / `observed_labels`, numpy only, never mujoco). Anything callable as
``provider(scene_id) -> LabelRows`` works as a provider (tests build them in memory).

Scores here are friction coefficients mu (GraspNet's semantics; smaller = better) with NaN for "no mu
succeeds"; `score_known` is False where the score is unknown (a physical score of a cell the physics
stage did not verify). Score sources (docs/design.md §9): "analytic" (force closure of every valid
cell), "physical" (verified cells only; the rest unknown) and "hybrid" (physical where verified,
analytic elsewhere); `score_from_physics` marks the rows whose clean score is a physics verdict.
Training turns them into GraspNet's label score 1.1 - mu (`simgrasp.data.grid`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simgrasp.core.errors import DatasetError, InputError
from simgrasp.io.overlays import DEFAULT_SCORE_SOURCE


@dataclass(frozen=True, eq=False)
class LabelRows:
    """One scene's annotated grasps (rows = the label table's rows) on its candidate grid.

    Grid: `views` (V, 3) object-frame view directions (approach = -view), `angles` (A,) in-plane
    angles over [0, pi), `depths` (D,) m. Grasp points: `point_object_id` (P,), `points_world` (P, 3).
    Rows: `point_index`, `view_index`, `depth_index` (cell coordinates; the angle is per version),
    then the clean labels (`angle_clean`, `width_clean` m, `score_clean` mu) and the observed ones
    (`observed` False = the overlay hid the row; `angle_obs`, `width_obs`, `score_obs`).
    `T_world_object` (O, 4, 4) holds the scene's object poses (object id = index).
    Unit overlay (`simgrasp.io.overlays`): `hidden_units` (P, V) bool, the (point, view) units whose
    ground truth is missing (every cell and every target they feed); `scaled_units` (P, V) bool, the
    units whose rotation and width targets are multiplied by `noise_factor`. None: no unit overlay.
    """

    views: np.ndarray
    angles: np.ndarray
    depths: np.ndarray
    point_object_id: np.ndarray
    points_world: np.ndarray
    T_world_object: np.ndarray
    point_index: np.ndarray
    view_index: np.ndarray
    depth_index: np.ndarray
    angle_clean: np.ndarray
    width_clean: np.ndarray
    score_clean: np.ndarray
    score_known: np.ndarray
    observed: np.ndarray
    angle_obs: np.ndarray
    width_obs: np.ndarray
    score_obs: np.ndarray
    score_from_physics: np.ndarray | None = None  # (N,) bool; None: no row is a physics verdict
    hidden_units: np.ndarray | None = None  # (P, V) bool
    scaled_units: np.ndarray | None = None  # (P, V) bool
    noise_factor: float = 1.0

    _ROW_FIELDS = ("point_index", "view_index", "depth_index", "angle_clean", "width_clean", "score_clean",
                   "score_known", "observed", "angle_obs", "width_obs", "score_obs")

    def __post_init__(self) -> None:
        n = len(self.point_index)
        if self.score_from_physics is None:
            object.__setattr__(self, "score_from_physics", np.zeros(n, dtype=bool))
        for name in ("hidden_units", "scaled_units"):
            m = getattr(self, name)
            want = (len(self.point_object_id), len(self.views))
            if m is None:
                object.__setattr__(self, name, np.zeros(want, dtype=bool))
            elif np.shape(m) != want:
                raise InputError(f"LabelRows.{name} has shape {np.shape(m)}, expected {want} (points, views)")
        for name in self._ROW_FIELDS:
            v = np.asarray(getattr(self, name))
            if v.shape != (n,):
                raise InputError(f"LabelRows.{name} has shape {v.shape}, expected ({n},) like point_index")
        if np.shape(self.score_from_physics) != (n,):  # type: ignore[arg-type]  # optional field checked where it is set
            raise InputError(f"LabelRows.score_from_physics has shape {np.shape(self.score_from_physics)}, "  # type: ignore[arg-type]  # optional field checked where it is set
                             f"expected ({n},)")
        p = len(self.point_object_id)
        if self.points_world.shape != (p, 3):
            raise InputError(f"LabelRows.points_world has shape {self.points_world.shape}, expected ({p}, 3)")
        v, a, d = len(self.views), len(self.angles), len(self.depths)  # type: ignore[assignment]  # v is reused for a count after the loop over arrays
        for name, hi in (("point_index", p), ("view_index", v), ("depth_index", d), ("angle_clean", a),
                         ("angle_obs", a)):
            arr = np.asarray(getattr(self, name))
            if n and (arr.min() < 0 or arr.max() >= hi):
                raise InputError(f"LabelRows.{name} must lie in [0, {hi}); got [{arr.min()}, {arr.max()}]")
        if p and (self.point_object_id.min() < 0 or self.point_object_id.max() >= len(self.T_world_object)):
            raise InputError(f"LabelRows.point_object_id refers to objects beyond the {len(self.T_world_object)} "
                             "poses in T_world_object")

    def __len__(self) -> int:
        return len(self.point_index)

    @property
    def changed(self) -> np.ndarray:
        """Rows the overlay hid or changed: hidden rows, rows of hidden or scaled units, rows whose observed
        values differ from the clean ones."""
        same_score = (self.score_obs == self.score_clean) | (np.isnan(self.score_obs) & np.isnan(self.score_clean))
        units = (self.hidden_units | self.scaled_units)[self.point_index, self.view_index]  # type: ignore[operator]  # unit masks are set for unit overlays, the only callers
        return (~self.observed | units | (self.angle_obs != self.angle_clean) | (self.width_obs != self.width_clean)
                | ~same_score)

    @staticmethod
    def clean(**arrays: np.ndarray) -> LabelRows:
        """LabelRows whose observed labels equal the clean ones (no overlay)."""
        a = dict(arrays)
        n = len(a["point_index"])
        a.setdefault("observed", np.ones(n, dtype=bool))
        a.setdefault("angle_obs", a["angle_clean"])
        a.setdefault("width_obs", a["width_clean"])
        a.setdefault("score_obs", a["score_clean"])
        a.setdefault("score_known", np.ones(n, dtype=bool))
        return LabelRows(**a)  # type: ignore[arg-type]  # LabelRows(**arrays): one dtype-less dict for fields of several types


LabelProvider = Callable[[int], LabelRows]


class DatasetLabels:
    """The default provider: labels (and an optional corruption overlay) of a labeled dataset on disk.

    score: "hybrid" (default, `DEFAULT_SCORE_SOURCE`), "physical" or "analytic". corruption: an overlay
    name under DATASET/corruptions, or None for the clean labels. A unit overlay (missing, noisy, ...)
    applies to any score source; a row overlay fixes its own, and asking for another one is an error.
    Not represented: row overlays that move grasp centres (`center_offset`); their rows keep the clean
    grasp point (a known limit of this provider).
    """

    def __init__(self, root: str | Path, score: str = DEFAULT_SCORE_SOURCE, corruption: str | None = None) -> None:
        from simgrasp.io import labels as io_labels
        from simgrasp.io import overlays as io_overlays

        if score not in io_overlays.SCORE_SOURCES:
            raise InputError(f"score source {score!r}; use one of {', '.join(io_overlays.SCORE_SOURCES)}")
        self.root = Path(root)
        self.score = score
        self.corruption = corruption
        self._labels, self._overlays = io_labels, io_overlays
        self.unit = None
        io_labels.read_labels_meta(self.root)  # a DatasetError naming the fix if the dataset is unlabeled
        if corruption is not None:
            meta = io_overlays.read_overlay_meta(self.root, corruption)
            self.unit = io_overlays.overlay_unit(meta)
            src = meta["config"].get("score_source", "physical")
            if self.unit == io_overlays.UNIT_ROW and src != score:
                raise DatasetError(f"overlay {corruption!r} corrupts the {src} scores but training asked for "
                                   f"{score} scores; pass --score {src} or make an overlay on {score} scores")

    def scene_ids(self) -> list[int]:
        return self._labels.labeled_scene_ids(self.root)

    def __call__(self, scene_id: int) -> LabelRows:
        lab = self._labels.load_scene_labels(self.root, scene_id)
        table = self._overlays.scored_label_table(lab, self.score)
        n = len(table)
        obs = np.ones(n, dtype=bool)
        angle_obs, width_obs, score_obs = table.angle_index, table.width, table.score
        units: dict[str, object] = {}
        if self.unit == self._overlays.UNIT_POINT_VIEW:
            m = self._overlays.unit_masks(self.root, scene_id, self.corruption)  # type: ignore[arg-type]  # corruption is not None on this branch
            units = {"hidden_units": m.hidden, "scaled_units": m.scaled, "noise_factor": m.factor}
        elif self.unit == self._overlays.UNIT_ROW:
            ol = self._overlays.observed_labels(self.root, scene_id, corruption=self.corruption)  # type: ignore[arg-type]  # corruption is not None on this branch
            obs = ol.observed.astype(bool)
            # Missing rows carry -1 / NaN observed values; the clean ones stand in (never read: observed=False).
            angle_obs = np.where(obs, ol.angle_index, table.angle_index)
            width_obs = np.where(obs, ol.width, table.width)
            score_obs = np.where(obs, ol.score, table.score)
        known = table.verified.astype(bool) if self.score == "physical" else np.ones(n, dtype=bool)
        physics = table.verified.astype(bool) if self.score in ("physical", "hybrid") else np.zeros(n, dtype=bool)
        return LabelRows(
            views=lab.views, angles=lab.angles, depths=lab.depths,
            point_object_id=lab.point_object_id.astype(np.int64), points_world=lab.points_world.astype(np.float64),
            T_world_object=lab.object_pose,
            point_index=table.point_index.astype(np.int64), view_index=table.view_index.astype(np.int64),
            depth_index=table.depth_index.astype(np.int64), angle_clean=table.angle_index.astype(np.int64),
            width_clean=table.width.astype(np.float32), score_clean=table.score.astype(np.float32),
            score_known=known, observed=obs, angle_obs=np.asarray(angle_obs).astype(np.int64),
            width_obs=np.asarray(width_obs).astype(np.float32), score_obs=np.asarray(score_obs).astype(np.float32),
            score_from_physics=physics, **units,  # type: ignore[arg-type]  # LabelRows(**units): one dict for fields of several types
        )
