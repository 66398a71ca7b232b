"""URDF input: the geometry of a URDF object, posed in its root link's frame, and its name.

A URDF is read as one rigid object: joints at their zero position, every `<collision>` and `<visual>`
element (meshes, boxes, cylinders, spheres) posed by the link chain and the element's `<origin>`.
URDF lengths are metres by specification (`<mesh scale>` converts), so no unit rule applies to them.
Names: the robot name when it names the object, else the link's, else the file's (`urdf_object_name`):
pybullet's `teddy_vhacd.urdf` says `<robot name="cube.urdf">`, which names another file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import trimesh

from simgrasp.assets.meshio import load_mesh_file
from simgrasp.assets.names import sanitize
from simgrasp.core.errors import MeshError

# Robot / link names that say nothing about the object (templates' defaults), compared lower-case.
_GENERIC_NAMES = frozenset({
    "robot", "object", "obj", "model", "mesh", "cube", "box", "body", "base", "base_link", "baselink", "link",
    "link0", "link_0", "root", "urdf", "default", "unnamed", "noname", "plane", "part", "object_base",
})
_FILE_NAME = re.compile(r"\.(urdf|xml|sdf|obj|stl|dae|ply|glb|gltf|off)$", re.IGNORECASE)


def _floats(text: str | None, n: int, default: float) -> np.ndarray:
    if text is None or not text.strip():
        return np.full(n, default, dtype=np.float64)
    vals = [float(x) for x in text.split()]
    if len(vals) == 1 and n > 1:  # some URDFs write a single uniform scale
        vals = vals * n
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return np.asarray(vals, dtype=np.float64)


def _origin(elem: ElementTree.Element | None) -> np.ndarray:
    """4x4 transform of a URDF <origin xyz rpy> (rpy: fixed-axis roll, pitch, yaw)."""
    if elem is None:
        return np.eye(4)
    xyz = _floats(elem.get("xyz"), 3, 0.0)
    rpy = _floats(elem.get("rpy"), 3, 0.0)
    T = trimesh.transformations.euler_matrix(rpy[0], rpy[1], rpy[2], axes="sxyz")
    T[:3, 3] = xyz
    return T


def resolve_urdf_filename(urdf: Path, filename: str) -> Path:
    """Resolve a URDF mesh filename (relative, absolute, file:// or package://pkg/rel) to a path."""
    base = urdf.parent
    if filename.startswith("file://"):
        return Path(filename[len("file://"):])
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        pkg, _, rel = rest.partition("/")
        candidates = [base / rel, base / rest]
        # A ROS package folder named `pkg` somewhere above the URDF (urdf/ and meshes/ siblings).
        for anc in [base, *base.parents]:
            if anc.name == pkg:
                candidates.append(anc / rel)
            candidates.append(anc / pkg / rel)
        for c in candidates:
            if c.is_file():
                return c
        return candidates[0]
    p = Path(filename)
    return p if p.is_absolute() else base / p


@dataclass(frozen=True)
class UrdfGeometry:
    """One `<collision>` or `<visual>` element, posed in the root link's frame."""

    T_root_geom: np.ndarray  # link pose in the root link frame x the element's <origin>
    kind: str  # "mesh", "box", "cylinder", "sphere"
    file: Path | None = None
    scale: np.ndarray | None = None
    dims: np.ndarray | None = None


@dataclass(frozen=True)
class UrdfObject:
    """What a URDF file holds for import."""

    robot_name: str
    link_names: tuple[str, ...]
    collision: tuple[UrdfGeometry, ...]
    visual: tuple[UrdfGeometry, ...]


def _geometry(path: Path, link_name: str, g: ElementTree.Element, T: np.ndarray) -> UrdfGeometry:
    if g.tag == "mesh":
        fname = g.get("filename")
        if not fname:
            raise MeshError(f"unreadable: URDF {path.name}: link {link_name} has a <mesh> without filename")
        return UrdfGeometry(T, "mesh", file=resolve_urdf_filename(path, fname), scale=_floats(g.get("scale"), 3, 1.0))
    if g.tag == "box":
        return UrdfGeometry(T, "box", dims=_floats(g.get("size"), 3, 0.0))
    if g.tag == "cylinder":
        return UrdfGeometry(T, "cylinder", dims=np.array([float(g.get("radius", 0)), float(g.get("length", 0))]))
    if g.tag == "sphere":
        return UrdfGeometry(T, "sphere", dims=np.array([float(g.get("radius", 0))]))
    raise MeshError(f"unsupported: URDF {path.name} link {link_name} has <{g.tag}> geometry")


def _link_poses(root: ElementTree.Element, links: list[str]) -> dict[str, np.ndarray]:
    parent_of: dict[str, tuple[str, np.ndarray]] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            parent_of[child.get("link", "")] = (parent.get("link", ""), _origin(joint.find("origin")))

    def T_root_link(link: str) -> np.ndarray:
        T, seen = np.eye(4), [link]
        while link in parent_of:
            link, T_parent_link = parent_of[link]
            if link in seen:  # a URDF's joints form a tree; a cycle has no root to pose the links from
                chain = " -> ".join([*seen[seen.index(link):], link])
                raise MeshError(f"unreadable: URDF joints form a cycle ({chain}); a URDF's links must form a "
                                "tree, fix the file")
            seen.append(link)
            T = T_parent_link @ T
        return T

    return {name: T_root_link(name) for name in links}


def parse_urdf(path: Path) -> UrdfObject:
    """The robot name, link names and posed collision / visual geometries of a URDF file."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        raise MeshError(f"unreadable: URDF {path.name} is not valid XML ({exc}); fix the file") from exc
    if root.tag != "robot":
        raise MeshError(f"unreadable: {path.name} has root <{root.tag}>, a URDF needs <robot>")
    links = {link.get("name", ""): link for link in root.findall("link")}
    if not links:
        raise MeshError(f"empty: URDF {path.name} has no <link>")
    poses = _link_poses(root, list(links))
    out: dict[str, list[UrdfGeometry]] = {"collision": [], "visual": []}
    for link_name, link in links.items():
        for tag in ("collision", "visual"):
            for elem in link.findall(tag):
                geom = elem.find("geometry")
                if geom is None or len(geom) == 0:
                    continue
                try:
                    out[tag].append(_geometry(path, link_name, geom[0],
                                              poses[link_name] @ _origin(elem.find("origin"))))
                except ValueError as exc:
                    raise MeshError(f"unreadable: URDF {path.name} link {link_name}: {exc}") from exc
    return UrdfObject(root.get("name") or "", tuple(links), tuple(out["collision"]), tuple(out["visual"]))


def urdf_referenced_files(path: Path) -> list[Path]:
    """Mesh files a URDF references (not imported separately when found in the same folder tree)."""
    obj = parse_urdf(path)
    return [g.file for g in obj.collision + obj.visual if g.file is not None]


def _meaningful(name: str) -> bool:
    n = name.strip()
    return bool(n) and not _FILE_NAME.search(n) and n.lower() not in _GENERIC_NAMES and not n.isdigit()


def urdf_object_name(path: Path, obj: UrdfObject | None = None) -> str:
    """The robot name if it names the object, else the single link's, else the file stem (a numeric stem
    gets its folder's parent as prefix, e.g. pybullet's `random_urdfs/000/000.urdf` -> `random_urdfs_000`)."""
    obj = obj if obj is not None else parse_urdf(path)
    if _meaningful(obj.robot_name):
        return sanitize(obj.robot_name)
    if len(obj.link_names) == 1 and _meaningful(obj.link_names[0]):
        return sanitize(obj.link_names[0])
    stem = path.stem
    if stem.isdigit():
        folder = path.parent.parent.name if path.parent.name == stem else path.parent.name
        return sanitize(f"{folder or 'urdf'}_{stem}")
    return sanitize(stem)


def geometry_meshes(urdf: Path, geoms: tuple[UrdfGeometry, ...]) -> list[trimesh.Trimesh]:
    """One mesh per URDF geometry element (metres, root link frame), in element order."""
    parts = []
    for g in geoms:
        if g.kind == "mesh":
            assert g.file is not None and g.scale is not None
            if not g.file.is_file():
                raise MeshError(
                    f"missing mesh: URDF {urdf.name} references {g.file} which does not exist; "
                    "fix the <mesh filename> or add the file"
                )
            try:
                m = load_mesh_file(g.file)
            except MeshError as exc:
                raise MeshError(f"{exc} (referenced by URDF {urdf.name})") from exc
            m.apply_transform(np.diag([*g.scale, 1.0]))
        elif g.kind == "box":
            m = trimesh.creation.box(extents=g.dims)
        elif g.kind == "cylinder":
            assert g.dims is not None
            m = trimesh.creation.cylinder(radius=g.dims[0], height=g.dims[1], sections=48)
        else:
            assert g.dims is not None
            m = trimesh.creation.icosphere(subdivisions=3, radius=g.dims[0])
        m.apply_transform(g.T_root_geom)
        parts.append(trimesh.Trimesh(m.vertices, m.faces, process=False))
    return parts
