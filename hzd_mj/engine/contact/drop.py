"""Drop tests: one footstrike of the biped in any engine (``contact_sim.ContactSim``), against
the rigid plastic impact the model layer computes from the same state.

Two cases, each starting at the instant of touchdown (the striking foot's sphere on the floor,
moving down), the hips unactuated, gravity on:

* ``single``: both feet in the air; leg b's foot strikes, leg a's swings free. The reference
  is the impact of the unpinned model with the other foot free (``impact.impact_details`` with
  leg a's end velocity): De (dqe+ - dqe-) = E2' L, E2 dqe+ = 0.
* ``two_contact``: the gait's own footstrike: leg a resting on the floor, leg b striking at the
  pre-impact state of the zero dynamics' fixed point. The reference treats both feet as
  unilateral Coulomb contacts (``impact.impact_two_contacts``; on the optimized gait the old
  foot leaves the floor), and the seed's map (``impact_details``) is given beside it.

The footstrike's duration is the time until the striking foot has stopped: the speed of its
leg's end below ``SETTLE_FRACTION`` of its touchdown speed, in both directions (a rigid engine:
the first step in contact; a compliant one: when its normal and its friction constraint have
both taken the foot's speed). The state is compared ``COMPARE_S`` after touchdown, past every
transient, with the reference carried to the same instant: the rigid impact at touchdown, then
the pinned model (leg b's foot the pivot, no torque, gravity on; ``dynamics.forward_dynamics``),
so that gravity's work over the contact's duration is not counted as the engine's error. The error is the
kinetic-energy norm of the velocity difference in the seed's extended coordinates relative to
the new stance foot (q1, q2, q3, x_e, y_e), ``sqrt(d' De d / v' De v)``, the same metric as the
walk's footstrike comparison. What is left is the engine's: the state the robot is in when
its compliant contact has taken the impulse (the soft footstrike's head start), and the foot's
roll on its sphere, which a point-foot impact has not; both vanish as the contact becomes rigid
and the foot small.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ...model import dynamics, impact
from ...model.params import BipedParams
from .contact_sim import ContactSim, canonical_indices, extended_state
from ..mujoco.coordinates import mujoco_state

__all__ = ["CASES", "COMPARE_S", "IMPULSE_WINDOW_S", "SETTLE_FRACTION", "WINDOW_S", "DropCase", "DropResult", "drop", "pinned_flow", "pinned_impulse", "single_contact_case",
           "two_contact_case"]

SETTLE_FRACTION = 0.01
"""The footstrike is over when the striking foot's speed is below this fraction of its
touchdown speed."""
WINDOW_S = 0.05
"""A footstrike that has not settled after this long [s] is reported as not settled."""
COMPARE_S = 0.005
"""The post-impact state is compared this long after touchdown [s], past every contact's
transient here, with the reference carried there by the pinned model."""
IMPULSE_WINDOW_S = 0.01
"""The floor's impulse on the striking foot is summed over this long from touchdown [s] (past
every contact's transient here), against the rigid impulse plus what the pinned model's foot
takes over the same time."""
CASES = ("single", "two_contact")


@dataclass(frozen=True)
class DropCase:
    """One drop: the start state in MuJoCo's coordinates and its rigid reference.

    Fields:
      name: "single" or "two_contact".
      qpos, qvel: (5,) [m, rad], [m/s, rad/s] at touchdown.
      q_minus, dq_minus: (3,) [rad], [rad/s] the seed state with leg a in stance.
      foot_velocity: (2,) [m/s] leg a's end before the impact ((0, 0) when it rests).
      dqe_plus: (5,) [rad/s, m/s] the reference's post-impact extended velocity relative to
        leg b's end (dq+, 0, 0), relabeled (leg b the stance leg).
      impulse: (2,) [N s] the reference's impulse on leg b's foot (tangential, normal).
      old_foot_velocity: (2,) [m/s] leg a's end just after the reference impact.
      seed_map_dqe_plus: (5,) the seed's map's post-impact velocity (the two-contact case;
        else the reference itself).
    """

    name: str
    qpos: np.ndarray
    qvel: np.ndarray
    q_minus: np.ndarray
    dq_minus: np.ndarray
    foot_velocity: np.ndarray
    dqe_plus: np.ndarray
    impulse: np.ndarray
    old_foot_velocity: np.ndarray
    seed_map_dqe_plus: np.ndarray


@dataclass(frozen=True)
class DropResult:
    """What one engine did with one ``DropCase``.

    Fields:
      engine, version: the engine and its version; case: the case's name.
      timestep: [s]; steps: physics steps until the striking foot stopped; settled: it stopped
        within ``WINDOW_S``.
      duration_s: [s] from touchdown until the foot stopped (the footstrike's duration).
      velocity_error: the kinetic-energy norm of the velocity error ``COMPARE_S`` after
        touchdown against the reference carried there (relative); seed_map_error: the same
        against the seed's map.
      impulse: (2,) [N s] the floor's impulse on leg b's foot over ``IMPULSE_WINDOW_S``.
      impulse_error: |impulse - reference| / |impact impulse|, the reference being the rigid
        impulse plus what the pinned model's foot takes over the same time (``pinned_impulse``).
      old_foot_velocity: (2,) [m/s] leg a's end ``COMPARE_S`` after touchdown;
        reference_old_foot_velocity: (2,) [m/s] the reference's then.
      max_penetration_m: [m] the deepest the striking foot went (within ``IMPULSE_WINDOW_S``).
      wall_s_per_step: [s] wall time per physics step.
    """

    engine: str
    version: str
    case: str
    timestep: float
    steps: int
    settled: bool
    duration_s: float
    velocity_error: float
    seed_map_error: float
    impulse: np.ndarray
    impulse_error: float
    old_foot_velocity: np.ndarray
    reference_old_foot_velocity: np.ndarray
    max_penetration_m: float
    wall_s_per_step: float

    def as_dict(self) -> dict:
        """JSON-ready (lists for arrays)."""
        out = dict(self.__dict__)
        out["impulse"] = [float(v) for v in self.impulse]
        out["old_foot_velocity"] = [float(v) for v in self.old_foot_velocity]
        out["reference_old_foot_velocity"] = [float(v) for v in self.reference_old_foot_velocity]
        return out


def _touchdown(q: np.ndarray, dq: np.ndarray, params: BipedParams, rho: float, foot_velocity) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) of seed state (q, dq) (leg a in stance coordinates, its end moving at
    ``foot_velocity``) placed so that leg b's sphere bottom touches the floor."""
    idx = canonical_indices(params)
    qpos, qvel = mujoco_state(q, dq, 0, np.array([0.0, 0.0]), idx, params, tuple(foot_velocity))
    qpos = np.asarray(qpos, dtype=float).copy()
    leg_b = qpos[2] + qpos[4]
    bottom = qpos[1] + params.r - (params.r - rho) * math.cos(leg_b) - rho
    qpos[1] -= bottom
    return qpos, np.asarray(qvel, dtype=float)


def _reference(name, qpos, qvel, q, dq, v_old, det, seed_det) -> DropCase:
    dqe = np.concatenate([det[0], [0.0, 0.0]])
    seed = np.concatenate([seed_det.dq_plus, [0.0, 0.0]])
    return DropCase(name=name, qpos=qpos, qvel=qvel, q_minus=q, dq_minus=dq, foot_velocity=np.asarray(v_old, dtype=float),
                    dqe_plus=dqe, impulse=np.asarray(det[1], dtype=float), old_foot_velocity=np.asarray(det[2], dtype=float),
                    seed_map_dqe_plus=seed)


def single_contact_case(params: BipedParams, rho: float, speed: float = 0.3, height: float = 0.01) -> DropCase:
    """Leg b's foot strikes from a fall of ``height`` [m] moving forward at ``speed`` [m/s], the
    hips unactuated and at rest (pitch 0.05 rad, leg a 0.30 rad ahead, leg b 0.10 rad behind the
    vertical), leg a's foot in the air."""
    q_mj = np.array([0.0, 0.0, 0.05, 0.25, -0.15])
    vz = -math.sqrt(2.0 * params.g * height)
    qvel = np.array([speed, vz, 0.0, 0.0, 0.0])
    q, dqe = extended_state(q_mj, qvel, params, 0)
    qpos, qvel = _touchdown(q, dqe[:3], params, rho, dqe[3:])
    q, dqe = extended_state(qpos, qvel, params, 0)
    det = impact.impact_details(q, dqe[:3], params, foot_velocity=dqe[3:])
    ref = (det.dq_plus, det.impulse, det.old_stance_foot_velocity)
    return _reference("single", qpos, qvel, q, dqe[:3], dqe[3:], ref, det)


def two_contact_case(params: BipedParams, rho: float, q_minus: np.ndarray, dq_minus: np.ndarray, mu: float) -> DropCase:
    """The gait's footstrike: seed state (q-, dq-) (leg a in stance, its foot resting), leg b's
    foot touching down; both feet unilateral Coulomb contacts of friction ``mu``."""
    q, dq = np.asarray(q_minus, dtype=float), np.asarray(dq_minus, dtype=float)
    qpos, qvel = _touchdown(q, dq, params, rho, (0.0, 0.0))
    two = impact.impact_two_contacts(q, dq, params, mu)
    seed = impact.impact_details(q, dq, params)
    ref = (two.dq_plus, two.impulse_new, two.velocity_old)
    return _reference("two_contact", qpos, qvel, q, dq, (0.0, 0.0), ref, seed)


def _error(dqe: np.ndarray, ref: np.ndarray, q_plus: np.ndarray, params: BipedParams) -> float:
    de = dynamics.extended_mass_matrix(q_plus, params)
    d = dqe - ref
    return float(math.sqrt(max(d @ de @ d, 0.0) / (ref @ de @ ref)))


def pinned_flow(q: np.ndarray, dq: np.ndarray, duration: float, params: BipedParams) -> tuple[np.ndarray, np.ndarray]:
    """The pinned model without torque from (q (3,) [rad], dq (3,) [rad/s]) for ``duration`` [s]:
    (q, dq) then."""
    if duration <= 0:
        return np.asarray(q, dtype=float), np.asarray(dq, dtype=float)

    def rhs(_t, x):
        return np.concatenate([x[3:], dynamics.forward_dynamics(x[:3], x[3:], np.zeros(2), params)])

    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([q, dq]), method="DOP853", rtol=1e-12, atol=1e-12, )
    return sol.y[:3, -1], sol.y[3:, -1]


