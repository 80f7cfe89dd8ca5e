"""Tests of the batched walker (``hzd_mj.fleet``) and the pieces it adds.

Oracles: the serial path (one MjData per simulation, mj_step, the control law on one state)
for bit identity of the mujoco.batch path; MuJoCo's collision pipeline (mjData.contact) for
the geometric contact decision; MuJoCo's ``mj_contactForce`` for the contact sensors; the geometry of
the section; the scalar control law for its elementwise form; virtual work for the torso
push of the analytic model; and momentum balance for the analytic ground force under a push.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hzd_mj.engine.mujoco import coordinates, mjcf
from hzd_mj.engine.walk import walker
from hzd_mj.engine.settings import settings_from
from hzd_mj.hzd import simulate, zero_dynamics
from hzd_mj.hzd.controller import ControlLaw, ControllerParams, LawOutput
from hzd_mj.model import kinematics
from hzd_mj.model.params import BipedParams

P = BipedParams()
GAINS = ControllerParams()
TOL_SENSOR_N = 1e-9  # the contact sensor against mj_contactForce: the same solved force
TOL_GUARD_M = 1e-8  # the interpolated section state has the new foot on the ground (linear
# interpolation over one 2.5e-5 s step: error ~ h^2 |acceleration| / 8, measured 1.3e-9 m)


def test_evaluate_many_is_the_scalar_law_bit_for_bit(opt):
    gait = opt[0]
    law = ControlLaw(gait, GAINS, P)
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(-0.6, 0.6, 200), rng.uniform(2.8, 3.4, 200),
                         rng.uniform(-2, 2, (200, 3))])
    many = law.evaluate_many(*x.T)
    for k in range(0, 200, 7):
        one = law.evaluate(*x[k])
        assert all(getattr(many, name)[k] == getattr(one, name) for name in LawOutput._fields), k


def _fleet(opt, settings_list, starts, executor):
    gait, zd = opt[0], opt[1]
    models = [mjcf.build_model(P, s) for s in settings_list]
    return walker.run_fleet(models, settings_list, starts, gait, GAINS, P, zd.period_s, executor, nthread=2), models


@pytest.mark.slow
def test_batch_is_bit_identical_to_serial(opt):
    gait, zd, q0, dq0 = opt
    settings = [
        settings_from("validation"),
        settings_from("validation", timestep=5e-5, integrator="Euler", cone="pyramidal", foot_radius=0.005),
        settings_from("validation", old_foot_frictionless=True, solref=(0.002, 4.0)),
    ]
    orb = zero_dynamics.orbit_at(zd, zd.phase_at_time(np.array([zd.period_s - 0.02])))
    starts = [
        walker.Start(tuple(q0), tuple(dq0), 2),
        walker.Start(tuple(q0), tuple(dq0), 2, push=(0.2, 0.05, 40.0)),
        walker.Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True),
    ]
    batch, _ = _fleet(opt, settings, starts, "batch")
    serial, _ = _fleet(opt, settings, starts, "serial")
    for b, s in zip(batch, serial):
        assert b.fell == s.fell and b.fall_reason == s.fall_reason
        assert b.physics_steps == s.physics_steps and b.simulated_s == s.simulated_s
        assert list(b.log) == list(s.log) == list(walker.TickRow._fields)  # the tick log, by the row's names
        for key in b.log:
            assert np.array_equal(b.log[key], s.log[key]), key
        assert len(b.strikes) == len(s.strikes) > 0
        for x, y in zip(b.strikes, s.strikes):
            assert x.t_contact == y.t_contact and x.t_transient_end == y.t_transient_end
            assert np.array_equal(x.qvel_guard, y.qvel_guard)
            fx, fy = x.fine.arrays(), y.fine.arrays()
            for key in fx:
                assert np.array_equal(fx[key], fy[key]), key
    assert batch[0].steps_completed == 2 and not batch[0].fell
    # the push changed the walk (same settings otherwise would give the same log as sim 0)
    assert batch[1].log["qpos"].shape != batch[0].log["qpos"].shape or not np.array_equal(batch[1].log["qpos"], batch[0].log["qpos"])


def test_geometric_contact_is_mujocos_contact(opt):
    """The walker decides contact from the sphere's height (no mjData.contact in a batch):
    at every logged state around the footstrikes, that is exactly when MuJoCo's collision
    pipeline generates a contact for the foot, and the sensed force is mj_contactForce's."""
    gait, zd, q0, dq0 = opt
    s = settings_from("validation")
    (res,), (model,) = _fleet(opt, [s], [walker.Start(tuple(q0), tuple(dq0), 2)], "batch")
    idx = mjcf.Indices.of(model)  # the model is restored: both feet may collide
    data = mujoco.MjData(model)
    checked = 0
    for strike in res.strikes:
        fine = strike.fine.arrays()
        for k in range(0, len(fine["t"]), 3):
            data.qpos[:], data.qvel[:] = fine["qpos"][k], fine["qvel"][k]
            mujoco.mj_forward(model, data)
            mj = [any(idx.foot_geom[leg] in (c.geom1, c.geom2) for c in (data.contact[i] for i in range(data.ncon))) for leg in (0, 1)]
            fk = coordinates.foot_kinematics(fine["qpos"][k], fine["qvel"][k], idx, P, s.foot_radius)
            assert [fk[leg][0] < 0 for leg in (0, 1)] == mj, (strike.index, k)
            checked += 1
    assert checked > 50
    assert res.steps_completed == 2
    # the models are restored after the walk (contact switches undone)
    fresh = mjcf.build_model(P, s)
    assert np.array_equal(model.geom_contype, fresh.geom_contype)
    assert np.array_equal(model.geom_conaffinity, fresh.geom_conaffinity)
    assert np.array_equal(model.geom_condim, fresh.geom_condim)


