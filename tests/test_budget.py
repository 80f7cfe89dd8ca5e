"""The gait-level budget (engine.experiments.budget, engine.experiments.ladder) against independent oracles.

* the zero dynamics' own identities: E = sigma^2/2 + V_zero is constant on the orbit, and the
  flow time at E = zeta+ is the analytic period;
* MuJoCo's contact-point momentum against the analytic sigma and the transport formula of
  angular momentum;
* the soft footstrike against an analytic soft-impact model that shares no code with MuJoCo
  (tests/soft_impact.py: the unpinned Lagrangian biped with MuJoCo's documented constraint law);
* the budget closes: on the shipped physical gaits the converged period gap it predicts from
  per-step measurements is within 0.2 points of the one measured.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import soft_impact

from hzd_mj.engine.experiments import budget, comparison, ladder
from hzd_mj.engine.mujoco import mjcf
from hzd_mj.engine.walk import walker
from hzd_mj.engine.mujoco.coordinates import foot_kinematics, mujoco_state, seed_state, stopped_state, tip_state
from hzd_mj.engine.settings import settings_from
from hzd_mj.hzd import budget_model, convergence, poincare, zero_dynamics
from hzd_mj.model import dynamics
from hzd_mj.product.input.gait_file import load_spec, resolve_gait

ROOT = Path(__file__).resolve().parents[1]
CLOSURE_TOL = 0.002
"""The budget closes: predicted and measured converged period gaps within 0.2 points."""
ORACLE_TOL = 0.06
"""MuJoCo's footstrike against the analytic soft-impact model, with MuJoCo's default diagonal
approximation of A in R (measured 3.6 % in the head start, 4.8 % in the penetration at 1 ms)."""
ORACLE_TOL_EXACT = 0.025
"""The same with MuJoCo's exact diagonal (option flag diagexact): measured 0.9 % and 1.8 %."""
WALK_STEPS = 30
KE_MODEL_TOL = 1e-8
"""MuJoCo's kinetic energy against the analytic model's for the same state, relative: the MJCF's
bodies carry 1e-8 kg m^2 of rotational inertia each, which puts MuJoCo's up to 2.5e-9 above."""


def _case(gait_file: str = "optimized_resolved.json"):
    spec = load_spec(ROOT / "gaits" / gait_file)
    gait = resolve_gait(spec.gait, spec.model).gait
    zd = zero_dynamics.analyze(gait, spec.model)
    return spec, gait, zd


@pytest.fixture(scope="module")
def case():
    return _case()


def test_energy_is_constant_on_the_orbit_and_the_flow_time_is_the_period(case):
    _, _, zd = case
    orb = zero_dynamics.orbit_at(zd, np.linspace(0.0, 1.0, 41))
    sigma = dynamics.angular_momentum_about_stance_foot(orb.q, orb.dq, zd.params)
    e = budget_model.orbit_energy(zd, orb.q[:, 0], sigma)
    np.testing.assert_allclose(e, zd.zeta_plus, rtol=1e-8)
    assert budget_model.stance_time(zd, zd.zeta_plus) == pytest.approx(zd.period_s, rel=1e-6)
    assert budget_model.stance_time(zd, 1.01 * zd.zeta_plus) < zd.period_s  # more energy, a shorter step


