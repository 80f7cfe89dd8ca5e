"""How a fleet of MuJoCo simulations is stepped: ``mujoco.batch`` on a thread pool, or one
``MjData`` per simulation with ``mj_step`` (the serial reference). Both offer the same
(nsim, ...) arrays of the state, controls, applied forces, sensors and energies, and the same
warning counters, so the walk loop (``walker``) does not know which one it drives. MuJoCo
Warp's stepper (``warp_stepper``) offers the same."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:  # the optional MuJoCo Warp stepper, imported when it is asked for
    from .warp_stepper import WarpStepper

__all__ = ["WARNING_NAMES", "BatchStepper", "layout", "open_stepper", "SerialStepper"]

WARNING_NAMES = [name for name in mujoco.mjtWarning.__members__ if name != "mjNWARNING"]
"""MuJoCo's warning kinds, in mjData.warning's order."""


class BatchStepper:
    """The batched path: ``mujoco.batch`` stepping every simulation of a fleet on a thread pool,
    with live (nsim, ...) views of the state; bit-identical to ``SerialStepper``."""

    qpos: np.ndarray  # (nsim, nq) [m, rad]
    qvel: np.ndarray  # (nsim, nv) [m/s, rad/s]
    time: np.ndarray  # (nsim,) [s]
    ctrl: np.ndarray  # (nsim, nu) [N m]
    xfrc_applied: np.ndarray  # (nsim, nbody, 6) [N, N m]
    sensordata: np.ndarray  # (nsim, nsensordata)
    energy: np.ndarray  # (nsim, 2) [J] potential, kinetic

    def __init__(self, models: list[mujoco.MjModel], nthread: int):
        from mujoco import batch as mjbatch

        self.b = mjbatch.Batch(models[0], len(models), nthread)
        self.b.set_models(models)
        self.b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for name in ("qpos", "qvel", "time", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, self.b.bind(name))
        self.warning = self.b.warning
        self._none = bytes(self.warning.nbytes)

    def warnings(self, i: int) -> np.ndarray:
        """Simulation i's warning counts, one per ``WARNING_NAMES``."""
        return self.warning[i, :, 1]  # mjWarningStat rows (lastinfo, number)

    def warned(self, ids: list[int]) -> list[int]:
        """How many MuJoCo warnings simulations ``ids`` have had (one count each)."""
        if self.warning.tobytes() == self._none:  # no warning in any simulation yet (the usual case, and fast)
            return [0] * len(ids)
        return self.warning[ids, :, 1].sum(axis=1).tolist()

    def gather(self, ids: list[int]) -> tuple[list, list, list]:
        """The state of simulations ``ids`` as lists of floats: (qpos rows, qvel rows, times)."""
        if len(ids) == len(self.time):
            return self.qpos.tolist(), self.qvel.tolist(), self.time.tolist()
        return self.qpos[ids].tolist(), self.qvel[ids].tolist(), self.time[ids].tolist()

    def step(self, ids: list[int], nstep: int) -> None:
        """Advance simulations ``ids`` by ``nstep`` physics steps each."""
        if ids:
            self.b.step(np.array(ids, dtype=np.int32), nstep)

    def close(self) -> None:
        """Release the batch and its thread pool now (not whenever it is collected); the times and
        warning counters stay readable (copies), the live views go."""
        self.time, self.warning = np.array(self.time), np.array(self.warning)  # copies stay readable
        del self.b, self.qpos, self.qvel, self.ctrl, self.xfrc_applied, self.sensordata, self.energy


class _Rows:
    """Simulation i's row of one MjData field, for every simulation: ``rows[i]`` is the live
    view ``datas[i].<name>`` (reads and writes go straight to MuJoCo, nothing is copied)."""

    def __init__(self, arrays: list[np.ndarray]):
        self.arrays = arrays

    def __getitem__(self, i: int) -> np.ndarray:
        return self.arrays[i]

    def __setitem__(self, i: int, value) -> None:
        self.arrays[i][...] = value


class _Times:
    """Each simulation's ``MjData.time``, indexed like the fleet arrays."""

    def __init__(self, datas: list):
        self.datas = datas

    def __getitem__(self, i: int) -> float:
        return self.datas[i].time

    def __setitem__(self, i: int, value: float) -> None:
        self.datas[i].time = value


class SerialStepper:
    """The serial reference: one MjData per simulation, mj_step. Its fleet "arrays" are the
    MjData fields themselves, so a step costs mj_step and nothing else."""

    def __init__(self, models: list[mujoco.MjModel]):
        self.models = models
        self.datas = [mujoco.MjData(m) for m in models]
        for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, _Rows([getattr(d, name) for d in self.datas]))
        self.time = _Times(self.datas)
        self.numbers = [d.warning.number for d in self.datas]  # live views
        self._none = bytes(self.numbers[0].nbytes)  # every counter 0: no warning yet

    def warnings(self, i: int) -> np.ndarray:
        """Simulation i's warning counts, one per ``WARNING_NAMES``."""
        return self.numbers[i].copy()

    def warned(self, ids: list[int]) -> list[int]:
        """How many MuJoCo warnings simulations ``ids`` have had (one count each)."""
        numbers, none = self.numbers, self._none
        return [0 if numbers[i].tobytes() == none else sum(numbers[i].tolist()) for i in ids]

    def gather(self, ids: list[int]) -> tuple[list, list, list]:
        """The state of simulations ``ids`` as lists of floats: (qpos rows, qvel rows, times [s])."""
        datas = self.datas
        return [datas[i].qpos.tolist() for i in ids], [datas[i].qvel.tolist() for i in ids], [datas[i].time for i in ids]

    def step(self, ids: list[int], nstep: int) -> None:
        """Advance simulations ``ids`` by ``nstep`` physics steps each (mj_step)."""
        models, datas, step = self.models, self.datas, mujoco.mj_step
        for i in ids:
            step(models[i], datas[i], nstep)

    def close(self) -> None:
        """Nothing to release (the MjData go with the stepper)."""


def open_stepper(executor: str, models: list[mujoco.MjModel], nthread: int) -> BatchStepper | SerialStepper | WarpStepper:
    """The stepper of an executor: "batch" (mujoco.batch on ``nthread`` threads), "serial" (one
    MjData each, the reference) or "warp" (MuJoCo Warp worlds: ``warp_stepper``, optional)."""
    if executor == "batch":
        return BatchStepper(models, nthread)
    if executor == "serial":
        return SerialStepper(models)
    from .warp_stepper import WarpStepper  # pip install -e '.[warp]'

    return WarpStepper(models)


def layout(model: mujoco.MjModel) -> tuple[int, ...]:
    """What mujoco.batch.set_models needs equal across simulations: the sizes of MjData. No
    setting a sweep can vary changes them (they are all contact and integration parameters),
    so a sweep's fleet is one batch; models of other sizes would get one batch each."""
    names = ("nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "nsensor", "nsensordata", "nmocap", "neq", "narena", "nbuffer")
    return tuple(int(getattr(model, k)) for k in names if hasattr(model, k))
