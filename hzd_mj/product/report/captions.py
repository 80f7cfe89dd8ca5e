"""The run folder's known figures and videos: their captions (the report's and the README's
words for each) and short titles, in the run stage's order."""

from __future__ import annotations

__all__ = ["FIGURE_CAPTIONS", "FIGURE_TITLES", "VIDEO_CAPTIONS", "caption_for"]


FIGURE_CAPTIONS: dict[str, str] = {
    "ghost_lag.png": (
        "A still of the video at MuJoCo's last footstrike, closer in: MuJoCo's biped solid, the analytic walk as the translucent "
        "ghost at the same time into the step, placed on MuJoCo's stance foot. MuJoCo's new foot touches the ground while the "
        "ghost's swing foot is still in the air: MuJoCo's step is shorter (the converged period gap, in the summary); the banner "
        "says by how many ms and how high the ghost's foot still is (metrics.json video.ghost_lag_png)."
    ),
    "zero_dynamics_limit_cycle.png": (
        "Zero dynamics. Left: the periodic orbit (θ = q1 [rad] against dθ/dt [rad/s]) with the impact jump (red "
        "dashed), and one step from a pre-impact speed dθ⁻ 20 % lower (purple dash-dot) and 20 % higher (green "
        "dashed), each converging towards the orbit. Right: the zero-dynamics potential V_zero(θ) [kg² m⁴/s²] with "
        "its maximum K (red dotted), and the post-impact level δ₀²ζ⁻ (ζ = σ²/2) of the orbit (black, its margin over "
        "K marked) and of the two neighbouring steps (their colours): a step goes on while ζ = δ₀²ζ⁻ - V_zero(θ) > 0,"
        " so it reaches the next impact only if its level clears K."
    ),
    "phase_portrait_q1.png": (
        "Analytic full-order closed loop: phase portrait of the stance-leg angle q1 [rad] against dq1/dt [rad/s] over"
        " the zero-dynamics orbit (thick grey). A walk whose steps coincide (one started on the fixed point) is one "
        "black line; otherwise each step is its own line, coloured by step (colour bar)."
    ),
    "phase_portrait_q1_mujoco.png": (
        "MuJoCo walk: one dashed line per stance, coloured by its step (colour bar; the line breaks over each "
        "footstrike transient), over the analytic walk (black, one line: its steps coincide) and the zero-dynamics "
        "orbit (thick grey), q1 [rad] against dq1/dt [rad/s]. Step 1 starts on the analytic orbit; the later stances "
        "settle onto MuJoCo's own limit cycle."
    ),
    "joints_and_torques.png": (
        "Analytic walk: joint angles q1 (absolute), q2, q3 (relative) [rad] and the stance and swing "
        "hip motor torques [N m] over time; grey lines are the impacts."
    ),
    "joints_and_torques_mujoco.png": (
        "MuJoCo walk, step by step: joint angles [rad], hip motor torques [N m] and the stance normal force [N] "
        "against the time since each footstrike (colour: step), over the analytic walk's converged step (black "
        "dashed). Steps are counted from the walk's start: step 1 runs from the analytic fixed point to the first "
        "footstrike and each footstrike begins the next, so N footstrikes make N + 1 steps, the last cut by the "
        "walk's end (the title says how many of each). Torque and force axes are scaled to the stance; the clipped "
        "spikes at t = 0 are the control tick that samples the state in the middle of a footstrike: its torque, up to"
        " several hundred N m for 1 ms, grows with how far into the impulse the tick falls, like the force sample "
        "beside it. Red crosses: stance ticks where the normal force is 0 N, the foot out of contact. MuJoCo's "
        "contact leaves out the rolling foot's centripetal acceleration (dJ/dt) v, so a loaded foot with no impact "
        "penetration left hovers at the edge of contact, nanometres deep (docs/validation.md section 4). That is all "
        "of step 1, which starts on the analytic fixed point exactly on the ground with no footstrike behind it, and "
        "the last few ms of a few later stances, once their footstrike's penetration has recovered; in between, the "
        "footstrike's penetration keeps the contact closed. These zero samples make nearly all of step 1's "
        "normal-force RMS error in the stance table. A longer run of 0 N ticks is a foot off the ground (a fall, a "
        "bounce); the note under the title says which is which."
    ),
    "ground_force_analytic.png": (
        "Analytic ground reaction force on the stance foot: normal Fn and tangential Ft [N], and the "
        "friction ratio |Ft|/Fn against mu."
    ),
    "ground_force_mujoco.png": (
        "MuJoCo stance-foot contact force: normal and tangential [N], with the analytic converged step laid from each"
        " footstrike (dashed, up to MuJoCo's last sample), and the friction ratio |Ft|/Fn against μ, the friction "
        "coefficient of the model walked (the foot on the floor, as MuJoCo mixes them: mujoco.effective_contact), not"
        " the gait's design limit. The axis shows the stance force; footstrike peaks above it are marked at the top "
        "edge (red triangles) with their range in the legend: their heights vary only with where the 1 ms log samples"
        " fall within the few-ms transient. Red crosses: stance samples at 0 N, the foot out of contact at the edge "
        "of contact (step 1, which no footstrike pressed into the ground, and a few ticks at the end of later "
        "stances; the note beside the legend and joints_and_torques_mujoco.png say why), or, in a longer run, off the"
        " ground."
    ),
    "feet_heights_analytic.png": (
        "Analytic feet heights [cm]: the swing foot above the stance foot, and the stance foot in the "
        "world (below 0 is the seed's sinking)."
    ),
    "poincare.png": (
        "Full-order Poincaré map of the analytic closed loop. Left: eigenvalues of its Jacobian against the unit "
        "circle, with the zero dynamics' δ₀² (red cross). Middle: every eigenvalue's magnitude (log scale; the small "
        "ones are one dot at the circle's centre on the left). Right: distance to the fixed point after a "
        "perturbation (torso +0.05 rad, dq1 10 % slower), normalized by the first, against δ₀²ᵏ drawn through the "
        "last step (the slowest mode). The distance is Euclidean in the section's z = (q2, q3, dq1, dq2, dq3). Within"
        " the first step the controller removes the perturbation's part off the orbit's manifold (the other "
        "eigenvalues are near 0); what is left lies on the slow mode along the orbit, whose eigenvector is mostly the"
        " swing-leg rate dq2 (the note gives by how much), so the distance rises at k = 1 before it shrinks by δ₀² "
        "per step. No MuJoCo footstrike is in this figure."
    ),
    "impact_forces.png": (
        "MuJoCo footstrikes, coloured by footstrike (colour bar). Left: normal force on the new stance foot [N] "
        "against time after first contact [ms] (dashed: end of the transient). Right: running normal impulse [N s], "
        "MuJoCo (solid) against the ideal impulse plus the weight carried (dotted). The contact's solref (τ, ζ), (1 "
        "ms, 10) at the validation preset, sets the shape: its damping term (b = 2/τ) stops the foot's approach with "
        "a force that decays as exp(-2t/τ), a time constant of τ/2 = 0.5 ms (the fitted value is in the title), so "
        "the transient is over in about 3.5 ms. Its spring term is weak against it (k τ² = 1/ζ² = 0.01), so the "
        "penetration the footstrike leaves recovers only on the slow mode, with a time constant of 2ζ²τ = 0.2 s "
        "(penetration_and_hip.png). Black dots: the control ticks inside the window, where the held hip torque steps;"
        " the kinks in the curves are there, 1 ms apart. Where the first tick falls in the impulse differs from "
        "footstrike to footstrike (the contact instant is not on the control grid): a tick early in the impulse (a "
        "few tenths of a ms after contact) samples the state mid-footstrike and answers with a large torque, so those"
        " footstrikes end with a larger impulse (the spread on the right) and the largest closed-loop error in "
        "impact_comparison.png."
    ),
    "gait_budget.png": (
        "The gait-level budget: the converged period gap of MuJoCo's limit cycle against the HZD orbit [%] "
        "(black, with its uncertainty), and what each effect contributes to it (engine/experiments/budget.py): the soft "
        "impact's finite duration (the head start it leaves), the momentum the footstrike leaves and the "
        "off-manifold motion it excites, the stance on soft contact, the controller's zero-order hold, and the "
        "residual the budget leaves unexplained. Red bars make the walk faster, blue slower."
    ),
    "converged_step.png": (
        "The last complete MuJoCo step (blue) over the analytic walk's converged step (black dashed), against the "
        "time since the footstrike: joint angles [rad], hip torques [N m] and the stance normal force [N]. Where the "
        "two part is the gait-level gap, once the walk has converged (the verdicts say whether it has)."
    ),
    "impact_comparison.png": (
        "MuJoCo against the ideal impact, footstrike by footstrike, after the contact transient. Left: post-impact "
        "velocity error [%] (kinetic-energy metric) against the plastic impact map and the two-contact rigid impact, "
        "with the tolerance that applies to them. Middle, on its own axis and with no tolerance: the closed-loop "
        "error against the ideal state carried to the transient's end by the control law, which also holds the "
        "controller's response over the transient and so is larger, most where the first control tick falls early in "
        "the impulse (impact_forces.png). Right: kinetic energy lost, MuJoCo against the ideal [% off 1]."
    ),
    "penetration_and_hip.png": (
        "MuJoCo, step by step against the time since each footstrike (colour: step): stance-foot penetration [µm] "
        "(log scale, floored at 1 nm) and hip height [m] over the analytic walk's converged step (dashed). Each "
        "footstrike presses the new stance foot about 0.75 mm into the ground; the overdamped contact lets it out "
        "over the stance on its slow mode (time constant 2ζ²τ, 0.2 s at the validation preset), down to the edge of "
        "contact (a fraction of a µm) near the step's end. Step 1 began on the analytic fixed point with no "
        "footstrike, so its foot stays at the edge of contact all through it."
    ),
}
"""Caption of every figure the run stage writes; figures not listed here appear under their file name."""

