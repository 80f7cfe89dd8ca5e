"""The biped in DART: ``ContactSim`` on dartpy's World with rigid contact as a boxed LCP.

The skeleton is built in code from the model's parameters rather than read from the MJCF:
DART 6.20's MJCF parser builds a wrong biped (it rejects ``integrator="implicitfast"``, places a
body without ``pos=`` at its inertial position, ignores ``diaginertia``, makes the plane a 1 m
box centred at z = 0). The build keeps MuJoCo's coordinates: a planar joint for the hip in the
x-z plane (translations x, z and the pitch about (0, -1, 0), offset to the hip's height r at
qpos = 0), the torso's point mass welded into the hip's body (one rigid body of two point
masses), and each leg on a hinge about (0, -1, 0) with its point mass at r/2 and a sphere of
``foot_radius`` at its end; the floor is a welded 1 m thick box with its top at z = 0. Each
body carries the MJCF's tiny point inertia (``mjcf.POINT_INERTIA``) on its diagonal, so the
mass matrix is MuJoCo's. dartpy is imported only when a DART biped is built.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...model.params import BipedParams
from ..mujoco.mjcf import POINT_INERTIA
from ..settings import DartSettings

__all__ = ["DartSim", "available", "floor", "place_shape", "version"]

INSTALL = "pip install -e '.[dart]' (dartpy 6.20)"


def available() -> str | None:
    """None when dartpy imports, else why not and the install command (one line)."""
    try:
        import dartpy  # noqa: F401
    except ImportError as err:
        return f"DART is not installed ({err}); {INSTALL}"
    return None


def version() -> str:
    """DART's version ("dartpy 6.20.0")."""
    from importlib.metadata import version as dist_version

    return f"dartpy {dist_version('dartpy')}"


def place_shape(shape_node, z: float, settings: DartSettings) -> None:
    """A collision shape ``z`` [m] along its body's z axis, with the settings' friction and restitution."""
    import dartpy as dart

    tf = dart.math.Isometry3()
    tf.set_translation([0.0, 0.0, z])
    shape_node.setRelativeTransform(tf)
    shape_node.createCollisionAspect()
    shape_node.createDynamicsAspect()
    shape_node.getDynamicsAspect().setFrictionCoeff(settings.friction)
    shape_node.getDynamicsAspect().setRestitutionCoeff(settings.restitution)


def floor(dart, settings: DartSettings):
    """The floor: a welded 1 m thick box with its top at z = 0, in a skeleton of its own."""
    ground = dart.dynamics.Skeleton("ground")
    _, body = ground.createWeldJointAndBodyNodePair(None)
    place_shape(body.createShapeNode(dart.dynamics.BoxShape([100.0, 100.0, 1.0])), -0.5, settings)
    return ground


class DartSim:
    """``ContactSim`` on DART (Dantzig boxed LCP, restitution and split impulse as set)."""

    engine = "dart"

    def __init__(self, params: BipedParams, settings: DartSettings) -> None:
        import dartpy as dart

        self.version = version()
        self.timestep = settings.timestep
        self.foot_radius = settings.foot_radius
        self._dart = dart
        world = dart.simulation.World()
        world.setGravity([0.0, 0.0, -params.g])
        world.setTimeStep(settings.timestep)
        world.getConstraintSolver().setSplitImpulseEnabled(settings.split_impulse)

        def placed(shape_node, z: float) -> None:
            place_shape(shape_node, z, settings)

        sk = dart.dynamics.Skeleton("biped")
        jp = dart.dynamics.PlanarJointProperties()
        jp.mName = "root"
        offset = dart.math.Isometry3()
        offset.set_translation([0.0, 0.0, params.r])
        jp.mT_ParentBodyToJoint = offset
        root, hip = sk.createPlanarJointAndBodyNodePair(None, jp, dart.dynamics.BodyNodeProperties())
        root.setArbitraryPlane([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # rotation about x cross z = (0, -1, 0)
        mass = params.Mh + params.Mt
        c = params.Mt * params.l / mass  # the hip's and the torso's point masses as one body
        i_yy = params.Mh * c**2 + params.Mt * (params.l - c) ** 2
        tiny = 2 * POINT_INERTIA  # the two point inertias of the MJCF's hip and torso bodies
        hip.setInertia(dart.dynamics.Inertia(mass, [0.0, 0.0, c], np.diag([i_yy + tiny, i_yy + tiny, tiny])))
        self._feet: list[Any] = []
        for leg in ("a", "b"):
            rp = dart.dynamics.RevoluteJointProperties()
            rp.mName = f"hip_{leg}"
            rp.mAxis = [0.0, -1.0, 0.0]
            _, body = sk.createRevoluteJointAndBodyNodePair(hip, rp, dart.dynamics.BodyNodeProperties())
            body.setName(f"leg_{leg}")
            body.setInertia(dart.dynamics.Inertia(params.m, [0.0, 0.0, -params.r / 2], np.eye(3) * POINT_INERTIA))
            foot = body.createShapeNode(dart.dynamics.SphereShape(settings.foot_radius))
            foot.setName(f"foot_{leg}")
            placed(foot, -(params.r - settings.foot_radius))
            self._feet.append(foot)
        world.addSkeleton(sk)
        world.addSkeleton(floor(dart, settings))
        self.world, self.skeleton = world, sk
        self._tau = np.zeros(2)
        self._enabled = [True, True]

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.world.setTime(0.0)
        self.skeleton.setPositions(np.asarray(qpos, dtype=float))
        self.skeleton.setVelocities(np.asarray(qvel, dtype=float))

    def set_torques(self, tau: np.ndarray) -> None:
        self._tau = np.asarray(tau, dtype=float).copy()

    def set_foot_enabled(self, leg: int, enabled: bool) -> None:
        if enabled == self._enabled[leg]:
            return
        group = self.world.getConstraintSolver().getCollisionGroup()  # the shapes the solver collides
        if enabled:
            group.addShapeFrame(self._feet[leg])
        else:
            group.removeShapeFrame(self._feet[leg])
        self._enabled[leg] = enabled

    def step(self) -> None:
        self.skeleton.setForces(np.concatenate([np.zeros(3), self._tau]))
        self.world.step()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.skeleton.getPositions(), dtype=float).copy(), np.asarray(self.skeleton.getVelocities(), dtype=float).copy()

    def foot_contacts(self) -> np.ndarray:
        out = np.zeros((2, 3))
        for c in self.world.getLastCollisionResult().getContacts():
            for leg, foot in enumerate(self._feet):
                names = (c.collisionObject1.getShapeFrame().getName(), c.collisionObject2.getShapeFrame().getName())
                if foot.getName() in names:
                    f = np.asarray(c.force, dtype=float)  # on object 1, in the world frame
                    sign = 1.0 if names[0] == foot.getName() else -1.0
                    out[leg, 0] += sign * f[0]
                    out[leg, 1] += sign * f[2]
                    out[leg, 2] = max(out[leg, 2], float(c.penetrationDepth))
        return out

    def dynamics(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        saved = (self.skeleton.getPositions(), self.skeleton.getVelocities())
        self.skeleton.setPositions(np.asarray(qpos, dtype=float))
        self.skeleton.setVelocities(np.asarray(qvel, dtype=float))
        out = np.asarray(self.skeleton.getMassMatrix(), dtype=float).copy(), np.asarray(self.skeleton.getCoriolisAndGravityForces(), dtype=float).copy()
        self.skeleton.setPositions(saved[0])
        self.skeleton.setVelocities(saved[1])
        return out