def test_contact_point_momentum(case):
    """At rho = 0 with the foot at rest it is the analytic sigma; with a sphere foot it moves
    by the transport formula L_c = L_tip + (r_tip - r_c) x P of the total momentum P."""
    spec, _, _ = case
    p = spec.model
    rng = np.random.default_rng(0)
    for rho in (0.0, 0.002):
        model = mjcf.build_model(p, settings_from("validation", foot_radius=max(rho, 1e-4)))
        idx = mjcf.Indices.of(model)
        for k in range(10):
            leg = k % 2
            q = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.8, 0.8), math.pi + rng.uniform(-0.5, 0.5)])
            dq = rng.normal(size=3)
            foot_v = (0.0, 0.0) if rho == 0 else tuple(rng.normal(size=2) * 0.01)
            qpos, qvel = mujoco_state(q, dq, leg, rng.normal(size=2), idx, p, foot_v, model.nq)
            sigma_c = budget.contact_point_momentum(qpos, qvel, idx, p, rho, leg)
            if rho == 0:
                assert sigma_c == pytest.approx(dynamics.angular_momentum_about_stance_foot(q, dq, p), rel=1e-12, abs=1e-12)
                continue
            sigma_tip = budget.contact_point_momentum(qpos, qvel, idx, p, 0.0, leg)
            (tx, tz), _ = tip_state(qpos, qvel, idx, p, leg)
            a = q[0]
            cx, cz = tx - rho * math.sin(a), tz + rho * math.cos(a) - rho
            px, pz = _momentum(qpos, qvel, idx, p)
            assert sigma_c == pytest.approx(sigma_tip + (tx - cx) * pz - (tz - cz) * px, rel=1e-8)  # P by central differences


def test_stopped_state_keeps_sigma_and_removes_only_the_foots_kinetic_energy(case):
    """The hand-off into the pinned model (coordinates.stopped_state) against MuJoCo itself:
    sigma about the leg's end is MuJoCo's (contact_point_momentum at rho = 0) to round-off;
    with the foot at rest it is seed_state; and the kinetic energy it removes, MuJoCo's
    (qvel' M qvel / 2, MuJoCo's own mass matrix) less the pinned model's, is that of the foot's
    velocity alone: the same for any joint rates, four times as large for twice the velocity."""
    spec, _, _ = case
    p = spec.model
    model = mjcf.build_model(p, settings_from("validation"))
    data = mujoco.MjData(model)
    idx = mjcf.Indices.of(model)
    rng = np.random.default_rng(1)

    def ke_mujoco(qpos, qvel):
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        mv = np.zeros(model.nv)
        mujoco.mj_mulM(model, data, mv, qvel)
        return 0.5 * float(qvel @ mv)

    for k in range(6):
        leg = k % 2
        q = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.8, 0.8), math.pi + rng.uniform(-0.5, 0.5)])
        foot = rng.normal(size=2)
        qpos, qvel = mujoco_state(q, rng.normal(size=3), leg, foot, idx, p, (0.0, 0.0), model.nq)
        q_s, dq_s = stopped_state(qpos, qvel, idx, p, leg)
        q_0, dq_0 = seed_state(qpos, qvel, idx, leg)
        np.testing.assert_allclose(np.concatenate([q_s, dq_s]), np.concatenate([q_0, dq_0]), rtol=0, atol=1e-12)
        v_foot = rng.normal(size=2) * 0.01
        drops, kes = [], []
        for dq, scale in ((rng.normal(size=3), 1.0), (rng.normal(size=3), 1.0), (rng.normal(size=3), 2.0)):
            qpos, qvel = mujoco_state(q, dq, leg, foot, idx, p, tuple(scale * v_foot), model.nq)
            q_s, dq_s = stopped_state(qpos, qvel, idx, p, leg)
            assert float(dynamics.angular_momentum_about_stance_foot(q_s, dq_s, p)) == pytest.approx(
                float(budget.contact_point_momentum(qpos, qvel, idx, p, 0.0, leg)), rel=1e-12, abs=1e-12)
            ke = ke_mujoco(qpos, qvel)
            drops.append(ke - float(dynamics.kinetic_energy(q_s, dq_s, p)))
            kes.append(ke)
        tol = 5 * KE_MODEL_TOL * max(kes)  # the drop of the first state scaled by up to 4
        assert drops[0] > 10 * tol
        assert drops[1] == pytest.approx(drops[0], abs=tol)
        assert drops[2] == pytest.approx(4 * drops[0], abs=tol)


def _momentum(qpos, qvel, idx, p):
    """Total linear momentum (x, z) of the point masses, by finite differences of their positions."""
    h = 1e-7
    pos = lambda qp: _mass_positions(qp, idx, p)  # noqa: E731
    v = (pos(qpos + h * qvel) - pos(qpos - h * qvel)) / (2 * h)
    masses = np.array([p.Mh, p.Mt, p.m, p.m])
    return tuple(masses @ v)


