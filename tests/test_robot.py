"""Robots as descriptions (hzd_mj/model/robot.py) and their exact analytic model (model/planar.py).

Oracles, none of which shares the planar model's formula:
* the seed biped's hand-derived closed form (model.dynamics, kinematics, impact), to 1e-12
  relative on random states;
* Pinocchio, built here from the description as a tree re-rooted at the stance foot with a
  planar floating base there (its own kinematics, CRBA, RNEA and frame Jacobians), for the
  seed's biped and RABBIT: the unpinned mass matrix, the bias forces, the swing foot and its
  Jacobian, the motors' generalized forces (from Pinocchio's body angular velocities) and the
  rigid impact (Pinocchio's impulse solver), to 1e-10;
* finite differences for every Jacobian and dJ/dt dq, and energy conservation of the passive
  pinned model integrated by scipy;
* RABBIT's published totals (32 kg; standing centre of mass 0.715 m high).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.model import dynamics, impact, kinematics
from hzd_mj.model import robot as rb
from hzd_mj.model.params import BipedParams
from hzd_mj.model.planar import PlanarModel, model_of

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("biped3", "rabbit")
CLOSED_FORM_RTOL = 1e-12
"""The planar model against the hand-derived closed form: both are exact, so round-off alone."""
PINOCCHIO_TOL = 1e-10
"""Against Pinocchio (issue 30's bound): round-off of two exact algorithms."""
FD_STEP = 1e-6
"""Central differences: truncation ~ h^2 ~ 1e-12, round-off ~ eps/h ~ 1e-10."""


def _states(n: int, count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, n), rng.uniform(-4.0, 4.0, n)) for _ in range(count)]


def _close(a, b, rtol, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b)))
    assert err <= rtol * scale, f"{what}: {err:.3g} off (scale {scale:.3g})"


# ---------------------------------------------------------------------------------------------
# the description


@pytest.mark.parametrize("name", ROBOTS)
def test_shipped_robot_files_load_and_write_themselves_back(name):
    r = rb.load_robot(name)
    raw = json.loads((ROOT / "robots" / f"{name}.json").read_text())
    raw.pop("$schema")
    assert rb.parse_robot(r.as_dict()) == r
    assert rb.parse_robot(raw) == r
    assert len(r.actuated) == len(r.links) - 1


def test_biped3_file_is_the_seed_biped():
    assert rb.load_robot("biped3") == rb.biped3(BipedParams())


def test_rabbit_is_the_published_robot():
    """CSM 2003 Table II: 32 kg in all, standing straight the centre of mass 0.715 m high."""
    r = rb.load_robot("rabbit")
    assert r.total_mass == pytest.approx(32.0, abs=1e-12)
    m = model_of(r)
    standing = np.array([0.0, 0.0, 0.0, 0.0, 0.0])  # hips and knees straight, torso upright
    assert m.point(standing, "torso_proximal") == pytest.approx([0.0, 0.8], abs=1e-15)
    assert m.center_of_mass(standing)[1] == pytest.approx(0.715, abs=5e-4)
    assert [j.torque_limit for j in r.actuated] == [150.0] * 4
    assert all(j.armature == pytest.approx(50**2 * 3.32e-4, abs=0.005) for j in r.actuated)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("links"), "links: missing; the list of links"),
    (lambda d: d.update(colour=1), "colour: unknown key"),
    (lambda d: d["links"][1].update(lenght=1), "links[1].lenght: unknown key; did you mean 'length'?"),
    (lambda d: d["links"][1].update(mass=-1), "links[1].mass: must be a non-negative number"),
    (lambda d: d["links"][1].update(parent="pelvis"), "links[1].parent: no link 'pelvis' before it"),
    (lambda d: d["links"][1].update(joint={"name": "hip_a", "actuated": False}), "links: 3 actuated joints; one degree of underactuation needs 4"),
    (lambda d: d["links"][3].update(mass=3.0), "symmetry: tibia_a and tibia_b swap roles, so they must be alike"),
    (lambda d: d["coordinates"][4].update(angle={"femur_a": 1, "torso": -1}), "coordinates: they do not determine every link angle"),
    (lambda d: d["feet"][1].update(radius=0.01), "feet: the two feet must sit at the same place"),
    (lambda d: d.update(stance="foot_c"), "stance: one of the feet, foot_a or foot_b"),
    (lambda d: d["links"][3]["joint"].update(range=[0.5, -0.5]), "links[3].joint.range: [lower, upper] with lower < upper"),
])
def test_bad_robot_files_are_one_line_naming_the_field(edit, message):
    raw = json.loads((ROOT / "robots" / "rabbit.json").read_text())
    raw = copy.deepcopy(raw)
    edit(raw)
    with pytest.raises(SpecError) as err:
        rb.parse_robot(raw, "rabbit.json")
    text = str(err.value)
    assert "\n" not in text and text.startswith("rabbit.json: ") and message in text, text


