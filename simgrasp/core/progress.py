"""The progress bar every long stage shows on stderr (tqdm), so they all look and resume alike."""

from __future__ import annotations

import sys

from tqdm import tqdm


def stage_bar(total: int, desc: str, unit: str, enabled: bool, initial: int = 0) -> tqdm:
    """A tqdm bar on stderr for `total` items, `initial` of them already done (a resumed run)."""
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, smoothing=0.1)
