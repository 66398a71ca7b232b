"""A distributed run stops writing when its driver dies: `simgrasp scenes --backend ray` is SIGKILLed
(its whole process group) while its tasks are running on a local Ray instance, whose workers live in
process groups of their own; after the kill no file or folder of the dataset is created, renamed into
place or changed. The tasks check, before every write and rename, that the driver still holds the
dataset's lock (`simgrasp.io.lock.check_fences`), and queued tasks stop before they start writing.
"""

from __future__ import annotations

import pytest
from faults import kill_ray_driver_mid_run

pytest.importorskip("ray")
pytestmark = pytest.mark.xdist_group("ray")


@pytest.mark.slow
def test_nothing_is_written_after_the_driver_is_killed(tmp_path):
    r = kill_ray_driver_mid_run(tmp_path)
    assert r["shards_at_kill"] >= 2
    assert r["added_after_kill"] == [] and r["changed_after_kill"] == [], r