def pinned_impulse(q: np.ndarray, dq: np.ndarray, duration: float, params: BipedParams, samples: int = 201) -> np.ndarray:
    """The floor's impulse (2,) [N s] on the pivot foot of the pinned model without torque over
    ``duration`` [s] from (q, dq): what holds the foot after the impact (the weight, mostly)."""
    if duration <= 0:
        return np.zeros(2)
    t = np.linspace(0.0, duration, samples)

    def rhs(_t, x):
        return np.concatenate([x[3:], dynamics.forward_dynamics(x[:3], x[3:], np.zeros(2), params)])

    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([q, dq]), method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    qs, dqs = sol.y[:3].T, sol.y[3:].T
    grf = dynamics.ground_reaction_force(qs, dqs, dynamics.forward_dynamics(qs, dqs, np.zeros((len(t), 2)), params), params)
    return np.trapezoid(grf, t, axis=0)


def drop(sim: ContactSim, case: DropCase, params: BipedParams) -> DropResult:
    """Step ``sim`` from the case's touchdown until leg b's foot has stopped (or ``WINDOW_S``);
    its post-impact state against the case's reference.

    Args:
      sim: the biped in one engine (its feet of radius ``sim.foot_radius``).
      case: a ``single_contact_case`` or ``two_contact_case`` built for that radius.
      params: the biped.
    Returns:
      ``DropResult``.
    """
    sim.set_state(case.qpos, case.qvel)
    sim.set_torques(np.zeros(2))
    h = sim.timestep
    v0 = float(np.linalg.norm(extended_state(case.qpos, case.qvel, params, 1)[1][3:5]))  # leg b's end at touchdown
    impulse = np.zeros(2)
    max_pen = 0.0
    n_max = int(math.ceil(WINDOW_S / h))
    n_impulse = int(round(IMPULSE_WINDOW_S / h))
    n_compare = int(round(COMPARE_S / h))
    settled_step: int | None = None
    compared: tuple[np.ndarray, np.ndarray] | None = None
    t0 = time.perf_counter()
    n = 0
    for n in range(1, n_max + 1):
        sim.step()
        contacts = sim.foot_contacts()
        if n <= n_impulse:
            impulse += contacts[1, :2] * h
            max_pen = max(max_pen, float(contacts[1, 2]))
        qpos, qvel = sim.state()
        if settled_step is None and float(np.linalg.norm(extended_state(qpos, qvel, params, 1)[1][3:5])) < SETTLE_FRACTION * v0:
            settled_step = n
        if n == n_compare:
            compared = (qpos, qvel)
        if n >= max(n_impulse, n_compare) and settled_step is not None:
            break
    wall = (time.perf_counter() - t0) / max(n, 1)
    settled = settled_step is not None
    assert compared is not None  # n_compare <= n_max: COMPARE_S < WINDOW_S
    qpos, qvel = compared
    _, dqe = extended_state(qpos, qvel, params, 1)
    _, dqe_old = extended_state(qpos, qvel, params, 0)
    q_plus = impact.relabel(case.q_minus)
    q_ref, dq_ref = pinned_flow(q_plus, case.dqe_plus[:3], n_compare * h, params)
    q_seed, dq_seed = pinned_flow(q_plus, case.seed_map_dqe_plus[:3], n_compare * h, params)
    steps = settled_step if settled_step is not None else n
    return DropResult(
        engine=sim.engine, version=sim.version, case=case.name, timestep=h, steps=steps, settled=settled, duration_s=steps * h,
        velocity_error=_error(dqe, np.concatenate([dq_ref, [0.0, 0.0]]), q_ref, params),
        seed_map_error=_error(dqe, np.concatenate([dq_seed, [0.0, 0.0]]), q_seed, params),
        impulse=impulse,
        impulse_error=float(np.linalg.norm(impulse - case.impulse - pinned_impulse(q_plus, case.dqe_plus[:3], n_impulse * h, params))
                            / np.linalg.norm(case.impulse)),
        old_foot_velocity=dqe_old[3:5],
        reference_old_foot_velocity=dynamics.extended_foot_jacobian(q_ref, params, "swing_foot") @ np.concatenate([dq_ref, [0.0, 0.0]]),
        max_penetration_m=max_pen, wall_s_per_step=wall,
    )
