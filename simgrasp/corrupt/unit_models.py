"""Unit corruption models: which (grasp point, view) units of a scene's candidate grid lose or distort
their ground truth (the paper's `missing` and `noisy`, and missing at random by object or visibility).

This module owns the selection maths of the unit models (`simgrasp.corrupt.spec` explains units). A
model is ``fn(grid: CleanGrid, rng, params) -> UnitObserved``; it is pure and never reads a label
value, so its selection is independent of scores, widths and outcomes by construction.

Why the unit is (point, view) with all its A x D cells (docs/design.md §7): the network's targets are
derived from groups of cells, and a hidden grasp must be missing for every target it feeds, with no
target recomputed from an observed remainder. A view target is a function of the A x D cells of its
(point, view); the angle target of (point, view, depth) is the best of its A angles; score, width and
tolerance are read at that best angle. Hiding whole (point, view) units makes each of these targets
either fully observed (then identical to clean) or fully hidden (then marked missing): 0 changed
targets by construction. A (point, view, angle, depth) unit would leave an angle target computed from
the surviving angles (a wrong label), or force it missing whenever any of its A angles is hidden
(1 - (1 - kappa)^A of the targets, 99.98 % at kappa 0.5 and A = 12).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.corrupt.spec import CleanGrid, UnitObserved, select_rows


def _out(hidden: np.ndarray | None = None, scaled: np.ndarray | None = None, shape: tuple[int, int] = (0, 0)
         ) -> UnitObserved:
    h = np.zeros(shape, dtype=bool) if hidden is None else hidden.reshape(shape)
    s = np.zeros(shape, dtype=bool) if scaled is None else scaled.reshape(shape)
    return UnitObserved(hidden=h, scaled=s, selected=h | s)


def missing(grid: CleanGrid, rng: np.random.Generator, params: dict[str, Any]) -> UnitObserved:
    """Paper 5.1, MCAR: a fraction kappa of the ground-truth units (every cell: rotation, width and
    score of successes, failures, collisions and empty grasps alike) becomes unobserved."""
    return _out(hidden=select_rows(rng, grid.n_units, params["kappa"], params["selection"]), shape=grid.shape)


def noisy(grid: CleanGrid, rng: np.random.Generator, params: dict[str, Any]) -> UnitObserved:
    """Paper 5.2: a fraction kappa of the units has its in-plane rotation and width multiplied by
    `factor` (applied to the rotation and width targets; scores, views and objectness stay clean)."""
    return _out(scaled=select_rows(rng, grid.n_units, params["kappa"], params["selection"]), shape=grid.shape)


def missing_object(grid: CleanGrid, rng: np.random.Generator, params: dict[str, Any]) -> UnitObserved:
    """Missing at random by object: a fraction kappa of the scene's objects (those with grasp points)
    is not annotated at all: every unit of its points is hidden."""
    objects = np.unique(grid.point_object_id)
    chosen = objects[select_rows(rng, len(objects), params["kappa"], params["selection"])]
    point_hidden = np.isin(grid.point_object_id, chosen)
    return _out(hidden=np.repeat(point_hidden[:, None], grid.n_views, axis=1), shape=grid.shape)


def missing_visibility(grid: CleanGrid, rng: np.random.Generator, params: dict[str, Any]) -> UnitObserved:
    """Missing at random by visibility: units of grasp points no camera view sees are hidden first.

    kappa None hides exactly the units of the invisible points; a kappa hides round(kappa * units):
    units of invisible points first (a random subset of them if there are more), then units of visible
    points at random to make up the count.
    """
    if grid.visible is None:
        raise InputError("missing-visibility needs per-point visibility (CleanGrid.visible)")
    invisible = np.repeat(~grid.visible[:, None], grid.n_views, axis=1).reshape(-1)
    kappa = params["kappa"]
    if kappa is None:
        return _out(hidden=invisible, shape=grid.shape)
    n = grid.n_units
    k = int(np.rint(kappa * n))
    # A random order inside each class (invisible first), then the first k units are hidden.
    order = rng.permutation(n)
    order = order[np.argsort(~invisible[order], kind="stable")]
    hidden = np.zeros(n, dtype=bool)
    hidden[order[:k]] = True
    return _out(hidden=hidden, shape=grid.shape)
