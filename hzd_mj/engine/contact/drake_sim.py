"""The biped in Drake: ``ContactSim`` on pydrake's MultibodyPlant with compliant point contact.

The plant is loaded from the run's own MJCF (``mjcf.build_spec``, written out by MuJoCo), with
the edits Drake's MJCF parser needs (measured with drake 1.51.1): ``<general>`` actuators are
ignored by Drake, so they become ``<motor>``; and both the floor and the feet are given the
friction coefficient, since Drake combines the two as 2 mu1 mu2 / (mu1 + mu2) and the MuJoCo
floor's 0 would make every contact frictionless. The plane becomes Drake's half space. Drake
keeps MuJoCo's joint order (root_x, root_z, root_pitch, hip_a, hip_b), so the state needs no
map (``contact_sim.canonical_indices``). Drake ignores MuJoCo's contype/conaffinity, so the two
feet are filtered out of each other's collisions (they meet when the legs pass at mid-stance). Stiffness, dissipation and SAP's relaxation time go into
each contact geometry's proximity properties. pydrake is imported only when a Drake biped is
built: ``available()`` says why it cannot be, and how to install it.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from ...model.params import BipedParams
from ..mujoco.mjcf import build_spec
from ..settings import DrakeSettings, MujocoSettings

__all__ = ["DrakeSim", "available", "contact_materials", "plant_config", "quiet_drake", "version"]

INSTALL = "pip install -e '.[drake]' (drake 1.51.1, the last release for Python 3.11)"


def available() -> str | None:
    """None when pydrake imports, else why not and the install command (one line)."""
    try:
        import pydrake.all  # noqa: F401
    except ImportError as err:
        return f"Drake is not installed ({err}); {INSTALL}"
    return None


def version() -> str:
    """Drake's version ("drake 1.51.1")."""
    from importlib.metadata import version as dist_version

    return f"drake {dist_version('drake')}"


def run_xml(params: BipedParams, settings: DrakeSettings) -> str:
    """The run's MJCF for these parameters with Drake's edits (see the module docstring)."""
    mj = MujocoSettings(foot_radius=settings.foot_radius, friction=settings.friction)
    xml = build_spec(params, mj).to_xml()
    xml = xml.replace("<general ", "<motor ")
    mu = repr(float(settings.friction))
    xml = re.sub(r'friction="[^"]*"', f'friction="{mu}"', xml)  # the floor's class
    return re.sub(r'(<default class="foot">\s*<geom )', rf'\1friction="{mu}" ', xml)  # the feet's class