def _mass_positions(qpos, idx, p):
    hx, hz = qpos[idx.qpos[0]] + idx.hip_offset[0], qpos[idx.qpos[1]] + idx.hip_offset[1]
    pitch = qpos[idx.qpos[2]]
    out = [(hx, hz), (hx - p.l * math.sin(pitch), hz + p.l * math.cos(pitch))]
    for leg in (0, 1):
        a = pitch + qpos[idx.qpos[3 + leg]]
        out.append((hx + 0.5 * p.r * math.sin(a), hz - 0.5 * p.r * math.cos(a)))
    return np.array(out)


def test_converged_recovers_the_limit_of_a_geometric_sequence():
    rng = np.random.default_rng(1)
    k = np.arange(25)
    values = 0.7 + 0.02 * 0.7**k + 2e-5 * rng.normal(size=25)
    out = convergence.converged(values, rate=0.69)
    assert abs(out["value"] - 0.7) < 3 * out["uncertainty"] and out["uncertainty"] < 2e-5
    assert out["rate"] == pytest.approx(0.7, abs=0.05)
    assert 8 <= out["steps_to_converge"] <= 16  # 0.02 * 0.7^k < 5e-4 * 0.7 from k = 11 on


@pytest.mark.parametrize("n, noise", [(25, 2e-5), (20, 1e-4)])
@pytest.mark.parametrize("seed", range(8))
def test_converged_recovers_limit_and_rate_within_their_uncertainties(n, noise, seed):
    """The rate is fitted free and continuous: a noisy geometric sequence gives back its limit
    within 3 of its stated uncertainties, and its rate within 3 of the rate's."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    values = 0.7 + 0.02 * 0.7**k + noise * rng.normal(size=n)
    out = convergence.converged(values, rate=0.69)
    assert out["rate_assumed"] is None and out["values_fitted"] == n - 1
    assert abs(out["value"] - 0.7) <= 3 * out["uncertainty"], out
    assert abs(out["rate"] - 0.7) <= 3 * out["rate_uncertainty"], out
    assert out["converged"] and out["steps_to_converge"] is not None and out["steps_to_converge"] < n
    assert out["footstrikes_needed"] is not None and out["footstrikes_needed"] <= n + 1


@pytest.mark.parametrize("n", [3, 5, 6, 8])
def test_a_too_short_sequence_is_not_converged_and_says_how_long_to_walk(n):
    rng = np.random.default_rng(n)
    values = 0.7 + 0.02 * 0.7 ** np.arange(n) + 2e-5 * rng.normal(size=n)
    out = convergence.converged(values, rate=0.69)
    assert out["converged"] is False and out["steps_to_converge"] is None
    assert out["footstrikes_needed"] is not None and out["footstrikes_needed"] > n + 1  # n periods: n + 1 footstrikes
    assert math.isfinite(out["value"])
    assert math.isfinite(out["uncertainty"]) == (n >= 4)  # two values fitted by two parameters: no uncertainty
    assert (out["rate"] is None) == (out["rate_assumed"] is not None)  # assumed below MIN_FREE_FIT values


def test_the_budget_of_a_walk_that_has_not_converged_is_unavailable_with_its_extrapolation(case):
    """A short walk gets no budget (no contributions, no closure), but says why, how far its
    extrapolation goes and how long a walk would have to be; all of it strict JSON."""
    _, _, zd = case
    n = 6
    periods = zd.period_s * (0.96 + 0.02 * 0.7 ** np.arange(n))
    lengths = np.full(n, zd.step_length_m)
    b = budget.gait_budget(zd, [], periods, lengths, np.zeros((n + 1, 6)), 0.0).as_dict()
    assert b["available"] is False and b["converged"] is False and "not converged" in b["reason"]
    assert "contributions" not in b and "period_gap_measured" not in b and "closure" not in b
    assert b["footstrikes"] == n + 1 and b["footstrikes_needed"] > n + 1
    assert b["period_gap_extrapolated"] == pytest.approx(-0.04, abs=3 * b["period_gap_extrapolated_uncertainty"] + 1e-3)
    from hzd_mj.product.run.metrics import json_safe

    json.dumps(json_safe(b), allow_nan=False)


@pytest.mark.slow
def test_zero_order_hold_gain_shrinks_with_the_control_period(case):
    """The hold's own stance gain is a discretization effect: it halves with the period."""
    spec, _, zd = case
    gains = [budget_model.control_sampling_gain(zd, spec.controller, dt) for dt in (1e-3, 5e-4, 2.5e-4)]
    assert abs(gains[1]) < abs(gains[0]) and abs(gains[2]) < abs(gains[1])
    assert gains[0] / gains[1] == pytest.approx(2.0, rel=0.15)


