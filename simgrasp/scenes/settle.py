"""Settling sampled scenes in MuJoCo and the accept/resample loop.

`settle_scene` simulates a sampled SceneSpec until every object is at rest (all slower than
`lin_tol_m_s` and `ang_tol_rad_s` at `rest_checks` consecutive tests, `check_every_s` apart) or the time
cap passes, then accepts the scene only if every object is on the table and inside the workspace (and,
for a bin, inside the bin). A pile first settles inside its drop box, which is then removed.

Settling-only aids (never stored in the scene): velocity damping and island sleeping, both off for a
final rest check, and noslip solver passes against contact creep (see `SettleConfig`).

`make_scene` resamples a rejected scene: attempt 0 uses the scene seed itself, attempt k > 0 the seed
`derive_seed(scene_seed, k)`; every attempt's reason is returned so the stage can count it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import SimgraspError
from simgrasp.core.rng import derive_seed
from simgrasp.scenes.build import compile_scene, object_dof_adr, object_poses, object_qpos_adr
from simgrasp.scenes.config import SceneConfig
from simgrasp.scenes.sample import sample_scene
from simgrasp.scenes.spec import SceneSpec

# Rejection reasons (stable strings: the dataset metadata counts them).
REASON_NOT_AT_REST = "not_at_rest"
REASON_OUTSIDE_WORKSPACE = "outside_workspace"
REASON_OUTSIDE_BIN = "outside_bin"
REASON_OFF_TABLE = "fell_off_table"
REASON_UNSTABLE = "unstable_simulation"
REASON_SAMPLING = "sampling_failed"

FELL_BELOW_Z = -0.02  # m: an object COM this far below the table top has left the table
EARLY_OUT_M = 0.03  # m: an object this far outside the workspace ends settling early (rejected)


@dataclass(frozen=True)
class SettleReport:
    """What happened while settling one sampled scene (wall_s excluded from any byte-compared file)."""

    accepted: bool
    reason: str | None
    detail: str
    sim_time_s: float
    steps: int
    max_lin_speed: float  # at the end, m/s
    max_ang_speed: float  # rad/s
    wall_s: float = 0.0
    compile_s: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    def to_json(self, with_timing: bool = False) -> dict[str, Any]:
        d = asdict(self)
        if not with_timing:
            for k in ("wall_s", "compile_s", "timings"):
                d.pop(k)
        return d


def _speeds(data: mujoco.MjData, dof: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = data.qvel[dof[:, None] + np.arange(6)]
    return np.linalg.norm(v[:, :3], axis=1), np.linalg.norm(v[:, 3:], axis=1)


def _positions(data: mujoco.MjData, adr: np.ndarray) -> np.ndarray:
    return data.qpos[adr[:, None] + np.arange(3)]


def _run_until_rest(model, data, spec: SceneSpec, config: SceneConfig, cap_s: float,
                    early_workspace: bool = False) -> tuple[bool, str | None, str]:
    """Step until at rest (True), or stop early on an object leaving the table / NaN; cap at `cap_s`.

    With `early_workspace`, an object resting on the table (low) farther than EARLY_OUT_M outside the
    workspace also stops the run: it will not roll back, and settling it would only cost time."""
    s = config.settle
    chunk = max(1, round(s.check_every_s / model.opt.timestep))
    n_chunks = max(1, int(np.ceil(cap_s / (chunk * model.opt.timestep))))
    adr, dof = object_qpos_adr(model), object_dof_adr(model)
    hx, hy = spec.table.size_xy[0] / 2, spec.table.size_xy[1] / 2
    calm = 0
    for _ in range(n_chunks):
        mujoco.mj_step(model, data, nstep=chunk)
        if not np.all(np.isfinite(data.qpos)) or not np.all(np.isfinite(data.qvel)):
            return False, REASON_UNSTABLE, "NaN in the state"
        p = _positions(data, adr)
        off = (p[:, 2] < FELL_BELOW_Z) | (np.abs(p[:, 0]) > hx) | (np.abs(p[:, 1]) > hy)
        if np.any(off):
            return False, REASON_OFF_TABLE, f"objects {np.nonzero(off)[0].tolist()} left the table"
        if early_workspace:
            x0, x1, y0, y1 = spec.workspace_xy
            e = EARLY_OUT_M
            out = ((p[:, 0] < x0 - e) | (p[:, 0] > x1 + e) | (p[:, 1] < y0 - e) | (p[:, 1] > y1 + e))
            if np.any(out):
                return False, REASON_OUTSIDE_WORKSPACE, (
                    f"objects {np.nonzero(out)[0].tolist()} rolled more than {e} m out of the workspace")
        lin, ang = _speeds(data, dof)
        if np.all(lin < s.lin_tol_m_s) and np.all(ang < s.ang_tol_rad_s):
            calm += 1
            if calm >= s.rest_checks:
                return True, None, ""
        else:
            calm = 0
    return False, REASON_NOT_AT_REST, f"still moving after {cap_s:.2f} s"


def settle_scene(spec: SceneSpec, library: Library, config: SceneConfig) -> tuple[SceneSpec, SettleReport]:
    """Simulate `spec` to rest; returns the settled spec (poses replaced, `settled=True`) and a report.

    A rejected scene still returns its final poses (settled=False) for inspection.
    """
    t0 = time.perf_counter()
    is_pile = spec.family == "pile" and bool(spec.extra.get("drop_box"))
    model, data = compile_scene(spec, library, include_drop_box=is_pile)
    damped = _add_settling_damping(model, config)
    model.opt.noslip_iterations = config.settle.noslip_iterations
    t1 = time.perf_counter()
    timings: dict[str, float] = {}
    ok, reason, detail = True, None, ""
    if is_pile:
        ok, reason, detail = _run_until_rest(model, data, spec, config, config.settle.drop_box_time_s)
        if reason == REASON_NOT_AT_REST:
            ok, reason, detail = True, None, ""  # the box phase is only capped, not required to come to rest
        timings["box_phase_sim_s"] = float(data.time)
        # Remove the drop box: its geoms stop colliding (same model, so the state carries over exactly).
        for g in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("drop_wall_"):
                model.geom_contype[g] = 0
                model.geom_conaffinity[g] = 0
    if ok:
        sleep_bit = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        if config.settle.sleep:
            # Island sleeping: objects (islands) at rest stop being simulated (docs/benchmarks.md, "Scenes").
            model.opt.enableflags |= sleep_bit
        ok, reason, detail = _run_until_rest(model, data, spec, config, config.settle.max_time_s, early_workspace=True)
        model.opt.enableflags &= ~sleep_bit
    if ok and (damped or config.settle.sleep):
        # The stored scene has no damping and nothing asleep: from rest, undamped and awake, every object
        # must stay (come) at rest.
        model.dof_damping[:] = 0.0
        data.qvel[:] = 0.0
        t_damped = float(data.time)
        ok, reason, detail = _run_until_rest(model, data, spec, config, config.settle.verify_time_s)
        if reason == REASON_NOT_AT_REST:
            detail = f"moves again without settling damping ({detail})"
        timings["verify_sim_s"] = float(data.time) - t_damped
    lin, ang = _speeds(data, object_dof_adr(model))
    poses = object_poses(model, data)
    if ok:
        reason, detail = _check_placement(spec, poses)
        ok = reason is None
    out = spec.with_poses(poses, settled=ok)
    report = SettleReport(
        accepted=ok, reason=reason, detail=detail, sim_time_s=round(float(data.time), 6),
        steps=round(data.time / model.opt.timestep),
        max_lin_speed=float(lin.max()) if len(lin) else 0.0, max_ang_speed=float(ang.max()) if len(ang) else 0.0,
        wall_s=time.perf_counter() - t0, compile_s=t1 - t0, timings=timings,
    )
    return out, report


def _add_settling_damping(model: mujoco.MjModel, config: SceneConfig) -> bool:
    """Per-object damping (mass / tau on linear dofs, mean inertia / tau on angular dofs); True if any."""
    s = config.settle
    if s.angular_damping_time_s <= 0 and s.linear_damping_time_s <= 0:
        return False
    for d in object_dof_adr(model):
        b = model.dof_bodyid[d]
        if s.linear_damping_time_s > 0:
            model.dof_damping[d : d + 3] = model.body_mass[b] / s.linear_damping_time_s
        if s.angular_damping_time_s > 0:
            model.dof_damping[d + 3 : d + 6] = float(np.mean(model.body_inertia[b])) / s.angular_damping_time_s
    return True


def _check_placement(spec: SceneSpec, poses: list[tuple[np.ndarray, np.ndarray]]) -> tuple[str | None, str]:
    """Reason the settled poses are unacceptable, or (None, "")."""
    p = np.array([pos for pos, _ in poses])
    hx, hy = spec.table.size_xy[0] / 2, spec.table.size_xy[1] / 2
    off = (p[:, 2] < 0.0) | (np.abs(p[:, 0]) > hx) | (np.abs(p[:, 1]) > hy)
    if np.any(off):
        return REASON_OFF_TABLE, f"objects {np.nonzero(off)[0].tolist()} are not on the table"
    x0, x1, y0, y1 = spec.workspace_xy
    out = (p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0) | (p[:, 1] > y1)
    if np.any(out):
        return (REASON_OUTSIDE_WORKSPACE,
                f"objects {np.nonzero(out)[0].tolist()} outside workspace {list(spec.workspace_xy)}")
    inner = spec.extra.get("bin_inner_xy")
    if inner is not None:
        x0, x1, y0, y1 = inner
        out = (p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0) | (p[:, 1] > y1)
        walls = spec.extra.get("walls") or []
        top = max((w["pos"][2] + w["size"][2] for w in walls), default=np.inf)
        out |= p[:, 2] > top  # resting on a wall's rim is not inside the bin
        if np.any(out):
            return REASON_OUTSIDE_BIN, f"objects {np.nonzero(out)[0].tolist()} outside the bin"
    return None, ""


@dataclass(frozen=True)
class SceneResult:
    """The outcome of making one scene: the accepted settled spec (None if every attempt failed)."""

    scene_id: int
    scene_seed: int
    spec: SceneSpec | None
    attempts: tuple[dict[str, Any], ...]  # one dict per attempt: seed, accepted, reason, detail, ...
    timings: dict[str, float] = field(default_factory=dict)


def attempt_seed(scene_seed: int, attempt: int) -> int:
    """Seed of resampling attempt `attempt` of a scene (attempt 0: the scene seed itself)."""
    return int(scene_seed) if attempt == 0 else derive_seed(int(scene_seed), int(attempt))


def make_scene(config: SceneConfig, library: Library, scene_id: int, scene_seed: int) -> SceneResult:
    """Sample and settle scene `scene_id`, resampling up to `config.max_attempts` times."""
    attempts: list[dict[str, Any]] = []
    timings = {"sample_s": 0.0, "compile_s": 0.0, "settle_s": 0.0}
    for k in range(config.max_attempts):
        seed = attempt_seed(scene_seed, k)
        t0 = time.perf_counter()
        try:
            spec = sample_scene(config, library, scene_id, seed)
        except SimgraspError as exc:
            attempts.append({"attempt": k, "seed": seed, "accepted": False, "reason": REASON_SAMPLING,
                             "detail": str(exc)})
            continue
        timings["sample_s"] += time.perf_counter() - t0
        try:
            settled, rep = settle_scene(spec, library, config)
        except SimgraspError as exc:
            attempts.append({"attempt": k, "seed": seed, "accepted": False, "reason": REASON_UNSTABLE,
                             "detail": str(exc)})
            continue
        timings["compile_s"] += rep.compile_s
        timings["settle_s"] += rep.wall_s - rep.compile_s
        attempts.append({"attempt": k, "seed": seed, **rep.to_json()})
        if rep.accepted:
            extra = dict(settled.extra)
            extra["scene_seed"] = int(scene_seed)
            extra["attempt"] = k
            final = SceneSpec(
                settled.scene_id, settled.seed, settled.family, settled.split, settled.library_hash,
                settled.objects, settled.table, settled.workspace_xy, True, extra,
            )
            return SceneResult(scene_id, int(scene_seed), final, tuple(attempts), timings)
    return SceneResult(scene_id, int(scene_seed), None, tuple(attempts), timings)
