"""The end-to-end demo stage (`simgrasp demo`): data -> corruption -> training -> evaluation in simulation.

On the built-in library and scene families, small enough for a 2-core CPU in about 10-12 minutes:

1. scenes + labels (`simgrasp.sensing.stage.run_scenes`, `simgrasp.labels.stage.run_labels`): a small
   training set of seen-object piles with analytic and physics labels, and two test sets (seen, novel);
2. corruption (`simgrasp.corrupt.corrupt_dataset`): kappa1 = 0.5 of the labels missing (MCAR);
3. training (`simgrasp.train`): the `cpu` network, briefly, once with the baseline loss and once with
   the robust loss, on the corrupted labels;
4. evaluation (`simgrasp.evaluate`): both networks and the analytic / random / oracle planners, analytic
   AP and physics on the test scenes, clutter removal for each planner; the table, precision plot,
   success-by-family plot and a render of executed grasps land in DIR/eval.

The run ends with the results table (`simgrasp.evaluate.report.markdown_table`, the layout of
docs/results.md), also as JSON (`DemoReport.table_json`).
"""

from __future__ import annotations

import dataclasses
import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simgrasp.evaluate.config import ClutterConfig, EvalConfig, PhysicsEvalConfig


@dataclass(frozen=True)
class DemoConfig:
    """Sizes of the demo (defaults: about 10-12 minutes on 2 shared cores, docs/results.md)."""

    train_scenes: int = 10  # labels cost about 3-8 s a scene (analytic + physics; 8 on a loaded machine)
    test_scenes: int = 2  # per test split (seen, novel)
    n_objects: tuple[int, int] = (4, 5)
    views: int = 8  # rendered views per scene: more training samples for the price of a render (labels are per scene)
    physics_budget: int = 40  # verified candidates per training scene
    # The demo trains on the analytic scores: with a physics budget of tens of trials per scene only
    # about 1 % of the label rows are verified, so physical scores leave the network almost no positive
    # grasp to learn from (a few cells per cloud); the physics labels still rank the oracle's grasps.
    score: str = "analytic"
    kappa: float = 0.5  # missing labels (paper section 5.1)
    train_epochs: int = 8  # 10 scenes x 8 views / batch 2 = 40 steps an epoch, 320 in all per loss (~0.65 s a step)
    # "late": the full lr 1e-3 until the last epoch, then 1e-4 (TrainConfig.scaled_to). The graspnet shape
    # scaled to 6 epochs trained epochs 4-6 at 1e-4..1e-6, half of an already short run barely moving.
    lr_schedule: str = "late"
    eval_views: tuple[int, ...] = (0, 1)  # test views evaluated per scene (AP, physics)
    losses: tuple[str, ...] = ("baseline", "robust")
    top_k: int = 5  # physics: executed grasps per test view
    clutter_rounds: int = 1
    clutter_seeds: tuple[int, ...] = (0,)
    seed: int = 0
    workers: int = 1

    def eval_config(self) -> EvalConfig:
        return EvalConfig(modes=("analytic", "physics", "clutter"), views=tuple(self.eval_views),
                          physics=PhysicsEvalConfig(top_k=self.top_k),
                          clutter=ClutterConfig(rounds=self.clutter_rounds, seeds=self.clutter_seeds))


@dataclass
class DemoReport:
    """What ran, where its outputs are, and how long each stage took."""

    out: Path
    table: str = ""  # the results table (markdown), as `simgrasp evaluate` prints it
    table_json: dict[str, Any] = field(default_factory=dict)  # the same table for machines
    files: dict[str, str] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


