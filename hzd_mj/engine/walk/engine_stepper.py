"""MuJoCo's walk on another engine: a fleet stepper (``steppers``' interface) whose physics is a
``contact_sim.ContactSim`` (Drake, DART), so that the walk loop (``walker``), its footstrike
records and their comparison (``comparison``) are the same code on every engine.

Each simulation keeps its compiled MuJoCo model, which here is the walk's bookkeeping and not
its physics: its indices (where qpos, qvel and the motors sit), its foot geoms' contact switches
(``feet.Feet`` turns a foot off by zeroing its contype and conaffinity; the stepper passes that
to the engine before every step), its contact sensors' layout (the engine's per-foot force goes
where MuJoCo's ``grf_*`` sensors put theirs: found, then (Fx, Fy, Fz) in the world frame) and its
energies (potential and kinetic of the same point masses, from a private MjData: the engines'
mass matrices equal MuJoCo's, ``model_check.dynamics_consistency``).

What MuJoCo's steppers mean by each array holds here:

* ``sensordata`` and ``energy`` after a step are those of the step's start state (the forces
  that acted over the step; MuJoCo computes both in ``mj_forward`` before it integrates);
* ``warnings``: always none (the engines have no such counters; a non-finite state is a fall);
* ``xfrc_applied``: a push is not implemented on the other engines (refused at the step);
* multi-rate stepping and the old foot's friction switch (``MujocoSettings.coarse_timestep``,
  ``old_foot_frictionless``) are MuJoCo's settings: ``engine_settings`` leaves them out.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..contact.contact_sim import ContactSim
from ..mujoco.mjcf import Indices
from ..mujoco.steppers import WARNING_NAMES

__all__ = ["EngineStepper"]


class EngineStepper:
    """The fleet arrays of ``steppers.SerialStepper`` over one ``ContactSim`` per simulation.

    Args:
      models: each simulation's compiled MuJoCo model (bookkeeping: indices, foot switches,
        sensor layout, energies), at the engine's timestep.
      sims: each simulation's engine, in the canonical state layout (``contact_sim``).
    """

    def __init__(self, models: list[mujoco.MjModel], sims: list[ContactSim]):
        if len(models) != len(sims):
            raise ValueError("EngineStepper: one engine per model")
        for m, s in zip(models, sims):
            if abs(m.opt.timestep - s.timestep) > 1e-12 * s.timestep:
                raise ValueError(f"EngineStepper: the model's timestep {m.opt.timestep:g} s is not the engine's {s.timestep:g} s")
        self.models, self.sims = models, sims
        m0 = models[0]
        n = len(models)
        self.idx = [Indices.of(m) for m in models]
        self.qpos = np.zeros((n, m0.nq))
        self.qvel = np.zeros((n, m0.nv))
        self.time = np.zeros(n)
        self.ctrl = np.zeros((n, m0.nu))
        self.xfrc_applied = np.zeros((n, m0.nbody, 6))
        self.sensordata = np.zeros((n, m0.nsensordata))
        self.energy = np.zeros((n, 2))
        self._sens = [tuple(int(m.sensor(f"grf_{leg}").adr[0]) for leg in "ab") for m in models]
        self._datas = [mujoco.MjData(m) for m in models]
        self._synced = [(np.full(m0.nq, np.nan), np.full(m0.nv, np.nan)) for _ in models]  # the state last read from the engine
        self._enabled: list[list[bool | None]] = [[None, None] for _ in models]
        self._condim0 = [m.geom_condim.copy() for m in models]

    def warnings(self, i: int) -> np.ndarray:
        """Simulation i's warning counts (``WARNING_NAMES``): none on another engine."""
        return np.zeros(len(WARNING_NAMES), dtype=int)

    def warned(self, ids: list[int]) -> list[int]:
        """How many warnings simulations ``ids`` have had: none on another engine."""
        return [0] * len(ids)

    def gather(self, ids: list[int]) -> tuple[list, list, list]:
        """The state of simulations ``ids`` as lists of floats: (qpos rows, qvel rows, times [s])."""
        return self.qpos[ids].tolist(), self.qvel[ids].tolist(), self.time[ids].tolist()

    def step(self, ids: list[int], nstep: int) -> None:
        """Advance simulations ``ids`` by ``nstep`` physics steps each, with the held ``ctrl`` and
        the feet as the model's contact switches have them."""
        for i in ids:
            self._step(i, nstep)

    def _step(self, i: int, nstep: int) -> None:
        sim, idx, model = self.sims[i], self.idx[i], self.models[i]
        qa, va = list(idx.qpos), list(idx.dof)
        q_synced, v_synced = self._synced[i]
        if not (np.array_equal(self.qpos[i], q_synced) and np.array_equal(self.qvel[i], v_synced)):  # written by the walk
            sim.set_state(self.qpos[i][qa], self.qvel[i][va])
        if np.any(self.xfrc_applied[i]):
            raise ValueError(f"a push on the torso is implemented on MuJoCo only, not on {sim.engine}")
        for leg in (0, 1):
            g = idx.foot_geom[leg]
            if model.geom_condim[g] != self._condim0[i][g]:
                raise ValueError(f"the old foot's friction switch is MuJoCo's (mujoco.old_foot_frictionless), not {sim.engine}'s")
            on = bool(model.geom_contype[g] or model.geom_conaffinity[g])
            if on != self._enabled[i][leg]:
                sim.set_foot_enabled(leg, on)
                self._enabled[i][leg] = on
        sim.set_torques(self.ctrl[i][list(idx.motor)])
        for k in range(nstep):
            if k == nstep - 1:
                self._energy(i)  # of the last step's start state, as MuJoCo's mj_step leaves it
            sim.step()
        qpos, qvel = sim.state()
        self.qpos[i][qa], self.qvel[i][va] = qpos, qvel
        self._synced[i] = (self.qpos[i].copy(), self.qvel[i].copy())
        self.time[i] += nstep * sim.timestep
        contacts = sim.foot_contacts()
        for leg, adr in enumerate(self._sens[i]):
            fx, fz, pen = contacts[leg]
            found = fx != 0.0 or fz != 0.0 or pen > 0.0
            self.sensordata[i][adr: adr + 4] = (1.0, fx, 0.0, fz) if found else (0.0, 0.0, 0.0, 0.0)

    def _energy(self, i: int) -> None:
        data, idx = self._datas[i], self.idx[i]
        qpos, qvel = self.sims[i].state()  # one read per step: the engine copies its state out
        data.qpos[list(idx.qpos)], data.qvel[list(idx.dof)] = qpos, qvel
        mujoco.mj_forward(self.models[i], data)  # energy is on in the run's MJCF (<flag energy="enable"/>)
        self.energy[i] = data.energy

    def close(self) -> None:
        """Nothing to release (each engine goes with its simulation)."""