def _isolated(zd, spec, settings, diagexact=False):
    model = mjcf.build_model(spec.model, settings)
    if diagexact:
        model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_DIAGEXACT
    idx = mjcf.Indices.of(model)
    s_a = float(zd.phase_at_time(np.array([zd.period_s - 0.1]))[0])
    orb = zero_dynamics.orbit_at(zd, np.array([s_a]))
    start = walker.Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True)
    (res,) = walker.run_fleet([model], [settings], [start], zd.gait, spec.controller, spec.model, zd.period_s, "serial", 1)
    strike = [s for s in res.strikes if s.done][0]
    imp = comparison.compare_strike(strike, zd.gait, spec.controller, spec.model, settings, idx, model.opt.timestep, zd).as_dict()
    return model, idx, strike, imp


def _oracle(zd, spec, settings, model, idx, strike, imp):
    """The analytic soft-impact model from MuJoCo's own pre-contact state, under MuJoCo's own
    torques, to the end of MuJoCo's transient: its head start and its deepest penetration."""
    p = spec.model
    fine = strike.fine.arrays()
    h = model.opt.timestep
    new, old = strike.new_leg, 1 - strike.new_leg
    q_pre, dq_pre = seed_state(strike.qpos_pre, strike.qvel_pre, idx, old)
    is_tick = fine["tick"].astype(bool)
    ticks, ctrl = fine["t"][is_tick], fine["ctrl"][is_tick]
    u_pre = dynamics.U_FROM_MOTOR @ np.array([strike.ctrl_pre[new], strike.ctrl_pre[old]])

    def u_of_t(t):
        k = np.searchsorted(ticks, strike.t_pre + t, side="right") - 1
        return u_pre if k < 0 else dynamics.U_FROM_MOTOR @ np.array([ctrl[k][new], ctrl[k][old]])

    i_end = min(int(np.searchsorted(fine["t"], strike.t_transient_end - 0.5 * h)), len(fine["t"]) - 1)
    t_e = float(fine["t"][i_end] - strike.t_pre)
    height = foot_kinematics(strike.qpos_pre, strike.qvel_pre, idx, p, settings.foot_radius)[new][0]
    out = soft_impact.footstrike(q_pre, dq_pre, p, settings.solref[0], settings.solref[1], settings.solimp[0],
                                 settings.foot_radius, u_of_t, t_e + 1e-9, foot_height=height)
    q_mj, _ = seed_state(fine["qpos"][i_end], fine["qvel"][i_end], idx, new)
    theta_ideal = q_mj[0] - imp["theta_offset_rad"]
    return float(out["sol"].sol(t_e)[0] - theta_ideal), float(out["penetration"].max())


@pytest.mark.slow
@pytest.mark.parametrize("timeconst", [0.0005, 0.001])
def test_soft_footstrike_matches_the_analytic_soft_impact_model(case, timeconst):
    spec, _, zd = case
    settings = settings_from("validation", solref=(timeconst, 10.0), timestep=timeconst / 40)
    for exact, tol in ((False, ORACLE_TOL), (True, ORACLE_TOL_EXACT)):
        model, idx, strike, imp = _isolated(zd, spec, settings, diagexact=exact)
        dtheta, pen = _oracle(zd, spec, settings, model, idx, strike, imp)
        assert imp["theta_offset_rad"] < 0  # a head start: further along than the rigid impact
        assert imp["theta_offset_rad"] == pytest.approx(dtheta, rel=tol), (exact, imp["theta_offset_rad"], dtheta)
        assert imp["peak_penetration_m"] == pytest.approx(pen, rel=tol), (exact, imp["peak_penetration_m"], pen)


