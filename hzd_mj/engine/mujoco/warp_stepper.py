"""The fleet on MuJoCo Warp (``mujoco_warp``): every simulation one world of a batched device
model, stepped together on a GPU (or on Warp's CPU device, where it is only a correctness
check). It offers the same (nsim, ...) host arrays of the state, controls, applied forces,
sensors and energies as ``steppers.BatchStepper``, so the walk loop (``walker._drive``), its
control law and all its bookkeeping are the same code for every executor.

What differs from MuJoCo's C engine, by design of MuJoCo Warp:

* arithmetic is float32 on the device; the host arrays are float64 copies of it, and each
  simulation's time is kept on the host in float64 (a float32 clock adding 25 us steps to
  1 s drifts by 0.14 % per step);
* the collision pairs are fixed when the model is put on the device, so the walk's contact
  switches (``Feet``: geom_contype / geom_conaffinity of a foot set to 0) are carried out per
  world as a geom margin of ``-DISABLED_MARGIN`` (a contact needs dist < margin: never);
* all worlds step together: a step of some simulations (the fine-mode ones step one physics
  step at a time) leaves the others' state, warm start and sensors as they were;
* MuJoCo Warp keeps no warning counters (mjData.warning): a diverging world is caught by the
  walk's non-finite-state check instead.

Per-world settings: the foot geoms' solref, solimp, friction and margin, and the timestep
(multi-rate stepping). Every other model field must be the same in all simulations
(``first_difference`` finds the first simulation that breaks this). ``tests/test_warp.py`` compares it with the
C fleet on isolated footstrikes.
"""

from __future__ import annotations

import contextlib
import copy
import os
import sys

import mujoco
import numpy as np

from .mjcf import Indices

__all__ = ["DISABLED_MARGIN", "PER_WORLD", "WarpStepper", "available", "default_device", "engine_label", "first_difference",
           "settings_problem"]

DISABLED_MARGIN = 1.0e3
"""Geom margin [m] (negated) that stands for a switched-off foot contact on MuJoCo Warp."""
PER_WORLD = ("geom_solref", "geom_solimp", "geom_friction", "geom_margin")
"""Model fields that may differ between the simulations of one Warp fleet (besides the timestep
and the contact switches)."""
_SWITCHES = ("geom_contype", "geom_conaffinity")


@contextlib.contextmanager
def _native_stderr_silenced():
    """File descriptor 2 pointed at /dev/null meanwhile (for what C code prints there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def settings_problem(settings) -> str | None:
    """Why walks on these settings cannot run on MuJoCo Warp whatever the models, or None: the
    one home of that rule (the walk refuses it, the sweep refuses it before any point runs).

    Args:
      settings: the fleet's ``MujocoSettings``, one per simulation.
    Returns:
      One line, or None.
    """
    if any(st.old_foot_frictionless for st in settings):
        return "old_foot_frictionless switches a foot's condim during the walk, which MuJoCo Warp cannot"
    return None


def available() -> str | None:
    """None when mujoco_warp imports, else why not (one line)."""
    try:
        import warp

        warp.config.log_level = warp.LOG_ERROR  # before Warp initializes: no banner or kernel-load lines on stdout
        with _native_stderr_silenced():  # Warp's C library notes a missing CUDA driver on stderr: the device says it
            warp.init()
            import mujoco_warp  # noqa: F401
    except Exception as exc:  # ImportError, or a broken CUDA/driver setup
        return f"mujoco_warp is not usable here ({type(exc).__name__}: {exc}); pip install -e '.[warp]'"
    return None


def default_device() -> str:
    """The Warp device a fleet runs on: the first GPU, else Warp's CPU device."""
    import warp

    return "cuda:0" if warp.is_cuda_available() else "cpu"


def engine_label() -> str:
    """mujoco_warp's version and the device, for result rows ("mujoco_warp 4.0.0 on cpu")."""
    from importlib.metadata import version

    return f"mujoco_warp {version('mujoco-warp')} on {default_device()}"


