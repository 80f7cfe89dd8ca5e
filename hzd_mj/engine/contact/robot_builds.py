"""A described robot in Drake and in DART, built from its description, and every engine's
mass matrix and bias forces against the analytic model (the model-consistency check, for any
robot on any engine).

* Drake parses the robot's MJCF (``robot_mjcf.robot_xml``): its MJCF parser reads the bodies,
  inertias, hinges and motors, and a joint's ``armature`` as its motor's rotor inertia (gear
  ratio 1: reflected inertia = rotor inertia, the description's armature; the build checks it).
* DART is built in code from the description (its MJCF reader builds wrong bodies:
  docs/engines.md): a planar root joint on the root link's proximal point, a revolute joint
  about -y per link, each link's mass, centre of mass and inertia (its point masses folded in
  by the parallel-axis theorem). dartpy 6.20 binds no joint armature (no ``setArmature``,
  rotor inertia or gear in ``dartpy.dynamics``), so a robot with armature is refused; its
  geometry and masses can be checked with the armature set to 0 (``without_armature``).

Each build's dynamics are in the order of ``robot_mjcf.RobotIndex.names`` (root_x, root_z,
root_pitch, then each non-root link's joint in link order) and the MJCF's rest pose, so one map
(``robot_mjcf.mujoco_state``) carries them all to the analytic model's unpinned coordinates.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from ...model.planar import PlanarModel
from ...model.robot import Robot
from ..mujoco import robot_mjcf as rm

__all__ = ["Dynamics", "consistency", "dart_dynamics", "dart_skeleton", "drake_dynamics", "drake_order", "drake_parse", "mujoco_dynamics",
           "without_armature"]

Dynamics = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""(qpos, qvel) -> (M, C dq + G), all in ``RobotIndex.names``'s order."""


def mujoco_dynamics(robot: Robot) -> Dynamics:
    """MuJoCo's (the robot's MJCF, contacts off)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(rm.robot_xml(robot))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    addr = rm.RobotIndex.of(robot).addresses(m)
    full = np.zeros((m.nv, m.nv))

    def dyn(qpos, qvel):
        d.qpos[addr], d.qvel[addr] = qpos, qvel
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        return full[np.ix_(addr, addr)].copy(), d.qfrc_bias[addr].copy()

    return dyn


def drake_parse(plant, robot: Robot, xml: str) -> None:
    """Add the robot's MJCF ``xml`` to a Drake ``plant`` (not finalized), its parser's notes on
    the elements Drake does not read silenced, and check that each motor's rotor inertia is the
    description's armature (module docstring)."""
    from pydrake.all import Parser

    log = logging.getLogger("drake")
    level = log.level
    log.setLevel(logging.ERROR)  # the parser's notes on the MJCF elements Drake does not read (sites, sensors, visuals)
    try:
        Parser(plant).AddModelsFromString(xml, "xml")
    finally:
        log.setLevel(level)
    for j in robot.joints:  # the armature arrives as each motor's rotor inertia, at gear ratio 1
        motor = plant.GetJointActuatorByName(f"{j.name}_motor") if j.actuated else None
        if motor is not None and (motor.default_rotor_inertia() != j.armature or motor.default_gear_ratio() != 1.0):
            raise RuntimeError(f"drake: {j.name}'s motor has rotor inertia {motor.default_rotor_inertia()} at gear "
                               f"{motor.default_gear_ratio()}, not the description's armature {j.armature}")


def drake_order(plant, robot: Robot) -> tuple[list[int], list[int]]:
    """Where a Drake plant keeps ``RobotIndex.names``'s positions and velocities."""
    names = rm.RobotIndex.of(robot).names
    return ([plant.GetJointByName(n).position_start() for n in names], [plant.GetJointByName(n).velocity_start() for n in names])


def drake_dynamics(robot: Robot) -> Dynamics:
    """Drake's MultibodyPlant of the robot's MJCF (module docstring)."""
    from pydrake.all import AddMultibodyPlant, DiagramBuilder, MultibodyPlantConfig

    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), DiagramBuilder())
    drake_parse(plant, robot, rm.robot_xml(robot))
    plant.Finalize()
    order, vorder = drake_order(plant, robot)
    ctx = plant.CreateDefaultContext()

    def dyn(qpos, qvel):
        q, v = np.zeros(plant.num_positions()), np.zeros(plant.num_velocities())
        q[order], v[vorder] = qpos, qvel
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        M = plant.CalcMassMatrix(ctx)
        bias = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
        return M[np.ix_(vorder, vorder)], bias[vorder]

    return dyn