@contextmanager
def quiet_drake() -> Iterator[None]:
    """Drake's log at errors only while a plant is built: its one warning, that a half space takes
    no part in deformable contact (none is used), says nothing about these walks."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        drake_log.setLevel(level)


def plant_config(settings: DrakeSettings):
    """The discrete plant's ``MultibodyPlantConfig``: the settings' approximation, step, SAP
    near-rigid threshold and stiction tolerance, point contact."""
    from pydrake.all import MultibodyPlantConfig

    return MultibodyPlantConfig(time_step=settings.timestep, discrete_contact_approximation=settings.solver, contact_model="point",
                                sap_near_rigid_threshold=settings.near_rigid_threshold, stiction_tolerance=settings.stiction_tolerance)


def contact_materials(plant, scene_graph, settings: DrakeSettings) -> None:
    """Give every proximity geometry of a plant (not finalized) the settings' point-contact
    stiffness, dissipation and friction, and SAP's relaxation time where set (None: Drake's default)."""
    from pydrake.all import CoulombFriction, ProximityProperties, Role, RoleAssign
    from pydrake.geometry import AddContactMaterial

    for gid in scene_graph.model_inspector().GetAllGeometryIds(Role.kProximity):
        props = ProximityProperties()
        AddContactMaterial(dissipation=settings.dissipation, point_stiffness=settings.stiffness,
                           friction=CoulombFriction(settings.friction, settings.friction), properties=props)
        if settings.relaxation_time is not None:
            props.AddProperty("material", "relaxation_time", float(settings.relaxation_time))
        scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


class DrakeSim:
    """``ContactSim`` on Drake: a discrete MultibodyPlant (``settings.solver``, point contact)."""

    engine = "drake"

    def __init__(self, params: BipedParams, settings: DrakeSettings) -> None:
        with quiet_drake():
            self._build(params, settings)

    def _build(self, params: BipedParams, settings: DrakeSettings) -> None:
        from pydrake.all import AddMultibodyPlant, DiagramBuilder, MultibodyPlantConfig, Parser, Simulator

        self.version = version()
        self.timestep = settings.timestep
        self.foot_radius = settings.foot_radius
        builder = DiagramBuilder()
        continuous = settings.solver == "continuous"
        config = (MultibodyPlantConfig(time_step=0.0, contact_model="point", stiction_tolerance=settings.stiction_tolerance) if continuous else
                  plant_config(settings))
        plant, scene_graph = AddMultibodyPlant(config, builder)
        Parser(plant).AddModelsFromString(run_xml(params, settings), "xml")
        self._feet = []
        for leg in ("a", "b"):
            body = plant.GetBodyByName(f"leg_{leg}")
            self._feet.append(body.index())
        self._scene_graph = scene_graph
        contact_materials(plant, scene_graph, settings)
        plant.Finalize()
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        robot = [g for leg in ("a", "b") for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"leg_{leg}"))]
        # Drake ignores contype/conaffinity: the feet must not collide with each other (they pass at mid-stance)
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(robot)))
        self._u_port = plant.get_actuation_input_port()
        self.diagram = builder.Build()
        self.plant = plant
        self.simulator = Simulator(self.diagram)
        if continuous:  # error-controlled and implicit (the point contact is stiff), never a step longer than the caller's
            from pydrake.systems.analysis import ResetIntegratorFromFlags

            ResetIntegratorFromFlags(self.simulator, "radau3", settings.timestep)
            self.simulator.get_mutable_integrator().set_target_accuracy(settings.accuracy)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._tau = np.zeros(2)
        self._last = np.zeros((2, 3))
        self._u_port.FixValue(self._plant_context, self._tau)
        self._actuators: list[Any] = [plant.GetJointActuatorByName(f"hip_{leg}_motor") for leg in ("a", "b")]
        self._foot_geoms = [plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"leg_{leg}")) for leg in ("a", "b")]
        self._floor_geoms = plant.GetCollisionGeometriesForBody(plant.world_body())
        self._sg_context = scene_graph.GetMyMutableContextFromRoot(self.context)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.context.SetTime(0.0)
        self.plant.SetPositions(self._plant_context, np.asarray(qpos, dtype=float))
        self.plant.SetVelocities(self._plant_context, np.asarray(qvel, dtype=float))
        self.simulator.Initialize()
        self._last = np.zeros((2, 3))

    def set_torques(self, tau: np.ndarray) -> None:
        u = np.zeros(self.plant.num_actuated_dofs())
        for act, value in zip(self._actuators, tau):  # each on its hinge, axis (0, -1, 0) as in MuJoCo
            u[int(act.input_start())] = float(value)
        self._u_port.FixValue(self._plant_context, u)

    def set_foot_enabled(self, leg: int, enabled: bool) -> None:
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        decl = CollisionFilterDeclaration()
        feet, floor = GeometrySet(self._foot_geoms[leg]), GeometrySet(self._floor_geoms)
        decl = decl.AllowBetween(feet, floor) if enabled else decl.ExcludeBetween(feet, floor)
        self._scene_graph.collision_filter_manager(self._sg_context).Apply(decl)

    def step(self) -> None:
        # the discrete update's forces are those of the state it starts from; the continuous plant's, sampled there
        self._last = self._contacts_now()
        self.simulator.AdvanceTo(self.context.get_time() + self.timestep)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.plant.GetPositions(self._plant_context).copy(), self.plant.GetVelocities(self._plant_context).copy()

    def foot_contacts(self) -> np.ndarray:
        return self._last.copy()

    def _contacts_now(self) -> np.ndarray:
        out = np.zeros((2, 3))
        results = self.plant.get_contact_results_output_port().Eval(self._plant_context)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = info.contact_force()  # on body B, in the world frame
            for leg, body in enumerate(self._feet):
                if body in (info.bodyA_index(), info.bodyB_index()):
                    sign = 1.0 if info.bodyB_index() == body else -1.0
                    out[leg, 0] += sign * f[0]
                    out[leg, 1] += sign * f[2]
                    out[leg, 2] = max(out[leg, 2], float(info.point_pair().depth))
        return out

    def dynamics(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ctx = self.plant.CreateDefaultContext()
        self.plant.SetPositions(ctx, np.asarray(qpos, dtype=float))
        self.plant.SetVelocities(ctx, np.asarray(qvel, dtype=float))
        bias = self.plant.CalcBiasTerm(ctx) - self.plant.CalcGravityGeneralizedForces(ctx)
        return self.plant.CalcMassMatrix(ctx), bias
