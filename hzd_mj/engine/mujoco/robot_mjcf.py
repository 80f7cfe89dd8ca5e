"""The MJCF of any planar biped, written from its description (``model.robot.Robot``), and the
map between MuJoCo's coordinates and the robot's.

The model follows mjcf/biped3.xml's conventions (docs/architecture.md; ``engine.mujoco.mjcf``):
a planar root (``root_x``, ``root_z`` slides and the ``root_pitch`` hinge) on the root link's
proximal point, every hinge about -y (anticlockwise as the camera sees it), the validation
preset's contact on floor and feet alike (default class ``collision``), the floor frictionless
with condim 1 and the feet carrying friction and condim 3, a sphere foot whose lowest point is
the analytic foot point when its link is vertical, a site ``<foot>_tip`` at that point, a motor
``<joint>_motor`` on every actuated joint, a net-force contact sensor per foot.

The rest pose (qpos = 0) has the root link upright and every other link hanging straight down,
standing on both feet: a link's MuJoCo hinge angle is ``theta_link - theta_parent - (rest_link -
rest_parent)`` and ``root_pitch = theta_root - rest_root``, with ``rest`` pi for the root and 0
for every other link (``model.robot``'s angle convention). A joint's armature is MuJoCo's joint
``armature`` (MuJoCo adds it to the joint's diagonal of M: the description's approximation).
Torque limits and joint ranges are not written as MuJoCo limits: the walk applies the law's
torques as they are, and a run checks them against the description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from ...model.planar import PlanarModel, model_of
from ...model.robot import Robot
from ..settings import MujocoSettings

__all__ = ["POINT_INERTIA", "RobotIndex", "VALIDATION_SOLREF", "VALIDATION_TIMESTEP", "mujoco_state", "rest_angles", "robot_state",
           "robot_xml", "with_foot_radius"]

POINT_INERTIA = 1e-8
"""Rotational inertia [kg m^2] written for a body whose description has none (a point mass, or
a link with zero inertia): MuJoCo needs positive inertia; the analytic model has exactly 0."""

_HEADER = """<!--
  {name}, for MuJoCo: written by hzd_mj.engine.mujoco.robot_mjcf from robots/{name}.json
  (python -m hzd_mj.engine.mujoco.robot_mjcf {name} writes it again; tests/test_robot_mjcf.py
  checks that this file is what the generator writes, and that its mass matrix and bias forces
  are the analytic model's). Do not edit by hand: edit the description.

  Rest pose (qpos = 0): {root} upright, every other link hanging straight down, both feet on the
  floor. Hinge angles are relative to that pose, every hinge about -y (anticlockwise as the
  camera sees it). Contact: solref {solref} on floor and feet alike, timestep {timestep} s (the
  validation preset's unless asked otherwise), the floor frictionless with condim 1, the feet
  carrying friction 1 and condim 3 (MuJoCo takes the larger of the two).
-->
"""


def with_foot_radius(robot: Robot, radius: float) -> Robot:
    """The robot with both feet's spheres of ``radius`` [m] (the foot points stay where they are)."""
    import dataclasses

    feet = tuple(dataclasses.replace(f, radius=radius) for f in robot.feet)
    return dataclasses.replace(robot, feet=(feet[0], feet[1]))


def rest_angles(robot: Robot) -> np.ndarray:
    """Each link's absolute angle at MuJoCo's rest pose [rad]: pi for the root, 0 otherwise."""
    return np.array([math.pi if k.parent is None else 0.0 for k in robot.links])


def _down(rest: float) -> float:
    """The z component of a link's axis at rest: -1 hanging, +1 upright."""
    return -1.0 if rest == 0.0 else 1.0


def _fmt(v: float) -> str:
    return f"{v:.12g}"


def _vec(*v: float) -> str:
    return " ".join(_fmt(x) for x in v)


VALIDATION_TIMESTEP = 2.5e-5
"""The validation preset's physics timestep [s] (``engine.settings.MujocoSettings``)."""
VALIDATION_SOLREF = (0.001, 10.0)
"""Its solref: a 1 ms time constant, damping ratio 10."""


def robot_xml(robot: Robot, timestep: float = VALIDATION_TIMESTEP, solref: tuple[float, float] = VALIDATION_SOLREF,
              settings: MujocoSettings | None = None) -> str:
    """The MJCF text of ``robot`` (for MuJoCo 4): the validation preset's contact and timestep,
    or the ``timestep`` [s] and ``solref`` (time constant [s], damping ratio) given (the feet's
    radius is the description's: ``with_foot_radius`` for another); with ``settings`` (a gait
    file's ``mujoco`` section), its timestep, integrator, cone, impratio, solref, solimp, the feet's
    friction and radius instead."""
    opt = settings if settings is not None else MujocoSettings(timestep=timestep, solref=solref, foot_radius=robot.feet[0].radius)
    if settings is not None:
        robot = with_foot_radius(robot, settings.foot_radius)
    timestep, solref = opt.timestep, opt.solref
    model = model_of(robot)
    rest = rest_angles(robot)
    names = robot.link_names
    # the root's height at rest, standing on its stance foot
    q_rest = robot.angle_matrix()[0] @ rest + robot.angle_matrix()[1]
    root_height = float(model.point(q_rest, f"{names[0]}_proximal")[1])
    sides = {a: "side_a" for a, _ in robot.symmetry} | {b: "side_b" for _, b in robot.symmetry}
    feet_of = {f.link: f for f in robot.feet}
    radius = robot.feet[0].radius
    out = [_HEADER.format(name=robot.name, root=names[0], timestep=_fmt(timestep), solref=_vec(*solref)),
           f'<mujoco model={quoteattr(robot.name)}>',
           '  <compiler angle="radian" autolimits="true"/>',
           '',
           f'  <option timestep="{_fmt(timestep)}" integrator="{opt.integrator}" cone="{opt.cone}" impratio="{_fmt(opt.impratio)}" tolerance="1e-10" '
           f'iterations="200" gravity="0 0 {_fmt(-robot.gravity)}">',
           '    <flag energy="enable"/>',
           '  </option>',
           '',
           '  <visual>',
           '    <global offwidth="1280" offheight="720"/>',
           '    <quality shadowsize="2048"/>',
           '  </visual>',
           '',
           '  <default>',
           '    <default class="visual">',
           '      <geom contype="0" conaffinity="0" group="1" mass="0" density="0"/>',
           '    </default>',
           '    <default class="collision">',
           f'      <geom condim="3" group="3" solref="{_vec(*solref)}" solimp="{_vec(*opt.solimp)}" margin="0"/>',
           '      <default class="floor">',
           '        <geom contype="1" conaffinity="2" condim="1" friction="0 0.005 0.0001"/>',
           '      </default>',
           '      <default class="foot">',
           f'        <geom type="sphere" contype="2" conaffinity="1" friction="{_fmt(opt.friction)} 0.005 0.0001" size="{_fmt(radius)}"/>',
           '      </default>',
           '    </default>',
           '    <joint damping="0" armature="0" frictionloss="0"/>',
           '    <motor ctrllimited="false"/>',
           '  </default>',
           '',
           '  <asset>',
           '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.85 0.95" rgb2="0.35 0.45 0.6" width="256" height="256"/>',
           '    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.70 0.73" width="512" height="512"/>',
           '    <material name="grid" texture="grid" texrepeat="2 2" texuniform="true" reflectance="0"/>',
           '    <material name="side_a" rgba="0.85 0.35 0.25 1"/>',
           '    <material name="side_b" rgba="0.25 0.45 0.85 1"/>',
           '    <material name="body" rgba="0.3 0.3 0.3 1"/>',
           '  </asset>',
           '',
           '  <worldbody>',
           '    <light name="sun" pos="0 -3 5" dir="0 0.5 -1" directional="true"/>',
           '    <geom name="floor" class="floor" type="plane" size="0 0 0.05" material="grid" group="0"/>']
    children: dict[str | None, list[int]] = {}
    for i, k in enumerate(robot.links):
        children.setdefault(k.parent, []).append(i)

    def body(i: int, indent: str) -> None:
        k = robot.links[i]
        z = _down(rest[i])
        material = sides.get(k.name, "body")
        if k.parent is None:
            out.append(f'{indent}<body name={quoteattr(k.name)} pos="0 0 {_fmt(root_height)}">')
            out.extend(f'{indent}  <joint name="{j}" type="{t}" axis="{a}"/>' for j, t, a in
                       (("root_x", "slide", "1 0 0"), ("root_z", "slide", "0 0 1"), ("root_pitch", "hinge", "0 -1 0")))
            out.append(f'{indent}  <camera name="track" mode="trackcom" pos="0 -3.5 0.1" xyaxes="1 0 0 0 0 1"/>')
        else:
            parent = robot.link(k.parent)
            pz = _down(rest[names.index(parent.name)]) * k.attach
            out.append(f'{indent}<body name={quoteattr(k.name)} pos="0 0 {_fmt(pz)}">')
            assert k.joint is not None
            arm = f' armature="{_fmt(k.joint.armature)}"' if k.joint.armature else ""
            out.append(f'{indent}  <joint name={quoteattr(k.joint.name)} type="hinge" axis="0 -1 0"{arm}/>')
        inertia = k.inertia if k.inertia > 0 else POINT_INERTIA
        if k.mass > 0:
            out.append(f'{indent}  <inertial pos="0 0 {_fmt(z * k.com)}" mass="{_fmt(k.mass)}" diaginertia="{_vec(inertia, inertia, inertia)}"/>')
        tip = k.length
        foot = feet_of.get(k.name)
        end = z * (foot.at - foot.radius) if foot is not None and foot.at == tip else z * tip
        out.append(f'{indent}  <geom name="{k.name}_link" class="visual" type="capsule" fromto="0 0 0 0 0 {_fmt(end)}" size="0.02" '
                   f'material="{material}"/>')
        for p in k.points:
            out.append(f'{indent}  <body name={quoteattr(p.name)} pos="0 0 {_fmt(z * p.at)}">')
            if p.mass > 0:
                out.append(f'{indent}    <inertial pos="0 0 0" mass="{_fmt(p.mass)}" diaginertia="{_vec(*[POINT_INERTIA] * 3)}"/>')
            out.append(f'{indent}    <geom name="{p.name}_visual" class="visual" type="sphere" size="0.05" material="body"/>')
            out.append(f'{indent}  </body>')
        if foot is not None:
            out.append(f'{indent}  <geom name={quoteattr(foot.name)} class="foot" pos="0 0 {_fmt(z * (foot.at - foot.radius))}" '
                       f'material="{material}"/>')
            out.append(f'{indent}  <site name="{foot.name}_tip" pos="0 0 {_fmt(z * foot.at)}" size="0.005"/>')
        for c in children.get(k.name, []):
            body(c, indent + "  ")
        out.append(f"{indent}</body>")

    body(0, "    ")
    out += ['  </worldbody>', '', '  <actuator>']
    out += [f'    <motor name="{j.name}_motor" joint={quoteattr(j.name)} gear="1"/>' for j in robot.actuated]
    out += ['  </actuator>', '', '  <sensor>']
    out += [f'    <contact name="grf_{f.name}" geom1="floor" geom2={quoteattr(f.name)} data="found force" reduce="netforce"/>'
            for f in robot.feet]
    nq = 3 + len(robot.links) - 1
    out += ['  </sensor>', '', '  <keyframe>', f'    <key name="rest" qpos="{_vec(*[0.0] * nq)}" qvel="{_vec(*[0.0] * nq)}"/>',
            '  </keyframe>', '</mujoco>', '']
    return "\n".join(out)


@dataclass(frozen=True)
class RobotIndex:
    """The map between MuJoCo's coordinates of ``robot_xml``'s model and the robot's (q, the
    stance foot's position). Its vectors are in the description's order, ``(root_x, root_z,
    root_pitch, each non-root link's joint in link order)``; ``names`` gives them, and
    ``addresses`` where a compiled model keeps them (MuJoCo orders joints by the body tree)."""

    robot: Robot
    root_height: float
    """World z of the root's proximal point at qpos = 0 [m]."""
    K: np.ndarray
    """(n, n) MuJoCo's angles (pitch, joints) -> the physical links' absolute angles."""
    rest: np.ndarray
    """Each link's absolute angle at MuJoCo's rest pose (``rest_angles``), read-only."""
    permutations: tuple[np.ndarray, np.ndarray]
    """``roles(0)`` and ``roles(1)``, computed once (read-only)."""

    @property
    def names(self) -> tuple[str, ...]:
        """MuJoCo's joints in this map's order."""
        return ("root_x", "root_z", "root_pitch", *(k.joint.name for k in self.robot.links if k.joint is not None))

    def addresses(self, mjmodel) -> np.ndarray:
        """Each of ``names``'s qpos (= dof: slides and hinges only) address in a compiled model."""
        return np.array([int(mjmodel.joint(j).qposadr[0]) for j in self.names])

    @staticmethod
    def of(robot: Robot) -> RobotIndex:
        model = model_of(robot)
        n = len(robot.links)
        K = np.zeros((n, n))
        for i, k in enumerate(robot.links):
            if k.parent is None:
                K[i, 0] = 1.0
            else:
                K[i] = K[robot.link_names.index(k.parent)]
                K[i, i] = 1.0  # angle i (after the pitch at 0, the joints in link order) is link i's joint
        rest = rest_angles(robot)
        c, o = robot.angle_matrix()
        root_height = float(model.point(c @ rest + o, f"{robot.link_names[0]}_proximal")[1])
        names = robot.link_names
        perms = (np.eye(n), np.eye(n)[[names.index(robot.swapped(k)) for k in names]])
        for a in (rest, *perms):
            a.flags.writeable = False
        return RobotIndex(robot, root_height, K, rest, perms)

    def roles(self, stance: int) -> np.ndarray:
        """(n, n) physical link angles -> the angles of the roles (the description's labelling)
        with side ``stance`` (0: the description's stance side, 1: the other) in stance
        (read-only: computed once by ``of``)."""
        return self.permutations[0 if stance == 0 else 1]


def robot_state(model: PlanarModel, index: RobotIndex, qpos: np.ndarray, qvel: np.ndarray, stance: int) -> tuple[np.ndarray, np.ndarray]:
    """The robot's (q, dq) of MuJoCo's (qpos, qvel) (each (n + 2,)) with side ``stance`` in stance."""
    rest = index.rest
    p = index.roles(stance)
    theta = p @ (index.K @ qpos[2:] + rest)
    return model.C @ theta + model.o, model.C @ p @ index.K @ qvel[2:]


def mujoco_state(model: PlanarModel, index: RobotIndex, q: np.ndarray, dq: np.ndarray, stance: int, foot=(0.0, 0.0),
                 foot_velocity=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's (qpos, qvel) of the robot's (q, dq) with side ``stance`` in stance and its foot at
    world ``foot`` (x, z) moving at ``foot_velocity``, and ``T = d qvel / d qe`` ((n + 2, n + 2),
    ``qe = (q, x_e, y_e)``) with which MuJoCo's M and bias map to the unpinned model's."""
    rest = index.rest
    p = index.roles(stance)  # a permutation made of swaps: its own inverse
    k_inv = np.linalg.inv(index.K)
    root_name = f"{index.robot.link_names[0]}_proximal"
    theta = p @ model.A @ (np.asarray(q, dtype=float) - model.o)
    angles = k_inv @ (theta - rest)
    jr = model.jacobian(q, root_name)
    root = np.asarray(foot, dtype=float) + model.point(q, root_name)
    vroot = np.asarray(foot_velocity, dtype=float) + jr @ dq
    n = model.n
    T = np.zeros((n + 2, n + 2))
    T[:2, :n], T[:2, n:] = jr, np.eye(2)
    T[2:, :n] = k_inv @ p @ model.A
    qpos = np.concatenate([[root[0], root[1] - index.root_height], angles])
    qvel = np.concatenate([vroot, T[2:, :n] @ dq])
    return qpos, qvel, T


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.engine.mujoco.robot_mjcf NAME``: write mjcf/NAME.xml from robots/NAME.json."""
    import sys
    from pathlib import Path

    from ...model.robot import load_robot

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m hzd_mj.engine.mujoco.robot_mjcf ROBOT", file=sys.stderr)
        return 2
    robot = load_robot(argv[0])
    path = Path(__file__).resolve().parents[3] / "mjcf" / f"{robot.name}.xml"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(robot_xml(robot), encoding="utf-8")
    tmp.replace(path)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
