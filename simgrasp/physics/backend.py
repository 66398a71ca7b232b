"""The rollout back-end of the trial engine: runs one protocol segment for a batch of trials.

`Runner.run(models, state0, ctrl, asleep0)` steps each trial from its own initial state with its own
model variant and returns every state and sensor reading, whether MuJoCo warned, and, from the final
data, the sleep state a next segment may start with and the contact graph (objects + gripper).
`backend="rollout"` uses `mujoco.rollout` on `config.threads` threads; `backend="loop"` steps with
mj_step in Python (the plain reference loop; bit-identical, tested).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import mujoco
import numpy as np

from simgrasp.core.errors import InputError
from simgrasp.physics.model import TrialModel
from simgrasp.physics.protocol import CONTROL_SPEC

# Warnings that make a trial invalid: all of MuJoCo's (inertia, buffers full, bad qpos/qvel/qacc/ctrl).
_WARNINGS = list(range(int(mujoco.mjtWarning.mjNWARNING)))
BACKENDS = ("rollout", "loop")


def _warning_counts(datas: Sequence[mujoco.MjData]) -> int:
    return int(sum(d.warning[w].number for d in datas for w in _WARNINGS))


class Runner:
    """Runs a segment for a batch of trials on `config.threads` threads.

    Each thread owns an MjData and a single-threaded `mujoco.rollout.Rollout` (which releases the GIL)
    and runs its trials one rollout call each, resetting its data first. The reset matters: MuJoCo's
    island-sleeping state lives in mjData outside the physics state, so without it a trial would inherit
    its predecessor's sleeping bodies and results would depend on the batch. With `sleep_carry` the
    reset itself sets the trial's sleeping objects (sleep policy "init" in the thread's scratch model).
    One rollout call per trial costs nothing measurable (docs/benchmarks.md, "Grasp trials"), and it is what
    lets each trial start from its own sleep state. `backend="loop"` steps with mj_step in Python
    instead (the plain reference loop; bit-identical).
    """

    def __init__(self, tm: TrialModel, backend: str = "rollout"):
        if backend not in BACKENDS:
            raise InputError(f"backend {backend!r}: use one of {BACKENDS}")
        config = tm.config
        self.tm, self.backend = tm, backend
        self.nthread = max(1, config.threads) if backend == "rollout" else 1
        self.datas = [mujoco.MjData(tm.model) for _ in range(self.nthread)]
        # sleep_carry sets each trial's initial sleep policy in the model; variants are shared between
        # threads, so each thread loads its trial's variant into its own scratch copy instead.
        self.scratch = [copy.copy(tm.model) for _ in range(self.nthread)] if config.sleep_carry else None
        if config.sleep_carry:
            tm.rest_islands()  # computed once here, not lazily by two threads at a time
        # Sensors at segment ends: per thread, a copy of the sensor-enabled model that takes each trial's
        # variant fields, and its own data.
        self.sensing = None
        if config.sensors_at_segment_ends:
            self.sensing = [(copy.copy(tm.sensor_model), mujoco.MjData(tm.sensor_model)) for _ in range(self.nthread)]
        self._pools = []
        self._executor = None
        if backend == "rollout":
            from mujoco import rollout

            self._pools = [rollout.Rollout(nthread=0) for _ in range(self.nthread)]
            if self.nthread > 1:
                from concurrent.futures import ThreadPoolExecutor

                self._executor = ThreadPoolExecutor(self.nthread)

    def close(self) -> None:
        for p in self._pools:
            p.close()
        self._pools = []
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None

    def run(
        self, models: list, state0: np.ndarray, ctrl: np.ndarray, asleep0: np.ndarray | None = None,
        near: float = 0.0, targets: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(states (n, nstep, nstate), sensordata (n, nstep, ns), warned (n,), asleep (n, n_objects),
        touch (n, n_objects + 1, n_objects + 1)), the last two at the end of the rollout.

        `asleep0` (n, n_objects) bool (sleep_carry only): objects that start asleep. `asleep` is what a
        next segment may start asleep (see `end_analysis`); `touch` is the contact graph of the objects
        and the gripper (node n_objects), with `near` > 0 also the pairs of the gripper or trial k's
        target (`targets`) with anything closer than `near` (m).
        """
        n, nstep = ctrl.shape[0], ctrl.shape[1]
        tm = self.tm
        m0 = tm.model
        states = np.empty((n, nstep, tm.layout.size))
        sens = np.empty((n, 1 if self.sensing else nstep, m0.nsensordata))
        warned = np.zeros(n, dtype=bool)
        asleep = np.zeros((n, tm.n_objects), dtype=bool)
        touch = np.zeros((n, tm.n_objects + 1, tm.n_objects + 1), dtype=bool)
        state0 = np.ascontiguousarray(state0, dtype=np.float64)
        ctrl = np.ascontiguousarray(ctrl, dtype=np.float64)
        warm = np.zeros((1, m0.nv))

        def model_of(w: int, k: int) -> mujoco.MjModel:
            if self.scratch is None:
                return models[k]
            return tm.load_variant(self.scratch[w], models[k], None if asleep0 is None else asleep0[k])

        def work(w: int) -> None:
            d = self.datas[w]
            for k in range(w, n, self.nthread):
                m = model_of(w, k)
                if self.backend == "loop":
                    states[k], sk, warned[k] = python_rollout(m, d, state0[k], ctrl[k])
                    sens[k] = sk[-1:] if self.sensing else sk
                else:
                    mujoco.mj_resetData(m, d)
                    self._pools[w].rollout(
                        m, d, state0[k : k + 1], ctrl[k : k + 1], control_spec=CONTROL_SPEC,
                        initial_warmstart=warm, state=states[k : k + 1],
                        sensordata=None if self.sensing else sens[k : k + 1],
                    )
                    warned[k] = _warning_counts([d]) > 0
                asleep[k], touch[k] = end_analysis(tm, m, d, near, -1 if targets is None else int(targets[k]))
                if self.sensing:
                    before = states[k, -2] if nstep > 1 else state0[k]
                    sens[k, 0] = last_step_sensors(tm, *self.sensing[w], m, before, ctrl[k, -1])

        if self._executor is None:
            work(0)
        else:
            list(self._executor.map(work, range(self.nthread)))
        return states, sens, warned, asleep, touch