def _scenes(out: Path, split: str, count: int, cfg: DemoConfig, seed: int, say: Callable[[str], None]) -> Path:
    from simgrasp.sensing.stage import ScenesStageConfig, load_stage_config, run_scenes

    repo = Path(__file__).resolve().parents[2]
    toml = repo / "scenes" / "pile.toml"
    base = load_stage_config(toml, count=count, seed=seed, views=cfg.views) if toml.is_file() else \
        ScenesStageConfig(count=count, seed=seed)
    scene = dataclasses.replace(base.scene, split=split, n_objects=tuple(cfg.n_objects))  # type: ignore[arg-type]  # n_objects is a (min, max) pair
    stage = dataclasses.replace(base, scene=scene, ply=False)
    say(f"scenes: {count} {split} piles of {cfg.n_objects[0]}-{cfg.n_objects[1]} objects -> {out}")
    meta = run_scenes(stage, out, workers=cfg.workers, progress=False)
    say(f"scenes: {meta['scenes_accepted']} accepted, {meta['scenes_failed']} failed")
    return out


def merge_docs(docs: list[dict[str, Any]], config: EvalConfig) -> dict[str, Any]:
    """One results document of one planner evaluated on several datasets (scenes pooled per split)."""
    from simgrasp.evaluate.runner import aggregate

    out = dict(docs[0])
    out["scenes"] = [s for d in docs for s in d["scenes"]]
    out["dataset"] = [d["dataset"] for d in docs]
    out["parent_hash"] = [d["parent_hash"] for d in docs]
    out["aggregate"] = aggregate(out["scenes"], config)
    clutter = [d["clutter"] for d in docs if "clutter" in d]
    if clutter:
        out["clutter"] = clutter[0]
    return out


class _EpochLines(logging.Handler):
    """Forwards the training loop's per-epoch log line to the demo's progress output."""

    def __init__(self, say: Callable[[str], None], prefix: str) -> None:
        super().__init__(logging.INFO)
        self.say, self.prefix = say, prefix

    def emit(self, record: logging.LogRecord) -> None:
        self.say(f"{self.prefix}{record.getMessage()}")


def _train(train_ds: Path, overlay: str, loss: str, cfg: DemoConfig, run_dir: Path,
           say: Callable[[str], None] = lambda m: None) -> Path:
    """Train the cpu network with `loss` on `train_ds` with overlay `overlay`; returns the run directory."""
    from simgrasp.train import TrainConfig, train  # torch: imported only when the demo trains
    from simgrasp.train.compute import DEFAULT_LOADER_WORKERS, choose_threads

    if (run_dir / "summary.json").is_file():  # a rerun of the demo reuses finished runs
        return run_dir
    # scaled_to: the lr schedule for this short run (cfg.lr_schedule; "graspnet" puts graspnet-baseline's
    # decays at the same fractions of the run, whose own epochs 8/12/16 a demo never reaches).
    # The package's thread policy (one torch thread + a loader worker; simgrasp.train.compute), as `simgrasp train`.
    tc = TrainConfig(net="cpu", loss=loss, corruption=overlay, seed=cfg.seed, threads=choose_threads(),
                     loader_workers=DEFAULT_LOADER_WORKERS,
                     score=cfg.score, bn_recalibrate_samples=8).scaled_to(cfg.train_epochs, decay=cfg.lr_schedule)
    logger = logging.getLogger("simgrasp.train.loop")
    handler, level, propagate = _EpochLines(say, f"train {loss}: "), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # the line is said once, through the demo's progress output
    try:  # an interrupted run (checkpoint, no summary) continues where it stopped
        train(train_ds, tc, run_dir, resume=(run_dir / "checkpoint.pt").is_file(), progress=False)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate
    return run_dir


