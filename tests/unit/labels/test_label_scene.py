"""Labels where the answer is known (a lone box on the table) and the physics sampling rule."""

from __future__ import annotations

import numpy as np
import pytest
from label_helpers import lone_box_spec, tiny_config

from simgrasp.core.vocabulary import REASONS, SUCCESS
from simgrasp.gripper.geometry import GripperGeometry
from simgrasp.io import labels as fmt


@pytest.fixture(scope="module")
def box_labels(cube_library, label_cache):
    """Analytic labels (no physics) of a lone 5 cm cube, with the analytic rows they came from."""
    from simgrasp.candidates.scene import label_scene_analytic
    from simgrasp.labels.scene import label_scene

    spec = lone_box_spec(cube_library)
    cfg = tiny_config(label_cache, budget=0)
    labels, stats = label_scene(spec, cube_library, cfg, scene_seed=1)
    al = label_scene_analytic(spec, cube_library, cfg.candidates)
    return spec, cfg, labels, stats, al


def test_layout_matches_analytic_rows(box_labels):
    _spec, _cfg, L, stats, al = box_labels
    assert L.n_cells == len(al) == stats["candidates"]
    assert len(L.phys_cell) == 0  # budget 0: nothing verified, nothing guessed
    cells = np.arange(L.n_cells)
    R, t, d = L.cell_poses(cells)
    np.testing.assert_allclose(R, al.rotation, atol=1e-9)
    np.testing.assert_allclose(t, al.translation, atol=1e-6)
    np.testing.assert_array_equal(d, al.depth)
    _p, v, a, dd = L.cell_indices(cells)
    np.testing.assert_array_equal(v, al.view_index)
    np.testing.assert_array_equal(a, al.angle_index)
    np.testing.assert_array_equal(dd, al.depth_index)
    np.testing.assert_array_equal(L.valid.reshape(-1), al.valid)


def test_centre_grasps_across_a_face_close_and_succeed(cube_library, label_cache):
    """Top-down grasps at the top face's centre, closing along a face normal: force closure at the
    smallest mu, and they hold in MuJoCo; the grid's cells nearest to them agree."""
    from simgrasp.candidates.scene import label_grasps_analytic, label_scene_analytic
    from simgrasp.core.grasp import GraspSet
    from simgrasp.labels.scene import analytic_arrays, physics_stage

    spec = lone_box_spec(cube_library)
    cfg = tiny_config(label_cache, budget=0).replace(
        candidates=tiny_config(label_cache).candidates.replace(n_points=64, n_views=60))
    x = np.array([0.0, 0.0, -1.0])
    rots = [np.stack([x, y, np.cross(x, y)], axis=1) for y in ([1.0, 0, 0], [0, 1.0, 0])]
    n = len(rots)
    g = GraspSet(np.ones(n), np.full(n, 0.1), np.full(n, 0.02), np.full(n, 0.02), np.array(rots),
                 np.tile([0.0, 0.0, 0.05], (n, 1)), np.zeros(n, np.int64))
    al = label_grasps_analytic(g, spec, cube_library, cfg.candidates)
    assert np.all(al.valid)
    np.testing.assert_allclose(al.fc_score, 0.2)
    np.testing.assert_allclose(al.width, 0.05 + cfg.candidates.width_margin, atol=1e-3)
    phys, _ = physics_stage(spec, cube_library, al, np.arange(n), np.ones(n, np.float32), cfg)
    assert np.all(phys["phys_outcome"] == SUCCESS), [REASONS[r] for r in phys["phys_reason"]]
    np.testing.assert_allclose(phys["phys_score"], 0.2)  # the lowest mu of the list already holds a 5 cm cube

    # The grid: cells within 1.5 cm of the top centre, approach within 20 deg of straight down and
    # closing within 15 deg of a face normal are valid and force-closed at mu <= tan(15 deg) rounded up.
    grid = label_scene_analytic(spec, cube_library, cfg.candidates)
    L = fmt.SceneLabels(**analytic_arrays(spec, grid, cfg),
                        **physics_stage(spec, cube_library, grid, np.zeros(0, np.int64), np.zeros(0, np.float32),
                                        cfg)[0])
    R, t, d = L.cell_poses(np.arange(L.n_cells))
    near = (np.linalg.norm(t[:, :2], axis=1) < 0.015) & (t[:, 2] > 0.049) & (d >= 0.015)
    down = R[:, 2, 0] < -np.cos(np.radians(20))
    along = np.max(np.abs(R[:, :2, 1]), axis=1) > np.cos(np.radians(15))
    pick = np.flatnonzero(near & down & along)
    assert len(pick) >= 2
    assert np.all(L.valid.reshape(-1)[pick])
    assert np.all(L.fc_score.reshape(-1)[pick] <= 0.4 + 1e-6)


