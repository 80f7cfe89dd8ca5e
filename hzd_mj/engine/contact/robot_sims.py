"""A described robot on a floor in one engine, stepped one physics step at a time: the interface
the described robot's walk loop (``engine.walk.robot_walker``) steps (``RobotSim``), and its
MuJoCo, Drake and DART implementations, each built from the robot's description
(``robot_mjcf.robot_xml``; Drake parses that MJCF, DART is built in code: ``robot_builds``).

The state is always MuJoCo's, whatever the engine: ``RobotIndex.names``'s order (root_x, root_z,
root_pitch, each non-root link's joint in link order), MuJoCo's rest pose at 0. The feet are
indexed by side: 0 the description's stance foot, 1 the other. Torques are per actuated joint,
in ``robot.actuated``'s order, each about its hinge's axis (0, -1, 0).

* MuJoCo's foot tips are the MJCF's sites (``<foot>_tip``), their speeds ``mj_objectVelocity``'s.
* Drake's (a discrete MultibodyPlant, point contact, the settings' solver) and DART's (a boxed
  LCP) foot tips come from the analytic model at the engine's state: the site is the analytic
  foot point by construction, and each engine's kinematics equal the model's
  (``robot_builds.consistency``).
* Drake's parser is given the friction on floor and feet alike (Drake combines the two as
  2 mu1 mu2 / (mu1 + mu2)), and the robot's bodies are filtered out of each other's collisions,
  as ``drake_sim`` does for the three-link biped. DART's floor is a welded 1 m box with its top
  at z = 0, each foot a sphere on its link, as ``dart_sim``'s.
* ``set_foot_frictionless`` (the old stance foot normal-only: MuJoCo's condim 1) is MuJoCo's.
"""

from __future__ import annotations

import math
import re
from typing import Any, Protocol

import numpy as np

from ...model.planar import PlanarModel
from ..mujoco import robot_mjcf as rm
from ..settings import DartSettings, DrakeSettings, EngineSettings, MujocoSettings

__all__ = ["DartRobotSim", "DrakeRobotSim", "MujocoRobotSim", "RobotSim", "analytic_tips", "robot_sim", "side_feet"]


def side_feet(robot) -> list[str]:
    """The feet's names by side: the description's stance foot first."""
    names = [f.name for f in robot.feet]
    return names if names[0] == robot.stance else names[::-1]


class RobotSim(Protocol):
    """A described robot in one engine, stepped by the caller (module docstring).

    Attributes:
      engine: "mujoco", "drake" or "dart"; version: the engine and its version.
      timestep: the physics step [s]; time: the simulated time [s].
    """

    engine: str
    version: str
    timestep: float

    @property
    def time(self) -> float: ...

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put the robot at (qpos, qvel), keeping the time."""

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold the motors' torques (one per actuated joint) [N m]."""

    def step(self) -> None:
        """Advance one physics step."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) now."""

    def frame(self) -> np.ndarray:
        """MuJoCo's full qpos of the state now, for rendering with the robot's MJCF."""

    def frame_velocity(self) -> np.ndarray:
        """MuJoCo's full qvel of the state now (its model has slides and hinges only: nv = nq)."""

    def foot_contact(self, side: int) -> tuple[bool, float]:
        """Whether foot ``side`` touches the floor now, and its deepest penetration [m]."""

    def foot_force(self, side: int) -> np.ndarray:
        """(2,): the floor's force on foot ``side`` now, (x, z) in the world [N] (0 off the floor)."""

    def tips(self) -> np.ndarray:
        """(2, 2): each side's foot point (x, z) in the world now [m]."""

    def tip_speed(self, side: int) -> float:
        """Foot ``side``'s point's speed in the x-z plane now [m/s]."""

    def snapshot(self) -> Any:
        """The state now, to read a foot's speed at later (``tip_speed_at``)."""

    def tip_speed_at(self, snapshot: Any, side: int) -> float:
        """Foot ``side``'s speed at an earlier ``snapshot`` (the simulation left as it is)."""

    def set_foot_enabled(self, side: int, enabled: bool) -> None:
        """Switch foot ``side``'s contact with the floor on or off (its friction back when on)."""

    def set_foot_frictionless(self, side: int) -> None:
        """Make foot ``side``'s contact normal-only until it is next switched."""


