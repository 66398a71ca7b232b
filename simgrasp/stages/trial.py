"""The trial stage: `run_trial(config, inputs, out) -> TrialReport` runs grasps from a GraspGroup file as
MuJoCo trials in a dataset scene (`simgrasp.physics.trials.run_trials`): one line per grasp (outcome,
reason, lift, slip), optionally the results (`.npz` of the TrialResults arrays plus a JSON metadata string)
and pictures of one trial exactly as it ran (`simgrasp.physics.trajectory.trial_pictures`: frames side by
side, or an mp4)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tyro.conf import Positional

from simgrasp.core.errors import InputError
from simgrasp.stages.base import StageReport


@dataclass(frozen=True)
class TrialInputs:
    """What the trial stage reads."""

    dataset: Positional[Path]
    """dataset directory written by `simgrasp scenes`"""
    grasps: Path
    """GraspGroup .npy (N, 17)"""
    library: Path | None = None
    """object library (default: the dataset's)"""


@dataclass(frozen=True)
class TrialOutputs:
    """Where the trial stage writes (each optional)."""

    out: Path | None = None
    """write results to this .npz"""
    png_strip: Path | None = None
    """PNG with frames of one trial side by side"""
    video: Path | None = None
    """mp4 of one trial (needs imageio-ffmpeg)"""


@dataclass(frozen=True)
class GraspTrialsConfig:
    """Which scene, the trial protocol and its levers."""

    scene: int
    """scene id"""
    target: int | None = None
    """target object id for every grasp (default: column 16)"""
    friction: float | None = None
    """pad-object mu (default: each target's friction)"""
    score: bool = False
    """also compute physical scores (smallest succeeding mu)"""
    fast: bool = False
    """all speed levers on (TrialConfig.fast()); default: reference"""
    threads: int = 2
    """trial threads"""
    index: int = 0
    """which grasp --png-strip / --video show"""


@dataclass(frozen=True)
class TrialReport(StageReport):
    lines: tuple[str, ...]
    files: tuple[str, ...]


def run_trial(config: GraspTrialsConfig, inputs: TrialInputs, out: TrialOutputs) -> TrialReport:
    """Run the trials and write what `out` asks for."""
    import dataclasses

    import numpy as np

    from simgrasp.gripper.geometry import GripperGeometry
    from simgrasp.io.grasps import load_graspgroup
    from simgrasp.physics.config import TrialConfig
    from simgrasp.physics.model import TrialModel
    from simgrasp.physics.results import result_lines, write_trial_results
    from simgrasp.physics.trials import run_trials
    from simgrasp.sensing.pictures import load_dataset_scene

    spec, library = load_dataset_scene(inputs.dataset, config.scene, inputs.library)
    grasps = load_graspgroup(inputs.grasps, max_width=GripperGeometry().max_width)  # validated: R, widths
    targets = np.full(len(grasps), config.target, dtype=np.int64) if config.target is not None else grasps.object_id
    if config.index < 0 or (len(grasps) and config.index >= len(grasps)):
        raise InputError(f"--index {config.index}: the grasp file has {len(grasps)} grasps")
    cfg = dataclasses.replace(TrialConfig.fast() if config.fast else TrialConfig.reference(), threads=config.threads)
    tm = TrialModel(spec, library, cfg)
    res = run_trials(tm, grasps, targets, config.friction)
    scores = None
    if config.score:
        from simgrasp.physics.score import physical_scores

        scores = physical_scores(tm, grasps, targets)
    files: list[str] = []
    if out.out is not None:
        write_trial_results(out.out, res, cfg, scores, parent=inputs.grasps, scene=config.scene,
                            dataset=str(inputs.dataset))
        files.append(str(out.out))
    if out.png_strip is not None or out.video is not None:
        from simgrasp.physics.trajectory import trial_pictures

        files += [str(p) for p in trial_pictures(tm, grasps[[config.index]], int(targets[config.index]),
                                                 config.friction, strip=out.png_strip, video=out.video)]
    lines = tuple(result_lines(res, None if scores is None else scores.score))
    return TrialReport(lines=lines, files=tuple(files))
