"""The MJCF written from a robot's description (hzd_mj/engine/mujoco/robot_mjcf.py).

Oracles: the analytic model (model/planar.py, itself held to Pinocchio and the closed form in
tests/test_robot.py) for MuJoCo's compiled mass matrix, bias forces and foot sites; the shipped,
hand-written mjcf/biped3.xml for the generated three-link biped; MuJoCo's own compiled masses.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from hzd_mj.engine.mujoco import robot_mjcf as rm
from hzd_mj.engine.mujoco.mjcf import mjcf_path
from hzd_mj.model import robot as rb
from hzd_mj.model.planar import model_of

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("biped3", "rabbit")
POINT_INERTIA_TOL = 1e-7
"""MuJoCo's M against the analytic D_e: the 1e-8 kg m^2 written for every body without
rotational inertia (POINT_INERTIA) is the only difference, ~1e-8 of M's scale."""


def _compiled(name):
    robot = rb.load_robot(name)
    return robot, mujoco.MjModel.from_xml_string(rm.robot_xml(robot))


def test_shipped_rabbit_mjcf_is_what_the_generator_writes():
    text = (ROOT / "mjcf" / "rabbit.xml").read_text(encoding="utf-8")
    assert text == rm.robot_xml(rb.load_robot("rabbit")), "mjcf/rabbit.xml is stale: python -m hzd_mj.engine.mujoco.robot_mjcf rabbit"


@pytest.mark.parametrize("name", ROBOTS)
def test_the_compiled_model_is_the_description(name):
    robot, m = _compiled(name)
    assert m.nq == m.nv == len(robot.links) + 2 and m.nu == len(robot.actuated)
    assert float(m.body_subtreemass[m.body(robot.link_names[0]).id]) == pytest.approx(robot.total_mass, rel=1e-14)
    for j in robot.joints:
        assert m.dof_armature[m.joint(j.name).dofadr[0]] == pytest.approx(j.armature, abs=0.0)
    # at qpos = 0 the robot stands on both feet: each foot site on the floor, each sphere's bottom too
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for f in robot.feet:
        assert d.site(f"{f.name}_tip").xpos[2] == pytest.approx(0.0, abs=1e-12)
        assert d.geom(f.name).xpos[2] - f.radius == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_mujocos_mass_matrix_and_bias_are_the_analytic_models(name):
    robot, m = _compiled(name)
    model = model_of(robot)
    index = rm.RobotIndex.of(robot)
    addr = index.addresses(m)
    d = mujoco.MjData(m)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    rng = np.random.default_rng(0)
    full = np.zeros((m.nv, m.nv))
    jac = np.zeros((3, m.nv))
    n = model.n
    for i in range(20):
        stance = i % 2
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)
        foot = rng.normal(size=2)
        qpos, qvel, T = rm.mujoco_state(model, index, q, dq, stance, foot)
        d.qpos[addr], d.qvel[addr] = qpos, qvel
        mujoco.mj_forward(m, d)
        back = rm.robot_state(model, index, d.qpos[addr], d.qvel[addr], stance)
        assert np.allclose(back[0], q, atol=1e-12) and np.allclose(back[1], dq, atol=1e-12)
        mujoco.mj_fullM(m, d, full)
        M = full[np.ix_(addr, addr)]
        de = model.extended_mass_matrix(q)
        assert np.max(np.abs(T.T @ M @ T - de)) <= POINT_INERTIA_TOL * np.max(np.abs(de))
        # qacc = T ddqe + dT dqe: the root's rows carry the root point's dJ dq
        tdot = np.zeros(n + 2)
        tdot[:2] = model.jacobian_dot_qdot(q, dq, f"{robot.link_names[0]}_proximal")
        he = T.T @ (d.qfrc_bias[addr] + M @ tdot)
        want = model.extended_bias(q, dq)
        assert np.max(np.abs(he - want)) <= POINT_INERTIA_TOL * np.max(np.abs(want)) + 1e-9
        # each foot site where the analytic model has that foot
        side = robot.feet if stance == 0 else robot.feet[::-1]
        for f, point in zip(side, ("stance_foot", "swing_foot")):
            assert d.site(f"{f.name}_tip").xpos[[0, 2]] == pytest.approx(foot + model.point(q, point), abs=1e-12)
        mujoco.mj_jacSite(m, d, jac, None, m.site(f"{side[1].name}_tip").id)
        assert np.allclose(jac[[0, 2]][:, addr] @ T, model.extended_foot_jacobian(q), atol=1e-12)


def test_the_generated_three_link_biped_is_the_shipped_one():
    """The generator's biped3 against the hand-written mjcf/biped3.xml: the same joints, in
    the same order and sense, and the same mass matrix and bias at every state."""
    robot, gen = _compiled("biped3")
    shipped = mujoco.MjModel.from_xml_path(str(mjcf_path()))
    names = [gen.joint(i).name for i in range(gen.njnt)]
    assert names == [shipped.joint(i).name for i in range(shipped.njnt)]
    dg, ds = mujoco.MjData(gen), mujoco.MjData(shipped)
    for mm in (gen, shipped):
        mm.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    rng = np.random.default_rng(1)
    fg, fs = np.zeros((5, 5)), np.zeros((5, 5))
    for _ in range(20):
        qpos, qvel = rng.uniform(-1, 1, 5), rng.normal(size=5)
        for mm, dd, f in ((gen, dg, fg), (shipped, ds, fs)):
            dd.qpos[:], dd.qvel[:] = qpos, qvel
            mujoco.mj_forward(mm, dd)
            mujoco.mj_fullM(mm, dd, f)
        assert np.allclose(fg, fs, rtol=0, atol=1e-12)
        assert np.allclose(dg.qfrc_bias, ds.qfrc_bias, rtol=0, atol=1e-10)
        for s in ("foot_a_tip", "foot_b_tip"):
            assert np.allclose(dg.site(s).xpos, ds.site(s).xpos, atol=1e-14)