FIGURE_TITLES: dict[str, str] = {
    "ghost_lag.png": "MuJoCo's last footstrike, the analytic walk as a ghost",
    "zero_dynamics_limit_cycle.png": "Zero-dynamics limit cycle and potential",
    "phase_portrait_q1.png": "Phase portrait of q1, analytic",
    "phase_portrait_q1_mujoco.png": "Phase portrait of q1, MuJoCo vs analytic",
    "joints_and_torques.png": "Joint angles and hip torques, analytic",
    "joints_and_torques_mujoco.png": "Joint angles and hip torques, MuJoCo, step by step",
    "ground_force_analytic.png": "Ground reaction force, analytic",
    "ground_force_mujoco.png": "Stance-foot contact force, MuJoCo",
    "feet_heights_analytic.png": "Feet heights, analytic",
    "poincare.png": "Full-order Poincaré eigenvalues and perturbation decay",
    "impact_forces.png": "Contact force and impulse at each footstrike",
    "gait_budget.png": "The gait-level budget: why MuJoCo's limit cycle differs from the HZD orbit",
    "converged_step.png": "The last complete step, MuJoCo over analytic",
    "impact_comparison.png": "MuJoCo vs ideal impact, per footstrike",
    "penetration_and_hip.png": "Penetration after each footstrike and hip height, MuJoCo",
}
"""Short titles (alt text, Markdown image text)."""