class MujocoRobotSim:
    """``RobotSim`` on MuJoCo: the robot's MJCF (``robot_xml(robot, settings=...)``), mj_step."""

    engine = "mujoco"

    def __init__(self, robot, settings: MujocoSettings | None = None, xml: str | None = None) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(xml if xml is not None else rm.robot_xml(robot, settings=settings))
        self.data = mujoco.MjData(self.model)
        self.version = f"mujoco {mujoco.__version__}"
        self.timestep = float(self.model.opt.timestep)
        self.addr = rm.RobotIndex.of(robot).addresses(self.model)
        feet = side_feet(robot)
        self._geom = [self.model.geom(f).id for f in feet]
        self._site = [self.model.site(f"{f}_tip").id for f in feet]
        self._floor = self.model.geom("floor").id
        self._motor = [self.model.actuator(f"{j.name}_motor").id for j in robot.actuated]
        m = self.model
        self._contype0, self._conaff0, self._condim0 = m.geom_contype.copy(), m.geom_conaffinity.copy(), m.geom_condim.copy()
        self._vel6 = np.zeros(6)
        self.solref_timeconst = float(m.geom_solref[self._geom[0]][0])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.data.qpos[self.addr], self.data.qvel[self.addr] = qpos, qvel
        self._mujoco.mj_forward(self.model, self.data)

    def set_torques(self, tau: np.ndarray) -> None:
        self.data.ctrl[:] = 0.0
        self.data.ctrl[self._motor] = tau

    def step(self) -> None:
        self._mujoco.mj_step(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self.addr].copy(), self.data.qvel[self.addr].copy()

    def frame(self) -> np.ndarray:
        return self.data.qpos.copy()

    def frame_velocity(self) -> np.ndarray:
        return self.data.qvel.copy()

    def foot_contact(self, side: int) -> tuple[bool, float]:
        deepest, found = 0.0, False
        pair = {self._geom[side], self._floor}
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if {c.geom1, c.geom2} == pair:
                found, deepest = True, max(deepest, -float(c.dist))
        return found, deepest

    def foot_force(self, side: int) -> np.ndarray:
        total, f6 = np.zeros(3), np.zeros(6)
        g = self._geom[side]
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if {c.geom1, c.geom2} != {g, self._floor}:
                continue
            self._mujoco.mj_contactForce(self.model, self.data, i, f6)  # in the contact frame: geom1's force on geom2
            world = c.frame.reshape(3, 3).T @ f6[:3]
            total += world if c.geom2 == g else -world
        return total[[0, 2]]

    def tips(self) -> np.ndarray:
        return self.data.site_xpos[self._site][:, [0, 2]]

    def tip_speed(self, side: int) -> float:
        self._mujoco.mj_objectVelocity(self.model, self.data, self._mujoco.mjtObj.mjOBJ_SITE, self._site[side], self._vel6, 0)
        return float(math.hypot(self._vel6[3], self._vel6[5]))

    def snapshot(self) -> Any:
        return self.data.qpos.copy(), self.data.qvel.copy()

    def tip_speed_at(self, snapshot: Any, side: int) -> float:
        saved = self.data.qpos.copy(), self.data.qvel.copy(), float(self.data.time)
        self.data.qpos[:], self.data.qvel[:] = snapshot
        self._mujoco.mj_forward(self.model, self.data)
        speed = self.tip_speed(side)
        self.data.qpos[:], self.data.qvel[:], self.data.time = saved
        self._mujoco.mj_forward(self.model, self.data)
        return speed

    def set_foot_enabled(self, side: int, enabled: bool) -> None:
        g = self._geom[side]
        m = self.model
        m.geom_contype[g], m.geom_conaffinity[g] = (self._contype0[g], self._conaff0[g]) if enabled else (0, 0)
        m.geom_condim[g] = self._condim0[g]  # a foot made frictionless gets its friction back once switched

    def set_foot_frictionless(self, side: int) -> None:
        self.model.geom_condim[self._geom[side]] = 1


