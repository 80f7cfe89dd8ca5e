"""The MuJoCo model of the biped: ``mjcf/biped3.xml`` edited with ``mujoco.MjSpec``.

The XML file is written for ``BipedParams()``; ``build_model`` loads it and sets every mass,
length, contact and integration setting from a BipedParams and MujocoSettings. So one source of
truth, the gait file, gives matching analytic and MuJoCo models (checked by
``tests/test_mjcf.py`` and, in every run, by ``engine.contact.model_check.model_consistency``).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ...model.params import BipedParams
from ..settings import MujocoSettings

__all__ = [
    "PINNED_JOINTS", "build_pinned_model",
    "JOINTS", "LEGS", "POINT_INERTIA", "SOLVER_TOLERANCE", "build_model", "build_spec", "effective_contact",
    "Indices", "mjcf_path", "set_mixing_rules",
]

POINT_INERTIA = 1e-8
"""Explicit rotational inertia [kg m^2] of each point mass: MuJoCo needs positive inertia; this
is 1e-8 of a leg's inertia about the hip (m r^2 / 4 = 1.25), far below the 1e-6 consistency."""

SOLVER_TOLERANCE = 1e-10
"""Newton solver tolerance: a tighter solve than MuJoCo's 1e-8 default, so that the impact
comparison measures the contact model and not the solver's early exit."""

LEGS = ("a", "b")
JOINTS = ("root_x", "root_z", "root_pitch", "hip_a", "hip_b")


def mjcf_path() -> Path:
    """The shipped ``mjcf/biped3.xml`` (source checkout or installed data)."""
    here = Path(__file__).resolve().parents[3] / "mjcf" / "biped3.xml"  # hzd_mj/engine/mujoco/ -> the checkout
    if here.is_file():
        return here
    return Path(sys.prefix) / "share" / "hzd_mj" / "mjcf" / "biped3.xml"


_INTEGRATOR = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}
_CONE = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


def build_spec(
    params: BipedParams, settings: MujocoSettings, key_qpos: np.ndarray | None = None, key_qvel: np.ndarray | None = None
) -> mujoco.MjSpec:
    """The biped's MjSpec for these parameters and settings (and keyframe "post_impact" at
    ``key_qpos`` (nq,) [m, rad] and ``key_qvel`` (nv,) [m/s, rad/s], zeros when None)."""
    spec = mujoco.MjSpec.from_file(str(mjcf_path()))
    r, l, rho = params.r, params.l, settings.foot_radius
    tiny = [POINT_INERTIA] * 3
    spec.option.timestep = settings.timestep
    spec.option.integrator = _INTEGRATOR[settings.integrator]
    spec.option.cone = _CONE[settings.cone]
    spec.option.impratio = settings.impratio
    spec.option.gravity = [0.0, 0.0, -params.g]
    spec.option.tolerance = SOLVER_TOLERANCE
    spec.option.iterations = 200
    hip = spec.body("hip")
    hip.mass, hip.ipos, hip.inertia = params.Mh, [0, 0, 0], tiny
    hip.pos = [0, 0, r]
    torso = spec.body("torso")
    torso.pos = [0, 0, l]
    torso.mass, torso.ipos, torso.inertia = params.Mt, [0, 0, 0], tiny
    spec.geom("torso_link").fromto = [0, 0, -l, 0, 0, 0]
    for leg in LEGS:
        body = spec.body(f"leg_{leg}")
        body.mass, body.ipos, body.inertia = params.m, [0, 0, -r / 2], tiny
        spec.geom(f"leg_{leg}_link").fromto = [0, 0, 0, 0, 0, -(r - rho)]
        spec.geom(f"leg_{leg}_mass_visual").pos = [0, 0, -r / 2]
        spec.geom(f"foot_{leg}_visual").pos = [0, 0, -(r - 0.02)]
        foot = spec.geom(f"foot_{leg}")
        foot.pos, foot.size = [0, 0, -(r - rho)], [rho, 0, 0]
        foot.friction = [settings.friction, 0.005, 0.0001]
        spec.site(f"foot_{leg}_tip").pos = [0, 0, -r]
    for name in ("floor", "foot_a", "foot_b"):  # equal on both sides of a contact: mixing is a no-op
        geom = spec.geom(name)
        geom.solref = list(settings.solref)
        geom.solimp = list(settings.solimp)
        geom.priority = 0
    set_mixing_rules(spec)
    spec.geom("floor").friction = [0.0, 0.005, 0.0001]
    key = spec.key("post_impact")
    key.qpos = list(map(float, key_qpos)) if key_qpos is not None else [0.0] * 5
    key.qvel = list(map(float, key_qvel)) if key_qvel is not None else [0.0] * 5
    return spec


def set_mixing_rules(spec: mujoco.MjSpec) -> None:
    """The same contact-parameter mixing on every supported MuJoCo version, written explicitly.

    MuJoCo 4.0.1 weights the average of the two geoms' solref/solimp by per-geom ``solmix``
    (default 1: the plain average) and takes the larger friction. MuJoCo 4.1.0 removed
    ``MjsGeom.solmix`` and added the global ``option.solmix`` (``average``, the same plain
    average, or ``series``) and ``option.fricmix`` (``max``, ``geometric``, ``min``). Both
    versions get the plain average and the maximum (docs/mujoco.md, "MuJoCo versions"). With
    solref/solimp equal on the floor and the feet, every one of these rules returns them
    unchanged; the rules matter for the tests that mix unequal geoms on purpose.
    """
    if hasattr(spec.option, "solmix"):  # MuJoCo >= 4.1
        spec.option.solmix = mujoco.mjtSolMix.mjSOLMIX_AVERAGE
        spec.option.fricmix = mujoco.mjtFricMix.mjFRICMIX_MAX
    else:  # MuJoCo 4.0.x: per-geom weights
        for name in ("floor", "foot_a", "foot_b"):
            spec.geom(name).solmix = 1.0


