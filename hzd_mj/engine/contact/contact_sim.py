"""One biped in one physics engine, stepped one physics step at a time: the interface every
contact family implements (``ContactSim``), and MuJoCo's implementation of it.

The state is always in MuJoCo's coordinates, whatever the engine: qpos = (root_x, root_z,
root_pitch, hip_a, hip_b) [m, m, rad, rad, rad] with the hip at (root_x, root_z + r) and
qvel their rates (the Drake and DART builds use the same joints in the same order, so the
seed-coordinate maps of ``coordinates`` serve all three). Used by the drop tests (``drop``)
and by MuJoCo's walk loop on another engine (``engine_stepper``).
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from ...model.params import BipedParams
from ..mujoco.coordinates import coordinate_jacobian, seed_state
from ..mujoco.mjcf import Indices, build_model
from ..settings import MujocoSettings

__all__ = ["ContactSim", "MujocoSim", "canonical_indices", "extended_state"]


def canonical_indices(params: BipedParams) -> Indices:
    """The ``Indices`` of a biped whose qpos and qvel are (root_x, root_z, root_pitch, hip_a,
    hip_b), with the hip at (0, r) at qpos = 0: how the Drake and DART builds lay out their
    state (the geom, site and actuator entries are MuJoCo's own and unused there: -1)."""
    return Indices(qpos=(0, 1, 2, 3, 4), dof=(0, 1, 2, 3, 4), foot_geom=(-1, -1), foot_site=(-1, -1), leg_body=(-1, -1),
                   motor=(-1, -1), floor_geom=-1, hip_offset=(0.0, params.r))


def extended_state(qpos, qvel, params: BipedParams, stance: int) -> tuple[np.ndarray, np.ndarray]:
    """A ``ContactSim`` state in the seed's extended coordinates relative to leg ``stance``'s end.

    Args:
      qpos: (5,) [m, rad], qvel: (5,) [m/s, rad/s] in the canonical layout; params: the biped;
      stance: the leg (0: a, 1: b) whose end is the reference point.
    Returns:
      q (3,) [rad] and the extended velocity (5,): (dq [rad/s], that leg end's velocity [m/s]).
    """
    idx = canonical_indices(params)
    q, dq = seed_state(np.asarray(qpos), np.asarray(qvel), idx, stance)
    jac, _ = coordinate_jacobian(q, dq, idx, stance, params)
    return q, jac @ np.asarray(qvel, dtype=float)


class ContactSim(Protocol):
    """A biped on a floor in one engine, stepped by the caller.

    Attributes:
      engine: "mujoco", "drake" or "dart"; version: the engine's version string.
      timestep: the physics step [s]; foot_radius: the feet's spheres [m].
    """

    engine: str
    version: str
    timestep: float
    foot_radius: float

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put the biped at qpos (5,) [m, rad] and qvel (5,) [m/s, rad/s], time 0."""

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold hip torques tau (2,) [N m] (legs a, b; on the leg, about the hinge axis (0, -1, 0))."""

    def step(self) -> None:
        """Advance one physics step."""

    def set_foot_enabled(self, leg: int, enabled: bool) -> None:
        """Switch foot ``leg``'s (0: a, 1: b) contact with the floor on or off (a walk's swing foot
        is off until it has passed the stance foot, as in MuJoCo's walk: ``feet``)."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos (5,) [m, rad] and qvel (5,) [m/s, rad/s] now."""

    def foot_contacts(self) -> np.ndarray:
        """(2, 3): per foot (a, b) the floor's force on it (Fx, Fz) [N] over the last step, and its
        penetration [m] (0 without contact)."""

    def dynamics(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mass matrix (5, 5) and bias forces C(q, dq) dq + G(q) (5,) [N, N m] at a state,
        without contact (for the model-consistency check)."""


class MujocoSim:
    """``ContactSim`` on MuJoCo: the run's own model (``mjcf.build_model``), stepped with mj_step;
    forces from ``mj_contactForce`` on the foot geoms."""

    engine = "mujoco"

    def __init__(self, params: BipedParams, settings: MujocoSettings) -> None:
        self.model = build_model(params, settings)
        self.data = mujoco.MjData(self.model)
        self.idx = Indices.of(self.model)
        self.version = f"mujoco {mujoco.__version__}"
        self.timestep = settings.timestep
        self.foot_radius = settings.foot_radius
        self._wrench = np.zeros(6)
        self._last = np.zeros((2, 3))
        self._contype0, self._conaff0 = self.model.geom_contype.copy(), self.model.geom_conaffinity.copy()

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[list(self.idx.qpos)] = qpos
        self.data.qvel[list(self.idx.dof)] = qvel
        mujoco.mj_forward(self.model, self.data)
        self._last = np.zeros((2, 3))

    def set_torques(self, tau: np.ndarray) -> None:
        self.data.ctrl[list(self.idx.motor)] = tau

    def set_foot_enabled(self, leg: int, enabled: bool) -> None:
        g = self.idx.foot_geom[leg]
        self.model.geom_contype[g] = self._contype0[g] if enabled else 0
        self.model.geom_conaffinity[g] = self._conaff0[g] if enabled else 0

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        # mjData's contacts and constraint forces are still those mj_step computed at the step's start
        # state with this step's controls: the forces that acted over the step
        self._last = self._contacts_now()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[list(self.idx.qpos)].copy(), self.data.qvel[list(self.idx.dof)].copy()

    def foot_contacts(self) -> np.ndarray:
        return self._last.copy()

    def _contacts_now(self) -> np.ndarray:
        out = np.zeros((2, 3))
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            for leg in (0, 1):
                if self.idx.foot_geom[leg] in (c.geom1, c.geom2):
                    mujoco.mj_contactForce(self.model, self.data, i, self._wrench)
                    world = c.frame.reshape(3, 3).T @ self._wrench[:3]  # contact frame -> world
                    sign = 1.0 if c.geom2 == self.idx.foot_geom[leg] else -1.0  # the force on geom2
                    out[leg, 0] += sign * world[0]
                    out[leg, 1] += sign * world[2]
                    out[leg, 2] = max(out[leg, 2], -c.dist)
        return out

    def dynamics(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data = mujoco.MjData(self.model)
        data.qpos[list(self.idx.qpos)] = qpos
        data.qvel[list(self.idx.dof)] = qvel
        saved = (self.model.geom_contype.copy(), self.model.geom_conaffinity.copy())
        self.model.geom_contype[:] = 0
        self.model.geom_conaffinity[:] = 0
        try:
            mujoco.mj_forward(self.model, data)
        finally:
            self.model.geom_contype[:], self.model.geom_conaffinity[:] = saved
        m = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, data, m)
        dof = list(self.idx.dof)
        return m[np.ix_(dof, dof)], data.qfrc_bias[dof].copy()
