"""Helpers that generate the tiny, really generated, labelled test datasets (scenes stage, then labels)."""

from __future__ import annotations

from pathlib import Path


def tiny_scene_toml(family: str = "pile", split: str = "all", unique_objects: bool = False, views: int = 3,
                    camera: tuple[int, int, float] = (160, 120, 150.0), ply: bool | None = False) -> str:
    """A scene-family TOML of 3-4 objects, `views` rendered views of `camera` = (width, height, focal px);
    `ply` None leaves the [output] section out (the stage's default)."""
    w, h, f = camera
    text = (f'family = "{family}"\nsplit = "{split}"\nn_objects = [3, 4]\n'
            f"unique_objects = {str(unique_objects).lower()}\n[views]\ncount = {views}\n"
            f"[camera]\nwidth = {w}\nheight = {h}\nfx = {f}\nfy = {f}\n")
    return text if ply is None else text + f"[output]\nply = {str(ply).lower()}\n"


def generate_tiny_dataset(work: Path, library_dir: Path, toml_text: str, count: int, seed: int, n_points: int,
                          n_views: int, physics_budget: int) -> Path:
    """The scenes stage then the labels stage (6 angles x 4 depths, one worker) into `work`/dataset."""
    from simgrasp.candidates import CandidateConfig
    from simgrasp.labels.config import LabelConfig
    from simgrasp.stages.labels import LabelsConfig, LabelsInputs, run_labels
    from simgrasp.stages.scenes import ScenesConfig, ScenesInputs, run_scenes

    toml = Path(work) / "tiny.toml"
    toml.write_text(toml_text)
    root = Path(work) / "dataset"
    run_scenes(ScenesConfig(count=count, seed=seed, no_progress=True), ScenesInputs(toml, library=Path(library_dir)),
               root)
    cand = CandidateConfig(n_points=n_points, n_views=n_views, n_angles=6, cache_dir=str(Path(work) / "cand_cache"))
    rep = run_labels(LabelsConfig(LabelConfig(candidates=cand, physics_budget=physics_budget), threads=1,
                                  no_progress=True), LabelsInputs(), root)
    assert rep.status == "complete" and rep.scenes_labeled == count
    return root


def corrupt(root: str | Path, name: str, model: str, params: dict | None = None, seed: int = 0,
            score: str | None = None, force: bool = False) -> dict:
    """Overlay `name` of dataset `root` with corruption `model` through the corrupt stage; its meta.json."""
    from simgrasp.io.overlays import read_overlay_meta
    from simgrasp.stages.corrupt import CorruptConfig, CorruptInputs, corruption_model, run_corrupt

    config = CorruptConfig(corruption_model(model, **(params or {})), seed=seed, score=score, force=force)  # type: ignore[arg-type]
    run_corrupt(config, CorruptInputs(Path(root)), Path(root) / "corruptions" / name)
    return read_overlay_meta(root, name)