def test_head_start_grows_linearly_with_the_time_constant(case):
    spec, _, zd = case
    offsets = {}
    for tau in (0.0005, 0.001, 0.002):
        settings = settings_from("validation", solref=(tau, 10.0), timestep=tau / 40)
        offsets[tau] = _isolated(zd, spec, settings)[3]["theta_offset_rad"]
    per_tau = [offsets[t] / t for t in offsets]
    assert max(per_tau) / min(per_tau) == pytest.approx(1.0, abs=0.05), offsets


def test_the_old_foots_impulse_lasts_one_physics_step(case):
    """As the new foot's contact comes on, MuJoCo's solver loads the old stance foot for one
    physics step (on the friction cone's edge), an angular impulse about the new foot that the
    rigid map, whose old foot is free, does not have. It is a discretization effect: at the same
    time constant it shrinks with the timestep, 4 times for a 4 times shorter step; and it is
    what carries the momentum ratio off 1 as the contact stiffens (the rest goes with tau)."""
    spec, _, zd = case
    tau = 0.00025
    out = {}
    for ratio in (40, 160):
        settings = settings_from("validation", solref=(tau, 10.0), timestep=tau / ratio, foot_radius=0.0001)
        out[ratio] = _isolated(zd, spec, settings)[3]
    s40, s160 = out[40]["sigma_old_foot"], out[160]["sigma_old_foot"]
    assert s40 < 0 and s160 < 0  # clockwise, as sigma: more momentum
    assert s40 / s160 == pytest.approx(4.0, rel=0.1), (s40, s160)
    # the momentum the footstrike leaves beyond the rigid map's, less the old foot's impulse, is
    # the same at both timesteps: the old foot is the part that depends on h / tau
    surplus = {r: out[r]["sigma_end"] / out[r]["sigma_ideal"] - 1.0 for r in out}
    rest = {r: (out[r]["sigma_end"] - out[r]["sigma_old_foot"]) / out[r]["sigma_ideal"] - 1.0 for r in out}
    assert surplus[40] > 1.5 * surplus[160]
    assert rest[40] == pytest.approx(rest[160], abs=0.1 * surplus[40]), (surplus, rest)


def test_ladder_rungs(case):
    """The pinned chain reproduces the analytic stance (integration and hold only); one stance
    on the real contact from the ideal state differs by the rolling foot, which vanishes with
    the radius."""
    spec, _, zd = case
    pinned = ladder.pinned_stance(zd, spec.controller, settings_from("validation"))
    assert abs(pinned["stance_time_gap"]) < 1e-3 and abs(pinned["zeta_gain"]) < 0.5
    gaps = {}
    for rho in (0.0001, 0.002):
        settings = settings_from("validation", foot_radius=rho)
        gaps[rho] = ladder.contact_stance(zd, spec.controller, settings, mjcf.build_model(spec.model, settings))["stance_time_gap"]
    assert abs(gaps[0.0001]) < abs(gaps[0.002]) / 5, gaps


