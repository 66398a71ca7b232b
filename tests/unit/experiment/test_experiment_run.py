"""`simgrasp experiment` end to end on a tiny generated dataset: a 2 x 2 x 2 grid (clean + κ1 = 0.5,
baseline + robust, two seeds), its aggregate, reuse of finished cells by their key, and a run killed at
a cell boundary and mid-cell that resumes to the same results.json bytes as the uninterrupted run."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from simgrasp.experiment.cells import start_cell as _start_cell
from simgrasp.experiment.stats import paired_difference, t_interval

ROOT = Path(__file__).resolve().parents[3]
CELLS = [
    f"{row}/{m}/s{s}" for s in (0, 1) for row in ("clean", "missing-0.5") for m in ("baseline", "robust")
]


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def test_grid_runs_end_to_end(tiny_run):
    rep, out = tiny_run.report, tiny_run.out
    assert rep == {"total": 8, "done": 8, "reused": 0, "failed": {}}
    assert any("cells 8/8" in line for line in tiny_run.lines) and any(
        "ETA" in line for line in tiny_run.lines
    )
    doc = _results(out)
    assert doc["cells"] == {"total": 8, "done": 8} and sorted(doc["finished"]) == sorted(CELLS)
    assert [(r["corruption"]["slug"], r["method"]) for r in doc["rows"]] == [
        ("clean", "baseline"),
        ("clean", "robust"),
        ("missing-0.5", "baseline"),
        ("missing-0.5", "robust"),
    ]
    for r in doc["rows"]:
        assert r["seeds_done"] == [0, 1]
        for split in ("seen", "novel"):
            ap = r["metrics"][split]["AP"]
            vals = [ap["values"]["0"], ap["values"]["1"]]
            assert ap == {**t_interval(vals).to_json(), "values": {"0": vals[0], "1": vals[1]}}
            for m, iv in r["metrics"][split].items():  # n counts the seeds where the metric is defined
                assert iv["n"] == sum(v is not None for v in iv["values"].values()), (m, iv)
        if r["method"] == "robust":
            base = next(
                b for b in doc["rows"] if b["corruption"] == r["corruption"] and b["method"] == "baseline"
            )
            for split in ("seen", "novel"):  # the paired differences are those of the per-seed values
                for m in ("AP", "topk_success"):
                    want = paired_difference(
                        {int(k): v for k, v in r["metrics"][split][m]["values"].items()},
                        {int(k): v for k, v in base["metrics"][split][m]["values"].items()},
                    )
                    assert r["paired"][split][m] == want.to_json()
            assert r["paired"]["seen"]["AP"]["seeds"] == [0, 1]
        else:
            assert "paired" not in r
    from simgrasp.experiment.methods import describe_params, resolve_method

    robust = resolve_method("robust", {"gamma": 0.2})  # the file's [methods.robust] override
    assert doc["methods"]["robust"] == robust and robust["params"]["gamma"] == 0.2
    assert doc["test_views"] == {"seen": {"scenes": 1, "views": 1}, "novel": {"scenes": 1, "views": 1}}
    # Same seed, same overlay and initialisation across methods; the overlay differs between seeds.
    inp = {c: json.loads((out / "cells" / c / "cell.json").read_text())["inputs"] for c in CELLS}
    assert inp["missing-0.5/baseline/s0"]["overlay"] == inp["missing-0.5/robust/s0"]["overlay"]
    assert inp["missing-0.5/robust/s0"]["overlay"]["hash"] != inp["missing-0.5/robust/s1"]["overlay"]["hash"]
    assert inp["clean/robust/s1"]["overlay"] is None and inp["clean/robust/s1"]["train"]["seed"] == 1
    fin = doc["finished"]
    assert fin["missing-0.5/baseline/s0"]["train"]["loss"] != fin["missing-0.5/robust/s0"]["train"]["loss"]
    assert fin["clean/baseline/s0"]["digests"]["seen"] != fin["clean/baseline/s1"]["digests"]["seen"]
    table = (out / "table.md").read_text()
    for text in (
        "| 0 (clean) | baseline | 2 |",
        "| 50 % | robust − baseline | 2 |",
        describe_params(robust),
        "gamma=0.2",
        "seen 1 scenes / 1 views",
    ):
        assert text in table
    partial = any(
        iv["n"] < len(r["seeds_done"])
        for r in doc["rows"]
        for m in r["metrics"].values()
        for iv in m.values()
    )
    assert ("[n=" in table) == partial  # a metric undefined for some seed says so in its cell
    assert len((out / "table.csv").read_text().splitlines()) == 1 + 4 * 2 * 5
    import matplotlib.image

    h, w = matplotlib.image.imread(out / "table.png").shape[:2]
    assert 400 < w <= 1600 and 300 < h


def _existing(tiny_run, name: str) -> Path:
    """A private copy of the tiny run's data folder (tests never write into the shared run)."""
    data = tiny_run.work / name
    shutil.copytree(tiny_run.out / "data", data)
    return data