def test_section_state_has_the_new_foot_on_the_ground(opt):
    gait, zd, q0, dq0 = opt
    s = settings_from("validation")
    (res,), (model,) = _fleet(opt, [s], [walker.Start(tuple(q0), tuple(dq0), 2)], "batch")
    idx = mjcf.Indices.of(model)
    for strike in res.strikes:
        fk = coordinates.foot_kinematics(strike.qpos_guard, strike.qvel_guard, idx, P, s.foot_radius)
        assert abs(fk[strike.new_leg][0]) < TOL_GUARD_M
        # and it lies between the last state without contact and the first with it
        assert strike.t_pre < strike.t_contact


def test_contact_sensor_is_the_solved_contact_force():
    s = settings_from("validation")
    model = mjcf.build_model(P, s)
    idx = mjcf.Indices.of(model)
    data = mujoco.MjData(model)
    a, rho = 0.1, s.foot_radius
    data.qpos[idx.qpos[1]] = (P.r - rho) * math.cos(a) + rho - P.r - 2e-4  # both feet 0.2 mm into the floor
    data.qpos[idx.qpos[3]], data.qpos[idx.qpos[4]] = a, -a
    data.qvel[idx.dof[0]] = 0.3
    mujoco.mj_forward(model, data)
    f6 = np.zeros(6)
    found = 0
    for i in range(data.ncon):
        c = data.contact[i]
        leg = 0 if idx.foot_geom[0] in (c.geom1, c.geom2) else 1
        mujoco.mj_contactForce(model, data, i, f6)
        world = f6[:3] @ c.frame.reshape(3, 3)
        adr = model.sensor(f"grf_{'ab'[leg]}").adr[0]
        assert data.sensordata[adr] == 1
        np.testing.assert_allclose(data.sensordata[adr + 1 : adr + 4], world, atol=TOL_SENSOR_N)
        found += 1
    assert found == 2


def test_push_is_virtual_work_on_the_torso():
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-0.3, 0.3, 5), rng.uniform(-0.5, 0.5, 5), rng.uniform(2.9, 3.3, 5)])
    t = np.full(5, 0.5)
    acc, force = simulate.push_terms(t, q, (0.4, 0.2, 30.0), P)
    assert np.all(force[:, 0] == 30.0) and np.all(force[:, 1] == 0.0)
    h = 1e-6
    for k in range(5):
        gen = np.zeros(3)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            dp = kinematics.points(q[k] + e, P)["torso"] - kinematics.points(q[k] - e, P)["torso"]
            gen[j] = force[k] @ dp / (2 * h)
        from hzd_mj.model import dynamics

        np.testing.assert_allclose(dynamics.mass_matrix(q[k], P) @ acc[k], gen, rtol=1e-7, atol=1e-9)
    none, _ = simulate.push_terms(np.array([0.1]), q[:1], (0.4, 0.2, 30.0), P)
    assert np.all(none == 0.0)


