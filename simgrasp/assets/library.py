"""The object library on disk: one folder per object plus a `manifest.json`.

Layout of a library directory::

    manifest.json            # {"kind": "object-library", "schema_version", "objects": [...],
                             #  "files": {relpath: sha256}}
    <name>/visual.obj        # visual mesh (object frame, metres)
    <name>/collision.obj     # watertight mesh used for mass, analytic grasp labels and collision (FCL)
    <name>/hull_000.obj ...  # convex pieces MuJoCo collides (CoACD, or one hull when exact)

The object frame has its origin at the centre of mass of the collision mesh. Every later stage
takes a `Library` (the built-in one by default, or any imported one) and refers to objects by name.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from simgrasp.core.errors import DamagedFileError, DatasetError, InputError
from simgrasp.io.atomic import atomic_write_json
from simgrasp.io.hashing import sha256_file
from simgrasp.io.paths import inside

LIBRARY_SCHEMA_VERSION = 1
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class ObjectRecord:
    """One object of the library (all paths relative to the library root)."""

    name: str
    family: str
    split: str  # "seen", "similar", "novel", or a user split for imported objects
    params: dict[str, Any]  # the family parameters that, with `seed`, determine the shape
    seed: int
    extents_m: tuple[float, float, float]  # axis-aligned bounding box size of the collision mesh
    volume_m3: float
    density_kg_m3: float
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float, float, float, float]  # about the COM: ixx iyy izz ixy ixz iyz
    friction: float  # sliding friction coefficient suggested for this object's material
    visual_mesh: str
    collision_mesh: str
    hulls: tuple[str, ...]
    # Exact MuJoCo primitive, if the shape is one: {"type": "box"|"sphere"|"cylinder"|"capsule"|"ellipsoid",
    # "size": [...MuJoCo size...]}. Scenes then collide the primitive instead of the hulls.
    primitive: dict[str, Any] | None = None
    source: str | None = None  # the imported file this object came from, if any
    extra: dict[str, Any] = field(default_factory=dict)

    def files(self) -> tuple[str, ...]:
        """Every file of the record (relative to the library root)."""
        return (self.visual_mesh, self.collision_mesh, *self.hulls)

    @property
    def n_hulls(self) -> int:
        return len(self.hulls)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["extents_m"] = list(self.extents_m)
        d["inertia_kg_m2"] = list(self.inertia_kg_m2)
        d["hulls"] = list(self.hulls)
        d["n_hulls"] = self.n_hulls
        return d

    @staticmethod
    def from_json(d: dict[str, Any]) -> ObjectRecord:
        d = dict(d)
        d.pop("n_hulls", None)
        d["extents_m"] = tuple(d["extents_m"])
        d["inertia_kg_m2"] = tuple(d["inertia_kg_m2"])
        d["hulls"] = tuple(d["hulls"])
        return ObjectRecord(**d)


class Library:
    """A loaded object library (read-only view of a library directory)."""

    def __init__(self, root: Path, objects: list[ObjectRecord], files: dict[str, str], meta: dict[str, Any]):
        self.root = Path(root)
        self.objects = list(objects)
        self.files = dict(files)
        self.meta = dict(meta)
        self._by_name = {o.name: o for o in self.objects}
        self._verified: set[str] = set()
        if len(self._by_name) != len(self.objects):
            raise DatasetError(f"library {self.root}: duplicate object names in {MANIFEST}")

    @staticmethod
    def load(root: str | Path | None = None) -> Library:
        """Load the library at `root` (default: the built-in library, see `default_library_dir`)."""
        root = Path(root) if root is not None else default_library_dir()
        mpath = root / MANIFEST
        if not mpath.is_file():
            raise DatasetError(
                f"{root} is not an object library (no {MANIFEST}); build one with `simgrasp assets build` "
                f"or `simgrasp assets import PATH --out {root}`"
            )
        from simgrasp.io.hashing import read_json

        meta = read_json(mpath, fix=f"rebuild it (`simgrasp assets build`) or re-import into {root}")
        if not isinstance(meta, dict) or meta.get("schema_version") != LIBRARY_SCHEMA_VERSION:
            meta = meta if isinstance(meta, dict) else {}
            raise DatasetError(
                f"library {root} has schema version {meta.get('schema_version')}, this simgrasp reads "
                f"{LIBRARY_SCHEMA_VERSION}; rebuild it"
            )
        fix = f"rebuild it (`simgrasp assets build`) or re-import into {root}"
        try:
            objects = [ObjectRecord.from_json(o) for o in meta.pop("objects")]
            files = meta.pop("files", {})
            if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()):
                raise TypeError("its 'files' table is not {name: sha256}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise DatasetError(f"{mpath} is damaged (not an object-library manifest: "
                               f"{type(exc).__name__} {exc}); {fix}") from None
        for rel in files:
            inside(root, rel, f"{mpath} (files)", fix)
        for o in objects:
            for rel in o.files():
                inside(root, rel, f"{mpath} (object {o.name!r})", fix)
                if rel not in files:
                    raise DatasetError(f"{mpath}: object {o.name!r} names {rel!r}, which its 'files' table does "
                                       f"not record (no sha256 to check it against); {fix}")
        return Library(root, objects, files, meta)

    def __len__(self) -> int:
        return len(self.objects)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def get(self, name: str) -> ObjectRecord:
        try:
            return self._by_name[name]
        except KeyError:
            raise InputError(
                f"object {name!r} is not in library {self.root}; `simgrasp assets list --library {self.root}` "
                "shows the names"
            ) from None

    def by_split(self, split: str | None) -> list[ObjectRecord]:
        if split is None or split == "all":
            return list(self.objects)
        return [o for o in self.objects if o.split == split]

    @cached_property
    def splits(self) -> list[str]:
        return sorted({o.split for o in self.objects})

    def path(self, relpath: str, check: bool = True) -> Path:
        """Path of a file named in a record, refused unless it lies inside the library; with `check` (the
        readers' default) the file's content is checked against the sha256 the manifest records, once per
        process, so no stage uses a library file that differs from its manifest."""
        p = inside(self.root, relpath, f"library {self.root / MANIFEST}")
        if check and relpath not in self._verified:
            digest = self.files.get(relpath)
            fix = f"rebuild the library (`simgrasp assets build`) or re-import into {self.root}"
            if digest is None:
                raise DamagedFileError(f"{p}: {self.root / MANIFEST} records no sha256 of it; {fix}")
            try:
                ok = sha256_file(p) == digest
            except OSError as exc:
                raise DamagedFileError(f"{p} cannot be read ({exc.strerror or exc}); {fix}") from None
            if not ok:
                raise DamagedFileError(f"{p} is damaged: its content differs from the sha256 recorded in "
                                       f"{self.root / MANIFEST}; {fix}")
            self._verified.add(relpath)
        return p

    @cached_property
    def hash(self) -> str:
        """Identity of the library: hash of its manifest's file table (names and content hashes)."""
        from simgrasp.io.hashing import sha256_json

        objects = [_located_nowhere(o.to_json()) for o in self.objects]
        return sha256_json({"files": self.files, "objects": objects})

    def verify(self) -> list[str]:
        """Files whose content differs from the manifest (empty list: the library is intact)."""
        bad = []
        for rel, digest in sorted(self.files.items()):
            p = self.path(rel, check=False)
            if not p.is_file() or sha256_file(p) != digest:
                bad.append(rel)
        return bad


def _located_nowhere(d: dict[str, Any]) -> dict[str, Any]:
    """A record without the absolute paths of an import's source files (the content hashes stay), so the
    same meshes imported from another folder or machine give the same library hash."""
    if d.get("source") is None and "alternatives" not in d.get("extra", {}):
        return d  # built-in objects: unchanged
    out = {**d, "source": None}
    out["extra"] = {k: v for k, v in d.get("extra", {}).items() if k != "alternatives"}
    return out


def write_manifest(root: Path, objects: list[ObjectRecord], **meta: Any) -> Path:
    """Write `manifest.json` for the object folders already under `root` (hashes every referenced file)."""
    root = Path(root)
    files: dict[str, str] = {}
    for o in objects:
        for rel in (o.visual_mesh, o.collision_mesh, *o.hulls):
            p = root / rel
            if not p.is_file():
                raise DatasetError(f"library {root}: object {o.name} references missing file {rel}")
            files[rel] = sha256_file(p)
    doc = {
        "kind": "object-library",
        "schema_version": LIBRARY_SCHEMA_VERSION,
        **meta,
        "objects": [o.to_json() for o in sorted(objects, key=lambda o: o.name)],
        "files": dict(sorted(files.items())),
    }
    atomic_write_json(root / MANIFEST, doc)
    return root / MANIFEST


def default_library_dir() -> Path:
    """The built-in library shipped in the repository's `assets/library` (override: $SIMGRASP_LIBRARY)."""
    env = os.environ.get("SIMGRASP_LIBRARY")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "assets" / "library"