def test_fingers_in_the_table_are_colliding(box_labels):
    """Independent of the analytic code: any cell whose finger boxes reach 1 mm below the table top."""
    _spec, _cfg, L, _stats, _al = box_labels
    g = GripperGeometry()
    R, t, d = L.cell_poses(np.arange(L.n_cells))
    w = L.width.reshape(-1).astype(np.float64)
    half = 0.5 * np.array([g.finger_length, g.finger_thickness, g.finger_height])
    low = np.full(len(t), np.inf)
    for side in (-1, 1):
        c = np.stack([d - 0.5 * g.finger_length, side * (0.5 * np.nan_to_num(w) + 0.5 * g.finger_thickness),
                      np.zeros(len(d))], axis=1)
        cz = t[:, 2] + np.einsum("nj,nj->n", R[:, 2, :], c)
        low = np.minimum(low, cz - np.abs(R[:, 2, :]) @ half)
    into_table = low < -1e-3
    assert into_table.sum() > 50
    flags = L.flags.reshape(-1)
    assert np.all(flags[into_table] & fmt.FLAG_COLLIDES)
    assert not np.any(L.valid.reshape(-1)[into_table])
    from_below = R[:, 2, 0] > 0.5  # approaching upwards from under the table
    assert np.all(flags[from_below] & fmt.FLAG_COLLIDES)


def test_physics_budget_is_stratified_and_deterministic(cube_library, label_cache):
    from simgrasp.candidates.scene import label_scene_analytic
    from simgrasp.labels.scene import select_cells

    spec = lone_box_spec(cube_library, name="bar")
    cfg = tiny_config(label_cache, budget=20)
    al = label_scene_analytic(spec, cube_library, cfg.candidates)
    a, wa = select_cells(al, cfg, 7)
    b, _ = select_cells(al, cfg, 7)
    c, _ = select_cells(al, cfg, 8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert len(a) == 20 and np.all(np.diff(a) > 0) and np.all(al.valid[a])
    fc = al.fc_score[a]
    assert np.isfinite(fc).any() and (~np.isfinite(fc)).any()  # likely positives and negatives both in
    # Weights reweight to the population: they sum to the number of valid cells.
    assert abs(wa.sum() - al.valid.sum()) < 1e-3 * al.valid.sum()


def test_water_fill():
    from simgrasp.labels.sampling import water_fill

    np.testing.assert_array_equal(water_fill(np.array([1, 10, 10]), 9), [1, 4, 4])
    np.testing.assert_array_equal(water_fill(np.array([3, 3]), 100), [3, 3])
    np.testing.assert_array_equal(water_fill(np.array([5, 5, 5]), 2), [1, 1, 0])
    assert water_fill(np.array([0, 0]), 5).sum() == 0


def test_stored_rows_are_the_engines_trials(cube_library, label_cache):
    """The stage stores the largest-mu trial's outcome and a score the tested outcomes bracket."""
    from simgrasp.candidates.scene import label_scene_analytic
    from simgrasp.labels.scene import physics_stage, select_cells
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.trials import run_trials

    spec = lone_box_spec(cube_library, name="bar", yaw=0.4)
    cfg = tiny_config(label_cache, budget=8)
    al = label_scene_analytic(spec, cube_library, cfg.candidates)
    cells, w = select_cells(al, cfg, 3)
    phys, _ = physics_stage(spec, cube_library, al, cells, w, cfg)
    g = al.to_graspset(score=np.zeros(len(al)), mask=cells)
    top = run_trials(TrialModel(spec, cube_library, cfg.trial_config()), g, None, cfg.physics_friction[-1])
    np.testing.assert_array_equal(phys["phys_outcome"], top.outcome)
    np.testing.assert_array_equal(phys["phys_reason"], top.reason)
    tested = phys["phys_tested"]
    assert np.all(tested[:, -1] >= 0)  # the largest mu always runs
    assert np.all((tested >= 0).sum(axis=1) == phys["phys_trials"])
    mus = np.asarray(cfg.physics_friction)
    for k in np.flatnonzero(np.isfinite(phys["phys_score"])):
        i = int(np.nonzero(np.isclose(mus, phys["phys_score"][k]))[0][0])
        assert tested[k, i] == 0 and (i == 0 or tested[k, i - 1] in (1, 2))  # the bisection's bracket