"""Tests of hzd_mj.contact_theory against its closed forms and against MuJoCo itself.

Oracles: the critically damped oscillator's exit speed exp(-2) (closed form); MuJoCo's own
contact on a single sphere thrown at a plane without gravity (condim 1, constant impedance),
which must leave at restitution(dampratio) times its approach speed; and the overdamped
oscillator's slow root.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hzd_mj.engine.mujoco import contact_theory
from hzd_mj.engine.settings import settings_from

# MuJoCo against the linear law: implicit integration at timestep/timeconst = 1/100 and the
# constant impedance d = 0.99 make their rebound speeds differ by 0.08-0.5 % relative (measured)
TOL_RESTITUTION_REL = 0.02


def test_critical_damping_exits_at_exp_minus_two():
    assert contact_theory.restitution(1.0) == pytest.approx(math.exp(-2.0), rel=1e-8)


def test_restitution_falls_with_damping():
    values = [contact_theory.restitution(z) for z in (0.1, 0.5, 1.0, 2.0, 5.0, 20.0)]
    assert all(a > b for a, b in zip(values, values[1:]))
    assert values[0] > 0.7 and values[-1] < 1e-3


def _thrown_sphere(timeconst, dampratio, v0=2.0, timestep=1e-5):
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    contact = dict(solref=[timeconst, dampratio], solimp=[0.99, 0.99, 0.001, 0.5, 2.0], condim=1)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1], **contact)
    body = spec.worldbody.add_body(pos=[0, 0, 0.01 + 1e-4])
    body.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=1.0, **contact)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qvel[0] = -v0
    n = int(round((50 * timeconst * (1 + dampratio**2) + 1e-3) / timestep))
    for _ in range(n):
        mujoco.mj_step(model, data)
        if data.qpos[0] > 1e-3 and data.qvel[0] > 0:  # well clear of the plane, flying away
            break
    return data.qvel[0] / v0


@pytest.mark.parametrize("dampratio", [0.5, 1.0, 2.0, 4.0])
def test_mujoco_rebound_follows_the_linear_soft_contact(dampratio):
    measured = _thrown_sphere(1e-3, dampratio)
    assert measured == pytest.approx(contact_theory.restitution(dampratio), rel=TOL_RESTITUTION_REL)


def test_recovery_time_is_the_slow_root():
    s = settings_from("validation")  # (0.001, 10)
    tau, zeta = s.solref
    w = 1 / (tau * zeta)
    roots = np.roots([1.0, 2 * zeta * w, w * w])
    assert contact_theory.recovery_time(s) == pytest.approx(1 / np.min(np.abs(roots)), rel=1e-10)
    assert contact_theory.recovery_time(s) == pytest.approx(2 * zeta**2 * tau, rel=0.01)
    assert contact_theory.recovery_time(settings_from("mujoco_default")) is None  # critically damped


def test_steady_penetration_forms():
    s = settings_from("validation")
    assert contact_theory.steady_penetration(s, 9.81) == pytest.approx(0.01 * 9.81 * 1e-6 * 100)
    direct = settings_from("validation", solref=(-1e5, -600.0))
    assert contact_theory.steady_penetration(direct, 9.81) == pytest.approx(0.01 * 9.81 / 1e5)
    assert contact_theory.steady_penetration(settings_from("mujoco_default"), 9.81) is None  # d varies


@pytest.mark.parametrize("condim", [1, 3])
@pytest.mark.parametrize("cone", [mujoco.mjtCone.mjCONE_PYRAMIDAL, mujoco.mjtCone.mjCONE_ELLIPTIC])
@pytest.mark.parametrize("solref", [(0.001, 10.0), (-1e5, -600.0)])
def test_a_resting_sphere_sinks_as_the_formula_says(condim, cone, solref):
    """One free sphere resting on a plane, under gravity: the steady penetration is
    (1 - d) g / stiffness for either solref form, whatever the condim and the cone."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 2.5e-5
    spec.option.tolerance = 1e-10
    spec.option.cone = cone
    contact = dict(solref=list(solref), solimp=[0.99, 0.99, 0.001, 0.5, 2.0], condim=condim)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1], **contact)
    body = spec.worldbody.add_body(pos=[0, 0, 0.01 + 1e-4])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=1.0, **contact)
    model = spec.compile()
    data = mujoco.MjData(model)
    settings = settings_from("validation", solref=solref)
    settle = 0.3 + 12 * (contact_theory.recovery_time(settings) or 0.0)  # the slow mode decays to 1e-5
    mujoco.mj_step(model, data, int(round(settle / model.opt.timestep)))
    mujoco.mj_forward(model, data)
    assert data.ncon == 1
    expected = contact_theory.steady_penetration(settings, 9.81)
    assert -data.contact[0].dist == pytest.approx(expected, rel=1e-3)