VIDEO_CAPTIONS: dict[str, str] = {
    "mujoco.mp4": ("The MuJoCo walk in real time, the camera following the centre of mass; the analytic walk as a ghost, "
                   "the contact forces as orange bars beside the feet (0.5 m per body weight up to one weight, then 0.5 m more per "
                   "factor of ten, so a footstrike's tens of weights show unclipped), simulated time, stance force "
                   "and penetration on every frame. A walk that falls ends on a held frame that says why."),
    "impact_slowmo.mp4": ("A footstrike in slow motion: render.slowmo_factor (default 20x) slower around it, and 667x slower (50 µs per frame) from 1 ms before "
                          "the first contact to 2 ms after the transient's end (at most 15 ms of it: a transient that never settles is shown that far, "
                          "and the banner says how long it lasts), with the time since the first contact on every frame. Each force bar stands "
                          "on the side of its foot away from that foot's leg, so the contact itself stays in view."),
}


MUJOCO_ONLY = {
    "impact_forces.png": " The contact's solref",
}
"""Where a caption starts describing MuJoCo's own contact model (cut on another engine)."""


def caption_for(name: str, engine: str, table: dict[str, str] = FIGURE_CAPTIONS) -> str:
    """Figure ``name``'s caption for a walk on ``engine`` (its label): the walk's engine named
    where the caption says MuJoCo's walk, and the sentences about MuJoCo's contact model (its
    solref) left out on another engine. The files keep their names on every engine."""
    text = table.get(name, name)
    if engine == "MuJoCo":
        return text
    cut = MUJOCO_ONLY.get(name)
    if cut is not None and cut in text:
        text = text[: text.index(cut)] + f" ({engine}'s contact model is not MuJoCo's solref: docs/engines.md.)"
    return text.replace("MuJoCo", engine)
