"""How a fleet of MuJoCo simulations is stepped: ``mujoco.batch`` on a thread pool, or one
``MjData`` per simulation with ``mj_step`` (the serial reference). Both offer the same
(nsim, ...) arrays of the state, controls, applied forces, sensors and energies, and the same
warning counters, so the walk loop (``walker``) does not know which one it drives."""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["WARNING_NAMES", "BatchStepper", "layout", "SerialStepper"]

WARNING_NAMES = [name for name in mujoco.mjtWarning.__members__ if name != "mjNWARNING"]
"""MuJoCo's warning kinds, in mjData.warning's order."""


class BatchStepper:
    """The batched path: ``mujoco.batch`` stepping every simulation of a fleet on a thread pool,
    with live (nsim, ...) views of the state; bit-identical to ``SerialStepper``."""

    def __init__(self, models: list[mujoco.MjModel], nthread: int):
        from mujoco import batch as mjbatch

        self.b = mjbatch.Batch(models[0], len(models), nthread)
        self.b.set_models(models)
        self.b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for name in ("qpos", "qvel", "time", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, self.b.bind(name))
        self.warning = self.b.warning

    def warnings(self, i: int) -> np.ndarray:
        return self.warning[i, :, 1]  # mjWarningStat rows (lastinfo, number)

    def warned(self) -> list[int]:
        return self.warning[:, :, 1].sum(axis=1).tolist()

    def step(self, ids: np.ndarray, nstep: int) -> None:
        if len(ids):
            self.b.step(ids, nstep)

    def close(self) -> None:
        """Release the batch and its thread pool now (not whenever it is collected)."""
        self.time, self.warning = np.array(self.time), np.array(self.warning)  # copies stay readable
        self.state = None
        self.b = self.qpos = self.qvel = self.ctrl = self.xfrc_applied = self.sensordata = self.energy = None


class SerialStepper:
    """The serial reference: one MjData per simulation, mj_step."""

    def __init__(self, models: list[mujoco.MjModel]):
        self.models = models
        self.datas = [mujoco.MjData(m) for m in models]
        n, d0 = len(models), self.datas[0]
        for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, np.zeros((n, *getattr(d0, name).shape)))
        self.time = np.zeros(n)
        self._loaded = [False] * n
        self.numbers = [d.warning.number for d in self.datas]  # live views

    def warnings(self, i: int) -> np.ndarray:
        return self.numbers[i].copy()

    def warned(self) -> list[int]:
        return [int(w.sum()) for w in self.numbers]

    def step(self, ids: np.ndarray, nstep: int) -> None:
        for i in ids:
            m, d = self.models[i], self.datas[i]
            if not self._loaded[i]:  # the start state, written by the driver before the first step
                d.qpos[:], d.qvel[:], d.time = self.qpos[i], self.qvel[i], self.time[i]
                self._loaded[i] = True
            d.ctrl[:] = self.ctrl[i]
            d.xfrc_applied[:] = self.xfrc_applied[i]
            mujoco.mj_step(m, d, nstep)
            self.qpos[i], self.qvel[i], self.time[i] = d.qpos, d.qvel, d.time
            self.sensordata[i], self.energy[i] = d.sensordata, d.energy

    def close(self) -> None:
        pass


def layout(model: mujoco.MjModel) -> tuple:
    """What mujoco.batch.set_models needs equal across simulations: the sizes of MjData. No
    setting a sweep can vary changes them (they are all contact and integration parameters),
    so a sweep's fleet is one batch; models of other sizes would get one batch each."""
    names = ("nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "nsensor", "nsensordata", "nmocap", "neq", "narena", "nbuffer")
    return tuple(int(getattr(model, k)) for k in names if hasattr(model, k))
