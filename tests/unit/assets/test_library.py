"""The shipped built-in library: intact (manifest hashes), built from the current catalogue, splits as
docs/design.md §4 says, physically sound (watertight meshes, mass = volume x density, every object's
hulls load in MuJoCo and the object comes to rest on a plane) and rebuilt byte for byte."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from simgrasp.assets.build import NOVEL, SEEN, BuildConfig, build_library, build_object, plan_objects
from simgrasp.assets.library import Library, default_library_dir
from simgrasp.assets.objects import load_mesh
from simgrasp.io.meta import config_to_dict

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def lib() -> Library:
    return Library.load(default_library_dir())


def test_shipped_files_match_the_manifest(lib):
    assert lib.verify() == []
    on_disk = {p.relative_to(lib.root).as_posix() for p in lib.root.rglob("*.obj")}
    assert on_disk == set(lib.files), "files on disk and in the manifest differ; rebuild with `simgrasp assets build`"
    size = sum(p.stat().st_size for p in lib.root.rglob("*") if p.is_file())
    assert size < 20e6


def test_shipped_library_is_the_current_catalogue(lib):
    assert lib.meta["config"] == config_to_dict(BuildConfig()), (
        "the catalogue in simgrasp/assets/build.py changed; rebuild with `simgrasp assets build`"
    )
    planned = {j.name: j for j in plan_objects(BuildConfig())}
    assert set(planned) == {o.name for o in lib.objects}
    for o in lib.objects:
        j = planned[o.name]
        assert (o.family, o.split, o.params, o.seed, o.density_kg_m3, o.friction) == (
            j.family, j.split, j.params, j.seed, j.density_kg_m3, j.friction)


def test_assets_list_json_shows_the_splits():
    res = subprocess.run([sys.executable, "-m", "simgrasp", "assets", "list", "--json"], capture_output=True,
                         text=True, cwd=ROOT, check=True)
    rows = json.loads(res.stdout)
    for r in rows:
        assert {"name", "split", "family", "extents_m", "mass_kg", "n_hulls"} <= set(r)
        assert len(r["extents_m"]) == 3 and r["mass_kg"] > 0 and r["n_hulls"] >= 1
    count = {s: sum(r["split"] == s for r in rows) for s in ("seen", "similar", "novel")}
    assert count["seen"] >= 40 and count["similar"] >= 15 and count["novel"] >= 15, count
    fam = {s: {r["family"] for r in rows if r["split"] == s} for s in ("seen", "similar", "novel")}
    assert len(fam["seen"] | fam["novel"]) >= 10
    assert len(fam["novel"]) >= 3 and not (fam["novel"] & fam["seen"])
    assert fam["similar"] <= fam["seen"]


def test_similar_parameters_lie_outside_the_seen_ranges(lib):
    seen = {s.family: {p.name: p for p in s.params} for s in SEEN}
    for o in lib.by_split("seen"):
        for k, v in o.params.items():
            assert seen[o.family][k].contains(v), (o.name, k, v)
    for o in lib.by_split("similar"):
        outside = [k for k, v in o.params.items() if not seen[o.family][k].contains(v)]
        assert outside, f"{o.name}: every parameter is inside the seen ranges"


def test_gripper_sized(lib):
    # Most objects fit a 10 cm opening in some direction with a 1.5-8 cm width; a few are too wide.
    mins = np.array([min(o.extents_m) for o in lib.objects])
    maxs = np.array([max(o.extents_m) for o in lib.objects])
    assert np.mean((mins >= 0.015) & (mins <= 0.08)) > 0.8
    assert np.all(mins < 0.1)
    assert np.sum(maxs > 0.1) >= 5


def test_meshes_watertight_and_mass_from_volume(lib):
    for o in lib.objects:
        m = load_mesh(lib.root, o.collision_mesh)
        assert m.is_watertight and m.is_winding_consistent, o.name
        assert np.linalg.norm(m.center_mass) < 1e-5, o.name
        assert m.volume == pytest.approx(o.volume_m3, rel=1e-4), o.name
        assert o.mass_kg == pytest.approx(o.volume_m3 * o.density_kg_m3, rel=1e-9), o.name
        assert 0.001 < o.mass_kg < 1.0, o.name
        ixx, iyy, izz, ixy, ixz, iyz = o.inertia_kg_m2
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        assert np.all(np.linalg.eigvalsh(inertia) > 0), o.name
        for h in o.hulls:
            hull = load_mesh(lib.root, h)
            assert hull.volume == pytest.approx(hull.convex_hull.volume, rel=1e-3), (o.name, h)
        if o.primitive is not None or o.family in ("superquadric", "convex_blob"):
            # Convex shapes collide their own exact hull, no CoACD approximation.
            assert len(o.hulls) == 1, o.name
            assert load_mesh(lib.root, o.hulls[0]).volume == pytest.approx(m.volume, rel=1e-3), o.name


def _drop_scene(lib: Library, rng: np.random.Generator) -> tuple[str, list[np.ndarray]]:
    """One MJCF with every object on a 25 cm grid, tilted at random and 3 cm above a plane."""
    side = int(np.ceil(np.sqrt(len(lib))))
    assets, bodies, starts = [], [], []
    for k, o in enumerate(lib.objects):
        ax = np.r_[rng.normal(size=2), 0.0]
        ax /= np.linalg.norm(ax)
        ang = rng.uniform(0.0, 0.4)
        q = np.r_[np.cos(ang / 2), np.sin(ang / 2) * ax]
        verts = load_mesh(lib.root, o.collision_mesh).vertices @ trimesh.transformations.quaternion_matrix(q)[:3, :3].T
        pos = np.array([(k % side) * 0.25, (k // side) * 0.25, 0.03 - verts[:, 2].min()])
        starts.append(pos)
        geoms = []
        for j, h in enumerate(o.hulls):
            assets.append(f'<mesh name="{o.name}_{j}" file="{h}"/>')
            geoms.append(f'<geom type="mesh" mesh="{o.name}_{j}" friction="{o.friction} 0.005 0.0001"/>')
        inertia = " ".join(f"{v:.10g}" for v in o.inertia_kg_m2)
        bodies.append(
            f'<body name="{o.name}" pos="{pos[0]} {pos[1]} {pos[2]}" quat="{q[0]} {q[1]} {q[2]} {q[3]}">'
            f'<freejoint/><inertial pos="0 0 0" mass="{o.mass_kg:.10g}" fullinertia="{inertia}"/>'
            + "".join(geoms) + "</body>"
        )
    xml = (
        f'<mujoco><compiler meshdir="{lib.root}"/>'
        '<option timestep="0.002" integrator="implicitfast" cone="elliptic"/>'
        f'<asset>{"".join(assets)}</asset><worldbody><geom type="plane" size="5 5 0.1"/>'
        f'{"".join(bodies)}</worldbody></mujoco>'
    )
    return xml, starts


def test_every_object_loads_in_mujoco_and_comes_to_rest(lib):
    mujoco = pytest.importorskip("mujoco")
    xml, starts = _drop_scene(lib, np.random.default_rng(0))
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    while data.time < 2.5:
        mujoco.mj_step(model, data)
    n = len(lib)
    qpos, qvel = data.qpos.reshape(n, 7), data.qvel.reshape(n, 6)
    for k, o in enumerate(lib.objects):
        lin, ang = np.linalg.norm(qvel[k, :3]), np.linalg.norm(qvel[k, 3:])
        assert lin < 0.01 and ang < 0.2, f"{o.name} still moving: {lin:.4f} m/s, {ang:.3f} rad/s"
        # Resting on the plane: its lowest point touches z = 0 (within contact softness).
        R = trimesh.transformations.quaternion_matrix(qpos[k, 3:])[:3, :3]
        low = (load_mesh(lib.root, o.collision_mesh).vertices @ R.T)[:, 2].min() + qpos[k, 2]
        assert -0.003 < low < 0.002, f"{o.name}: lowest point at {low:.4f} m, not on the plane"
        assert np.linalg.norm(qpos[k, :2] - starts[k][:2]) < 0.1, f"{o.name} rolled away"


def _small_catalogue() -> tuple:
    keep = {"box", "superquadric", "bottle"}
    return tuple(replace(s, count=1) for s in SEEN if s.family in keep) + tuple(
        replace(s, count=1) for s in NOVEL if s.family == "star_prism")


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_rebuild_is_byte_identical_and_independent_of_workers(tmp_path):
    cfg = BuildConfig(catalogue=_small_catalogue())
    # Separate caches, so CoACD really runs twice.
    a = build_library(cfg, out=tmp_path / "a", workers=1, cache_dir=tmp_path / "cache_a", progress=False)
    b = build_library(cfg, out=tmp_path / "b", workers=2, cache_dir=tmp_path / "cache_b", progress=False)
    assert a["timings"]["coacd_runs"] == b["timings"]["coacd_runs"] == 2
    assert a["hash"] == b["hash"]
    ta, tb = _tree(tmp_path / "a"), _tree(tmp_path / "b")
    assert ta.keys() == tb.keys() and all(ta[k] == tb[k] for k in ta)
    assert a["splits"] == {"seen": 3, "novel": 1}


def test_shipped_objects_rebuild_to_the_same_bytes(lib, tmp_path):
    cfg = BuildConfig()
    jobs = {j.name: j for j in plan_objects(cfg)}
    for name in ("seen_box_00", "seen_superquadric_00", "seen_bottle_00"):
        record, _ = build_object(jobs[name], tmp_path, cfg.decomposition, cache_dir=tmp_path / "cache")
        assert record.to_json() == lib.get(name).to_json()
        for rel in (record.visual_mesh, record.collision_mesh, *record.hulls):
            assert (tmp_path / rel).read_bytes() == lib.path(rel).read_bytes(), rel


def test_open_containers_stay_open_in_the_hulls(lib):
    # CoACD must not fill a cup's cavity, or grasps inside the rim and objects dropped in would be wrong.
    for o in lib.objects:
        if o.family not in ("cup", "mug", "bowl"):
            continue
        lo, hi = load_mesh(lib.root, o.collision_mesh).bounds[:, 2]
        # The axis sits at x = y = 0 up to the mug handle's few-mm COM shift; 70 % up is inside the cavity.
        p = np.array([[0.0, 0.0, lo + 0.7 * (hi - lo)]])
        assert not any(load_mesh(lib.root, h).contains(p)[0] for h in o.hulls), o.name


def test_last_bit_noise_does_not_change_the_shipped_bytes(lib, tmp_path, monkeypatch):
    """Another CPU or BLAS build computes the same shapes up to their last bits; the written object must
    not change (vertices quantised before mass properties and hulls, derived values rounded)."""
    import simgrasp.assets.build as build_mod

    real = build_mod.make_shape
    rng = np.random.default_rng(7)

    def noisy(family, params, seed):
        shape = real(family, params, seed)
        for m in {id(shape.collision): shape.collision, id(shape.visual): shape.visual}.values():
            if m is None:
                continue
            v = np.asarray(m.vertices, dtype=np.float64)
            towards = rng.choice([-np.inf, np.inf], size=v.shape)
            keep = rng.random(v.shape) < 1 / 3
            m.vertices = np.where(keep, v, np.nextafter(v, towards))  # one ulp up or down, or unchanged
        return shape

    monkeypatch.setattr(build_mod, "make_shape", noisy)
    cfg = BuildConfig()
    jobs = {j.name: j for j in plan_objects(cfg)}
    for name in ("seen_box_00", "seen_superquadric_00", "seen_bottle_00"):
        record, _ = build_object(jobs[name], tmp_path, cfg.decomposition, cache_dir=tmp_path / "cache")
        assert record.to_json() == lib.get(name).to_json(), name
        for rel in (record.visual_mesh, record.collision_mesh, *record.hulls):
            assert (tmp_path / rel).read_bytes() == lib.path(rel).read_bytes(), rel
    # Products of inertia of symmetric shapes are exactly 0, not rounding noise of either sign.
    assert lib.get("seen_box_00").inertia_kg_m2[3:] == (0.0, 0.0, 0.0)