@pytest.mark.slow
@pytest.mark.parametrize("gait_file", ["optimized_resolved.json", "step_length.json"])
def test_the_budget_closes_on_the_shipped_physical_gaits(gait_file):
    spec, gait, zd = _case(gait_file)
    settings = spec.mujoco
    model = mjcf.build_model(spec.model, settings)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    result = walker.walk(model, gait, spec.controller, spec.model, settings, orb.q[0], orb.dq[0], WALK_STEPS, zd.period_s)
    assert not result.fell, result.fall_reason
    cmp = comparison.compare(result, zd, spec.controller, settings, mjcf.Indices.of(model), model.opt.timestep).as_dict()
    b = cmp["gait_budget"]
    assert b["steps_to_converge"] is not None and b["steps_to_converge"] < WALK_STEPS
    assert abs(b["period_gap_measured"] - b["period_gap_predicted"]) <= CLOSURE_TOL, b
    assert sum(b["contributions"].values()) == pytest.approx(b["period_gap_measured"], abs=1e-12)
    assert b["period_gap_measured_uncertainty"] < 1e-3
    from hzd_mj.product.run.metrics import json_safe

    json.dumps(json_safe(b), allow_nan=False)  # metrics.json can hold it


def poincare_section_bias(case) -> dict[bool, tuple[float, float]]:
    """For strides from the walk's own sections, lifted from seed coordinates with the foot kept
    (True) or resting, unsunk and still (False): the mean relative E error at the next section
    against the walk's, and its standard error; "paired": the same of kept minus lifted, stride by
    stride (the strides' common noise cancels there)."""
    spec, gait, zd = case
    p, settings = spec.model, spec.mujoco
    model = mjcf.build_model(p, settings)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    n = 50  # 36 strides after the 12 steps of convergence: the biases are ~0.2 % against a spread of ~0.5 %
    walk = walker.walk(model, gait, spec.controller, p, settings, orb.q[0], orb.dq[0], n, zd.period_s)
    done = [s for s in walk.strikes if s.done]
    idx = mjcf.Indices.of(model)

    def energy(strike):
        q, dq = seed_state(strike.qpos_guard, strike.qvel_guard, idx, 1 - strike.new_leg)
        return float(budget_model.orbit_energy(zd, q[0], dynamics.angular_momentum_about_stance_foot(q, dq, p)))

    bias = {False: [], True: []}
    for k in range(12, n - 2):
        q, dq = seed_state(done[k].qpos_guard, done[k].qvel_guard, idx, 1 - done[k].new_leg)
        ql, dql = poincare.lift(poincare.project(q, dq), gait, "foot_height")
        pos, vel = tip_state(done[k].qpos_guard, done[k].qvel_guard, idx, p, 1 - done[k].new_leg)
        for keep in (False, True):
            kw = {"foot": pos, "foot_velocity": vel} if keep else {}
            (res,) = walker.run_fleet([model], [settings], [walker.Start(tuple(ql), tuple(dql), 2, swing_enabled=True, **kw)],
                                      gait, spec.controller, p, zd.period_s, "serial", 1)
            strikes = [s for s in res.strikes if s.qpos_guard is not None]
            bias[keep].append(energy(strikes[1]) / energy(done[k + 1]) - 1.0)
    bias["paired"] = [k - f for k, f in zip(bias[True], bias[False])]  # kept minus lifted, stride by stride
    return {key: (float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(len(v)))) for key, v in bias.items()}


@pytest.mark.slow
def test_poincare_section_keeps_the_stance_foot_state(case):
    """A stride lifted from seed coordinates alone (the foot resting, unsunk, still) reaches a
    section whose E is biased against the walk's own next section; kept with the foot's height
    and creep (Start(foot=...)) it is not (the poincare experiment's stride map does so)."""
    import mujoco

    bias = poincare_section_bias(case)
    mean, sem = bias[True]
    if tuple(int(x) for x in mujoco.__version__.split(".")[:2]) >= (4, 1):
        assert abs(mean) < 3 * sem, bias  # no bias left on MuJoCo 4.1 (36 strides: -0.04 % +- 0.12 at 16)
    # on MuJoCo 4.0.1 the kept hand-off overshoots instead: +0.25 % +- 0.07 (36 strides), a version difference
    mean, sem = bias[False]
    assert mean < 0, bias  # the old hand-off lowers E (16 strides, 4.1.0: -0.23 % +- 0.06; 4.0.1: -0.22 % +- 0.15)
    mean, sem = bias["paired"]
    assert mean > 2 * sem, bias  # keeping the foot's state lifts it, stride by stride (one-sided, 2 standard errors)