def test_analytic_push_ground_force_balances_momentum(opt):
    gait, zd = opt[0], opt[1]
    orb = zero_dynamics.orbit_at(zd, np.array([1.0]))
    sim = simulate.SimulationParams(steps=1, sample_dt=1e-3, contact_violation="record")
    push = (0.2, 0.1, 30.0)
    r = simulate.simulate(gait, P, GAINS, sim, orb.q[0], orb.dq[0], push=push)
    free = simulate.simulate(gait, P, GAINS, sim, orb.q[0], orb.dq[0])
    assert not r.fell and not free.fell
    # total mass x COM acceleration = ground + push - weight, by finite differences of the COM
    com = kinematics.center_of_mass(r.q, P)
    dt = np.diff(r.t)
    inside = np.flatnonzero((r.t[1:-1] > push[0] + 0.01) & (r.t[1:-1] < push[0] + push[1] - 0.01)) + 1
    k = inside[len(inside) // 2]
    a = ((com[k + 1] - com[k]) / dt[k] - (com[k] - com[k - 1]) / dt[k - 1]) / (0.5 * (dt[k] + dt[k - 1]))
    m = P.total_mass
    expected = r.ground_force[k] + np.array([push[2], 0.0]) - np.array([0.0, m * P.g])
    np.testing.assert_allclose(m * a, expected, rtol=1e-3, atol=0.5)
    assert r.steps[0].duration != free.steps[0].duration  # the push changed the step


@pytest.mark.slow
def test_models_of_another_layout_get_their_own_batch(opt):
    gait, zd, q0, dq0 = opt
    s = settings_from("validation")
    spec = mjcf.build_spec(P, s)
    spec.worldbody.add_site(name="marker", pos=[0, 0.5, 0])  # one more site: another MjData layout
    other = spec.compile()
    start = walker.Start(tuple(q0), tuple(dq0), 1)
    mixed = walker.run_fleet([mjcf.build_model(P, s), other], [s, s], [start, start], gait, GAINS, P, zd.period_s)
    alone = walker.run_fleet([mjcf.build_model(P, s)], [s], [start], gait, GAINS, P, zd.period_s, "serial")
    for r in mixed:  # a site changes nothing physical: both walk as the serial reference
        assert np.array_equal(r.log["qvel"], alone[0].log["qvel"])


def test_mujoco_contact_leaves_out_the_jdot_term(opt):
    """computation/index.rst: for contacts MuJoCo omits (dJ/dt) v. On the pivoting stance leg,
    the contact point's real acceleration (finite difference of its velocity over one physics
    step) exceeds MuJoCo's constraint acceleration J dv/dt by contact_theory.pivot_acceleration,
    and J dv/dt itself obeys the soft-constraint law a1 = aref - R f of the normal row."""
    from hzd_mj.engine.mujoco import contact_theory

    gait, zd, q0, dq0 = opt
    s = settings_from("validation")
    (res,), (model,) = _fleet(opt, [s], [walker.Start(tuple(q0), tuple(dq0), 1)], "batch")
    idx = mjcf.Indices.of(model)
    log = res.log
    k = int(np.searchsorted(log["t"], 0.3))  # mid-stance of leg a
    assert log["stance"][k] == 0 and log["contact_a"][k]
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.ctrl[:] = log["qpos"][k], log["qvel"][k], log["ctrl"][k]
    mujoco.mj_forward(model, data)
    (c,) = [data.contact[i] for i in range(data.ncon) if idx.foot_geom[0] in (data.contact[i].geom1, data.contact[i].geom2)]
    adr = c.efc_address
    normal = c.frame[:3]
    a1 = float((data.efc_J.reshape(data.nefc, model.nv) @ data.qacc)[adr])
    assert a1 == pytest.approx(data.efc_aref[adr] - data.efc_R[adr] * data.efc_force[adr], rel=1e-6, abs=1e-9)
    # the same material point of the leg, before and after one step
    body = idx.leg_body[0]
    local = data.xmat[body].reshape(3, 3).T @ (c.pos - data.xpos[body])
    jac0 = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jac0, None, data.xpos[body] + data.xmat[body].reshape(3, 3) @ local, body)
    v0 = jac0 @ data.qvel
    mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    jac1 = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jac1, None, data.xpos[body] + data.xmat[body].reshape(3, 3) @ local, body)
    accel = float(normal @ (jac1 @ data.qvel - v0)) / model.opt.timestep
    w = log["qvel"][k][idx.dof[2]] + log["qvel"][k][idx.dof[3]]
    angle = log["qpos"][k][idx.qpos[2]] + log["qpos"][k][idx.qpos[3]]
    pivot = contact_theory.pivot_acceleration(w, angle, P.r, s.foot_radius)
    assert pivot > 0.1  # [m/s^2] a real term at walking speed
    # one-step finite difference: first order in the timestep (measured 1e-4 relative)
    assert accel - a1 == pytest.approx(pivot, rel=5e-3)