def test_a_robot_is_found_by_name_or_path(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text((ROOT / "robots" / "rabbit.json").read_text())
    assert rb.load_robot("mine.json", base=tmp_path) == rb.load_robot("rabbit")
    with pytest.raises(SpecError, match="no shipped robot 'rabit'"):
        rb.load_robot("rabit")


# ---------------------------------------------------------------------------------------------
# the seed biped: the planar model is the hand-derived closed form


def test_biped3_planar_model_is_the_closed_form():
    p = BipedParams(r=0.9, l=0.6, m=4.0, Mh=12.0, Mt=9.0, g=9.7)  # not the defaults, so nothing coincides
    m = PlanarModel(rb.biped3(p))
    assert np.array_equal(m.B @ dynamics.MOTOR_FROM_U, dynamics.B)
    pts, jac = {"hip": "hip", "torso_com": "torso", "leg_b_com": "swing_leg_mass", "swing_foot": "swing_foot"}, kinematics.jacobians
    for q, dq in _states(3, 100):
        _close(m.mass_matrix(q), dynamics.mass_matrix(q, p), CLOSED_FORM_RTOL, "D")
        _close(m.coriolis_matrix(q, dq), dynamics.coriolis_matrix(q, dq, p), CLOSED_FORM_RTOL, "C")
        _close(m.bias(q, dq), dynamics.bias(q, dq, p), CLOSED_FORM_RTOL, "C dq + G")
        _close(m.gravity_vector(q), dynamics.gravity_vector(q, p), CLOSED_FORM_RTOL, "G")
        _close(m.extended_mass_matrix(q), dynamics.extended_mass_matrix(q, p), CLOSED_FORM_RTOL, "De")
        _close(m.extended_bias(q, dq), dynamics.extended_bias(q, dq, p), CLOSED_FORM_RTOL, "he")
        _close(m.extended_foot_jacobian(q), dynamics.extended_foot_jacobian(q, p), CLOSED_FORM_RTOL, "E2")
        for mine, seed in pts.items():
            _close(m.point(q, mine), kinematics.points(q, p)[seed], CLOSED_FORM_RTOL, mine)
            _close(m.jacobian(q, mine), jac(q, p)[seed], CLOSED_FORM_RTOL, f"J {mine}")
            _close(m.jacobian_dot_qdot(q, dq, mine), kinematics.jacobian_dot_qdot(q, dq, p)[seed], CLOSED_FORM_RTOL, f"dJ dq {mine}")
        _close(m.center_of_mass(q), kinematics.center_of_mass(q, p), CLOSED_FORM_RTOL, "com")
        _close(m.kinetic_energy(q, dq), dynamics.kinetic_energy(q, dq, p), CLOSED_FORM_RTOL, "K")
        _close(m.potential_energy(q), dynamics.potential_energy(q, p), CLOSED_FORM_RTOL, "V")
        _close(m.angular_momentum_about_stance_foot(q, dq), dynamics.angular_momentum_about_stance_foot(q, dq, p), CLOSED_FORM_RTOL, "L")
        ddq = np.cos(q) * 3.0
        _close(m.ground_reaction_force(q, dq, ddq), dynamics.ground_reaction_force(q, dq, ddq, p), CLOSED_FORM_RTOL, "F")
        _close(m.relabel(q), impact.relabel(q), CLOSED_FORM_RTOL, "R")
        for mine, seed, what in zip(m.impact_matrices(q), impact.impact_matrices(q, p), ("Delta_dq", "Delta_F", "Delta_e")):
            _close(mine, seed, CLOSED_FORM_RTOL, what)
        tau = np.sin(q[:2]) * 40.0
        _close(m.forward_dynamics(q, dq, tau), dynamics.forward_dynamics(q, dq, dynamics.U_FROM_MOTOR @ tau, p), 1e-10, "ddq")


# ---------------------------------------------------------------------------------------------
# every robot: finite differences and conservation


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobians_and_their_rates_are_finite_differences(name):
    m = model_of(rb.load_robot(name))
    for q, dq in _states(m.n, 10, seed=1):
        for point in ("swing_foot", "torso_com", m.point_names[-3]):
            fd = np.column_stack([(m.point(q + FD_STEP * e, point) - m.point(q - FD_STEP * e, point)) / (2 * FD_STEP) for e in np.eye(m.n)])
            _close(m.jacobian(q, point), fd, 1e-8, f"J {point}")
            jdot = (m.jacobian(q + FD_STEP * dq, point) - m.jacobian(q - FD_STEP * dq, point)) / (2 * FD_STEP)
            _close(m.jacobian_dot_qdot(q, dq, point), jdot @ dq, 1e-7, f"dJ dq {point}")
        dD = [(m.mass_matrix(q + FD_STEP * e) - m.mass_matrix(q - FD_STEP * e)) / (2 * FD_STEP) for e in np.eye(m.n)]
        d_dot = sum(dD[i] * dq[i] for i in range(m.n))
        c = m.coriolis_matrix(q, dq)
        skew = d_dot - 2 * c
        _close(skew + skew.T, np.zeros_like(skew), 1e-7, "dD/dt - 2C skew")
        _close(c @ dq, m.coriolis_dq(q, dq), 1e-12, "C dq")
        g = np.array([(m.potential_energy(q + FD_STEP * e) - m.potential_energy(q - FD_STEP * e)) / (2 * FD_STEP) for e in np.eye(m.n)])
        _close(m.gravity_vector(q), g, 1e-7, "G = dV/dq")


@pytest.mark.parametrize("name", ROBOTS)
def test_the_passive_pinned_model_conserves_energy(name):
    from scipy.integrate import solve_ivp

    m = model_of(rb.load_robot(name))
    q0, dq0 = _states(m.n, 1, seed=2)[0]
    zero = np.zeros(m.B.shape[1])

    def f(_t, x):
        return np.concatenate([x[m.n:], m.forward_dynamics(x[:m.n], x[m.n:], zero)])

    sol = solve_ivp(f, (0.0, 0.5), np.concatenate([q0, dq0]), rtol=1e-11, atol=1e-11, method="DOP853")
    e = [m.kinetic_energy(x[:m.n], x[m.n:]) + m.potential_energy(x[:m.n]) for x in sol.y.T]
    assert max(e) - min(e) < 1e-7 * max(1.0, abs(e[0])), (min(e), max(e))


@pytest.mark.parametrize("name", ROBOTS)
def test_the_impact_conserves_angular_momentum_about_the_new_foot_and_relabels_twice_to_itself(name):
    m = model_of(rb.load_robot(name))
    for q, dq in _states(m.n, 10, seed=3):
        assert np.allclose(m.relabel(m.relabel(q)), q, atol=1e-13)
        res = m.impact(q, dq)
        # the new stance foot stops; angular momentum about it is conserved through the impulse
        assert np.allclose(m.extended_foot_jacobian(q) @ res.dqe_plus, 0.0, atol=1e-10)
        de = m.extended_mass_matrix(q)
        before = de @ np.concatenate([dq, [0.0, 0.0]])
        after = de @ res.dqe_plus
        e2 = m.extended_foot_jacobian(q)
        assert np.allclose(after - before, e2.T @ res.impulse, atol=1e-9)
        ke_before = 0.5 * dq @ m.mass_matrix(q) @ dq
        ke_after = 0.5 * res.dqe_plus @ de @ res.dqe_plus
        assert ke_after <= ke_before + 1e-9  # plastic: never gains energy


# ---------------------------------------------------------------------------------------------
# Pinocchio, built from the description


def _pinocchio(robot: rb.Robot):
    """The robot in Pinocchio, rooted at its stance foot: a planar floating base there (x, z
    prismatic, then a hinge about -y giving the stance-side link's absolute angle), then every
    link through a hinge about -y, the tree walked outward from the foot. Returns (model, data,
    L, c, frame ids) with ``q_pin = L qe + c`` for ``qe = (q, x_e, y_e)``."""
    import pinocchio as pin

    links = {k.name: k for k in robot.links}
    neighbours: dict[str, list[tuple[str, float, float]]] = {k: [] for k in links}  # (other, at on me, at on other)
    for k in robot.links:
        if k.parent is not None:
            neighbours[k.parent].append((k.name, k.attach, 0.0))
            neighbours[k.name].append((k.parent, 0.0, k.attach))
    axis = np.array([0.0, -1.0, 0.0])
    model = pin.Model()
    x = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "foot_x")
    z = model.addJoint(x, pin.JointModelPZ(), pin.SE3.Identity(), "foot_z")
    n = len(links)
    names = robot.link_names
    A = np.linalg.inv(robot.angle_matrix()[0])
    o = robot.angle_matrix()[1]
    L = np.zeros((n + 2, n + 2))
    L[0, n], L[1, n + 1] = 1.0, 1.0
    c = np.zeros(n + 2)
    joint_of: dict[str, int] = {}
    foot = robot.stance_foot

    def along(link: str, s: float) -> np.ndarray:
        """A point s along the link's axis in its frame (the frame's hinge at rest: the axis down, -z)."""
        return np.array([0.0, 0.0, -s])

    def add(link: str, parent_joint: int, placement, entry: float, came_from: str | None, parent_link: str | None):
        k = links[link]
        jid = model.addJoint(parent_joint, pin.JointModelRevoluteUnaligned(axis), placement, f"j_{link}")
        joint_of[link] = jid
        row = model.joints[jid].idx_q
        # the hinge's angle: the link's absolute angle, less the parent's in this tree
        L[row, :n] = A[names.index(link)] - (A[names.index(parent_link)] if parent_link else 0.0)
        c[row] = -(A[names.index(link)] - (A[names.index(parent_link)] if parent_link else 0.0)) @ o
        inertias = [(k.mass, k.com, k.inertia)] + [(p.mass, p.at, 0.0) for p in k.points]
        for mass, at, inertia in inertias:
            model.appendBodyToJoint(jid, pin.Inertia(mass, along(link, at - entry), np.diag([inertia, inertia, inertia])),
                                    pin.SE3.Identity())
        if k.joint is not None and k.joint.armature:
            other = k.parent  # the armature's joint angle is this link's against its original parent
            if came_from == other:
                model.armature[model.joints[jid].idx_v] += k.joint.armature
        for child in links.values():
            if child.joint is not None and child.joint.armature and child.parent == link and came_from == child.name:
                model.armature[model.joints[jid].idx_v] += child.joint.armature
        for other, at_me, at_other in neighbours[link]:
            if other != came_from:
                add(other, jid, pin.SE3(np.eye(3), along(link, at_me - entry)), at_other, link, link)

    add(foot.link, z, pin.SE3.Identity(), foot.at, None, None)
    for f in robot.feet:
        model.addFrame(pin.Frame(f.name, joint_of[f.link], pin.SE3(np.eye(3), np.zeros(3)), pin.FrameType.OP_FRAME))
    return model, joint_of, L, c