def _config_on(tiny_run, data: Path, **kw):
    """The tiny experiment (or a variant, `kw` for tiny_experiment_toml) on an existing data folder."""
    from exp_helpers import tiny_experiment_toml

    from simgrasp.experiment import experiment_from_dict
    from simgrasp.experiment.config import tomllib

    # A copied dataset names its custom library relative to where it was made: [dataset] library says
    # where it lies now.
    lib = tiny_run.root / "lib"
    section = f'[dataset]\npath = "{data}"\nlibrary = "{lib}"\nsplits = ["seen", "novel"]\n\n'
    text = tiny_experiment_toml(Path("unused"), Path("unused"), dataset=section, **kw)
    return experiment_from_dict(tomllib.loads(text), source="existing.toml")


def _with_workers(cfg, workers):
    import dataclasses

    return dataclasses.replace(cfg, workers=workers)


def test_rerun_reuses_every_finished_cell(tiny_run):
    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs

    out = tiny_run.work / "rerun"
    shutil.copytree(tiny_run.out, out)  # copy2: the files keep their modification times
    stamp = {c: (out / "cells" / c / "result.json").stat().st_mtime_ns for c in CELLS}
    rep = run_experiment(_with_workers(tiny_run.cfg, 1), ExperimentInputs(progress=lambda m: None), out)
    assert (rep.done, rep.reused) == (8, 8)
    assert (out / "results.json").read_bytes() == (tiny_run.out / "results.json").read_bytes()
    assert stamp == {c: (out / "cells" / c / "result.json").stat().st_mtime_ns for c in CELLS}


def test_a_cell_is_keyed_by_its_inputs(tiny_run):
    """Changing a method's parameter changes only that method's keys, more seeds keep the old keys, a
    changed evaluation keeps the finished training."""
    import dataclasses

    from simgrasp.stages.experiment.grid import build_tasks, prepare_data

    cfg = _config_on(tiny_run, tiny_run.out / "data")  # existing data: read and hashed, never written
    data = prepare_data(cfg, tiny_run.work / "unused")
    doc = json.loads((tiny_run.out / "experiment.json").read_text())
    overlays = {tuple(k.split("/s")): v for k, v in doc["overlays"].items()}
    overlays = {(k[0], int(k[1])): v for k, v in overlays.items()}

    def tasks(c, methods):
        return {t.cell_id: t for t in build_tasks(c, tiny_run.out, data, overlays, methods, 1)}

    def keys(c, methods):
        return {k: t.key for k, t in tasks(c, methods).items()}

    import pickle

    every = tasks(cfg, doc["methods"])
    assert pickle.loads(pickle.dumps(list(every.values()))) == list(every.values())  # cells travel to workers
    base = keys(cfg, doc["methods"])
    assert base == {
        c: json.loads((tiny_run.out / "cells" / c / "result.json").read_text())["key"] for c in CELLS
    }
    from simgrasp.experiment.methods import resolve_method

    changed = keys(cfg, {**doc["methods"], "robust": resolve_method("robust", {"gamma": 0.5})})
    assert {c for c in CELLS if changed[c] != base[c]} == {c for c in CELLS if "/robust/" in c}
    more = keys(dataclasses.replace(cfg, grid=dataclasses.replace(cfg.grid, seeds=(0, 1, 2))), doc["methods"])
    assert all(more[c] == base[c] for c in CELLS) and len(more) == 12
    views = tasks(
        dataclasses.replace(cfg, evaluate=dataclasses.replace(cfg.evaluate, views=(0, 1))), doc["methods"]
    )
    assert all(views[c].key != base[c] for c in CELLS)
    # A changed evaluation keeps the cell's finished training and drops its evaluations; a changed
    # method starts the cell over.
    gamma = tasks(cfg, {**doc["methods"], "robust": resolve_method("robust", {"gamma": 0.5})})
    for cid, task, kept in (
        ("clean/robust/s0", views["clean/robust/s0"], True),
        ("clean/robust/s1", gamma["clean/robust/s1"], False),
    ):
        d = tiny_run.work / "restart" / cid
        shutil.copytree(tiny_run.out / "cells" / cid, d)
        _start_cell(dataclasses.replace(task, directory=str(d)))
        assert (d / "run" / "summary.json").is_file() == kept
        assert not (d / "result.json").is_file() and not (d / "eval_seen.json").is_file()
        assert json.loads((d / "cell.json").read_text())["key"] == task.key


