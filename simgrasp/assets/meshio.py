"""Reading one mesh file into one triangle mesh (OBJ, STL, PLY, GLB/GLTF, OFF, DAE through trimesh).

Every failure is a MeshError whose message starts with a reason word ("empty", "unreadable",
"unsupported", "missing"), names the file and says what to change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from simgrasp.core.errors import MeshError

MESH_EXTENSIONS = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off", ".dae")
# Formats that are plain text; binary bytes in them mean the file is unreadable, not merely empty.
_TEXT_FORMATS = (".obj", ".off", ".gltf", ".urdf", ".dae")


def _sniff_unreadable(path: Path) -> str | None:
    """Why a file that trimesh could not make sense of is unreadable (None if it may just be empty)."""
    ext = path.suffix.lower()
    head = path.read_bytes()[:65536]
    if ext in _TEXT_FORMATS:
        if b"\0" in head:
            return f"unreadable: {path.name} holds binary data, not {ext} text; export it again"
        try:
            head.decode("utf-8")
        except UnicodeDecodeError:
            try:
                text = head.decode("latin-1")
            except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes any byte
                text = ""
            printable = sum(c.isprintable() or c.isspace() for c in text) / max(1, len(text))
            if printable < 0.95:
                return f"unreadable: {path.name} is not {ext} text; export it again"
    if ext == ".stl" and not head.lstrip().lower().startswith(b"solid"):
        size = path.stat().st_size
        n = int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1
        if size != 84 + 50 * n:
            return f"unreadable: {path.name} is neither ASCII nor a consistent binary STL; export it again"
    return None


def load_mesh_file(path: Path) -> trimesh.Trimesh:
    """Read a mesh file into one triangle mesh in file units (scene transforms applied, nothing merged).

    Raises MeshError for empty, unreadable, unsupported or face-less files.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise MeshError(
            f"unsupported format {ext}: convert {path.name} to one of {', '.join(MESH_EXTENSIONS)}"
        )
    if not path.is_file():
        raise MeshError(f"missing mesh file {path}")
    if path.stat().st_size == 0:
        raise MeshError(f"empty: {path.name} has 0 bytes")
    try:
        # process=False keeps NaN vertices (trimesh would silently drop them) so they can be reported.
        scene = trimesh.load_scene(path, process=False)
        geoms = scene.dump(concatenate=False)
    except Exception as exc:
        why = _sniff_unreadable(path)
        text = " ".join(str(exc).split())[:160]
        raise MeshError(
            why or f"unreadable: trimesh cannot read {path.name} ({type(exc).__name__}: {text})"
        ) from exc
    meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
    if not meshes:
        why = _sniff_unreadable(path)
        if why:
            raise MeshError(why)
        others = sorted({type(g).__name__ for g in geoms})
        what = f" (only {', '.join(others)})" if others else ""
        raise MeshError(f"empty: {path.name} has no triangles{what}; export a triangle mesh")
    v, f = [], []
    offset = 0
    for m in meshes:
        v.append(np.asarray(m.vertices, dtype=np.float64))
        f.append(np.asarray(m.faces, dtype=np.int64) + offset)
        offset += len(m.vertices)
    mesh = trimesh.Trimesh(np.concatenate(v), np.concatenate(f), process=False)
    # Vertices no face uses (stray points, a NaN that no triangle touches) must not set the size.
    mesh.remove_unreferenced_vertices()
    return mesh