def end_analysis(tm: TrialModel, m: mujoco.MjModel, d: mujoco.MjData, near: float = 0.0,
                 target: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Sleep state a next segment may start with, and the contact graph, from a rollout's final data.

    Contacts between two sleeping trees are not computed, so the graph holds the contacts that involve
    at least one awake body (all of them without sleep). With `near` > 0, the gripper's and the
    target's colliding geoms closer than `near` to another node's (`mj_geomDistance`, bounding spheres
    first) join the graph too.
    """
    ncon = int(d.ncon)
    g1 = np.asarray(d.contact.geom1[:ncon])
    g2 = np.asarray(d.contact.geom2[:ncon])
    n1, n2 = tm.geom_node[g1], tm.geom_node[g2]
    ok = (n1 >= 0) & (n2 >= 0)
    touch = np.zeros((tm.n_objects + 1, tm.n_objects + 1), dtype=bool)
    touch[n1[ok], n2[ok]] = True
    if near > 0:
        _add_near(tm, m, d, near, target, touch)
    touch |= touch.T
    # Asleep at the end may start the next segment asleep; one moved since (qpos differs from the rest
    # pose) is woken by MuJoCo when the state is set, as is any island touched by an awake body.
    asl = np.asarray(d.tree_asleep) >= 0
    return asl[tm.obj_tree], touch


def last_step_sensors(tm: TrialModel, sm: mujoco.MjModel, sd: mujoco.MjData, variant: mujoco.MjModel,
                      state_before: np.ndarray, ctrl_last: np.ndarray) -> np.ndarray:
    """The sensordata a rollout's last step would have recorded: mj_step evaluates the sensors in its
    forward pass, on the state before the step with the step's controls; `sm` (a sensor-enabled model,
    scratch) takes `variant`'s fields first. Contact sensors count contacts, which depend only on
    positions and the variant's collision fields, so the values are bit-identical."""
    tm.load_variant(sm, variant, None)
    mujoco.mj_resetData(sm, sd)
    mujoco.mj_setState(sm, sd, state_before, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
    mujoco.mj_setState(sm, sd, ctrl_last, CONTROL_SPEC)
    mujoco.mj_forward(sm, sd)
    return np.array(sd.sensordata)


def python_rollout(model: mujoco.MjModel, data: mujoco.MjData, state0: np.ndarray, ctrl: np.ndarray):
    """One trajectory with mj_step in Python, exactly as mujoco.rollout steps it."""
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    mujoco.mj_resetData(model, data)
    mujoco.mj_setState(model, data, state0, full)
    data.qacc_warmstart[:] = 0.0
    nstep = ctrl.shape[0]
    nstate = mujoco.mj_stateSize(model, full)
    states = np.empty((nstep, nstate))
    sens = np.empty((nstep, model.nsensordata))
    for t in range(nstep):
        mujoco.mj_setState(model, data, ctrl[t], CONTROL_SPEC)
        mujoco.mj_step(model, data)
        mujoco.mj_getState(model, data, states[t], full)
        sens[t] = data.sensordata
    return states, sens, _warning_counts([data]) > 0


def _add_near(tm: TrialModel, m: mujoco.MjModel, d: mujoco.MjData, near: float, target: int, touch: np.ndarray) -> None:
    """Mark in `touch` the nodes whose colliding geoms are closer than `near` to the gripper or `target`."""
    geoms = np.nonzero((tm.geom_node >= 0) & ((m.geom_contype != 0) | (m.geom_conaffinity != 0)))[0]
    node = tm.geom_node[geoms]
    src = np.isin(node, [tm.n_objects, target])
    pos = np.asarray(d.geom_xpos)[geoms]
    r = np.asarray(m.geom_rbound)[geoms]
    gap = np.linalg.norm(pos[src][:, None] - pos[None], axis=2) - r[src][:, None] - r[None]
    for a, b in np.argwhere((gap < near) & (node[src][:, None] != node[None])):
        na, nb = node[src][a], node[b]
        if not touch[na, nb] and mujoco.mj_geomDistance(m, d, int(geoms[src][a]), int(geoms[b]), near, None) < near:
            touch[na, nb] = True
