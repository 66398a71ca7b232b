"""The scene families that ship with the package (`simgrasp/scenes/families/*.toml`) and the one rule that
turns a `--family` value into a file: `resolve_family`.

A value that names an existing file is that file. Otherwise a family name (`pile`), the name with its
suffix (`pile.toml`) or the repository path (`scenes/pile.toml`, which is a link to the packaged file in
a checkout) gives the packaged family, so the documented commands work from any folder and in an
installed package.
"""

from __future__ import annotations

from pathlib import Path

from simgrasp.core.errors import ConfigError

FAMILY_DIR = Path(__file__).resolve().parent / "families"


def family_names() -> list[str]:
    """Names of the packaged scene families, sorted."""
    return sorted(p.stem for p in FAMILY_DIR.glob("*.toml"))


def resolve_family(spec: str | Path) -> Path:
    """The scene-family TOML file `spec` names (a path, or a packaged family's name); a ConfigError that
    lists the valid values otherwise."""
    p = Path(spec)
    if p.is_file():
        return p
    if p.suffix in ("", ".toml") and str(p.parent) in (".", "scenes"):
        packaged = FAMILY_DIR / f"{p.stem}.toml"
        if packaged.is_file():
            return packaged
    raise ConfigError(f"scene family {str(spec)!r}: no such file and no packaged family of that name; pass one "
                      f"of {', '.join(family_names())} or a path to a scene-family TOML file")
