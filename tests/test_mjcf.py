"""Tests of the MJCF model of the biped (``mjcf/biped3.xml`` and ``hzd_mj.mjcf``).

Oracles: the XML file itself (parsed with xml.etree, loaded by MuJoCo on its own), the point-mass
description of BipedParams (masses, lengths, gravity) read back from MuJoCo's compiled model and
its own forward kinematics, MuJoCo's documented contact-mixing rule (modeling.rst, "solmixing")
and its documented steady-penetration formula (modeling.rst, solref), checked on a one-sphere
model built here from scratch.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hzd_mj.engine.mujoco import coordinates, mjcf
from hzd_mj.engine.contact import model_check
from hzd_mj.engine.settings import PRESETS
from hzd_mj.model.params import BipedParams

XML = Path(__file__).resolve().parent.parent / "mjcf" / "biped3.xml"
DEFAULT = BipedParams()
OTHER = BipedParams(r=0.9, l=0.4, m=4.0, Mh=12.0, Mt=8.0, g=9.7)
ALL_PARAMS = [DEFAULT, OTHER]
PARAM_IDS = ["default", "other"]
VALIDATION = PRESETS["validation"]

# Compiled masses and positions are the numbers written, up to float32-free double rounding.
TOL_EXACT = 1e-12
# The explicit inertia of each point mass (mjcf.POINT_INERTIA = 1e-8) must stay negligible.
MAX_POINT_INERTIA = 1e-7
# Mass matrix, bias and foot Jacobian against the analytic model: rounding plus the 1e-8
# point inertias (relative 1e-8 of a leg's inertia about the hip), far below this.
TOL_CONSISTENCY = 1e-6
# A 5 % torso-mass mismatch (10 vs 10.5 kg) changes De entries by ~3 %: well above this.
MISMATCH_DETECTED = 1e-3
# Documented rest penetration: the settled sphere matches it to ~1e-8 relative; 2 % leaves room
# for solver tolerance and the slow overdamped mode (time constant ~0.1 s, 20 of them in 2 s).
TOL_PENETRATION_REL = 0.02
SETTLE_S = 2.0
DROP_HEIGHT = 1e-3  # [m] sphere bottom above the plane at release
STAND_S = 0.5  # [s] standing still from the keyframe

TOP_ORDER = ["compiler", "option", "visual", "default", "asset", "worldbody", "actuator", "sensor", "keyframe"]
NAMED_TAGS = ("body", "joint", "geom", "site", "motor", "camera", "light", "key")


# ---------------------------------------------------------------------------------------
# the file itself


def test_shipped_xml_loads_on_its_own():
    model = mujoco.MjModel.from_xml_path(str(XML))
    assert model.nq == 5 and model.nv == 5 and model.nu == 2
    assert model.nkey == 1
    assert mjcf.mjcf_path().resolve() == XML


def test_every_element_is_named():
    model = mujoco.MjModel.from_xml_path(str(XML))
    groups = {
        "body": (model.nbody, model.body, 1),  # body 0 is MuJoCo's world
        "joint": (model.njnt, model.joint, 0),
        "geom": (model.ngeom, model.geom, 0),
        "site": (model.nsite, model.site, 0),
        "actuator": (model.nu, model.actuator, 0),
        "camera": (model.ncam, model.camera, 0),
        "light": (model.nlight, model.light, 0),
        "key": (model.nkey, model.key, 0),
    }
    for kind, (count, accessor, first) in groups.items():
        assert count > first, f"no {kind} in the model"
        for i in range(first, count):
            assert accessor(i).name, f"{kind} {i} has no name"
    # and in the file (outside <default>, whose elements are templates, not model elements)
    root = ET.parse(XML).getroot()
    sections = [child for child in root if child.tag != "default"]
    for tag in NAMED_TAGS:
        elements = [e for section in sections for e in section.iter(tag)]
        assert elements, f"no <{tag}> in {XML.name}"
        for element in elements:
            assert element.get("name"), f"unnamed <{tag}> {element.attrib}"


def test_top_level_element_order():
    root = ET.parse(XML).getroot()  # the default parser drops comments
    tags = [child.tag for child in root]
    assert len(tags) == len(set(tags)), f"repeated top-level sections: {tags}"
    required = [t for t in TOP_ORDER if t != "visual"]
    assert [t for t in tags if t != "visual"] == required
    assert [t for t in TOP_ORDER if t in tags] == tags  # visual, when present, sits after option


# ---------------------------------------------------------------------------------------
# masses and lengths


def _posed(model: mujoco.MjModel, qpos=None) -> mujoco.MjData:
    data = mujoco.MjData(model)
    if qpos is not None:
        data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return data


def _check_against_params(model: mujoco.MjModel, p: BipedParams, rho: float) -> None:
    masses = {"hip": p.Mh, "torso": p.Mt, "leg_a": p.m, "leg_b": p.m}
    for name, mass in masses.items():
        assert model.body(name).mass[0] == pytest.approx(mass, abs=TOL_EXACT), name
        assert np.all(model.body(name).inertia <= MAX_POINT_INERTIA), name
    assert model.body_mass.sum() == pytest.approx(p.total_mass, abs=TOL_EXACT)  # visuals are massless
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -p.g], atol=TOL_EXACT)
    # upright (qpos = 0): torso mass l above the hip, leg masses r/2 below, leg ends r below,
    # foot spheres centred r - rho below, so their lowest points are on the ground (z = 0)
    data = _posed(model)
    hip = data.body("hip").xpos.copy()
    assert hip[2] == pytest.approx(p.r, abs=TOL_EXACT)
    np.testing.assert_allclose(data.body("torso").xipos - hip, [0, 0, p.l], atol=TOL_EXACT)
    for leg in mjcf.LEGS:
        np.testing.assert_allclose(data.body(f"leg_{leg}").xipos - hip, [0, 0, -p.r / 2], atol=TOL_EXACT)
        np.testing.assert_allclose(data.site(f"foot_{leg}_tip").xpos - hip, [0, 0, -p.r], atol=TOL_EXACT)
        foot = model.geom(f"foot_{leg}")
        assert foot.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert foot.size[0] == pytest.approx(rho, abs=TOL_EXACT)
        np.testing.assert_allclose(data.geom(f"foot_{leg}").xpos - hip, [0, 0, -(p.r - rho)], atol=TOL_EXACT)
        assert data.geom(f"foot_{leg}").xpos[2] - rho == pytest.approx(0.0, abs=TOL_EXACT)
    # any posture: the distances along each leg and the torso do not change
    rng = np.random.default_rng(0)
    for _ in range(5):
        data = _posed(model, rng.uniform(-1.0, 1.0, size=model.nq))
        hip = data.body("hip").xpos
        assert np.linalg.norm(data.body("torso").xipos - hip) == pytest.approx(p.l, abs=TOL_EXACT)
        for leg in mjcf.LEGS:
            assert np.linalg.norm(data.body(f"leg_{leg}").xipos - hip) == pytest.approx(p.r / 2, abs=TOL_EXACT)
            assert np.linalg.norm(data.site(f"foot_{leg}_tip").xpos - hip) == pytest.approx(p.r, abs=TOL_EXACT)
            assert np.linalg.norm(data.geom(f"foot_{leg}").xpos - hip) == pytest.approx(p.r - rho, abs=TOL_EXACT)


def test_shipped_xml_has_the_default_params():
    _check_against_params(mujoco.MjModel.from_xml_path(str(XML)), DEFAULT, VALIDATION.foot_radius)


@pytest.mark.parametrize("p", ALL_PARAMS, ids=PARAM_IDS)
def test_built_model_has_the_params(p):
    _check_against_params(mjcf.build_model(p, VALIDATION), p, VALIDATION.foot_radius)


def test_built_model_equals_file_for_defaults():
    raw = mujoco.MjModel.from_xml_path(str(XML))
    built = mjcf.build_model(DEFAULT, VALIDATION)
    for field in (
        "body_mass", "body_pos", "body_quat", "body_ipos", "body_inertia",
        "jnt_type", "jnt_axis", "jnt_pos",
        "geom_type", "geom_size", "geom_pos", "geom_contype", "geom_conaffinity",
        "geom_solref", "geom_solimp", "geom_friction",
        "site_pos", "actuator_gear", "key_qpos", "key_qvel",
    ):
        np.testing.assert_allclose(getattr(built, field), getattr(raw, field), atol=TOL_EXACT, err_msg=field)
    np.testing.assert_allclose(built.opt.gravity, raw.opt.gravity, atol=TOL_EXACT)
    assert built.opt.timestep == raw.opt.timestep
    assert built.opt.integrator == raw.opt.integrator and built.opt.cone == raw.opt.cone


# ---------------------------------------------------------------------------------------
# stepping and contact


def test_standing_from_keyframe_raises_no_warning_and_rests_on_both_feet():
    """Upright on both feet with zero torque (an exact, symmetric equilibrium) for 0.5 s."""
    model = mjcf.build_model(DEFAULT, VALIDATION)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("post_impact").id)
    data.ctrl[:] = 0.0
    mujoco.mj_step(model, data, int(round(STAND_S / model.opt.timestep)))
    mujoco.mj_forward(model, data)
    assert [int(data.warning[i].number) for i in range(len(data.warning))] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    feet = {model.geom("foot_a").id, model.geom("foot_b").id}
    touching = {g for i in range(data.ncon) for g in (data.contact[i].geom1, data.contact[i].geom2)} & feet
    assert touching == feet
    # still standing: the hip has sunk no more than the contact's own compliance (~10 um)
    assert abs(data.qpos[model.joint("root_z").qposadr[0]]) < 1e-4
    assert abs(data.qpos[model.joint("root_pitch").qposadr[0]]) < 1e-6


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_effective_contact_is_the_settings(preset):
    settings = PRESETS[preset]
    eff = mjcf.effective_contact(mjcf.build_model(DEFAULT, settings))
    np.testing.assert_allclose(eff["solref"], settings.solref, rtol=TOL_EXACT)
    np.testing.assert_allclose(eff["solimp"], settings.solimp, rtol=TOL_EXACT)
    assert eff["friction"] == pytest.approx(settings.friction, rel=TOL_EXACT)
    assert eff["condim"] == 3


def test_foot_only_solref_is_mixed_with_the_floor():
    """Why hzd_mj writes solref/solimp on both geoms: MuJoCo averages the pair (equal priority)."""
    foot_ref, foot_imp = np.array([0.02, 1.0]), np.array([0.9, 0.95, 0.001, 0.5, 2.0])
    spec = mjcf.build_spec(DEFAULT, VALIDATION)
    spec.geom("foot_a").solref = list(foot_ref)
    spec.geom("foot_a").solimp = list(foot_imp)
    eff = mjcf.effective_contact(spec.compile())
    floor_ref, floor_imp = np.array(VALIDATION.solref), np.array(VALIDATION.solimp)
    got_ref, got_imp = np.array(eff["solref"]), np.array(eff["solimp"])
    lo, hi = np.minimum(foot_ref, floor_ref), np.maximum(foot_ref, floor_ref)
    assert np.all((got_ref > lo) & (got_ref < hi)), got_ref
    # documented rule: weights solmix_i / (solmix_1 + solmix_2), both solmix 1 here
    np.testing.assert_allclose(got_ref, 0.5 * (foot_ref + floor_ref), rtol=TOL_EXACT)
    changed = foot_imp != floor_imp
    np.testing.assert_allclose(got_imp, 0.5 * (foot_imp + floor_imp), rtol=TOL_EXACT)
    assert np.all(got_imp[changed] != floor_imp[changed])


# ---------------------------------------------------------------------------------------
# the twin's model checks and coordinate maps


@pytest.mark.parametrize("p", ALL_PARAMS, ids=PARAM_IDS)
def test_model_consistency_with_analytic_dynamics(p):
    err = model_check.model_consistency(mjcf.build_model(p, VALIDATION), p)
    assert err["samples"] > 0
    for key in ("mass_matrix", "bias", "foot_jacobian"):
        assert err[key] < TOL_CONSISTENCY, (key, err[key])


def test_model_consistency_detects_a_wrong_torso_mass():
    err = model_check.model_consistency(mjcf.build_model(DEFAULT, VALIDATION), BipedParams(Mt=10.5))
    assert err["mass_matrix"] > MISMATCH_DETECTED


def _random_seed_state(rng):
    q = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-1.2, 1.2), math.pi + rng.uniform(-0.8, 0.8)])
    return q, rng.normal(size=3)


@pytest.mark.parametrize("p", ALL_PARAMS, ids=PARAM_IDS)
def test_seed_state_inverts_mujoco_state(p):
    model = mjcf.build_model(p, VALIDATION)
    idx = mjcf.Indices.of(model)
    rng = np.random.default_rng(1)
    for i in range(20):
        stance = i % 2
        q, dq = _random_seed_state(rng)
        qpos, qvel = coordinates.mujoco_state(q, dq, stance, rng.normal(size=2), idx, p, rng.normal(size=2), model.nq)
        q2, dq2 = coordinates.seed_state(qpos, qvel, idx, stance)
        np.testing.assert_allclose(q2, q, atol=TOL_EXACT)
        np.testing.assert_allclose(dq2, dq, atol=TOL_EXACT)


@pytest.mark.parametrize("p", ALL_PARAMS, ids=PARAM_IDS)
def test_mujoco_state_inverts_seed_state_with_mujocos_own_foot(p):
    """Random MuJoCo state -> seed state -> MuJoCo state, with the stance foot's position and
    velocity taken from MuJoCo's site kinematics (not from the twin's formulas)."""
    model = mjcf.build_model(p, VALIDATION)
    idx = mjcf.Indices.of(model)
    data = mujoco.MjData(model)
    jacp = np.zeros((3, model.nv))
    rng = np.random.default_rng(2)
    for i in range(20):
        stance = i % 2
        data.qpos[:] = rng.uniform(-1.0, 1.0, size=model.nq)
        data.qvel[:] = rng.normal(size=model.nv)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        site = idx.foot_site[stance]
        foot = data.site_xpos[site][[0, 2]].copy()
        mujoco.mj_jacSite(model, data, jacp, None, site)
        vfoot = (jacp @ data.qvel)[[0, 2]]
        q, dq = coordinates.seed_state(data.qpos, data.qvel, idx, stance)
        qpos, qvel = coordinates.mujoco_state(q, dq, stance, foot, idx, p, vfoot, model.nq)
        np.testing.assert_allclose(qpos, data.qpos, atol=1e-12)
        np.testing.assert_allclose(qvel, data.qvel, atol=1e-12)


@pytest.mark.parametrize("p", ALL_PARAMS, ids=PARAM_IDS)
def test_stance_foot_lands_on_mujocos_site(p):
    model = mjcf.build_model(p, VALIDATION)
    idx = mjcf.Indices.of(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for i in range(20):
        stance = i % 2
        q, dq = _random_seed_state(rng)
        foot = rng.normal(size=2)
        data.qpos[:], data.qvel[:] = coordinates.mujoco_state(q, dq, stance, foot, idx, p, (0.0, 0.0), model.nq)
        mujoco.mj_kinematics(model, data)
        tip = data.site(f"foot_{mjcf.LEGS[stance]}_tip").xpos
        np.testing.assert_allclose(tip, [foot[0], 0.0, foot[1]], atol=1e-12)
        # the seed's angles: stance leg at q1 from the vertical, swing leg at q1 + q2
        hip = data.body("hip").xpos
        swing_tip = data.site(f"foot_{mjcf.LEGS[1 - stance]}_tip").xpos
        np.testing.assert_allclose(hip - tip, p.r * np.array([-math.sin(q[0]), 0, math.cos(q[0])]), atol=1e-12)
        a = q[0] + q[1]
        np.testing.assert_allclose(swing_tip - hip, p.r * np.array([math.sin(a), 0, -math.cos(a)]), atol=1e-12)


# ---------------------------------------------------------------------------------------
# MuJoCo's documented steady penetration


def _dropped_sphere(solref, solimp, timestep, radius=0.01, mass=1.0, g=9.81) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.tolerance = 1e-10
    spec.option.gravity = [0.0, 0.0, -g]
    contact = dict(solref=list(solref), solimp=list(solimp), condim=1)  # a single normal row
    spec.worldbody.add_geom(name="plane", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1], **contact)
    body = spec.worldbody.add_body(name="ball", pos=[0, 0, radius + DROP_HEIGHT])
    body.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    body.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], mass=mass, **contact)
    return spec.compile()


def test_dropped_sphere_rests_at_documented_penetration():
    """modeling.rst: with constant impedance d = d0 = dwidth, r = a_u (1 - d) timeconst^2 dampratio^2."""
    timeconst, dampratio, d, g = 0.002, 5.0, 0.99, 9.81
    model = _dropped_sphere((timeconst, dampratio), (d, d, 0.001, 0.5, 2.0), 5e-5, g=g)
    assert model.body("ball").mass[0] == pytest.approx(1.0)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0  # released 1 mm above the plane
    mujoco.mj_step(model, data, int(round(SETTLE_S / model.opt.timestep)))
    mujoco.mj_forward(model, data)
    assert data.ncon == 1
    expected = g * (1 - d) * timeconst**2 * dampratio**2  # a_u = g: a free sphere's unforced acceleration
    assert -data.contact[0].dist == pytest.approx(expected, rel=TOL_PENETRATION_REL)
    assert abs(data.qvel[0]) < 1e-6
    assert not np.any(data.warning.number)