def _pin_foot_offset(robot: rb.Robot, model, joint_of, foot: rb.Foot):
    """Re-place a foot frame at its point on its link (the frame's origin is the link's entry point)."""
    import pinocchio as pin

    fid = model.getFrameId(foot.name)
    # the link's entry point in the foot-rooted tree: the stance foot on the stance link, else
    # where its path from the stance foot enters it
    entry = _entry(robot, foot.link)
    model.frames[fid].placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, -(foot.at - entry)]))
    return fid


def _entry(robot: rb.Robot, link: str) -> float:
    """Where the path from the stance foot enters ``link``, along its axis [m]."""
    links = {k.name: k for k in robot.links}
    path = [robot.stance_foot.link]
    while links[path[-1]].parent is not None:
        path.append(links[path[-1]].parent)  # stance link up to the root
    if link == robot.stance_foot.link:
        return robot.stance_foot.at
    if link in path:  # entered from the child on the path, at that child's attach
        child = path[path.index(link) - 1]
        return links[child].attach
    return 0.0  # off the path: entered from its own parent, at its proximal point


@pytest.mark.parametrize("name", ROBOTS)
def test_the_planar_model_is_pinocchios(name):
    _against_pinocchio(rb.load_robot(name))


def five_link_design() -> dict:
    """A robot file no code knows: RABBIT's links with the TAC 2003 design's heavier torso, other
    centres of mass and inertias, and no armature (tests/test_robot_run.py runs it end to end)."""
    raw = json.loads((ROOT / "robots" / "rabbit.json").read_text())
    raw.pop("$schema")
    raw["name"], raw["description"] = "five_link_design", "RABBIT's links with the TAC 2003 design values (a test robot)"
    links = {k["name"]: k for k in raw["links"]}
    links["torso"].update(mass=20.0, com=0.2, inertia=2.22)
    for s in "ab":
        links[f"femur_{s}"].update(com=0.163, inertia=1.08)
        links[f"tibia_{s}"].update(com=0.128, inertia=0.93)
        for k in (f"femur_{s}", f"tibia_{s}"):
            links[k]["joint"]["armature"] = 0.0
    return raw