def run_demo(out: str | Path, config: DemoConfig = DemoConfig(), progress: Callable[[str], None] | None = None
             ) -> DemoReport:
    """Run every stage of the demo into `out`; see the module docstring."""
    t_start = time.perf_counter()

    def say(msg: str) -> None:
        line = f"[demo {time.perf_counter() - t_start:6.0f} s] {msg}"
        (progress or (lambda m: print(m, file=sys.stderr, flush=True)))(line)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rep = DemoReport(out)
    cfg = config

    t0 = time.perf_counter()
    train_ds = _scenes(out / "train", "seen", cfg.train_scenes, cfg, cfg.seed, say)
    tests = [_scenes(out / f"test_{s}", s, cfg.test_scenes, cfg, cfg.seed + 1 + k, say)
             for k, s in enumerate(("seen", "novel"))]
    rep.timings["scenes_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    from simgrasp.corrupt import corrupt_dataset
    from simgrasp.labels.config import LabelConfig
    from simgrasp.labels.stage import run_labels

    say(f"labels: analytic + physics (budget {cfg.physics_budget} trials/scene) on {cfg.train_scenes} scenes")
    run_labels(train_ds, LabelConfig(physics_budget=cfg.physics_budget, seed=cfg.seed), workers=cfg.workers,
               progress=False)
    say("labels: done")
    rep.timings["labels_s"] = time.perf_counter() - t0

    overlay = f"missing_{cfg.kappa:g}"
    m = corrupt_dataset(train_ds, overlay, "missing", {"kappa": cfg.kappa}, seed=cfg.seed, overwrite=True,
                        score_source=cfg.score)
    say(f"corrupt: overlay {overlay} (achieved ratios {m.get('ratios')})")

    runs: list[tuple[str, Path]] = []
    t0 = time.perf_counter()
    for loss in cfg.losses:
        run_dir = out / "runs" / f"{loss}_{overlay}"
        say(f"train: cpu network, loss {loss}, {cfg.train_epochs} epochs (lr schedule {cfg.lr_schedule}) "
            f"on {overlay}")
        runs.append((f"network/{loss}", _train(train_ds, overlay, loss, cfg, run_dir, say)))
        say(f"train: {loss} done -> {run_dir}")
    rep.timings["train_s"] = time.perf_counter() - t0

    from simgrasp.evaluate.planners import AnalyticPlanner, OraclePlanner, RandomPlanner
    from simgrasp.evaluate.report import write_outputs
    from simgrasp.evaluate.runner import evaluate_dataset

    planners: list[tuple[str, Any]] = []
    if runs:
        from simgrasp.train.planner import NetworkPlanner  # torch: only when networks were trained

        planners += [(label, NetworkPlanner(run_dir, name=label)) for label, run_dir in runs]
    planners += [("analytic", AnalyticPlanner(seed=cfg.seed)), ("random", RandomPlanner(seed=cfg.seed)),
                 ("oracle", OraclePlanner())]
    ecfg = cfg.eval_config()
    docs = []
    t0 = time.perf_counter()
    for label, planner in planners:
        say(f"evaluate: {label} (analytic AP + physics top-{cfg.top_k} on {2 * cfg.test_scenes} test scenes x "
            f"{len(cfg.eval_views)} view(s), "
            f"clutter {cfg.clutter_rounds} round(s) x {len(cfg.clutter_seeds)} seed(s))")
        per = []
        for k, ds in enumerate(tests):
            c = ecfg if k == len(tests) - 1 else dataclasses.replace(ecfg, modes=("analytic", "physics"))
            per.append(evaluate_dataset(ds, planner, c, progress=say))
        doc = merge_docs(per, ecfg)
        doc["planner"]["label"] = label
        docs.append(doc)
    rep.timings["evaluate_s"] = time.perf_counter() - t0
    eval_dir = out / "eval"
    rep.files = write_outputs(eval_dir, docs)
    try:
        rep.files["executed_grasps"] = str(_render_executed(tests[0], docs, planners, eval_dir / "executed_grasps.png"))
    except Exception as exc:  # noqa: BLE001 -- a picture is not worth failing the demo for; say why
        say(f"render of executed grasps skipped: {exc}")
    from simgrasp.evaluate.report import json_safe, markdown_table, table_json

    rep.table = markdown_table([json_safe(d) for d in docs])
    rep.table_json = table_json(docs)
    rep.timings["total_s"] = time.perf_counter() - t_start
    say(f"done in {rep.timings['total_s']:.0f} s")
    return rep


def _render_executed(dataset: Path, docs: list[dict[str, Any]], planners: list[tuple[str, Any]], path: Path,
                     view: int = 0) -> Path:
    """Each planner's executed grasps in the first evaluated scene of `dataset`, side by side (colour = outcome).

    Results store verdicts, not poses: every planner is deterministic per view, so re-planning gives the
    grasps the evaluation judged; the re-planned scores are checked against the stored ones, and where
    they differ the grasps are executed again (same trial settings) rather than shown with the wrong
    verdicts.
    """
    import numpy as np

    from simgrasp.assets.library import Library
    from simgrasp.evaluate.ap import SceneGeometry, evaluate_view_ap
    from simgrasp.evaluate.cloud_filter import CollisionFilterConfig
    from simgrasp.evaluate.config import PhysicsEvalConfig
    from simgrasp.evaluate.planners import Observation, SceneTruth, plan_view
    from simgrasp.evaluate.plots import ExecutedPanel, plot_executed_grasps, render_outcomes
    from simgrasp.io.dataset import SceneDataset
    from simgrasp.scenes.spec import SceneSpec

    dset = SceneDataset(dataset)
    lib = Library.load(dset.meta.get("library_root"))
    by_label = {str(d["planner"].get("label") or d["planner"].get("name")): d for d in docs}
    panels = []
    sid = None
    for label, planner in planners:
        doc = by_label.get(label)
        recs = [s for s in (doc or {}).get("scenes", []) if s["scene_id"] in dset.scene_ids and s["split"] ==
                SceneSpec.from_json(dset.scene_json(s["scene_id"])).split]
        if not recs:
            continue
        scene = recs[0] if sid is None else next((s for s in recs if s["scene_id"] == sid), recs[0])
        sid = scene["scene_id"]
        vrec = next(v for v in scene["views"] if v["view"] == view)
        spec = SceneSpec.from_json(dset.scene_json(sid))
        pts, _ = dset.cloud(sid, view)
        obs = Observation(pts, dset.views(sid)["T_world_camera"][view], scene_id=sid, view=view)
        cf = CollisionFilterConfig(**{f: v for f, v in (doc["config"].get("collision_filter") or {}).items()  # type: ignore[index]  # results documents always carry config
                                      if f in CollisionFilterConfig.__dataclass_fields__})
        planned = plan_view(planner, obs, SceneTruth(spec, lib, dset.root), cf)
        va = evaluate_view_ap(planned.grasps, SceneGeometry(spec, lib))
        ph = vrec.get("physics", {})
        k = min(int(ph.get("n_executed", 0)), len(va.grasps))
        g = va.grasps[np.arange(k)]
        ok = np.array(ph.get("success", [])[:k], dtype=bool)
        if not np.allclose(g.score, vrec["ap"]["score"][:k]) or len(ok) != k:
            from simgrasp.physics.model import TrialModel
            from simgrasp.physics.results import SUCCESS
            from simgrasp.physics.trials import run_trials

            pcfg = PhysicsEvalConfig(**{f: v for f, v in doc["config"]["physics"].items()  # type: ignore[index]  # results documents always carry config
                                        if f in PhysicsEvalConfig.__dataclass_fields__})
            ok = run_trials(TrialModel(spec, lib, pcfg.trial_config()), g, g.object_id).outcome == SUCCESS
        panels.append(ExecutedPanel(render_outcomes(spec, lib, g, ok), label,
                                    f"{dset.root.name} scene {sid} ({spec.split}), view {view}", ok))
    if not panels:
        raise ValueError(f"no evaluated scene of {dataset} to render")
    return plot_executed_grasps(panels, path, f"Executed grasps (MuJoCo trials) of each planner's top "
                                f"{len(panels[0].success)}")