def dart_skeleton(robot: Robot):
    """DART's world and skeleton of the robot, built from its description (module docstring):
    ``(world, skeleton, bodies by link name, order)``, ``order`` where the skeleton keeps
    ``RobotIndex.names``'s coordinates. Raises ``ValueError`` for a robot with armature."""
    import dartpy as dart

    if any(j.armature for j in robot.joints):
        raise ValueError(f"{robot.name}: DART (dartpy 6.20) binds no joint armature, so its reflected rotor inertia cannot be built; "
                         "use without_armature(robot) to check the rest")
    rest = rm.rest_angles(robot)
    index = rm.RobotIndex.of(robot)
    sk = dart.dynamics.Skeleton(robot.name)
    world = dart.simulation.World()
    world.setGravity([0.0, 0.0, -robot.gravity])
    bodies: dict[str, object] = {}
    for i, k in enumerate(robot.links):
        up = rest[i] != 0.0  # the axis at rest: +z upright (the root), -z hanging
        z = 1.0 if up else -1.0
        mass = k.mass + sum(p.mass for p in k.points)
        com = (k.mass * k.com + sum(p.mass * p.at for p in k.points)) / mass if mass > 0 else 0.0
        inertia = k.inertia + k.mass * (k.com - com) ** 2 + sum(p.mass * (p.at - com) ** 2 for p in k.points)
        tiny = rm.POINT_INERTIA
        if k.parent is None:
            jp = dart.dynamics.PlanarJointProperties()
            jp.mName = "root"
            offset = dart.math.Isometry3()
            offset.set_translation([0.0, 0.0, index.root_height])
            jp.mT_ParentBodyToJoint = offset
            joint, body = sk.createPlanarJointAndBodyNodePair(None, jp, dart.dynamics.BodyNodeProperties())
            joint.setArbitraryPlane([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # rotation about x cross z = (0, -1, 0)
        else:
            rp = dart.dynamics.RevoluteJointProperties()
            assert k.joint is not None
            rp.mName = k.joint.name
            rp.mAxis = [0.0, -1.0, 0.0]
            parent_up = rest[robot.link_names.index(k.parent)] != 0.0
            offset = dart.math.Isometry3()
            offset.set_translation([0.0, 0.0, k.attach if parent_up else -k.attach])
            rp.mT_ParentBodyToJoint = offset
            joint, body = sk.createRevoluteJointAndBodyNodePair(bodies[k.parent], rp, dart.dynamics.BodyNodeProperties())
        body.setName(k.name)
        i_yy = inertia if inertia > 0 else tiny  # DART needs a positive inertia where the description has none
        body.setInertia(dart.dynamics.Inertia(mass, [0.0, 0.0, z * com], np.diag([i_yy, i_yy, tiny])))
        bodies[k.name] = body
    world.addSkeleton(sk)
    names = [sk.getDof(i).getName() for i in range(sk.getNumDofs())]
    # the planar root's three coordinates first (x, z, pitch), then each link's joint in link order
    order = [0, 1, 2] + [names.index(next(n for n in names if n.startswith(j))) for j in index.names[3:]]
    return world, sk, bodies, order


def dart_dynamics(robot: Robot) -> Dynamics:
    """DART's skeleton built from the description (module docstring)."""
    _world, sk, _bodies, order = dart_skeleton(robot)

    def dyn(qpos, qvel):
        q, v = np.zeros(sk.getNumDofs()), np.zeros(sk.getNumDofs())
        q[order], v[order] = qpos, qvel
        sk.setPositions(q)
        sk.setVelocities(v)
        M = np.asarray(sk.getMassMatrix(), dtype=float)
        bias = np.asarray(sk.getCoriolisAndGravityForces(), dtype=float)
        return M[np.ix_(order, order)].copy(), bias[order].copy()

    return dyn


def without_armature(robot: Robot) -> Robot:
    """The robot with every joint's armature 0 (its name suffixed ``_no_armature``)."""
    import dataclasses

    links = tuple(dataclasses.replace(k, joint=dataclasses.replace(k.joint, armature=0.0)) if k.joint is not None else k
                  for k in robot.links)
    return dataclasses.replace(robot, name=f"{robot.name}_no_armature", links=links)


def consistency(model: PlanarModel, dynamics: Dynamics, samples: int = 20, seed: int = 0) -> dict[str, float]:
    """An engine's M and bias, mapped to the unpinned coordinates ``(q, x_e, y_e)`` by
    ``robot_mjcf.mujoco_state``'s T, against the analytic D_e and C_e dq_e + G_e over random
    states on either stance side: ``{"mass_matrix", "bias"}`` max relative errors and ``samples``."""
    index = rm.RobotIndex.of(model.robot)
    rng = np.random.default_rng(seed)
    err = {"mass_matrix": 0.0, "bias": 0.0}
    root = f"{model.robot.link_names[0]}_proximal"
    for i in range(samples):
        q, dq = rng.uniform(-math.pi, math.pi, model.n), rng.normal(size=model.n)
        qpos, qvel, T = rm.mujoco_state(model, index, q, dq, i % 2, rng.normal(size=2))
        M, bias = dynamics(qpos, qvel)
        tdot = np.zeros(model.n + 2)
        tdot[:2] = model.jacobian_dot_qdot(q, dq, root)
        de, he = model.extended_mass_matrix(q), model.extended_bias(q, dq)
        err["mass_matrix"] = max(err["mass_matrix"], float(np.max(np.abs(T.T @ M @ T - de)) / np.max(np.abs(de))))
        err["bias"] = max(err["bias"], float(np.max(np.abs(T.T @ (bias + M @ tdot) - he)) / np.max(np.abs(he))))
    return {**err, "samples": float(samples)}