def _start(toml: Path, out: Path, workers: int) -> subprocess.Popen:
    code = "import sys; from simgrasp.cli import main; sys.exit(main())"
    return subprocess.Popen(
        [sys.executable, "-c", code, "experiment", str(toml), "--out", str(out), "--workers", str(workers)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _kill_when(proc: subprocess.Popen, condition, timeout: float = 150.0) -> None:
    """SIGKILL the run's whole process group (workers included) as soon as `condition()` holds."""
    t0 = time.monotonic()
    try:
        while not condition():
            if proc.poll() is not None:
                pytest.fail("the experiment finished before it could be killed")
            if time.monotonic() - t0 > timeout:
                pytest.fail("the kill condition was not reached in time")
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _finished(out: Path) -> list[str]:
    return [c for c in CELLS if (out / "cells" / c / "result.json").is_file()]


def _mid_cell(out: Path) -> list[str]:
    return [
        c
        for c in CELLS
        if (out / "cells" / c / "eval_seen.json").is_file()
        and not (out / "cells" / c / "result.json").is_file()
    ]


def test_killed_run_resumes_to_identical_results(tiny_run):
    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs

    out = tiny_run.work / "killed"
    shutil.copytree(tiny_run.out / "data", out / "data")  # the data phase is done (and resumable) already
    proc = _start(tiny_run.toml, out, workers=1)
    _kill_when(proc, lambda: len(_finished(out)) >= 1)  # at a cell boundary
    n1 = len(_finished(out))
    assert 1 <= n1 < 8
    proc = _start(tiny_run.toml, out, workers=1)
    _kill_when(proc, lambda: len(_mid_cell(out)) >= 1)  # mid-cell: trained, one split evaluated
    partial, n2 = _mid_cell(out), len(_finished(out))
    assert partial and n1 <= n2 < 8
    rep = run_experiment(_with_workers(tiny_run.cfg, 1), ExperimentInputs(progress=lambda m: None), out)
    assert (rep.done, rep.reused, rep.failed) == (8, n2, {})
    assert (out / "results.json").read_bytes() == (tiny_run.out / "results.json").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["process", "ray"])
def test_workers_and_backend_do_not_change_results(tiny_run, backend):
    """The same grid on 2 local worker processes, or as Ray tasks, gives the same results.json bytes."""
    import dataclasses

    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs

    if backend == "ray":
        pytest.importorskip("ray")
    out = tiny_run.work / f"parallel-{backend}"
    shutil.copytree(tiny_run.out / "data", out / "data")
    cfg = dataclasses.replace(tiny_run.cfg, backend=backend)
    rep = run_experiment(_with_workers(cfg, 2), ExperimentInputs(progress=lambda m: None), out)
    assert (rep.done, rep.reused, rep.failed) == (8, 0, {})
    assert (out / "results.json").read_bytes() == (tiny_run.out / "results.json").read_bytes()


def test_noisy_table_on_existing_datasets(tiny_run):
    """Table II's layout (κ2 × ε) on an existing data folder (a copy of the tiny run's): a cell with the
    same inputs has the same key as there, whatever experiment file and output directory it belongs to."""
    from simgrasp.stages import run_experiment
    from simgrasp.stages.experiment import ExperimentInputs

    cfg = _config_on(
        tiny_run,
        _existing(tiny_run, "noisy-data"),
        table="noisy",
        seeds=(0,),
        methods=("baseline", "robust-noisy"),
    )
    out = tiny_run.work / "noisy"
    rep = run_experiment(_with_workers(cfg, 1), ExperimentInputs(progress=lambda m: None), out)
    assert (rep.done, rep.failed) == (4, {}), rep.failed
    doc = _results(out)
    assert [(r["corruption"]["slug"], r["method"]) for r in doc["rows"]] == [
        ("clean", "baseline"),
        ("clean", "robust-noisy"),
        ("noisy-0.5x0.5", "baseline"),
        ("noisy-0.5x0.5", "robust-noisy"),
    ]
    assert doc["methods"]["robust-noisy"]["noisy_delta"] == 0.9
    ov = json.loads((out / "experiment.json").read_text())["overlays"]["noisy-0.5x0.5/s0"]
    assert ov["config"]["model"] == "noisy" and ov["config"]["params"]["factor"] == 0.5
    table = (out / "table.md").read_text()
    assert "| κ2 | ε | method | n |" in table and "| 50 % | 0.5 | robust-noisy − baseline | 1 |" in table
    assert "(±undef.)" in table and "± 0.00" not in table  # one seed: no spread, never ± 0
    key = _results(tiny_run.out)["finished"]["clean/baseline/s0"]["key"]
    assert doc["finished"]["clean/baseline/s0"]["key"] == key
