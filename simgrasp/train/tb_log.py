"""TensorBoard logging of a training run (beside RUN/metrics.csv): `RUN/tensorboard/`.

On whenever the `tensorboard` package is installed (the `tensorboard` extra; `SIMGRASP_TENSORBOARD=0`
turns it off). What it writes, read with `tensorboard --logdir RUN/tensorboard` (or a folder of runs):

* `step/loss` and `step/<term>` (each loss term) and `step/lr` at every optimizer step;
* `epoch/<column>` for every numeric column of metrics.csv (loss, accuracies, seconds, ...) per epoch;
* `config` (text): the resolved run configuration, as written to RUN/config.json.

A resumed run purges the events from its first new step on, so a crash mid-epoch leaves no duplicate points.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

TB_DIR = "tensorboard"
_EVENT_TIME = re.compile(r"events\.out\.tfevents\.(\d+)\.")


def tensorboard_available() -> bool:
    """True when TensorBoard logging will run (package importable, not turned off)."""
    if os.environ.get("SIMGRASP_TENSORBOARD", "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        return False
    return True


def _wait_for_later_event_file(tb_dir: Path) -> None:
    """Sleep (under 1 s) until a new event file's name sorts after every one in `tb_dir`.

    TensorBoard reads a folder's event files in name order and purges by that order, and the name is
    `events.out.tfevents.<whole seconds>.<host>.<pid>.<counter>`: two files of one process opened in one
    second sort by the counter as text ("10" before "9"), so a quick resume's events could be read first.
    """
    if not tb_dir.is_dir():
        return
    stamps = [int(m.group(1)) for f in tb_dir.iterdir() if (m := _EVENT_TIME.match(f.name))]
    if not stamps:
        return
    wait = max(stamps) + 1 - time.time()
    if wait > 1.0:  # a file from the future (another machine's clock): waiting cannot put the new one after it
        log.warning("%s holds an event file %.0f s in the future; TensorBoard may read this resume's steps "
                    "before it", tb_dir, wait - 1.0)
    elif wait > 0:
        time.sleep(wait)


class TensorBoardLog:
    """Scalars per step and per epoch and the config as text; every method is a no-op when disabled."""

    def __init__(self, out: str | Path, config: dict[str, Any], start_step: int = 0):
        self.writer = None
        if not tensorboard_available():
            return
        from torch.utils.tensorboard import SummaryWriter

        _wait_for_later_event_file(Path(out) / TB_DIR)
        self.writer = SummaryWriter(str(Path(out) / TB_DIR), purge_step=start_step + 1 if start_step > 0 else None)
        if start_step == 0:
            text = json.dumps(config, indent=2, sort_keys=True, default=str)
            self.writer.add_text("config", "```json\n" + text + "\n```", 0)

    @property
    def enabled(self) -> bool:
        return self.writer is not None

    def step(self, step: int, loss: float, terms: dict[str, Any], lr: float) -> None:
        """Scalars of one optimizer step (`terms`: floats or 0-d tensors)."""
        if self.writer is None:
            return
        self.writer.add_scalar("step/loss", float(loss), step)
        self.writer.add_scalar("step/lr", float(lr), step)
        for k, v in terms.items():
            x = float(v.detach()) if hasattr(v, "detach") else float(v)
            if math.isfinite(x):
                self.writer.add_scalar(f"step/{k}", x, step)

    def epoch(self, epoch: int, row: dict[str, Any]) -> None:
        """Every numeric column of one metrics.csv row, at the epoch number; flushed."""
        if self.writer is None:
            return
        for k, v in row.items():
            if k != "epoch" and isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                self.writer.add_scalar(f"epoch/{k}", v, epoch)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
