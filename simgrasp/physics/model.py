"""The compiled trial model of one scene: scene + gripper + trial config, its index maps, and variants.

One `TrialModel` per scene and trial config: it holds the scene, the library and the `TrialConfig` it
was compiled with, and is the only thing the trial entry points (`simgrasp.physics.trials.run_trials`,
`simgrasp.physics.score`) take, so a trial can never run a model with another config than its own
(timestep, sleep flag and hull budget are compiled in). `with_execution` changes threads / batch size,
which change speed, never results. Models are built only with the MuJoCo release and the engine options
the label semantics record (`simgrasp.io.labels.LABEL_SEMANTICS`: another release refuses to run).

Trials of that scene run on copies of one compiled MjModel that differ only in parameters (pad
friction; for the crop levers which objects are disabled; for `sleep_carry` which objects start
asleep), so they share one state size and batch together in `mujoco.rollout` (docs/design.md §6: a crop
compiled as its own model could not share a batch).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from simgrasp.assets.library import Library
from simgrasp.core.errors import SimulationError
from simgrasp.gripper.collision import SceneSolids
from simgrasp.gripper.mjcf import GripperNames, add_gripper
from simgrasp.io.labels import LABEL_SEMANTICS
from simgrasp.physics.config import TrialConfig
from simgrasp.scenes.spec import SceneSpec

# The model fields a variant changes (pad friction, crop); `TrialModel.load_variant` copies exactly these.
VARIANT_FIELDS = ("geom_friction", "geom_contype", "geom_conaffinity", "body_gravcomp", "dof_damping",
                  "tree_sleep_policy")
_SLEEP_INIT = int(mujoco.mjtSleepPolicy.mjSLEEP_INIT)
_SLEEP_NEVER = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)


@dataclass(frozen=True)
class StateLayout:
    """Offsets into a mjSTATE_FULLPHYSICS vector."""

    size: int
    time: int
    qpos: int
    qvel: int


def state_layout(model: mujoco.MjModel) -> StateLayout:
    spec = mujoco.mjtState
    size = mujoco.mj_stateSize(model, spec.mjSTATE_FULLPHYSICS.value)
    t = 0
    qpos = mujoco.mj_stateSize(model, spec.mjSTATE_TIME.value)
    qvel = qpos + model.nq
    return StateLayout(size=size, time=t, qpos=qpos, qvel=qvel)


def check_mujoco_version() -> None:
    """Refuse to run trials with a MuJoCo other than the one the label semantics record."""
    want = LABEL_SEMANTICS["mujoco"]
    if mujoco.__version__ != want:
        raise SimulationError(f"MuJoCo {mujoco.__version__} is installed, but simgrasp's labels are defined with "
                              f"MuJoCo {want}: install it with `pip install mujoco=={want}`")


def build_scene_spec(scene: SceneSpec, library: Library, config: TrialConfig) -> tuple[mujoco.MjSpec, GripperNames]:
    """The scene's MjSpec with the gripper added and the trial's options (timestep, sleep, hull budget)."""
    from simgrasp.scenes.build import scene_mjspec

    check_mujoco_version()
    ms = scene_mjspec(scene, library)
    # The engine options that change outcomes, as the label semantics record them.
    opts = LABEL_SEMANTICS["mujoco_options"]
    for name, bit in (("multiccd", mujoco.mjtDisableBit.mjDSBL_MULTICCD),
                      ("nativeccd", mujoco.mjtDisableBit.mjDSBL_NATIVECCD)):
        if opts[name]:
            ms.option.disableflags &= ~bit.value
        else:
            ms.option.disableflags |= bit.value
    if config.hull_budget is not None:
        _apply_hull_budget(ms, scene, library, config.hull_budget)
    names = add_gripper(ms, config.geometry, config.dynamics, n_objects=len(scene.objects), has_table=True)
    ms.option.timestep = config.timestep
    if config.sleep:
        ms.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP.value
        if config.sleep_tolerance is not None:
            ms.option.sleep_tolerance = config.sleep_tolerance
    return ms, names


def _apply_hull_budget(ms: mujoco.MjSpec, scene: SceneSpec, library: Library, budget: int) -> None:
    """Replace each mesh object's hulls by at most `budget` convex hulls of groups of them.

    Hulls are grouped by their centroids' order along the object's longest axis (deterministic), and
    each group becomes the convex hull of its vertices: the shape only grows (fills concavities).
    """
    import trimesh

    from simgrasp.assets.objects import load_mesh

    for i, obj in enumerate(scene.objects):
        rec = library.get(obj.name)
        if rec.primitive or len(rec.hulls) <= budget:
            continue
        meshes = [load_mesh(library.root, h) for h in rec.hulls]
        cents = np.array([m.vertices.mean(axis=0) for m in meshes])
        axis = int(np.argmax(rec.extents_m))
        order = np.argsort(cents[:, axis], kind="stable")
        groups = np.array_split(order, budget)
        body = next(b for b in ms.bodies if b.name == f"obj_{i}")
        template = None
        for g in list(body.geoms):
            if g.name.startswith(f"obj_{i}_g"):
                template = template or (list(g.friction), g.condim, list(g.solref), list(g.solimp), list(g.rgba),
                                        g.group)
                ms.delete(g)
        fr, condim, solref, solimp, rgba, group = template  # type: ignore[misc]  # template is set by the object's first geom (every object has one)
        for k, grp in enumerate(groups):
            verts = np.concatenate([meshes[j].vertices for j in grp])
            hull = trimesh.convex.convex_hull(verts)
            mname = f"budget_{i}_{k}"
            ms.add_mesh(name=mname, uservert=hull.vertices.ravel().tolist(), userface=hull.faces.ravel().tolist())
            body.add_geom(
                name=f"obj_{i}_g{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mname, friction=fr,
                condim=condim, solref=solref, solimp=solimp, rgba=rgba, group=group, mass=0.0,
            )


class TrialModel:
    """A scene compiled with the gripper for one `TrialConfig`, plus everything trials index into."""

    def __init__(self, scene: SceneSpec, library: Library, config: TrialConfig | None = None):
        self.scene = scene
        self.library = library
        self.config = TrialConfig() if config is None else config
        ms, self.names = build_scene_spec(scene, library, self.config)
        try:
            self.model = ms.compile()
        except Exception as exc:
            raise SimulationError(f"scene {scene.scene_id}: the trial model does not compile ({exc})") from exc
        self._init_indices()
        # With sensors at segment ends the segments step a model without sensors and `sensor_model` (the
        # same model, sensors on) evaluates them at each segment's end.
        self.sensor_model = self.model
        if self.config.sensors_at_segment_ends:
            self.sensor_model = copy.copy(self.model)
            self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR.value
        self._variants: dict[tuple, mujoco.MjModel] = {}
        self._rest_islands: np.ndarray | None = None
        self._resting: tuple[int, np.ndarray] | None = None
        self._solids: SceneSolids | None = None

    @property
    def solids(self) -> SceneSolids:
        """The scene as the one collision rule sees it (the trial's table and pre-grasp checks)."""
        if self._solids is None:
            self._solids = SceneSolids.from_library(self.scene, self.library, self.config.geometry)
        return self._solids

    def with_execution(self, threads: int | None = None, batch_size: int | None = None) -> TrialModel:
        """The same compiled model and caches with other execution settings (speed only, same results)."""
        tm = copy.copy(self)
        changes = {k: v for k, v in (("threads", threads), ("batch_size", batch_size)) if v is not None}
        tm.config = replace(self.config, **changes)  # type: ignore[arg-type]  # only threads / batch_size, both ints
        return tm

    def _init_indices(self) -> None:
        m, n = self.model, self.names
        ob = mujoco.mjtObj
        self.n_objects = len(self.scene.objects)
        self.layout = state_layout(m)
        jid = lambda name: mujoco.mj_name2id(m, ob.mjOBJ_JOINT, name)
        bid = lambda name: mujoco.mj_name2id(m, ob.mjOBJ_BODY, name)
        gid = lambda name: mujoco.mj_name2id(m, ob.mjOBJ_GEOM, name)
        self.obj_body = np.array([bid(f"obj_{i}") for i in range(self.n_objects)], dtype=np.int64)
        if np.any(self.obj_body < 0):
            raise SimulationError("trial model: scene bodies obj_0..obj_{n-1} are missing")
        self.obj_qpos = np.array([m.jnt_qposadr[jid(f"obj_{i}_free")] for i in range(self.n_objects)], dtype=np.int64)
        self.obj_dof = np.array([m.jnt_dofadr[jid(f"obj_{i}_free")] for i in range(self.n_objects)], dtype=np.int64)
        self.hand_body = bid(n.hand)
        self.arm_qpos = np.array([m.jnt_qposadr[jid(j)] for j in n.arm_joints], dtype=np.int64)
        self.arm_dof = np.array([m.jnt_dofadr[jid(j)] for j in n.arm_joints], dtype=np.int64)
        self.finger_qpos = np.array([m.jnt_qposadr[jid(j)] for j in n.finger_joints], dtype=np.int64)
        self.pad_geoms = np.array([gid(g) for g in n.pads], dtype=np.int64)
        self.gripper_geoms = np.array([gid(g) for g in n.geoms], dtype=np.int64)
        self.region_geom = gid(n.closing_region)
        self.mocap_id = int(m.body_mocapid[bid(n.base)])
        self.table_geom = gid("table")
        body_obj = np.full(m.nbody, -1, dtype=np.int64)
        body_obj[self.obj_body] = np.arange(self.n_objects)
        self.geom_object = body_obj[m.geom_bodyid]  # (ngeom,) object index or -1
        # Colliding geoms of each object (render-only geoms have contype = conaffinity = 0).
        collide = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        self.object_geoms = [np.nonzero((self.geom_object == i) & collide)[0] for i in range(self.n_objects)]
        sid = lambda name: m.sensor_adr[mujoco.mj_name2id(m, ob.mjOBJ_SENSOR, name)]
        self.sens_left = np.array([sid(n.sensor_left(i)) for i in range(self.n_objects)], dtype=np.int64)
        self.sens_right = np.array([sid(n.sensor_right(i)) for i in range(self.n_objects)], dtype=np.int64)
        self.sens_hand = np.array([sid(n.sensor_hand(i)) for i in range(self.n_objects)], dtype=np.int64)
        self.sens_table = int(sid(n.sensor_table)) if self.table_geom >= 0 else -1
        node = np.where(self.geom_object >= 0, self.geom_object, -1)
        node[self.gripper_geoms] = self.n_objects
        self.geom_node = node  # (ngeom,) contact-graph node: object index, n_objects = gripper, -1 other
        self.obj_tree = np.asarray(m.body_treeid[self.obj_body], dtype=np.int64)  # kinematic tree of each object
        self.base_sleep_policy = np.array(m.tree_sleep_policy, dtype=np.int32)

    # --- states ----------------------------------------------------------------------------------

    def initial_qpos(self) -> np.ndarray:
        """qpos with the objects at their scene poses (the hand at its base, fingers closed)."""
        return np.array(self.model.qpos0, dtype=np.float64)

    def rest_poses(self) -> np.ndarray:
        """(n_objects, 7) pos + quat wxyz of the objects at the scene's rest poses."""
        q0 = self.initial_qpos()
        return q0[self.obj_qpos[:, None] + np.arange(7)[None, :]]

    def full_state(self, data: mujoco.MjData) -> np.ndarray:
        s = np.empty(self.layout.size)
        mujoco.mj_getState(self.model, data, s, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        return s

    def arm_q(self, states: np.ndarray) -> np.ndarray:
        """(..., 4) arm joint values (x, y, z, pitch) from full-physics states (..., nstate)."""
        return states[..., self.layout.qpos + self.arm_qpos]

    def object_pose(self, states: np.ndarray) -> np.ndarray:
        """(..., n_objects, 7) object poses from full-physics states (..., nstate)."""
        return states[..., self.layout.qpos + self.obj_qpos[:, None] + np.arange(7)[None, :]]

    def set_base(self, data: mujoco.MjData, p_grasp: np.ndarray, quat: np.ndarray) -> None:
        """Place the gripper's base (the arm's origin) at a grasp's tip frame."""
        data.mocap_pos[self.mocap_id] = p_grasp
        data.mocap_quat[self.mocap_id] = quat

    def load_variant(self, dst: mujoco.MjModel, src: mujoco.MjModel, asleep: np.ndarray | None) -> mujoco.MjModel:
        """Make the scratch model `dst` (a copy of `self.model`) act as variant `src`; returns `dst`.

        `asleep` (n_objects,) bool: objects that start the next rollout asleep (sleep policy "init",
        which `mj_resetData` applies); the others keep the compiled policy. Copying the few variant
        arrays costs microseconds, a model copy about a millisecond.
        """
        for name in VARIANT_FIELDS:
            getattr(dst, name)[...] = getattr(src, name)
        pol = dst.tree_sleep_policy
        if asleep is not None:
            # MuJoCo sleeps an "init" tree at reset only with its whole resting island (the objects in
            # contact at the scene's rest poses) and logs a warning otherwise; mark whole islands only.
            label = self.rest_islands()
            asleep = asleep & ~np.isin(label, label[~asleep]) & (pol[self.obj_tree] != _SLEEP_NEVER)
            pol[self.obj_tree[asleep]] = _SLEEP_INIT
        return dst

    def resting_objects(self, steps: int) -> np.ndarray:
        """(n_objects,) bool: objects MuJoCo puts to sleep within `steps` steps of the scene left alone.

        A settled pile is not perfectly still: a few objects creep by tenths of a millimetre, and a
        grasp's outcome can depend on it. Only objects that fall asleep on their own may start a trial
        asleep (sleep_carry); the others start awake.
        """
        if steps <= 0:  # no settling run: every object counts as resting
            return np.ones(self.n_objects, dtype=bool)
        if self._resting is None or self._resting[0] != steps:
            m = copy.copy(self.model)
            m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP.value
            d = mujoco.MjData(m)
            mujoco.mj_resetData(m, d)
            for _ in range(steps):
                mujoco.mj_step(m, d)
            self._resting = (steps, np.asarray(d.tree_asleep)[self.obj_tree] >= 0)
        return self._resting[1]

    def rest_islands(self) -> np.ndarray:
        """(n_objects,) label of each object's sleeping island at the scene's rest poses."""
        if self._rest_islands is None:
            m = copy.copy(self.model)
            m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP.value
            m.tree_sleep_policy[self.obj_tree] = _SLEEP_INIT
            d = mujoco.MjData(m)
            mujoco.mj_resetData(m, d)
            nxt = np.asarray(d.tree_asleep)
            label = np.full(m.ntree, -1, dtype=np.int64)
            for t in self.obj_tree:  # islands are cycles through tree_asleep; label = smallest member
                if label[t] < 0:
                    cyc, j = [], int(t)
                    while j >= 0 and j not in cyc:
                        cyc.append(j)
                        j = int(nxt[j])
                    label[cyc] = min(cyc)
            self._rest_islands = label[self.obj_tree]
        return self._rest_islands

    # --- variants --------------------------------------------------------------------------------

    def variant(self, mu: float, disabled: frozenset[int] = frozenset(),
                awake: frozenset[int] = frozenset()) -> mujoco.MjModel:
        """A model copy with pad friction `mu`, the objects in `disabled` taken out of the trial and those
        in `awake` never put to sleep (with the sleep lever: what the gripper can reach stays simulated
        exactly as in the reference).

        Disabled objects (crop levers) neither collide nor feel gravity and are held still by heavy
        damping, so they stay where they are (the scene's rest pose before closing; wherever closing
        left them for `crop_after_close`). Every other object is simulated exactly as in the reference.
        """
        key = (float(mu), disabled, awake)
        m = self._variants.get(key)
        if m is not None:
            return m
        m = copy.copy(self.model)
        m.geom_friction[self.pad_geoms, 0] = float(mu)
        m.tree_sleep_policy[self.obj_tree[sorted(awake)]] = _SLEEP_NEVER
        for i in disabled:
            g = self.object_geoms[i]
            d = self.obj_dof[i]
            m.geom_contype[g] = 0
            m.geom_conaffinity[g] = 0
            m.body_gravcomp[self.obj_body[i]] = 1.0
            # Held still too: an object disabled after closing may still be moving (at rest, damping
            # exerts no force).
            m.dof_damping[d : d + 6] = self.config.static_damping
        if len(self._variants) > 4096:  # bound memory on long runs; variants are cheap to rebuild
            self._variants.clear()
        self._variants[key] = m
        return m