def _model_bytes(model: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def first_difference(models: list[mujoco.MjModel]) -> int | None:
    """The first simulation whose model differs from simulation 0's in a field other than
    ``PER_WORLD``, the timestep and the foot contact switches (what one batched MuJoCo Warp
    model can vary per world), or None when one Warp fleet can hold them all."""
    ref = models[0]
    ref_bytes = None
    for k, m in enumerate(models[1:], start=1):
        probe = copy.copy(m)
        for name in PER_WORLD + _SWITCHES:
            getattr(probe, name)[...] = getattr(ref, name)
        probe.opt.timestep = ref.opt.timestep
        if ref_bytes is None:
            ref_bytes = _model_bytes(ref)
        if _model_bytes(probe) != ref_bytes:
            return k
    return None


class WarpStepper:
    """Every simulation of a fleet one world of a MuJoCo Warp model; host (nsim, ...) arrays."""

    qpos: np.ndarray  # (nsim, nq) [m, rad]
    qvel: np.ndarray  # (nsim, nv) [m/s, rad/s]
    ctrl: np.ndarray  # (nsim, nu) [N m]
    xfrc_applied: np.ndarray  # (nsim, nbody, 6) [N, N m]
    sensordata: np.ndarray  # (nsim, nsensordata)
    energy: np.ndarray  # (nsim, 2) [J] potential, kinetic

    def __init__(self, models: list[mujoco.MjModel], device: str | None = None):
        reason = available()
        if reason is not None:
            raise RuntimeError(reason)
        import mujoco_warp as mjw
        import warp as wp

        k = first_difference(models)
        if k is not None:
            raise ValueError(f"executor 'warp': simulation {k}'s model differs from simulation 0's in more than "
                             f"{', '.join(PER_WORLD)} and the timestep, which is all MuJoCo Warp varies per world")
        self.wp, self.mjw, self.models = wp, mjw, models
        self.device = device or default_device()
        n, m0 = len(models), models[0]
        self.n = n
        self.feet = [Indices.of(m).foot_geom for m in models]
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(m0, batch_sizes={name: n for name in PER_WORLD})
            self.d = mjw.put_data(m0, mujoco.MjData(m0), nworld=n)
            self.m.opt.timestep = wp.array(np.array([m.opt.timestep for m in models], dtype=np.float32), dtype=float)
        for name in ("geom_solref", "geom_solimp", "geom_friction"):
            getattr(self.m, name).assign(np.stack([getattr(m, name) for m in models]).astype(np.float32))
        d0 = mujoco.MjData(m0)
        for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, np.zeros((n, *getattr(d0, name).shape)))
        self.time = np.zeros(n)
        self.warning = np.zeros((n, int(mujoco.mjtWarning.mjNWARNING), 2), dtype=np.int64)  # never counts

    def warnings(self, i: int) -> np.ndarray:
        """Simulation i's warning counts: all zero (MuJoCo Warp keeps none)."""
        return self.warning[i, :, 1]

    def warned(self, ids: list[int]) -> list[int]:
        """No warnings, ever (a diverging world shows as a non-finite state instead)."""
        return [0] * len(ids)

    def gather(self, ids: list[int]) -> tuple[list, list, list]:
        """The state of simulations ``ids`` as lists of floats: (qpos rows, qvel rows, times [s])."""
        return self.qpos[ids].tolist(), self.qvel[ids].tolist(), self.time[ids].tolist()

    def _upload(self) -> None:
        d, f32 = self.d, np.float32
        d.qpos.assign(self.qpos.astype(f32))
        d.qvel.assign(self.qvel.astype(f32))
        d.time.assign(self.time.astype(f32))  # nothing in the biped depends on time; kept in step all the same
        d.ctrl.assign(self.ctrl.astype(f32))
        d.xfrc_applied.assign(self.xfrc_applied.astype(f32))
        margin = np.stack([m.geom_margin for m in self.models]).astype(f32)
        for k, m in enumerate(self.models):  # the contact switches, as margins
            for g in self.feet[k]:
                if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                    margin[k, g] = -DISABLED_MARGIN
        self.m.geom_margin.assign(margin)
        self.m.opt.timestep.assign(np.array([m.opt.timestep for m in self.models], dtype=f32))

    def step(self, ids: list[int], nstep: int) -> None:
        """Advance worlds ``ids`` by ``nstep`` physics steps (all worlds step on the device; the
        others' state, sensors and warm start are kept as they were)."""
        if not ids:
            return
        frozen = [i for i in range(self.n) if i not in set(ids)]
        self._upload()
        warm = self.d.qacc_warmstart.numpy() if frozen else None
        with self.wp.ScopedDevice(self.device):
            for _ in range(nstep):
                self.mjw.step(self.m, self.d)
        if warm is not None:  # the worlds that were not to step (frozen): their warm start as it was
            now = self.d.qacc_warmstart.numpy()
            now[frozen] = warm[frozen]
            self.d.qacc_warmstart.assign(now)
        qpos, qvel, sens, energy = (getattr(self.d, k).numpy() for k in ("qpos", "qvel", "sensordata", "energy"))
        self.qpos[ids], self.qvel[ids], self.sensordata[ids], self.energy[ids] = qpos[ids], qvel[ids], sens[ids], energy[ids]
        for i in ids:  # float64 clocks, one addition per step as MuJoCo's own
            h, t = self.models[i].opt.timestep, float(self.time[i])
            for _ in range(nstep):
                t += h
            self.time[i] = t

    def close(self) -> None:
        """Release the device model and data."""
        self.m = self.d = None