def analytic_tips(model: PlanarModel, index: rm.RobotIndex, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each side's foot point (x, z) in the world and its velocity at MuJoCo's (qpos, qvel), from
    the analytic model ((2, 2) each, side 0 the description's stance foot): the root's world
    position is MuJoCo's (root_x, root_z + ``index.root_height``)."""
    q, dq = rm.robot_state(model, index, qpos, qvel, 0)
    root = f"{model.robot.link_names[0]}_proximal"
    base = np.array([qpos[0], qpos[1] + index.root_height]) - model.point(q, root)
    jr = model.jacobian(q, root)
    pos = np.array([base + model.point(q, name) for name in ("stance_foot", "swing_foot")])
    vel = np.array([qvel[:2] + (model.jacobian(q, name) - jr) @ dq for name in ("stance_foot", "swing_foot")])
    return pos, vel


class _AnalyticTips:
    """Foot points and speeds from the analytic model at the engine's state (Drake, DART)."""

    model: PlanarModel
    index: rm.RobotIndex
    _frame_addr: np.ndarray
    _nq_full: int

    def _setup_tips(self, model: PlanarModel) -> None:
        import mujoco

        self.model = model
        self.index = rm.RobotIndex.of(model.robot)
        mj = mujoco.MjModel.from_xml_string(rm.robot_xml(model.robot))
        self._frame_addr, self._nq_full = self.index.addresses(mj), mj.nq

    def _tips_at(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return analytic_tips(self.model, self.index, qpos, qvel)

    def frame(self) -> np.ndarray:
        out = np.zeros(self._nq_full)
        out[self._frame_addr] = self.state()[0]  # type: ignore[attr-defined]
        return out

    def frame_velocity(self) -> np.ndarray:
        out = np.zeros(self._nq_full)
        out[self._frame_addr] = self.state()[1]  # type: ignore[attr-defined]
        return out

    def tips(self) -> np.ndarray:
        return self._tips_at(*self.state())[0]  # type: ignore[attr-defined]

    def tip_speed(self, side: int) -> float:
        v = self._tips_at(*self.state())[1][side]  # type: ignore[attr-defined]
        return float(math.hypot(v[0], v[1]))

    def snapshot(self) -> Any:
        return self.state()  # type: ignore[attr-defined]

    def tip_speed_at(self, snapshot: Any, side: int) -> float:
        v = self._tips_at(*snapshot)[1][side]
        return float(math.hypot(v[0], v[1]))

    def set_foot_frictionless(self, side: int) -> None:
        raise ValueError(f"the old foot's friction switch is MuJoCo's (mujoco.old_foot_frictionless), not {self.engine}'s")  # type: ignore[attr-defined]


class DrakeRobotSim(_AnalyticTips):
    """``RobotSim`` on Drake: a discrete MultibodyPlant (point contact, ``settings.solver``)."""

    engine = "drake"

    def __init__(self, model: PlanarModel, settings: DrakeSettings) -> None:
        from .drake_sim import quiet_drake

        with quiet_drake():
            self._build(model, settings)

    def _build(self, model: PlanarModel, settings: DrakeSettings) -> None:
        from pydrake.all import AddMultibodyPlant, DiagramBuilder, Simulator
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        from .drake_sim import contact_materials, plant_config, version
        from .robot_builds import drake_order, drake_parse

        if settings.solver == "continuous":
            raise ValueError("drake.solver: a described robot walks on Drake's discrete plant (sap, tamsi, lagged, similar)")
        robot = model.robot
        self._setup_tips(model)
        self.version = version()
        self.timestep = settings.timestep
        builder = DiagramBuilder()
        config = plant_config(settings)
        plant, scene_graph = AddMultibodyPlant(config, builder)
        mu = repr(float(settings.friction))
        xml = rm.robot_xml(rm.with_foot_radius(robot, settings.foot_radius))
        xml = re.sub(r'friction="[^"]*"', f'friction="{mu}"', xml)  # floor and feet alike (module docstring)
        drake_parse(plant, robot, xml)
        contact_materials(plant, scene_graph, settings)
        plant.Finalize()
        bodies = [plant.GetBodyByName(k.name) for k in robot.links]
        own = [g for b in bodies for g in plant.GetCollisionGeometriesForBody(b)]
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(own)))
        feet = {f.name: f for f in robot.feet}
        self._foot_body = [plant.GetBodyByName(feet[name].link).index() for name in side_feet(robot)]
        self._foot_geoms = [plant.GetCollisionGeometriesForBody(plant.get_body(b)) for b in self._foot_body]
        if sum(len(g) for g in self._foot_geoms) != len(own):
            raise RuntimeError("drake: only the feet may collide (the MJCF's visual geoms have no collision role there)")
        self._floor_geoms = plant.GetCollisionGeometriesForBody(plant.world_body())
        self._u_port = plant.get_actuation_input_port()
        self.diagram = builder.Build()
        self.plant, self._scene_graph = plant, scene_graph
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._sg_context = scene_graph.GetMyMutableContextFromRoot(self.context)
        self._order, self._vorder = drake_order(plant, robot)
        self._inputs = [int(plant.GetJointActuatorByName(f"{j.name}_motor").input_start()) for j in robot.actuated]
        self._u_port.FixValue(self._plant_context, np.zeros(plant.num_actuated_dofs()))
        self.simulator.Initialize()

    @property
    def time(self) -> float:
        return float(self.context.get_time())

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        q, v = np.zeros(self.plant.num_positions()), np.zeros(self.plant.num_velocities())
        q[self._order], v[self._vorder] = qpos, qvel
        self.plant.SetPositions(self._plant_context, q)
        self.plant.SetVelocities(self._plant_context, v)

    def set_torques(self, tau: np.ndarray) -> None:
        u = np.zeros(self.plant.num_actuated_dofs())
        u[self._inputs] = tau
        self._u_port.FixValue(self._plant_context, u)

    def step(self) -> None:
        self.simulator.AdvanceTo(self.context.get_time() + self.timestep)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.plant.GetPositions(self._plant_context), self.plant.GetVelocities(self._plant_context)
        return np.asarray(q)[self._order].copy(), np.asarray(v)[self._vorder].copy()

    def foot_contact(self, side: int) -> tuple[bool, float]:
        results = self.plant.get_contact_results_output_port().Eval(self._plant_context)
        body, found, deepest = self._foot_body[side], False, 0.0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if body in (info.bodyA_index(), info.bodyB_index()):
                found, deepest = True, max(deepest, float(info.point_pair().depth))
        return found, deepest

    def foot_force(self, side: int) -> np.ndarray:
        results = self.plant.get_contact_results_output_port().Eval(self._plant_context)
        body, total = self._foot_body[side], np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = np.asarray(info.contact_force(), dtype=float)  # on body B, in the world
            if info.bodyB_index() == body:
                total += f
            elif info.bodyA_index() == body:
                total -= f
        return total[[0, 2]]

    def set_foot_enabled(self, side: int, enabled: bool) -> None:
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        feet, floor = GeometrySet(self._foot_geoms[side]), GeometrySet(self._floor_geoms)
        decl = CollisionFilterDeclaration()
        decl = decl.AllowBetween(feet, floor) if enabled else decl.ExcludeBetween(feet, floor)
        self._scene_graph.collision_filter_manager(self._sg_context).Apply(decl)


class DartRobotSim(_AnalyticTips):
    """``RobotSim`` on DART: the skeleton of ``robot_builds.dart_skeleton`` with sphere feet on a
    box floor (Dantzig boxed LCP; restitution and split impulse as set)."""

    engine = "dart"

    def __init__(self, model: PlanarModel, settings: DartSettings) -> None:
        import dartpy as dart

        from .dart_sim import floor, place_shape, version
        from .robot_builds import dart_skeleton

        robot = model.robot
        self._setup_tips(model)
        self.version = version()
        self.timestep = settings.timestep
        world, sk, bodies, self._order = dart_skeleton(robot)
        world.setTimeStep(settings.timestep)
        world.getConstraintSolver().setSplitImpulseEnabled(settings.split_impulse)

        rest = rm.rest_angles(robot)
        feet = {f.name: f for f in robot.feet}
        self._feet = []
        for name in side_feet(robot):
            f = feet[name]
            z = 1.0 if rest[robot.link_names.index(f.link)] != 0.0 else -1.0
            node = bodies[f.link].createShapeNode(dart.dynamics.SphereShape(settings.foot_radius))  # type: ignore[attr-defined]
            node.setName(name)
            place_shape(node, z * (f.at - settings.foot_radius), settings)
            self._feet.append(node)
        world.addSkeleton(floor(dart, settings))
        self.world, self.skeleton = world, sk
        self._tau = np.zeros(sk.getNumDofs())
        self._motor = [self._order[3 + [k.joint.name for k in robot.links if k.joint is not None].index(j.name)] for j in robot.actuated]
        self._enabled = [True, True]

    @property
    def time(self) -> float:
        return float(self.world.getTime())

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        q, v = np.zeros(self.skeleton.getNumDofs()), np.zeros(self.skeleton.getNumDofs())
        q[self._order], v[self._order] = qpos, qvel
        self.skeleton.setPositions(q)
        self.skeleton.setVelocities(v)

    def set_torques(self, tau: np.ndarray) -> None:
        self._tau = np.zeros(self.skeleton.getNumDofs())
        self._tau[self._motor] = tau

    def step(self) -> None:
        self.skeleton.setForces(self._tau)
        self.world.step()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = np.asarray(self.skeleton.getPositions(), dtype=float), np.asarray(self.skeleton.getVelocities(), dtype=float)
        return q[self._order].copy(), v[self._order].copy()

    def foot_contact(self, side: int) -> tuple[bool, float]:
        name, found, deepest = self._feet[side].getName(), False, 0.0
        for c in self.world.getLastCollisionResult().getContacts():
            if name in (c.collisionObject1.getShapeFrame().getName(), c.collisionObject2.getShapeFrame().getName()):
                found, deepest = True, max(deepest, float(c.penetrationDepth))
        return found, deepest

    def foot_force(self, side: int) -> np.ndarray:
        name, total = self._feet[side].getName(), np.zeros(3)
        for c in self.world.getLastCollisionResult().getContacts():
            f = np.asarray(c.force, dtype=float)  # on collision object 1, in the world
            if c.collisionObject1.getShapeFrame().getName() == name:
                total += f
            elif c.collisionObject2.getShapeFrame().getName() == name:
                total -= f
        return total[[0, 2]]

    def set_foot_enabled(self, side: int, enabled: bool) -> None:
        if enabled == self._enabled[side]:
            return
        group = self.world.getConstraintSolver().getCollisionGroup()
        if enabled:
            group.addShapeFrame(self._feet[side])
        else:
            group.removeShapeFrame(self._feet[side])
        self._enabled[side] = enabled


def robot_sim(model: PlanarModel, mujoco: MujocoSettings, engine: EngineSettings | None = None) -> RobotSim:
    """The robot's simulation: on MuJoCo with the run's ``mujoco`` settings, or on ``engine``'s."""
    if engine is None:
        return MujocoRobotSim(model.robot, mujoco)
    if isinstance(engine, DrakeSettings):
        return DrakeRobotSim(model, engine)
    if isinstance(engine, DartSettings):
        return DartRobotSim(model, engine)
    raise ValueError(f"robot_sim: no described-robot build for {type(engine).__name__}")
