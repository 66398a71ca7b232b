"""Scene family configuration: the frozen `SceneConfig` and its TOML files (`scenes/*.toml`).

A scene-family file holds the `SceneConfig` fields at top level and an optional `[settle]` table
(`SettleConfig`). Tables named in `STAGE_SECTIONS` (`[views]`, `[camera]`, `[noise]`, `[output]`) belong to
the scenes stage (`simgrasp.stages.scenes`) and are ignored here. Unknown keys are errors that name the
key, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from simgrasp.core.errors import ConfigError
from simgrasp.runtime.ranges import LIMITS, check_range

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FAMILIES = ("pile", "packed", "bin")
STAGE_SECTIONS = ("views", "camera", "noise", "output")


@dataclass(frozen=True)
class SettleConfig:
    """When a scene counts as settled (docs/design.md §5) and how long to try."""

    max_time_s: float = 4.0  # cap on simulated time per settling phase
    check_every_s: float = 0.05  # rest test interval
    rest_checks: int = 2  # consecutive rest tests needed (a bounce apex is momentarily slow)
    lin_tol_m_s: float = 0.001  # every object slower than 1 mm/s ...
    ang_tol_rad_s: float = 0.01  # ... and 0.01 rad/s
    drop_box_time_s: float = 1.5  # pile: cap on the phase with the drop box before it is removed
    # Settling-only velocity damping (time constants, s): damps the slow rocking of round objects and
    # the rolling that carries them off the workspace. The stored scene has no damping; a final undamped
    # check (`verify_time_s`) confirms every object stays at rest without it. 0 disables a term.
    angular_damping_time_s: float = 0.2
    linear_damping_time_s: float = 1.0
    verify_time_s: float = 0.6  # cap on the undamped check
    # Settling-only noslip solver passes: MuJoCo's soft contacts let round objects resting on each other
    # creep at ~0.01 rad/s forever, which a rest test at 0.01 rad/s never accepts; noslip removes the creep.
    noslip_iterations: int = 20
    sleep: bool = True  # MuJoCo island sleeping after the drop phase (off again for the final check)


@dataclass(frozen=True)
class SceneConfig:
    """A scene family: which objects, how many, where and how they are placed."""

    family: str = "pile"  # pile | packed | bin
    split: str = "seen"  # library split objects are drawn from ("all" for every object)
    n_objects: tuple[int, int] = (5, 12)  # inclusive range
    unique_objects: bool = True  # no object twice in a scene while the split has enough objects
    table_size_xy: tuple[float, float] = (0.6, 0.6)
    table_thickness: float = 0.05
    table_friction: float = 0.8
    workspace_xy: tuple[float, float, float, float] = (-0.15, 0.15, -0.15, 0.15)  # xmin xmax ymin ymax
    drop_height: tuple[float, float] = (0.03, 0.10)  # m, gap below the first object; later ones stack above
    drop_gap: tuple[float, float] = (0.005, 0.03)  # m, vertical gap between consecutive dropped objects
    friction: tuple[float, float] | None = (0.4, 1.0)  # per-instance sliding friction; None: library value
    density: tuple[float, float] | None = (300.0, 1200.0)  # kg/m^3 per instance; None: library mass
    wall_height: float = 0.12  # pile drop box / bin walls
    wall_thickness: float = 0.01
    drop_margin: float = 0.02  # pile: drop box inset from the workspace edge
    packed_gap: float = 0.005  # packed: min clearance between footprints
    packed_min_probability: float = 0.02  # packed: ignore stable poses rarer than this
    packed_tries: int = 60  # packed: placement tries per object before it is left out
    max_attempts: int = 10  # resamples per scene before it is reported as failed
    settle: SettleConfig = field(default_factory=SettleConfig)

    def __post_init__(self) -> None:
        validate_scene_config(self)

    def replace(self, **changes: Any) -> SceneConfig:
        return dataclasses.replace(self, **changes)


def _err(source: str, name: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: field {name!r} {msg}")


def _range(cfg: Any, name: str, source: str, lo: float = 0.0, integer: bool = False, strict: bool = False) -> None:
    v = getattr(cfg, name)
    if v is None:
        return
    if len(v) != 2 or v[0] > v[1]:
        raise _err(source, name, f"must be [min, max] with min <= max, got {list(v)}")
    for x in v:
        if integer and int(x) != x:
            raise _err(source, name, f"must hold integers, got {list(v)}")
        if x < lo or (strict and x <= lo):
            raise _err(source, name, f"must be {'>' if strict else '>='} {lo}, got {list(v)}")


def validate_scene_config(cfg: SceneConfig, source: str = "SceneConfig") -> None:
    """Raise ConfigError naming the field at fault."""
    if cfg.family not in FAMILIES:
        raise _err(source, "family", f"must be one of {FAMILIES}, got {cfg.family!r}")
    _range(cfg, "n_objects", source, lo=1, integer=True)
    if cfg.n_objects[1] > LIMITS["objects"]:
        raise _err(source, "n_objects",
                   f"must be at most {LIMITS['objects']} objects per scene, got {list(cfg.n_objects)}")
    for f in fields(cfg):  # every number finite (nan passes every comparison)
        v = getattr(cfg, f.name)
        for x in v if isinstance(v, tuple) else (v,):
            if isinstance(x, float):
                check_range(f"{source}: field {f.name!r}", x)
    for f in fields(cfg.settle):
        v = getattr(cfg.settle, f.name)
        if not isinstance(v, bool):  # simulated seconds, tolerances and counts: bounded to keep a scene cheap
            check_range(f"{source}: field 'settle.{f.name}'", v, hi=60.0 if f.name.endswith("_s") else 10_000)
    if cfg.max_attempts > 1000 or cfg.packed_tries > 10_000:
        raise _err(source, "max_attempts" if cfg.max_attempts > 1000 else "packed_tries",
                   "must be at most 1000 (max_attempts) / 10000 (packed_tries)")
    _range(cfg, "drop_height", source)
    _range(cfg, "drop_gap", source)
    _range(cfg, "friction", source, strict=True)
    _range(cfg, "density", source, strict=True)
    if len(cfg.table_size_xy) != 2 or min(cfg.table_size_xy) <= 0:
        raise _err(source, "table_size_xy", f"must be two positive sizes in m, got {list(cfg.table_size_xy)}")
    ws = cfg.workspace_xy
    if len(ws) != 4 or ws[0] >= ws[1] or ws[2] >= ws[3]:
        raise _err(source, "workspace_xy", f"must be [xmin, xmax, ymin, ymax] with min < max, got {list(ws)}")
    hx, hy = cfg.table_size_xy[0] / 2, cfg.table_size_xy[1] / 2
    if ws[0] < -hx or ws[1] > hx or ws[2] < -hy or ws[3] > hy:
        raise _err(source, "workspace_xy",
                   f"{list(ws)} must lie on the table (table_size_xy {list(cfg.table_size_xy)})")
    for name in ("table_thickness", "wall_height", "wall_thickness"):
        if getattr(cfg, name) <= 0:
            raise _err(source, name, f"must be > 0, got {getattr(cfg, name)}")
    if cfg.table_friction <= 0:
        raise _err(source, "table_friction", f"must be > 0, got {cfg.table_friction}")
    if cfg.drop_margin < 0 or 2 * cfg.drop_margin >= min(ws[1] - ws[0], ws[3] - ws[2]):
        raise _err(source, "drop_margin", f"must be >= 0 and smaller than half the workspace, got {cfg.drop_margin}")
    if cfg.packed_gap < 0:
        raise _err(source, "packed_gap", f"must be >= 0, got {cfg.packed_gap}")
    if not 0 <= cfg.packed_min_probability < 1:
        raise _err(source, "packed_min_probability", f"must be in [0, 1), got {cfg.packed_min_probability}")
    if cfg.packed_tries < 1 or cfg.max_attempts < 1:
        raise _err(source, "max_attempts" if cfg.max_attempts < 1 else "packed_tries", "must be >= 1")
    s = cfg.settle
    for name in ("max_time_s", "check_every_s", "lin_tol_m_s", "ang_tol_rad_s", "drop_box_time_s", "verify_time_s"):
        if getattr(s, name) <= 0:
            raise _err(source, f"settle.{name}", f"must be > 0, got {getattr(s, name)}")
    for name in ("angular_damping_time_s", "linear_damping_time_s"):
        if getattr(s, name) < 0:
            raise _err(source, f"settle.{name}", f"must be >= 0 (0 = off), got {getattr(s, name)}")
    if s.noslip_iterations < 0:
        raise _err(source, "settle.noslip_iterations", f"must be >= 0, got {s.noslip_iterations}")
    if s.rest_checks < 1:
        raise _err(source, "settle.rest_checks", f"must be >= 1, got {s.rest_checks}")


def _coerce(cls: type, data: Mapping[str, Any], source: str, prefix: str = "") -> dict[str, Any]:
    """Keyword arguments for dataclass `cls` from TOML data (lists -> tuples), unknown keys rejected."""
    known = {f.name: f for f in fields(cls)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise ConfigError(
                f"{source}: unknown field {prefix + key!r}; known fields: {', '.join(sorted(known))}"
            )
        if isinstance(value, list):
            value = tuple(value)
        if isinstance(value, str) and value.lower() == "none" and key in ("friction", "density"):
            value = None
        out[key] = value
    return out


def scene_config_from_dict(data: Mapping[str, Any], source: str = "config") -> SceneConfig:
    """A SceneConfig from a parsed TOML document (stage sections ignored)."""
    data = {k: v for k, v in data.items() if k not in STAGE_SECTIONS}
    settle = data.pop("settle", {})
    if not isinstance(settle, Mapping):
        raise ConfigError(f"{source}: field 'settle' must be a table ([settle])")
    try:
        kw = _coerce(SceneConfig, data, source)
        kw["settle"] = SettleConfig(**_coerce(SettleConfig, settle, source, "settle."))
        cfg = SceneConfig(**kw)
    except ConfigError as exc:  # validation names "SceneConfig"; say which file instead
        msg = str(exc)
        if msg.startswith("SceneConfig:"):
            msg = source + msg[len("SceneConfig"):]
        raise ConfigError(msg) from None
    except TypeError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return cfg


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, with errors that name the file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist; check the path")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"config file {p} cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a text file (byte {exc.start} is not UTF-8); pass a scene-family TOML "
                          "file such as scenes/pile.toml") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{p}: values nested too deeply to be a scene family") from None


def load_scene_config(path: str | Path) -> SceneConfig:
    """Load a scene family: a TOML file, or a packaged family's name (`pile`; `simgrasp.scenes.families`)."""
    from simgrasp.scenes.families import resolve_family

    return scene_config_from_dict(read_toml(resolve_family(path)), source=str(path))
