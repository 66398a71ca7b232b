"""Object names: what characters a library object's name may hold."""

from __future__ import annotations

import re

from simgrasp.io.atomic import TMP_MARK


def sanitize(name: str) -> str:
    """A file-system- and MJCF-safe object name ("object" when nothing usable is left)."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name.strip()).strip("._-")
    name = name.replace(TMP_MARK, "_")
    return name or "object"
