"""Import of users' meshes: formats, folder layouts, units, repair, rejections, cache."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from simgrasp.assets.importer import ImportConfig, import_meshes
from simgrasp.assets.library import Library
from simgrasp.assets.prepare import detect_scale
from simgrasp.assets.sources import discover, object_name
from simgrasp.assets.urdf import resolve_urdf_filename

ROOT = Path(__file__).resolve().parents[3]
BOX = (0.08, 0.05, 0.03)


def _l_shape() -> trimesh.Trimesh:
    """A non-convex L prism, 8 x 6 x 3 cm (CoACD splits it)."""
    from shapely.geometry import Polygon

    poly = Polygon([(0, 0), (0.08, 0), (0.08, 0.02), (0.02, 0.02), (0.02, 0.06), (0, 0.06)])
    return trimesh.creation.extrude_polygon(poly, 0.03)


def _write_obj_with_mtl(folder: Path) -> Path:
    """A box OBJ with a material library and per-corner UVs (so vertices are split at UV seams)."""
    folder.mkdir(parents=True)
    box = trimesh.creation.box(BOX)
    lines = ["mtllib box.mtl", "o box"]
    lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in box.vertices]
    for k in range(len(box.faces)):
        lines += [
            f"vt {0.1 * (k % 3):.3f} {0.05 * k:.3f}",
            f"vt {0.2:.3f} {0.05 * k:.3f}",
            f"vt 0.3 {0.05 * k:.3f}",
        ]
    lines.append("usemtl wood")
    for k, f in enumerate(box.faces + 1):
        t = 3 * k + 1
        lines.append(f"f {f[0]}/{t} {f[1]}/{t + 1} {f[2]}/{t + 2}")
    (folder / "crate.obj").write_text("\n".join(lines) + "\n")
    (folder / "box.mtl").write_text("newmtl wood\nKd 0.6 0.4 0.2\nmap_Kd wood.png\n")
    return folder / "crate.obj"


def _make_inputs(root: Path) -> dict[str, Path]:
    """A folder mixing good and broken inputs; returns name -> path of each input."""
    good = root / "in"
    good.mkdir(parents=True)
    p: dict[str, Path] = {}
    box = trimesh.creation.box(BOX)
    p["box_m"] = good / "box_m.obj"
    box.export(p["box_m"])
    p["box_mm"] = good / "box_mm.obj"
    box.copy().apply_scale(1000.0).export(p["box_mm"])
    p["crate"] = _write_obj_with_mtl(good / "crate")
    p["can"] = good / "can.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32).export(p["can"])
    p["ball"] = good / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2, radius=0.04).export(p["ball"])
    p["brick"] = good / "brick.glb"
    scene = trimesh.Scene()
    scene.add_geometry(
        trimesh.creation.box((0.06, 0.04, 0.02)),
        transform=trimesh.transformations.translation_matrix([1, 2, 3]),
    )
    scene.export(p["brick"])
    p["pill"] = good / "pill.off"
    trimesh.creation.capsule(height=0.06, radius=0.02).export(p["pill"])
    p["dense"] = good / "dense.ply"
    trimesh.creation.icosphere(subdivisions=5, radius=0.05).export(p["dense"])  # 20 480 faces
    # pybullet-style URDF folder: mesh in millimetres, URDF scales it and rotates it 90 deg about z.
    (good / "widget" / "meshes").mkdir(parents=True)
    trimesh.creation.box((40.0, 20.0, 10.0)).export(good / "widget" / "meshes" / "part.stl")
    p["urdf"] = good / "widget" / "widget.urdf"
    p["urdf"].write_text(
        '<?xml version="1.0"?>\n<robot name="my widget">\n  <link name="base">\n'
        '    <visual><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>'
        '<geometry><mesh filename="meshes/part.stl" scale="0.001 0.001 0.001"/></geometry></visual>\n'
        '    <collision><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>'
        '<geometry><mesh filename="package://widget/meshes/part.stl" scale="0.001 0.001 0.001"/></geometry>'
        '</collision>\n'
        "  </link>\n</robot>\n"
    )
    # YCB-like tree: the preferred google_16k/textured.obj plus an alternative of the same object.
    ycb = good / "ycb" / "035_power_drill" / "google_16k"
    ycb.mkdir(parents=True)
    p["ycb"] = ycb / "textured.obj"
    _l_shape().export(p["ycb"])
    _l_shape().export(ycb / "nontextured.ply")
    # GraspNet-1Billion-like tree.
    gn = good / "graspnet" / "models" / "000"
    gn.mkdir(parents=True)
    p["graspnet"] = gn / "nontextured.ply"
    trimesh.creation.cylinder(radius=0.02, height=0.05).export(p["graspnet"])
    (good / "README.txt").write_text("not a mesh\n")

    bad = root / "in" / "broken"
    bad.mkdir()
    p["empty"] = bad / "empty.obj"
    p["empty"].write_bytes(b"")
    p["garbage"] = bad / "garbage.obj"
    p["garbage"].write_bytes(np.random.default_rng(0).bytes(4096))
    p["nan"] = bad / "nan.obj"
    p["nan"].write_text("v 0 0 0\nv 0.05 0 0\nv 0 nan 0\nv 0 0 0.05\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    flat = trimesh.creation.box((0.05, 0.05, 0.02))
    flat.vertices[:, 2] = 0.0
    p["flat"] = bad / "flat.obj"
    flat.export(p["flat"])
    # A box with an internal fin: three faces on one edge, non-manifold beyond repair.
    fin = trimesh.creation.box((0.05, 0.05, 0.05))
    v = np.vstack([fin.vertices, [[0.0, -0.025, -0.025], [0.0, -0.025, 0.025]]])
    corner = [i for i, x in enumerate(fin.vertices) if x[0] < 0 and x[1] < 0]
    f = np.vstack([fin.faces, [[corner[0], corner[1], 8], [corner[1], 9, 8]]])
    p["fin"] = bad / "fin.obj"
    trimesh.Trimesh(v, f, process=False).export(p["fin"])
    p["huge"] = bad / "huge.stl"
    trimesh.creation.box((1e6, 1e6, 1e6)).export(p["huge"])  # 1 km, whatever the units
    (bad / "lost").mkdir()
    p["lost_urdf"] = bad / "lost" / "lost.urdf"
    p["lost_urdf"].write_text(
        '<robot name="lost"><link name="l"><collision><geometry><mesh filename="gone.obj"/></geometry>'
        "</collision></link></robot>"
    )
    p["fbx"] = bad / "chair.fbx"
    p["fbx"].write_bytes(b"Kaydara FBX Binary\0")
    return p


REJECT_WORDS = {
    "empty": "empty",
    "garbage": "unreadable",
    "nan": "NaN",
    "flat": "zero volume",
    "huge": "absurd size",
    "lost_urdf": "missing",
    "fbx": "unsupported",
}


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    root = tmp_path_factory.mktemp("import")
    inputs = _make_inputs(root)
    cache = root / "cache"
    cfg = ImportConfig(cache_dir=cache, progress=False)
    t0 = time.perf_counter()
    report = import_meshes([root / "in"], root / "lib", cfg)
    return root, inputs, report, cfg, time.perf_counter() - t0


def _by_path(report):
    return {Path(i.path).resolve(): i for i in report.items}


def test_every_input_ends_imported_or_rejected_with_reason(imported):
    _root, inputs, report, _cfg, _t = imported
    items = _by_path(report)
    for key, word in REJECT_WORDS.items():
        item = items[inputs[key].resolve()]
        assert not item.ok, (key, item.message)
        assert word.lower() in item.message.lower(), (key, item.message)
        assert "\n" not in item.message
    good = set(inputs) - set(REJECT_WORDS)
    for key in good:
        item = items[inputs[key].resolve()]
        assert item.ok, (key, item.message)
    assert report.n_imported == len(good) == 12
    assert report.n_rejected == len(REJECT_WORDS)
    # The URDF's mesh and the YCB alternative are not separate inputs.
    names = {i.name for i in report.items if i.ok}
    assert "part" not in names and "035_power_drill_2" not in names
    assert names >= {
        "box_m",
        "box_mm",
        "crate",
        "can",
        "ball",
        "brick",
        "pill",
        "dense",
        "my_widget",
        "035_power_drill",
        "graspnet_000",
        "fin",
    }
    # The non-manifold fin is imported through the robust repair, which says what it did.
    fin = items[inputs["fin"].resolve()]
    assert "non-manifold" in fin.message and ("MeshFix" in fin.message or "voxel remesh" in fin.message)


def test_scales_masses_and_names(imported):
    root, _inputs, _report, cfg, _t = imported
    lib = Library.load(root / "lib")
    ext = {o.name: np.asarray(o.extents_m) for o in lib.objects}
    np.testing.assert_allclose(ext["box_m"], BOX, atol=1e-6)
    np.testing.assert_allclose(ext["box_mm"], ext["box_m"], atol=1e-6)
    np.testing.assert_allclose(ext["crate"], BOX, atol=1e-6)
    np.testing.assert_allclose(ext["brick"], (0.06, 0.04, 0.02), atol=1e-6)
    np.testing.assert_allclose(ext["can"], (0.06, 0.06, 0.1), atol=1e-6)
    np.testing.assert_allclose(ext["my_widget"], (0.02, 0.04, 0.01), atol=1e-6)  # rotated 90 deg about z
    np.testing.assert_allclose(ext["035_power_drill"], (0.08, 0.06, 0.03), atol=1e-6)
    assert lib.get("box_mm").params["units"] == "mm" and lib.get("box_m").params["units"] == "m"
    for o in lib.objects:
        assert o.split == "imported" and o.family == "imported"
        assert o.mass_kg == pytest.approx(o.volume_m3 * cfg.density, rel=1e-9)  # 10 significant digits
        assert o.source and Path(o.source).is_file()
    assert lib.get("box_m").volume_m3 == pytest.approx(np.prod(BOX), rel=1e-9)
    # Dense mesh: collision decimated to the face budget, visual kept as given.
    dense = lib.get("dense")
    assert len(trimesh.load(lib.path(dense.collision_mesh), process=False).faces) <= cfg.max_collision_faces
    assert len(trimesh.load(lib.path(dense.visual_mesh), process=False).faces) == 20480
    assert lib.get("035_power_drill").n_hulls >= 2
    assert lib.verify() == []
    meta = lib.meta["last_import"]
    assert meta["n_rejected"] == len(REJECT_WORDS) and len(meta["rejected"]) == len(REJECT_WORDS)


def test_hulls_compile_in_mujoco(imported):
    import mujoco

    root, _inputs, _report, _cfg, _t = imported
    lib = Library.load(root / "lib")
    assets, bodies = [], []
    for o in lib.objects:
        geoms = []
        for k, h in enumerate(o.hulls):
            assets.append(f'<mesh name="{o.name}_{k}" file="{lib.path(h)}"/>')
            geoms.append(f'<geom type="mesh" mesh="{o.name}_{k}" mass="{o.mass_kg / o.n_hulls}"/>')
        bodies.append(f'<body name="{o.name}" pos="0 0 1"><freejoint/>{"".join(geoms)}</body>')
    xml = f"<mujoco><asset>{''.join(assets)}</asset><worldbody>{''.join(bodies)}</worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nbody == len(lib.objects) + 1


def test_reimport_replaces_and_hits_coacd_cache(imported, tmp_path):
    root, inputs, report, cfg, _t = imported
    lib_before = Library.load(root / "lib")
    n_cache = len(list(cfg.cache_dir.glob("*.npz")))
    assert n_cache >= 1  # the L-shaped YCB object went through CoACD
    first = next(i for i in report.items if i.name == "035_power_drill")
    # Same files, same settings: kept as they are (a rerun after a finished import is instant).
    same = import_meshes([inputs["ycb"], inputs["box_m"]], root / "lib", cfg)
    assert all(i.ok and i.unchanged and "unchanged" in i.message for i in same.items)
    # Another density: both objects are made again, under their old names, and CoACD's result is reused.
    t0 = time.perf_counter()
    again = import_meshes([inputs["ycb"], inputs["box_m"]], root / "lib", replace(cfg, density=600.0))
    dt = time.perf_counter() - t0
    assert sorted(i.name for i in again.items) == ["035_power_drill", "box_m"]
    assert len(list(cfg.cache_dir.glob("*.npz"))) == n_cache  # no new decomposition
    drill = next(i for i in again.items if i.name == "035_power_drill")
    assert "CoACD cached" in drill.message and drill.timings["coacd"] == 0.0
    assert first.timings["coacd"] > 0.0
    assert dt < first.seconds + 5.0, (dt, first.seconds)
    lib = Library.load(root / "lib")
    assert sorted(o.name for o in lib.objects) == sorted(o.name for o in lib_before.objects)  # replaced, not added
    assert lib.get("035_power_drill").hulls == lib_before.get("035_power_drill").hulls
    assert lib.get("box_m").density_kg_m3 == 600.0


def test_cli_exit_code_and_summary(imported, tmp_path):
    _root, inputs, _report, _cfg, _t = imported
    env = dict(os.environ, SIMGRASP_CACHE=str(tmp_path / "cli-cache"))
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "simgrasp",
            "assets",
            "import",
            str(inputs["box_mm"]),
            str(inputs["nan"]),
            "--out",
            str(tmp_path / "cli-lib"),
        ],
        check=False,
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=120,
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert "1 imported, 1 rejected" in res.stdout
    assert "NaN" in res.stdout
    ok = subprocess.run(
        [
            sys.executable,
            "-m",
            "simgrasp",
            "assets",
            "import",
            str(inputs["box_mm"]),
            "--out",
            str(tmp_path / "cli-lib"),
            "--scale",
            "0.001",
        ],
        check=False,
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert len(Library.load(tmp_path / "cli-lib")) == 1  # same file again replaced its object


def test_the_manifest_records_the_settings_in_their_written_form():
    """The flags' forms (auto scale, time limit 0, --no-reuse-pieces, no --coacd-threshold) are recorded as the
    manifest and the settings hash have always held them."""
    assert ImportConfig().record() == {
        "split": "imported", "scale": None, "density_kg_m3": 500.0, "friction": 0.5, "max_hulls": 16,
        "coacd_threshold": 0.08, "coacd_resolution": 1000, "coacd_mcts_iterations": 60, "coacd_mcts_depth": 2,
        "max_hull_vertices": 64, "time_limit_s": 30.0, "reuse_convex_pieces": True, "min_extent_m": 0.005,
        "max_extent_m": 1.0, "max_hole_area_fraction": 0.1, "flat_ratio": 1e-06, "max_collision_faces": 10000,
        "max_simplify_volume_change": 0.01, "repair": "auto", "remesh_resolution": 64, "convex_hull_fallback": False,
        "cache_dir": None, "progress": True}
    rec = ImportConfig(scale=0.001, time_limit=0.0, no_reuse_pieces=True, coacd_threshold=0.2).record()
    assert (rec["scale"], rec["time_limit_s"], rec["reuse_convex_pieces"], rec["coacd_threshold"]) == (
        0.001, None, False, 0.2)


def test_unit_rule_and_names():
    assert detect_scale(0.3) == (1.0, "m")
    assert detect_scale(0.9) == (1.0, "m")
    assert detect_scale(5.0) == (0.01, "cm")
    assert detect_scale(80.0) == (0.001, "mm")
    assert object_name(Path("ycb/002_master_chef_can/google_16k/textured.obj")) == "002_master_chef_can"
    assert object_name(Path("ycb/002_master_chef_can/poisson/textured.obj")) == "002_master_chef_can"
    assert object_name(Path("graspnet/models/042/nontextured.ply")) == "graspnet_042"
    assert object_name(Path("shapenet/03797390/abc123/models/model_normalized.obj")) == "abc123"
    assert object_name(Path("my meshes/Red Mug.stl")) == "Red_Mug"


def test_package_urls_resolve(tmp_path):
    pkg = tmp_path / "my_pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "a.stl").write_bytes(b"x")
    urdf = pkg / "urdf" / "r.urdf"
    assert resolve_urdf_filename(urdf, "package://my_pkg/meshes/a.stl") == pkg / "meshes" / "a.stl"
    assert resolve_urdf_filename(urdf, "../meshes/a.stl") == pkg / "urdf" / ".." / "meshes" / "a.stl"


def test_unexpected_errors_do_not_stop_the_batch(tmp_path, monkeypatch):
    import simgrasp.assets.importer as imp

    box = trimesh.creation.box(BOX)
    box.export(tmp_path / "a.obj")
    box.export(tmp_path / "b.obj")
    real = imp.prepare_source

    def flaky(src, cfg, timings):
        if src.path.name == "a.obj":
            raise RuntimeError("boom")
        return real(src, cfg, timings)

    monkeypatch.setattr(imp, "prepare_source", flaky)
    rep = import_meshes(
        [tmp_path / "a.obj", tmp_path / "b.obj"], tmp_path / "lib", ImportConfig(progress=False)
    )
    assert rep.n_imported == 1 and rep.n_rejected == 1
    assert "RuntimeError: boom" in rep.items[0].message


def test_open_surfaces_are_repaired_or_rejected_as_asked(tmp_path):
    tube = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)
    tube.update_faces(np.abs(tube.face_normals[:, 2]) < 0.5)  # open both ends: 2 large openings
    tube.remove_unreferenced_vertices()
    tube.export(tmp_path / "tube.stl")
    strict = ImportConfig(progress=False, repair="strict")
    rep = import_meshes([tmp_path / "tube.stl"], tmp_path / "lib", strict)
    assert rep.n_rejected == 1 and "not watertight" in rep.items[0].message
    assert "--repair auto" in rep.items[0].message and "--convex-hull-fallback" in rep.items[0].message
    rep = import_meshes([tmp_path / "tube.stl"], tmp_path / "lib", replace(strict, convex_hull_fallback=True))
    assert rep.n_imported == 1 and "convex hull" in rep.items[0].message
    # Default repair: the open tube stays a tube (its bore is not filled), with the repair named. (A small
    # CoACD budget: the hulls are not what this test is about.)
    cfg = ImportConfig(progress=False, max_hulls=4, time_limit=5.0)
    rep = import_meshes([tmp_path / "tube.stl"], tmp_path / "lib2", cfg)
    item = rep.items[0]
    assert rep.n_imported == 1, item.message
    assert "not watertight" in item.message and "voxel remesh" in item.message
    rec = item.record
    assert "voxel remesh" in " ".join(rec.extra["repairs"])
    solid = np.pi * 0.03**2 * 0.1
    assert 0.02 * solid < rec.volume_m3 < 0.5 * solid  # a thin wall, not a filled cylinder
    np.testing.assert_allclose(sorted(rec.extents_m), [0.06, 0.06, 0.1], rtol=0.03)


def test_discover_reports_missing_and_empty_folders(tmp_path):
    (tmp_path / "nothing").mkdir()
    srcs = discover([tmp_path / "nope.obj", tmp_path / "nothing"])
    assert [s.kind for s in srcs] == ["reject", "reject"]


def test_library_inside_input_tree_does_not_import_itself(tmp_path):
    src = tmp_path / "meshes"
    src.mkdir()
    trimesh.creation.box(BOX).export(src / "a.obj")
    cfg = ImportConfig(progress=False)
    first = import_meshes([src], src / "lib", cfg)
    again = import_meshes([src], src / "lib", cfg)
    assert first.n_imported == again.n_imported == 1 and again.n_rejected == 0
    assert [o.name for o in Library.load(src / "lib").objects] == ["a"]


def test_urdf_primitives_and_joints(tmp_path):
    urdf = tmp_path / "two.urdf"
    urdf.write_text(
        '<robot name="dumbbell"><link name="a"><collision><geometry><box size="0.02 0.02 0.02"/></geometry>'
        '</collision></link><link name="b"><collision><geometry><sphere radius="0.01"/></geometry></collision>'
        '</link><joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 0 0.05"/></joint>'
        '<link name="c"><collision><geometry><cylinder radius="0.005" length="0.04"/></geometry></collision></link>'
        '<joint name="k" type="fixed"><parent link="a"/><child link="c"/><origin xyz="0 0 0.025"/></joint></robot>'
    )
    rep = import_meshes([urdf], tmp_path / "lib", ImportConfig(progress=False))
    assert rep.n_imported == 1, rep.items[0].message
    rec = rep.items[0].record
    assert rec.name == "dumbbell"
    np.testing.assert_allclose(rec.extents_m, (0.02, 0.02, 0.07), atol=2e-4)  # box bottom to sphere top


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "manifest.json"}


def test_killed_import_loses_nothing_and_a_rerun_resumes(tmp_path):
    import signal

    src = tmp_path / "in"
    src.mkdir()
    for k in range(5):
        trimesh.creation.box((0.03 + 0.01 * k, 0.04, 0.02)).export(src / f"box{k}.obj")
    _l_shape().export(src / "zz_bracket.stl")  # last in order, and slow (CoACD)
    env = dict(os.environ, SIMGRASP_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "simgrasp", "assets", "import", str(src), "--out",
                             str(tmp_path / "lib"), "--no-progress"], cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while len(list((tmp_path / "lib").glob("*/object.json"))) < 2 and time.time() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    installed = {p.parent.name for p in (tmp_path / "lib").glob("*/object.json")}
    assert len(installed) >= 2, "the import did not get far enough to be killed mid-run"
    cfg = ImportConfig(progress=False, cache_dir=tmp_path / "cache")
    rep = import_meshes([src], tmp_path / "lib", cfg)
    assert rep.n_imported == 6 and rep.n_rejected == 0
    unchanged = {i.name for i in rep.items if i.unchanged}
    assert unchanged == installed - {"zz_bracket"} or unchanged == installed  # adopted, not redone
    lib = Library.load(tmp_path / "lib")
    assert sorted(o.name for o in lib.objects) == [f"box{k}" for k in range(5)] + ["zz_bracket"]
    assert lib.verify() == []
    # The same bytes as an import that was never interrupted.
    import_meshes([src], tmp_path / "clean", cfg)
    assert _tree(tmp_path / "lib") == _tree(tmp_path / "clean")