def build_model(params: BipedParams, settings: MujocoSettings, key_qpos=None, key_qvel=None) -> mujoco.MjModel:
    """The compiled ``build_spec``: keyframe "post_impact" at ``key_qpos`` (nq,) [m, rad] and
    ``key_qvel`` (nv,) [m/s, rad/s] (zeros when None)."""
    return build_spec(params, settings, key_qpos, key_qvel).compile()


PINNED_JOINTS = ("q1", "q2", "q3")
"""Joints of the pinned chain: the seed's own coordinates."""


def build_pinned_model(params: BipedParams, settings: MujocoSettings) -> mujoco.MjModel:
    """The biped as a MuJoCo chain pinned to the world at its stance foot by a hinge, no
    contact at all: the same point masses, the seed's coordinates as its joints (q1 absolute
    stance leg, q2 swing leg and q3 torso relative to it, every hinge about -y) and motors on
    q2 and q3 that apply (u_q2, u_q3) directly (``dynamics.B``). Same timestep, integrator and
    solver as the walking model: the first rung of the ladder (``engine.experiments.ladder``), which
    measures MuJoCo's integration and the controller's zero-order hold alone."""
    r, l, m, mh, mt = params.r, params.l, params.m, params.Mh, params.Mt
    tiny = f"{POINT_INERTIA:g} {POINT_INERTIA:g} {POINT_INERTIA:g}"
    xml = f"""<mujoco model="biped3_pinned">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{settings.timestep!r}" gravity="0 0 {-params.g!r}"/>
  <worldbody>
    <body name="stance_leg">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 {r / 2!r}" mass="{m!r}" diaginertia="{tiny}"/>
      <body name="hip" pos="0 0 {r!r}">
        <inertial pos="0 0 0" mass="{mh!r}" diaginertia="{tiny}"/>
        <body name="torso">
          <joint name="q3" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 {-l!r}" mass="{mt!r}" diaginertia="{tiny}"/>
        </body>
        <body name="swing_leg">
          <joint name="q2" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 {-r / 2!r}" mass="{m!r}" diaginertia="{tiny}"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="u_q2" joint="q2" gear="1"/>
    <motor name="u_q3" joint="q3" gear="1"/>
  </actuator>
</mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.integrator = _INTEGRATOR[settings.integrator]
    spec.option.tolerance = SOLVER_TOLERANCE
    return spec.compile()


@dataclass(frozen=True)
class Indices:
    """Addresses of the named joints, geoms, sites and actuators in a compiled model."""

    qpos: tuple[int, ...]  # root_x, root_z, root_pitch, hip_a, hip_b
    dof: tuple[int, ...]
    foot_geom: tuple[int, int]  # a, b
    foot_site: tuple[int, int]
    leg_body: tuple[int, int]
    motor: tuple[int, int]  # hip_a_motor, hip_b_motor
    floor_geom: int
    hip_offset: tuple[float, float]  # world (x, z) of the hip at qpos = 0: hip = offset + (root_x, root_z)

    @staticmethod
    def of(model: mujoco.MjModel) -> "Indices":
        """The indices of a model built by ``build_model`` (looked up by name)."""
        return Indices(
            qpos=tuple(int(model.joint(j).qposadr[0]) for j in JOINTS),
            dof=tuple(int(model.joint(j).dofadr[0]) for j in JOINTS),
            foot_geom=tuple(model.geom(f"foot_{leg}").id for leg in LEGS),
            foot_site=tuple(model.site(f"foot_{leg}_tip").id for leg in LEGS),
            leg_body=tuple(model.body(f"leg_{leg}").id for leg in LEGS),
            motor=tuple(model.actuator(f"hip_{leg}_motor").id for leg in LEGS),
            floor_geom=model.geom("floor").id,
            hip_offset=(float(model.body("hip").pos[0]), float(model.body("hip").pos[2])),
        )


def effective_contact(model: mujoco.MjModel) -> dict:
    """The contact parameters MuJoCo actually uses for a foot on the floor, read from a contact.

    Puts foot a 1 mm into the floor and reads ``mjData.contact`` after ``mj_forward``, so
    solmix averaging and friction max-mixing are whatever MuJoCo really does.
    """
    data = mujoco.MjData(model)
    idx = Indices.of(model)
    data.qpos[idx.qpos[1]] = -1e-3  # hip at r - 1 mm: foot a 1 mm deep
    data.qpos[idx.qpos[4]] = 0.6  # leg b well clear
    mujoco.mj_forward(model, data)
    for i in range(data.ncon):
        c = data.contact[i]
        if idx.foot_geom[0] in (c.geom1, c.geom2):
            return {
                "solref": [float(v) for v in c.solref],
                "solimp": [float(v) for v in c.solimp],
                "friction": float(c.friction[0]),
                "condim": int(c.dim),
            }
    raise RuntimeError("effective_contact: no foot contact was generated")  # a model bug, not a user error