def test_a_new_robot_file_needs_no_code(tmp_path):
    """A biped described in a file of its own (here RABBIT's links with the TAC 2003 design's
    heavier torso, other centres of mass and inertias, no armature, and the torso's angle as the
    phase variable) gets its analytic model, Pinocchio's agreement and a MuJoCo build whose
    dynamics are that model's, by path, with no code written for it."""
    from hzd_mj.engine.contact import robot_builds

    raw = five_link_design()
    raw["phase"] = {"q5": 1.0, "q1": 1.0}
    path = tmp_path / "five_link_design.json"
    path.write_text(json.dumps(raw))
    robot = rb.load_robot(str(path))
    assert robot.total_mass == pytest.approx(40.0) and robot.name == "five_link_design"
    _against_pinocchio(robot)
    err = robot_builds.consistency(model_of(robot), robot_builds.mujoco_dynamics(robot))
    assert err["mass_matrix"] < 1e-12 and err["bias"] < 1e-12, err


def _against_pinocchio(robot: rb.Robot) -> None:
    import pinocchio as pin

    name = robot.name
    m = model_of(robot)
    model, joint_of, L, c = _pinocchio(robot)
    swing = _pin_foot_offset(robot, model, joint_of, robot.swing_foot)
    data = model.createData()
    n = m.n
    assert model.nq == n + 2 and model.nv == n + 2
    for q, dq in _states(n, 20, seed=4):
        qe = np.concatenate([q, [0.3, -0.1]])
        dqe = np.concatenate([dq, [0.0, 0.0]])
        qp, vp = L @ qe + c, L @ dqe
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        _close(m.extended_mass_matrix(q), L.T @ M @ L, PINOCCHIO_TOL, f"{name} De")
        nle = pin.rnea(model, data, qp, vp, np.zeros(n + 2))
        _close(m.extended_bias(q, dq), L.T @ nle, PINOCCHIO_TOL, f"{name} he")
        pin.forwardKinematics(model, data, qp, vp)
        pin.updateFramePlacements(model, data)
        foot = data.oMf[swing].translation
        _close(m.point(q, "swing_foot") + qe[n:], foot[[0, 2]], PINOCCHIO_TOL, f"{name} swing foot")
        pin.computeJointJacobians(model, data, qp)
        jf = pin.getFrameJacobian(model, data, swing, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[[0, 2]]
        e2 = m.extended_foot_jacobian(q)
        _close(e2, jf @ L, PINOCCHIO_TOL, f"{name} E2")
        # the motors' generalized forces: power tau * (omega_child - omega_parent) from Pinocchio's bodies
        for k, col in zip([k for k in robot.links if k.joint is not None and k.joint.actuated], m.B.T):
            w_child = pin.getVelocity(model, data, joint_of[k.name], pin.ReferenceFrame.WORLD).angular[1]
            w_parent = pin.getVelocity(model, data, joint_of[k.parent], pin.ReferenceFrame.WORLD).angular[1]
            assert col @ dq == pytest.approx(-(w_child - w_parent), abs=1e-12)  # hinges about -y
        # the rigid plastic impact by Pinocchio's own impulse solver on the swing foot's contact Jacobian
        after = pin.impulseDynamics(model, data, qp, vp, jf, 0.0, 0.0)
        res = m.impact(q, dq)
        _close(res.dqe_plus, np.linalg.solve(L, after), PINOCCHIO_TOL, f"{name} impact velocity")
        _close(res.impulse, data.impulse_c, PINOCCHIO_TOL, f"{name} impulse")


@pytest.mark.parametrize("name", ROBOTS)
def test_shipped_robot_files_validate_against_the_shipped_schema(name):
    import jsonschema

    from hzd_mj.product.input import schema

    shipped = json.loads((ROOT / "hzd_mj" / "schemas" / "robot.schema.json").read_text())
    assert shipped == schema.robot_schema(), "robot.schema.json is stale: python -m hzd_mj.product.input.schema --write"
    raw = json.loads((ROOT / "robots" / f"{name}.json").read_text())
    jsonschema.validate(raw, shipped)
    raw["links"][0]["colour"] = "red"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(raw, shipped)
