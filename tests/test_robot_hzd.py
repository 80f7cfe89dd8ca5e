"""HZD on any described robot (hzd/robot_gait, robot_zero_dynamics, robot_walk, robot_optimize;
engine/walk/robot_walker), on the seed's biped and RABBIT.

Oracles: the three-link biped's own HZD modules (hzd.gait, hzd.zero_dynamics, hzd.poincare),
which the generic ones must reproduce to round-off on every shipped gait; the zero dynamics
integrated as an ODE in (theta, sigma) by scipy, against the closed-form restricted Poincaré map
(its fixed point zeta* = -V_zero(theta-)/(1 - delta^2) and its slope delta^2); the full-order
closed loop, whose Poincaré map's dominant eigenvalue must approach delta^2 as the gains grow;
the stored RABBIT gait's physics checked on a grid five times finer than the optimizer's; and
MuJoCo, whose footstrikes must match the rigid impact map within the project's tolerance.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hzd_mj.hzd import gait as gait3, robot_gait as rg, robot_optimize as ro, robot_walk as rw, robot_zero_dynamics as rz
from hzd_mj.hzd import zero_dynamics as zd3
from hzd_mj.model import robot as rb
from hzd_mj.model.planar import PlanarModel, model_of
from hzd_mj.product.input.gait_file import load_spec, resolve_gait
from hzd_mj.tolerances import IMPACT_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_3 = ("optimized_resolved", "step_length", "seed_foot_guard", "seed_phase_guard")
RABBIT = json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())
SAME = 1e-10
"""Generic against the three-link modules: the same formulas in another arrangement."""


def _three_link(name):
    spec = load_spec(ROOT / "gaits" / f"{name}.json")
    gait = resolve_gait(spec.gait, spec.model).gait
    model = PlanarModel(rb.biped3(spec.model))
    outputs = rg.outputs_of(model)
    return spec, gait, model, rg.RobotGait(outputs, gait.theta_plus, gait.theta_minus, gait.alpha)


def _rabbit():
    model = model_of(rb.load_robot("rabbit"))
    outputs = rg.outputs_of(model)
    g = RABBIT["gait"]
    return model, rg.RobotGait(outputs, g["theta_plus"], g["theta_minus"], np.array(g["alpha"]))


def _rel(a, b):
    return abs(a - b) / max(1.0, abs(b))


@pytest.mark.parametrize("name", SHIPPED_3)
def test_the_generic_gait_and_zero_dynamics_are_the_three_link_ones(name):
    spec, gait, model, generic = _three_link(name)
    theta = gait.theta(np.linspace(0.0, 1.0, 21))
    assert np.allclose(generic.configuration(theta), gait.configuration(theta), atol=1e-14)
    for order in (1, 2):
        assert np.allclose(generic.configuration_derivative(theta, order), gait.configuration_derivative(theta, order), atol=1e-12)
    completed = rg.complete_impact_invariant(model, generic.outputs, gait.theta_minus, gait.alpha[:, 2:])
    reference = gait3.complete_impact_invariant(gait.theta_minus, gait.alpha[0, 2:], gait.alpha[1, 2:], spec.model)
    assert np.allclose(completed.alpha, reference.alpha, atol=1e-12) and abs(completed.theta_plus - reference.theta_plus) < 1e-14
    a, b = zd3.analyze(gait, spec.model), rz.analyze(model, generic)
    assert a.fixed_point_exists == b.fixed_point_exists and a.stable == b.stable
    for key in ("delta_zero", "V_zero_minus", "K", "step_length_m") + (("zeta_minus", "dtheta_minus", "dtheta_plus", "period_s")
                                                                     if a.fixed_point_exists else ()):
        assert _rel(getattr(b, key), getattr(a, key)) < SAME, key


def test_the_outputs_refuse_a_robot_whose_undriven_coordinate_is_not_absolute():
    raw = json.loads((ROOT / "robots" / "rabbit.json").read_text())
    raw["coordinates"][4] = {"name": "q5", "angle": {"torso": 1, "femur_a": 1}}  # undriven, but turning the robot moves it twice
    model = PlanarModel(rb.parse_robot(raw))
    with pytest.raises(ValueError, match="must turn the whole robot"):
        rg.outputs_of(model)


def test_rabbits_gait_is_impact_invariant_and_walks_as_designed():
    model, gait = _rabbit()
    assert rg.impact_invariance_residual(model, gait) < 1e-12
    zd = rz.analyze(model, gait)
    assert zd.fixed_point_exists and zd.stable
    assert zd.speed_mps == pytest.approx(0.75, abs=1e-6) and zd.step_length_m == pytest.approx(0.39, abs=1e-6)
    # physical on a grid five times finer than the optimizer's 41 phases
    o = rz.orbit(zd, np.linspace(0.0, 1.0, 201))
    robot = model.robot
    assert np.all(np.abs(o.torque) <= np.array([j.torque_limit for j in robot.actuated]))
    assert np.min(o.ground_force[:, 1]) > 0.0
    assert np.max(np.abs(o.ground_force[:, 0]) / o.ground_force[:, 1]) <= 0.7
    assert np.all(o.swing_foot[1:-1, 1] > 0.0)  # above the floor for the whole swing
    knees = ro.joint_angles(model, o.q)
    assert max(np.max(knees["knee_a"]), np.max(knees["knee_b"])) < 0.0  # never hyperextended
    assert np.all(np.diff(model.point(o.q, "torso_proximal")[:, 0]) > 0)  # the hip moves forward throughout
    imp = model.impact(o.q[-1], o.dq[-1])
    assert imp.impulse[1] > 0 and abs(imp.impulse[0]) <= 0.7 * imp.impulse[1]
    assert (model.jacobian(imp.q_plus, "swing_foot") @ imp.dq_plus)[1] > 0  # the old stance foot lifts off


@pytest.mark.parametrize("which", ["rabbit", "optimized_resolved"])
def test_the_zero_dynamics_ode_has_the_closed_form_fixed_point_and_slope(which):
    """(theta, sigma) integrated by scipy through a step and the impact: its pre-impact zeta is
    zeta* again, and the map's slope at zeta* is delta^2; neither uses V_zero's series."""
    model, gait = _rabbit() if which == "rabbit" else _three_link(which)[2:]
    zd = rz.analyze(model, gait)
    N = gait.outputs.unactuated

    def inertia(theta):
        return float(rz.inertia(model, gait, np.asarray(theta)))

    def rhs(_t, x):
        return [x[1] / inertia(x[0]), -float(model.gravity_vector(gait.configuration(np.asarray(x[0])))[N])]

    def next_zeta(zeta_minus):
        sigma = np.sign(gait.delta_theta * inertia(gait.theta_minus)) * np.sqrt(2.0 * zeta_minus) * zd.delta_zero
        hit = lambda _t, x: x[0] - gait.theta_minus  # noqa: E731
        hit.terminal = True  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (0.0, 5.0), [gait.theta_plus, sigma], events=hit, rtol=1e-12, atol=1e-12, method="DOP853")
        assert sol.t_events[0].size, "the zero dynamics did not finish the step"
        return 0.5 * sol.y_events[0][0][1] ** 2

    assert next_zeta(zd.zeta_minus) == pytest.approx(zd.zeta_minus, rel=1e-9)
    h = 1e-4 * zd.zeta_minus
    slope = (next_zeta(zd.zeta_minus + h) - next_zeta(zd.zeta_minus - h)) / (2 * h)
    assert slope == pytest.approx(zd.delta_zero**2, rel=1e-6)


@pytest.mark.slow
def test_rabbits_full_order_poincare_map_approaches_delta_squared_as_the_gains_grow():
    model, gait = _rabbit()
    zd = rz.analyze(model, gait)
    q, dq = rw.fixed_point_state(zd)
    one = rw.walk(model, gait, rw.Gains.critically_damped(4, 0.05), q, dq, 1)
    assert not one.fell and np.allclose(one.steps[0].q_minus, q, atol=1e-8) and np.allclose(one.steps[0].dq_minus, dq, atol=1e-8)
    rest = []
    for eps in (0.1, 0.05):
        mags = np.sort(np.abs(np.linalg.eigvals(rw.poincare_jacobian(model, gait, rw.Gains.critically_damped(4, eps), q, dq))))[::-1]
        assert mags[0] == pytest.approx(zd.delta_zero**2, rel=1e-6)
        rest.append(mags[1])
    assert rest[1] < 0.05 * rest[0]  # the transverse eigenvalues shrink with the gains


@pytest.mark.slow
def test_the_three_link_closed_loop_is_the_shipped_one():
    from hzd_mj.hzd import poincare
    from hzd_mj.hzd.simulate import pre_impact_start

    spec, gait, model, generic = _three_link("optimized_resolved")
    zd = rz.analyze(model, generic)
    gains = rw.Gains(np.array(spec.controller.kp, float), np.array(spec.controller.kd, float))
    q, dq = rw.fixed_point_state(zd)
    mags = np.sort(np.abs(np.linalg.eigvals(rw.poincare_jacobian(model, generic, gains, q, dq))))[::-1]
    start = pre_impact_start(gait, zd.dtheta_minus)
    fp = poincare.fixed_point(gait, spec.controller, spec.model, spec.simulation, start[0], start[1])
    ref = np.sort(np.abs(fp.eigenvalues))[::-1]
    assert np.allclose(mags[: len(ref)], ref, rtol=1e-3, atol=1e-7)


@pytest.mark.slow
def test_rabbit_walks_on_mujoco_with_every_footstrike_on_the_impact_map():
    from hzd_mj.engine.walk.robot_walker import walk_on_mujoco

    model, gait = _rabbit()
    zd = rz.analyze(model, gait)
    walk = walk_on_mujoco(model, zd, rw.Gains.critically_damped(4, 0.05), 6)
    assert not walk.fell, walk.fall_reason
    assert len(walk.footstrikes) == 6
    assert max(s.velocity_error for s in walk.footstrikes) < IMPACT_TOLERANCE
    assert all(abs(p / zd.period_s - 1.0) < 0.05 for p in walk.periods_s)


@pytest.mark.slow
def test_rabbits_design_reproduces_the_stored_gait():
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    import rabbit as script

    model, stored = _rabbit()
    gait, numbers = script.design(model, stored.outputs)
    assert np.allclose(gait.alpha, stored.alpha, atol=1e-6) and gait.theta_minus == pytest.approx(stored.theta_minus, abs=1e-6)
    assert numbers["cost_per_m"] == pytest.approx(RABBIT["design"]["cost_per_m"], rel=1e-6)


def test_docs_robots_quotes_the_stored_numbers():
    """docs/robots.md's numbers are docs/numbers/rabbit.json's (scripts/rabbit.py writes both the
    numbers and the figures; this holds the page to them)."""
    text = (ROOT / "docs" / "robots.md").read_text(encoding="utf-8")
    z, o, m, c = RABBIT["zero_dynamics"], RABBIT["orbit"], RABBIT["mujoco"], RABBIT["closed_loop"]
    x = RABBIT["biped3_cross_check"]
    ev = c["poincare_eigenvalue_magnitudes"]
    quotes = [
        f"costs\n{RABBIT['design']['cost_per_m']:.0f} N² m² s/m", f"the largest is {max(o['max_abs_torque_Nm']):.1f} N m",
        f"the least is\n{o['min_normal_force_N']:.0f} N", f"the largest ratio is {o['max_friction_ratio']:.2f}",
        f"δ² = {z['delta_zero_squared']:.3f}, ζ* = {z['zeta_minus']:.0f} kg² m⁴/s², a period of {z['period_s']:.3f} s",
        f"δ² = {ev['0.05'][0]:.7f}", f"{ev['0.1'][1]:.3f} at ε = 0.1", f"{ev['0.05'][1]:.1e} at ε = 0.05".replace("e-04", "e-4"),
        f"{ev['0.02'][1]:.0e} at ε = 0.02".replace("e-09", "e-9"), f"MuJoCo {m['version']}",
        f"within {100 * m['worst_velocity_error']:.2f} % of the rigid impact map (median {100 * m['median_velocity_error']:.3f} %, "
        f"worst {100 * m['worst_velocity_error']:.3f} %", f"converges to {m['periods_s'][-1]:.4f} s, {100 * m['converged_period_gap']:.1f} % longer",
        f"median error of {100 * x['median_velocity_error']:.3f} % and a worst of {100 * x['worst_velocity_error']:.3f} %",
        f"lasts {x['last_period_s']:.4f} s, {-100 * x['last_period_gap']:.2f} % shorter",
    ]
    a = RABBIT["ablation"]
    b = a["base"]
    quotes += [f"converges to a period {100 * b['gap']:+.2f} ± {100 * b['gap_uncertainty']:.2f} % from the orbit's (after "
               f"{b['steps_to_converge']} footstrikes, at a rate of {b['convergence_rate']:.3f} a step"]
    quotes += [f"{100 * a[k]['effect']:+.3f} ± {100 * a[k]['effect_uncertainty']:.3f} | {100 * a[k]['gap']:+.3f} ± {100 * a[k]['gap_uncertainty']:.3f}"
               for k in ("control_every_step", "small_foot", "fine_timestep", "law_through_footstrike", "rigid_impact", "ideal")]
    rigid, ideal = a["rigid_impact"]["extrapolation"], a["ideal"]["extrapolation"]
    quotes += [f"contributes {100 * a['rigid_impact']['effect']:+.2f} points to RABBIT's gap ({100 * rigid['slope_per_tau_scale']:.2f} points\n"
               f"per ms of τ; the three walks miss their line by up to {100 * rigid['max_residual']:.3f} points",
               f"the 2 mm rolling foot {100 * a['small_foot']['effect']:+.2f}",
               f"add up to {100 * a['sum_of_single_effects']:+.3f} points against the whole's {100 * a['ideal']['effect']:+.3f}: they "
               f"interact by {100 * a['interaction']:+.3f}",
               f"MuJoCo is {100 * a['rigid_limit']:+.3f} ± {100 * a['rigid_limit_uncertainty']:.3f} % from the HZD orbit",
               f"lying on their line within {100 * ideal['max_residual']:.4f} points",
               f"at most {100 * max(w['worst_velocity_error'] for w in a['walks']):.3f} % off the impact map.\n\n![RABBIT's ablation ladder"]
    assert RABBIT["mujoco"]["control_dt_s"] == 1e-3 and a["footstrikes_per_walk"] == 20 and a["all_converged"]
    ratio = [100 * rigid["max_residual"] / (100 * w["gap_uncertainty"]) for w in a["walks"] if w["ablations"] == []]
    assert 4 <= min(ratio) and max(ratio) <= 8, ratio  # "four to seven times their own ±"
    of = RABBIT["old_foot_frictionless"]
    assert of["rabbit"]["identical"] and of["biped3"]["identical"]  # what the page says of the old foot
    assert set(of["rabbit"]["old_foot_contact_steps"]) == set(of["biped3"]["old_foot_contact_steps"]) == {0}
    quotes += ["With it, 8 footstrikes of each robot are unchanged to the last bit"]
    flat = " ".join(text.split())
    for q in quotes:
        assert " ".join(q.split()) in flat, f"docs/robots.md does not say {q!r} (docs/numbers/rabbit.json); rerun scripts/rabbit.py"
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    for q in (f"its largest torque {max(o['max_abs_torque_Nm']):.1f} N m", f"MuJoCo {m['version']}'s validation contact each within "
              f"{100 * m['worst_velocity_error']:.2f} % of the rigid impact map", f"a step {100 * m['converged_period_gap']:.1f} % longer",
              f"the soft footstrike contributes {100 * RABBIT['ablation']['rigid_impact']['effect']:+.2f} points of that and the "
              f"2 mm foot {100 * RABBIT['ablation']['small_foot']['effect']:+.2f}, and with every ingredient removed at once the limit "
              f"cycle is {100 * RABBIT['ablation']['rigid_limit']:+.3f} ± {100 * RABBIT['ablation']['rigid_limit_uncertainty']:.3f} % from the orbit"):
        assert q in readme, f"README.md does not say {q!r} (docs/numbers/rabbit.json)"
